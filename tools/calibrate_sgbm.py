"""Calibrate a camera's SGBM sub-pixel correction against frames of known geometry.

OpenCV's StereoSGBM interpolates each disparity to 1/16 px, and its interpolation is biased: the
error depends on where the true disparity falls between two integers (pixel locking). On the
simulator's frames the default matcher (5 px block, 3-way mode) is off by -0.26 to +0.08 px
depending on that fraction, -0.065 px on average: about 1 mm of depth at 0.8 m with the default
camera. The error is a function of the measured fraction too, so it can be taken out: this tool
renders frames of simulated walls at known poses (their true depth is known), matches them with
SGBM as the mapper does, and prints, per sixteenth of a pixel of the measured disparity, the
median of (true - measured) disparity: ``camera.sgbm_subpixel_correction_px``. Beside it, the
error's correlation length in pixels (the fusion counts the points of one matching window as
one measurement: ``camera.sgbm_correlated_pixels``) and the disparity noise left after the
correction.

For a real camera, the same table comes from frames of a flat, textured target whose pose is known
(a checkerboard's corners by PnP); this tool is the simulator's version of that step.

    python tools/calibrate_sgbm.py [--config configs/default.yaml] [--camera NAME] [--frames 6]
                                   [--check]

``--check`` also matches frames of walls the table was not fitted on and prints the disparity
error with and without the table.

``--floor-resolution-m R`` also measures the part of SGBM's height error that does not average
out over frames: the camera driven up each fit wall at its frame spacing (``--speed-m-s``
over its frame rate), the table applied, each frame's median height error removed (the offset
an alignment or a levelled ring takes out), each frame's error averaged per map cell of R; over
the cells seen by at least ``MIN_FRAMES_PER_CELL`` frames, the spread of the cells' mean error
less what independent frames would leave of it (mean of s^2 / n). SGBM's error follows the
texture under the window, so it repeats while the same patch stays in view: the fusion, which
averages frames as independent, is told this as the camera's ``sgbm_repeating_sigma_m``.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SUBPIXEL_STEPS = 16  # OpenCV's disparity is fixed point with 4 fractional bits
# fitted on walls of both families and two classes; checked on others
FIT_WALLS = (("normed", "C0", 11), ("normed", "C1", 12), ("realistic", "C1", 13))
CHECK_WALLS = (("realistic", "C1", 7), ("normed", "C2", 1), ("realistic", "C0", 3))


def rendered_disparities(camera_config, walls, frames: int):
    """(measured, true) disparity images (px, [row, col] of the left camera) of ``frames`` poses
    up each wall: SGBM without a correction on the rendered pair, and f b / (true depth)."""
    from travmap.frames import pose2_to_transform
    from travmap.sensing.camera import CameraModel
    from travmap.sensing.stereo import StereoMatcher
    from travmap.sim.camera import Open3DRenderer
    from travmap.sim.surfaces import WallSpec, generate_wall

    camera = CameraModel(camera_config)
    matcher = StereoMatcher(camera_config.model_copy(update={"sgbm_subpixel_correction_px": ()}))
    f_b = camera.K[0, 0] * camera.baseline_m
    out = []
    for family, roughness, seed in walls:
        wall = generate_wall(WallSpec(family, roughness, seed, (2.0, 3.0), (-1.0, -0.5), 0.001))
        renderer = Open3DRenderer(wall, camera, 0.001, texture_seed=seed)
        for y in np.linspace(0.4, 1.6, frames):
            T = pose2_to_transform(0.0, float(y), math.pi / 2) @ camera.T_body_cam
            truth, left = renderer.depth_and_grey(T)
            right = renderer.grey(T @ camera.T_left_right)
            with np.errstate(divide="ignore", invalid="ignore"):
                out.append((matcher.disparity(left, right), f_b / truth))
    return out


MIN_FRAMES_PER_CELL = 5
FLOOR_FRAMES = 24  # frames per fit wall for the floor (0.3 m of driving at the near camera's rate)


def repeating_error_m(camera_config, walls, spacing_m: float, frames: int, cell_m: float):
    """(sigma (m) of the height error that repeats from frame to frame, per-frame sigma (m),
    cells used) of SGBM with the camera's table, over ``frames`` poses ``spacing_m`` apart up
    each wall, on cells of ``cell_m``: see the module's ``--floor-resolution-m``."""
    from travmap.frames import pose2_to_transform
    from travmap.sensing.camera import CameraModel
    from travmap.sensing.stereo import StereoMatcher
    from travmap.sim.camera import Open3DRenderer
    from travmap.sim.surfaces import WallSpec, generate_wall

    camera = CameraModel(camera_config)
    matcher = StereoMatcher(camera_config)
    f_b = camera.K[0, 0] * camera.baseline_m
    rays = camera.pixel_rays()
    cell_keys, cell_errors = [], []  # per frame: rows (wall, cell x, cell y), their mean error
    for w, (family, roughness, seed) in enumerate(walls):
        wall = generate_wall(WallSpec(family, roughness, seed, (2.0, 3.0), (-1.0, -0.5), 0.001))
        renderer = Open3DRenderer(wall, camera, 0.001, texture_seed=seed)
        for k in range(frames):
            T = pose2_to_transform(0.0, 0.4 + k * spacing_m, math.pi / 2) @ camera.T_body_cam
            truth, left = renderer.depth_and_grey(T)
            right = renderer.grey(T @ camera.T_left_right)
            with np.errstate(divide="ignore", invalid="ignore"):
                measured = f_b / matcher.disparity(left, right)
            ok = np.isfinite(measured) & np.isfinite(truth) & (truth > 0)
            ray = rays[ok]
            p_true = ray * truth[ok][:, None] @ T[:3, :3].T + T[:3, 3]
            p_meas = ray * measured[ok][:, None] @ T[:3, :3].T + T[:3, 3]
            dh = p_meas[:, 2] - p_true[:, 2]
            dh = dh - np.median(dh)
            keep = np.abs(dh) < 0.01  # a mismatch, not the error the floor is for
            cells = np.floor(p_true[keep, :2] / cell_m).astype(np.int64)
            keys, inverse = np.unique(cells, axis=0, return_inverse=True)
            inverse = inverse.ravel()
            cell_keys.append(np.column_stack([np.full(len(keys), w), keys]))
            cell_errors.append(np.bincount(inverse, dh[keep]) / np.bincount(inverse))
    # per wall cell over the frames that saw it: n, the mean error, its frame-to-frame spread
    _, cell = np.unique(np.vstack(cell_keys), axis=0, return_inverse=True)
    cell, e = cell.ravel(), np.concatenate(cell_errors)
    n = np.bincount(cell).astype(float)
    mean = np.bincount(cell, e) / n
    square = np.bincount(cell, e * e)
    use = n >= MIN_FRAMES_PER_CELL
    n, mean, square = n[use], mean[use], square[use]
    spread = (square - n * mean**2) / (n - 1)
    repeating = float(np.mean(mean**2) - np.mean(spread / n))
    return math.sqrt(max(repeating, 0.0)), float(np.std(e)), int(use.sum())


