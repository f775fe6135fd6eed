"""What a hazard mission's outcome says beside the run: whether its start holds, false alarms."""

import math

import numpy as np
import pytest

from travmap.config import config_from_dict
from travmap.session.build import advice_dropoff_above
from travmap.session.missions import (
    blind_drop_off_ahead,
    hazard_reach_m,
    hazard_within_lookahead,
    judge_alarm,
    judged_route,
    oracle_coverage,
    start_holds,
    without_hazard_given_blind,
)
from travmap.sim.hazards import Hazard
from travmap.sim.surfaces import LinearDefects, Wall
from travmap.sim.truth import TrueAdhesion

ROUTE = np.array([[0.0, 0.5], [0.0, 1.5]])
FAR_AWAY = Hazard("pit", (5.0, 5.0), 0.01, -0.01)  # a placed hazard that reaches nothing here


def _truly_safe(truth, xy_m, lookahead_m: float) -> bool:
    """judge_alarm's first answer: no fall on ROUTE within the lookahead."""
    c = truth.config
    radius, above = c.robot.outer_seal_outer_radius_m, c.adhesion.score_dropoff_above
    return judge_alarm(truth, (FAR_AWAY,), ROUTE, xy_m, lookahead_m, radius, above)[0]


def _wall(sq_sub_m: float, rough_from_y_m: float = -1.0) -> Wall:
    """A flat 1.4 m x 2.2 m wall at 2 mm whose sub-cell roughness is sq_sub_m above y (m)."""
    res, origin = 0.002, (-0.7, -0.2)
    ny, nx = 1100, 700
    y = origin[1] + (np.arange(ny) + 0.5) * res
    sq_sub = np.where(y[:, None] >= rough_from_y_m, sq_sub_m, 40e-6).repeat(nx, axis=1)
    return Wall(np.zeros((ny, nx)), res, origin, sq_sub.astype(np.float32),
                np.zeros((ny, nx), np.float32), LinearDefects(), family="normed",
                roughness_class="C0")  # fmt: skip


@pytest.fixture(scope="module")
def config():
    return config_from_dict({"georeference": {"wall_inclination_deg": 90.0}})


def test_a_smooth_wall_holds_at_the_start_and_its_route_is_safe(config):
    truth = TrueAdhesion(_wall(40e-6), config)
    assert start_holds(truth, ROUTE, config.adhesion.score_dropoff_above)
    assert _truly_safe(truth, (0.0, 0.5), 0.6)


@pytest.mark.parametrize(
    ("inclination_deg", "on_floors", "holds"),
    [(0.0, False, True), (25.0, False, True), (0.0, True, False), (40.0, False, False)],
)
def test_a_floor_too_rough_for_the_downforce_criterion_still_holds(
    inclination_deg, on_floors, holds
):
    """A 3 mm Sq_sub saturates eq. 1's downforce term (S_A 1) at any inclination; on a floor and
    a 25 deg slope gravity alone holds the robot (0.6 cos >= sin up to 31 deg) and the physics
    finds no drop-off, so the start holds unless the config counts the score there too; at 40
    deg the robot lifts a wheel and cannot climb: a drop-off either way."""
    config = config_from_dict({
        "georeference": {"wall_inclination_deg": inclination_deg},
        "adhesion": {"score_dropoff_where_gravity_holds": on_floors},
    })  # fmt: skip
    truth = TrueAdhesion(_wall(3e-3), config)
    result = truth.at(np.array([[0.0, 0.5, math.pi / 2]]))
    assert result.s_a[0] > config.adhesion.score_dropoff_above
    assert bool(result.drop_off[0]) == (inclination_deg == 40.0)
    assert advice_dropoff_above(config) == (math.inf if holds else 0.99)
    assert start_holds(truth, ROUTE, advice_dropoff_above(config)) == holds


def test_a_start_on_a_wall_too_rough_to_hold_does_not_hold(config):
    truth = TrueAdhesion(_wall(3e-3), config)
    result = truth.at(np.array([[0.0, 0.5, math.pi / 2]]))
    assert result.drop_off[0] or result.s_a[0] > config.adhesion.score_dropoff_above
    assert not start_holds(truth, ROUTE, config.adhesion.score_dropoff_above)
    assert not _truly_safe(truth, (0.0, 0.5), 0.6)


