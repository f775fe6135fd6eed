"""The advisory policy: look-arounds, detours through mapped safe cells, and its decisions."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.adhesion.advisory import AdvisoryKind
from travmap.adhesion.tracker import AdhesionTracker
from travmap.config import TrackerConfig
from travmap.session.advice import DETOUR_RUN_IN_M, STOP_HYSTERESIS_M, AdvicePolicy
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


def test_a_detour_plan_takes_the_first_of_its_lines_nearest_offset_first_that_holds():
    """The detours a plan tries alternate sides at growing offsets (+0.1, -0.1, +0.2, ... m,
    within half the corridor), each a path from one step beyond the robot through the run-in,
    the hazard's side and the rejoin; the plan is the first of them that holds. A hazard
    centred left of the route (x = -0.1 m, radius 0.15 m) blocks the small offsets on its
    side; the first offset on the other passes it."""
    ny, nx = 200, 100
    yy, xx = np.mgrid[0:ny, 0:nx]
    x, y = -1.0 + (xx + 0.5) * 0.02, (yy + 0.5) * 0.02
    grid = _grid(np.where(np.hypot(x + 0.1, y - 1.5) < 0.15, 1.0, 0.0))
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    pose = np.array([0.0, 1.0, math.pi / 2])
    policy = _policy()
    lines, distance = policy.detour_lines(route, pose, grid)
    assert [line.offset_m for line in lines] == pytest.approx([0.1, -0.1, 0.2, -0.2, 0.3, -0.3,
                                                              0.4, -0.4, 0.5, -0.5])  # fmt: skip
    assert distance == pytest.approx(1.5 - np.sqrt(0.15**2 - 0.1**2) - 1.0, abs=0.03)
    for line in lines:
        steps = np.hypot(*np.diff(np.vstack([pose[:2], line.points_m]), axis=0).T)
        # a cell apart along the path, or less across a corner; none further (no cell skipped)
        assert np.all(steps[:-1] > 0.5 * grid.resolution_m)
        assert np.all(steps < grid.resolution_m + 1e-9)
        assert line.near.sum() == int(TrackerConfig().lookahead_m / grid.resolution_m + 1e-9)
        assert line.near[: line.near.sum()].all()  # the lookahead is the path's first part
    holds = [policy.detour_holds(grid, ln) for ln in lines]
    waypoints, planned_distance = policy.plan_detour(route, pose, grid)
    assert planned_distance == distance
    assert waypoints == list(lines[holds.index(True)].waypoints)
    assert holds[:2] == [False, True]  # through the disc on its side, past it on the other
    assert policy.detour_lines(route, pose, _grid(np.zeros((ny, nx))))[0] == []


def test_a_detour_goes_aside_across_the_route_where_the_hazard_lies_not_across_a_crossing_leg():
    """On a route an earlier detour spliced, whose first leg crosses over (0, 1.0) -> (0.3, 1.05)
    before it runs up x = 0.3, a hazard on the up-leg (disc of 0.1 m at (0.3, 1.2)) puts the
    run-in on the crossing leg. Each line's side leg is shifted across the up-leg (by -offset in
    x, y kept): the crossing leg's own normal would shift its start along the route instead
    (by 0.99 x offset in y), back behind the robot or into the hazard."""
    ny, nx = 200, 100
    yy, xx = np.mgrid[0:ny, 0:nx]
    x, y = -1.0 + (xx + 0.5) * 0.02, (yy + 0.5) * 0.02
    grid = _grid(np.where(np.hypot(x - 0.3, y - 1.2) < 0.1, 1.0, 0.0))
    route = np.array([[0.0, 1.0], [0.3, 1.05], [0.3, 3.0]])
    pose = np.array([0.0, 1.0, math.atan2(0.05, 0.3)])
    lines, distance = _policy().detour_lines(route, pose, grid)
    assert distance - DETOUR_RUN_IN_M < np.hypot(0.3, 0.05)  # the run-in is on the crossing leg
    assert len(lines) >= 6
    for line in lines:
        (ax, ay, _), (bx, by, _), _ = line.waypoints
        assert 1.0 <= ay <= 1.05  # on the crossing leg's span of y: not moved along the route
        run_in_x = ay / 0.05 * 0.3 - 6.0  # the crossing leg's x at that y
        assert ax == pytest.approx(run_in_x - line.offset_m, abs=1e-9)
        assert bx == pytest.approx(0.3 - line.offset_m, abs=1e-9)
        assert by > 1.2 + 0.1  # past the hazard


def test_with_the_mission_plan_a_detour_is_laid_beside_the_plan_and_rejoins_it():
    """The robot backed away to (0, 1.0), behind the first leg of an earlier detour's route
    (0, 1.1) -> (0.3, 1.15) -> (0.3, 2.4) -> (0, 2.6) -> (0, 3); the mission's plan runs up
    x = 0. A hazard on that route's up-leg (disc of 0.1 m at (0.3, 1.4)): with the plan, every
    line's side leg runs up x = -offset beside the plan over the hazard's span, and it
    rejoins the plan; the route the advice hands over is the plan's after the rejoin."""
    ny, nx = 200, 100
    yy, xx = np.mgrid[0:ny, 0:nx]
    x, y = -1.0 + (xx + 0.5) * 0.02, (yy + 0.5) * 0.02
    grid = _grid(np.where(np.hypot(x - 0.3, y - 1.4) < 0.1, 1.0, 0.0))
    plan = np.array([[0.0, 0.4], [0.0, 3.0]])
    route = np.array([[0.0, 1.1], [0.3, 1.15], [0.3, 2.4], [0.0, 2.6], [0.0, 3.0]])
    pose = np.array([0.0, 1.0, math.pi / 2])
    policy = _policy()
    lines, distance = policy.detour_lines(route, pose, grid, plan)
    assert 0 < distance < 1.0 and len(lines) >= 6
    for line in lines:
        (ax, ay, _), (bx, by, _), (rx, ry, _) = line.waypoints
        assert ax == pytest.approx(-line.offset_m) and bx == pytest.approx(-line.offset_m)
        assert 1.0 < ay < 1.4 - 0.1 < 1.4 + 0.1 < by < ry and rx == pytest.approx(0.0)
    tracker = AdhesionTracker(TrackerConfig())
    advice = policy.decide(route, pose, grid, tracker, frame=10, plan=plan)
    assert advice.advisory.kind == AdvisoryKind.EVADE and advice.route is not None
    (ax, _), _, (rx, ry) = advice.detour.detour_m
    assert rx == pytest.approx(0.0)  # rejoins the plan, then follows it to its end
    np.testing.assert_allclose(advice.route[-2:], [[0.0, ry], [0.0, 3.0]], atol=1e-9)
    np.testing.assert_allclose(advice.route[0], pose[:2])
    # the first line that holds: +0.1 m, left of the plan, 0.4 m from the hazard at its right
    assert ax == pytest.approx(-0.1)


