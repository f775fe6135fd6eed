"""Fine-scale alignment of one frame to the map it overlaps (height offset, tilt, in-plane shift).

The smoother's pose of a frame is good to a millimetre or so; on a 1-2 mm map that error,
different from frame to frame, blurs exactly the detail a near-field camera is there to see.
Before fusing, the frame's cells are aligned to the map's measured cells by weighted least
squares on the linearised height residual (specs/mapping.md section 2 fuses them afterwards):

    h_f(c) - h_map(c) = dz + a (x_c - x0) + b (y_c - y0) - g_x(c) dx - g_y(c) dy

where (x_c, y_c) are the cell centres (M, m), (x0, y0) their weighted centroid, g the map's
height gradient, and the frame's points are off by a height offset dz, a tilt (a, b) and an
in-plane shift (dx, dy). The shift has a Gaussian prior (it is not observable on a flat wall);
a Huber weight keeps cells the frame sees differently (an occluded rim) from pulling the fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

HUBER_K = 2.0  # residuals beyond HUBER_K sigma get the Huber weight
IRLS_ITERATIONS = 3


@dataclass(frozen=True)
class FrameAlignment:
    """The correction of one frame: offset (m), tilt (m/m), shift (m) about ``centre_m``."""

    dz_m: float = 0.0
    slope_x: float = 0.0
    slope_y: float = 0.0
    dx_m: float = 0.0
    dy_m: float = 0.0
    centre_m: tuple[float, float] = (0.0, 0.0)
    cells: int = 0
    rms_before_m: float = float("nan")
    rms_after_m: float = float("nan")

    def then(self, other: FrameAlignment) -> FrameAlignment:
        """This correction followed by ``other`` (small corrections add; other's centre kept)."""
        cx, cy = other.centre_m
        ox, oy = self.centre_m
        return FrameAlignment(
            self.dz_m + other.dz_m + self.slope_x * (cx - ox) + self.slope_y * (cy - oy),
            self.slope_x + other.slope_x,
            self.slope_y + other.slope_y,
            self.dx_m + other.dx_m,
            self.dy_m + other.dy_m,
            other.centre_m,
            other.cells,
            self.rms_before_m,
            other.rms_after_m,
        )

    def largest_correction_m(self, half_extent_m: float) -> float:
        """The largest height or shift this correction applies within half_extent_m of its centre."""
        tilt = (abs(self.slope_x) + abs(self.slope_y)) * half_extent_m
        return max(abs(self.dz_m) + tilt, abs(self.dx_m), abs(self.dy_m))

    def apply(self, points_m: np.ndarray) -> np.ndarray:
        """The frame's points (N, 3) in M with the correction removed (a new array)."""
        return _remove_correction(
            np.ascontiguousarray(points_m, dtype=np.float64), self.dz_m, self.slope_x,
            self.slope_y, self.dx_m, self.dy_m, *self.centre_m,
        )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def _remove_correction(p, dz, slope_x, slope_y, dx, dy, cx, cy):  # pragma: no cover - compiled
    out = np.empty_like(p)
    for k in range(p.shape[0]):
        out[k, 0] = p[k, 0] - dx
        out[k, 1] = p[k, 1] - dy
        out[k, 2] = p[k, 2] - (dz + slope_x * (p[k, 0] - cx) + slope_y * (p[k, 1] - cy))
    return out


def height_gradient(h: np.ndarray, resolution_m: float):
    """Central-difference gradient (g_x, g_y) of a [row = y, col = x] height window (m/m), NaN
    where a neighbour is NaN or off the window."""
    gx = np.full(h.shape, np.nan)
    gy = np.full(h.shape, np.nan)
    gx[:, 1:-1] = (h[:, 2:] - h[:, :-2]) / (2 * resolution_m)
    gy[1:-1, :] = (h[2:, :] - h[:-2, :]) / (2 * resolution_m)
    return gx, gy


def align_to_map(
    x_m: np.ndarray,
    y_m: np.ndarray,
    h_frame_m: np.ndarray,
    var_frame_m2: np.ndarray,
    h_map_m: np.ndarray,
    var_map_m2: np.ndarray,
    grad_x: np.ndarray,
    grad_y: np.ndarray,
    shift_prior_m: float,
    min_cells: int,
) -> FrameAlignment | None:
    """The correction that aligns the frame's cells to the map's (all arrays (N,), one per frame
    cell; NaN in the map arrays where the map has no measured height): None when fewer than
    ``min_cells`` cells overlap."""
    ok = (
        np.isfinite(h_map_m)
        & np.isfinite(var_map_m2)
        & np.isfinite(grad_x)
        & np.isfinite(grad_y)
        & np.isfinite(h_frame_m)
        & (var_frame_m2 > 0)
    )
    if int(ok.sum()) < max(min_cells, 6):
        return None
    x, y, gx, gy = x_m[ok], y_m[ok], grad_x[ok], grad_y[ok]
    residual = h_frame_m[ok] - h_map_m[ok]
    sigma = np.sqrt(var_frame_m2[ok] + var_map_m2[ok])
    base = 1.0 / sigma**2
    x0 = float(np.sum(base * x) / np.sum(base))
    y0 = float(np.sum(base * y) / np.sum(base))
    params, after = _huber_irls(x - x0, y - y0, gx, gy, residual, sigma, 1.0 / shift_prior_m**2)
    return FrameAlignment(
        *(float(v) for v in params),
        centre_m=(x0, y0),
        cells=int(ok.sum()),
        rms_before_m=float(np.sqrt(np.mean(residual**2))),
        rms_after_m=float(np.sqrt(np.mean(after**2))),
    )


@numba.njit(cache=True, nogil=True)
def _huber_irls(x, y, gx, gy, residual, sigma, shift_precision):  # pragma: no cover - compiled
    """IRLS_ITERATIONS of Huber-weighted least squares for (dz, a, b, dx, dy) on the design
    rows (1, x, y, -g_x, -g_y) (x, y about the centroid), the shift with a zero-mean prior of
    precision shift_precision; one pass over the cells per iteration (the 5x5 normal equations),
    against :func:`travmap.mapping.reference.align_to_map`'s dense algebra in the tests.
    Returns (params (5,), the residuals (N,) they leave)."""
    n = x.shape[0]
    weight = 1.0 / sigma**2
    params = np.zeros(5)
    after = residual.copy()
    d = np.empty(5)
    for _ in range(IRLS_ITERATIONS):
        normal = np.zeros((5, 5))
        rhs = np.zeros(5)
        for k in range(n):
            d[0], d[1], d[2], d[3], d[4] = 1.0, x[k], y[k], -gx[k], -gy[k]
            for i in range(5):
                wi = weight[k] * d[i]
                rhs[i] += wi * residual[k]
                for j in range(i, 5):
                    normal[i, j] += wi * d[j]
        for i in range(5):
            for j in range(i):
                normal[i, j] = normal[j, i]
        normal[3, 3] += shift_precision
        normal[4, 4] += shift_precision
        params = np.linalg.solve(normal, rhs)
        for k in range(n):
            fit = params[0] + params[1] * x[k] + params[2] * y[k]
            after[k] = residual[k] - fit + params[3] * gx[k] + params[4] * gy[k]
            z = abs(after[k]) / sigma[k]
            weight[k] = (1.0 if z <= HUBER_K else HUBER_K / max(z, 1e-12)) / sigma[k] ** 2
    return params, after
