"""The README as a newcomer follows it: every Python block runs, every shell command and every
command of its tables exists with the options it shows."""

from __future__ import annotations

import contextlib
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BIN = Path(sys.executable).parent


def _blocks(language: str) -> list[str]:
    """The code blocks of a language, also those indented in a list item (dedented)."""
    import textwrap

    found = re.findall(rf"^( *)```{language}\n(.*?)^\1```", README.read_text(), flags=re.M | re.S)
    return [textwrap.dedent(body) for _, body in found]


def _check_ros2_record(words: list[str]) -> None:
    """``ros2 bag record`` (ROS is not installed here): it records the ros2 section's topics."""
    from travmap.config import Config

    names = Config().ros2
    assert words[:3] == ["ros2", "bag", "record"] and "mcap" in words
    recorded = {w for w in words if w.startswith("/")}
    defaults = {v for k, v in names.model_dump().items() if k.endswith("_topic")}
    assert recorded - {"/tf_static"} <= defaults, recorded - defaults
    assert {names.depth_topic, names.depth_info_topic, names.odometry_topic} <= recorded


def _help(command: list[str]) -> str:
    exe = BIN / command[0]
    result = subprocess.run(
        [str(exe) if exe.exists() else command[0], *command[1:], "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "COLUMNS": "200"},
    )
    assert result.returncode == 0, (command, result.stderr[-500:])
    return result.stdout


def _check_command(words: list[str], makefile: str) -> None:
    """A command exists and takes every --option shown."""
    if words[0] == "ros2":
        _check_ros2_record(words)
        return
    if words[0] == "make":
        for target in words[1:]:
            assert re.search(rf"^{re.escape(target)}:", makefile, flags=re.M), f"make {target}"
        return
    subcommand = [w for w in words[1:] if not w.startswith("-") and w.isidentifier()][:2]
    helps = _help([words[0], *subcommand[:1]])
    if len(subcommand) > 1 and re.search(rf"^[\s│]+{subcommand[1]}\b", helps, flags=re.M):
        helps = _help([words[0], *subcommand])  # a command group (travmap config check)
    for option in (w.split("=")[0] for w in words if w.startswith("--")):
        assert option in helps, f"{' '.join(words)}: {option} is not in its --help"


def test_python_blocks_exist():
    assert len(_blocks("python")) >= 2


@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_every_python_block_runs(index, tmp_path):
    from server_app import make_grid

    from travmap.traversability import save_grid

    code = _blocks("python")[index]
    env = dict(os.environ)
    with contextlib.ExitStack() as stack:
        if "TRAVMAP_URL" in code:  # the client block: a real `travmap serve` of a saved grid
            from server_app import Serving

            grid = save_grid(make_grid(), tmp_path / "grid.npz")
            env["TRAVMAP_URL"] = stack.enter_context(Serving(grid)).url
        script = tmp_path / "block.py"
        script.write_text(code)
        result = subprocess.run(
            [sys.executable, str(script)],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=600,
            env=env,
        )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip()  # every block prints what it shows


def test_every_shell_command_exists_with_its_options():
    makefile = (README.parent / "Makefile").read_text()
    commands = 0
    for block in _blocks("sh"):
        for line in block.splitlines():
            line = line.split("#")[0].strip()
            if line:
                _check_command(shlex.split(line), makefile)
                commands += 1
    assert commands >= 7


def test_every_command_in_the_tables_exists_with_its_options():
    makefile = (README.parent / "Makefile").read_text()
    rows = re.findall(r"^\| `((?:travmap|tools/)[^`]*)` \|", README.read_text(), flags=re.M)
    assert len(rows) >= 20
    for row in rows:
        words = [w for w in re.sub(r"[\[\]|]", " ", row).split() if w]
        if words[0].startswith("tools/"):
            script = README.parent / words[0]
            assert script.is_file(), words[0]
            helps = subprocess.run(
                [sys.executable, str(script), "--help"], capture_output=True, text=True, timeout=120
            )
            assert helps.returncode == 0, (words[0], helps.stderr[-500:])
            for option in (w.split("=")[0] for w in words if w.startswith("--")):
                assert option in helps.stdout, f"{row}: {option}"
        elif words[1:] == ["--version"]:
            _help(["travmap"])
        else:
            _check_command(words, makefile)


@pytest.mark.parametrize("index", range(len(_blocks("yaml"))))
def test_every_yaml_block_is_a_valid_config(index):
    import yaml

    from travmap.config import config_from_dict

    config_from_dict(yaml.safe_load(_blocks("yaml")[index]), f"README yaml block {index}")
