"""The CLI as a user reaches it: exit codes and one-line messages, no tracebacks."""

import json
import subprocess
import sys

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
    assert set(data) >= {"robot", "adhesion", "camera", "map", "georeference", "server"}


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
