"""tools/reproduce_paper.py --seeds: the protocol per dataset seed, and the spread of the test metrics."""

import sys

import pytest
import yaml


@pytest.mark.slow
def test_the_protocol_runs_once_per_seed_and_reports_the_spread(
    load_tool, tiny_dataset_dict, tmp_path, monkeypatch, capsys
):
    tool = load_tool("reproduce_paper")
    config = tmp_path / "tiny.yaml"
    data = {**tiny_dataset_dict["dataset"], "path_length_m": 0.8, "samples_per_run": 16}
    config.write_text(yaml.safe_dump({**tiny_dataset_dict, "dataset": data}))  # five short runs
    out = tmp_path / "paper"
    argv = ["reproduce_paper.py", "--config", str(config), "--out", str(out), "--workers", "0"]
    monkeypatch.setattr(sys, "argv", [*argv, "--seeds", "5,6"])
    tool.main()
    for seed in (5, 6):
        seeded = yaml.safe_load((out / f"seed-{seed}" / "config.yaml").read_text())
        assert seeded["dataset"]["seed"] == seed
        assert (out / f"seed-{seed}" / "model.skops").stat().st_size > 0
    printed = capsys.readouterr().out
    rows = [line.split() for line in printed.splitlines() if line.startswith("deployed")]
    assert {row[1] for row in rows} >= {"mse", "r2", "interval_coverage"}
    mse = next(row for row in rows if row[1] == "mse")
    assert float(mse[2]) != float(mse[3])  # two seeds, two datasets
    monkeypatch.setattr(sys, "argv", [*argv, "--seeds", "5", "--data", str(config)])
    with pytest.raises(SystemExit):
        tool.main()
