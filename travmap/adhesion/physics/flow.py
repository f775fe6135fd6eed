"""Flow laws of a gap under a seal (adhesion spec B2): laminar (Poiseuille slit) and orifice losses
in series, dp = a Q + b Q^2; numpy for callers, and the same law compiled for the kernels."""

from __future__ import annotations

import math

import numba
import numpy as np

from travmap.config import AdhesionParams


def gap_flow(a: np.ndarray, b: np.ndarray, dp_pa: np.ndarray) -> np.ndarray:
    """Q solving dp = a Q + b Q^2 (laminar + orifice in series), signed with dp (m^3/s)."""
    a, b, dp = np.broadcast_arrays(
        np.asarray(a, float), np.asarray(b, float), np.asarray(dp_pa, float)
    )
    mag = np.abs(dp)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.where(
            b > 0,
            2.0
            * mag
            / (a + np.sqrt(a * a + 4.0 * b * mag)),  # the stable form of (-a + sqrt(.)) / 2b
            mag / a,
        )
    return np.sign(dp) * np.where(np.isfinite(q), q, 0.0)


def slit_coefficients(gap_m, length_m, path_m, params: AdhesionParams):
    """(a, b) of a slit: gap g, width l (along the seal), flow path L (across it)."""
    g = np.asarray(gap_m, dtype=float)
    if np.any(g < 0):
        raise ValueError(f"gap_m must be >= 0, got min {float(np.min(g))}")
    with np.errstate(divide="ignore"):
        a = 12.0 * params.air_viscosity_pa_s * path_m / (g**3 * length_m)
        b = params.air_density_kg_m3 / (2.0 * (params.discharge_coefficient * g * length_m) ** 2)
    return a, b


def duct_flow(width_m, depth_m, path_m, dp_pa, params: AdhesionParams) -> np.ndarray:
    """Leak of a crack crossing the seal (spec B2): a slit with g = width, l = depth."""
    a, b = slit_coefficients(width_m, depth_m, path_m, params)
    return gap_flow(a, b, dp_pa)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _flow(a, b, dp):  # pragma: no cover - compiled
    mag = abs(dp)
    if mag == 0.0 or not (a < np.inf):
        return 0.0
    q = 2.0 * mag / (a + math.sqrt(a * a + 4.0 * b * mag))
    return q if dp > 0 else -q
