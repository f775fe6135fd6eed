"""Validation references of the seal leakage, for tests and studies (not used by the kernels):
the Level-1 law in numpy, and the Level-2 Reynolds lubrication solve on the unrolled seal strip
(adhesion spec 5.6); and the plain numpy twin of the wheels' contact angles (the drive)."""

from __future__ import annotations

import math

import numpy as np

from travmap.adhesion.physics.flow import gap_flow
from travmap.config import AdhesionParams


def level1_leakage(
    gap_m: np.ndarray, r_in_m: float, r_out_m: float, u_pa: np.ndarray, params: AdhesionParams
) -> np.ndarray:
    """Level-1 leak per radial line of a seal strip (m^3/s): numpy reference of the kernel's law.

    gap_m: (n_theta, n_r) gap at the cell centres of the unrolled strip, row =
    angle (periodic), column = radius from r_in to r_out; u_pa: (n_theta,)
    underpressure on the inner edge. Each line is a series path with
    a = 12 mu int dr / (g^3 r dtheta) and b = rho / (2 (C_d g_min r_out dtheta)^2).
    """
    gap = np.asarray(gap_m, dtype=float)
    if np.any(gap < 0):
        raise ValueError("gap_m must be >= 0")
    n_theta, n_r = gap.shape
    dtheta = 2 * math.pi / n_theta
    dr = (r_out_m - r_in_m) / n_r
    r = r_in_m + (np.arange(n_r) + 0.5) * dr
    g = np.maximum(gap, 1e-9)
    a = 12.0 * params.air_viscosity_pa_s * (dr / (g**3 * r[None, :])).sum(axis=1) / dtheta
    b = params.air_density_kg_m3 / (
        2.0 * (params.discharge_coefficient * g.min(axis=1) * r_out_m * dtheta) ** 2
    )
    return gap_flow(a, b, np.broadcast_to(u_pa, (n_theta,)))


