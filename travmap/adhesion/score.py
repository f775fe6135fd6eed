"""The adhesion score S_A (paper eq. 1), the scaling T (eq. 4) and the three classes.

All functions are vectorized over numpy arrays (any shape, broadcast together).
S_A = 0 is safe, 1 hazardous. NaN inputs give NaN scores and the class UNKNOWN.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class AdhesionClass(IntEnum):
    """Traversability classes of S_A. UNKNOWN is never safe."""

    SAFE = 0
    RISKY = 1
    DROP_OFF = 2
    UNKNOWN = 3


def adhesion_score(
    fz_n: np.ndarray,
    x_f_m: np.ndarray,
    y_f_m: np.ndarray,
    d_max_m: float = 0.11,
    fz_min_n: float = 1100.0,
    fz_max_n: float = 1600.0,
) -> np.ndarray:
    """S_A = clip(max(|(x_F, y_F)| / d_max, (F_z,max - F_z) / (F_z,max - F_z,min)), 0, 1).

    fz_n: downforce F_z (N); x_f_m, y_f_m: point of downforce in the body frame (m).
    """
    if d_max_m <= 0:
        raise ValueError(f"d_max_m must be positive, got {d_max_m}")
    if fz_max_n <= fz_min_n:
        raise ValueError(f"fz_max_n must exceed fz_min_n, got {fz_max_n} <= {fz_min_n}")
    fz = np.asarray(fz_n, dtype=float)
    shift = np.hypot(np.asarray(x_f_m, dtype=float), np.asarray(y_f_m, dtype=float)) / d_max_m
    force = (fz_max_n - fz) / (fz_max_n - fz_min_n)
    return np.clip(np.maximum(shift, force), 0.0, 1.0)


def adhesion_score_from_params(fz_n, x_f_m, y_f_m, params) -> np.ndarray:
    """:func:`adhesion_score` with thresholds from :class:`travmap.config.AdhesionParams`."""
    return adhesion_score(fz_n, x_f_m, y_f_m, params.d_max_m, params.fz_min_n, params.fz_max_n)


def slide_margin_lower_bound_n(
    s_a_hi: np.ndarray, params, mass_kg: float, inclination_rad: float
) -> np.ndarray:
    """A lower bound (N) on the friction margin against sliding down the wall, slip_hold =
    mu_w,s F_z + mu_s,s N_seal - m g sin(beta) (adhesion spec 5.10), from an upper bound of S_A:
    eq. 1 gives S_A >= (F_z,max - F_z) / (F_z,max - F_z,min), so F_z >= F_z,max - S_A,hi
    (F_z,max - F_z,min). The seal's friction, which only helps, is left out and the wheels' static
    friction taken as the sliding one. -inf where S_A,hi is 1 or unknown (eq. 1 clips: F_z may
    then be anything below F_z,min)."""
    s = np.asarray(s_a_hi, dtype=float)
    fz = params.fz_max_n - s * (params.fz_max_n - params.fz_min_n)
    margin = params.wheel_friction * fz - mass_kg * 9.81 * np.sin(inclination_rad)
    return np.where(np.isfinite(s) & (s < 1.0), margin, -np.inf)


def scale_score(s_a: np.ndarray) -> np.ndarray:
    """The paper's eq. 4: T(S_A) = clip(4 S_A - 1.5, 0, 1)."""
    return np.clip(4.0 * np.asarray(s_a, dtype=float) - 1.5, 0.0, 1.0)


def classify(s_a: np.ndarray, safe_max: float = 0.25, dropoff_above: float = 0.99) -> np.ndarray:
    """Class per score (int8 array of :class:`AdhesionClass`): safe <= safe_max < risky <= dropoff_above < drop-off.

    NaN scores are UNKNOWN.
    """
    s = np.asarray(s_a, dtype=float)
    cls = np.full(s.shape, AdhesionClass.RISKY, dtype=np.int8)
    cls[s <= safe_max] = AdhesionClass.SAFE
    cls[s > dropoff_above] = AdhesionClass.DROP_OFF
    cls[np.isnan(s)] = AdhesionClass.UNKNOWN
    return cls
