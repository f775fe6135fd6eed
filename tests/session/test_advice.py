"""The advisory policy: look-arounds, detours through mapped safe cells, and its decisions."""

import math

import numpy as np

from travmap.adhesion.advisory import AdvisoryKind
from travmap.adhesion.tracker import AdhesionTracker
from travmap.config import TrackerConfig
from travmap.session.advice import AdvicePolicy
from travmap.traversability import TraversabilityGrid


def test_a_look_around_faces_left_right_and_back_holding_each_for_its_frames():
    import math

    from travmap.frames import angle_difference_rad
    from travmap.session.advice import LOOK_FRAMES, LOOK_TOLERANCE_RAD, LookAround

    headings = [math.pi, 0.0, math.pi / 2]  # left of, right of and back along a path going +y
    look = LookAround(list(headings))
    asked, facing = [], []
    yaw, frame = math.pi / 2, 0
    while (target := look.heading(yaw, frame)) is not None:
        error = angle_difference_rad(target, yaw)
        asked.append(target)
        facing.append(abs(error))
        yaw += max(-0.3, min(0.3, error))  # the controller turns 0.3 rad per frame toward it
        frame += 1
        assert frame < 100
    assert list(dict.fromkeys(asked)) == headings  # in order, each once
    for target in headings:
        held = [f <= LOOK_TOLERANCE_RAD for a, f in zip(asked, facing, strict=True) if a == target]
        assert sum(held) == LOOK_FRAMES, target  # faced for LOOK_FRAMES frames, then the next
        assert not any(held[:-LOOK_FRAMES])  # before: turning
    assert abs(yaw - math.pi / 2) <= LOOK_TOLERANCE_RAD
    assert LookAround([0.0]).heading(0.99 * LOOK_TOLERANCE_RAD, 5) == 0.0


def _grid(p_dropoff: np.ndarray, res: float = 0.02, origin=(-1.0, 0.0)) -> TraversabilityGrid:
    s_a = np.where(np.isnan(p_dropoff), np.nan, np.where(p_dropoff > 0.5, 1.0, 0.3))
    return TraversabilityGrid.from_layers(res, origin, s_a, s_a - 0.1, s_a + 0.1, p_dropoff)


def _policy() -> AdvicePolicy:
    return AdvicePolicy(TrackerConfig(), 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))


def test_a_drop_off_patch_on_the_route_gets_a_detour_through_known_safe_cells():
    """Route up x = 0; drop-off cells in a disc of 0.15 m at (0.1, 1.5): the policy evades with a
    detour whose waypoints all lie on known cells of P(drop-off) below the stop threshold, on the
    side away from the hazard."""
    ny, nx = 200, 100  # 4 m x 2 m at 2 cm
    yy, xx = np.mgrid[0:ny, 0:nx]
    x, y = -1.0 + (xx + 0.5) * 0.02, (yy + 0.5) * 0.02
    p = np.where(np.hypot(x - 0.1, y - 1.5) < 0.15, 1.0, 0.0)
    grid = _grid(p)
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    tracker = AdhesionTracker(TrackerConfig())
    advice = _policy().decide(route, np.array([0.0, 1.0, math.pi / 2]), grid, tracker, frame=10)
    assert advice.advisory.kind == AdvisoryKind.EVADE
    assert advice.detour is not None and advice.detour.detour_m
    points = np.array(advice.detour.detour_m)
    assert points[0, 0] < 0  # around the hazard on its far side
    answers = grid.query_points(points)
    assert answers.known.all() and (answers.p_dropoff <= TrackerConfig().stop_p_dropoff).all()
    np.testing.assert_allclose(advice.route[0], [0.0, 1.0])  # the new route starts at the robot


def test_an_unmapped_route_ahead_slows_the_robot_down_never_gives_the_all_clear():
    grid = _grid(np.full((200, 100), np.nan))
    tracker = AdhesionTracker(TrackerConfig())
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    advice = _policy().decide(route, np.array([0.0, 1.0, math.pi / 2]), grid, tracker, frame=0)
    assert advice.advisory.kind == AdvisoryKind.SLOW_DOWN and advice.detour is None