def reynolds_leakage(
    gap_m: np.ndarray,
    r_in_m: float,
    r_out_m: float,
    u_pa: np.ndarray,
    params: AdhesionParams,
    inertia: bool = False,
    inertia_coefficient: float = 1e-3,
    picard_iterations: int = 8,
) -> np.ndarray:
    """Level 2: 2-D Reynolds lubrication on the unrolled seal strip; leak per angle cell (m^3/s).

    Solves div(K grad u) = 0 in polar coordinates by finite volumes, with
    K = g^3 / (12 mu), u = u_pa(theta) on the inner edge (the chambers) and
    u = 0 on the outer edge (ambient), theta periodic. Returns the flow into
    the chambers through each inner-edge face. With ``inertia``, K is reduced
    to K / (1 + c_t Re), Re = rho |q| / mu (q the flux per unit width), by
    Picard iteration. Sparse direct solve (scipy); validation path only.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve

    gap = np.asarray(gap_m, dtype=float)
    if gap.ndim != 2 or np.any(gap < 0):
        raise ValueError("gap_m must be a 2-D array of gaps >= 0")
    n_theta, n_r = gap.shape
    u_in = np.broadcast_to(np.asarray(u_pa, dtype=float), (n_theta,))
    dtheta = 2 * math.pi / n_theta
    dr = (r_out_m - r_in_m) / n_r
    r = r_in_m + (np.arange(n_r) + 0.5) * dr
    k_lam = np.maximum(gap, 1e-9) ** 3 / (12.0 * params.air_viscosity_pa_s)
    k = k_lam.copy()
    idx = np.arange(n_theta * n_r).reshape(n_theta, n_r)

    def harmonic(a, b):
        return 2.0 * a * b / (a + b)

    for _ in range(picard_iterations if inertia else 1):
        g_rad = (
            harmonic(k[:, :-1], k[:, 1:])
            * (r_in_m + (np.arange(1, n_r) * dr))[None, :]
            * dtheta
            / dr
        )
        g_tan = harmonic(k, np.roll(k, -1, axis=0)) * dr / (r[None, :] * dtheta)
        g_in = k[:, 0] * r_in_m * dtheta / (0.5 * dr)
        g_out = k[:, -1] * r_out_m * dtheta / (0.5 * dr)
        # Each face between cells i and j adds g to both diagonals and -g off the diagonal.
        face_i = np.concatenate([idx[:, :-1].ravel(), idx.ravel()])
        face_j = np.concatenate([idx[:, 1:].ravel(), np.roll(idx, -1, axis=0).ravel()])
        face_g = np.concatenate([g_rad.ravel(), g_tan.ravel()])
        diag = np.zeros(n_theta * n_r)
        np.add.at(diag, face_i, face_g)
        np.add.at(diag, face_j, face_g)
        diag[idx[:, 0]] += g_in
        diag[idx[:, -1]] += g_out
        cells = np.arange(diag.size)
        matrix = coo_matrix(
            (
                np.concatenate([diag, -face_g, -face_g]),
                (np.concatenate([cells, face_i, face_j]), np.concatenate([cells, face_j, face_i])),
            ),
            shape=(diag.size, diag.size),
        ).tocsr()
        rhs = np.zeros(diag.size)
        rhs[idx[:, 0]] = g_in * u_in
        u = spsolve(matrix, rhs).reshape(n_theta, n_r)
        if inertia:
            du_dr = np.gradient(u, dr, axis=1)
            du_dt = (np.roll(u, -1, axis=0) - np.roll(u, 1, axis=0)) / (2 * dtheta * r[None, :])
            flux = k * np.hypot(du_dr, du_dt)
            k = k_lam / (
                1.0
                + inertia_coefficient * params.air_density_kg_m3 * flux / params.air_viscosity_pa_s
            )
    return g_in * (u_in - u[:, 0])


def wheel_contact_angles_reference(
    surface_m, origin_m, resolution_m, poses, wheel_xy_m, wheel_radius_m, lookahead_m
) -> np.ndarray:
    """Plain numpy twin of :func:`travmap.adhesion.physics.drive.wheel_contact_angles` (for
    tests): each wheel's sphere-centre path along body +x, the chassis plane through the three
    centres at the pose, the steepest rise beyond the chassis' slope (rad, >= 0), (N, 3)."""
    from travmap.adhesion.physics.drive import DRIVE_STEP_M

    h = np.asarray(surface_m, dtype=float)
    ny, nx = h.shape
    x0, y0 = origin_m
    r = wheel_radius_m

    def height(x, y):
        fx = np.clip((x - x0) / resolution_m - 0.5, 0.0, nx - 1.0)
        fy = np.clip((y - y0) / resolution_m - 0.5, 0.0, ny - 1.0)
        ix, iy = np.minimum(fx.astype(int), nx - 2), np.minimum(fy.astype(int), ny - 2)
        tx, ty = fx - ix, fy - iy
        a = h[iy, ix] * (1 - tx) + h[iy, ix + 1] * tx
        b = h[iy + 1, ix] * (1 - tx) + h[iy + 1, ix + 1] * tx
        return a * (1 - ty) + b * ty

    dt = min(resolution_m, DRIVE_STEP_M)
    n_half = int(round(lookahead_m / DRIVE_STEP_M))
    s = np.arange(-n_half, n_half + 1) * DRIVE_STEP_M
    t = -lookahead_m - r + np.arange(int(np.ceil((2 * lookahead_m + 2 * r) / dt)) + 1) * dt
    out = np.zeros((len(poses), 3))
    for i, (px, py, yaw) in enumerate(np.asarray(poses, dtype=float)):
        c, sn = np.cos(yaw), np.sin(yaw)
        paths, angles = [], []
        for bx, by in wheel_xy_m:
            wx, wy = px + c * bx - sn * by, py + sn * bx + c * by
            profile = height(wx + c * t, wy + sn * t)
            d = t[None, :] - s[:, None]
            cap = np.where(d**2 <= r * r, np.sqrt(np.maximum(r * r - d**2, 0.0)), -np.inf)
            z = np.where(np.isfinite(cap), profile[None, :] + cap, -1e9)
            touch = z.argmax(axis=1)  # the first of equal heights, as the compiled loop keeps
            rows = np.arange(len(s))
            ahead = d[rows, touch]
            inner = (touch > 0) & (touch < len(t) - 1)
            j = np.where(inner, touch, 1)
            z0, z1, z2 = z[rows, j - 1], z[rows, j], z[rows, j + 1]
            curvature = z0 - 2 * z1 + z2
            with np.errstate(divide="ignore", invalid="ignore"):
                shift = np.clip(0.5 * (z0 - z2) / curvature, -0.5, 0.5)
            ahead = ahead + np.where(inner & (curvature < 0), dt * shift, 0.0)
            paths.append(z.max(axis=1))
            angles.append(np.arcsin(np.clip(ahead / r, -1.0, 1.0)))
        paths, angles = np.array(paths), np.array(angles)
        xy = np.asarray(wheel_xy_m)
        A = np.column_stack([np.ones(3), xy[:, 0], xy[:, 1]])
        tilt = np.arctan(np.linalg.solve(A, paths)[1])  # (steps,): the chassis' at each step
        out[i] = np.maximum((angles - tilt[None, :]).max(axis=1), 0.0)
    return out
