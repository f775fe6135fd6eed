"""tools/plan_route.py: the minimum-cost route avoids drop-off cells and passes the path query."""

import numpy as np
import pytest

from travmap.traversability import TraversabilityGrid


@pytest.fixture(scope="module")
def plan_route(load_tool):
    return load_tool("plan_route")


def test_route_goes_through_the_gap_in_a_drop_off_wall(plan_route):
    s_a = np.full((40, 30), 0.3)
    s_a[20, :] = 1.0  # a wall of drop-off cells across the grid ...
    s_a[20, 25] = 0.3  # ... with one gap near the right edge
    s_a[5:10, 5:10] = np.nan  # and an unknown patch
    grid = TraversabilityGrid.from_layers(0.05, (0.0, 0.0), s_a, s_a, s_a, np.zeros_like(s_a))
    route, cost = plan_route.plan(grid, (0.5, 0.3), (0.5, 1.8))
    check = grid.path(route)
    assert check.traversable and not check.crosses_unknown
    rows, cols, _ = grid.cells_of(route)
    assert (cols[rows == 20] == 25).all()  # it crossed the drop-off wall at the gap
    assert not grid.path(np.array([[0.5, 0.3], [0.5, 1.8]])).traversable
    s_a[20, 25] = 1.0
    closed = TraversabilityGrid.from_layers(0.05, (0.0, 0.0), s_a, s_a, s_a, np.zeros_like(s_a))
    with pytest.raises(SystemExit, match="no traversable route"):
        plan_route.plan(closed, (0.5, 0.3), (0.5, 1.8))
