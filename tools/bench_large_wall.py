"""Benchmark: a 50 m x 20 m wall at 5 mm (40 million cells) mapped in bounded memory, on one core.

The robot sweeps the whole wall in horizontal lanes (a lawnmower) and every camera frame is fused
into a :class:`travmap.mapping.tiles.TiledElevationMap` (256-cell tiles, ``--tiles`` held in
memory, the rest on disk). The frames are real renders (open3d ray casting, the stereo noise
model) of a 2 m x 3 m realistic C1 wall, taken at 24 poses and shifted to each pose of the sweep:
the simulator cannot hold a 50 m x 20 m wall at its 1 mm ground-truth resolution (10^9 cells), so
the texture repeats; the map's work and memory are the same as for a unique wall.

Printed: frames, fused points and cells, frames per second, the process RSS sampled every 200
frames (max and growth after the first lane), tiles held / stored / written / read back, the disk
used, the memory the same map would need as dense layers, and the export of the map as a tiled,
sparse GeoTIFF (time, size, RSS after it).

    python tools/bench_large_wall.py [--width 50] [--height 20] [--tiles 64] [--lane 0.7]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

import numpy as np  # noqa: E402
import psutil  # noqa: E402

from travmap.config import config_from_dict  # noqa: E402
from travmap.frames import pose2_to_transform  # noqa: E402
from travmap.mapping.elevation import STORED_LAYERS, MapParams  # noqa: E402
from travmap.mapping.tiles import TiledElevationMap  # noqa: E402
from travmap.sensing.camera import project_depth  # noqa: E402
from travmap.sim.camera import CameraModel, Open3DRenderer  # noqa: E402
from travmap.sim.sensors import noisy_depth  # noqa: E402
from travmap.sim.surfaces import WallSpec, generate_wall  # noqa: E402


def rendered_frames(cfg, camera, n: int = 24):
    """(points relative to the body position (N, 3), sensor variances (N,)) of n rendered frames."""
    wall = generate_wall(WallSpec("realistic", "C1", 3, (2.0, 3.0), (-1.0, -0.5), 0.001))
    renderer = Open3DRenderer(wall, camera, 0.003)
    rng = np.random.default_rng(0)
    out = []
    for k in range(n):
        x, y = -0.3 + 0.6 * (k % 4) / 3, 0.5 + 0.05 * k
        T = pose2_to_transform(x, y, 0.0)
        depth = noisy_depth(renderer.depth(T @ camera.T_body_cam), camera, rng, cfg.camera)
        points, variance = project_depth(depth, camera, T @ camera.T_body_cam)
        points[:, :2] -= (x, y)
        out.append((points, variance))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--width", type=float, default=50.0, help="wall width (m)")
    parser.add_argument("--height", type=float, default=20.0, help="wall height (m)")
    parser.add_argument("--resolution", type=float, default=0.005, help="cell size (m)")
    parser.add_argument("--tiles", type=int, default=64, help="tiles held in memory")
    parser.add_argument("--lane", type=float, default=0.7, help="lane spacing (m)")
    parser.add_argument("--step", type=float, default=0.3, help="distance between frames (m)")
    args = parser.parse_args()

    cfg = config_from_dict({})
    camera = CameraModel(cfg.camera)
    frames = rendered_frames(cfg, camera)
    ny, nx = int(round(args.height / args.resolution)), int(round(args.width / args.resolution))
    tile_dir = Path(tempfile.mkdtemp(prefix="travmap-large-wall-"))
    m = TiledElevationMap(
        args.resolution,
        (ny, nx),
        (0.0, 0.0),
        MapParams.from_config(cfg.map),
        tile_cells=256,
        tiles_in_memory=args.tiles,
        tile_dir=tile_dir,
    )
    process = psutil.Process(os.getpid())
    cov = np.diag([1e-6] * 3 + [4e-6] * 3)
    margin = 0.5
    lanes = np.arange(margin, args.height - margin + 1e-9, args.lane)
    xs = np.arange(margin, args.width - margin + 1e-9, args.step)
    rss: list[tuple[int, float]] = []
    n = points_fused = cells_updated = 0
    first_lane_rss = None
    t_start = time.perf_counter()
    for lane, y in enumerate(lanes):
        for x in xs if lane % 2 == 0 else xs[::-1]:
            points, variance = frames[n % len(frames)]
            p = points.copy()
            p[:, 0] += x
            p[:, 1] += y
            stats = m.fuse_points(p, variance, pose2_to_transform(x, y, 0.0), cov, n * 0.5)
            points_fused += stats.points_used
            cells_updated += stats.cells_updated
            n += 1
            if n % 200 == 0:
                rss.append((n, process.memory_info().rss / 1e6))
        if lane == 0:
            first_lane_rss = process.memory_info().rss / 1e6
    elapsed = time.perf_counter() - t_start
    rss.append((n, process.memory_info().rss / 1e6))
    m.flush()
    disk = sum(f.stat().st_size for f in tile_dir.glob("tile_*.npz"))
    known = m.known_cells()
    dense_bytes = ny * nx * sum(np.dtype(d).itemsize for d, _ in STORED_LAYERS.values())
    rss_values = [r for _, r in rss]
    t_export = time.perf_counter()
    geotiff = m.export_geotiff(tile_dir / "map.tif")
    export_s = time.perf_counter() - t_export
    export_rss = process.memory_info().rss / 1e6
    tile_mb = 256 * 256 * sum(np.dtype(d).itemsize for d, _ in STORED_LAYERS.values()) / 1e6

    print(
        f"Mapping a {args.width:g} m x {args.height:g} m wall at {args.resolution * 1e3:g} mm "
        f"({ny * nx / 1e6:.0f} M cells), one core, 256-cell tiles, {args.tiles} in memory"
    )
    rows = [
        ("frames fused", f"{n:,}"),
        ("lanes", f"{len(lanes)} x {len(xs)} frames"),
        ("points fused", f"{points_fused:,}"),
        ("frames per second", f"{n / elapsed:.1f}"),
        ("ms per frame (mean)", f"{elapsed / n * 1e3:.1f}"),
        ("known cells", f"{known:,} ({known / (ny * nx):.0%} of the wall)"),
        ("RSS after the first lane (MB)", f"{first_lane_rss:.0f}"),
        ("RSS max / last (MB)", f"{max(rss_values):.0f} / {rss_values[-1]:.0f}"),
        (
            "RSS growth after the first lane",
            f"{(rss_values[-1] / first_lane_rss - 1):+.1%}",
        ),
        ("tiles held (max) x MB per tile", f"{m.tiles_held} x {tile_mb:.2f}"),
        ("tiles stored / created", f"{m.tiles_stored} / {m.tile_stats.created}"),
        ("tile writes / read-backs", f"{m.tile_stats.writes} / {m.tile_stats.loads}"),
        ("disk used by tiles (MB)", f"{disk / 1e6:.0f}"),
        ("the same map dense (MB)", f"{dense_bytes / 1e6:.0f}"),
        ("GeoTIFF export (s) / size (MB)", f"{export_s:.1f} / {geotiff.stat().st_size / 1e6:.0f}"),
        ("RSS after the export (MB)", f"{export_rss:.0f}"),
    ]
    width = max(len(k) for k, _ in rows)
    print("| quantity | value |\n|---|---|")
    for k, v in rows:
        print(f"| {k:<{width}} | {v} |")
    shutil.rmtree(tile_dir, ignore_errors=True)


if __name__ == "__main__":
    main()
