"""The whole-wall prediction's backlog: which grid cells a map change dirties, and the order
they are taken in."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from travmap.session.backlog import WallBacklog


def _reaches(grid_cell: int, stride: int, reach: int, lo: int, hi: int) -> bool:
    """Does the ring of grid cell g (centred on map cell g stride + stride // 2, +- reach map
    cells) touch map cells [lo, hi)?"""
    centre = grid_cell * stride + stride // 2
    return centre + reach >= lo and centre - reach <= hi - 1


@given(
    stride=st.integers(1, 5),
    reach=st.integers(0, 12),
    r0=st.integers(0, 60),
    height=st.integers(1, 20),
    c0=st.integers(0, 60),
    width=st.integers(1, 20),
)
def test_a_change_dirties_exactly_the_cells_whose_ring_reaches_it(
    stride, reach, r0, height, c0, width
):
    shape = (80 // stride, 90 // stride)
    backlog = WallBacklog(shape, stride, reach)
    backlog.mark((r0, r0 + height, c0, c0 + width))
    rows = np.array([_reaches(g, stride, reach, r0, r0 + height) for g in range(shape[0])])
    cols = np.array([_reaches(g, stride, reach, c0, c0 + width) for g in range(shape[1])])
    np.testing.assert_array_equal(backlog.dirty, rows[:, None] & cols[None, :])


def test_cells_are_taken_nearest_first_within_the_budget_and_then_are_clean():
    backlog = WallBacklog((10, 10), 4, 0)
    backlog.dirty[:, :] = True
    taken = backlog.take(np.array([0, 0]), 3)
    assert sorted(map(tuple, taken)) == [(0, 0), (0, 1), (1, 0)]
    assert backlog.dirty.sum() == 97 and not backlog.dirty[0, 0]
    rest = backlog.take(None, None)
    assert len(rest) == 97 and not backlog.dirty.any()


def test_the_corridor_cells_go_first_and_only_dirty_ones_are_taken():
    backlog = WallBacklog((10, 10), 4, 0)
    backlog.dirty[:, :] = True
    backlog.dirty[9, 9] = False  # in the corridor, but its ring saw no change
    corridor = np.array([[9, 9], [9, 8], [8, 9]])
    taken = backlog.take(np.array([0, 0]), 3, first=corridor)
    # the two dirty corridor cells, far from the robot, before the nearest other cell
    assert {tuple(c) for c in taken[:2]} == {(8, 9), (9, 8)} and tuple(taken[2]) == (0, 0)
    assert not backlog.dirty[8, 9] and not backlog.dirty[9, 8] and backlog.dirty[0, 1]


def test_a_budget_smaller_than_the_change_still_reaches_every_cell_in_turn():
    """Every corridor cell changes every frame, the budget takes 3 a frame: never-taken cells
    first, then the longest waiting, so in 4 frames all 12 are taken once, the nearest first."""
    backlog = WallBacklog((10, 10), 4, 0)
    corridor = np.array([[r, c] for r in range(3, 7) for c in range(4, 7)])  # 12 cells
    seen = []
    for _ in range(5):
        backlog.dirty[corridor[:, 0], corridor[:, 1]] = True
        seen.append([tuple(c) for c in backlog.take(np.array([0, 5]), 3, first=corridor)])
    assert seen[0] == [(3, 5), (3, 4), (3, 6)]  # the nearest row first
    assert sorted(sum(seen[:4], [])) == sorted(map(tuple, corridor))  # each once in 4 frames
    assert seen[4] == seen[0]  # then round again, the first taken first
