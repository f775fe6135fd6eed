"""Benchmark: ring features for many centres, side by side, on one core.

For the default ring (0.36-0.40 m at 5 mm, 3,844 cells) on a 5 mm map: centres
per second and peak memory of
  - travmap.surface.feature_grid (compiled, all 13 parameters),
  - a Python loop over travmap.surface.iso25178.areal_parameters (the reference),
  - a Python loop over surfalize.Surface (height and volume parameters only:
    surfalize refuses Sdq/Sdr on masked surfaces).
Each method runs in its own child process, pinned to one thread, so that its
peak resident memory (ru_maxrss above the post-import baseline) is its own.

    python tools/bench_features.py [--centers 2500]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
import warnings

ONE_THREAD = {
    k: "1"
    for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
}


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def make_problem(n_centers: int):
    import numpy as np
    from scipy.ndimage import gaussian_filter

    from travmap.config import RobotGeometry
    from travmap.surface.features import grid_centers
    from travmap.surface.masks import seal_ring

    res = 0.005
    kernel = seal_ring(RobotGeometry(), res)
    side = int(np.ceil(np.sqrt(n_centers))) * 4 + 170  # centres every 4 cells, ring inside the map
    rng = np.random.default_rng(0)
    heights = gaussian_filter(rng.standard_normal((side, side)), 2.0) * 1e-3
    centers = grid_centers(heights.shape, 4, margin=85)[:n_centers]
    return heights, res, kernel, centers


def run_method(method: str, n_centers: int) -> dict:
    import numpy as np

    heights, res, kernel, centers = make_problem(n_centers)
    r = kernel.shape[0] // 2
    if method == "feature_grid":
        from travmap.surface.features import feature_grid

        feature_grid(
            heights, res, kernel, centers[:4]
        )  # JIT warm-up (cached on disk after the first run)
        base = rss_mb()
        t0 = time.perf_counter()
        feature_grid(heights, res, kernel, centers)
        seconds, done = time.perf_counter() - t0, len(centers)
    elif method == "areal_parameters loop":
        from travmap.surface.iso25178 import areal_parameters

        subset = centers[: max(1, min(len(centers), 200))]
        base = rss_mb()
        t0 = time.perf_counter()
        for row, col in subset:
            areal_parameters(
                heights[row - r : row + r + 1, col - r : col + r + 1], res, mask=kernel
            )
        seconds, done = time.perf_counter() - t0, len(subset)
    elif method == "surfalize loop":
        from surfalize import Surface

        names = ["Sa", "Sq", "Ssk", "Sku", "Sp", "Sv", "Sz", "Vmp", "Vmc", "Vvc", "Vvv"]
        subset = centers[: max(1, min(len(centers), 30))]
        excluded = ~kernel
        base = rss_mb()
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for row, col in subset:
                window = heights[row - r : row + r + 1, col - r : col + r + 1]
                surface = Surface(np.array(window), res, res, mask=excluded).level()
                for name in names:
                    getattr(surface, name)()
        seconds, done = time.perf_counter() - t0, len(subset)
    else:
        raise SystemExit(f"unknown method {method!r}")
    return {"method": method, "centers": done, "seconds": seconds, "peak_mb": rss_mb() - base}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--centers", type=int, default=2500)
    parser.add_argument("--method", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.method:
        print(json.dumps(run_method(args.method, args.centers)))
        return
    rows = []
    for method in ("feature_grid", "areal_parameters loop", "surfalize loop"):
        out = subprocess.run(
            [sys.executable, __file__, "--method", method, "--centers", str(args.centers)],
            capture_output=True,
            text=True,
            env={**os.environ, **ONE_THREAD},
            check=False,
        )
        if out.returncode:
            raise SystemExit(f"{method} failed:\n{out.stderr}")
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    fastest = rows[0]["centers"] / rows[0]["seconds"]
    print(
        f"Ring features, 0.36-0.40 m ring at 5 mm (3,844 cells), one thread, {args.centers} centres"
    )
    print(
        f"{'method':<24}{'centres':>9}{'seconds':>10}{'centres/s':>12}{'vs grid':>10}{'peak MB':>10}"
    )
    for row in rows:
        rate = row["centers"] / row["seconds"]
        print(
            f"{row['method']:<24}{row['centers']:>9}{row['seconds']:>10.3f}{rate:>12.0f}"
            f"{fastest / rate:>9.0f}x{row['peak_mb']:>10.1f}"
        )
    grid_time = rows[0]["seconds"] * 2500 / rows[0]["centers"]
    print(
        f"\nfeature_grid for 2,500 centres: {grid_time:.3f} s (target <= 0.5 s); "
        f"speed-up over surfalize: {fastest / (rows[2]['centers'] / rows[2]['seconds']):.0f}x (target >= 50x)"
    )


if __name__ == "__main__":
    main()
