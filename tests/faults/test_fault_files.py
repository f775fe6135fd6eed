"""Bad files as a user meets them through the CLI: configs, logs, model files, a full disk.

Each case: exit code 2, one line naming the file (and the field or value), no traceback, and nothing
written half."""

from __future__ import annotations

import errno
import json
import os
import shutil

import pytest
import yaml

from travmap.cli import main
from travmap.errors import TravmapError


def _fails(capsys, argv, *expected):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for text in expected:
        assert text in err, err
    return err


# ----------------------------------------------------------------------------- configs


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        ("map: {resolution_m: -1}\n", "map.resolution_m"),
        ("map: {resolutoin_m: 0.005}\n", "map.resolutoin_m: unknown key"),
        ("tracker: {stop_p_dropoff: high}\n", "tracker.stop_p_dropoff"),
        ("mission: {waypoints_m: [[0, 0]]}\n", "mission.waypoints_m"),
        ("map: [1, 2\n", "c.yaml:2:1: invalid YAML"),
        ("- just\n- a list\n", "mapping"),
        ("\x00\x01\x02binary", "c.yaml"),
        ("session: {run_name: ../../etc}\n", "session.run_name"),
    ],
)
def test_malformed_configs_name_the_file_and_field(tmp_path, capsys, content, expected):
    path = tmp_path / "c.yaml"
    path.write_bytes(content.encode())
    _fails(capsys, ["run", str(path), "--quiet"], expected)


def test_missing_and_unreadable_configs(tmp_path, capsys):
    _fails(capsys, ["run", str(tmp_path / "none.yaml")], "none.yaml")
    _fails(capsys, ["run", str(tmp_path)], str(tmp_path))  # a folder


# ----------------------------------------------------------------------------- logs


@pytest.mark.parametrize("fraction", [0.15, 0.5, 0.97])
def test_a_truncated_log_replays_up_to_the_cut(recorded, tmp_path, capsys, fraction):
    raw = recorded.log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: int(len(raw) * fraction)])
    assert main(["replay", str(cut), "--out", str(tmp_path / "out"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["mission"]["log_truncated"] is True
    assert report["frames"] < recorded.report["frames"]


def test_a_log_cut_inside_its_header_is_named(recorded, tmp_path, capsys):
    cut = tmp_path / "head.mcap"
    cut.write_bytes(recorded.log.read_bytes()[:30])
    _fails(capsys, ["replay", str(cut)], "head.mcap")


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_corrupt_log_never_crashes_the_replay(recorded, tmp_path, capsys, seed):
    import numpy as np

    raw = bytearray(recorded.log.read_bytes())
    rng = np.random.default_rng(seed)
    start = len(raw) // 4
    for at in rng.integers(start, len(raw), 40):
        raw[at] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(raw))
    code = main(["replay", str(bad), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code in (0, 2) and "Traceback" not in err
    if code == 0:
        report = json.loads((tmp_path / "out" / "report.json").read_text())
        assert report["frames"] <= recorded.report["frames"]
    else:
        assert "bad.mcap" in err


def test_missing_not_mcap_and_foreign_logs(tmp_path, capsys):
    _fails(capsys, ["replay", str(tmp_path / "none.mcap")], "none.mcap: log file not found")
    text = tmp_path / "notes.mcap"
    text.write_text("hello")
    _fails(capsys, ["replay", str(text)], "notes.mcap: not an MCAP file")


# ----------------------------------------------------------------------------- model files


def _run_with_model(tmp_path, mission_dict, model_path):
    cfg = tmp_path / "m.yaml"
    data = {
        **mission_dict,
        "model": {"path": str(model_path)},
        "session": {"output_dir": str(tmp_path)},
    }
    cfg.write_text(yaml.safe_dump(data))
    return ["run", str(cfg), "--quiet"]


def test_missing_corrupt_foreign_and_untrusted_models_stop_the_run(tmp_path, capsys, mission_dict):
    import skops.io as sio

    _fails(capsys, _run_with_model(tmp_path, mission_dict, tmp_path / "no.skops"), "no.skops")
    corrupt = tmp_path / "corrupt.skops"
    corrupt.write_bytes(os.urandom(2000))
    _fails(capsys, _run_with_model(tmp_path, mission_dict, corrupt), "corrupt.skops")
    foreign = tmp_path / "foreign.skops"
    sio.dump({"weights": [1, 2, 3]}, foreign)
    _fails(capsys, _run_with_model(tmp_path, mission_dict, foreign), "foreign.skops")
    untrusted = tmp_path / "untrusted.skops"
    sio.dump({"metadata_json": "{}", "models": {"deployed": Untrusted()}}, untrusted)
    _fails(
        capsys,
        _run_with_model(tmp_path, mission_dict, untrusted),
        "untrusted.skops",
        "untrusted types",
    )
    assert not (tmp_path / "run" / "mission.mcap").exists()  # stopped before the mission started


class Untrusted:
    """A type no travmap model contains."""


# ----------------------------------------------------------------------------- a full disk


class _FullDisk:
    """A file object whose writes fail after ``room`` bytes with ENOSPC, as on a full disk."""

    def __init__(self, inner, room):
        self.inner, self.room = inner, room

    def write(self, data):
        if len(data) > self.room:
            self.inner.write(data[: self.room])
            self.room = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= len(data)
        return self.inner.write(data)

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.inner.close()


def test_a_full_disk_while_saving_keeps_the_old_files_whole(
    recorded, tmp_path, capsys, monkeypatch
):
    import travmap.io.files as files

    out = tmp_path / "out"
    shutil.copytree(recorded.run_dir, out)  # the outputs of an earlier run in the folder
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real_fdopen = os.fdopen
    monkeypatch.setattr(files.os, "fdopen", lambda fd, mode: _FullDisk(real_fdopen(fd, mode), 1000))
    _fails(capsys, ["replay", str(recorded.log), "--out", str(out)], "map.npz", "No space left")
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert after == before  # the previous run's files, whole; no temporary left behind


def test_a_full_disk_while_logging_stops_with_a_message_and_a_readable_log(tmp_path):
    from travmap.io.mcap_log import LogReader, LogWriter

    path = tmp_path / "full.mcap"
    writer = LogWriter(path, {"config_yaml": "{}"}, chunk_bytes=2000)
    for i in range(50):
        writer.write_json(
            "/odometry",
            i * 10**8,
            {"x_m": 0.0, "y_m": i * 0.01, "yaw_rad": 0.0, "distance_m": 0.0},
            "travmap.Odometry",
        )
    writer._file.flush()
    writer._writer._Writer__stream = _FullDisk(writer._file, 0)  # the disk is full from here on
    with pytest.raises(TravmapError, match="full.mcap: cannot write the log .*No space left"):
        for i in range(50, 5000):
            writer.write_json(
                "/odometry",
                i * 10**8,
                {"x_m": 0.0, "y_m": i * 0.01, "yaw_rad": 0.0, "distance_m": 0.0},
                "travmap.Odometry",
            )
        writer.close()
    with pytest.warns(UserWarning, match="truncated"):
        messages = list(LogReader(path).messages())
    assert 20 <= len(messages) < 5000
