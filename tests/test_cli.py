"""The CLI as a user reaches it: exit codes and one-line messages, no tracebacks."""

import json
import subprocess
import sys

import pytest
import yaml

from travmap.cli import main


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "travmap.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_version_and_help():
    out = run_cli("--version")
    assert out.returncode == 0 and out.stdout.startswith("travmap ")
    out = run_cli("--help")
    assert out.returncode == 0 and "config" in out.stdout


def test_config_show_prints_full_config(repo_root, capsys):
    assert main(["config", "show", str(repo_root / "configs" / "default.yaml")]) == 0
    data = yaml.safe_load(capsys.readouterr().out)
    assert data["map"]["resolution_m"] == 0.005
    assert data["robot"]["outer_seal_outer_radius_m"] == 0.4  # a default filled in
    assert set(data) >= {"robot", "adhesion", "cameras", "map", "georeference", "server"}


def test_config_schema_is_json(capsys):
    assert main(["config", "schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["additionalProperties"] is False


def test_bad_config_exits_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("map:\n  resolutoin_m: 0.01\n")
    out = run_cli("config", "show", str(bad))
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert f"{bad}: map.resolutoin_m: unknown key" in out.stderr


def test_unknown_command_exits_2():
    out = run_cli("frobnicate")
    assert out.returncode == 2 and "Traceback" not in out.stderr


def test_config_reference_matches_the_committed_docs(repo_root, capsys):
    assert main(["config", "reference"]) == 0
    generated = capsys.readouterr().out
    committed = (repo_root / "docs" / "config-reference.md").read_text()
    assert generated == committed, "docs/config-reference.md is stale: run `make docs`"


def test_public_api_is_reexported():
    import travmap

    for name in travmap.__all__:
        assert getattr(travmap, name) is not None


def test_simulate_command_writes_a_log(tmp_path, capsys):
    cfg = tmp_path / "sim.yaml"
    cfg.write_text(
        "sim:\n  wall: {family: normed, size_m: [1.2, 1.4], origin_m: [-0.6, -0.2], resolution_m: 0.002}\n"
        "  render_resolution_m: 0.006\nmission: {waypoints_m: [[0.0, 0.3], [0.0, 0.5]], speed_m_s: 0.1}\n"
    )
    out = tmp_path / "m.mcap"
    assert main(["simulate", str(cfg), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["finished"] and summary["drop_off"] is None and summary["frames"] >= 2
    assert out.stat().st_size == summary["log_bytes"]


def test_simulate_into_a_missing_folder_fails_clearly(tmp_path):
    out = run_cli("simulate", "/dev/null", "--out", str(tmp_path / "no" / "m.mcap"))
    assert out.returncode == 2 and "does not exist" in out.stderr and "Traceback" not in out.stderr


def _check(tmp_path, capsys, text: str) -> tuple[int, str]:
    path = tmp_path / "c.yaml"
    path.write_text(text)
    code = main(["config", "check", str(path)])
    return code, capsys.readouterr().err


def test_config_check_suggests_the_key_a_typo_meant(tmp_path, capsys):
    code, err = _check(tmp_path, capsys, "map:\n  resolutoin_m: 0.01\n")
    assert code == 2 and "map.resolutoin_m: unknown key" in err
    assert "did you mean 'resolution_m'?" in err
    code, err = _check(tmp_path, capsys, "trakcer: {}\n")
    assert code == 2 and "did you mean 'tracker'?" in err


def test_config_check_refuses_a_key_given_twice(tmp_path, capsys):
    code, err = _check(tmp_path, capsys, "map:\n  resolution_m: 0.005\n  resolution_m: 0.01\n")
    assert (
        code == 2 and "c.yaml:3:3" in err and "'resolution_m' given twice (first at line 2)" in err
    )


def test_config_check_refuses_files_that_do_not_exist(tmp_path, capsys):
    code, err = _check(tmp_path, capsys, "model:\n  path: no/such/model.skops\n")
    assert code == 2 and "model.path: no/such/model.skops: model file not found" in err
    code, err = _check(tmp_path, capsys, "sim:\n  wall:\n    file: nowall.npz\n")
    assert code == 2 and "sim.wall.file: nowall.npz: wall file not found" in err
    code, _ = _check(tmp_path, capsys, "model:\n  path: data/models/default.skops\n")
    assert code == 0  # the shipped model, found in the source tree


def test_removed_keys_are_refused_or_dropped_with_a_warning(tmp_path, capsys):
    code, err = _check(tmp_path, capsys, "session:\n  source: log\n  log_path: x.mcap\n")
    assert code == 2 and "session.source was removed" in err and "travmap replay" in err
    with pytest.warns(FutureWarning, match="session.source was removed"):
        code, _ = _check(tmp_path, capsys, "session:\n  source: sim\n")  # an older log's config
    assert code == 0
    code, err = _check(tmp_path, capsys, "session:\n  wall_cells_per_frame: 300\n")
    assert code == 2 and "session.feature_cells_per_frame" in err
    with pytest.warns(FutureWarning, match="session.wall_cells_per_frame was removed"):
        code, _ = _check(tmp_path, capsys, "session:\n  wall_cells_per_frame: 1500\n")
    assert code == 0


def test_wrong_file_types_get_a_message_not_numpys_pickle_advice(tmp_path, capsys):
    from travmap.errors import TravmapError
    from travmap.traversability import load_grid

    text = tmp_path / "grid.npz"
    text.write_text("hello\n")
    tif = tmp_path / "grid.tif"
    tif.write_bytes(b"II*\x00" + bytes(100))
    for path, kind in ((text, "a text file"), (tif, "a TIFF")):
        with pytest.raises(TravmapError, match=f"not a grid file .*; it is {kind}") as info:
            load_grid(path)
        assert "pickle" not in str(info.value)
        assert main(["serve", str(path)]) == 2
        assert "pickle" not in capsys.readouterr().err


def test_run_out_and_name_are_one_or_the_other(tmp_path, capsys):
    code = main(["run", "configs/default.yaml", "--out", str(tmp_path), "--name", "x"])
    assert code == 2 and "--out and --name" in capsys.readouterr().err


def test_quiet_means_the_same_in_every_command():
    from typer.main import get_command

    from travmap.cli import QUIET_HELP, app

    helps = {
        name: next(p.help for p in cmd.params if p.name == "quiet")
        for name, cmd in get_command(app).commands.items()
        if any(p.name == "quiet" for p in cmd.params)
    }
    assert len(helps) >= 5 and set(helps.values()) == {QUIET_HELP}
