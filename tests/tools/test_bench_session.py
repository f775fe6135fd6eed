"""tools/bench_session.py: the config it times is the given one, cut to the first metres."""

import numpy as np
import pytest

from travmap.config.loading import load_config


@pytest.fixture(scope="module")
def tool(load_tool):
    return load_tool("bench_session")


def test_the_benchmark_drives_the_first_metres_of_the_route_blind_at_the_asked_resolution(
    tool, repo_root, tmp_path
):
    config = load_config(repo_root / "configs" / "near_field.yaml")
    cut = tool.shortened(config, 0.5, 0.002, tmp_path)
    start = np.asarray(config.mission.waypoints_m[0])
    assert np.allclose(cut.mission.waypoints_m, [start, start + [0.0, 0.5]])  # the route is +y
    assert cut.map.resolution_m == 0.002 and not cut.session.advisories
    assert [c.name for c in cut.cameras] == ["front", "near"]
    assert cut.session.output_dir == tmp_path
    same = tool.shortened(config, 0.5, None, tmp_path)
    assert same.map.resolution_m == config.map.resolution_m
