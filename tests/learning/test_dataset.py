"""Dataset generation: perceived features, physics labels, reproducible whatever the worker count."""

from __future__ import annotations

import numpy as np
import pytest

from travmap.config import config_from_dict
from travmap.errors import TravmapError
from travmap.learning.dataset import (
    REQUIRED_COLUMNS,
    generate_dataset,
    plan_runs,
    read_dataset,
    run_config,
    write_dataset,
)
from travmap.surface.matrix import FEATURE_COLUMNS


def test_runs_are_planned_from_the_seed_alone(tiny_dataset_dict):
    TINY = tiny_dataset_dict
    config = config_from_dict(TINY)
    a, b = plan_runs(config), plan_runs(config)
    assert a == b and len(a) == 5
    assert [s.split for s in a] == ["train"] * 4 + ["test"]
    other = config_from_dict({**TINY, "dataset": {**TINY["dataset"], "seed": 4}})
    assert plan_runs(other) != a
    reordered = config_from_dict(
        {
            **TINY,
            "dataset": {
                **TINY["dataset"],
                "splits": dict(reversed(TINY["dataset"]["splits"].items())),
            },
        }
    )
    assert sorted(plan_runs(reordered), key=lambda s: (s.split, s.run)) == sorted(
        a, key=lambda s: (s.split, s.run)
    )
    run = run_config(config, a[0])
    assert run.georeference.wall_inclination_deg == a[0].inclination_deg
    assert run.sim.wall.seed == a[0].wall_seed


def test_rows_have_perceived_features_and_physics_labels(tiny_dataset):
    config, table, meta = tiny_dataset
    assert set(REQUIRED_COLUMNS) <= set(table.columns)
    assert set(table["split"]) == {"train", "test"}
    assert table["s_a"].between(0, 1).all()
    # features were taken when the robot was lookahead_m short of the sample (one frame of slack)
    assert (table["lookahead_at_m"] >= config.dataset.lookahead_m - 0.06).all()
    assert (table["lookahead_at_m"] <= config.dataset.lookahead_m + 1e-9).all()
    ok = table["coverage"] >= config.features.min_coverage
    assert np.isfinite(table.loc[ok, list(FEATURE_COLUMNS)].to_numpy(float)).all()
    # the perceived map is noisier than a C0-C3 wall: Sq of a few tenths of a mm at least
    assert (table.loc[ok, "Sq"] > 1e-4).all()
    assert (
        meta["class_counts"]["train"]["safe"]
        + meta["class_counts"]["train"]["risky"]
        + meta["class_counts"]["train"]["drop_off"]
        == (table["split"] == "train").sum()
    )
    assert "self-affine" in meta["splits"]["test"]["generator_settings"]
    # the slide's cause is a label: a sample is stalled exactly where its drive margin is negative
    assert table["stalled"].dtype == bool and np.isfinite(table["drive_margin_n"]).all()
    assert (table["stalled"] == (table["drive_margin_n"] < 0)).all()


def test_file_round_trip_and_missing_columns(tiny_dataset, tmp_path):
    _, table, meta = tiny_dataset
    path = write_dataset(table, meta, tmp_path / "d.parquet")
    back, meta2, digest = read_dataset(path)
    assert (
        back.equals(table) and meta2["class_counts"] == meta["class_counts"] and len(digest) == 64
    )
    write_dataset(table.drop(columns=["Sq", "s_a"]), meta, tmp_path / "bad.parquet")
    with pytest.raises(TravmapError, match="lacks the columns Sq, s_a"):
        read_dataset(tmp_path / "bad.parquet")
    (tmp_path / "junk.parquet").write_text("hello")
    with pytest.raises(TravmapError, match="not a Parquet dataset"):
        read_dataset(tmp_path / "junk.parquet")


def test_bad_layout_is_named(tiny_dataset_dict):
    TINY = tiny_dataset_dict
    config = config_from_dict({"dataset": {**TINY["dataset"], "wall_size_m": [1.3, 1.2]}})
    with pytest.raises(TravmapError, match="dataset.wall_size_m"):
        generate_dataset(config)


@pytest.mark.slow
def test_one_process_and_two_dask_workers_give_the_same_rows(tiny_dataset_dict):
    # two short runs (one a split): each of the two workers makes one
    data = {**tiny_dataset_dict["dataset"], "path_length_m": 0.8, "samples_per_run": 8}
    data["splits"] = {
        "train": {**data["splits"]["train"], "runs": 1},
        "test": data["splits"]["test"],
    }
    config = config_from_dict({**tiny_dataset_dict, "dataset": data})
    here, _ = generate_dataset(config, workers=0)
    two, _ = generate_dataset(config, workers=2)
    assert len(here) == 2 * 8 and set(here["split"]) == {"train", "test"}
    assert two.equals(here)


