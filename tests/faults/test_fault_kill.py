"""A run killed with SIGKILL part-way: the log it leaves replays, and no output file is half-written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

from travmap.cli import main


@pytest.mark.slow
def test_a_run_killed_with_sigkill_leaves_a_log_that_replays(tmp_path, capsys, mission_dict):
    cfg = tmp_path / "c.yaml"
    data = {**mission_dict, "session": {"output_dir": str(tmp_path), "run_name": "killed"}}
    cfg.write_text(yaml.safe_dump(data))
    run_dir = tmp_path / "killed"
    log = run_dir / "mission.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "travmap.cli", "run", str(cfg), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 300
        while not (log.exists() and log.stat().st_size > 3_000_000):  # a few chunks in
            assert proc.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL

    # what it left: the log so far, no final map or grid file (those are written at the end)
    finals = {"map.npz", "map.tif", "grid.npz", "grid.tif", "report.json"}
    assert not finals & {p.name for p in run_dir.iterdir()}

    out = tmp_path / "replayed"
    assert main(["replay", str(log), "--out", str(out), "--json"]) == 0, capsys.readouterr().err
    report = json.loads(capsys.readouterr().out)
    assert report["mission"]["log_truncated"] is True
    assert report["frames"] > 5
    for name in finals:
        assert (out / name).stat().st_size > 0
    assert not list(out.glob(".*.tmp"))
