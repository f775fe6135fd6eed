"""tools/label_ceiling.py: it regenerates each run's true wall (the truth reproduces the labels)."""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def label_ceiling(load_tool):
    return load_tool("label_ceiling")


def test_a_perfect_map_is_the_block_mean_of_the_wall(label_ceiling):
    from travmap.sim.surfaces import LinearDefects, Wall

    heights = np.arange(60 * 40, dtype=float).reshape(60, 40) * 1e-6
    wall = Wall(
        heights,
        0.001,
        (-0.02, -0.03),
        np.full((60, 40), 1e-4, np.float32),
        np.zeros((60, 40), np.float32),
        LinearDefects(),
    )
    coarse = label_ceiling.perfect_map(wall, 5)
    assert coarse.heights_m.shape == (12, 8) and coarse.resolution_m == 0.005
    assert coarse.heights_m[0, 0] == pytest.approx(heights[:5, :5].mean())
    assert coarse.heights_m[11, 7] == pytest.approx(heights[55:, 35:].mean())
    assert np.allclose(coarse.sq_sub_m, 1e-4) and coarse.origin_m == (-0.02, -0.03)


def test_the_truth_reproduces_every_label_of_a_run(label_ceiling, tiny_dataset):
    from travmap.config import config_to_yaml

    config, table, meta = tiny_dataset
    # a normed wall without cracks or joints: its heights alone are the whole wall
    run = next(
        r
        for r in meta["runs"]
        if r["samples_kept"] and r["family"] == "normed" and r["defect"] not in ("crack", "joint")
    )
    rows = table[(table["split"] == run["split"]) & (table["run"] == run["run"])]
    out = label_ceiling.run_ceiling(
        (config_to_yaml(config), run, rows[["x_m", "y_m", "yaw_rad"]].to_numpy(float), [5.0])
    )
    assert set(out) == {"truth", "heights only", "perfect map 5 mm", "pose + 5 mm"}
    assert np.array_equal(out["truth"], rows["s_a"].to_numpy())
    np.testing.assert_allclose(out["heights only"], out["truth"], atol=1e-9)
