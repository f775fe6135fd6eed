"""``travmap run`` with advisories off: the session watches and the robot drives as it would alone."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from travmap.config import config_from_dict
from travmap.session import run_session
from travmap.sim.mission import run_mission

WATCHED = ("/odometry", "/adhesion/measured", "/truth/adhesion")


@pytest.mark.slow
def test_with_advisories_off_the_robot_drives_as_the_simulator_alone_drives_it(repo_root, tmp_path):
    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["session"] = {"output_dir": str(tmp_path), "run_name": "run", "advisories": False}
    data["map"]["size_m"] = data["sim"]["wall"]["size_m"] = [1.2, 1.6]
    data["map"]["origin_m"] = data["sim"]["wall"]["origin_m"] = [-0.6, -0.2]
    data["mission"]["waypoints_m"] = [[0.0, 0.3], [0.0, 0.6]]
    config = config_from_dict(data)

    alone: list[tuple[str, float, dict]] = []
    summary = run_mission(
        config, on_message=lambda *m: alone.append(m) if m[0] in WATCHED else None
    )

    watched: list[tuple[str, float, dict]] = []

    def watch(session) -> None:
        inner = session.on_message

        def on_message(topic, t, message):
            if topic in WATCHED:
                watched.append((topic, t, message))
            inner(topic, t, message)

        session.on_message = on_message

    report = run_session(config, tmp_path / "run", on_session=watch)
    assert report["mission"]["frames"] > 5 and report["mission"]["covered_m"] > 0.25
    assert report["mission"]["covered_m"] == summary.covered_m
    assert len(watched) == len(alone) > 100
    for (topic_a, t_a, a), (topic_b, t_b, b) in zip(alone, watched, strict=True):
        assert (topic_a, t_a) == (topic_b, t_b)
        assert yaml.safe_dump(a) == yaml.safe_dump(b), topic_a  # the same numbers, bit for bit
    y_m = np.array([m["y_m"] for topic, _, m in alone if topic == "/odometry"])
    assert np.ptp(y_m) > 0.25  # it drove up the wall
