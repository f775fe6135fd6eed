"""Validation references of the seal leakage, for tests and studies (not used by the kernels):
the Level-1 law in numpy, and the Level-2 Reynolds lubrication solve on the unrolled seal strip
(adhesion spec 5.6)."""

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
