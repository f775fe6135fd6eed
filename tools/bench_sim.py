"""Benchmark: the simulator's renderers, physics and logs, on one core.

Rows: depth rendering at 480x360 by open3d ray casting (depth only, and depth
plus the textured grey image) and by pybullet's TinyRenderer, on walls of two
sizes; the physics alone (pybullet + the adhesion model, no camera) as a
real-time factor; a whole recorded mission (setup included) with its log size
per simulated minute. The process is pinned to one core.

    python tools/bench_sim.py
"""

from __future__ import annotations

import functools
import math
import os
import tempfile
import time
from pathlib import Path

if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

import numpy as np  # noqa: E402

from travmap.config import config_from_dict  # noqa: E402
from travmap.sim.camera import CameraModel, Open3DRenderer, PyBulletRenderer  # noqa: E402
from travmap.sim.mission import run_mission  # noqa: E402
from travmap.sim.surfaces import WallSpec, generate_wall  # noqa: E402
from travmap.sim.world import World  # noqa: E402


def timed(fn, n):  # fn is called right away, so late binding of loop variables is fine
    fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()
    print("Simulator benchmark, one core")
    print(f"{'what':<52}{'value':>12}  unit")
    for size in ((2.0, 3.0), (4.0, 4.0)):
        cfg = config_from_dict(
            {"sim": {"wall": {"size_m": list(size), "origin_m": [-size[0] / 2, -0.5]}}}
        )
        wall = generate_wall(WallSpec("realistic", "C1", 3, size, (-size[0] / 2, -0.5), 0.001))
        camera = CameraModel(cfg.camera)
        t0 = time.perf_counter()
        renderer = Open3DRenderer(wall, camera, cfg.sim.render_resolution_m)
        build = time.perf_counter() - t0
        world = World(wall, cfg)
        world.reset(0.0, 0.6, math.pi / 2)
        T_mc = world.T_map_body() @ camera.T_body_cam
        label = f"{size[0]:.0f} m x {size[1]:.0f} m wall"
        print(
            f"{'open3d mesh build, ' + label + f' ({renderer.n_triangles / 1e6:.1f} M triangles)':<52}{build:>12.2f}  s"
        )
        fps = 1 / timed(functools.partial(renderer.depth, T_mc), 10)
        print(f"{'open3d depth, ' + label:<52}{fps:>12.1f}  frames/s")
        fps = 1 / timed(functools.partial(renderer.depth_and_grey, T_mc), 10)
        print(f"{'open3d depth + grey, ' + label:<52}{fps:>12.1f}  frames/s")
        pb = PyBulletRenderer(world.client, camera)
        fps = 1 / timed(functools.partial(pb.depth, T_mc), 3)
        print(f"{'pybullet TinyRenderer depth, ' + label:<52}{fps:>12.1f}  frames/s")
        world.command(0.05, 0.0, 0.0)
        world.advance(0.5)
        t0 = time.perf_counter()
        world.advance(10.0)
        print(
            f"{'physics (pybullet + adhesion model), ' + label:<52}{10.0 / (time.perf_counter() - t0):>12.1f}  x real time"
        )
        world.close()
    cfg = config_from_dict(
        {
            "sim": {
                "wall": {"size_m": [2.0, 3.0], "origin_m": [-1.0, -0.5]},
                "mission": {"waypoints_m": [[0.0, 0.4], [0.0, 2.0]]},
            }
        }
    )
    with tempfile.TemporaryDirectory() as tmp:
        summary = run_mission(cfg, Path(tmp) / "m.mcap")
    d = summary.as_dict()
    print(
        f"{'mission 1.6 m at 5 cm/s: real-time factor (with setup)':<52}{d['real_time_factor']:>12.1f}  x real time"
    )
    print(f"{'mission: log size':<52}{d['log_mb_per_sim_minute']:>12.1f}  MB per simulated minute")
    print("targets: depth >= 20 frames/s on one core; physics >= 5 x real time")
    _ = np


if __name__ == "__main__":
    main()
