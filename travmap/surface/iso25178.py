"""ISO 25178-2 areal parameters of one region: the plain reference implementation.

Definitions and discretisation follow specs/iso25178.md ("travmap" column):

- heights ``z`` are indexed [row = y, col = x] with steps ``dy_m`` and ``dx_m``;
  NaN means not measured and is excluded from every sum (never zero-filled);
- ``level="plane"`` removes the least-squares plane fitted on the valid region
  cells only; heights are then taken from the mean of the valid cells;
- Sku is the plain (not excess) kurtosis; moments are population moments;
- Sdq = sqrt(mean_x(gx^2) + mean_y(gy^2)), forward differences, each mean over
  the pairs in that direction whose two cells are valid;
- Sdr (percent) by the two-diagonal triangulation (ISO 25178-2:2021 D.15) over
  cells whose four corners are valid, divided by the same cells' projected area;
- volume parameters from the empirical identity Vm(mr) = mean(max(z - c, 0)),
  Vv(mr) = mean(max(c - z, 0)), c = Smc(mr) = the ceil(mr N)-th largest height,
  with Vmp = Vm(10 %), Vmc = Vm(80 %) - Vm(10 %), Vvv = Vv(80 %),
  Vvc = Vv(10 %) - Vv(80 %).

Heights and height-like parameters are in the unit of ``z`` (m in travmap);
Sdq is dimensionless; Sdr is in percent.
"""

from __future__ import annotations

import math

import numpy as np

PARAMETER_NAMES: tuple[str, ...] = (
    "Sa",
    "Sq",
    "Ssk",
    "Sku",
    "Sp",
    "Sv",
    "Sz",
    "Sdq",
    "Sdr",
    "Vmp",
    "Vmc",
    "Vvc",
    "Vvv",
)
MATERIAL_RATIO_PEAK = 0.10
MATERIAL_RATIO_CORE = 0.80
DEFAULT_MIN_COVERAGE = 0.8
PLANE_DEGENERATE = 1e-9
# Sq below this fraction of the raw height range is rounding noise of an exact plane.
_FLAT_RELATIVE = 1e-10


def check_steps(dx_m: float, dy_m: float | None) -> tuple[float, float]:
    """Validate grid steps; returns (dx, dy)."""
    dy_m = dx_m if dy_m is None else dy_m
    for name, value in (("dx_m", dx_m), ("dy_m", dy_m)):
        if not (
            isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value > 0
        ):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(dx_m), float(dy_m)


def check_level(level: str | None) -> str | None:
    """Validate the ``level`` argument ('plane', or None / 'none')."""
    if level in (None, "none"):
        return None
    if level != "plane":
        raise ValueError(f"level must be 'plane' or None, got {level!r}")
    return level


def smc_index(ratio: float, n: int) -> int:
    """0-based index into the descending-sorted heights of Smc(ratio): the ceil(ratio n)-th largest."""
    return max(int(math.ceil(ratio * n * (1 - 1e-12))), 1) - 1


def nan_parameters(coverage: float) -> dict[str, float]:
    """Every parameter NaN (coverage below the threshold), with the coverage."""
    out = {name: math.nan for name in PARAMETER_NAMES}
    out["coverage"] = coverage
    return out


def areal_parameters(
    z: np.ndarray,
    dx_m: float,
    dy_m: float | None = None,
    mask: np.ndarray | None = None,
    level: str | None = "plane",
    min_coverage: float = DEFAULT_MIN_COVERAGE,
) -> dict[str, float]:
    """The 13 parameters of the region ``mask`` (True = in the region) of ``z``.

    Returns a dict with keys ``Sa Sq Ssk Sku Sp Sv Sz Sdq Sdr Vmp Vmc Vvc Vvv``
    and ``coverage`` (valid fraction of the region). Every parameter is NaN when
    the coverage is below ``min_coverage``. Raises ValueError, naming the
    argument, for bad shapes or steps and for a region with no valid height.
    """
    z = np.asarray(z, dtype=float)
    if z.ndim != 2:
        raise ValueError(f"z must be a 2-D array [row = y, col = x], got {z.ndim} dimensions")
    if z.shape[0] < 2 or z.shape[1] < 2:
        raise ValueError(f"z must be at least 2 x 2, got shape {z.shape}")
    dx, dy = check_steps(dx_m, dy_m)
    level = check_level(level)
    if not 0.0 <= min_coverage <= 1.0:
        raise ValueError(f"min_coverage must be in [0, 1], got {min_coverage}")
    if mask is None:
        region = np.ones(z.shape, dtype=bool)
    else:
        region = np.asarray(mask)
        if region.shape != z.shape:
            raise ValueError(f"mask must have the shape of z {z.shape}, got {region.shape}")
        region = region.astype(bool)
    n_region = int(region.sum())
    if n_region == 0:
        raise ValueError("mask selects no cell")
    valid = region & np.isfinite(z)
    n_valid = int(valid.sum())
    if n_valid == 0:
        raise ValueError("z has no finite height inside the mask (all-NaN region)")
    coverage = n_valid / n_region
    if coverage < min_coverage or n_valid < 3:
        return nan_parameters(coverage)

    rows, cols = np.nonzero(valid)
    zr = np.full(z.shape, np.nan)
    zr[valid] = z[valid]
    if level == "plane":
        zr[valid] -= _plane_fit(cols * dx, rows * dy, z[valid])

    heights = zr[valid]
    zc = heights - heights.mean()
    out = _height_parameters(zc, raw_range=float(np.ptp(z[valid])))
    out["Sdq"] = _sdq(zr, dx, dy)
    out["Sdr"] = _sdr(zr, dx, dy)
    out.update(_volume_parameters(zc))
    out["coverage"] = coverage
    return {name: out[name] for name in (*PARAMETER_NAMES, "coverage")}