def test_a_flagged_cell_under_the_robot_with_the_route_ahead_safe_is_no_alarm():
    """The robot stands on a cell the map model flags, everything ahead is safe: no EVADE (the
    detour planner checks from the first step, so each tick planned a new detour round the
    robot's own place), while a flagged cell one step ahead is an alarm."""
    p = np.zeros((200, 100))
    row, col = 50, 50  # the cell [1.00, 1.02) x [0, 0.02) m, under (0, 1.0) and on the route
    p[row, col] = 1.0
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    tracker = AdhesionTracker(TrackerConfig())
    here = np.array([0.0, 1.0 + 0.005, math.pi / 2])
    advice = _policy().decide(route, here, _grid(p), tracker, frame=10)
    assert advice.advisory.kind == AdvisoryKind.NONE and advice.detour is None
    behind = np.array([0.0, 1.0 - 0.025, math.pi / 2])  # the flagged cell one step ahead
    assert _policy().decide(route, behind, _grid(p), tracker, 10).advisory.kind != AdvisoryKind.NONE
    # and a hazard across the corridor 0.4 m on: its distance counts from ahead of the robot,
    # not from the flagged cell it stands on (which read 0 m and turned the robot to look)
    p[(np.arange(200) * 0.02 >= 1.4) & (np.arange(200) * 0.02 < 1.6)] = 1.0
    far = _policy().decide(route, here, _grid(p), tracker, 10).advisory
    assert far.kind == AdvisoryKind.SLOW_DOWN and "0.4" in far.reason.split("the hazard is ")[1]


def test_an_unmapped_route_ahead_slows_the_robot_down_never_gives_the_all_clear():
    grid = _grid(np.full((200, 100), np.nan))
    tracker = AdhesionTracker(TrackerConfig())
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    advice = _policy().decide(route, np.array([0.0, 1.0, math.pi / 2]), grid, tracker, frame=0)
    assert advice.advisory.kind == AdvisoryKind.SLOW_DOWN and advice.detour is None


def _safe_grid() -> TraversabilityGrid:
    return _grid(np.zeros((200, 100)))  # 4 m x 2 m at 2 cm, all known and safe


def test_what_the_seal_feels_outranks_the_map_a_retreat_back_along_the_driven_path():
    """Driving up x = 0 over a map that says safe, the seal measures S_A 0.95 at y = 1.0: the
    robot backs away retreat_m along the path it drove (a RETREAT to a point it passed), and the
    place becomes a felt hazard no route or detour goes through (the robot's own place here,
    felt_hazard_on_seal off: at the leading edge, see below, no detour fits this corridor)."""
    config = TrackerConfig(felt_hazard_on_seal=False)
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    tracker = AdhesionTracker(config)
    grid, route = _safe_grid(), np.array([[0.0, 0.4], [0.0, 3.0]])
    for y in np.arange(0.4, 1.0, 0.01):  # driving over safe wall, measuring 0.3
        tracker.apply_measurement(0.3)
        advice = policy.decide(route, np.array([0.0, y, math.pi / 2]), grid, tracker, frame=0)
        assert advice.advisory.kind == AdvisoryKind.NONE
    here = np.array([0.0, 1.0, math.pi / 2])
    tracker.apply_measurement(0.95)
    assert policy.decide(route, here, grid, tracker, 0).advisory.kind == AdvisoryKind.NONE  # once
    tracker.apply_measurement(0.95)
    retreat = policy.decide(route, here, grid, tracker, 0).advisory
    assert retreat.kind == AdvisoryKind.RETREAT and "0.95" in retreat.reason
    ((x, y),) = retreat.detour_m
    # a point it drove, far enough back that, done within the retreat's tolerance, the robot is
    # retreat_m clear of the place
    back = 1.0 - y - policy.retreat_tolerance_m
    assert abs(x) < 1e-9 and config.retreat_m <= back < config.retreat_m + 0.011
    # on the way back it keeps backing away, whatever the seal measures now
    tracker.apply_measurement(0.4)
    back = np.array([0.0, 0.92, math.pi / 2])
    assert policy.decide(route, back, grid, tracker, 0).advisory.kind == AdvisoryKind.RETREAT
    # there: the felt hazard is on the route ahead, so the policy evades it (a detour beside it)
    there = np.array([x, y, math.pi / 2])
    assert policy.decide(route, there, grid, tracker, 0).advisory.kind == AdvisoryKind.NONE
    # ... but on the grid as the session publishes it (the felt hazard marked), it evades
    grid = _marked(policy, grid)
    advice = policy.decide(route, there, grid, tracker, 0)
    assert advice.advisory.kind == AdvisoryKind.EVADE and advice.detour is not None
    detour = np.asarray(advice.detour.detour_m)
    samples = np.linspace(detour[:-1], detour[1:], 20).reshape(-1, 2)
    assert not policy.felt(samples).any()
    assert policy.felt(np.array([[0.0, 1.0], [0.05, 1.05]])).all()
    assert not policy.felt(np.array([[0.0, 1.0 - config.retreat_m]])).any()


