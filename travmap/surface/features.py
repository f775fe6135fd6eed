"""The 13 ISO 25178-2 parameters for many centre cells of a height map at once.

:func:`feature_grid` gives, for each centre, the same numbers as
:func:`travmap.surface.iso25178.areal_parameters` on the kernel placed at that
centre (the reference implementation; the tests hold them to 1e-9 relative).
It runs a compiled numba kernel over the centres with O(kernel) scratch memory
per centre, so no (centres x kernel) array is ever built.

Grids are indexed [row, col] = [iy, ix]: row offsets are +y, column offsets +x.
Kernel cells that fall outside the map count as not measured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from travmap.surface.iso25178 import (
    DEFAULT_MIN_COVERAGE,
    MATERIAL_RATIO_CORE,
    MATERIAL_RATIO_PEAK,
    PARAMETER_NAMES,
    PLANE_DEGENERATE,
    check_level,
    check_steps,
)

N_PARAMETERS = len(PARAMETER_NAMES)


@dataclass(frozen=True)
class FeatureGrid:
    """Features of N centre cells.

    centers: (N, 2) int [row, col] map indices; values: (N, 13) in the order of
    ``names`` (heights in m, Sdq dimensionless, Sdr in %); coverage: (N,) valid
    fraction of the kernel; gradient: (N, 2) the fitted plane's (dz/dx, dz/dy)
    in the map frame (NaN when not levelled, below coverage, or when the valid
    cells do not determine a plane); std: (N, 13)
    Monte Carlo standard deviations of the values, or None.
    """

    names: tuple[str, ...]
    centers: np.ndarray
    values: np.ndarray
    coverage: np.ndarray
    gradient: np.ndarray
    std: np.ndarray | None = None

    @property
    def slope_rad(self) -> np.ndarray:
        """Inclination of the fitted plane against the map x-y plane, (N,) (rad)."""
        return np.arctan(np.hypot(self.gradient[:, 0], self.gradient[:, 1]))

    def column(self, name: str) -> np.ndarray:
        """The (N,) values of one parameter by name."""
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"no feature named {name!r}; have {', '.join(self.names)}") from None

    def __len__(self) -> int:
        return self.values.shape[0]


@dataclass(frozen=True)
class KernelIndex:
    """A kernel flattened to offset lists: cells, forward-difference pairs, triangulation cells."""

    row_offsets: np.ndarray  # (K,) int64
    col_offsets: np.ndarray  # (K,) int64
    x_pairs: np.ndarray  # (P, 2) indices into the K cells: (left, right)
    y_pairs: np.ndarray  # (P', 2): (below, above)
    cells: np.ndarray  # (Q, 4): corners (r, c), (r, c+1), (r+1, c), (r+1, c+1)

    @classmethod
    def from_kernel(cls, kernel: np.ndarray) -> KernelIndex:
        kernel = check_kernel(kernel)
        ry, rx = kernel.shape[0] // 2, kernel.shape[1] // 2
        index = np.full(kernel.shape, -1, dtype=np.int64)
        rows, cols = np.nonzero(kernel)
        index[rows, cols] = np.arange(rows.size)

        def pairs(a, b):
            both = (a >= 0) & (b >= 0)
            return np.stack([a[both], b[both]], axis=1)

        quad = np.stack(
            [index[:-1, :-1], index[:-1, 1:], index[1:, :-1], index[1:, 1:]], axis=-1
        ).reshape(-1, 4)
        return cls(
            row_offsets=(rows - ry).astype(np.int64),
            col_offsets=(cols - rx).astype(np.int64),
            x_pairs=pairs(index[:, :-1].ravel(), index[:, 1:].ravel()),
            y_pairs=pairs(index[:-1, :].ravel(), index[1:, :].ravel()),
            cells=np.ascontiguousarray(quad[(quad >= 0).all(axis=1)]),
        )


def check_kernel(kernel: np.ndarray) -> np.ndarray:
    """Validate a kernel: 2-D boolean, odd-sized, not empty."""
    kernel = np.asarray(kernel)
    if kernel.ndim != 2:
        raise ValueError(f"kernel must be a 2-D boolean mask, got {kernel.ndim} dimensions")
    if kernel.shape[0] % 2 == 0 or kernel.shape[1] % 2 == 0:
        raise ValueError(
            f"kernel must have odd sizes (centred on its middle cell), got {kernel.shape}"
        )
    if kernel.dtype != bool:
        if not np.isin(kernel, (0, 1)).all():
            raise ValueError("kernel must be boolean (True = in the region)")
        kernel = kernel.astype(bool)
    if not kernel.any():
        raise ValueError("kernel selects no cell")
    return kernel


def feature_grid(
    heights: np.ndarray,
    resolution_m: float | tuple[float, float],
    kernel: np.ndarray,
    centers: np.ndarray,
    *,
    level: str | None = "plane",
    min_coverage: float = DEFAULT_MIN_COVERAGE,
    variance: np.ndarray | None = None,
    n_samples: int = 16,
    seed: int = 0,
    chunk_centers: int = 4096,
    threads: int = 1,
) -> FeatureGrid:
    """Features of ``kernel`` placed at each of ``centers`` on ``heights``.

    heights: (ny, nx) map-frame heights (m), [row = y, col = x], NaN = unknown.
    resolution_m: cell size (m), or (dx, dy). kernel: odd-sized boolean mask
    centred on its middle cell (see :mod:`travmap.surface.masks`). centers:
    (N, 2) int [row, col] indices inside the map.

    With ``variance`` (per-cell height variance, m^2, same shape as heights;
    inf/NaN = unknown), the standard deviation of every feature is estimated by
    Monte Carlo: ``n_samples`` maps with independent N(0, variance) noise per
    cell (seeded, so reproducible), features recomputed, per-feature std.
    Centres are processed at most ``chunk_centers`` at a time (bounds peak memory; fewer
    when that gives every thread a chunk), the chunks on ``threads`` threads (the compiled kernel releases the GIL; every chunk
    writes its own rows, so the result does not depend on the thread count).
    """
    heights = np.asarray(heights, dtype=np.float64)
    if heights.ndim != 2:
        raise ValueError(
            f"heights must be a 2-D array [row = y, col = x], got {heights.ndim} dimensions"
        )
    dx, dy = (
        check_steps(resolution_m, None) if np.isscalar(resolution_m) else check_steps(*resolution_m)
    )
    level = check_level(level)
    if not 0.0 <= min_coverage <= 1.0:
        raise ValueError(f"min_coverage must be in [0, 1], got {min_coverage}")
    kernel = check_kernel(kernel)
    centers = _check_centers(centers, heights.shape)
    if not np.isfinite(heights).any():
        raise ValueError("heights has no finite value (an all-NaN map)")
    if chunk_centers < 1:
        raise ValueError(f"chunk_centers must be >= 1, got {chunk_centers}")
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    index = KernelIndex.from_kernel(kernel)
    options = (level == "plane", float(min_coverage), MATERIAL_RATIO_PEAK, MATERIAL_RATIO_CORE,
               PLANE_DEGENERATE)  # fmt: skip

    def run(h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _run_chunks(h, centers, index, (dx, dy), options, chunk_centers, threads)

    # A ring reaching past the map's edge sees unknown cells there (it may fall below coverage).
    heights = np.ascontiguousarray(heights)
    values, coverage, gradient = run(heights)
    std = None
    if variance is not None:
        std = _monte_carlo_std(heights, variance, run, n_samples, seed)
    return FeatureGrid(PARAMETER_NAMES, centers, values, coverage, gradient, std)


def _run_chunks(h, centers, index: KernelIndex, steps, options, chunk_centers: int, threads: int):
    """The compiled kernel over the centres, ``chunk_centers`` at a time on ``threads`` threads
    (each chunk writes its own rows); returns (values (N, 13), coverage (N,), gradient (N, 2))."""
    n = centers.shape[0]
    values = np.empty((n, N_PARAMETERS))
    coverage = np.empty(n)
    gradient = np.empty((n, 2))
    offsets = (index.row_offsets, index.col_offsets, index.x_pairs, index.y_pairs, index.cells)

    def chunk(start: int) -> None:
        stop = min(start + chunk_centers, n)
        _features_kernel(h, centers[start:stop], offsets, steps, options, values[start:stop],
                         coverage[start:stop], gradient[start:stop])  # fmt: skip

    chunk_centers = max(min(chunk_centers, -(-n // threads)), 1)  # every thread gets a share
    starts = range(0, n, chunk_centers)
    if threads == 1 or len(starts) == 1:
        for start in starts:
            chunk(start)
    else:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(min(threads, len(starts))) as pool:
            list(pool.map(chunk, starts))
    return values, coverage, gradient


def grid_centers(shape: tuple[int, int], stride: int, margin: int = 0) -> np.ndarray:
    """Centres every ``stride`` cells, ``margin`` cells in from the border: (N, 2) [row, col]."""
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    rows = np.arange(margin, shape[0] - margin, stride)
    cols = np.arange(margin, shape[1] - margin, stride)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    return np.stack([rr.ravel(), cc.ravel()], axis=1).astype(np.int64)


def _check_centers(centers: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    centers = np.asarray(centers)
    if centers.ndim != 2 or centers.shape[1] != 2:
        raise ValueError(f"centers must have shape (N, 2) as [row, col], got {centers.shape}")
    if centers.size and not np.issubdtype(centers.dtype, np.integer):
        if not np.all(np.equal(np.mod(centers, 1), 0)):
            raise ValueError("centers must be integer [row, col] cell indices")
    centers = np.ascontiguousarray(centers, dtype=np.int64)
    outside = (
        (centers[:, 0] < 0)
        | (centers[:, 0] >= shape[0])
        | (centers[:, 1] < 0)
        | (centers[:, 1] >= shape[1])
    )
    if outside.any():
        first = centers[np.argmax(outside)].tolist()
        raise ValueError(
            f"centers: {int(outside.sum())} centre(s) outside the map {shape}, first {first}"
        )
    return centers


def _monte_carlo_std(heights, variance, run, n_samples: int, seed: int) -> np.ndarray:
    variance = np.asarray(variance, dtype=np.float64)
    if variance.shape != heights.shape:
        raise ValueError(
            f"variance must have the shape of heights {heights.shape}, got {variance.shape}"
        )
    if n_samples < 2:
        raise ValueError(f"n_samples must be >= 2, got {n_samples}")
    if np.any(variance < 0):
        raise ValueError("variance has negative entries")
    sigma = np.sqrt(np.where(np.isfinite(variance), variance, 0.0))
    rng = np.random.default_rng(seed)
    mean = m2 = None
    for k in range(1, n_samples + 1):  # Welford over samples, per centre and feature
        values, _, _ = run(heights + sigma * rng.standard_normal(heights.shape))
        if mean is None:
            mean, m2 = values.copy(), np.zeros_like(values)
            continue
        delta = values - mean
        mean += delta / k
        m2 += delta * (values - mean)
    return np.sqrt(m2 / (n_samples - 1))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _features_kernel(
    h, centers, offsets, steps, options, out_values, out_coverage, out_gradient
):  # pragma: no cover - compiled; tested through feature_grid against the reference
    """The 13 parameters, coverage and plane gradient of the kernel at each centre [row, col].

    offsets: (row offsets, col offsets, x pairs, y pairs, triangulation cells) of the kernel;
    steps: (dx, dy) (m); options: (level, min_coverage, Smr of the peak and core, the plane's
    degeneracy threshold)."""
    row_off = offsets[0]
    do_level, min_coverage = options[0], options[1]
    n_kernel = row_off.shape[0]
    z = np.empty(n_kernel)
    valid = np.empty(n_kernel, dtype=np.bool_)
    scratch = np.empty(n_kernel)
    small = np.empty(n_kernel)
    bins = np.empty(_N_BINS + 1, dtype=np.int64)
    for n in range(centers.shape[0]):
        n_valid, mean_x, mean_y, mean_z, z_min, z_max = _gather(
            h, centers[n, 0], centers[n, 1], offsets, steps, z, valid
        )
        out_coverage[n] = n_valid / n_kernel
        out_gradient[n, 0] = np.nan
        out_gradient[n, 1] = np.nan
        if n_valid / n_kernel < min_coverage or n_valid < 3:
            out_values[n, :] = np.nan
            continue
        a = 0.0
        b = 0.0
        if do_level:
            a, b, fitted = _plane(offsets, steps, z, valid, mean_x, mean_y, mean_z, options[4])
            if fitted:
                out_gradient[n, 0] = a
                out_gradient[n, 1] = b
        peak, pit = _height_parameters(
            offsets, steps, z, valid, n_valid, mean_x, mean_y, mean_z, a, b, do_level,
            z_max - z_min, scratch, out_values[n],
        )  # fmt: skip
        _hybrid_parameters(offsets, steps, z, valid, out_values[n])
        c_peak, c_core = _two_largest_ranks(
            scratch,
            n_valid,
            _smc_rank(options[2], n_valid),
            _smc_rank(options[3], n_valid),
            pit,
            peak,
            bins,
            small,
        )
        _volume_parameters(z, valid, n_valid, c_peak, c_core, out_values[n])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _gather(h, r0, c0, offsets, steps, z, valid):  # pragma: no cover - compiled
    """The kernel's finite heights at centre (r0, c0) into z, valid; their count, the mean
    position (x, y) (m, from the centre) and height, and the height range."""
    ny, nx = h.shape
    row_off, col_off = offsets[0], offsets[1]
    dx, dy = steps
    n_valid = 0
    sum_x = 0.0
    sum_y = 0.0
    sum_z = 0.0
    z_min = np.inf
    z_max = -np.inf
    for k in range(row_off.shape[0]):
        rr = r0 + row_off[k]
        cc = c0 + col_off[k]
        ok = False
        if 0 <= rr < ny and 0 <= cc < nx:
            value = h[rr, cc]
            if np.isfinite(value):
                ok = True
                z[k] = value
                n_valid += 1
                sum_x += col_off[k] * dx
                sum_y += row_off[k] * dy
                sum_z += value
                z_min = min(z_min, value)
                z_max = max(z_max, value)
        valid[k] = ok
    if n_valid == 0:
        return 0, 0.0, 0.0, 0.0, z_min, z_max
    return n_valid, sum_x / n_valid, sum_y / n_valid, sum_z / n_valid, z_min, z_max


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _plane(offsets, steps, z, valid, mean_x, mean_y, mean_z, degenerate):  # pragma: no cover
    """Least-squares plane z = a x + b y through the valid heights: (a, b, whether it is
    determined) ((0, 0, False) when the valid cells lie on a line)."""
    row_off, col_off = offsets[0], offsets[1]
    dx, dy = steps
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    sxz = 0.0
    syz = 0.0
    for k in range(row_off.shape[0]):
        if valid[k]:
            xc = col_off[k] * dx - mean_x
            yc = row_off[k] * dy - mean_y
            zc = z[k] - mean_z
            sxx += xc * xc
            sxy += xc * yc
            syy += yc * yc
            sxz += xc * zc
            syz += yc * zc
    det = sxx * syy - sxy * sxy
    if det > degenerate * (sxx + syy) ** 2:
        return (sxz * syy - syz * sxy) / det, (syz * sxx - sxz * sxy) / det, True
    return 0.0, 0.0, False


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _height_parameters(
    offsets, steps, z, valid, n_valid, mean_x, mean_y, mean_z, a, b, do_level, z_range, scratch, out
):  # pragma: no cover - compiled
    """Residuals from the plane (or the raw heights) centred on their mean, in place in z (and
    packed into scratch); Sa, Sq, Ssk, Sku, Sp, Sv, Sz into out[0:7]; returns (peak, pit)."""
    row_off, col_off = offsets[0], offsets[1]
    dx, dy = steps
    n_kernel = row_off.shape[0]
    sum_r = 0.0
    for k in range(n_kernel):
        if valid[k]:
            r = z[k] - mean_z
            if do_level:
                r -= a * (col_off[k] * dx - mean_x) + b * (row_off[k] * dy - mean_y)
            z[k] = r
            sum_r += r
    mean_r = sum_r / n_valid
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    s4 = 0.0
    peak = -np.inf
    pit = np.inf
    m = 0
    for k in range(n_kernel):
        if valid[k]:
            zc = z[k] - mean_r
            z[k] = zc
            scratch[m] = zc
            m += 1
            zc2 = zc * zc
            s1 += abs(zc)
            s2 += zc2
            s3 += zc2 * zc
            s4 += zc2 * zc2
            peak = max(peak, zc)
            pit = min(pit, zc)
    sq = math.sqrt(s2 / n_valid)
    out[0] = s1 / n_valid
    out[1] = sq
    if sq <= 1e-10 * z_range or sq == 0.0:
        out[2] = 0.0
        out[3] = 0.0
    else:
        out[2] = (s3 / n_valid) / sq**3
        out[3] = (s4 / n_valid) / sq**4
    out[4] = peak
    out[5] = -pit
    out[6] = peak - pit
    return peak, pit


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _hybrid_parameters(offsets, steps, z, valid, out):  # pragma: no cover - compiled
    """Sdq (forward differences over valid pairs, each direction its own mean) into out[7] and
    Sdr (two-diagonal triangulation over cells with four valid corners) into out[8]."""
    x_pairs, y_pairs, cells = offsets[2], offsets[3], offsets[4]
    dx, dy = steps
    gx2, n_x = _squared_slopes(x_pairs, valid, z, dx)
    gy2, n_y = _squared_slopes(y_pairs, valid, z, dy)
    if n_x > 0 and n_y > 0:
        out[7] = math.sqrt(gx2 / n_x + gy2 / n_y)
    else:
        out[7] = np.nan
    flat = (dx * dy) ** 2
    area = 0.0
    n_cells = 0
    for q in range(cells.shape[0]):
        i00 = cells[q, 0]
        i01 = cells[q, 1]
        i10 = cells[q, 2]
        i11 = cells[q, 3]
        if valid[i00] and valid[i01] and valid[i10] and valid[i11]:
            bottom = (dy * (z[i01] - z[i00])) ** 2
            top = (dy * (z[i11] - z[i10])) ** 2
            left = (dx * (z[i10] - z[i00])) ** 2
            right = (dx * (z[i11] - z[i01])) ** 2
            area += 0.25 * (
                math.sqrt(bottom + left + flat)
                + math.sqrt(bottom + right + flat)
                + math.sqrt(top + right + flat)
                + math.sqrt(top + left + flat)
            )
            n_cells += 1
    if n_cells > 0:
        out[8] = (area / (n_cells * dx * dy) - 1.0) * 100.0
    else:
        out[8] = np.nan


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _volume_parameters(z, valid, n_valid, c_peak, c_core, out):  # pragma: no cover - compiled
    """Vmp, Vmc, Vvc, Vvv into out[9:13], from the heights c = Smc(mr) of the peak and core."""
    vm_p = 0.0
    vv_p = 0.0
    vm_q = 0.0
    vv_q = 0.0
    for k in range(z.shape[0]):
        if valid[k]:
            zc = z[k]
            vm_p += max(zc - c_peak, 0.0)
            vv_p += max(c_peak - zc, 0.0)
            vm_q += max(zc - c_core, 0.0)
            vv_q += max(c_core - zc, 0.0)
    out[9] = vm_p / n_valid
    out[10] = (vm_q - vm_p) / n_valid
    out[11] = (vv_p - vv_q) / n_valid
    out[12] = vv_q / n_valid


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _squared_slopes(pairs, valid, z, step):  # pragma: no cover - compiled
    """Sum of squared forward differences (z[j] - z[i]) / step over the valid pairs, and their count."""
    total = 0.0
    count = 0
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        if valid[i] and valid[j]:
            g = (z[j] - z[i]) / step
            total += g * g
            count += 1
    return total, count


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _smc_rank(ratio, n):  # pragma: no cover - compiled
    """1-based rank of Smc(ratio) among n heights sorted descending (see iso25178.smc_index)."""
    return max(int(math.ceil(ratio * n * (1.0 - 1e-12))), 1)


_N_BINS = 128


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _two_largest_ranks(values, n, k1, k2, lo, hi, bins, small):  # pragma: no cover - compiled
    """The k1-th and k2-th largest (1-based) of values[:n], exactly, all in [lo, hi].

    One counting pass over _N_BINS equal-width bins finds the bin holding each
    rank; only that bin's values are then selected by quickselect. On random
    data this avoids the unpredictable branches of a quickselect over all n.
    """
    if hi <= lo:
        return lo, lo
    scale = _N_BINS / (hi - lo)
    bins[:] = 0
    for i in range(n):
        b = min(int((values[i] - lo) * scale), _N_BINS - 1)
        bins[b] += 1
    out = np.empty(2)
    for which in range(2):
        k = k1 if which == 0 else k2
        above = 0
        b = _N_BINS - 1
        while above + bins[b] < k:
            above += bins[b]
            b -= 1
        m = 0
        for i in range(n):
            if min(int((values[i] - lo) * scale), _N_BINS - 1) == b:
                small[m] = values[i]
                m += 1
        out[which] = _kth_largest(small, m, k - above)
    return out[0], out[1]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _kth_largest(values, n, k):  # pragma: no cover - compiled
    """The k-th largest (1-based) of values[:n], by in-place quickselect (reorders values[:n])."""
    target = n - k  # 0-based position in ascending order
    lo = 0
    hi = n - 1
    while lo < hi:
        pivot = values[(lo + hi) // 2]
        i = lo
        j = hi
        while i <= j:
            while values[i] < pivot:
                i += 1
            while values[j] > pivot:
                j -= 1
            if i <= j:
                tmp = values[i]
                values[i] = values[j]
                values[j] = tmp
                i += 1
                j -= 1
        if target <= j:
            hi = j
        elif target >= i:
            lo = i
        else:
            break
    return values[target]
