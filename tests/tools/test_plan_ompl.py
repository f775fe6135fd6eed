"""tools/plan_ompl.py: OMPL's RRTConnect plans through traversable cells only, and the server's
path query agrees with the plan."""

import numpy as np
import pytest

from travmap.traversability import TraversabilityGrid

pytest.importorskip("ompl")


@pytest.fixture(scope="module")
def plan_ompl(load_tool):
    return load_tool("plan_ompl")


def _grid(gap=True):
    s_a = np.full((40, 30), 0.3)
    s_a[20, :] = 1.0  # a wall of drop-off cells across the grid ...
    if gap:
        s_a[20, 24:27] = 0.3  # ... with a gap near the right edge
    s_a[:3, :] = np.nan  # unknown bottom rows
    return TraversabilityGrid.from_layers(0.05, (0.0, 0.0), s_a, s_a, s_a, np.zeros_like(s_a))


def test_it_plans_through_the_gap_and_never_through_a_drop_off_or_unknown_cell(plan_ompl):
    grid = _grid()
    traversable = np.asarray(grid.traversable)
    low, high = plan_ompl.opposite_ends(traversable, 0.05, (0.0, 0.0))
    assert low[1] == pytest.approx(3.5 * 0.05) and high[1] == pytest.approx(39.5 * 0.05)
    path = plan_ompl.plan(traversable, 0.05, (0.0, 0.0), low, high, time_s=2.0)
    check = grid.path(path)
    assert check.traversable and not check.crosses_unknown
    rows, cols, _ = grid.cells_of(check_points := _dense(path))
    assert set(cols[rows == 20]) <= {24, 25, 26} and len(check_points) > 10


def _dense(path):
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(int(np.hypot(*(b - a)) / 0.01), 1)
        out.extend(a + (b - a) * t for t in np.linspace(0, 1, n + 1)[1:])
    return np.array(out)


def test_no_path_through_a_closed_wall_is_said_plainly(plan_ompl):
    grid = _grid(gap=False)
    traversable = np.asarray(grid.traversable)
    with pytest.raises(SystemExit, match="no traversable path found"):
        plan_ompl.plan(traversable, 0.05, (0.0, 0.0), (0.5, 0.5), (0.5, 1.8), time_s=0.5)
    with pytest.raises(SystemExit, match="the start .* is not traversable"):
        plan_ompl.plan(traversable, 0.05, (0.0, 0.0), (0.5, 1.0125), (0.5, 1.8), time_s=0.5)


def test_over_a_real_server(plan_ompl, tmp_path, capsys):
    import json

    from server_app import Serving

    from travmap.traversability import save_grid

    with Serving(save_grid(_grid(), tmp_path / "grid.npz")) as server:
        assert plan_ompl.main(["--server", server.url, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["server_says_traversable"] and not result["crosses_unknown"]
