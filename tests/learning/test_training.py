"""Training and evaluation end to end on a tiny dataset, through the CLI as a user runs it."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import yaml

from travmap.adhesion.latent import PHYSICS_SCALE_FLOOR
from travmap.adhesion.models import load_model
from travmap.cli import main
from travmap.config import config_from_dict
from travmap.learning.dataset import read_dataset, write_dataset
from travmap.learning.training import dataset_map_resolution_m
from travmap.surface.matrix import FEATURE_COLUMNS


def test_dataset_train_evaluate(tiny_dataset, tiny_dataset_dict, tmp_path, capsys):
    config, table, meta = tiny_dataset
    data = write_dataset(table, meta, tmp_path / "tiny.parquet")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(tiny_dataset_dict))
    model = tmp_path / "m.skops"
    assert main(["train", str(cfg), "--data", str(data), "--out", str(model), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert set(metrics) >= {
        "linear_poly3",
        "tree",
        "svr",
        "svr_T",
        "tree_classifier",
        "svc",
        "deployed",
    }
    assert 0 <= metrics["deployed"]["test"]["interval_coverage"] <= 1
    bundle, info = load_model(model)
    assert info["feature_names"] == list(FEATURE_COLUMNS)
    assert info["data_sha256"] and info["training"]["samples"]["train"] > 0
    assert info["map_resolution_m"] == config_from_dict(tiny_dataset_dict).map.resolution_m
    out = bundle["deployed"].predict_full(table[list(FEATURE_COLUMNS)].to_numpy(float))
    assert np.all((out.lo <= out.s_a + 1e-9) | np.isnan(out.s_a))

    # the in-mission protocol: the latent felt by the later samples, the in-mission SVR beside
    # the deployed one, and the protocol's table in the model's metadata
    felt = table["latent_updates"] > 0
    assert felt.any() and not felt.all()
    assert info["training"]["in_mission_inputs"]["svr+latent"][-2:] == [
        "ln_sq_sub_median",
        "sq_sub_sigma_ln",
    ]
    assert "svr+latent" in bundle
    in_mission = info["in_mission_metrics"]
    assert in_mission["samples"] == (table["split"] == "test").sum()
    assert {"deployed (map only)", "physics + latent", "in-mission"} <= set(
        in_mission["predictors"]
    )
    total = sum(in_mission["bins"][b]["in-mission"]["samples"] for b in ("0-0.5 m", "0.5-1 m"))
    assert total == in_mission["samples"]  # the tiny runs drive under 1 m before their samples

    figures = tmp_path / "figs"
    assert (
        main(["evaluate", str(model), "--data", str(data), "--figures", str(figures), "--json"])
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert result["metrics"]["svr"]["test"]["mse"] >= 0
    assert result["in_mission"]["predictors"] == in_mission["predictors"]
    assert (figures / "fig5_regressors.png").stat().st_size > 10_000
    assert (figures / "fig6_svr_scaled.png").stat().st_size > 5_000

    # every Fig. 5 panel shows the samples of its table row (n and MSE in its title equal the table's)
    from travmap.learning.training import _figure_splits, _split

    present = set(table["split"])
    for name in ("linear_poly3", "tree", "svr", "deployed"):
        for set_name in ("train", "test"):
            _, _, y, _ = _split(table, _figure_splits(name, set_name, present))
            assert len(y) == result["metrics"][name][set_name]["samples"], (name, set_name)

    # piped (not a terminal), the table is printed whole: every cell, no ellipsis
    from travmap.learning.training import metrics_table

    assert main(["evaluate", str(model), "--data", str(data), "--figures", str(figures)]) == 0
    printed = capsys.readouterr().out
    assert "…" not in printed
    lines = printed.splitlines()
    for row in metrics_table(result["metrics"]):
        assert any(all(cell in line for cell in row) for line in lines), row
    from travmap.learning.training import in_mission_table

    assert "in-mission protocol" in printed
    for row in in_mission_table(result["in_mission"]):
        assert any(all(cell in line for cell in row) for line in lines), row

    # a dataset of another map resolution is evaluated, with a warning that names it; one of
    # the model's own resolution warns nothing
    finer = yaml.safe_load(meta["config_yaml"])
    finer["map"]["resolution_m"] = 0.002
    other = write_dataset(table, {**meta, "config_yaml": yaml.safe_dump(finer)},
                          tmp_path / "finer.parquet")  # fmt: skip
    args = ["evaluate", str(model), "--figures", str(figures), "--json", "--data"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # its own resolution: no warning
        assert main([*args, str(data)]) == 0
    with pytest.warns(
        UserWarning, match=rf"{other}: map.resolution_m: .* 5 mm map and this map is 2 mm"
    ):
        assert main([*args, str(other)]) == 0
    capsys.readouterr()


def test_train_on_a_dataset_without_a_test_split_fails_clearly(tiny_dataset, tmp_path, capsys):
    _, table, meta = tiny_dataset
    data = write_dataset(table[table["split"] == "train"], meta, tmp_path / "t.parquet")
    assert (
        main(
            [
                "train",
                "--data",
                str(data),
                "--out",
                str(tmp_path / "m.skops"),
                str(tmp_path / "none.yaml"),
            ]
        )
        == 2
    )
    assert main(["train", str(data), "--data", str(data), "--out", str(tmp_path / "m.skops")]) == 2


def test_evaluate_with_a_corrupt_model_exits_2(tiny_dataset, tmp_path, capsys):
    _, table, meta = tiny_dataset
    data = write_dataset(table, meta, tmp_path / "t.parquet")
    bad = tmp_path / "bad.skops"
    bad.write_bytes(b"PK\x03\x04 broken")
    assert main(["evaluate", str(bad), "--data", str(data)]) == 2
    assert "not a travmap model file" in capsys.readouterr().err


def test_shipped_model_matches_the_shipped_dataset(repo_root):
    bundle, meta = load_model(repo_root / "data" / "models" / "default.skops")
    assert meta["feature_names"] == list(FEATURE_COLUMNS)
    assert (repo_root / "data" / "models" / "default.skops").stat().st_size < 10e6
    import hashlib

    digest = hashlib.sha256(
        (repo_root / "data" / "datasets" / "paper.parquet").read_bytes()
    ).hexdigest()
    assert meta["data_sha256"] == digest
    _, dataset_meta, _ = read_dataset(repo_root / "data" / "datasets" / "paper.parquet")
    assert meta["map_resolution_m"] == dataset_map_resolution_m(dataset_meta) == 0.005


def test_a_datasets_map_resolution_is_the_one_its_recorded_config_says_or_unknown():
    assert dataset_map_resolution_m({"config_yaml": "map:\n  resolution_m: 0.002\n"}) == 0.002
    assert dataset_map_resolution_m({"config_yaml": "dataset: {}\n"}) is None
    assert dataset_map_resolution_m({}) is None


def _physics_rows(rng, runs: int, per_run: int, noise: float = 1.0):
    """In-mission rows of the physics predictor: samples every 7.5 cm from 0.7 m, featured
    0.6 m short of them, felt once 0.1 m is driven, off by noise * scale * N(0, 1)."""
    import pandas as pd

    along = np.tile(0.7 + 0.075 * np.arange(per_run), runs)
    n = len(along)
    predicted = rng.uniform(0.2, 0.6, n)
    sd = rng.uniform(0.01, 0.2, n)
    driven = along - 0.6
    return pd.DataFrame({
        "split": "test", "run": np.repeat(np.arange(runs), per_run),
        "driven_m": driven, "lookahead_at_m": along - driven,
        "latent_updates": np.where(driven >= 0.1, 5.0, 0.0),
        "physics_s_a": predicted, "physics_s_a_sd": sd,
        "s_a": predicted + noise * np.maximum(sd, PHYSICS_SCALE_FLOOR) * rng.normal(size=n),
    })  # fmt: skip


def _prior_rows_and_intervals(seed: int, prior_runs: int, runs: int):
    """A prior from ``prior_runs`` training runs, ``runs`` test runs, their online intervals."""
    from travmap.config import load_config
    from travmap.learning.training import physics_calibration_prior, physics_online_intervals

    rng = np.random.default_rng(seed)
    cfg = load_config(None)
    prior = physics_calibration_prior(_physics_rows(rng, prior_runs, 40).assign(split="train"), cfg)
    rows = _physics_rows(rng, runs, 40)
    return cfg, prior, rows, physics_online_intervals(rows, prior, cfg)


def test_the_physics_online_intervals_cover_at_their_level_and_scale_with_its_spread():
    from travmap.learning.training import physics_online_intervals

    cfg, _, rows, (lo, hi) = _prior_rows_and_intervals(0, 20, 20)
    felt = rows["latent_updates"].to_numpy() > 0
    assert np.isnan(lo[~felt]).all() and np.isfinite(lo[felt]).all()  # unknown until felt
    y = rows["s_a"].to_numpy()
    assert 0.86 <= np.mean((y[felt] >= lo[felt]) & (y[felt] <= hi[felt])) <= 0.94
    width = (hi - lo)[felt]
    sd = np.maximum(rows["physics_s_a_sd"].to_numpy()[felt], PHYSICS_SCALE_FLOOR)
    unclipped = (lo[felt] > 0) & (hi[felt] < 1)
    assert np.corrcoef(width[unclipped], sd[unclipped])[0, 1] > 0.9
    # without a prior, the first warmup_pairs passed samples of a run give no interval
    lo0, _ = physics_online_intervals(rows, None, cfg)
    assert np.isnan(lo0[rows["driven_m"].to_numpy() < 0.075 * cfg.calibration.warmup_pairs]).all()


def test_nothing_measured_after_a_samples_feature_time_reaches_its_interval():
    from travmap.learning.training import physics_online_intervals

    cfg, prior, rows, (lo, hi) = _prior_rows_and_intervals(1, 10, 3)
    late = 25  # a sample of run 1; its label is known only once the robot has passed it
    changed = rows.copy()
    changed.loc[40 + late, "s_a"] += 0.7
    lo2, hi2 = physics_online_intervals(changed, prior, cfg)
    along = rows["driven_m"] + rows["lookahead_at_m"]
    before = (rows["run"] != 1) | (rows["driven_m"] < along[40 + late])
    np.testing.assert_array_equal(lo[before], lo2[before])
    np.testing.assert_array_equal(hi[before], hi2[before])
    assert not np.array_equal(lo[~before], lo2[~before], equal_nan=True)  # and later ones see it


def test_the_physics_predictor_takes_its_share_of_the_felt_s_a_and_older_datasets_have_none():
    import pandas as pd

    from travmap.config import load_config
    from travmap.learning.training import physics_calibration_prior, physics_predicted

    rows = pd.DataFrame({"physics_s_a": [0.2, 0.6, np.nan], "felt_s_a": [0.4, np.nan, 0.5],
                         "physics_s_a_sd": [0.1] * 3, "latent_updates": [3.0, 0.0, 3.0],
                         "s_a": [0.3, 0.5, 0.5], "split": "train"})  # fmt: skip

    def weighted(w: float):
        cfg = load_config(None)
        return cfg.model_copy(update={"latent": cfg.latent.model_copy(update={"felt_weight": w})})

    np.testing.assert_array_equal(physics_predicted(rows, weighted(0.0)), rows["physics_s_a"])
    cfg = weighted(0.5)
    # half of what was felt; nothing felt yet (NaN): the physics alone; no physics: none
    np.testing.assert_allclose(physics_predicted(rows, cfg), [0.3, 0.6, np.nan])
    older = rows.drop(columns="felt_s_a")
    np.testing.assert_array_equal(physics_predicted(older, cfg), rows["physics_s_a"])
    # the training walls' prior pairs are the predictor's as the config has it
    assert physics_calibration_prior(rows, cfg)["predicted"] == [0.3]