def test_a_run_whose_robot_cannot_move_ends_at_the_stall_timeout(tiny_dataset_dict):
    from travmap.learning.dataset import simulate_run

    stuck = {
        **tiny_dataset_dict,
        "dataset": {**tiny_dataset_dict["dataset"], "stall_timeout_s": 2.0},
        "sim": {"wheel_torque_nm": 0.01},  # the wheels cannot drive a 45 kg robot up a wall
    }
    config = config_from_dict(stuck)
    spec = next(s for s in plan_runs(config) if s.inclination_deg == 90.0 and s.upward)
    out = simulate_run(config.model_dump(mode="json"), spec)
    summary = out["summary"]
    assert summary["stalled"] and not summary["mission_drop_off"]
    assert 2.0 < summary["sim_time_s"] < 3.0  # not the mission's 1,200 s duration limit
    assert summary["samples_kept"] == 0 and out["rows"]["s_a"].size == 0


def test_runs_are_tethered_so_a_wall_that_throws_the_robot_off_is_still_sampled(
    tiny_dataset_dict,
):
    from travmap.learning.dataset import simulate_run

    config = config_from_dict(tiny_dataset_dict)
    spec = next(s for s in plan_runs(config) if s.inclination_deg == 90.0)
    data = config.model_dump(mode="json")
    data["adhesion"]["subgrid_gap_factor"] = 60.0  # millimetres of sub-grid gap: a hopeless seal
    out = simulate_run(data, spec)
    assert not out["summary"]["mission_drop_off"] and out["summary"]["rope_holds"] > 0
    assert out["summary"]["samples_kept"] == config.dataset.samples_per_run
    assert (out["rows"]["s_a"] == 1.0).all() and out["rows"]["drop_off"].all()
    data["dataset"]["tethered"] = False
    free = simulate_run(data, spec)["summary"]
    assert free["mission_drop_off"] and free["samples_kept"] < config.dataset.samples_per_run


@pytest.mark.slow
def test_in_mission_inputs_use_only_what_was_felt_before_the_feature_time(
    tiny_dataset_dict, monkeypatch
):
    """The same run twice, the second with its pump flow readings five times higher from the
    middle of the run on: the samples whose inputs were taken before then keep every in-mission
    input, those after change; so no later measurement reaches a sample."""
    from travmap.learning import dataset
    from travmap.sim import sensors

    data = {**tiny_dataset_dict, "dataset": {**tiny_dataset_dict["dataset"],
            "wall_size_m": [1.3, 2.7], "path_length_m": 1.6, "samples_per_run": 16}}  # fmt: skip
    config = config_from_dict(data)
    spec = next(s for s in plan_runs(config) if s.inclination_deg == 90.0)
    base = dataset.simulate_run(config.model_dump(mode="json"), spec)["rows"]
    honest = sensors.measure_adhesion
    calls = {"n": 0}
    switch_after = int(7.0 * config.sim.adhesion_rate_hz)  # 7 simulated seconds

    def louder_later(result, geometry, params, noise, rng, flow_rng=None):
        measured = honest(result, geometry, params, noise, rng, flow_rng)
        calls["n"] += 1
        if calls["n"] > switch_after:
            measured.pump_flow_m3_s *= 5.0
        return measured

    monkeypatch.setattr(sensors, "measure_adhesion", louder_later)
    other = dataset.simulate_run(config.model_dump(mode="json"), spec)["rows"]
    assert calls["n"] > switch_after
    np.testing.assert_array_equal(base["sample"], other["sample"])
    order = np.argsort(base["driven_m"], kind="stable")
    changed = np.zeros(len(order), dtype=bool)
    for name in dataset.IN_MISSION_COLUMNS:
        a, b = base[name][order], other[name][order]
        changed |= ~((a == b) | (np.isnan(a) & np.isnan(b)))
    assert changed.any()
    first = int(np.argmax(changed))
    driven = base["driven_m"][order]
    # before the first changed sample nothing changed (by definition); from one update spacing
    # after it, everything has (the louder readings are in every later posterior)
    later = driven > driven[first] + 2 * config.latent.update_spacing_m
    assert changed[later].all()
    assert (base["latent_updates"][order][:first] > 0).any()  # unchanged ones had felt the wall
    for name in FEATURE_COLUMNS[:-2]:  # the map's features never depend on the pump
        np.testing.assert_array_equal(base[name], other[name])
