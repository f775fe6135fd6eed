"""tools/near_band.py: the config it drives (the one near pair or the seal-wide rig) and where
its regions lie along the route."""

import argparse

import numpy as np
import pytest


@pytest.fixture(scope="module")
def tool(load_tool):
    return load_tool("near_band")


def _args(repo_root, **kw):
    defaults = dict(config=repo_root / "configs" / "near_field.yaml", camera="near",
                    stereo=False, wall="normed,C2,5", map_resolution_m=0.002,
                    distance_m=1.3, rig=False, map_set=[])  # fmt: skip
    return argparse.Namespace(**(defaults | kw))


def test_the_rig_replaces_the_near_pair_and_every_pair_takes_the_overrides(tool, repo_root):
    one = tool.band_config(_args(repo_root), {"cell_sigma_floor_m": 0.0004})
    assert [c.name for c in one.cameras] == ["front", "near"]
    rig = tool.band_config(_args(repo_root, rig=True), {"cell_sigma_floor_m": 0.0004})
    assert [c.name for c in rig.cameras] == ["front", "near_left", "near", "near_right"]
    assert all(c.cell_sigma_floor_m == 0.0004 for c in rig.cameras[1:])
    assert rig.cameras[0] == one.cameras[0]  # the front camera is left as it is
    assert rig.sim.wall.roughness_class == "C2" and rig.map.resolution_m == 0.002
    (x0, y0), (x1, y1) = rig.mission.waypoints_m
    assert (x1 - x0, y1 - y0) == pytest.approx((0.0, 1.3))
    assert not rig.session.advisories


def test_the_band_lies_where_the_near_pairs_rays_meet_the_wall(tool, repo_root):
    from travmap.sensing.camera import CameraModel

    config = tool.band_config(_args(repo_root), {})
    near = config.cameras[1]
    lo_m, hi_m = tool.band_ahead_m(near)
    seen_x = CameraModel(near).wall_footprint_m(pixel_step=1)[:, 0]
    assert lo_m == pytest.approx(seen_x.min(), abs=0.005)
    assert hi_m == pytest.approx(seen_x.max(), abs=0.005)
    assert 0.4 < lo_m < hi_m < 0.75 and np.isfinite(hi_m)


def test_map_settings_reach_the_map_and_a_bad_one_is_named(tool, repo_root):
    from travmap.errors import TravmapError

    config = tool.band_config(_args(repo_root, map_set=["frame_inclinometer=true"]), {})
    assert config.map.frame_inclinometer and config.map.resolution_m == 0.002
    with pytest.raises(TravmapError, match="'map.frame_inclinometer=\\[': the value is not YAML"):
        tool.band_config(_args(repo_root, map_set=["frame_inclinometer=["]), {})
    with pytest.raises(TravmapError, match="map.no_such_key"):
        tool.band_config(_args(repo_root, map_set=["no_such_key=1"]), {})