def _plane_fit(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Values at (x, y) of the least-squares plane through (x, y, z) (centred for conditioning).

    When the points do not determine a plane (collinear cells: det of the
    centred normal matrix <= PLANE_DEGENERATE x (sxx + syy)^2, a test on the
    matrix's scale that rounding cannot fool), only the mean is removed;
    features.py applies the same rule.
    """
    xm, ym = x - x.mean(), y - y.mean()
    sxx, syy, sxy = float(xm @ xm), float(ym @ ym), float(xm @ ym)
    if sxx * syy - sxy * sxy <= PLANE_DEGENERATE * (sxx + syy) ** 2:
        return np.full_like(z, z.mean())
    design = np.stack([xm, ym, np.ones_like(xm)], axis=1)
    coef, *_ = np.linalg.lstsq(design, z, rcond=None)
    return design @ coef


def _height_parameters(zc: np.ndarray, raw_range: float) -> dict[str, float]:
    sa = float(np.mean(np.abs(zc)))
    sq = float(np.sqrt(np.mean(zc**2)))
    if sq <= _FLAT_RELATIVE * raw_range or sq == 0.0:
        # An exact plane after leveling: every parameter is 0 (spec 3.6); Ssk, Sku would be 0/0.
        ssk = sku = 0.0
    else:
        normalised = zc / sq
        ssk = float(np.mean(normalised**3))
        sku = float(np.mean(normalised**4))
    sp, sv = float(zc.max()), float(-zc.min())
    return {"Sa": sa, "Sq": sq, "Ssk": ssk, "Sku": sku, "Sp": sp, "Sv": sv, "Sz": sp + sv}


def _sdq(zr: np.ndarray, dx: float, dy: float) -> float:
    gx = np.diff(zr, axis=1) / dx  # NaN wherever either cell is invalid
    gy = np.diff(zr, axis=0) / dy
    gx, gy = gx[np.isfinite(gx)], gy[np.isfinite(gy)]
    if gx.size == 0 or gy.size == 0:
        return math.nan
    return float(np.sqrt(np.mean(gx**2) + np.mean(gy**2)))


def _sdr(zr: np.ndarray, dx: float, dy: float) -> float:
    dzx = np.diff(zr, axis=1)  # x edges, shape (ny, nx - 1)
    dzy = np.diff(zr, axis=0)  # y edges, shape (ny - 1, nx)
    bottom, top = (dy * dzx[:-1, :]) ** 2, (dy * dzx[1:, :]) ** 2
    left, right = (dx * dzy[:, :-1]) ** 2, (dx * dzy[:, 1:]) ** 2
    flat = (dx * dy) ** 2
    # Each corner triangle (one x edge, one y edge) has half its normal's length;
    # the cell is the mean of its two triangulations = a quarter of the four corners.
    cell_area = 0.25 * (
        np.sqrt(bottom + left + flat)
        + np.sqrt(bottom + right + flat)
        + np.sqrt(top + right + flat)
        + np.sqrt(top + left + flat)
    )
    cell_area = cell_area[np.isfinite(cell_area)]  # cells whose four corners are valid
    if cell_area.size == 0:
        return math.nan
    return float((cell_area.sum() / (cell_area.size * dx * dy) - 1.0) * 100.0)


def material_ratio_volumes(heights: np.ndarray, ratio: float) -> tuple[float, float, float]:
    """(Smc(mr), Vm(mr), Vv(mr)) of a 1-D sample of heights, by the empirical identity.

    Smc(mr) is the ceil(mr N)-th largest height (the material-ratio step function).
    """
    heights = np.asarray(heights, dtype=float).ravel()
    if heights.size == 0:
        raise ValueError("heights is empty")
    if not 0.0 <= ratio <= 1.0:
        raise ValueError(f"ratio must be in [0, 1], got {ratio}")
    descending = -np.sort(-heights)
    c = float(descending[smc_index(ratio, heights.size)])
    return (
        c,
        float(np.mean(np.maximum(heights - c, 0.0))),
        float(np.mean(np.maximum(c - heights, 0.0))),
    )


def _volume_parameters(zc: np.ndarray) -> dict[str, float]:
    _, vm_p, vv_p = material_ratio_volumes(zc, MATERIAL_RATIO_PEAK)
    _, vm_q, vv_q = material_ratio_volumes(zc, MATERIAL_RATIO_CORE)
    return {"Vmp": vm_p, "Vmc": vm_q - vm_p, "Vvc": vv_p - vv_q, "Vvv": vv_q}
