"""Defects carved into a wall's heights, in place: pits (bug holes, tie holes), cracks and joints
(as grooves and as leak ducts), steps, spalls (specs/adhesion_model.md 4.2). Heights in m, + toward
the robot; positions in the map frame M; grids [row = y, col = x] with cell centres at
origin + ((ix + 0.5) res, (iy + 0.5) res)."""

from __future__ import annotations

import math

import numpy as np

from travmap.frames import cells_of
from travmap.sim.fields import gaussian_random_field


def _window(shape, res, origin, x0, x1, y0, y1):
    """Index ranges (r0, r1, c0, c1) of the cells whose centres fall in [x0, x1] x [y0, y1]."""
    c0 = max(int(math.floor((x0 - origin[0]) / res)), 0)
    c1 = min(int(math.ceil((x1 - origin[0]) / res)) + 1, shape[1])
    r0 = max(int(math.floor((y0 - origin[1]) / res)), 0)
    r1 = min(int(math.ceil((y1 - origin[1]) / res)) + 1, shape[0])
    return r0, r1, c0, c1


def _centres(res, origin, r0, r1, c0, c1):
    x = origin[0] + (np.arange(c0, c1) + 0.5) * res
    y = origin[1] + (np.arange(r0, r1) + 0.5) * res
    return x[None, :], y[:, None]


def add_pits(
    heights: np.ndarray,
    res: float,
    origin,
    centres_xy: np.ndarray,
    radii_m: np.ndarray,
    depths_m: np.ndarray,
) -> None:
    """Paraboloid pits (bug holes, tie holes): depth d (1 - (r/R)^2) inside radius R, in place."""
    for (cx, cy), radius, depth in zip(centres_xy, radii_m, depths_m, strict=True):
        r0, r1, c0, c1 = _window(
            heights.shape, res, origin, cx - radius, cx + radius, cy - radius, cy + radius
        )
        if r0 >= r1 or c0 >= c1:
            continue
        x, y = _centres(res, origin, r0, r1, c0, c1)
        rr = ((x - cx) ** 2 + (y - cy) ** 2) / radius**2
        heights[r0:r1, c0:c1] += np.where(rr < 1.0, -depth * (1.0 - rr), 0.0)


def crack_polyline(
    rng: np.random.Generator,
    start_xy: tuple[float, float],
    heading_rad: float,
    length_m: float,
    step_m: float = 0.002,
    turn_sigma_rad: float = 0.08,
    persistence: float = 0.97,
) -> np.ndarray:
    """A tortuous crack path, (M, 2) vertices.

    The heading wanders as an AR(1) process around its mean direction, so the
    crack meanders at the millimetre scale but keeps its trend.
    """
    from scipy.signal import lfilter

    n = max(int(length_m / step_m), 2)
    wander = lfilter([1.0], [1.0, -persistence], rng.normal(0.0, turn_sigma_rad, n - 1))
    headings = heading_rad + wander
    steps = np.stack([np.cos(headings), np.sin(headings)], axis=1) * step_m
    return np.concatenate([[start_xy], np.asarray(start_xy) + np.cumsum(steps, axis=0)])


def crack_widths(
    rng: np.random.Generator, n: int, median_m: float = 0.2e-3, p95_m: float = 1.5e-3
) -> np.ndarray:
    """Lognormal widths along a crack: one base draw, slow variation along it."""
    sigma = math.log(p95_m / median_m) / 1.6449
    base = median_m * math.exp(rng.normal(0.0, sigma))
    wiggle = np.exp(np.convolve(rng.normal(0.0, 0.25, n + 40), np.ones(41) / 41, mode="valid"))[:n]
    return np.clip(base * wiggle, 0.05e-3, 5e-3)


