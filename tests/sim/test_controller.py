"""The path controller: advisories, look-arounds, and corners taken at a bounded turn rate."""

import math

import numpy as np
import pytest

from travmap.adhesion.advisory import Advisory, AdvisoryKind
from travmap.sim.controller import (
    CORNER_SPEED_FRACTION,
    TRAVEL_TURN_RATE_RAD_S,
    PathController,
)


def test_controller_obeys_stop_and_slow_down_advisories():
    path = np.array([[0.0, 0.0], [0.0, 1.0]])
    kind = {"now": AdvisoryKind.NONE}
    ctrl = PathController(path, 0.05, 0.02, advise=lambda t, pose: Advisory(kind["now"]))
    pose = np.array([0.0, 0.2, math.pi / 2])
    assert ctrl.command(0.0, pose, 0.05)[0] == pytest.approx(0.05)
    kind["now"] = AdvisoryKind.SLOW_DOWN
    assert ctrl.command(0.0, pose, 0.05)[0] == pytest.approx(0.02)
    kind["now"] = AdvisoryKind.STOP
    assert ctrl.command(0.0, pose, 0.05) == (0.0, 0.0, 0.0)


def test_a_robot_held_by_stop_for_the_hold_limit_ends_its_mission_blocked():
    path = np.array([[0.0, 0.0], [0.0, 1.0]])
    kind = {"now": AdvisoryKind.STOP}
    ctrl = PathController(
        path, 0.05, 0.02, advise=lambda t, pose: Advisory(kind["now"]), hold_limit_s=1.0
    )
    pose = np.array([0.0, 0.2, math.pi / 2])
    for _ in range(15):  # 0.75 s held, a break, 0.75 s again: not yet "without a break"
        ctrl.command(0.0, pose, 0.05)
    kind["now"] = AdvisoryKind.SLOW_DOWN
    assert ctrl.command(0.0, pose, 0.05)[0] == pytest.approx(0.02)
    kind["now"] = AdvisoryKind.STOP
    for _ in range(15):
        ctrl.command(0.0, pose, 0.05)
    assert not ctrl.state.finished
    for _ in range(6):
        ctrl.command(0.0, pose, 0.05)
    assert ctrl.state.finished and ctrl.state.blocked
    assert ctrl.command(0.0, pose, 0.05) == (0.0, 0.0, 0.0)
    assert ctrl.state.stopped_s == pytest.approx(0.75 + 1.0, abs=0.051)  # one step either way


def test_controller_turns_on_the_spot_for_a_look():
    path = np.array([[0.0, 0.0], [0.0, 1.0]])
    look = Advisory(AdvisoryKind.LOOK, "look left", look_yaw_rad=math.pi)
    ctrl = PathController(path, 0.05, 0.02, advise=lambda t, pose: look, heading_gain=1.5)
    vx, vy, omega = ctrl.command(0.0, np.array([0.0, 0.2, math.pi / 2]), 0.05)
    assert (vx, vy) == (0.0, 0.0) and omega == pytest.approx(0.5)  # gain x 90 deg, clipped
    vx, vy, omega = ctrl.command(0.0, np.array([0.0, 0.2, math.pi - 0.1]), 0.05)
    assert (vx, vy) == (0.0, 0.0) and omega == pytest.approx(0.15)


def _drive(ctrl: PathController, pose: np.ndarray, dt: float, steps: int) -> list[np.ndarray]:
    """Integrate the commands kinematically (the body follows them exactly); the poses visited."""
    poses = []
    for _ in range(steps):
        vx, vy, omega = ctrl.command(0.0, pose, dt)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        pose = pose + dt * np.array([c * vx - s * vy, s * vx + c * vy, omega])
        poses.append(pose)
        if ctrl.state.finished:
            break
    return poses


def test_a_straight_route_is_driven_at_full_speed_along_it():
    ctrl = PathController(np.array([[0.0, 0.0], [0.0, 1.0]]), 0.05, 0.02)
    vx, vy, omega = ctrl.command(0.0, np.array([0.0, 0.1, math.pi / 2]), 0.05)
    assert (vx, vy, omega) == (pytest.approx(0.05), pytest.approx(0.0, abs=1e-12), 0.0)


