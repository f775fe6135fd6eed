"""The physics' second opinion on the map model's alarms: which cells, in which order, and that it
only ever clears an alarm."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.config import Config
from travmap.session.check import AlarmCheck

RES_M = 0.02
ORIGIN_M = (-1.0, -1.0)  # a 2 m x 2 m grid, cell (r, c) centred at origin + ((c, r) + 0.5) res


def _check(**latent) -> AlarmCheck:
    settings = Config(latent=latent).latent
    return AlarmCheck((100, 100), RES_M, ORIGIN_M, 0.05, settings)


def _cell(x_m: float, y_m: float) -> tuple[int, int]:
    return int((y_m - ORIGIN_M[1]) // RES_M), int((x_m - ORIGIN_M[0]) // RES_M)


def _flagged(*cells: tuple[int, int]) -> np.ndarray:
    """A map model's P(drop-off) on the 100 x 100 grid: 1 at ``cells``, 0 elsewhere."""
    p = np.zeros((100, 100), dtype=np.float32)
    for cell in cells:
        p[cell] = 1.0
    return p


def test_only_flagged_cells_within_the_radius_are_due_ahead_first_nearest_first():
    check = _check(check_radius_m=0.5, check_cells_per_frame=10)
    p = np.zeros((100, 100), dtype=np.float32)
    ahead_far, ahead_near, behind, beyond = (
        _cell(0.01, 0.4),
        _cell(0.01, 0.1),
        _cell(0.01, -0.05),
        _cell(0.01, 0.7),
    )
    for cell in (ahead_far, ahead_near, behind, beyond):
        p[cell] = 0.5
    p[_cell(0.2, 0.2)] = 0.05  # at the threshold: not an alarm
    cells, centres = check.due(p, np.array([0.0, 0.0, math.pi / 2]), math.pi / 2, time_s=0.0)
    assert [tuple(c) for c in cells] == [ahead_near, ahead_far, behind]
    np.testing.assert_allclose(centres[0], [0.01, 0.11])


def test_the_budget_goes_to_cells_never_checked_before_renewing_old_checks():
    check = _check(check_radius_m=1.0, check_cells_per_frame=2, check_again_after_s=4.0)
    near, middle, far = _cell(0.01, 0.05), _cell(0.01, 0.2), _cell(0.01, 0.4)
    p, pose = _flagged(near, middle, far), np.array([0.0, 0.0, math.pi / 2])
    first, _ = check.due(p, pose, math.pi / 2, 0.0)
    check.record(first, np.array([0.0, 0.0]), 0.0)
    assert [tuple(c) for c in check.due(p, pose, math.pi / 2, 1.0)[0]] == [far]
    check.record(np.array([far]), np.array([0.4]), 1.0)
    assert len(check.due(p, pose, math.pi / 2, 3.9)[0]) == 0  # all fresh
    check.map_changed((0, 100, 0, 100))  # the whole map moved on
    assert len(check.due(p, pose, math.pi / 2, 3.9)[0]) == 0  # still too fresh
    assert [tuple(c) for c in check.due(p, pose, math.pi / 2, 4.5)[0]] == [near, middle]
    assert check.as_dict() == {"cells_checked": 3, "alarms_cleared": 2}


def test_the_route_ahead_is_checked_before_the_corridor_and_the_corridor_before_the_rest():
    """Mission 6 of the benchmark (seeds 0-19) stopped for good on a route whose cells the physics
    cleared one by one while the corridor's 2,500 took the checks: the cells the go or stop
    reads come first, renewals of theirs before the corridor's first checks."""
    check = _check(check_radius_m=1.0, check_cells_per_frame=2, check_again_after_s=4.0)
    route, corridor, other = _cell(0.01, 0.3), _cell(0.2, 0.1), _cell(0.01, 0.05)
    p, pose = _flagged(route, corridor, other), np.array([0.0, 0.0, math.pi / 2])
    groups = (np.array([route]), np.array([route, corridor]))
    cells, _ = check.due(p, pose, math.pi / 2, 0.0, first=groups)
    assert [tuple(c) for c in cells] == [route, corridor]  # the nearer "other" waits
    check.record(cells, np.array([0.0, 0.0]), 0.0)
    check.map_changed((0, 100, 0, 100))
    # the route's renewal comes before the never checked cell outside both groups
    assert [tuple(c) for c in check.due(p, pose, math.pi / 2, 5.0, first=groups)[0]] == [
        route,
        corridor,
    ]
    # a group's cells beyond the check's window (here the grid's far corner) change nothing
    near_only = _check(check_radius_m=0.4, check_cells_per_frame=2)
    far_groups = (np.array([route, (99, 99)]), np.array([corridor, (99, 0)]))
    cells, _ = near_only.due(p, pose, math.pi / 2, 0.0, first=far_groups)
    assert [tuple(c) for c in cells] == [route, corridor]
    # without groups: the never checked first, then the nearest renewal
    assert [tuple(c) for c in check.due(p, pose, math.pi / 2, 5.0)[0]] == [other, corridor]