def test_a_retreat_after_a_curve_ends_clear_of_the_felt_place_in_a_straight_line():
    """The robot drove a hairpin (up x = 0, across, back down x = 0.06): 0.15 m back along that path
    is 0.06 m from where it is; the retreat goes on back until it is retreat_m away, plus the
    tolerance it is done within."""
    config = TrackerConfig()
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    up = [(0.0, y) for y in np.arange(0.5, 1.0, 0.005)]
    across = [(x, 1.0) for x in np.arange(0.0, 0.06, 0.005)]
    down = [(0.06, y) for y in np.arange(1.0, 0.9, -0.005)]
    for x, y in up + across + down:
        policy.feel(np.array([x, y, 0.0]), 0.3)
    here = np.array(down[-1])
    target = policy.back_along_driven(config.retreat_m + policy.retreat_tolerance_m)
    distance = float(np.hypot(*(target - here)))
    reach = config.retreat_m + policy.retreat_tolerance_m
    assert reach <= distance < reach + 0.006
    assert abs(target[0]) < 1e-9 and target[1] < 0.9  # back on the way up, below the robot


def test_a_retreat_never_turns_the_body_and_ends_where_it_was_sent():
    from travmap.adhesion.advisory import Advisory
    from travmap.sim.controller import PathController

    target = (0.0, 0.85)
    ctrl = PathController(
        np.array([[0.0, 0.4], [0.0, 3.0]]), 0.05, 0.02,
        advise=lambda t, pose: Advisory(AdvisoryKind.RETREAT, "back", (target,)),
    )  # fmt: skip
    pose = np.array([0.0, 1.0, math.pi / 2])
    for _ in range(400):
        vx, vy, omega = ctrl.command(0.0, pose, 0.05)
        assert omega == 0.0 and math.hypot(vx, vy) <= 0.02 + 1e-12
        c, s = math.cos(pose[2]), math.sin(pose[2])
        pose = pose + 0.05 * np.array([c * vx - s * vy, s * vx + c * vy, 0.0])
    assert np.hypot(*(pose[:2] - target)) < 0.02 and pose[2] == math.pi / 2


def test_retreat_s_a_of_one_never_retreats():
    config = TrackerConfig(retreat_s_a=1.0)
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    tracker = AdhesionTracker(config)
    grid, route = _safe_grid(), np.array([[0.0, 0.4], [0.0, 3.0]])
    for y in (0.5, 0.51, 0.52):
        tracker.apply_measurement(1.0)
        kind = policy.decide(route, np.array([0.0, y, math.pi / 2]), grid, tracker, 0).advisory.kind
        assert kind != AdvisoryKind.RETREAT
    assert not policy.felt_hazards


def test_where_gravity_holds_a_saturated_seal_reading_neither_retreats_nor_stops():
    """On a floor (the session builds the policy with retreat_on_s_a False and the tracker with
    no S_A drop-off class there) the seal measuring 1.0 again and again starts no retreat and no
    stop; the same readings on a wall do both."""
    config = TrackerConfig()
    grid, route = _safe_grid(), np.array([[0.0, 0.4], [0.0, 3.0]])
    for on_a_wall in (False, True):
        policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)),
                              retreat_on_s_a=on_a_wall)  # fmt: skip
        tracker = AdhesionTracker(config, dropoff_above=0.99 if on_a_wall else math.inf)
        kinds = set()
        for k, y in enumerate(np.arange(0.5, 0.8, 0.01)):
            tracker.predict(0.05 * k)
            tracker.apply_measurement(1.0)
            pose = np.array([0.0, y, math.pi / 2])
            kinds.add(policy.decide(route, pose, grid, tracker, 0).advisory.kind)
        if on_a_wall:
            assert AdvisoryKind.RETREAT in kinds and policy.felt_hazards
        else:
            assert kinds <= {AdvisoryKind.NONE, AdvisoryKind.SLOW_DOWN}, kinds
            assert not policy.felt_hazards and tracker.belief[2] < 1e-6


