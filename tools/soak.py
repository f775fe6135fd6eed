"""Soak benchmark: a long replay through the whole session, with per-frame latency and memory.

One closed lap of the default wall (up, across, down, back: 3.6 m, about 150 frames) is
simulated once and recorded (cached in ``--work``); the soak then replays it lap after lap,
time-shifted, through one :class:`travmap.session.Session` (mapping with the gtsam smoother,
ring features, calibrated prediction, grid, tracker) until ``--frames`` camera frames have
gone through. The odometry of each new lap starts where the robot physically started, so the
seam is an odometry step the jump guard re-bases; fixes and depth agree with the lap's truth.

Printed per block of 1,000 frames: p50 / p99 / max latency of a frame (everything the session
does for it, plus the messages since the previous frame), the rate that allows, the process RSS,
the smoother's keyframe count. Then, over all frames after warm-up, p50 and p99 of the frame step
(targets: p99 <= 500 ms, the default camera period, and <= 3 x p50), the growth of the RSS
(target < 10 %), the ratio of the last block's p50 to the first block's (target: flat, about 1),
and the mean time per frame of each stage. ``--whole-wall`` predicts the whole wall
incrementally within the frame budget (``session.feature_cells_per_frame``).

    python tools/soak.py [--frames 20000] [--warmup 2000] [--work runs/soak] [--camera 240x180]
                         [--corridor-width-m 0.8] [--predict-ahead-m 0.6] [--[no-]whole-wall]
                         [--set KEY=VALUE ...] [--json FILE]

The session settings change the work per frame (the ring features of the corridor cells are most
of it), not what the soak watches: whether memory and latency stay flat over time.
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import psutil

from travmap.config import apply_overrides, config_from_dict
from travmap.errors import ConfigError
from travmap.io.mcap_log import LogReader
from travmap.session import Session, load_predictor
from travmap.sources import replay_log

LAP = [[-0.3, 0.4], [-0.3, 1.6], [0.3, 1.6], [0.3, 0.4], [-0.3, 0.4]]


def lap_config(
    repo: Path,
    camera_px=None,
    corridor_width_m=None,
    predict_ahead_m=None,
    whole_wall=None,
    overrides=(),
):
    from travmap.config import load_config

    base = load_config(repo / "configs" / "default.yaml").model_dump(mode="json")
    base["mission"] = {**base["mission"], "waypoints_m": LAP}
    if camera_px is not None:
        base["camera"] = {"width_px": camera_px[0], "height_px": camera_px[1]}  # the first camera
    if corridor_width_m is not None:
        base["session"]["corridor_width_m"] = corridor_width_m
    if predict_ahead_m is not None:
        base["session"]["predict_ahead_m"] = predict_ahead_m
    if whole_wall is not None:
        base["session"]["whole_wall"] = whole_wall
    base["model"]["path"] = str(repo / "data" / "models" / "default.skops")
    return config_from_dict(apply_overrides(base, list(overrides)), "soak lap (+ --set)")


def record_lap(config, path: Path) -> None:
    from travmap.sim.mission import run_mission

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".partial")
    summary = run_mission(config, tmp)
    tmp.replace(path)
    print(f"recorded the lap: {summary.frames} frames, {summary.sim_time_s:.0f} s -> {path}")


def load_lap(path: Path) -> tuple[list[tuple], float]:
    """The lap's events in order: ("m", topic, t, data) and ("f", frame); and its duration (s)."""
    events: list[tuple] = []
    replay_log(
        LogReader(path),
        lambda topic, t, data: events.append(("m", topic, t, data)),
        lambda frame: events.append(("f", frame)),
    )
    times = [e[2] if e[0] == "m" else e[1].time_s for e in events]
    return events, max(times) + 0.5


