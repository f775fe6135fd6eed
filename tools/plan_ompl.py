"""Plan on a served traversability grid with OMPL (RRTConnect), over the HTTP API.

The planner's state is the robot's centre (x, y) in the map frame; a grid cell already is the
robot centred there (its prediction integrates the whole seal), so a state is valid when its
cell is traversable (known, not drop-off, P(drop-off) at most the grid's limit): the grid is
the configuration space. The traversable layer is read once with ``GET /v1/region`` (in
windows within the server's request limit); motions are checked every half cell. The path OMPL
returns is then checked by the server itself with ``POST /v1/path``.

Start and goal default to the lowest and the highest traversable cells of the largest connected
traversable region (opposite sides of the known wall).

    travmap serve runs/default/grid.npz &
    python tools/plan_ompl.py --server http://127.0.0.1:8765
    python tools/plan_ompl.py --server URL --start 0.0,0.4 --goal 0.1,1.8 --time 5
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np


def fetch_traversable(client) -> tuple[np.ndarray, float, tuple[float, float]]:
    """The grid's traversable layer [row = y, col = x], its resolution and origin, via /v1/region."""
    meta = client.meta()
    res, (x0, y0), (ny, nx) = meta["resolution_m"], meta["origin_m"], meta["shape"]
    traversable = np.zeros((ny, nx), dtype=bool)
    step = 100  # cells per window side: 10,000 cells, within the default request limit
    for r0 in range(0, ny, step):
        for c0 in range(0, nx, step):
            r1, c1 = min(r0 + step, ny), min(c0 + step, nx)
            window = client.region(
                x0 + c0 * res + 1e-9,
                y0 + r0 * res + 1e-9,
                x0 + c1 * res - 1e-9,
                y0 + r1 * res - 1e-9,
            )
            part = np.asarray(window["traversable"], dtype=bool)
            traversable[r0 : r0 + part.shape[0], c0 : c0 + part.shape[1]] = part
    return traversable, res, (x0, y0)


def opposite_ends(traversable: np.ndarray, res: float, origin) -> tuple[np.ndarray, np.ndarray]:
    """Map (x, y) of the lowest and the highest cell of the largest connected traversable region."""
    from scipy import ndimage

    labels, n = ndimage.label(traversable)
    if n == 0:
        raise SystemExit("plan_ompl: no traversable cell in the grid")
    sizes = ndimage.sum_labels(traversable, labels, index=np.arange(1, n + 1))
    rows, cols = np.nonzero(labels == 1 + int(np.argmax(sizes)))

    def centre(i):
        return np.array([origin[0] + (cols[i] + 0.5) * res, origin[1] + (rows[i] + 0.5) * res])

    low = np.flatnonzero(rows == rows.min())
    high = np.flatnonzero(rows == rows.max())
    return centre(low[len(low) // 2]), centre(high[len(high) // 2])


def plan(traversable, res, origin, start, goal, time_s: float = 2.0, seed: int = 1) -> np.ndarray:
    """An RRTConnect path (N, 2) in the map frame from start to goal through traversable cells."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    ou.RNG.setSeed(seed)
    ny, nx = traversable.shape
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, origin[0])
    bounds.setHigh(0, origin[0] + nx * res)
    bounds.setLow(1, origin[1])
    bounds.setHigh(1, origin[1] + ny * res)
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)

    def valid(state) -> bool:
        col = int(np.floor((state[0] - origin[0]) / res))
        row = int(np.floor((state[1] - origin[1]) / res))
        return 0 <= row < ny and 0 <= col < nx and bool(traversable[row, col])

    setup.setStateValidityChecker(valid)
    extent = max(nx, ny) * res
    setup.getSpaceInformation().setStateValidityCheckingResolution(0.5 * res / extent)
    a, b = space.allocState(), space.allocState()
    a[0], a[1] = float(start[0]), float(start[1])
    b[0], b[1] = float(goal[0]), float(goal[1])
    for name, point in (("start", a), ("goal", b)):
        if not valid(point):
            raise SystemExit(
                f"plan_ompl: the {name} ({point[0]:.3f}, {point[1]:.3f}) m is not traversable"
            )
    setup.setStartAndGoalStates(a, b)
    setup.setPlanner(og.RRTConnect(setup.getSpaceInformation()))
    solved = setup.solve(time_s)
    if not solved or not setup.haveExactSolutionPath():
        raise SystemExit(f"plan_ompl: no traversable path found in {time_s:g} s")
    setup.simplifySolution()
    path = setup.getSolutionPath()
    return np.array(
        [[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())]
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", default="http://127.0.0.1:8765", help="travmap serve URL")
    parser.add_argument("--start", help="x,y in the map frame (m); default: the lowest cell")
    parser.add_argument("--goal", help="x,y in the map frame (m); default: the highest cell")
    parser.add_argument("--time", type=float, default=2.0, help="planning time (s)")
    parser.add_argument("--seed", type=int, default=1, help="OMPL's random seed (>= 1)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args(argv)

    from travmap.client import GridClient

    def point(text):
        try:
            x, y = (float(v) for v in text.split(","))
        except ValueError:
            raise SystemExit(f"plan_ompl: expected x,y in metres, got {text!r}") from None
        return np.array([x, y])

    with GridClient(args.server, token=os.environ.get("TRAVMAP_TOKEN")) as client:
        traversable, res, origin = fetch_traversable(client)
        low, high = opposite_ends(traversable, res, origin)
        start = point(args.start) if args.start else low
        goal = point(args.goal) if args.goal else high
        path = plan(traversable, res, origin, start, goal, args.time, args.seed)
        check = client.path(path.tolist())
    result = {
        "start_m": start.tolist(),
        "goal_m": goal.tolist(),
        "waypoints_m": path.tolist(),
        "length_m": float(np.sum(np.hypot(*np.diff(path, axis=0).T))),
        "server_says_traversable": bool(check["traversable"]),
        "crosses_unknown": bool(check["crosses_unknown"]),
        "max_s_a": check["max_s_a"],
    }
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"{'start (m)':<28}({start[0]:.3f}, {start[1]:.3f})")
        print(f"{'goal (m)':<28}({goal[0]:.3f}, {goal[1]:.3f})")
        print(f"{'waypoints':<28}{len(path)}")
        print(f"{'length (m)':<28}{result['length_m']:.3f}")
        print(f"{'/v1/path traversable':<28}{result['server_says_traversable']}")
    return 0 if result["server_says_traversable"] else 1


if __name__ == "__main__":
    sys.exit(main())
