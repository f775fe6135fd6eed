"""Benchmark: the session's whole frame step on one core, as `travmap run` drives it.

Runs the simulated mission of a config (default: configs/near_field.yaml, front and near-field
cameras) over the first ``--path-m`` of its route, pinned to one core, and times every call of
the session: a camera frame's step (fuse, alarm checks, features ahead, predict, grid, advisory)
per camera, and the adhesion measurements between frames (the latent's update, the tracker).
Prints per camera the frame step's p50 / p90 / max, the session's own stage totals per frame
(SessionStats.timings_s), and the session's time per second of driving. #19's target: the frame
step <= 250 ms on one core with both cameras at their default rates.

It also fits, by least squares over the frames, what each kind of work the frame's budget
counts cost here (ms per unit: a cell of ring features, a re-fused frame, a keyframe's ICP, a
pose of the alarm checks and a cell of their map window), and prints them beside their prices in
``travmap.config.session.WORK_IN_FEATURE_CELLS``, in cells of ring features: the prices are
ratios, re-measure them when a kernel changes.

    python tools/bench_session.py [--config configs/near_field.yaml] [--map-resolution-m 0.002]
                                  [--path-m 0.8] [--out DIR]
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from pathlib import Path

if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from travmap.config import config_from_dict  # noqa: E402
from travmap.config.loading import load_config  # noqa: E402
from travmap.config.session import (  # noqa: E402
    FEATURE_CELL_MASK_CELLS,
    WORK_IN_FEATURE_CELLS,
)
from travmap.session.commands import run_session  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def shortened(config, path_m: float, resolution_m: float | None, out: Path):
    """The config with its route cut to its first path_m (a waypoints mission), the map at
    resolution_m if given, advisories off (every run drives the same route) and outputs in out."""
    data = config.model_dump(mode="json")
    waypoints = np.asarray(data["mission"]["waypoints_m"], dtype=float)
    start, end = waypoints[0], waypoints[1]
    direction = (end - start) / np.linalg.norm(end - start)
    data["mission"]["waypoints_m"] = [start.tolist(), (start + path_m * direction).tolist()]
    if resolution_m is not None:
        data["map"]["resolution_m"] = resolution_m
    data["session"].update(advisories=False, output_dir=str(out), run_name="bench_session")
    return config_from_dict(data, "bench_session")


def timed(times: list, fn):
    def call(*args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        times.append(time.perf_counter() - t0)
        return out

    return call


def work_of(session) -> dict[str, float]:
    """The session's work so far in the units its frame's budget counts (cells of ring features
    and :meth:`Session.work_counters`) and its stage times (ms)."""
    return {
        "feature_cell": session.stats.cells_featured * session.feature_cell_work,
        **session.work_counters(),
        **{f"{k}_ms": 1e3 * v for k, v in session.stats.timings_s.items()},
    }


def fitted_prices(rows: list[tuple[str, dict[str, float]]]) -> dict[str, tuple[float, float]]:
    """ms per unit of each kind of work the budget counts, each fitted on its own stage's time
    over the frames (camera, work and stage ms done in the frame) by least squares, with a fixed
    part per camera (mapping) or per frame that does the work (features; the checks' is their
    window): {kind: (ms per unit, fixed ms)}. A kind with too few frames that do it is left
    out."""
    cameras = sorted({c for c, _ in rows})
    fits = {}

    def fit(kinds, stage, fixed_columns):
        a = np.array([[w[k] for k in kinds] + fixed_columns(c, w) for c, w in rows])
        b = np.array([w.get(stage, 0.0) for _, w in rows])
        used = [i for i, k in enumerate(kinds) if np.count_nonzero(a[:, i]) >= 3]
        if not used:
            return
        a = a[:, used + list(range(len(kinds), a.shape[1]))]
        x, *_ = np.linalg.lstsq(a, b, rcond=None)
        fixed_ms = float(x[len(used)]) if len(x) > len(used) else 0.0
        for j, i in enumerate(used):
            fits[kinds[i]] = (float(x[j]), fixed_ms)

    fit(["registration", "refused_frame"], "mapping_ms",
        lambda c, w: [float(c == name) for name in cameras])  # fmt: skip
    fit(["feature_cell"], "features_ms", lambda c, w: [float(w["feature_cell"] > 0)])
    # a check always prepares its window: its cells stand for the fixed part
    fit(["check_pose", "check_window_cell"], "alarm_check_ms", lambda c, w: [])
    return fits


def full_coverage_cell_ms(centres: int = 300) -> float:
    """ms of one cell of the budget here: the ring features of the default seal on a fully known
    5 mm map (``tools/bench_features.py``'s problem; FEATURE_CELL_MASK_CELLS mask cells a
    centre), the best of three runs."""
    import sys

    sys.path.insert(0, str(REPO / "tools"))
    from bench_features import make_problem

    from travmap.surface.features import feature_grid

    heights, resolution_m, kernel, points = make_problem(centres)
    feature_grid(heights, resolution_m, kernel, points[:2])  # compiled once
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        feature_grid(heights, resolution_m, kernel, points)
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best / len(points) / (int(kernel.sum()) / FEATURE_CELL_MASK_CELLS)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--config", type=Path, default=REPO / "configs" / "near_field.yaml")
    parser.add_argument("--map-resolution-m", type=float, default=None)
    parser.add_argument("--path-m", type=float, default=0.8)
    parser.add_argument("--out", type=Path, default=None, help="keep the run here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        config = shortened(load_config(args.config), args.path_m, args.map_resolution_m, out)
        by_camera: dict[str, list[float]] = {}
        work_rows: list[tuple[str, dict[str, float]]] = []  # (camera, work and ms of a step)
        measurements: list[float] = []
        holder = {}

        def wrap(session) -> None:
            holder["session"] = session
            on_frame = session.on_frame

            def frame_step(frame):
                before = work_of(session)
                t0 = time.perf_counter()
                on_frame(frame)
                step_s = time.perf_counter() - t0
                by_camera.setdefault(frame.camera or "front", []).append(step_s)
                after = work_of(session)
                work_rows.append(
                    (frame.camera or "front", {k: after[k] - before.get(k, 0.0) for k in after})
                )
                holder["stages"] = dict(session.stats.timings_s)  # before the final flush
                holder["featured"] = session.stats.cells_featured
                holder["predicted"] = session.stats.cells_predicted

            session.on_frame = frame_step
            session.on_measurement = timed(measurements, session.on_measurement)

        t0 = time.perf_counter()
        report = run_session(config, out / "bench_session", on_session=wrap)
        wall_s = time.perf_counter() - t0
    session = holder["session"]
    frames = sum(len(v) for v in by_camera.values())
    cams = ", ".join(
        f"{c.name} {c.width_px}x{c.height_px} at {c.frame_rate_hz:g} Hz" for c in config.cameras
    )
    print(
        f"Session frame step, one core: {args.config.name}, map {config.map.resolution_m * 1e3:g} mm, "
        f"{args.path_m:g} m driven; cameras: {cams}"
    )
    print(f"{'camera':<10}{'frames':>8}{'step ms p50':>13}{'p90':>9}{'max':>9}{'mean':>9}")
    for name, times in sorted(by_camera.items()):
        t = np.array(times[1:]) * 1e3  # the first warms up
        print(
            f"{name:<10}{len(times):>8}{np.median(t):>13.1f}{np.percentile(t, 90):>9.1f}"
            f"{t.max():>9.1f}{t.mean():>9.1f}"
        )
    all_steps = np.concatenate([np.array(v[1:]) for v in by_camera.values()]) * 1e3
    print(
        f"{'all':<10}{frames:>8}{np.median(all_steps):>13.1f}{np.percentile(all_steps, 90):>9.1f}"
        f"{all_steps.max():>9.1f}{all_steps.mean():>9.1f}   (target: <= 250 ms a frame)"
    )
    print(
        f"adhesion measurements: {len(measurements)}, {1e3 * np.mean(measurements):.2f} ms each, "
        f"{1e3 * np.sum(measurements) / frames:.1f} ms per frame"
    )
    stages = holder["stages"]
    print("session stages per frame (ms): " + ", ".join(
        f"{k} {1e3 * v / frames:.1f}" for k, v in stages.items()))  # fmt: skip
    driven_s = float(report["mission"]["sim_time_s"])
    session_s = sum(sum(v) for v in by_camera.values()) + sum(measurements)
    print(
        f"session time per second of driving: {1e3 * session_s / driven_s:.0f} ms "
        f"({session_s:.1f} s over {driven_s:.1f} s simulated; whole run {wall_s:.0f} s with the "
        "simulator)"
    )
    print(
        f"cells featured per frame: {holder['featured'] / frames:.0f} "
        f"({session.feature_cell_work:.2f} cells of the budget each), "
        f"predicted per frame: {holder['predicted'] / frames:.0f}"
    )

    prices = fitted_prices(work_rows[1:])
    cell_ms = full_coverage_cell_ms()
    print(f"work the frame's budget counts, fitted over the frames (ms per unit; in cells of ring "
          f"features at full coverage, {cell_ms:.3f} ms a cell here, beside the price the budget "
          "counts):")  # fmt: skip
    for kind, (ms, fixed_ms) in prices.items():
        counted = 1.0 if kind == "feature_cell" else WORK_IN_FEATURE_CELLS[kind]
        print(f"  {kind:<18}{ms:10.3g} ms {ms / cell_ms:10.3g} cells (counted: {counted:g}; "
              f"fixed part {fixed_ms:.1f} ms)")  # fmt: skip


if __name__ == "__main__":
    main()