def percentile_row(block: int, latencies: np.ndarray, rss_mb: float, keyframes: int) -> list:
    p50, p99, worst = np.percentile(latencies, [50, 99, 100]) * 1e3
    return [block, p50, p99, worst, 1e3 / p50, rss_mb, keyframes]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument("--warmup", type=int, default=2_000)
    parser.add_argument("--block", type=int, default=1_000)
    parser.add_argument("--work", type=Path, default=Path("runs/soak"))
    parser.add_argument("--json", type=Path, default=None, help="also write the table as JSON")
    parser.add_argument(
        "--camera",
        type=lambda v: tuple(int(p) for p in v.split("x")),
        default=None,
        help="camera size WxH (default: the default config's 480x360); a smaller camera makes the "
        "soak faster without changing what it watches (growth over time)",
    )
    parser.add_argument("--corridor-width-m", type=float, default=None, help="session setting")
    parser.add_argument("--predict-ahead-m", type=float, default=None, help="session setting")
    parser.add_argument(
        "--whole-wall",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="session.whole_wall (default: the config's)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key (dotted path, YAML value), e.g. "
        "--set session.feature_cells_per_frame=800 (the lap is recorded once per --work: a sim setting needs a fresh one)",
    )
    args = parser.parse_args()
    repo = Path(__file__).resolve().parents[1]
    try:
        config = lap_config(
            repo,
            args.camera,
            args.corridor_width_m,
            args.predict_ahead_m,
            args.whole_wall,
            args.set,
        )
    except ConfigError as exc:
        parser.error(str(exc))
    name = "lap" if args.camera is None else f"lap_{args.camera[0]}x{args.camera[1]}"
    lap_log = args.work / f"{name}.mcap"
    if not lap_log.exists():
        record_lap(config, lap_log)
    events, lap_s = load_lap(lap_log)
    frames_per_lap = sum(e[0] == "f" for e in events)
    predictor, _, _ = load_predictor(config)
    session = Session(config, predictor)
    process = psutil.Process(os.getpid())

    latencies: list[float] = []
    rows: list[list] = []
    rss_at: dict[int, float] = {}
    pending = 0.0  # message time since the last frame (s of wall clock)
    lap = 0
    warnings.simplefilter("ignore")
    started = time.perf_counter()
    while len(latencies) < args.frames:
        shift = lap * lap_s
        for event in events:
            t0 = time.perf_counter()
            if event[0] == "m":
                _, topic, t, data = event
                session.on_message(topic, t + shift, data)
                pending += time.perf_counter() - t0
                continue
            session.on_frame(replace(event[1], time_s=event[1].time_s + shift))
            latencies.append(time.perf_counter() - t0 + pending)
            pending = 0.0
            n = len(latencies)
            if n % args.block == 0:
                rss = process.memory_info().rss / 1e6
                rss_at[n] = rss
                block = np.asarray(latencies[-args.block :])
                rows.append(percentile_row(n, block, rss, len(session.mapper.smoother.keyframes)))
                r = rows[-1]
                print(
                    f"{r[0]:>7d} frames  p50 {r[1]:7.1f} ms  p99 {r[2]:7.1f} ms  "
                    f"max {r[3]:7.1f} ms  {r[4]:5.1f} Hz  RSS {r[5]:7.1f} MB  keyframes {r[6]}",
                    flush=True,
                )
            if n >= args.frames:
                break
        lap += 1
    wall_s = time.perf_counter() - started

    after = [r for r in rows if r[0] > args.warmup]
    steady = np.asarray(latencies[args.warmup :]) * 1e3
    p50, p99 = np.percentile(steady, [50, 99]) if len(steady) else (float("nan"),) * 2
    growth = (after[-1][5] / after[0][5] - 1) if len(after) >= 2 else float("nan")
    drift = (after[-1][1] / after[0][1]) if len(after) >= 2 else float("nan")
    print()
    header = ["frames", "p50_ms", "p99_ms", "max_ms", "rate_hz", "rss_mb", "keyframes"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in rows:
        print(
            f"| {r[0]} | {r[1]:.1f} | {r[2]:.1f} | {r[3]:.1f} | {r[4]:.1f} | {r[5]:.0f} | {r[6]} |"
        )
    stats = session.mapper.stats
    summary = {
        "frames": len(latencies),
        "laps": lap,
        "frames_per_lap": frames_per_lap,
        "wall_time_s": round(wall_s, 1),
        "rss_growth_after_warmup": round(growth, 4),
        "p50_last_over_first_after_warmup": round(drift, 3),
        "odometry_jumps": stats.odometry_jumps,
        "refusions": stats.refusions,
        "fixes_rejected": session.mapper.smoother.stats.fixes_rejected,
        "timeline_entries": len(session.record.timeline),
        "p50_ms_after_warmup": round(float(p50), 1),
        "p99_ms_after_warmup": round(float(p99), 1),
        "cells_featured_per_frame": round(session.stats.cells_featured / len(latencies), 1),
        "cells_predicted_per_frame": round(session.stats.cells_predicted / len(latencies), 1),
        **{
            f"{stage}_ms_per_frame": round(1e3 * t / len(latencies), 1)
            for stage, t in session.stats.timings_s.items()
        },
    }
    print()
    for k, v in summary.items():
        print(f"{k:>34}: {v}")
    verdict = growth < 0.10 and drift < 1.5 and p99 <= 500 and p99 <= 3 * p50
    print(
        f"{'verdict':>34}: {'PASS' if verdict else 'FAIL'} "
        "(RSS growth < 10 %, p50 flat, p99 <= 500 ms and <= 3 x p50)"
    )
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "summary": summary}, indent=2))


if __name__ == "__main__":
    main()
