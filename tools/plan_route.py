"""Plan a route across the wall with a real planner, then check it with the grid's path query.

The planner is scikit-image's minimum-cost path (skimage.graph.route_through_array)
on a costmap from the grid: a cell's S_A is the adhesion score of the robot
CENTRED on it (what the ring features and the physics both describe), so each
cell costs 1 + weight x S_A, and is impassable (negative cost, skimage's
convention) where it is unknown or not traversable. The route is then checked
with the path query, locally or through a running server (--server URL).

    python tools/plan_route.py --grid GRID.npz --start -0.5,0.5 --goal 0.5,2.5 [--server http://127.0.0.1:8765]
    python tools/plan_route.py --demo      # a ground-truth grid from the physics on a generated wall

A route that exists is printed with its length and the path query's verdict, beside the
verdict on the straight line.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from travmap.config import RobotGeometry
from travmap.traversability import TraversabilityGrid, load_grid


def costmap(grid: TraversabilityGrid, weight: float = 20.0) -> np.ndarray:
    """Cost per cell for the robot centre; negative = impassable (unknown or not traversable)."""
    s_a = np.where(grid.layer("known"), grid.layer("s_a"), 1.0)
    return np.where(grid.traversable, 1.0 + weight * s_a, -1.0)


def plan(grid: TraversabilityGrid, start_m, goal_m):
    from skimage.graph import route_through_array

    cost = costmap(grid)
    rows, cols, inside = grid.cells_of(np.array([start_m, goal_m], dtype=float))
    (r0, r1), (c0, c1) = rows, cols
    if not inside.all():
        raise SystemExit("start and goal must lie on the grid")
    if cost[r0, c0] < 0 or cost[r1, c1] < 0:
        raise SystemExit("the start or the goal is not traversable")
    try:
        cells, total = route_through_array(
            cost, (r0, c0), (r1, c1), fully_connected=True, geometric=True
        )
    except ValueError:
        raise SystemExit("no traversable route between the start and the goal") from None
    cells = np.asarray(cells)
    xy = np.column_stack(
        [
            grid.origin_m[0] + (cells[:, 1] + 0.5) * grid.resolution_m,
            grid.origin_m[1] + (cells[:, 0] + 0.5) * grid.resolution_m,
        ]
    )
    return xy, float(total)


def demo_grid(seed: int = 5) -> TraversabilityGrid:
    """A ground-truth grid: the physics' S_A at robot centres every 4 cm on a wall with a recessed band.

    The band (30 mm deep, 0.2 m tall, from the wall's left edge to x = -0.1 m) drops the
    robot off where its seal straddles the band's edges; the way around is on the right.
    """
    from travmap.adhesion.physics import evaluate
    from travmap.config import AdhesionParams
    from travmap.sim.surfaces import WallSpec, generate_wall

    wall = generate_wall(WallSpec("realistic", "C1", seed, (2.4, 3.0), (-1.2, -0.5), 0.002))
    ys = wall.cell_centers_y()
    xs_wall = wall.cell_centers_x()
    band = ((ys >= 1.0) & (ys <= 1.2))[:, None] & (xs_wall <= -0.1)[None, :]
    wall.heights_m[band] -= 0.03
    res, margin = 0.04, 0.42
    xs = np.arange(-1.2 + margin, 1.2 - margin + 1e-9, res)
    ys = np.arange(-0.5 + margin, 2.5 - margin + 1e-9, res)
    xx, yy = np.meshgrid(xs, ys)
    truth = evaluate(
        wall,
        np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, math.pi / 2)]),
        RobotGeometry(),
        AdhesionParams(),
    )
    s_a = truth.s_a.reshape(xx.shape)
    p = truth.drop_off.reshape(xx.shape).astype(float)
    return TraversabilityGrid.from_layers(res, (xs[0] - res / 2, ys[0] - res / 2), s_a, s_a, s_a, p)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--grid", help="a traversability grid file")
    parser.add_argument("--demo", action="store_true", help="use a ground-truth demo grid")
    parser.add_argument(
        "--start", default="0.0,0.56", help="x,y of the robot centre (m, map frame)"
    )
    parser.add_argument("--goal", default="0.0,1.8", help="x,y of the robot centre (m, map frame)")
    parser.add_argument("--server", help="check the route through this server instead of locally")
    args = parser.parse_args()
    if not args.demo and not args.grid:
        parser.error("give --grid FILE or --demo")
    grid = demo_grid() if args.demo else load_grid(args.grid)
    start = [float(v) for v in args.start.split(",")]
    goal = [float(v) for v in args.goal.split(",")]
    route, cost = plan(grid, start, goal)
    if args.server:
        from travmap.client import GridClient

        with GridClient(args.server) as client:
            check = client.path(route)
        traversable, max_s_a = check["traversable"], check["max_s_a"]
    else:
        check = grid.path(route)
        traversable, max_s_a = check.traversable, check.max_s_a
    length = float(np.sum(np.hypot(*np.diff(route, axis=0).T)))
    straight = grid.path(np.array([start, goal]))
    print(
        f"route: {len(route)} cells, {length:.2f} m (straight line {math.dist(start, goal):.2f} m), cost {cost:.1f}"
    )
    print(f"path query on the route: traversable={traversable}, max S_A={max_s_a:.2f}")
    print(
        f"path query on the straight line: traversable={straight.traversable}, max S_A={straight.max_s_a:.2f}, "
        f"first unsafe at {straight.first_unsafe_m}"
    )


if __name__ == "__main__":
    main()
