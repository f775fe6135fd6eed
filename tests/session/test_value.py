"""The value of the system, over several hazard layouts: a blind run drops off, an advised run does
not, with margin, and still covers the path, going round the hazard.

Each scenario is the default config's realistic C1 wall (of its own seed), 2 m x 4 m, a 2.6 m
route up it and one 40 mm lump or pit, 0.15 m in radius, 0.12-0.15 m beside the route. The first
is also run with the start pose moved by 1 mm and 1 deg and with the lump 1 cm elsewhere, so that
no single trajectory decides the outcome. Every assertion holds with margin: drop-off or not is
decided far from the edge (the advised robot's true S_A stays below 0.9; the blind robot's
reaches 1, or it slides on the hazard), and the advised robot covers at least 80 % of the path.

A blind run is the simulator alone: with ``session.advisories`` off a session only watches
(tests/session/test_commands.py checks that the robot drives the same either way). Each mission
is its own pytest-xdist work unit, so the missions share the cores.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from travmap.config import config_from_dict
from travmap.session import run_session
from travmap.sim.defects import add_pits
from travmap.sim.mission import run_mission
from travmap.sim.surfaces import wall_from_config

# name: (wall seed, hazard centre (x, y) m, height m (+ lump, - pit))
SCENARIOS = {
    "lump right, wall 7": (7, (0.15, 1.6), 0.04),
    "lump left, wall 8": (8, (-0.15, 1.7), 0.04),
    "pit right, wall 9": (9, (0.12, 1.5), -0.04),
}
VARIANTS = {
    "as planned": {},
    "start moved 1 mm and 1 deg": {"start_offset_m": [0.001, 0.0], "start_yaw_offset_deg": 1.0},
    "lump 1 cm away": {"hazard_shift_m": (0.01, 0.0)},
}
SAFE_WITH_MARGIN_S_A = 0.9  # the advised robot's true S_A stays below this (drop-off is 0.99)
_RUNS: dict[tuple[str, str, bool], dict] = {}


def _run(repo_root, tmp_path_factory, scenario: str, variant: str, advised: bool) -> dict:
    """The report of one run (cached per process), with the true S_A along the driven path."""
    key = (scenario, variant, advised)
    if key in _RUNS:
        return _RUNS[key]
    seed, centre, height = SCENARIOS[scenario]
    change = dict(VARIANTS[variant])
    shift = np.asarray(change.pop("hazard_shift_m", (0.0, 0.0)))
    out = tmp_path_factory.mktemp("value")
    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["session"] = {"output_dir": str(out), "run_name": "run", "advisories": advised}
    data["map"]["size_m"] = data["sim"]["wall"]["size_m"] = [2.0, 4.0]
    data["sim"]["wall"]["seed"] = seed
    data["mission"].update(waypoints_m=[[0.0, 0.4], [0.0, 3.0]], **change)
    config = config_from_dict(data)
    wall = wall_from_config(config.sim.wall)
    add_pits(wall.heights_m, wall.resolution_m, wall.origin_m,
             np.array([np.asarray(centre) + shift]), np.array([0.15]), np.array([-height]))  # fmt: skip
    true: list[float] = []
    if advised:
        sessions = []
        report = run_session(config, out / "run", wall=wall, on_session=sessions.append)
        true = [e["true_s_a"] for e in sessions[0].record.timeline if e["true_s_a"] is not None]
    else:

        def truth(topic: str, _t: float, data: dict) -> None:
            if topic == "/truth/adhesion" and data.get("s_a") is not None:
                true.append(data["s_a"])

        report = {"mission": run_mission(config, wall=wall, on_message=truth).as_dict()}
    report["true_s_a_max"] = max(true)
    _RUNS[key] = report
    return report


def _unit(scenario: str, variant: str, advised: bool):
    """One pytest-xdist work unit per simulated mission (its tests share the cached run)."""
    return pytest.mark.xdist_group(
        f"value: {scenario}, {variant}, {'advised' if advised else 'blind'}"
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    "scenario", [pytest.param(s, marks=_unit(s, "as planned", False)) for s in SCENARIOS]
)
def test_a_blind_run_drops_off(repo_root, tmp_path_factory, scenario):
    blind = _run(repo_root, tmp_path_factory, scenario, "as planned", advised=False)
    drop = blind["mission"]["drop_off"]
    assert drop is not None, scenario
    # the hazard is real: the seal's adhesion fails there, or the robot stalls and slides on it
    # (a wheel at a 40 mm lump's flank that the others cannot push it over: the drive margin
    # negative, the cause named "stall"; with every margin positive it would be "locomotion")
    assert blind["true_s_a_max"] >= 0.99 or "stall" in drop["causes"], drop


# Every layout as planned, the first also under each perturbation: one work unit per mission.
ADVISED_RUNS = [
    pytest.param(s, v, marks=_unit(s, v, True))
    for s, v in [("lump right, wall 7", v) for v in VARIANTS]
    + [("lump left, wall 8", "as planned"), ("pit right, wall 9", "as planned")]
]


@pytest.mark.slow
@pytest.mark.parametrize(("scenario", "variant"), ADVISED_RUNS)
def test_an_advised_run_never_drops_off_and_keeps_clear_of_the_hazard(
    repo_root, tmp_path_factory, scenario, variant
):
    advised = _run(repo_root, tmp_path_factory, scenario, variant, advised=True)
    assert advised["mission"]["drop_off"] is None, (scenario, variant, advised["mission"])
    assert advised["true_s_a_max"] < SAFE_WITH_MARGIN_S_A, (scenario, variant)


@pytest.mark.slow
@pytest.mark.parametrize(("scenario", "variant"), ADVISED_RUNS)
def test_an_advised_run_detours_and_covers_the_path(repo_root, tmp_path_factory, scenario, variant):
    report = _run(repo_root, tmp_path_factory, scenario, variant, advised=True)
    mission = report["mission"]
    assert mission["covered_m"] >= 0.8 * mission["planned_m"], (scenario, variant, mission)
    assert mission["detours"] >= 1
    # it went round the hazard (whether it had to turn and look first depends on what the
    # camera had already mapped beside the path)
    assert "evade" in [a["kind"] for a in report["advisories"]]