def test_roughness_ahead_makes_the_route_unsafe_but_not_the_start(config):
    truth = TrueAdhesion(_wall(3e-3, rough_from_y_m=1.0), config)
    assert start_holds(truth, ROUTE, config.adhesion.score_dropoff_above)
    assert not _truly_safe(truth, (0.0, 0.5), 1.0)  # the seal all on it at 1.4 m
    assert _truly_safe(truth, (0.0, 0.5), 0.05)  # not within 5 cm


def test_a_hazard_is_within_the_lookahead_where_it_reaches_under_the_seal_on_the_route():
    pit = Hazard("pit", (0.2, 1.2), 0.1, -0.03)
    np.testing.assert_allclose(hazard_reach_m(pit, [[0.2, 1.2], [0.2, 1.5], [0.5, 1.2]]),
                               [0.0, 0.2, 0.2])  # fmt: skip
    # from y = 0.5 the route's last sample within 0.6 m is y = 1.1: 0.2 m aside, 0.1 m from the
    # pit's edge, under a 0.4 m seal
    assert hazard_within_lookahead(pit, ROUTE, (0.0, 0.5), 0.6, 0.4)
    assert not hazard_within_lookahead(pit, ROUTE, (0.0, 0.5), 0.2, 0.4)  # y <= 0.7: 0.42 m off
    assert not hazard_within_lookahead(pit, ROUTE, (0.0, 0.5), 0.6, 0.05)  # a small seal clears it
    joint = Hazard("joint", (0.0, 1.3), 0.5, -0.015, heading_rad=0.0)  # across the route
    assert hazard_reach_m(joint, [[0.4, 1.3]])[0] == pytest.approx(0.0)
    assert hazard_reach_m(joint, [[0.8, 1.3]])[0] == pytest.approx(0.3)
    assert hazard_within_lookahead(joint, ROUTE, (0.0, 0.95), 0.0, 0.4)  # the robot's own seal


def test_an_alarm_is_without_hazard_only_where_neither_the_placed_hazard_nor_the_wall_is_one(
    config,
):
    pit = Hazard("pit", (0.2, 1.2), 0.1, -0.03)
    radius = config.robot.outer_seal_outer_radius_m
    above = config.adhesion.score_dropoff_above
    smooth = TrueAdhesion(_wall(40e-6), config)
    assert judge_alarm(smooth, (pit,), ROUTE, (0.0, 0.5), 0.2, radius, above) == (
        True,
        True,
    )  # 0.42 m short
    # the pit ahead (the mission's hazard; this test wall has no pit carved in it)
    assert judge_alarm(smooth, (pit,), ROUTE, (0.0, 0.5), 0.6, radius, above)[1] is False
    # a wall too rough to hold: an alarm anywhere on it is neither false nor without hazard
    rough = TrueAdhesion(_wall(3e-3), config)
    assert judge_alarm(rough, (pit,), ROUTE, (0.0, 0.5), 0.2, radius, above) == (False, False)
    # on a floor the same roughness is no fall, but the downforce is below its rated minimum
    # (S_A 1, the label's drop-off): truly safe, and still not without hazard
    floor_config = config_from_dict({"georeference": {"wall_inclination_deg": 0.0}})
    floor = TrueAdhesion(_wall(3e-3), floor_config)
    assert floor.at(np.array([[0.0, 0.6, math.pi / 2]])).s_a[0] > above
    assert judge_alarm(floor, (pit,), ROUTE, (0.0, 0.5), 0.2, radius, above) == (True, False)
    # ... as the session's label judges a floor (gravity alone holds: the score alone is no
    # drop-off there), an alarm without hazard
    floor_above = advice_dropoff_above(floor_config)
    assert judge_alarm(floor, (pit,), ROUTE, (0.0, 0.5), 0.2, radius, floor_above) == (True, True)