@pytest.mark.parametrize("turn_deg", [30.0, 60.0, 90.0, 150.0])
def test_at_a_corner_the_direction_of_travel_turns_at_the_bounded_rate(turn_deg):
    """A corner of ``turn_deg``: the commanded direction of travel never changes faster than
    TRAVEL_TURN_RATE_RAD_S, the robot slows to CORNER_SPEED_FRACTION while it turns, and it
    still reaches the end of the route."""
    a = math.radians(90.0 - turn_deg)
    route = np.array([[0.0, 0.0], [0.0, 0.3], [0.3 * math.cos(a), 0.3 + 0.3 * math.sin(a)]])
    ctrl = PathController(route, 0.05, 0.02, goal_tolerance_m=0.01)
    dt = 0.05
    poses = _drive(ctrl, np.array([0.0, 0.0, math.pi / 2]), dt, 4000)
    assert ctrl.state.finished
    steps = np.diff(np.array(poses)[:, :2], axis=0)
    moving = np.linalg.norm(steps, axis=1) > 1e-9
    heading = np.unwrap(np.arctan2(steps[moving, 1], steps[moving, 0]))
    assert np.max(np.abs(np.diff(heading))) <= TRAVEL_TURN_RATE_RAD_S * dt * 1.01
    speeds = np.linalg.norm(steps, axis=1) / dt
    turning = np.abs(np.diff(np.unwrap(np.arctan2(steps[:, 1], steps[:, 0])))) > 1e-6
    creeping = speeds[1:][turning] <= 0.05 * CORNER_SPEED_FRACTION * 1.01
    assert creeping.sum() >= turn_deg / math.degrees(TRAVEL_TURN_RATE_RAD_S * dt) - 2
    assert (~creeping).sum() <= 1  # only the last, partial step of the turn at full speed
    # the corner is rounded by no more than the creep's turning radius
    assert np.min(np.linalg.norm(np.array(poses)[:, :2] - route[1], axis=1)) < 0.02


def test_a_detour_planned_during_a_detour_never_sends_the_robot_back_to_the_first_one():
    """Mission 29 of the benchmark (seeds 20-39): a second detour was planned on the first one's
    offset leg; the controller then drove the second one to the route's end and turned back to
    the first one's waypoints, off everything the advice had vetted, and slid there."""
    path = np.array([[0.0, 0.0], [0.0, 3.0]])
    ctrl = PathController(path, 0.05, 0.02)
    first = ((0.4, 0.5), (0.4, 1.5), (0.0, 1.8))  # aside, past the hazard, back on the route
    ctrl.advise = lambda t, pose: Advisory(AdvisoryKind.EVADE, "", first)
    ctrl.command(0.0, np.array([0.0, 0.3, math.pi / 2]), 0.05)
    # on the first detour's offset leg, a second hazard: a detour that rejoins beyond the first
    second = ((0.8, 1.2), (0.8, 2.2), (0.0, 2.5))
    ctrl.advise = lambda t, pose: Advisory(AdvisoryKind.EVADE, "", second)
    ctrl.command(0.0, np.array([0.4, 1.0, math.pi / 2]), 0.05)
    np.testing.assert_allclose(ctrl.waypoints, [[0.4, 1.0], *second, [0.0, 3.0]])
    # a detour that rejoins the first one's legs keeps the rest of those legs
    ctrl = PathController(path, 0.05, 0.02)
    ctrl.advise = lambda t, pose: Advisory(AdvisoryKind.EVADE, "", first)
    ctrl.command(0.0, np.array([0.0, 0.3, math.pi / 2]), 0.05)
    inner = ((0.6, 0.8), (0.6, 1.0), (0.4, 1.2))
    ctrl.advise = lambda t, pose: Advisory(AdvisoryKind.EVADE, "", inner)
    ctrl.command(0.0, np.array([0.4, 0.6, math.pi / 2]), 0.05)
    np.testing.assert_allclose(
        ctrl.waypoints, [[0.4, 0.6], *inner, [0.4, 1.5], [0.0, 1.8], [0.0, 3.0]]
    )
