"""What the seal can touch: the conformed envelope of a wall (a grey closing with the seal tube's
paraboloid), and a wall prepared for the physics once (surface with its linear defects filled,
envelope, sub-grid roughness, the defect polylines that leak as ducts)."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from travmap.config import AdhesionParams


def conformed_envelope(
    heights_m: np.ndarray, resolution_m: float, bridging_radius_m: float
) -> np.ndarray:
    """H_env: grey closing of H with the paraboloid s(u, v) = -(u^2 + v^2) / (2 r_t).

    The surface a tube of radius r_t pressed from the robot side can touch; it
    fills grooves narrower than about sqrt(8 r_t depth). Exact and O(n) per
    row: the paraboloid is separable, and each 1-D pass is the lower envelope
    of parabolas (Felzenszwalb and Huttenlocher's distance transform). NaN
    cells are treated as very low (a hole the seal cannot touch).
    """
    h = np.asarray(heights_m, dtype=np.float64)
    if h.ndim != 2:
        raise ValueError(f"heights_m must be 2-D, got {h.ndim} dimensions")
    if resolution_m <= 0 or bridging_radius_m <= 0:
        raise ValueError("resolution_m and bridging_radius_m must be positive")
    alpha = resolution_m**2 / (2.0 * bridging_radius_m)  # parabola curvature per cell^2
    low = np.nanmin(h) - 1.0 if np.isfinite(h).any() else -1.0
    f = np.where(np.isfinite(h), h, low)
    dilated = -_erode_2d(-f, alpha)
    return _erode_2d(dilated, alpha)


def _erode_2d(f: np.ndarray, alpha: float) -> np.ndarray:
    """min over (u, v) of f(x + u, y + v) + alpha (u^2 + v^2), u, v in cells."""
    out = _erode_rows(np.ascontiguousarray(f), alpha)
    return _erode_rows(np.ascontiguousarray(out.T), alpha).T.copy()


@numba.njit(cache=True, nogil=True)
def _erode_rows(f, alpha):  # pragma: no cover - compiled
    ny, n = f.shape
    out = np.empty_like(f)
    v = np.empty(n, dtype=np.int64)
    z = np.empty(n + 1)
    g = np.empty(n)
    for row in range(ny):
        for i in range(n):
            g[i] = f[row, i] / alpha
        k = 0
        v[0] = 0
        z[0] = -np.inf
        z[1] = np.inf
        for q in range(1, n):
            s = ((g[q] + q * q) - (g[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
            while s <= z[k]:
                k -= 1
                s = ((g[q] + q * q) - (g[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
            k += 1
            v[k] = q
            z[k] = s
            z[k + 1] = np.inf
        k = 0
        for q in range(n):
            while z[k + 1] < q:
                k += 1
            d = q - v[k]
            out[row, q] = alpha * (d * d + g[v[k]])
    return out


@dataclass(frozen=True)
class PreparedWall:
    """A wall ready for the physics: crack-free surface, its conformed envelope, Sq_sub."""

    surface_m: np.ndarray  # heights with linear defects filled (they leak as ducts instead)
    envelope_m: np.ndarray
    sq_sub_m: np.ndarray
    resolution_m: float
    origin_m: tuple[float, float]
    size_m: tuple[float, float]
    defect_vertices: np.ndarray
    defect_line_id: np.ndarray
    defect_width_m: np.ndarray
    defect_depth_m: np.ndarray
    fields32: (
        np.ndarray
    )  # (ny, nx, 3) float32: envelope, surface, Sq_sub interleaved (cache-friendly)


def prepare_wall(wall, params: AdhesionParams) -> PreparedWall:
    """Precompute what every pose needs (the conformed envelope: once per wall)."""
    surface = np.asarray(wall.heights_m, dtype=np.float64) + wall.crack_fill_m
    envelope = conformed_envelope(surface, wall.resolution_m, params.bridging_radius_m)
    d = wall.defects
    return PreparedWall(
        surface_m=surface,
        envelope_m=envelope,
        sq_sub_m=np.asarray(wall.sq_sub_m, dtype=np.float64),
        resolution_m=float(wall.resolution_m),
        origin_m=tuple(wall.origin_m),
        size_m=wall.size_m,
        defect_vertices=np.ascontiguousarray(d.vertices, dtype=np.float64),
        defect_line_id=np.ascontiguousarray(d.line_id, dtype=np.int64),
        defect_width_m=np.ascontiguousarray(d.width_m, dtype=np.float64),
        defect_depth_m=np.ascontiguousarray(d.depth_m, dtype=np.float64),
        fields32=np.ascontiguousarray(
            np.stack([envelope, surface, wall.sq_sub_m], axis=-1), dtype=np.float32
        ),
    )
