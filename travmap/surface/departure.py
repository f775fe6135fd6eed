"""Where a mapped wall departs most from its plane on a seal's ring: the likely place of the
defect a seal felt (a lump, a pit, a step it straddles).

Heights are a map window [row = y, col = x] (m, the wall frame's z, NaN unknown) whose cell
(0, 0) has its centre at ``window_origin_m`` + half a cell; positions are map-frame (x, y) m.
"""

from __future__ import annotations

import numpy as np

# a departure counts when it is this many robust standard deviations of the disc's residuals
DEPARTURE_SCALES = 4.0
PLANE_REFIT_SCALES = 3.0  # the plane is fitted again without residuals beyond this
MIN_KNOWN_SHARE = 0.5  # of the ring's cells, else the map cannot say where


def ring_departure(
    heights_m: np.ndarray,
    window_origin_m,
    resolution_m: float,
    centre_m,
    inner_radius_m: float,
    outer_radius_m: float,
    min_departure_m: float,
) -> tuple[np.ndarray, float] | None:
    """(the map-frame (x, y) (2,) of the ring cell whose height departs most from the plane
    fitted to the disc of ``outer_radius_m`` round ``centre_m``, that departure (m, signed: +
    a lump, - a pit)) or None when no ring cell departs by ``min_departure_m`` and by
    DEPARTURE_SCALES robust standard deviations (1.4826 MAD) of the disc's residuals, or less
    than MIN_KNOWN_SHARE of the ring (``inner_radius_m`` <= r <= ``outer_radius_m``) is known.
    The plane is least squares over the known disc, fitted again without the cells beyond
    PLANE_REFIT_SCALES deviations (a defect must not tilt it)."""
    h = np.asarray(heights_m, dtype=float)
    ny, nx = h.shape
    x = window_origin_m[0] + (np.arange(nx) + 0.5) * resolution_m - centre_m[0]
    y = window_origin_m[1] + (np.arange(ny) + 0.5) * resolution_m - centre_m[1]
    dx, dy = np.meshgrid(x, y)
    r = np.hypot(dx, dy)
    disc = r <= outer_radius_m * (1 + 1e-9)
    ring = disc & (r >= inner_radius_m * (1 - 1e-9))
    known = np.isfinite(h)
    if ring.sum() == 0 or (ring & known).sum() < MIN_KNOWN_SHARE * ring.sum():
        return None
    use = disc & known
    residual = _plane_residuals(dx, dy, h, use)
    scale = _robust_scale(residual[use])
    keep = use & (np.abs(residual) <= max(PLANE_REFIT_SCALES * scale, min_departure_m))
    if keep.sum() >= 3:
        residual = _plane_residuals(dx, dy, h, keep)
        scale = _robust_scale(residual[keep])
    on_ring = np.where(ring & known, np.abs(residual), -np.inf)
    worst = np.unravel_index(int(np.argmax(on_ring)), on_ring.shape)
    departure = float(residual[worst])
    if abs(departure) < max(min_departure_m, DEPARTURE_SCALES * scale):
        return None
    place = np.array([dx[worst] + centre_m[0], dy[worst] + centre_m[1]])
    return place, departure


def _plane_residuals(dx, dy, h, use) -> np.ndarray:
    """Heights minus the least-squares plane z = a + b dx + c dy of the cells ``use`` (NaN
    where the height is unknown)."""
    design = np.column_stack([np.ones(int(use.sum())), dx[use], dy[use]])
    coef, *_ = np.linalg.lstsq(design, h[use], rcond=None)
    return h - (coef[0] + coef[1] * dx + coef[2] * dy)


def _robust_scale(values: np.ndarray) -> float:
    """1.4826 x the median absolute deviation from the median (a normal's standard deviation)."""
    if len(values) == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(values - np.median(values))))