def _marked(policy: AdvicePolicy, grid: TraversabilityGrid) -> TraversabilityGrid:
    """The grid with the policy's felt hazards marked, as Session.publish_grid publishes it."""
    names = ("s_a", "s_a_lo", "s_a_hi", "p_dropoff")
    layers = policy.mark_felt_hazards({k: grid.layers[k] for k in names}, grid.resolution_m,
                                      grid.origin_m)  # fmt: skip
    return TraversabilityGrid.from_layers(grid.resolution_m, grid.origin_m,
                                          *(layers[k] for k in names))  # fmt: skip


def test_the_grid_marks_a_felt_hazard_drop_off_around_its_place():
    config = TrackerConfig()
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    s_a = np.full((50, 40), 0.3)
    s_a[:, :5] = np.nan  # unknown on the left: felt there, it becomes known drop-off
    layers = {"s_a": s_a, "s_a_lo": s_a - 0.1, "s_a_hi": s_a + 0.1, "p_dropoff": np.zeros_like(s_a),
              "predicted_at_s": np.full_like(s_a, 7.0)}  # fmt: skip
    assert policy.mark_felt_hazards(layers, 0.02, (0.0, 0.0)) is layers
    policy.add_felt_hazard([0.05, 0.5])
    marked = policy.mark_felt_hazards(layers, 0.02, (0.0, 0.0))
    grid = TraversabilityGrid.from_layers(0.02, (0.0, 0.0), marked["s_a"], marked["s_a_lo"],
                                          marked["s_a_hi"], marked["p_dropoff"])  # fmt: skip
    inside = grid.query_points(np.array([[0.05, 0.5], [0.01, 0.45], [0.12, 0.5]]))
    assert inside.known.all() and (inside.p_dropoff == 1.0).all() and not inside.traversable.any()
    assert inside.s_a_lo == pytest.approx([config.retreat_s_a] * 3)  # what was felt: S_A >= it
    outside = grid.query_points(np.array([[0.17, 0.5], [0.3, 0.3]]))
    assert (outside.p_dropoff == 0.0).all() and (outside.s_a == pytest.approx(0.3))
    assert np.isnan(grid.query_points(np.array([[0.05, 0.8]])).s_a[0])  # unknown stays unknown
    # every point of the felt disc lies in a marked cell (a route checked at cell centres keeps
    # clear of all of it)
    angle, radius = np.meshgrid(np.linspace(0, 2 * np.pi, 90), np.linspace(0, 0.1, 11))
    disc = np.array([0.05, 0.5]) + np.column_stack(
        [(radius * np.cos(angle)).ravel(), (radius * np.sin(angle)).ravel()]
    )
    disc = disc[disc[:, 0] >= 0.0]  # the grid begins at x = 0
    assert (grid.query_points(disc).p_dropoff == 1.0).all()
    assert marked["predicted_at_s"] is layers["predicted_at_s"] and np.all(layers["p_dropoff"] == 0)


def test_a_felt_hazard_at_the_start_holds_the_robot_still():
    config = TrackerConfig()
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    tracker = AdhesionTracker(config)
    grid, route, start = _safe_grid(), np.array([[0.0, 0.4], [0.0, 3.0]]), np.array([0.0, 0.4, 1.6])
    kinds = []
    for _ in range(4):  # the seal measures 0.9 from the first moment: nowhere to back away to
        tracker.apply_measurement(0.9)
        kinds.append(policy.decide(route, start, grid, tracker, 0).advisory.kind)
    assert kinds[-1] == AdvisoryKind.STOP and AdvisoryKind.LOOK not in kinds
    assert AdvisoryKind.EVADE not in kinds and len(policy.felt_hazards) == 1  # felt once
    # not driven yet, no direction of travel: the hazard is where the robot stands
    np.testing.assert_array_equal(policy.felt_hazards[0], start[:2])
    assert policy.felt_radii_m[0] == config.felt_hazard_radius_m


def _decide_before_a_hazard_across_the_corridor(policy: AdvicePolicy, config, frames: int = 60):
    """The advice (kinds, last advice) over ``frames`` frames at (0, 0.95) facing up a route up
    x = 0, drop-off cells across the whole corridor from y = 1.0 to 1.2 m: no detour can be
    mapped. A LOOK turns the robot to its heading at once."""
    ny, nx = 200, 100
    yy, _ = np.mgrid[0:ny, 0:nx]
    grid = _grid(np.where(np.abs((yy + 0.5) * 0.02 - 1.1) < 0.1, 1.0, 0.0))
    tracker = AdhesionTracker(config)
    route, here = np.array([[0.0, 0.4], [0.0, 3.0]]), np.array([0.0, 0.95, math.pi / 2])
    kinds = []
    for frame in range(frames):
        advice = policy.decide(route, here, grid, tracker, frame)
        kinds.append(advice.advisory.kind)
        assert advice.detour is None
        if advice.advisory.kind == AdvisoryKind.LOOK:
            here = np.array([0.0, 0.95, advice.advisory.look_yaw_rad])
    return kinds, advice


@pytest.mark.parametrize("look_around", [True, False])
def test_a_hazard_with_no_mapped_detour_stops_the_robot_after_a_look_around_if_any(look_around):
    """Drop-off cells across the whole corridor 0.1 m ahead: no detour can be mapped. With
    ``look_around`` the robot first turns left, right and back to map beside the path; then (or at
    once without it) the advice is a STOP, never an EVADE without a detour, which would send the
    mission controller on to its next waypoint, over the hazard."""
    config = TrackerConfig(look_around=look_around)
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    kinds, advice = _decide_before_a_hazard_across_the_corridor(policy, config)
    assert (AdvisoryKind.LOOK in kinds) == look_around and AdvisoryKind.EVADE not in kinds
    assert kinds[-1] == AdvisoryKind.STOP and "stopping here" in advice.advisory.reason