def carve_linear_defect(
    wall_heights: np.ndarray,
    crack_fill: np.ndarray,
    res: float,
    origin,
    vertices: np.ndarray,
    width_m: np.ndarray,
    depth_m: np.ndarray,
) -> None:
    """Carve a polyline groove into the heights (at least one cell wide), recording the fill."""
    seg_len = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    # Resample densely (half a cell) so every cell the defect crosses is hit.
    n = max(int(seg_len.sum() / (0.5 * res)), 2)
    s = np.concatenate([[0.0], np.cumsum(seg_len)])
    t = np.linspace(0.0, s[-1], n)
    px = np.interp(t, s, vertices[:, 0])
    py = np.interp(t, s, vertices[:, 1])
    w = np.interp(t, s, width_m)
    d = np.interp(t, s, depth_m)
    half = np.maximum(0.5 * w, 0.5 * res)  # sub-cell cracks occupy the cell they cross
    reach = int(math.ceil(half.max() / res)) + 1
    iy, ix = cells_of(np.column_stack([px, py]), origin, res).T
    carve = np.zeros_like(wall_heights)
    for oy in range(-reach, reach + 1):
        for ox in range(-reach, reach + 1):
            cx, cy = ix + ox, iy + oy
            ok = (cx >= 0) & (cx < wall_heights.shape[1]) & (cy >= 0) & (cy < wall_heights.shape[0])
            centre_x = origin[0] + (cx + 0.5) * res
            centre_y = origin[1] + (cy + 0.5) * res
            dist = np.hypot(centre_x - px, centre_y - py)
            inside = ok & (dist <= half + 0.5 * res * (w < res))
            np.maximum.at(carve, (cy[inside], cx[inside]), d[inside])
    wall_heights -= carve
    crack_fill += carve.astype(crack_fill.dtype)


def add_step(
    heights: np.ndarray,
    res: float,
    origin,
    point_xy,
    normal_rad: float,
    height_m: float,
    blur_m: float = 0.001,
) -> None:
    """A step/edge: the half plane beyond a line through point_xy (along normal_rad) offset by height_m."""
    x, y = _centres(res, origin, 0, heights.shape[0], 0, heights.shape[1])
    signed = (x - point_xy[0]) * math.cos(normal_rad) + (y - point_xy[1]) * math.sin(normal_rad)
    heights += height_m * 0.5 * (1.0 + np.tanh(signed / max(blur_m, 1e-6)))


def add_spall(
    heights: np.ndarray,
    res: float,
    origin,
    rng: np.random.Generator,
    centre_xy,
    size_m: float,
    depth_m: float,
) -> None:
    """A spall: an irregular, rough-bottomed depression size_m across and depth_m deep."""
    radius = 0.5 * size_m
    r0, r1, c0, c1 = _window(
        heights.shape,
        res,
        origin,
        centre_xy[0] - radius * 1.4,
        centre_xy[0] + radius * 1.4,
        centre_xy[1] - radius * 1.4,
        centre_xy[1] + radius * 1.4,
    )
    if r0 >= r1 or c0 >= c1:
        return
    x, y = _centres(res, origin, r0, r1, c0, c1)
    angle = np.arctan2(y - centre_xy[1], x - centre_xy[0])
    # Irregular outline: radius modulated by a few random harmonics.
    outline = radius * (
        1.0
        + sum(
            rng.uniform(-0.15, 0.15) * np.cos(k * angle + rng.uniform(0, 2 * np.pi))
            for k in (2, 3, 5)
        )
    )
    r = np.hypot(x - centre_xy[0], y - centre_xy[1])
    profile = np.clip(1.0 - (r / outline) ** 4, 0.0, 1.0)
    bottom = gaussian_random_field((r1 - r0, c1 - c0), res, 0.15 * depth_m, 0.005, rng)
    heights[r0:r1, c0:c1] -= profile * depth_m + np.where(profile > 0, bottom * profile, 0.0)


