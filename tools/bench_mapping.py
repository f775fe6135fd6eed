"""Benchmark: fusing 480x360 depth frames into the elevation map, on one core.

Rows: travmap's fusion (projection + per-cell aggregation + pose variance +
gated Kalman update + interpolation) per frame, and a straightforward per-point
Python loop of a sequential 1-D Kalman update of the same points (what simple
implementations do: one update per point), in frames and points per second;
the memory of the map's layers for a 10 m x 10 m wall at 5 mm; and the fused map
against the true wall (each frame's pose off by an error drawn from the pose
covariance the fusion is told): RMSE of measured cells and the fraction of true
heights within 1 and 2 sigma, which mapping.md section 5 asks to be 0.683 and
0.954 within 3 points, as the mean (and range) over --pose-draws draws of the
noise and the pose errors: the cells of one draw share its 30 pose errors, so
one draw alone says little (within 1 sigma 0.67-0.79 over eight).

Then two cameras on a 2 mm map, as #19's near-field set-up has them: the default front camera
(480x360, 2 Hz) and a near-field stereo pair (640x480, 18 mm baseline, 0.15 m above the wall
ahead of the seal, pitched 60 deg, 4 Hz) whose frames are aligned to the map and whose rays
bound the cells they pass over; the near camera renders from a mesh at the truth's 1 mm. Per camera: the
render time (frames/s; target >= 10) and the fusion time per frame (projection .. occlusion
bound; target <= 30 ms), and the fusion time per second of driving at the cameras' rates.

    python tools/bench_mapping.py [--frames 30] [--pose-draws 8] [--no-two-cameras]
"""

from __future__ import annotations

import argparse
import math
import os
import time

if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

import numpy as np  # noqa: E402

from travmap.config import config_from_dict  # noqa: E402
from travmap.config.presets import NEAR_FIELD_CAMERA  # noqa: E402
from travmap.frames import make_transform, pose2_to_transform, so3_exp  # noqa: E402
from travmap.mapping.elevation import ElevationMap  # noqa: E402
from travmap.mapping.mapper import fuse_depth, map_accuracy  # noqa: E402
from travmap.sensing.camera import project_depth  # noqa: E402
from travmap.sim.camera import CameraModel, Open3DRenderer  # noqa: E402
from travmap.sim.fields import downsample_mean
from travmap.sim.sensors import noisy_depth  # noqa: E402
from travmap.sim.surfaces import WallSpec, generate_wall  # noqa: E402