def test_a_look_around_the_alarm_cleared_is_dropped_not_resumed_at_the_next_alarm():
    """Mission 0 of the benchmark (seeds 0-19): a look-around begun before a hazard the physics
    then cleared stayed pending, and every later alarm on the route, however far, resumed it
    (ten LOOKs in 8 s while the robot drove on). Once the route clears, the look is dropped: a
    hazard later, farther than stop_distance_m, gets a SLOW_DOWN, not a LOOK."""
    config = TrackerConfig()
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    kinds, advice = _decide_before_a_hazard_across_the_corridor(policy, config, frames=1)
    assert kinds == [AdvisoryKind.LOOK] and policy.look is not None
    tracker = AdhesionTracker(config)
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    here = np.array([0.0, 0.95, math.pi / 2])
    assert policy.decide(route, here, _safe_grid(), tracker, 1).advisory.kind == AdvisoryKind.NONE
    assert policy.look is None
    ny, nx = 200, 100
    yy, _ = np.mgrid[0:ny, 0:nx]
    far = _grid(np.where(np.abs((yy + 0.5) * 0.02 - 1.85) < 0.1, 1.0, 0.0))  # 0.45 m ahead
    advice = policy.decide(route, np.array([0.0, 1.3, math.pi / 2]), far, tracker, 2)
    assert advice.advisory.kind == AdvisoryKind.SLOW_DOWN


def test_once_stopped_at_a_hazard_the_robot_stays_stopped_while_its_distance_jitters():
    """A hazard across the corridor with no detour: the robot slows down until it is
    stop_distance_m away, then stops. The map refining the hazard's edge and the pose estimate
    move that distance by a cell or two; within STOP_HYSTERESIS_M of it the advice stays a STOP
    (it used to alternate stop / slow down at every tick), beyond it the robot moves on."""
    ny, nx = 200, 100
    yy, _ = np.mgrid[0:ny, 0:nx]
    grid = _grid(np.where(np.abs((yy + 0.5) * 0.02 - 1.3) < 0.1, 1.0, 0.0))  # from y = 1.2 m
    config = TrackerConfig(look_around=False)
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    tracker = AdhesionTracker(config)
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    stop_at = 1.2 - config.stop_distance_m

    def kind_at(y: float) -> AdvisoryKind:
        advice = policy.decide(route, np.array([0.0, y, math.pi / 2]), grid, tracker, 0)
        assert advice.detour is None
        return advice.advisory.kind

    assert kind_at(stop_at - 0.1) == AdvisoryKind.SLOW_DOWN  # far: it may approach
    assert kind_at(stop_at + 0.01) == AdvisoryKind.STOP
    jitter = [stop_at - 0.02, stop_at + 0.01, stop_at - 0.03, stop_at]
    assert [kind_at(y) for y in jitter] == [AdvisoryKind.STOP] * len(jitter)
    assert kind_at(stop_at - STOP_HYSTERESIS_M - 0.03) == AdvisoryKind.SLOW_DOWN


def _feel_and_back_away(policy, tracker, route, grid, at_y: float, x: float = 0.0):
    """Drive up to (x, at_y) measuring 0.3, feel S_A 0.95 twice there, back away to where the
    retreat sends the robot; returns the advice there."""
    for y in np.arange(at_y - 0.3, at_y, 0.01):
        tracker.apply_measurement(0.3)
        policy.decide(route, np.array([x, y, math.pi / 2]), grid, tracker, 0)
    here = np.array([x, at_y, math.pi / 2])
    for _ in range(2):
        tracker.apply_measurement(0.95)
        advice = policy.decide(route, here, grid, tracker, 0)
    assert advice.advisory.kind == AdvisoryKind.RETREAT
    ((bx, by),) = advice.advisory.detour_m
    tracker.apply_measurement(0.3)
    return policy.decide(route, np.array([bx, by, math.pi / 2]), grid, tracker, 0)


@pytest.mark.parametrize("apart_m, stops", [(0.1, True), (0.6, False)])
def test_a_second_hazard_felt_near_the_first_stops_the_robot_for_good(apart_m, stops):
    """The map said safe and the seal felt a hazard twice within felt_hazard_cluster_m: after
    backing away from the second the robot stops (it waits for the operator) and stays stopped;
    two felt hazards far apart do not stop it (felt where the robot stood,
    felt_hazard_on_seal off: at the leading edge the second drive would cross the first)."""
    config = TrackerConfig(felt_hazard_on_seal=False)
    assert config.felt_hazards_to_stop == 2 and config.felt_hazard_cluster_m < 0.6
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    tracker = AdhesionTracker(config)
    grid, route = _safe_grid(), np.array([[0.0, 0.4], [0.0, 3.0]])
    first = _feel_and_back_away(policy, tracker, route, grid, 1.2)
    assert first.advisory.kind != AdvisoryKind.STOP  # one felt hazard: it goes on (round it)
    second = _feel_and_back_away(policy, tracker, route, grid, 1.2 + apart_m, x=0.05)
    assert len(policy.felt_hazards) == 2
    assert (second.advisory.kind == AdvisoryKind.STOP) == stops
    if stops:
        assert "waiting for the operator" in second.advisory.reason
        later = policy.decide(route, np.array([0.05, 1.0, math.pi / 2]), grid, tracker, 0)
        assert later.advisory.kind == AdvisoryKind.STOP