def add_defects(
    wall,
    rng: np.random.Generator,
    kinds: dict[str, float],
    normed: bool,
    bug_hole_density_per_m2: float,
) -> None:
    """Add defects to a wall in place; for 'normed' exactly one of the kind, placed in the middle
    third. kinds: {kind: expected count (or density multiplier for bug holes)}."""
    h, res, origin = wall.heights_m, wall.resolution_m, wall.origin_m
    w, hh = wall.size_m
    x0, y0 = origin

    def where(n):
        if normed:
            return np.stack(
                [x0 + w * rng.uniform(1 / 3, 2 / 3, n), y0 + hh * rng.uniform(1 / 3, 2 / 3, n)],
                axis=1,
            )
        return np.stack([x0 + w * rng.random(n), y0 + hh * rng.random(n)], axis=1)

    log = wall.metadata["defects"]
    for kind, amount in kinds.items():
        n = 1 if normed else int(rng.poisson(amount))
        if kind == "bug_holes":
            # Uniform over the patch; a normed bug-hole patch is densely pitted.
            density = rng.uniform(50.0, 300.0) if normed else bug_hole_density_per_m2 * amount
            n = int(rng.poisson(density * w * hh))
            centres = np.stack([x0 + w * rng.random(n), y0 + hh * rng.random(n)], axis=1)
            add_pits(
                h, res, origin, centres, rng.uniform(0.001, 0.0075, n), rng.uniform(0.001, 0.005, n)
            )
            log.append({"kind": kind, "count": n})
        elif kind == "tie_holes" and n:
            # Formwork tie holes: a grid of ~25 mm holes, 0.5-0.75 m apart (realistic only).
            pitch = rng.uniform(0.5, 0.75)
            gx = np.arange(x0 + rng.uniform(0.1, pitch), x0 + w, pitch)
            gy = np.arange(y0 + rng.uniform(0.1, pitch), y0 + hh, pitch)
            centres = np.array([(a, b) for a in gx for b in gy]).reshape(-1, 2)
            if len(centres):
                add_pits(
                    h,
                    res,
                    origin,
                    centres,
                    np.full(len(centres), rng.uniform(0.01, 0.015)),
                    np.full(len(centres), rng.uniform(0.005, 0.02)),
                )
            log.append({"kind": kind, "count": len(centres), "pitch_m": pitch})
        elif kind == "crack":
            for _ in range(n):
                start = where(1)[0]
                length = rng.uniform(0.3, 1.5)
                heading = rng.uniform(0, 2 * np.pi)
                if normed:
                    start = start - 0.5 * length * np.array([math.cos(heading), math.sin(heading)])
                verts = crack_polyline(rng, tuple(start), heading, length)
                widths = crack_widths(rng, len(verts))
                depths = np.minimum(widths * rng.uniform(5, 50), 0.03)
                carve_linear_defect(h, wall.crack_fill_m, res, origin, verts, widths, depths)
                wall.defects.add(verts, widths, depths)
                log.append(
                    {"kind": kind, "length_m": length, "median_width_m": float(np.median(widths))}
                )
        elif kind == "joint":
            for _ in range(n):
                horizontal = rng.random() < 0.5
                centre = where(1)[0]
                if horizontal:
                    verts = np.array([[x0, centre[1]], [x0 + w, centre[1]]])
                else:
                    verts = np.array([[centre[0], y0], [centre[0], y0 + hh]])
                verts = np.linspace(
                    verts[0], verts[1], int(np.linalg.norm(verts[1] - verts[0]) / 0.004) + 2
                )
                width = rng.uniform(0.005, 0.02)
                depth = rng.uniform(0.005, 0.015)
                widths, depths = np.full(len(verts), width), np.full(len(verts), depth)
                carve_linear_defect(h, wall.crack_fill_m, res, origin, verts, widths, depths)
                wall.defects.add(verts, widths, depths)
                log.append(
                    {"kind": kind, "width_m": width, "depth_m": depth, "horizontal": horizontal}
                )
        elif kind == "spall":
            for _ in range(n):
                size, depth = rng.uniform(0.02, 0.10), rng.uniform(0.005, 0.02)
                add_spall(h, res, origin, rng, where(1)[0], size, depth)
                log.append({"kind": kind, "size_m": size, "depth_m": depth})
        elif kind == "step":
            for _ in range(n):
                height = rng.uniform(0.002, 0.02) * rng.choice([-1.0, 1.0])
                normal = rng.choice([0.0, np.pi / 2, np.pi, -np.pi / 2]) + rng.normal(0, 0.1)
                add_step(h, res, origin, where(1)[0], float(normal), float(height))
                log.append({"kind": kind, "height_m": float(height), "normal_rad": float(normal)})
