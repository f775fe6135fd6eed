"""Benchmark: a dense S_A field from the physics model, on one core.

10,000 poses (a 100 x 100 grid, yaw 0) on a 2 m x 2 m wall at 1 mm, for a
smooth and a very rough realistic wall: the once-per-wall preparation (the
conformed envelope) and the evaluation, separately. Target: <= 60 s for the
10,000 poses. The JIT compile is excluded (a warm-up call first).

    python tools/bench_adhesion.py [--poses-per-side 100]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from travmap.adhesion.physics import evaluate, prepare_wall  # noqa: E402
from travmap.config import AdhesionParams, RobotGeometry  # noqa: E402
from travmap.sim.surfaces import WallSpec, generate_wall  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--poses-per-side", type=int, default=100)
    args = parser.parse_args()
    geometry, params = RobotGeometry(), AdhesionParams()
    side = np.linspace(-0.59, 0.59, args.poses_per_side)
    xx, yy = np.meshgrid(side, side)
    poses = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    print(f"Dense S_A field: {len(poses)} poses on a 2 m x 2 m wall at 1 mm, one core")
    print(
        f"{'wall':<16}{'prepare s':>10}{'evaluate s':>12}{'ms/pose':>9}{'S_A median':>11}{'drop-off':>10}"
    )
    for cls in ("C1", "C3"):
        wall = generate_wall(WallSpec("realistic", cls, 11, (2.0, 2.0), (-1.0, -1.0), 0.001))
        t0 = time.perf_counter()
        prepared = prepare_wall(wall, params)
        t_prepare = time.perf_counter() - t0
        evaluate(prepared, poses[:2], geometry, params)  # JIT warm-up
        t0 = time.perf_counter()
        result = evaluate(prepared, poses, geometry, params)
        t_eval = time.perf_counter() - t0
        print(
            f"{'realistic ' + cls:<16}{t_prepare:>10.2f}{t_eval:>12.2f}{1e3 * t_eval / len(poses):>9.2f}"
            f"{np.median(result.s_a):>11.2f}{result.drop_off.mean():>9.0%}"
        )
    print("target: <= 60 s per 10,000 poses")


if __name__ == "__main__":
    main()