def test_the_headings_a_turn_sweeps_go_the_shorter_way_round_in_steps():
    from travmap.session.advice import swept_headings

    swept = swept_headings(math.pi / 2, [math.pi, 0.0, math.pi / 2], math.radians(15))
    degrees = np.degrees(swept)
    np.testing.assert_allclose(degrees[:7], np.arange(90, 181, 15))  # left first
    np.testing.assert_allclose(degrees[7:19], np.arange(165, -1, -15))  # back through 90 to 0
    np.testing.assert_allclose(degrees[19:], np.arange(15, 91, 15))  # and back along the path
    assert np.all(np.abs(np.diff(swept)) <= math.radians(15) + 1e-12)
    # the shorter way round: from 170 deg to -170 deg is 20 deg through 180, not 340
    short = swept_headings(math.radians(170), [math.radians(-170)], math.radians(15))
    assert len(short) == 3 and np.degrees(short[-1]) == pytest.approx(190.0)


@pytest.mark.parametrize("bad_heading_deg", [None, 135.0, "unknown"])
def test_a_look_around_turns_only_where_the_physics_vouches_for_every_heading_it_sweeps(
    bad_heading_deg,
):
    """The hazard of the test above, with the physics asked about the turn first: where it finds
    every heading the look-around sweeps safe, the robot turns as before; where one heading (here
    45 deg left of the path) drops off, or the physics cannot say, it stops without turning and
    the reason says why."""
    asked = []

    def physics(xy, headings):
        asked.append((np.asarray(xy).copy(), np.asarray(headings).copy()))
        if bad_heading_deg == "unknown":
            return np.full(len(headings), np.nan)
        near_bad = bad_heading_deg is not None and np.abs(
            np.degrees(headings) - bad_heading_deg) < 7.0  # fmt: skip
        return np.where(near_bad, 1.0, 0.0)

    config = TrackerConfig(look_around=True)
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)), turn_p_dropoff=physics)
    kinds, advice = _decide_before_a_hazard_across_the_corridor(policy, config)
    assert len(asked) == 1  # once, where the look-around would begin
    np.testing.assert_allclose(asked[0][0], [0.0, 0.95])
    assert np.isclose(asked[0][1], math.radians(135.0)).any()
    assert kinds[-1] == AdvisoryKind.STOP and "stopping here" in advice.advisory.reason
    if bad_heading_deg is None:
        assert AdvisoryKind.LOOK in kinds
    else:
        assert AdvisoryKind.LOOK not in kinds
        said = (
            "cannot be vetted" if bad_heading_deg == "unknown" else "+45 deg has P(drop-off) 1.00"
        )
        assert "turning on the spot to look around is not safe here" in advice.advisory.reason
        assert said in advice.advisory.reason


def test_the_yaw_on_a_path_spans_its_heading_and_the_lag_after_each_corner():
    """A path +x for 10 points, then +45 deg, 2 cm apart, the robot at yaw 0.3 rad: the first
    points carry the robot's own yaw too; from YAW_LAG_M after the corner only the new heading."""
    from travmap.session.advice import YAW_LAG_M, driven_yaw_bounds

    headings = np.array([0.0] * 10 + [math.pi / 4] * 10)
    lo, hi = driven_yaw_bounds(0.3, headings, 0.02)
    lag = round(YAW_LAG_M / 0.02)
    np.testing.assert_allclose(hi[:lag], 0.3)  # the robot's yaw still within the lag
    np.testing.assert_allclose(hi[lag:10], 0.0)
    np.testing.assert_allclose(lo[:10], 0.0)
    np.testing.assert_allclose(hi[10:], math.pi / 4)
    np.testing.assert_allclose(lo[10 : 10 + lag], 0.0)  # the yaw lags the corner
    np.testing.assert_allclose(lo[10 + lag :], math.pi / 4)
    lo, hi = driven_yaw_bounds(3.1, np.array([-3.1, -3.1]), 0.02)  # across +-pi: unwrapped
    np.testing.assert_allclose([lo[0], hi[0]], [3.1, 2 * math.pi - 3.1])


@settings(max_examples=200, deadline=None)
@given(
    yaw=st.floats(-10.0, 10.0),
    headings=st.lists(st.floats(-10.0, 10.0), min_size=1, max_size=40),
    step=st.floats(0.005, 0.2),
)
def test_a_points_yaw_range_holds_its_own_heading(yaw, headings, step):
    from travmap.frames import angle_difference_rad
    from travmap.session.advice import driven_yaw_bounds

    lo, hi = driven_yaw_bounds(yaw, np.array(headings), step)
    assert np.all(lo <= hi)
    for h, a, b in zip(headings, lo, hi, strict=True):
        # the heading, moved a whole number of turns, lies in [lo, hi]
        centre = (a + b) / 2
        k = centre + angle_difference_rad(h, centre)
        assert a - 1e-9 <= k <= b + 1e-9 or abs(angle_difference_rad(h, a)) < 1e-9


