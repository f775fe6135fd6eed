"""Boolean region kernels on a grid: ring, disc, rectangle, pie, spokes.

A kernel is an odd-sized boolean array centred on its middle cell, indexed
[row, col] = [iy, ix] like every travmap grid: row offsets are +y (up the
wall), column offsets +x. Cell (r, c) of a kernel of shape (2 Ry + 1, 2 Rx + 1)
has its centre at ((c - Rx) dx, (r - Ry) dy) relative to the kernel centre.

Pixel-centre rule: a cell belongs to the region when its centre does, with
equal weights (no partial cells). Radial limits are inclusive at both radii
(r1 <= r <= r2, as surfalize's ``add_circle``), with a relative tolerance of
1e-9 so that centres lying exactly on a radius are kept despite rounding.
Angles are measured from +x toward +y in the map frame, offset by ``yaw_rad``
(the robot heading) where the region is not rotation invariant.
"""

from __future__ import annotations

import math

import numpy as np

_TOL = 1e-9


def _grid(half_extent_m: float, dx_m: float, dy_m: float) -> tuple[np.ndarray, np.ndarray]:
    if dx_m <= 0 or dy_m <= 0:
        raise ValueError(f"resolution_m must be positive, got dx={dx_m}, dy={dy_m}")
    if not math.isfinite(half_extent_m) or half_extent_m <= 0:
        raise ValueError(
            f"region size must be positive and finite, got half extent {half_extent_m}"
        )
    nx = int(math.floor(half_extent_m / dx_m * (1 + _TOL)))
    ny = int(math.floor(half_extent_m / dy_m * (1 + _TOL)))
    y, x = np.mgrid[-ny : ny + 1, -nx : nx + 1].astype(float)
    return x * dx_m, y * dy_m


def _radii(inner_radius_m: float, outer_radius_m: float) -> None:
    if inner_radius_m < 0:
        raise ValueError(f"inner_radius_m must be >= 0, got {inner_radius_m}")
    if outer_radius_m <= inner_radius_m:
        raise ValueError(
            f"outer_radius_m must exceed inner_radius_m, got {outer_radius_m} <= {inner_radius_m}"
        )


def _annulus(x, y, inner_radius_m, outer_radius_m) -> np.ndarray:
    r2 = x * x + y * y
    return (r2 >= inner_radius_m**2 * (1 - _TOL)) & (r2 <= outer_radius_m**2 * (1 + _TOL))


def ring(
    inner_radius_m: float, outer_radius_m: float, resolution_m: float, dy_m: float | None = None
) -> np.ndarray:
    """Annulus r1 <= r <= r2 (m), e.g. the outer seal; shape (2 Ry + 1, 2 Rx + 1)."""
    _radii(inner_radius_m, outer_radius_m)
    x, y = _grid(outer_radius_m, resolution_m, dy_m or resolution_m)
    return _annulus(x, y, inner_radius_m, outer_radius_m)


def disc(radius_m: float, resolution_m: float, dy_m: float | None = None) -> np.ndarray:
    """Disc r <= radius (m)."""
    return ring(0.0, radius_m, resolution_m, dy_m)


def rectangle(
    width_m: float,
    height_m: float,
    resolution_m: float,
    dy_m: float | None = None,
    yaw_rad: float = 0.0,
) -> np.ndarray:
    """Rectangle of width (along the heading) x height (across it) (m), centred, rotated by yaw."""
    if width_m <= 0 or height_m <= 0:
        raise ValueError(f"width_m and height_m must be positive, got {width_m}, {height_m}")
    x, y = _grid(0.5 * math.hypot(width_m, height_m), resolution_m, dy_m or resolution_m)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    u, v = c * x + s * y, -s * x + c * y
    keep = (np.abs(u) <= 0.5 * width_m * (1 + _TOL)) & (np.abs(v) <= 0.5 * height_m * (1 + _TOL))
    return _crop(keep)


