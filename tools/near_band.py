"""The near-field camera's band: how finely and how honestly the map holds the wall just ahead.

Drives the first ``--distance-m`` of a simulated mission with the front and the near-field
camera (``configs/near_field.yaml``) on a fine map (``--map-resolution-m``, the render mesh at
the truth's 1 mm), from the depth noise model or, with ``--stereo``, from rendered left/right
pairs through SGBM. Then, at centres every 2 cm along the band the near camera saw (the driven route moved ahead by
where the camera's view meets the wall), over a square window of
``--window-mm`` (the high-pass: each window's best-fit plane is removed from map and truth, so
the pose's absolute offset and tilt do not count; ``travmap.mapping.local_accuracy``): the RMS
of the levelled map against the levelled truth and the share of the residuals within 1 / 2
shape sigma (68 % / 95 % when calibrated). ``band_shift_removed`` is the same with each
window's best sub-cell shift along the wall removed too (the rest of the absolute pose error).
The window fits inside the band the near camera sees (about 0.26 m wide and 0.45-0.70 m ahead
of the robot centre with the shipped mount).

``--rig`` replaces the near camera by the seal-wide rig (``travmap.config.presets.near_field_rig``:
three pairs side by side). ``--rings`` measures as the ring features see it instead of over square
windows: the seal ring (``seal_ring``) centred every 2 cm along the route where the whole ring lies
within the band's reach along the route (from where the band first meets the wall plus the ring's
outer radius, to the route's end plus the band's far edge less it); with ``--rig`` that is every
part of the ring, with the one near camera only its front and back arcs.

``--set KEY=VALUE`` sets a near camera's key, ``--map-set KEY=VALUE`` a key of the map section
(``--map-set frame_inclinometer=true``: as ``configs/near_rig.yaml`` maps). ``--block PX``
sets the near camera's SGBM block. ``--calibrate`` first calibrates the near pair's matcher
at that block as ``tools/calibrate_sgbm.py --camera near`` does (rendered frames of known
depth on walls other than the one measured): the sub-pixel correction table, the disparity
noise left after it (the noise model the fusion is told) and the error's
correlation area (``sgbm_correlated_pixels``), and prints them for the camera's config section.

    python tools/near_band.py [--stereo] [--block 5] [--calibrate] [--wall realistic,C1,7]
                              [--set KEY=VALUE] [--map-set KEY=VALUE] [--rig] [--rings]
                              [--distance-m 0.5] [--map-resolution-m 0.002] [--window-mm 82]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CENTRE_SPACING_M = 0.02
CALIBRATION_FRAMES = 6  # per calibration wall, as tools/calibrate_sgbm.py


def calibrate_near(camera) -> dict:
    """The near camera's SGBM settings measured at its block size on calibrate_sgbm's fit walls:
    the sub-pixel table, the disparity noise (px) left after it, the correlation area (px)."""
    sys.path.insert(0, str(REPO / "tools"))
    from calibrate_sgbm import FIT_WALLS, rendered_disparities, residual_stats, subpixel_table

    pairs = rendered_disparities(camera, FIT_WALLS, CALIBRATION_FRAMES)
    table, _, _ = subpixel_table(pairs)
    left = residual_stats(pairs, table)
    return {
        "sgbm_subpixel_correction_px": [round(float(v), 3) for v in table],
        "disparity_noise_px": round(left["sigma_px"], 3),
        "sgbm_correlated_pixels": round(left["correlation_area_px"], 1),
    }


def band_ahead_m(camera) -> tuple[float, float]:
    """How far ahead of the robot centre (m, along its heading) the near camera's view meets a
    flat wall: from the lowest ray (pitch + half the vertical field of view) to the highest,
    the latter at most max_depth_m along the ray."""
    x, _, h = camera.mount_position_m
    pitch, half = np.radians(camera.pitch_deg), np.radians(camera.vertical_fov_deg) / 2
    steep, shallow = min(pitch + half, np.pi / 2), pitch - half
    far = min(h / np.tan(shallow), camera.max_depth_m * np.cos(shallow))
    return float(x + h / np.tan(steep)), float(x + far)


def band_config(args, near_overrides: dict):
    from travmap.config import apply_overrides, load_config

    config = load_config(args.config)
    data = config.model_dump(mode="json")
    family, roughness, seed = args.wall.split(",")
    data["sim"]["wall"].update(family=family, roughness_class=roughness, seed=int(seed))
    data["sim"]["render_resolution_m"] = 0.001
    data["sim"]["tethered"] = True
    if args.stereo:
        data["sim"].update(record_depth=False, record_stereo=True)
    data["map"]["resolution_m"] = args.map_resolution_m
    apply_overrides(data, [f"map.{item}" for item in args.map_set])
    (x0, y0), (x1, y1) = data["mission"]["waypoints_m"][:2]
    length = float(np.hypot(x1 - x0, y1 - y0))
    end = np.array([x0, y0]) + min(args.distance_m / length, 1.0) * np.array([x1 - x0, y1 - y0])
    data["mission"]["waypoints_m"] = [[x0, y0], end.tolist()]
    near_names = {args.camera}
    if args.rig:
        from travmap.config.presets import near_field_rig

        rig = near_field_rig()
        others = [c for c in data["cameras"] if c["name"] != args.camera]
        data["cameras"] = others[:1] + rig + others[1:]
        near_names = {c["name"] for c in rig}
    for camera in data["cameras"]:
        if camera["name"] in near_names:
            camera.update(near_overrides)
    data["session"]["advisories"] = False
    from travmap.config import config_from_dict

    return config_from_dict(data, f"near band ({args.config})")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=REPO / "configs" / "near_field.yaml")
    parser.add_argument("--camera", default="near", help="the near-field camera's name")
    parser.add_argument("--stereo", action="store_true", help="SGBM on rendered pairs")
    parser.add_argument("--block", type=int, default=None, help="the near camera's SGBM block")
    parser.add_argument("--calibrate", action="store_true", help="calibrate the near matcher first")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a near camera setting (YAML value), e.g. --set cell_sigma_floor_m=0.0004",
    )
    parser.add_argument(
        "--map-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a map setting (YAML value), e.g. --map-set frame_inclinometer=true",
    )
    parser.add_argument("--wall", default="normed,C1,7", help="family,class,seed")
    parser.add_argument("--distance-m", type=float, default=0.5)
    parser.add_argument("--map-resolution-m", type=float, default=0.002)
    parser.add_argument("--window-mm", type=float, default=82.0)
    parser.add_argument("--rig", action="store_true", help="the seal-wide rig of three pairs")
    parser.add_argument("--rings", action="store_true", help="measure on seal rings, not windows")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    from travmap import polyline
    from travmap.config import apply_overrides
    from travmap.errors import TravmapError
    from travmap.mapping.mapper import Mapper, local_accuracy, map_accuracy
    from travmap.route import mission_path
    from travmap.sim.fields import downsample_mean
    from travmap.sim.mission import run_mission
    from travmap.sim.surfaces import wall_from_config
    from travmap.surface.masks import seal_ring

    overrides: dict = {} if args.block is None else {"sgbm_block_size": args.block}
    try:
        overrides |= apply_overrides({}, args.set)
        config = band_config(args, overrides)
        cameras = {c.name: c for c in config.cameras}
        if args.camera not in cameras:
            print(f"--camera {args.camera!r}: the config has {', '.join(cameras)}", file=sys.stderr)
            return 2
        if args.calibrate:
            overrides |= calibrate_near(cameras[args.camera])
            print("calibrated:", json.dumps(overrides), flush=True)
            config = band_config(args, overrides)
    except TravmapError as exc:
        print(exc, file=sys.stderr)
        return 2
    wall = wall_from_config(config.sim.wall)
    mapper = Mapper(config)
    started = time.perf_counter()
    run_mission(config, None, wall=wall, on_frame=mapper.on_frame, on_message=mapper.handle)
    mapper.finish_refusion()
    elapsed = time.perf_counter() - started
    m = mapper.map
    truth = downsample_mean(wall.heights_m, int(round(m.resolution_m / wall.resolution_m)))
    route = mission_path(config.mission)
    side = 2 * int(round(args.window_mm / 1e3 / m.resolution_m / 2)) + 1
    window = np.ones((side, side), bool)
    near, half_window_m = cameras[args.camera], side * m.resolution_m / 2
    if args.rings:
        window = seal_ring(config.robot, m.resolution_m)
        half_window_m = config.robot.outer_seal_outer_radius_m
    lo_m, hi_m = band_ahead_m(near)
    direction = (route[-1] - route[0]) / polyline.length(route)
    first = route[0] + (lo_m + half_window_m) * direction
    last = route[-1] + (hi_m - half_window_m) * direction
    line = np.vstack([first, last])
    centres, _ = polyline.points_between(line, 0.0, polyline.length(line), CENTRE_SPACING_M)
    band = local_accuracy(m, truth, window, m.cells_of(centres), 0.9)
    band_shift_removed = local_accuracy(
        m, truth, window, m.cells_of(centres), 0.9, remove_shift=True
    )
    out = {
        "wall": args.wall,
        "stereo": args.stereo,
        "near_camera": {k: v for k, v in overrides.items() if k != "sgbm_subpixel_correction_px"},
        "block_px": next(c for c in config.cameras if c.name == args.camera).sgbm_block_size,
        "window_cells": window.shape[0],
        "region": "seal ring" if args.rings else "square window",
        "frames": dict(mapper.stats.frames_by_camera),
        "mission_s": round(elapsed, 1),
        "band": band,
        "band_shift_removed": band_shift_removed,
        "absolute": map_accuracy(m, truth),
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