def test_an_alarm_is_judged_along_the_route_it_judged_and_by_every_hazard(config):
    radius = config.robot.outer_seal_outer_radius_m
    above = config.adhesion.score_dropoff_above
    smooth = TrueAdhesion(_wall(40e-6), config)
    far_pit, near_pit = FAR_AWAY, Hazard("pit", (0.2, 1.2), 0.1, -0.03)
    assert (
        judge_alarm(smooth, (far_pit, near_pit), ROUTE, (0.0, 0.5), 0.6, radius, above)[1] is False
    )
    assert judge_alarm(smooth, (far_pit,), ROUTE, (0.0, 0.5), 0.6, radius, above)[1] is True
    # an alarm on a detour 0.55 m to the left looked along the detour: the pit at x = 0.2 m
    # lies 0.65 m from it (beyond the 0.4 m seal), though under the seal on the plan
    detour = np.array([[-0.55, 0.5], [-0.55, 1.5]])
    alarm = {"x_m": -0.55, "y_m": 0.5, "route_m": detour.tolist()}
    route = judged_route(alarm, ROUTE)
    np.testing.assert_array_equal(route, detour)
    assert judge_alarm(smooth, (near_pit,), route, (-0.55, 0.5), 0.6, radius, above)[1] is True
    # recorded before the advisories carried their route: the plan
    np.testing.assert_array_equal(judged_route({"x_m": 0.0, "y_m": 0.5}, ROUTE), ROUTE)


def test_a_blind_drop_off_is_a_hazard_for_the_alarms_that_looked_at_its_place():
    # ROUTE runs from y 0.5 to 1.5 along x = 0; lookahead 0.3 m, seal 0.2 m
    assert blind_drop_off_ahead(ROUTE, (0.0, 0.6), (0.0, 0.85), 0.3, 0.2)  # 0.25 m ahead
    assert not blind_drop_off_ahead(ROUTE, (0.0, 0.6), (0.0, 1.05), 0.3, 0.2)  # 0.45 m ahead
    assert not blind_drop_off_ahead(ROUTE, (0.0, 0.6), (0.3, 0.85), 0.3, 0.2)  # 0.3 m aside
    assert blind_drop_off_ahead(ROUTE, (0.0, 0.9), (0.0, 0.75), 0.3, 0.2)  # under its own seal
    assert not blind_drop_off_ahead(ROUTE, (0.0, 0.9), (0.0, 0.65), 0.3, 0.2)  # behind it
    records = [
        {"x_m": 0.0, "y_m": 0.6, "without_hazard": True},
        {"x_m": 0.0, "y_m": 1.2, "without_hazard": True},
        {"x_m": 0.0, "y_m": 0.7, "without_hazard": False},  # judged with hazard: stays so
    ]
    drop = {"pose": [0.0, 0.8, 1.57], "symptom": "slid", "causes": []}
    assert without_hazard_given_blind(records, drop, ROUTE, 0.3, 0.2) == 1
    assert without_hazard_given_blind(records, None, ROUTE, 0.3, 0.2) == 2
    # the first alarm was on a detour 0.3 m aside: the blind run's place is not ahead on it
    records[0]["route_m"] = [[0.3, 0.6], [0.3, 1.5]]
    records[0]["x_m"] = 0.3
    assert without_hazard_given_blind(records, drop, ROUTE, 0.3, 0.2) == 2


def test_an_advised_session_never_lets_go_of_the_rope_where_the_start_cannot_hold(
    repo_root, tmp_path
):
    """The real advice decides the release: on a wall whose seal cannot hold anywhere, the tracker
    measures the drop-off state on the rope, the advice is a STOP, and the robot is never let go
    (the run ends blocked after hold_limit_s, no drop-off). The same start driven blind drops off:
    tests/sim/test_mission.py."""
    import yaml

    from travmap.session.commands import run_session

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["model"]["path"] = str(repo_root / "data" / "models" / "default.skops")
    data["map"].update(size_m=[1.4, 2.2], origin_m=[-0.7, -0.2])
    data["sim"]["wall"].update(size_m=[1.4, 2.2], origin_m=[-0.7, -0.2])
    data["mission"].update(waypoints_m=ROUTE.tolist(), hold_limit_s=3.0)
    data["session"] = {"output_dir": str(tmp_path), "run_name": "held", "advisories": True}
    report = run_session(config_from_dict(data, "rope test"), tmp_path / "held", wall=_wall(3e-3))
    held = report["mission"]
    assert held["released_at_s"] is None and held["drop_off"] is None and held["blocked"]
    assert held["rope_holds"] > 0  # the rope caught what would have been drop-offs
    assert any("drop-off state under the seal" in a["reason"] for a in report["advisories"])