def test_a_detour_the_worst_heading_flags_passes_where_the_robot_drives_it_clear():
    """Every cell right of the route flagged (P 1, the robot at any heading) but, at the headings
    a detour drives them at, cleared by the checks (heading_p_dropoff): the detour through them
    holds; where the checks confirm the heading too it does not; a felt hazard stays drop-off
    whatever a check says."""
    ny, nx = 200, 100
    yy, xx = np.mgrid[0:ny, 0:nx]
    x, y = -1.0 + (xx + 0.5) * 0.02, (yy + 0.5) * 0.02
    p = np.where(x > 0.06, 1.0, 0.0)  # right of the route: flagged at some heading
    p[np.hypot(x + 0.05, y - 1.5) < 0.12] = 1.0  # the hazard on the route, toward its left
    blocked_left = (x < 0.06) & (x > -0.5) & (np.abs(y - 1.5) < 0.4)
    p[blocked_left] = 1.0
    s_a = np.where(p > 0.5, 0.4, 0.3)  # the map model's S_A: rough, not a drop-off
    grid = TraversabilityGrid.from_layers(0.02, (-1.0, 0.0), s_a, s_a - 0.1, s_a + 0.1, p)
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    pose = np.array([0.0, 1.0, math.pi / 2])
    policy = _policy()
    assert policy.plan_detour(route, pose, grid)[0] is None  # by the worst heading: no way

    def clear_right(points, lo, hi):
        return np.where(points[:, 0] > 0.06, 0.0, np.nan)

    policy.heading_p_dropoff = clear_right
    waypoints, _ = policy.plan_detour(route, pose, grid)
    assert waypoints is not None and waypoints[0][2] < 0  # to the right, through the cleared cells

    policy.heading_p_dropoff = lambda points, lo, hi: np.where(points[:, 0] > 0.06, 0.5, np.nan)
    assert policy.plan_detour(route, pose, grid)[0] is None  # confirmed at its headings too

    policy.heading_p_dropoff = clear_right
    policy.add_felt_hazard([0.15, 1.2])
    waypoints, _ = policy.plan_detour(route, pose, grid)
    assert waypoints[0][2] == pytest.approx(-0.3)  # wide of the felt disc (0.1 m round x = 0.15)


@pytest.mark.parametrize(("band_p", "holds"), [(0.3, True), (0.8, False)])
def test_beyond_the_lookahead_a_detour_is_refused_only_above_its_own_threshold(band_p, holds):
    """A hazard 0.5 m ahead on the route and, 1.0-1.2 m ahead, a band across the whole wall the
    map model flags at ``band_p`` (not yet checked): the detour's far part crosses the band.
    Below tracker.detour_beyond_p_dropoff_max (the default, 0.5) the detour is taken (the band
    is vetted as the robot gets there); above it, none is; at 0.05, none either way."""
    ny, nx = 200, 100
    yy, xx = np.mgrid[0:ny, 0:nx]
    x, y = -1.0 + (xx + 0.5) * 0.02, (yy + 0.5) * 0.02
    p = np.where(np.hypot(x, y - 1.5) < 0.1, 1.0, 0.0)
    p[(y > 2.0) & (y < 2.2)] = band_p
    s_a = np.where(np.hypot(x, y - 1.5) < 0.1, 1.0, 0.3)
    grid = TraversabilityGrid.from_layers(0.02, (-1.0, 0.0), s_a, s_a - 0.1, s_a + 0.1, p)
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    pose = np.array([0.0, 1.0, math.pi / 2])
    strict = AdvicePolicy(
        TrackerConfig(detour_beyond_p_dropoff_max=0.05), 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0))
    )
    assert TrackerConfig().detour_beyond_p_dropoff_max == 0.5
    assert strict.plan_detour(route, pose, grid)[0] is None
    waypoints, distance = _policy().plan_detour(route, pose, grid)
    assert distance == pytest.approx(0.42, abs=0.03)
    assert (waypoints is not None) == holds


def _drive_and_feel(policy, tracker, grid, route, path):
    """Drive the points ``path`` (N, 2) measuring 0.3 over safe wall; at the last the seal
    measures 0.95 twice; returns the retreat's advisory."""
    for x, y in path[:-1]:
        tracker.apply_measurement(0.3)
        policy.decide(route, np.array([x, y, math.pi / 2]), grid, tracker, 0)
    here = np.array([*path[-1], math.pi / 2])
    for _ in range(2):
        tracker.apply_measurement(0.95)
        advice = policy.decide(route, here, grid, tracker, 0)
    return advice.advisory


def _up_to(y: float) -> np.ndarray:
    return np.column_stack([np.zeros(60), np.linspace(y - 0.59, y, 60)])  # up x = 0, 1 cm apart


