"""Plain reference implementations of the compiled fusion kernels, for the tests.

Each does what its kernel in :mod:`travmap.mapping.fusion` does the simplest way, without the
kernel's shortcuts (the interpolation's single-pass writes, the occlusion bound's block skips).
Slow: small windows only. Grids are [row = y, col = x], heights in m, variances in m^2.
"""

from __future__ import annotations

import math

import numpy as np


def interpolate_window(elev, var, interp, fvar, svar, seen, r0, c0, max_gap, res, gain) -> int:
    """:func:`travmap.mapping.fusion.interpolate_window`: every row and column interpolant of
    the gaps of at most ``max_gap`` cells between seen cells, summed per cell, then each
    unmeasured cell that got one takes their mean (in place; returns the cells filled)."""
    ny, nx = seen.shape
    acc_h, acc_v, acc_n = np.zeros((ny, nx)), np.zeros((ny, nx)), np.zeros((ny, nx), int)
    lines = [[(r, c) for c in range(nx)] for r in range(ny)]
    lines += [[(r, c) for r in range(ny)] for c in range(nx)]
    for line in lines:
        seen_at = [i for i, (r, c) in enumerate(line) if seen[r, c]]
        for a, b in zip(seen_at, seen_at[1:], strict=False):
            if not 1 < b - a <= max_gap + 1:
                continue
            (ra, ca), (rb, cb) = line[a], line[b]
            ha, hb = elev[r0 + ra, c0 + ca], elev[r0 + rb, c0 + cb]
            va, vb = var[r0 + ra, c0 + ca], var[r0 + rb, c0 + cb]
            slope = abs(hb - ha) / ((b - a) * res)
            for j in range(a + 1, b):
                t = (j - a) / (b - a)
                r, c = line[j]
                acc_h[r, c] += (1 - t) * ha + t * hb
                acc_v[r, c] += 0.5 * (va + vb) + (gain * slope * min(j - a, b - j) * res) ** 2
                acc_n[r, c] += 1
    filled = 0
    for r, c in zip(*np.nonzero(acc_n), strict=True):
        R, C = r0 + r, c0 + c
        if np.isfinite(elev[R, C]) and not interp[R, C]:
            continue  # never overwrite a measured cell
        elev[R, C] = acc_h[r, c] / acc_n[r, c]
        var[R, C] = fvar[R, C] = svar[R, C] = acc_v[r, c] / acc_n[r, c]
        interp[R, C] = True
        filled += 1
    return filled


def occlusion_bounds(points, var, origin, x0, y0, res, elev, max_rise):
    """:func:`travmap.mapping.fusion.occlusion_bounds` traced ray step by ray step: per cell the
    lowest height at which a ray passed over its central half (before the ray's own hit cell),
    whatever the cell's height, and that point's variance (inf / 0 where no ray passed)."""
    ny, nx = elev.shape
    known = np.isfinite(elev)
    ceiling = elev[known].max() if known.any() else -math.inf
    bound, bound_var = np.full((ny, nx), np.inf), np.zeros((ny, nx))
    inv, step = 1.0 / res, 0.25 * res
    for (px, py, pz), v in zip(points, var, strict=True):
        if not (np.isfinite([px, py, pz]).all() and v > 0):
            continue
        dx, dy, dz = np.array([px, py, pz]) - origin
        length = math.sqrt(dx * dx + dy * dy)
        if length < step or dz >= 0.0:
            continue
        rise, ux, uy = -dz / length, dx / length, dy / length
        hit = (math.floor((py - y0) * inv), math.floor((px - x0) * inv))
        top = min(pz + max_rise, ceiling)
        i = 1
        while i * step < length and pz + rise * i * step <= top:
            s = i * step
            fc, fr = (px - ux * s - x0) * inv, (py - uy * s - y0) * inv
            r, c = math.floor(fr), math.floor(fc)
            if not (0 <= r < ny and 0 <= c < nx):
                break
            central = abs(fc - c - 0.5) <= 0.25 and abs(fr - r - 0.5) <= 0.25
            if (r, c) != hit and central and pz + rise * s < bound[r, c]:
                bound[r, c], bound_var[r, c] = pz + rise * s, v
            i += 1
    return bound, bound_var


def align_to_map(x, y, h_frame, var_frame, h_map, var_map, grad_x, grad_y, shift_prior_m):
    """The (dz, a, b, dx, dy) :func:`travmap.mapping.alignment.align_to_map` solves, by dense
    weighted least squares over the cells where everything is finite (the same IRLS)."""
    from travmap.mapping.alignment import HUBER_K, IRLS_ITERATIONS

    ok = np.isfinite(h_map) & np.isfinite(var_map) & np.isfinite(grad_x) & np.isfinite(grad_y)
    ok &= np.isfinite(h_frame) & (var_frame > 0)
    x, y, gx, gy = x[ok], y[ok], grad_x[ok], grad_y[ok]
    residual = h_frame[ok] - h_map[ok]
    sigma = np.sqrt(var_frame[ok] + var_map[ok])
    base = 1.0 / sigma**2
    x0, y0 = np.sum(base * x) / np.sum(base), np.sum(base * y) / np.sum(base)
    design = np.column_stack([np.ones_like(x), x - x0, y - y0, -gx, -gy])
    prior = np.diag([0.0, 0.0, 0.0, 1.0, 1.0]) / shift_prior_m**2
    weight, params = base.copy(), np.zeros(5)
    for _ in range(IRLS_ITERATIONS):
        normal = design.T @ (design * weight[:, None]) + prior
        params = np.linalg.solve(normal, design.T @ (weight * residual))
        z = np.abs(residual - design @ params) / sigma
        weight = base * np.where(z <= HUBER_K, 1.0, HUBER_K / np.maximum(z, 1e-12))
    return params
