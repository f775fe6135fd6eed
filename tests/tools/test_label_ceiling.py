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


def test_one_sq_sub_is_the_mean_of_the_walls_field(label_ceiling):
    from travmap.sim.surfaces import LinearDefects, Wall

    sq_sub = np.where(np.arange(40)[None, :] < 10, 4e-4, 1e-4) * np.ones((60, 1))
    wall = Wall(
        np.zeros((60, 40)),
        0.001,
        (0.0, 0.0),
        sq_sub.astype(np.float32),
        np.zeros((60, 40), np.float32),
        LinearDefects(),
    )
    field = label_ceiling.perfect_map(wall, 5).sq_sub_m
    assert field[0, 0] == pytest.approx(4e-4) and field[0, -1] == pytest.approx(1e-4)
    one = label_ceiling.perfect_map(wall, 5, one_sq_sub=True).sq_sub_m
    assert one.shape == field.shape
    np.testing.assert_allclose(one, 0.25 * 4e-4 + 0.75 * 1e-4, rtol=1e-6)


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
        (config_to_yaml(config), run, rows[["x_m", "y_m", "yaw_rad"]].to_numpy(float), [5.0], [])
    )
    assert set(out) == {
        "truth",
        "heights only",
        "perfect map 5 mm",
        "perfect map 5 mm, one Sq_sub",
        "pose + 5 mm",
    }
    assert np.array_equal(out["truth"], rows["s_a"].to_numpy())
    np.testing.assert_allclose(out["heights only"], out["truth"], atol=1e-9)


def _tilted_sine_wall(slope: float, amplitude_m: float, wavelength_m: float):
    """A 1 mm wall z = slope x + A sin(2 pi y / wavelength), big enough for the seal ring."""
    from travmap.sim.surfaces import LinearDefects, Wall

    n = 901
    x = (np.arange(n) - n // 2) * 0.001
    xx, yy = np.meshgrid(x, x)
    heights = slope * xx + amplitude_m * np.sin(2 * np.pi * yy / wavelength_m)
    zeros = np.zeros((n, n), np.float32)
    return Wall(heights, 0.001, (x[0] - 0.0005, x[0] - 0.0005), zeros, zeros, LinearDefects())


def test_perfect_map_features_are_the_closed_forms_of_a_tilted_sine(label_ceiling):
    from travmap.config import Config

    slope, amplitude, wavelength = 0.1, 0.001, 0.05
    wall = _tilted_sine_wall(slope, amplitude, wavelength)
    poses = np.array([[0.0, 0.0, 0.0], [0.02, -0.013, 0.0]])
    for cell_mm in (1, 5):
        coarse = label_ceiling.perfect_map(wall, cell_mm, carved=True)
        features = label_ceiling.map_features(coarse, poses, Config())
        # a block mean of a sine is the sine damped by sinc(cell / wavelength)
        damped = amplitude * np.sinc(cell_mm * 1e-3 / wavelength)
        np.testing.assert_allclose(features["Sq"], damped / np.sqrt(2), rtol=0.03)
        np.testing.assert_allclose(features["Sa"], damped * 2 / np.pi, rtol=0.03)
        np.testing.assert_allclose(features["slope_deg"], np.degrees(np.arctan(slope)), atol=0.05)
        np.testing.assert_allclose(features["coverage"], 1.0)


def test_a_perfect_map_without_carving_fills_the_linear_defects(label_ceiling):
    from travmap.sim.surfaces import LinearDefects, Wall

    heights = np.zeros((10, 10))
    heights[:, 4] = -0.002  # a 1 mm groove carved 2 mm deep
    fill = np.where(heights < 0, 0.002, 0.0).astype(np.float32)
    wall = Wall(heights, 0.001, (0.0, 0.0), np.zeros((10, 10), np.float32), fill, LinearDefects())
    assert np.allclose(label_ceiling.perfect_map(wall, 5).heights_m, 0.0)
    carved = label_ceiling.perfect_map(wall, 5, carved=True).heights_m
    assert np.allclose(carved[:, 0], -0.002 / 5) and np.allclose(carved[:, 1], 0.0)


def test_learned_ceiling_trains_on_the_replaced_features_row_for_row(label_ceiling, tiny_dataset):
    config, table, _ = tiny_dataset
    groups = list(table.groupby(["split", "run"], sort=False))
    from travmap.surface.matrix import SAMPLE_FEATURE_COLUMNS as columns

    # "perfect" features that are the dataset's own: any misplaced row would change the scores
    results = [{"features": {5.0: {c: rows[c].to_numpy() for c in columns}}} for _, rows in groups]
    report = label_ceiling.learned_ceiling(table, groups, results, config, [5.0])
    assert list(report) == ["perceived map (the dataset)", "perfect map 5 mm"]
    own, replaced = report.values()
    assert set(own) == set(label_ceiling.LEARNED_MODELS)
    for model in label_ceiling.LEARNED_MODELS:
        for key in ("mse", "r2", "precision", "dropoff_recall"):
            if key in own[model]:
                expected = pytest.approx(own[model][key], nan_ok=True)  # no drop-off: NaN recall
                assert replaced[model][key] == expected, (model, key)
    assert np.isfinite([own[m]["mse"] for m in ("deployed", "svr", "svr_T")]).all()


def test_the_report_scores_drop_offs_and_only_the_samples_kept(label_ceiling):
    split_of = np.array(["test"] * 6 + ["train"] * 2)
    label = np.array([0.2, 0.4, 1.0, 1.0, 0.3, 1.0, 0.5, 0.6])
    exact = label.copy()
    guess = np.array([0.2, 1.0, 1.0, 0.5, 0.3, 1.0, 0.5, 0.6])  # one false flag, one miss
    report = label_ceiling.ceiling_report(split_of, label, {"exact": exact, "guess": guess}, 0.99)
    test = report["test"]
    assert test["n"] == 6 and test["drop_offs"] == 3
    assert test["exact"] == {"mse": 0.0, "r2": 1.0, "dropoff_recall": 1.0, "dropoff_precision": 1.0}
    assert test["guess"]["mse"] == pytest.approx((0.6**2 + 0.5**2) / 6)
    assert test["guess"]["dropoff_recall"] == pytest.approx(2 / 3)
    assert test["guess"]["dropoff_precision"] == pytest.approx(2 / 3)
    assert np.isnan(report["train"]["exact"]["dropoff_recall"])  # nothing to recall
    # only the samples kept (the in-mission set: enough driven behind them) count
    keep = np.array([True, True, True, False, False, False, True, False])
    kept = label_ceiling.ceiling_report(split_of, label, {"guess": guess}, 0.99, keep)
    assert kept["test"]["n"] == 3 and kept["test"]["drop_offs"] == 1
    assert kept["test"]["guess"]["dropoff_precision"] == pytest.approx(1 / 2)
    assert kept["train"]["n"] == 1 and np.isnan(kept["train"]["guess"]["r2"])
