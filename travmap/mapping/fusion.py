"""The compiled per-frame fusion kernels of the elevation map (specs/mapping.md section 2): the
pose part of a height's variance, the frame's per-cell aggregates, the gated Kalman update and the
bounded interpolation of occluded cells. Grids are [row = y, col = x], heights in m, variances
in m^2; :class:`travmap.mapping.elevation.ElevationMap` calls them in order."""

from __future__ import annotations

import math

import numba
import numpy as np


def pose_height_variances(
    points_map: np.ndarray,
    T_map_body: np.ndarray,
    covariance: np.ndarray,
    grad_x: np.ndarray | None = None,
    grad_y: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Height variances J S J^T (N,) (m^2) of map points (N, 3) due to pose covariance S (6x6,
    (omega, rho), right perturbation): (total, slope).

    For a right perturbation T Exp(xi), a body point p_B moves by R(omega x p_B) + R rho,
    so dz = e_z^T R (-[p_B]x omega + rho) = -(r x p_B) . omega + r . rho with r = R^T e_z.

    With the surface's gradient (grad_x, grad_y) (N,) at the points (m/m), ``total`` is the error
    of the height at a fixed map position instead: the point also moves along the wall, by dx and
    dy, and the height there is off by dz - g_x dx - g_y dy; the same Jacobian holds with
    r = R^T (e_z - g_x e_x - g_y e_y). ``slope`` is its part from the in-plane motion alone
    (r = -R^T (g_x e_x + g_y e_y)): what a levelled region still sees of the pose error, since a
    shifted rough surface differs from itself by more than a plane. Without a gradient it is 0.
    """
    points = np.ascontiguousarray(points_map, dtype=np.float64)
    zeros = np.zeros(points.shape[0])
    gx = zeros if grad_x is None else np.ascontiguousarray(grad_x, dtype=np.float64)
    gy = zeros if grad_y is None else np.ascontiguousarray(grad_y, dtype=np.float64)
    return _pose_variance(
        points,
        np.ascontiguousarray(T_map_body, dtype=np.float64),
        np.ascontiguousarray(covariance, dtype=np.float64),
        gx,
        gy,
    )


@numba.njit(cache=True, nogil=True)
def _jsj(r0, r1, r2, p0, p1, p2, S):  # pragma: no cover - compiled
    """J S J^T for J = [-(r x p_B), r]."""
    J = np.empty(6)
    J[0] = -(r1 * p2 - r2 * p1)
    J[1] = -(r2 * p0 - r0 * p2)
    J[2] = -(r0 * p1 - r1 * p0)
    J[3] = r0
    J[4] = r1
    J[5] = r2
    acc = 0.0
    for i in range(6):
        row = 0.0
        for j in range(6):
            row += S[i, j] * J[j]
        acc += J[i] * row
    return acc


@numba.njit(cache=True, nogil=True)
def _pose_variance(
    points, T, S, gx, gy
):  # pragma: no cover - compiled; tested through pose_height_variances
    n = points.shape[0]
    total = np.empty(n)
    slope = np.empty(n)
    for k in range(n):
        d0 = points[k, 0] - T[0, 3]
        d1 = points[k, 1] - T[1, 3]
        d2 = points[k, 2] - T[2, 3]
        # p_B = R^T (p - t)
        p0 = T[0, 0] * d0 + T[1, 0] * d1 + T[2, 0] * d2
        p1 = T[0, 1] * d0 + T[1, 1] * d1 + T[2, 1] * d2
        p2 = T[0, 2] * d0 + T[1, 2] * d1 + T[2, 2] * d2
        # r_s = -R^T (g_x e_x + g_y e_y): rows 0 and 1 of R, weighted
        s0 = -(gx[k] * T[0, 0] + gy[k] * T[1, 0])
        s1 = -(gx[k] * T[0, 1] + gy[k] * T[1, 1])
        s2 = -(gx[k] * T[0, 2] + gy[k] * T[1, 2])
        total[k] = _jsj(T[2, 0] + s0, T[2, 1] + s1, T[2, 2] + s2, p0, p1, p2, S)
        if gx[k] == 0.0 and gy[k] == 0.0:
            slope[k] = 0.0
        else:
            slope[k] = _jsj(s0, s1, s2, p0, p1, p2, S)
    return total, slope


@numba.njit(cache=True, nogil=True)
def any_valid(points, var):  # pragma: no cover - compiled
    for k in range(points.shape[0]):
        if (
            np.isfinite(points[k, 0])
            and np.isfinite(points[k, 1])
            and np.isfinite(points[k, 2])
            and var[k] > 0
            and np.isfinite(var[k])
        ):
            return True
    return False


@numba.njit(cache=True, nogil=True)
def frame_cells(
    sum_w, sum_wh, sum_wh2, n_pts, r0, c0, subcell_gain, correlated_points=1.0
):  # pragma: no cover - compiled
    """The frame's cells: flat window index, map row and column, h_f and its variance.

    var_f = min(n, correlated_points) / sum(1/var) for a cell's n points, plus subcell_gain
    times the points' spread beyond their noise. ``correlated_points``: how many neighbouring
    points share one error (1: independent; a stereo matcher's window makes it about its
    area in pixels), so a cell's n points count as max(n / correlated_points, 1) measurements.
    """
    ny, nx = sum_w.shape
    m = 0
    for i in range(ny):
        for j in range(nx):
            if sum_w[i, j] > 0:
                m += 1
    cells = np.empty(m, dtype=np.int64)
    rows = np.empty(m, dtype=np.int64)
    cols = np.empty(m, dtype=np.int64)
    h_f = np.empty(m)
    var_f = np.empty(m)
    k = 0
    for i in range(ny):
        for j in range(nx):
            w = sum_w[i, j]
            if w <= 0:
                continue
            h = sum_wh[i, j] / w
            v = 1.0 / w
            noise = v
            if correlated_points > 1.0:
                v *= min(n_pts[i, j], correlated_points)
            if subcell_gain > 0:
                spread = sum_wh2[i, j] / w - h * h
                v += subcell_gain * max(spread - n_pts[i, j] * noise, 0.0)
            cells[k] = i * nx + j
            rows[k] = r0 + i
            cols[k] = c0 + j
            h_f[k] = h
            var_f[k] = v
            k += 1
    return cells, rows, cols, h_f, var_f


@numba.njit(cache=True, nogil=True)
def accumulate(
    points, var, x0, y0, res, ny, nx
):  # pragma: no cover - compiled; tested through fuse_points
    """Sums of 1/var, h/var, h^2/var and counts per cell over the frame's bounding window of cells.

    Returns (r0, c0, sum_w, sum_wh, sum_wh2, n, used): the window's first row and
    column, the (rows, cols) sums, and the number of finite in-map points used.
    """
    n = points.shape[0]
    rows = np.empty(n, dtype=np.int64)
    cols = np.empty(n, dtype=np.int64)
    r_min, r_max, c_min, c_max = ny, -1, nx, -1
    inv = 1.0 / res
    for k in range(n):
        rows[k] = -1
        if not (
            np.isfinite(points[k, 0])
            and np.isfinite(points[k, 1])
            and np.isfinite(points[k, 2])
            and np.isfinite(var[k])
            and var[k] > 0
        ):
            continue
        c = int(math.floor((points[k, 0] - x0) * inv))
        r = int(math.floor((points[k, 1] - y0) * inv))
        if 0 <= r < ny and 0 <= c < nx:
            rows[k] = r
            cols[k] = c
            r_min = min(r_min, r)
            r_max = max(r_max, r)
            c_min = min(c_min, c)
            c_max = max(c_max, c)
    if r_max < 0:
        return 0, 0, np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), 0
    shape = (r_max - r_min + 1, c_max - c_min + 1)
    sum_w = np.zeros(shape)
    sum_wh = np.zeros(shape)
    sum_wh2 = np.zeros(shape)
    n_pts = np.zeros(shape)
    used = 0
    for k in range(n):
        r = rows[k]
        if r < 0:
            continue
        c = cols[k] - c_min
        r -= r_min
        w = 1.0 / var[k]
        h = points[k, 2]
        sum_w[r, c] += w
        sum_wh[r, c] += w * h
        sum_wh2[r, c] += w * h * h
        n_pts[r, c] += 1.0
        used += 1
    return r_min, c_min, sum_w, sum_wh, sum_wh2, n_pts, used


@numba.njit(cache=True, nogil=True)
def kalman_update(
    elev,
    var,
    count,
    last,
    interp,
    disagree,
    fvar,
    svar,
    sfloor,
    rows,
    cols,
    h_f,
    var_f,
    s_f,
    t,
    gate,
    reset_after,
    inflation,
    q,
    floor,
    shape_floor,
):  # pragma: no cover - compiled; tested through fuse_points
    """The gated update; ``var`` is what the map reports (floored), ``fvar`` the filter's own
    variance that sets the gain (the floored part is common to the frames and cancels in h_f - h).
    The gate compares the innovation with the reported variance: errors that do not cancel
    between frames taken from elsewhere must not reset a cell. ``svar`` is the variance of the
    cell's height from the sensor noise alone (``s_f``: the frame's, without the pose part, which
    moves a region as a whole), propagated through the gains used and kept at least the square
    of ``sfloor``: the cell sigma floors of the frames' cameras (``shape_floor``: this frame's, per cell),
    combined linearly through the same gains (a camera's floor is common to its frames). That
    is what a statistic of a levelled region sees."""
    gated = 0
    reset = 0
    for k in range(rows.shape[0]):
        r = rows[k]
        c = cols[k]
        h = elev[r, c]
        if not np.isfinite(h) or interp[r, c]:
            elev[r, c] = h_f[k]
            fvar[r, c] = var_f[k]
            svar[r, c] = s_f[k]
            sfloor[r, c] = shape_floor[k]
            interp[r, c] = False
            disagree[r, c] = 0
        else:
            dt = 0.0
            if q > 0.0 and np.isfinite(last[r, c]):
                dt = q * max(t - last[r, c], 0.0)
            s2 = var[r, c] + dt
            f2 = fvar[r, c] + dt
            d = abs(h_f[k] - h) / math.sqrt(s2 + var_f[k])
            if d <= gate:
                gain = f2 / (f2 + var_f[k])
                elev[r, c] = (1.0 - gain) * h + gain * h_f[k]
                fvar[r, c] = f2 * var_f[k] / (f2 + var_f[k])
                svar[r, c] = (1.0 - gain) ** 2 * svar[r, c] + gain**2 * s_f[k]
                sfloor[r, c] = (1.0 - gain) * sfloor[r, c] + gain * shape_floor[k]
                disagree[r, c] = 0
            else:
                gated += 1
                disagree[r, c] = min(disagree[r, c] + 1, 255)
                if disagree[r, c] >= reset_after:
                    elev[r, c] = h_f[k]
                    fvar[r, c] = var_f[k]
                    svar[r, c] = s_f[k]
                    sfloor[r, c] = shape_floor[k]
                    disagree[r, c] = 0
                    reset += 1
                else:
                    fvar[r, c] = f2 + inflation * (h_f[k] - h) ** 2
                    svar[r, c] = svar[r, c] + inflation * (h_f[k] - h) ** 2
        var[r, c] = max(float(fvar[r, c]), floor[k])
        svar[r, c] = max(svar[r, c], sfloor[r, c] ** 2)
        count[r, c] = min(count[r, c] + 1, 65535)
        last[r, c] = t
    return gated, reset


@numba.njit(cache=True, nogil=True)
def interpolate_window(
    elev, var, interp, fvar, svar, seen, r0, c0, max_gap, res, gain
):  # pragma: no cover - compiled
    """Fill unmeasured cells between this frame's measured cells along rows and columns.

    A cell gets the mean of its row and column interpolants where both exist;
    variance = mean neighbour variance + (gain * slope * distance)^2. Both passes scan the
    window row by row (the column pass keeps each column's last seen row) and write the map
    directly: no window-sized accumulators, no strided scan.
    """
    ny, nx = seen.shape
    by_row = np.zeros((ny, nx), dtype=np.bool_)  # filled by the row pass of this frame
    filled = 0
    for rr in range(ny):
        R = r0 + rr
        prev = -1
        for cc in range(nx):
            if not seen[rr, cc]:
                continue
            gap = cc - prev
            if prev >= 0 and 1 < gap <= max_gap + 1:
                ha, hb = elev[R, c0 + prev], elev[R, c0 + cc]
                va, vb = var[R, c0 + prev], var[R, c0 + cc]
                slope = abs(hb - ha) / (gap * res)
                for j in range(prev + 1, cc):
                    C = c0 + j
                    if np.isfinite(elev[R, C]) and not interp[R, C]:
                        continue  # never overwrite a measured cell
                    t = (j - prev) / gap
                    dist = min(j - prev, cc - j) * res
                    v = 0.5 * (va + vb) + (gain * slope * dist) ** 2
                    elev[R, C] = (1 - t) * ha + t * hb
                    var[R, C] = v
                    fvar[R, C] = v
                    svar[R, C] = v
                    interp[R, C] = True
                    by_row[rr, j] = True
                    filled += 1
            prev = cc
    last = np.full(nx, -1, dtype=np.int64)  # per column, the last seen row so far
    for rr in range(ny):
        for cc in range(nx):
            if not seen[rr, cc]:
                continue
            prev = last[cc]
            last[cc] = rr
            gap = rr - prev
            if prev < 0 or not 1 < gap <= max_gap + 1:
                continue
            C = c0 + cc
            ha, hb = elev[r0 + prev, C], elev[r0 + rr, C]
            va, vb = var[r0 + prev, C], var[r0 + rr, C]
            slope = abs(hb - ha) / (gap * res)
            for j in range(prev + 1, rr):
                R = r0 + j
                t = (j - prev) / gap
                dist = min(j - prev, rr - j) * res
                h = (1 - t) * ha + t * hb
                v = 0.5 * (va + vb) + (gain * slope * dist) ** 2
                if by_row[j, cc]:  # the mean of the two interpolants
                    h = (elev[R, C] + h) / 2
                    v = (var[R, C] + v) / 2
                elif np.isfinite(elev[R, C]) and not interp[R, C]:
                    continue
                else:
                    filled += 1
                elev[R, C] = h
                var[R, C] = v
                fvar[R, C] = v
                svar[R, C] = v
                interp[R, C] = True
    return filled


OCCLUSION_BLOCK_CELLS = 16  # the occlusion bound skips blocks of this many cells a side


@numba.njit(cache=True, nogil=True)
def occlusion_bounds(
    points, var, origin, x0, y0, res, elev, max_rise
):  # pragma: no cover - compiled; tested against travmap.mapping.reference
    """Per cell of a window ``elev`` (ny, nx) whose corner is at (x0, y0) in M: the lowest height
    (m) at which a ray from the camera centre ``origin`` (3,) to one of ``points`` (N, 3) passed
    over the cell's central half, below the cell's height, before it hit the wall elsewhere, and
    that point's height variance.

    A height field cannot rise through a ray that went past it, so the wall there is below the
    ray: an upper bound (inf where no ray passed below the cell's height, and at unknown cells).
    Rays are traced back from the hit at multiples of res / 4 until they are ``max_rise`` above
    it or above the window's highest known cell; a ray above every known cell of an
    OCCLUSION_BLOCK_CELLS block bounds none of them and jumps to where it leaves the block (it
    only rises on the way back). Where the bound is below the cell's height it is the one
    :func:`travmap.mapping.reference.occlusion_bounds` traces ray step by ray step."""
    ny, nx = elev.shape
    B = OCCLUSION_BLOCK_CELLS
    nby, nbx = (ny + B - 1) // B, (nx + B - 1) // B
    block_top = np.full((nby, nbx), -np.inf)
    for r in range(ny):
        for c in range(nx):
            h = elev[r, c]
            if np.isfinite(h) and h > block_top[r // B, c // B]:
                block_top[r // B, c // B] = h
    ceiling = -np.inf
    for i in range(nby):
        for j in range(nbx):
            ceiling = max(ceiling, block_top[i, j])
    bound = np.full((ny, nx), np.inf)
    bound_var = np.zeros((ny, nx))
    inv = 1.0 / res
    step = 0.25 * res
    for k in range(points.shape[0]):
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        if not (np.isfinite(px) and np.isfinite(py) and np.isfinite(pz) and var[k] > 0):
            continue
        dx, dy, dz = px - origin[0], py - origin[1], pz - origin[2]
        length = math.sqrt(dx * dx + dy * dy)
        if length < step or dz >= 0.0:
            continue  # along the normal (it passes over no other cell) or looking away
        rise = -dz / length  # the ray's height gain per metre back toward the camera
        ux, uy = dx / length, dy / length
        hit_c = int(math.floor((px - x0) * inv))
        hit_r = int(math.floor((py - y0) * inv))
        top = min(pz + max_rise, ceiling)
        i = 1
        s = step
        while s < length and pz + rise * s <= top:
            fc = (px - ux * s - x0) * inv
            fr = (py - uy * s - y0) * inv
            c = int(math.floor(fc))
            r = int(math.floor(fr))
            if r < 0 or r >= ny or c < 0 or c >= nx:
                break
            z = pz + rise * s
            bi, bj = r // B, c // B
            if z > block_top[bi, bj]:  # to where the ray leaves the block, going back
                exit_s = math.inf
                if ux > 0.0:
                    exit_s = min(exit_s, (fc - bj * B) / (ux * inv))
                elif ux < 0.0:
                    exit_s = min(exit_s, ((bj + 1) * B - fc) / (-ux * inv))
                if uy > 0.0:
                    exit_s = min(exit_s, (fr - bi * B) / (uy * inv))
                elif uy < 0.0:
                    exit_s = min(exit_s, ((bi + 1) * B - fr) / (-uy * inv))
                i = max(i + 1, int(math.floor((s + exit_s) / step)))
                s = i * step
                continue
            if (
                (r != hit_r or c != hit_c)
                and abs(fc - c - 0.5) <= 0.25
                and abs(fr - r - 0.5) <= 0.25
                and z < elev[r, c]
                and z < bound[r, c]
            ):
                bound[r, c] = z
                bound_var[r, c] = var[k]
            i += 1
            s = i * step
    return bound, bound_var


@numba.njit(cache=True, nogil=True)
def apply_occlusion_bounds(
    elev, var, fvar, svar, censored, bound, bound_var, margin_sigma, gain
):  # pragma: no cover - compiled; tested through fuse_points
    """Cells known above a ray's bound by more than margin_sigma sigmas take the bound, are
    flagged censored, and their variance grows by (gain * excess)^2 (the wall may lie that much
    deeper again); returns the number of cells bounded."""
    n = 0
    for r in range(elev.shape[0]):
        for c in range(elev.shape[1]):
            b = bound[r, c]
            h = elev[r, c]
            if not (np.isfinite(b) and np.isfinite(h)):
                continue
            excess = h - b
            if excess > margin_sigma * math.sqrt(var[r, c] + bound_var[r, c]):
                v = max(var[r, c], bound_var[r, c]) + (gain * excess) ** 2
                elev[r, c] = b
                var[r, c] = v
                fvar[r, c] = v
                svar[r, c] = v
                censored[r, c] = True
                n += 1
    return n