def pie(
    inner_radius_m: float,
    outer_radius_m: float,
    resolution_m: float,
    n_sectors: int,
    sectors: tuple[int, ...] | list[int],
    first_angle_rad: float = math.pi / 2,
    yaw_rad: float = 0.0,
    dy_m: float | None = None,
) -> np.ndarray:
    """Annular sectors (the chamber areas): sector k is centred on first_angle + k 2 pi / n + yaw.

    A cell on the boundary between two sectors belongs to the one with the lower
    index (half-open sectors [start, end)).
    """
    _radii(inner_radius_m, outer_radius_m)
    if n_sectors < 1:
        raise ValueError(f"n_sectors must be >= 1, got {n_sectors}")
    sectors = list(sectors)
    if not sectors or any(not 0 <= k < n_sectors for k in sectors):
        raise ValueError(
            f"sectors must be a non-empty list of indices in [0, {n_sectors}), got {sectors}"
        )
    x, y = _grid(outer_radius_m, resolution_m, dy_m or resolution_m)
    width = 2 * math.pi / n_sectors
    start = first_angle_rad + yaw_rad - 0.5 * width
    index = np.floor(np.mod(np.arctan2(y, x) - start, 2 * math.pi) / width).astype(int) % n_sectors
    return _annulus(x, y, inner_radius_m, outer_radius_m) & np.isin(index, sectors)


def spokes(
    inner_radius_m: float,
    outer_radius_m: float,
    resolution_m: float,
    n_spokes: int,
    width_m: float,
    first_angle_rad: float = math.pi / 2 + math.pi / 6,
    yaw_rad: float = 0.0,
    dy_m: float | None = None,
) -> np.ndarray:
    """Radial strips of ``width_m`` between the radii (the separator seals), n evenly spaced.

    The default first angle puts the spokes between the default chambers.
    """
    _radii(inner_radius_m, outer_radius_m)
    if n_spokes < 1:
        raise ValueError(f"n_spokes must be >= 1, got {n_spokes}")
    if width_m <= 0:
        raise ValueError(f"width_m must be positive, got {width_m}")
    x, y = _grid(outer_radius_m, resolution_m, dy_m or resolution_m)
    keep = np.zeros(x.shape, dtype=bool)
    for k in range(n_spokes):
        a = first_angle_rad + yaw_rad + 2 * math.pi * k / n_spokes
        along = math.cos(a) * x + math.sin(a) * y
        across = -math.sin(a) * x + math.cos(a) * y
        keep |= (np.abs(across) <= 0.5 * width_m * (1 + _TOL)) & (along >= 0)
    return keep & _annulus(x, y, inner_radius_m, outer_radius_m)


def _crop(mask: np.ndarray) -> np.ndarray:
    """Drop all-False border rows/columns symmetrically, keeping the kernel odd and centred."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    cy, cx = mask.shape[0] // 2, mask.shape[1] // 2
    ry = max(cy - rows[0], rows[-1] - cy)
    rx = max(cx - cols[0], cols[-1] - cx)
    return mask[cy - ry : cy + ry + 1, cx - rx : cx + rx + 1]


def seal_ring(geometry, resolution_m: float) -> np.ndarray:
    """The outer-seal ring of a :class:`travmap.config.RobotGeometry`: the paper's mask."""
    return ring(
        geometry.outer_seal_inner_radius_m, geometry.outer_seal_outer_radius_m, resolution_m
    )


def kernel_from_config(features, geometry, resolution_m: float, yaw_rad: float = 0.0) -> np.ndarray:
    """The kernel a :class:`FeatureConfig` asks for, sized from :class:`RobotGeometry`."""
    r1, r2 = geometry.outer_seal_inner_radius_m, geometry.outer_seal_outer_radius_m
    first = math.radians(geometry.first_chamber_angle_deg)
    kind = features.mask_kind
    if kind == "ring":
        return seal_ring(geometry, resolution_m)
    if kind == "disc":
        return disc(r2, resolution_m)
    if kind == "rectangle":
        width, height = features.rectangle_size_m
        return rectangle(width, height, resolution_m, yaw_rad=yaw_rad)
    if kind == "pie":
        return pie(
            geometry.outer_chamber_inner_radius_m,
            r1,
            resolution_m,
            geometry.n_outer_chambers,
            features.pie_sectors,
            first,
            yaw_rad,
        )
    if kind == "spokes":
        return spokes(
            geometry.outer_chamber_inner_radius_m,
            r1,
            resolution_m,
            geometry.n_outer_chambers,
            features.spoke_width_m,
            first + math.pi / geometry.n_outer_chambers,
            yaw_rad,
        )
    raise ValueError(f"features.mask_kind: unknown mask kind {kind!r}")