def per_point_loop(m: ElevationMap, points: np.ndarray, variance: np.ndarray) -> None:
    """The naive reference: one Python-level Kalman update per point."""
    res, (x0, y0) = m.resolution_m, m.origin_m
    for (x, y, z), v in zip(points, variance, strict=True):
        col, row = int((x - x0) // res), int((y - y0) // res)
        if not (0 <= row < m.shape[0] and 0 <= col < m.shape[1]):
            continue
        h, s2 = m.elevation[row, col], m.variance[row, col]
        if not math.isfinite(h):
            m.elevation[row, col], m.variance[row, col] = z, v
        else:
            m.elevation[row, col] = (v * h + s2 * z) / (s2 + v)
            m.variance[row, col] = s2 * v / (s2 + v)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument(
        "--pose-draws",
        type=int,
        default=8,
        help="draws of the sensor noise and pose errors the calibration row is averaged over "
        "(every cell of one draw shares its 30 pose errors, so one draw's share within 1 sigma "
        "varies by +-0.06)",
    )
    parser.add_argument(
        "--two-cameras",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also the front + near-field cameras on a 2 mm map",
    )
    args = parser.parse_args()
    if args.pose_draws < 1 or args.frames < 2:
        parser.error("--pose-draws must be at least 1 and --frames at least 2")
    cfg = config_from_dict({"map": {"size_m": [2.0, 3.0], "origin_m": [-1.0, -0.5]}})
    camera = CameraModel(cfg.camera)
    wall = generate_wall(WallSpec("realistic", "C1", 3, (2.0, 3.0), (-1.0, -0.5), 0.001))
    renderer = Open3DRenderer(wall, camera, 0.003)
    cov = np.diag([1e-6] * 3 + [4e-6] * 3)  # (omega, rho): 1 mrad, 2 mm per axis
    poses = [pose2_to_transform(0.0, 0.4 + 0.025 * k, math.pi / 2) for k in range(args.frames)]
    rendered = [renderer.depth(T @ camera.T_body_cam) for T in poses]
    truth = downsample_mean(wall.heights_m, 5)
    draws = []  # the calibration of each draw of the sensor noise and the pose errors
    for draw in range(args.pose_draws):
        rng = np.random.default_rng(draw)
        frames = []
        for T, depth in zip(poses, rendered, strict=True):
            depth = noisy_depth(depth, camera, rng, cfg.camera)
            # the pose the robot believes: the true one with an error drawn from the covariance
            # it is told (right perturbation), so the calibration row measures what the model
            # claims
            xi = rng.multivariate_normal(np.zeros(6), cov)
            frames.append((depth, T @ make_transform(so3_exp(xi[:3]), xi[3:])))
        m = ElevationMap.from_config(cfg)
        times, points = [], 0
        for k, (depth, T) in enumerate(frames):
            t0 = time.perf_counter()
            p, v = project_depth(depth, camera, T @ camera.T_body_cam)
            m.fuse_points(p, v, T, cov, float(k))
            times.append(time.perf_counter() - t0)
            points += len(p)
        draws.append(map_accuracy(m, truth))
        if draw == 0:
            fast_times, first_frames = times[1:], frames  # the first frame warms up
            per_frame_points = points / len(frames)
    fast = float(np.median(fast_times))
    frames = first_frames
    loop_map = ElevationMap.from_config(cfg)
    p, v = project_depth(frames[0][0], camera, frames[0][1] @ camera.T_body_cam)
    t0 = time.perf_counter()
    per_point_loop(loop_map, p, v)
    slow = time.perf_counter() - t0
    big = ElevationMap(0.005, (2000, 2000), (0.0, 0.0))
    layer_bytes = sum(part.nbytes for part in big.window(0, 2000, 0, 2000).values())
    print(
        f"Fusing 480x360 depth frames into a 5 mm map, one core ({len(frames)} frames, "
        f"{per_frame_points:,.0f} valid points per frame)"
    )
    print(f"{'method':<44}{'ms/frame':>10}{'points/s':>14}")
    print(
        f"{'travmap fuse (projection .. interpolation)':<44}{fast * 1e3:>10.2f}{per_frame_points / fast:>14,.0f}"
    )
    print(f"{'per-point Python loop (update only)':<44}{slow * 1e3:>10.1f}{len(p) / slow:>14,.0f}")
    print(
        f"speed-up: {slow / fast:.0f}x; p90 of travmap's fuse: {np.percentile(fast_times, 90) * 1e3:.2f} ms (target <= 10 ms)"
    )
    print(
        f"10 m x 10 m map at 5 mm (4 M cells): {layer_bytes / 1e6:.0f} MB of layers (target <= 200 MB)"
    )
    rmse, one, two = (
        np.array([d[k] for d in draws])
        for k in ("rmse_measured_m", "within_1_sigma", "within_2_sigma")
    )
    print(
        f"map vs truth ({draws[0]['measured_cells']:,} measured cells), over {len(draws)} draws of "
        f"the noise and the pose errors: RMSE {rmse.mean() * 1e3:.2f} mm, within 1 / 2 sigma "
        f"{one.mean():.3f} / {two.mean():.3f} (range {one.min():.3f}-{one.max():.3f} / "
        f"{two.min():.3f}-{two.max():.3f}; mapping.md: 0.683 / 0.954 within 0.03)"
    )
    if args.two_cameras:
        two_cameras(wall, cov, args.frames)


def two_cameras(wall, cov, n_frames: int) -> None:
    """The front and the near-field camera fusing into one 2 mm map along a straight drive."""
    cfg = config_from_dict(
        {
            "map": {
                "size_m": [2.0, 3.0],
                "origin_m": [-1.0, -0.5],
                "resolution_m": 0.002,
            },
            "cameras": [{"name": "front"}, NEAR_FIELD_CAMERA],
        }
    )
    front, near = (CameraModel(c) for c in cfg.cameras)
    renderers = {
        "front": Open3DRenderer(wall, front, 0.003),
        "near": Open3DRenderer(wall, near, 0.001),  # a mesh at the truth's resolution
    }
    m = ElevationMap.from_config(cfg)
    rng = np.random.default_rng(1)
    speed_m_s = 0.05
    timings = {"front": ([], []), "near": ([], [])}
    events = sorted(
        [(k / cam.config.frame_rate_hz, cam) for cam in (front, near) for k in range(n_frames)],
        key=lambda e: (e[0], e[1].name),
    )
    for t, cam in events:
        T = pose2_to_transform(0.0, 0.4 + speed_m_s * t, math.pi / 2)
        T_cam = T @ cam.T_body_cam
        r0 = time.perf_counter()
        depth = renderers[cam.name].depth(T_cam)
        r1 = time.perf_counter()
        depth = noisy_depth(depth, cam, rng, cam.config)
        xi = rng.multivariate_normal(np.zeros(6), cov)
        T_believed = T @ make_transform(so3_exp(xi[:3]), xi[3:])
        f0 = time.perf_counter()
        fuse_depth(m, depth, None, cam, T_believed, cov, t)
        f1 = time.perf_counter()
        timings[cam.name][0].append(r1 - r0)
        timings[cam.name][1].append(f1 - f0)
    print()
    print(
        "Two cameras on a 2 mm map, one core (front 480x360 at 2 Hz, 3 mm render mesh; near-field "
        "640x480 at 4 Hz, aligned, occlusion bound, 1 mm mesh)"
    )
    print(
        f"{'camera':<10}{'frames':>8}{'render ms':>11}{'render fps':>12}{'fuse ms p50':>13}{'fuse ms p90':>13}"
    )
    per_second = 0.0
    for cam in (front, near):
        render, fuse = (np.array(x[1:]) for x in timings[cam.name])  # the first warms up
        per_second += cam.config.frame_rate_hz * float(np.median(fuse))
        print(
            f"{cam.name:<10}{len(fuse):>8}{np.median(render) * 1e3:>11.1f}"
            f"{1.0 / np.median(render):>12.1f}{np.median(fuse) * 1e3:>13.1f}"
            f"{np.percentile(fuse, 90) * 1e3:>13.1f}"
        )
    print(
        f"fusion per second of driving at those rates: {per_second * 1e3:.0f} ms "
        "(targets: <= 30 ms per frame, >= 10 render frames/s per camera)"
    )


if __name__ == "__main__":
    main()