def test_the_oracle_covers_a_smooth_route_and_stops_where_the_wall_cannot_hold(config):
    above = config.adhesion.score_dropoff_above
    smooth = oracle_coverage(TrueAdhesion(_wall(40e-6), config), ROUTE, above, 0.1, 2, 0.2)
    assert smooth.label == smooth.fall == smooth.straight == smooth.label_corridor == 1.0
    assert smooth.goal_label and smooth.goal_fall
    # rough from y = 1.0 across the whole wall, no way round on a wall 1.4 m wide: the first
    # 5 cm hold, the seal all on the rough part (y = 1.4, 0.9 of the route) does not; a centre
    # that holds at every heading holds along the route, so the oracle's detours gain at most
    # its own spacing over driving straight
    rough = oracle_coverage(TrueAdhesion(_wall(3e-3, rough_from_y_m=1.0), config), ROUTE, above,
                            0.1, 2)  # fmt: skip
    assert not rough.goal_label and not rough.goal_fall
    assert 0.05 <= rough.label <= rough.straight + 0.1 and rough.straight < 0.9
    assert rough.label <= rough.fall < 0.9  # what holds by the label holds by the fall
    start_rough = oracle_coverage(TrueAdhesion(_wall(3e-3), config), ROUTE, above, 0.1, 2)
    assert start_rough.label == 0.0 and start_rough.straight == 0.0


def test_an_alarm_given_while_the_seal_itself_fails_is_not_without_hazard(config):
    """The route's poses head along the route; a robot turning onto a detour is not, and what
    its seal met then (the log's truth) counts: a fall is neither a false alarm nor without
    hazard, a label drop-off (S_A 1) is not without hazard, a risky S_A 0.9 changes nothing."""
    radius = config.robot.outer_seal_outer_radius_m
    above = config.adhesion.score_dropoff_above
    smooth = TrueAdhesion(_wall(40e-6), config)
    args = (smooth, (FAR_AWAY,), ROUTE, (0.0, 0.5), 0.6, radius, above)
    assert judge_alarm(*args) == (True, True)
    assert judge_alarm(*args, {"s_a": 0.9, "drop_off": False}) == (True, True)
    assert judge_alarm(*args, {"s_a": 1.0, "drop_off": False}) == (True, False)
    assert judge_alarm(*args, {"s_a": 0.3, "drop_off": True}) == (False, False)
    # where gravity alone holds, S_A 1 under the seal is no drop-off: still without hazard
    assert judge_alarm(*args[:-1], math.inf, {"s_a": 1.0, "drop_off": False}) == (True, True)


def test_the_truth_under_the_seal_is_the_logs_latest_at_or_before_each_time(tmp_path):
    from travmap.io import topics
    from travmap.io.mcap_log import LogWriter
    from travmap.session.missions import truth_under_seal

    path = tmp_path / "m.mcap"
    with LogWriter(path, {"format_version": "1", "config_yaml": "{}"}) as log:
        for k, s_a in enumerate([0.3, 0.95, 1.0]):
            message = {"s_a": s_a, "fz_n": 1200.0, "x_f_m": 0.0, "y_f_m": 0.0, "drop_off": False,
                       "causes": [], "u_chamber_pa": [0.0], "flags": {}}  # fmt: skip
            log.write_json(topics.TRUTH_ADHESION, int(round((k + 1) * 0.05e9)), message,
                           topics.SCHEMAS[topics.TRUTH_ADHESION])  # fmt: skip
    got = truth_under_seal(path, [0.01, 0.05, 0.12, 0.15, 9.0])
    assert got[0] is None
    assert [g["s_a"] for g in got[1:]] == [0.3, 0.95, 1.0, 1.0]