def test_a_check_is_renewed_only_when_the_map_under_the_seal_or_the_posterior_moved():
    """The physics' answer depends on the map under the seal and the posterior's nodes alone: a
    check made under them stays valid however old it is, until one of them moves."""
    stride, reach = 4, 12  # grid cell g centred on map cell 4 g + 2, its seal +- 12 map cells
    check = AlarmCheck((100, 100), RES_M, ORIGIN_M, 0.05, Config().latent, stride, reach)
    p = np.zeros((100, 100), dtype=np.float32)
    a, b = _cell(0.01, 0.1), _cell(0.01, 0.5)  # 0.4 m apart: 80 map cells
    p[a] = p[b] = 1.0
    pose = np.array([0.0, 0.0, math.pi / 2])
    nodes = np.array([1e-4, 2e-4, 4e-4])
    check.record(np.array([a, b]), np.array([0.0, 0.0]), 0.0, nodes)
    assert len(check.due(p, pose, math.pi / 2, 100.0, nodes)[0]) == 0
    centre_row = a[0] * stride + stride // 2
    check.map_changed((centre_row + reach, centre_row + reach + 1, 0, 400))  # a's seal's rim
    assert [tuple(c) for c in check.due(p, pose, math.pi / 2, 100.0, nodes)[0]] == [a]
    check.record(np.array([a]), np.array([0.0]), 100.0, nodes)
    check.map_changed((centre_row + reach + 1, centre_row + reach + 2, 0, 400))  # just beyond
    assert len(check.due(p, pose, math.pi / 2, 200.0, nodes)[0]) == 0
    slightly = nodes * np.exp(0.04)  # below NODES_MOVED_LN
    assert len(check.due(p, pose, math.pi / 2, 200.0, slightly)[0]) == 0
    moved = nodes * np.array([1.0, 1.0, 1.2])  # the pessimistic node grew
    assert [tuple(c) for c in check.due(p, pose, math.pi / 2, 200.0, moved)[0]] == [a, b]


@settings(max_examples=50, deadline=None)
@given(
    map_p=st.lists(st.one_of(st.none(), st.floats(0, 1)), min_size=6, max_size=6),
    physics_p=st.lists(st.one_of(st.none(), st.floats(0, 1)), min_size=6, max_size=6),
)
def test_a_check_never_raises_an_alarm_nor_makes_an_unknown_cell_known(map_p, physics_p):
    check = _check()
    grid_p = np.full((100, 100), np.nan, dtype=np.float32)
    cells = np.array([[50, 40 + i] for i in range(6)])
    grid_p[cells[:, 0], cells[:, 1]] = [np.nan if v is None else v for v in map_p]
    check.record(cells, np.array([np.nan if v is None else v for v in physics_p]), 0.0)
    layers = {"p_dropoff": grid_p, "s_a": grid_p.copy()}
    out = check.apply(layers)
    assert out["s_a"] is layers["s_a"]
    before, after = grid_p[cells[:, 0], cells[:, 1]], out["p_dropoff"][cells[:, 0], cells[:, 1]]
    np.testing.assert_array_equal(np.isnan(before), np.isnan(after))
    known = ~np.isnan(before)
    assert np.all(after[known] <= before[known])
    for i in np.flatnonzero(known):
        expected = before[i] if physics_p[i] is None else min(before[i], np.float32(physics_p[i]))
        assert after[i] == expected
    assert np.all(np.isnan(out["p_dropoff"][:40]))  # the cells never predicted stay unknown


def test_a_cell_is_checked_at_every_heading_the_robot_may_take_there():
    """A 20 mm bump 0.22 m right of the cell (x+): a wheel stands on it only when the robot turns
    60 or 180 deg from the route's heading (+y); the wheels then lift the seal. Asked at the
    route's heading alone the physics would clear the cell; over the headings it does not."""
    from travmap.adhesion.latent import LatentStage
    from travmap.mapping.elevation import ElevationMap
    from travmap.session.check import CHECK_YAW_OFFSETS_RAD, by_heading, check_poses

    config = Config(map={"resolution_m": 0.005, "size_m": [1.5, 2.0], "origin_m": [-0.75, -1.0]})
    wall = ElevationMap.from_config(config)
    res, origin = 0.005, (-0.75, -1.0)
    row, col = np.mgrid[0:400, 0:300]
    x, y = origin[0] + (col + 0.5) * res, origin[1] + (row + 0.5) * res
    wall.elevation[:] = 0.02 * ((x - 0.22) ** 2 + y**2 <= 0.02**2)
    poses = check_poses(np.array([[0.0, 0.0], [0.0, -0.5]]), math.pi / 2)
    assert poses.shape == (2 * len(CHECK_YAW_OFFSETS_RAD), 3)
    np.testing.assert_allclose(poses[: len(CHECK_YAW_OFFSETS_RAD), 2] - math.pi / 2,
                               CHECK_YAW_OFFSETS_RAD)  # fmt: skip
    p = LatentStage(config).check(wall, poses)
    per_heading = by_heading(p, 2)  # (cells, headings)
    assert per_heading[0, 0] == 0.0  # the route's heading: no wheel on the bump
    # offsets 0, 30, 60, 90, 180, 270 deg: a wheel on it at 60 and 180 (the wheels repeat every
    # 120 deg)
    np.testing.assert_array_equal(per_heading[0], [0, 0, 1, 0, 1, 0])
    np.testing.assert_array_equal(per_heading.max(axis=1), [1.0, 0.0])  # far from it: holds


