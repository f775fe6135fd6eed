"""tools/sensor_study.py: its set-ups are valid configs on fresh walls, its scores and its
latent fit are right, and one set-up runs end to end."""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def study(load_tool):
    return load_tool("sensor_study")


def test_every_set_up_is_a_valid_config_on_a_fresh_wall(study):
    spec = study.study_walls(study.FRESH_DATASET_SEED, 1)[0]
    assert spec.split == "test" and spec.family == "realistic"
    for name, (resolution_m, camera, near) in study.SETUPS.items():
        config = study.setup_config(name, spec, study.FRESH_DATASET_SEED, 0.6, stereo=False)
        assert config.map.resolution_m == resolution_m
        assert config.sim.render_resolution_m <= resolution_m
        assert [c.name for c in config.cameras] == {
            "none": ["front"],
            "pair": ["front", "near"],
            "rig": ["front", "near_left", "near", "near_right"],
        }[near]
        assert all(getattr(config.cameras[0], k) == v or list(getattr(config.cameras[0], k)) == v
                   for k, v in camera.items())  # fmt: skip
        (x0, y0), (x1, y1) = config.mission.waypoints_m
        assert x0 == x1 and abs(y1 - y0) == pytest.approx(0.6)
    stereo = study.setup_config(name, spec, study.FRESH_DATASET_SEED, 0.6, stereo=True)
    assert stereo.sim.record_stereo and not stereo.sim.record_depth
    hires = study.setup_config("1280x960 / 5 mm map", spec, study.FRESH_DATASET_SEED, 0.6, True)
    from travmap.sensing.camera import CameraModel

    camera = CameraModel(hires.cameras[0])
    reach_m = camera.K[0, 0] * camera.baseline_m / hires.cameras[0].sgbm_num_disparities
    assert hires.cameras[0].sgbm_num_disparities > 96  # widened: 96 px stops at 1.04 m
    assert reach_m <= camera.nearest_wall_depth_m() < reach_m * 1.1  # reaches it, just
    assert stereo.cameras[0].sgbm_num_disparities == 96  # the default reaches it already


def test_the_label_scores_of_a_perfect_and_of_a_constant_prediction(study):
    truth = np.array([0.2, 0.4, 0.6, 1.0])
    drop = truth >= 1.0
    perfect = study.label_scores(truth, drop, truth, drop)
    assert perfect["mse"] == 0 and perfect["r2"] == 1 and perfect["recall"] == 1
    assert perfect["precision"] == 1 and perfect["dropoffs"] == 1
    flat = study.label_scores(truth, drop, np.full(4, truth.mean()), np.zeros(4, bool))
    assert flat["r2"] == pytest.approx(0.0) and flat["recall"] == 0
    assert np.isnan(flat["precision"])  # nothing flagged: precision is undefined, not 0 or 1


def test_the_seal_ring_share_measured_on_a_half_known_map(study):
    from travmap.mapping.elevation import ElevationMap
    from travmap.surface.masks import seal_ring

    m = ElevationMap(0.01, (200, 200), (-1.0, -1.0))
    m.elevation[:, :100] = 0.0  # x < 0 known
    m.variance[:, :100] = 1e-6
    m.known[:, :100] = True
    from travmap.config import config_from_dict

    ring = seal_ring(config_from_dict({}).robot, 0.01)
    share = study.seal_known(m, np.array([[0.0, 0.0], [-0.6, 0.0], [0.6, 0.0]]), ring)
    assert share[0] == pytest.approx(0.5, abs=0.03)
    assert share[1] == 1.0 and share[2] == 0.0


def test_the_latent_fit_recovers_a_sub_grid_roughness_the_seal_feels_and_else_keeps_the_prior(
    study,
):
    import dataclasses

    from travmap.config import config_from_dict
    from travmap.sim.surfaces import WallSpec, generate_wall
    from travmap.sim.truth import TrueAdhesion

    config = config_from_dict({})
    wall = generate_wall(WallSpec("normed", "C1", 4, (1.2, 1.2), (-0.6, -0.6), 0.002))
    poses = np.column_stack([np.zeros(5), np.linspace(-0.1, 0.1, 5), np.full(5, np.pi / 2)])

    def felt(latent):
        felt_wall = dataclasses.replace(wall, sq_sub_m=np.full(wall.heights_m.shape, latent))
        return TrueAdhesion(felt_wall, config).at(poses).s_a

    grid = study.LATENT_GRID_M
    rough = float(grid[14])  # 2 mm: the pump saturates, S_A rises with it
    assert felt(rough).mean() > felt(grid[0]).mean() + 0.05
    assert study.fit_latent(config, wall, poses, felt(rough)) == pytest.approx(rough)
    # 0.1 mm leaks little: S_A is that of a smooth seal, whatever the latent below it; the fit
    # keeps the latent filter's prior median then (the grid value nearest 0.2 mm)
    fine = study.fit_latent(config, wall, poses, felt(float(grid[6])))
    nearest_prior = grid[np.argmin(np.abs(np.log(grid / config.latent.prior_median_m)))]
    assert fine == pytest.approx(nearest_prior)


def test_one_set_up_maps_a_fresh_wall_end_to_end(study):
    spec = study.study_walls(study.FRESH_DATASET_SEED, 1)[0]
    out = study.run_one(("paper 480x360 / 5 mm map", spec, study.FRESH_DATASET_SEED, 0.4, False))
    assert out["frames"]["front"] >= 3 and out["measured_cells"] > 1000
    assert 0 < out["rmse_measured_m"] < 0.01 and 0 <= out["within_1_sigma"] <= 1
    assert out["fuse_ms_per_frame"] > 0 and out["render_ms"]["front"] > 0
    assert len(out["s_a"]["wall"]) == len(out["s_a"]["map"]) > 0
    table = study.summarise([out])
    assert table[0]["poses"] == len(out["s_a"]["wall"]) and table[0]["walls"] == 1


def test_set_ups_are_scored_on_the_poses_they_all_map(study):
    def run(setup, wall, poses, truth, predicted):
        n = len(poses)
        return {"setup": setup, "wall": wall, "render_ms": {"front": 1.0},
                "s_a": {"pose": poses, "wall": truth, "map": predicted, "ceiling": truth,
                        "wall_drop": [False] * n, "map_drop": [False] * n,
                        "ceiling_drop": [False] * n}}  # fmt: skip

    results = [
        run("a", "w", [0, 1, 2, 3], [0.1, 0.2, 0.3, 0.9], [0.1, 0.2, 0.3, 0.1]),  # wrong at 3
        run("b", "w", [0, 1, 2], [0.1, 0.2, 0.3], [0.1, 0.2, 0.3]),  # does not map pose 3
        run("c", "w", [], [], []),  # maps nothing: it does not shrink the others' poses
    ]
    assert study.common_poses(results) == {"w": {0, 1, 2}}
    table = {t["setup"]: t for t in study.summarise(results)}
    assert table["a"]["poses"] == table["b"]["poses"] == 3
    assert table["a"]["map_mse"] == 0.0 == table["b"]["map_mse"]
    assert table["c"]["poses"] == 0