def subpixel_table(pairs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sixteenth of the measured disparity: median(true - measured) (px), the robust sigma
    of what is left (px) and the number of pixels."""
    measured = np.concatenate([m.ravel() for m, _ in pairs])
    true = np.concatenate([t.ravel() for _, t in pairs])
    ok = np.isfinite(measured) & np.isfinite(true) & (np.abs(true - measured) < 1.0)
    step = np.rint((measured[ok] % 1.0) * SUBPIXEL_STEPS).astype(int) % SUBPIXEL_STEPS
    error = (true - measured)[ok]
    offset = np.zeros(SUBPIXEL_STEPS)
    sigma = np.zeros(SUBPIXEL_STEPS)
    count = np.bincount(step, minlength=SUBPIXEL_STEPS)
    for k in range(SUBPIXEL_STEPS):
        e = error[step == k]
        if len(e):
            offset[k] = np.median(e)
            sigma[k] = 1.4826 * np.median(np.abs(e - offset[k]))
    return offset, sigma, count


def residual_stats(pairs, offsets: np.ndarray | None) -> dict:
    """The disparity error (px) of matched pixels with the table applied (None: without): median,
    robust sigma, and its correlation area in pixels (sum of the autocorrelation over lags along
    rows times along columns)."""
    from travmap.sensing.stereo import apply_subpixel_correction

    errors, rho_x, rho_y = [], [], []
    for measured, true in pairs:
        d = measured if offsets is None else apply_subpixel_correction(measured, offsets)
        e = d - true
        e = np.where(np.abs(e) < 1.0, e, np.nan)
        errors.append(e[np.isfinite(e)])
        c = e - np.nanmedian(e)
        rho_x.append([_correlation(c[:, :-k], c[:, k:]) for k in range(1, 16)])
        rho_y.append([_correlation(c[:-k], c[k:]) for k in range(1, 16)])
    e = np.concatenate(errors)
    median = float(np.median(e))
    # the area one error spreads over: (1 + 2 sum rho) along each image axis, negative lags cut
    lx = 1 + 2 * np.clip(np.mean(rho_x, axis=0), 0, None).sum()
    ly = 1 + 2 * np.clip(np.mean(rho_y, axis=0), 0, None).sum()
    return {
        "median_px": median,
        "sigma_px": float(1.4826 * np.median(np.abs(e - median))),
        "correlation_area_px": float(lx * ly),
    }


def _correlation(a: np.ndarray, b: np.ndarray) -> float:
    both = np.isfinite(a) & np.isfinite(b)
    return float(np.corrcoef(a[both], b[both])[0, 1]) if both.sum() > 100 else 0.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=REPO / "configs" / "default.yaml")
    parser.add_argument("--camera", default=None, help="the camera's name (default: the first)")
    parser.add_argument("--frames", type=int, default=6, help="frames per wall")
    parser.add_argument("--check", action="store_true", help="also check on other walls")
    parser.add_argument(
        "--floor-resolution-m",
        type=float,
        default=None,
        help="also measure the error that repeats over frames, on cells of this",
    )
    parser.add_argument(
        "--speed-m-s",
        type=float,
        default=0.05,
        help="the robot's speed for the floor's frame spacing",
    )
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    from travmap.config import load_config
    from travmap.errors import TravmapError

    try:
        config = load_config(args.config)
    except TravmapError as exc:
        print(exc, file=sys.stderr)
        return 2
    cameras = {c.name: c for c in config.cameras}
    name = args.camera or config.cameras[0].name
    if name not in cameras:
        print(f"--camera {name!r}: the config has {', '.join(cameras)}", file=sys.stderr)
        return 2
    camera = cameras[name]
    fit = rendered_disparities(camera, FIT_WALLS, args.frames)
    offsets, sigma, count = subpixel_table(fit)
    print("| sixteenth of a px | correction (px) | sigma left (px) | pixels |")
    print("|---|---|---|---|")
    for k in range(SUBPIXEL_STEPS):
        print(f"| {k} | {offsets[k]:+.3f} | {sigma[k]:.3f} | {count[k]} |")
    print(f"\ncamera {name!r} (block {camera.sgbm_block_size} px), for its config section:")
    print(f"  sgbm_subpixel_correction_px: [{', '.join(f'{v:.3f}' for v in offsets)}]")
    if args.check:
        check = rendered_disparities(camera, CHECK_WALLS, args.frames)
        print("\n| walls | table | median error (px) | robust sigma (px) | correlation area (px) |")
        print("|---|---|---|---|---|")
        for title, pairs in (("fitted on", fit), ("checked on", check)):
            for label, table in (("none", None), ("this one", offsets)):
                s = residual_stats(pairs, table)
                print(f"| {title} | {label} | {s['median_px']:+.3f} | {s['sigma_px']:.3f} | "
                      f"{s['correlation_area_px']:.0f} |")  # fmt: skip
    if args.floor_resolution_m is not None:
        table_camera = camera.model_copy(update={"sgbm_subpixel_correction_px": tuple(offsets)})
        spacing = args.speed_m_s / camera.frame_rate_hz
        floor, sigma, cells = repeating_error_m(
            table_camera, FIT_WALLS, spacing, FLOOR_FRAMES, args.floor_resolution_m
        )
        print(
            f"\nheight error per {1e3 * args.floor_resolution_m:g} mm cell and frame: "
            f"{1e3 * sigma:.3f} mm; of it repeating from frame to frame ({FLOOR_FRAMES} frames "
            f"{1e3 * spacing:.1f} mm apart, {cells} cells): {1e3 * floor:.3f} mm"
        )
        print(f"  sgbm_repeating_sigma_m: {floor:.5f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