def test_a_path_reads_a_check_at_the_headings_it_drives_there_and_nothing_else():
    """A cell checked from a route heading +y, bad only 60 and 180 deg from it (270: no answer): a robot driving
    it at +y (or within the margin of it) is clear; a yaw range that reaches the 60 deg sample
    within the margin is not; a yaw no sample lies near, an unanswered sample and an unchecked
    cell say nothing (NaN)."""
    from travmap.session.check import CHECK_YAW_OFFSETS_RAD

    check = _check()
    cell = _cell(0.01, 0.01)
    offsets_deg = np.degrees(CHECK_YAW_OFFSETS_RAD)
    answers = np.where(np.isin(np.round(offsets_deg), [60, 180]), 1.0, 0.0)
    answers[np.round(offsets_deg) == 270] = np.nan
    check.record(np.array([cell]), answers[None, :], 0.0, heading_rad=math.pi / 2)
    assert np.isnan(check.p_dropoff[tuple(cell)])  # the worst: one heading has no answer
    up, margin = math.pi / 2, math.radians(20)

    def at(lo_deg, hi_deg, point=(0.01, 0.01)):
        lo, hi = up + math.radians(lo_deg), up + math.radians(hi_deg)
        return check.at_headings(np.array([point]), np.array([lo]), np.array([hi]), margin)[0]

    assert at(0, 0) == 0.0  # only the route's own heading lies within 20 deg
    assert at(0, 25) == 0.0  # 30 deg: clear too
    assert at(0, 45) == 1.0  # the 60 deg sample is within 20 deg of 45
    assert at(175, 185) == 1.0 and at(-185, -175) == 1.0  # 180 deg, either way round
    assert at(360, 370) == 0.0  # a full turn later: the route's heading again
    assert np.isnan(at(120, 150))  # no sample within 20 deg of it
    assert at(85, 95) == 0.0  # the 90 deg sample
    assert np.isnan(at(-80, -80))  # the 270 deg sample has no answer
    assert np.isnan(at(0, 0, point=(0.31, 0.01)))  # a cell never checked
    assert np.isnan(at(0, 0, point=(5.0, 5.0)))  # off the grid
    wide = check.at_headings(np.array([[0.01, 0.01]]), np.array([up]), np.array([up]), math.pi)
    assert np.isnan(wide[0])  # all headings: the unanswered one among them
    other = _cell(0.05, 0.01)
    answers[np.isnan(answers)] = 0.0
    check.record(np.array([other]), answers[None, :], 0.0, heading_rad=math.pi / 2)
    assert check.p_dropoff[tuple(other)] == 1.0  # the worst of its headings
    worst = check.at_headings(np.array([[0.05, 0.01]]), np.array([up]), np.array([up]), math.pi)
    assert worst[0] == 1.0  # a 180 deg margin: the worst of all, as the grid
    default = math.radians(Config().latent.check_heading_margin_deg)  # 30 deg
    driven = check.at_headings(np.array([[0.05, 0.01]]), np.array([up]), np.array([up]), default)
    assert driven[0] == 0.0  # the default reads the 0 and 30 deg samples only


def test_a_check_recorded_without_headings_says_nothing_at_any_heading():
    check = _check()
    cell = _cell(0.01, 0.01)
    check.record(np.array([cell]), np.array([0.0]), 0.0)
    assert np.isnan(check.at_headings(np.array([[0.01, 0.01]]), np.array([0.0]),
                                      np.array([0.0]), 0.3)[0])  # fmt: skip


def test_worst_at_reads_each_points_cell_and_nan_where_unchecked_or_off_the_grid():
    check = _check()
    check.record(np.array([_cell(0.01, 0.01)]), np.array([0.4]), 0.0)
    got = check.worst_at(np.array([[0.015, 0.005], [0.31, 0.01], [5.0, 5.0]]))
    assert got[0] == 0.4 and np.isnan(got[1]) and np.isnan(got[2])
