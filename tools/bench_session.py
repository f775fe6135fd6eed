"""Benchmark: the session's whole frame step on one core, as `travmap run` drives it.

Runs the simulated mission of a config (default: configs/near_field.yaml, front and near-field
cameras) over the first ``--path-m`` of its route, pinned to one core, and times every call of
the session: a camera frame's step (fuse, alarm checks, features ahead, predict, grid, advisory)
per camera, and the adhesion measurements between frames (the latent's update, the tracker).
Prints per camera the frame step's p50 / p90 / max, the session's own stage totals per frame
(SessionStats.timings_s), and the session's time per second of driving. #19's target: the frame
step <= 250 ms on one core with both cameras at their default rates.

    python tools/bench_session.py [--config configs/near_field.yaml] [--map-resolution-m 0.002]
                                  [--path-m 0.8] [--out DIR]
"""

from __future__ import annotations

import argparse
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
        measurements: list[float] = []
        holder = {}

        def wrap(session) -> None:
            holder["session"] = session
            on_frame = session.on_frame

            def frame_step(frame):
                t0 = time.perf_counter()
                on_frame(frame)
                by_camera.setdefault(frame.camera or "front", []).append(time.perf_counter() - t0)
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


if __name__ == "__main__":
    main()