def test_a_hazard_felt_driving_lies_at_the_seals_leading_edge_and_the_retreat_clears_it():
    """Up x = 0 to (0, 0.9), then right to (0.1, 0.9), where the seal measures 0.95: the felt
    hazard lies at the seal's leading edge, on the outer seal's ring in the direction of travel,
    (0.5, 0.9); every robot place that brings the seal over it (within the seal's radius plus
    felt_hazard_radius_m) is drop-off, and the retreat goes back along the path until it is
    clear of that, round the corner and further than retreat_m."""
    config = TrackerConfig()
    assert config.felt_hazard_on_seal
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    tracker = AdhesionTracker(config)
    right = np.column_stack([np.linspace(0.01, 0.1, 10), np.full(10, 0.9)])
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    retreat = _drive_and_feel(policy, tracker, _safe_grid(), route, np.vstack([_up_to(0.9), right]))
    assert retreat.kind == AdvisoryKind.RETREAT
    np.testing.assert_allclose(policy.felt_hazards[-1], [0.5, 0.9], atol=1e-9)
    radius = 0.4 + config.felt_hazard_radius_m
    assert policy.felt_radii_m[-1] == pytest.approx(radius)
    ((x, y),) = retreat.detour_m
    clear = radius + policy.retreat_tolerance_m  # done within the tolerance, it is clear
    down = math.sqrt(clear**2 - 0.5**2)  # down x = 0 until that far from (0.5, 0.9)
    assert abs(x) < 1e-9 and down <= 0.9 - y < down + 0.011
    assert np.hypot(x - 0.1, y - 0.9) > config.retreat_m + policy.retreat_tolerance_m
    assert policy.felt(np.array([[0.1, 0.9], [0.3, 1.2], [0.9, 0.9]])).all()
    assert not policy.felt(np.array([[-0.2, 0.9], [0.0, 0.9 - down]])).any()


@pytest.mark.parametrize("on_seal", [False, True])
def test_a_hazard_felt_turning_on_the_spot_or_off_the_seal_lies_where_the_robot_stood(on_seal):
    config = TrackerConfig(felt_hazard_on_seal=on_seal)
    policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
    for x, y in _up_to(1.0):
        policy.feel(np.array([x, y, math.pi / 2]), 0.3)
    if on_seal:  # felt in a look-around: turning on the spot, no leading edge
        from travmap.session.advice import LookAround

        policy.look = LookAround([0.0])
    for _ in range(2):
        retreat = policy.feel(np.array([0.0, 1.0, 0.3]), 0.95)
    assert retreat.advisory.kind == AdvisoryKind.RETREAT
    np.testing.assert_allclose(policy.felt_hazards[-1], [0.0, 1.0], atol=1e-9)
    assert policy.felt_radii_m[-1] == config.felt_hazard_radius_m


def test_a_detour_round_a_hazard_felt_ahead_keeps_the_seal_off_it():
    """Driving up x = 0, the seal feels a hazard at (0, 1): it lies at the leading edge,
    (0, 1.4). Back at the retreat's end the detour the policy plans keeps every robot place clear
    of the seal's reach of it: wider than the 0.2 m that cleared the robot's own place before (in
    a corridor wide enough for one, on a wall wide enough)."""
    config = TrackerConfig()
    policy = AdvicePolicy(config, 1.6, 0.4, ((-1.5, 0.0), (1.5, 4.0)))
    tracker = AdhesionTracker(config)
    route = np.array([[0.0, 0.4], [0.0, 3.0]])
    grid = _safe_grid()
    retreat = _drive_and_feel(policy, tracker, grid, route, _up_to(1.0))
    np.testing.assert_allclose(policy.felt_hazards[-1], [0.0, 1.4], atol=1e-9)
    ((x, y),) = retreat.detour_m
    tracker.apply_measurement(0.3)
    advice = policy.decide(route, np.array([x, y, math.pi / 2]), _marked(policy, grid), tracker, 0)
    assert advice.advisory.kind == AdvisoryKind.EVADE and advice.detour is not None
    detour = np.asarray([(x, y), *advice.detour.detour_m])
    samples = np.linspace(detour[:-1], detour[1:], 50).reshape(-1, 2)
    assert not policy.felt(samples).any()
    assert np.hypot(*(samples - [0.0, 1.4]).T).min() > 0.4 + config.felt_hazard_radius_m
    assert abs(float(advice.detour.detour_m[0][0])) >= 0.5


@pytest.mark.parametrize("from_map", [True, False])
def test_a_hazard_the_map_shows_beside_the_seal_is_felt_there_not_at_the_leading_edge(from_map):
    """Driving up x = 0, the seal feels a hazard at (0, 1) where the map departs from its plane
    on the seal's ring to the robot's left, (-0.38, 1): the felt hazard lies there (the retreat
    says so), with the seal's reach round it, and the route beside it to the right, which a
    hazard placed ahead would block, stays open. With felt_hazard_from_map off, or where the
    map shows no departure (None), it lies at the leading edge (0, 1.4)."""
    config = TrackerConfig(felt_hazard_from_map=from_map)
    for shown in ([-0.38, 0.0], None):
        policy = AdvicePolicy(config, 1.0, 0.4, ((-1.0, 0.0), (1.0, 4.0)))
        policy.seal_defect_place = lambda xy, d=shown: None if d is None else xy + np.array(d)
        tracker = AdhesionTracker(config)
        route = np.array([[0.0, 0.4], [0.0, 3.0]])
        retreat = _drive_and_feel(policy, tracker, _safe_grid(), route, _up_to(1.0))
        assert retreat.kind == AdvisoryKind.RETREAT
        on_map = from_map and shown is not None
        expected = [-0.38, 1.0] if on_map else [0.0, 1.4]
        np.testing.assert_allclose(policy.felt_hazards[-1], expected, atol=1e-9)
        assert policy.felt_radii_m[-1] == pytest.approx(0.4 + config.felt_hazard_radius_m)
        assert ("on the map" if on_map else "ahead") in retreat.reason
        assert policy.felt(np.array([[0.15, 1.6]])).any() != on_map  # right of the route, ahead
