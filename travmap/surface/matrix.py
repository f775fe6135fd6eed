"""The adhesion model's inputs, once: the feature names, their units, and the matrix built from a
height grid. The dataset (training), the session (serving) and the survey (truth) all build their
features here, so training and serving cannot drift apart.

A row is one candidate robot centre: the 13 ISO 25178-2 ring parameters (``PARAMETER_NAMES``),
the ring's best-fit slope (deg) and the wall's inclination (deg), in ``FEATURE_COLUMNS`` order.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from travmap.surface.features import feature_grid
from travmap.surface.iso25178 import PARAMETER_NAMES

CONTEXT_FEATURES = ("slope_deg", "inclination_deg")
FEATURE_COLUMNS = (*PARAMETER_NAMES, *CONTEXT_FEATURES)
FEATURE_UNITS = {
    **{name: "m" for name in PARAMETER_NAMES},
    "Ssk": "1",
    "Sku": "1",
    "Sdq": "1",
    "Sdr": "%",
    "Vmp": "m^3/m^2",
    "Vmc": "m^3/m^2",
    "Vvc": "m^3/m^2",
    "Vvv": "m^3/m^2",
    "slope_deg": "deg",
    "inclination_deg": "deg",
}
# The columns a height grid gives per centre (the inclination comes from the georeference).
SAMPLE_FEATURE_COLUMNS = (*PARAMETER_NAMES, "slope_deg", "coverage")


def feature_columns_at(
    heights: np.ndarray,
    resolution_m: float,
    kernel: np.ndarray,
    cells: np.ndarray,
    features,
    threads: int = 1,
) -> dict[str, np.ndarray]:
    """The :data:`SAMPLE_FEATURE_COLUMNS` (13 ring parameters, slope_deg, coverage) of ``kernel`` at
    ``cells`` on a height grid, as ``features`` (the ``features`` config section: levelling,
    minimum coverage, chunk size) asks; on ``threads`` threads (the values do not depend on it).

    heights: (ny, nx) m, [row = y, col = x], NaN = unknown; cells: (N, 2) [row, col], clipped
    into the grid. Returns {column: (N,) values}; below the minimum coverage the values are NaN
    (all of them where nothing under any of the rings is mapped).
    """
    if not np.isfinite(heights).any():
        out = {name: np.full(len(cells), np.nan) for name in SAMPLE_FEATURE_COLUMNS}
        out["coverage"] = np.zeros(len(cells))
        return out
    grid = feature_grid(
        heights,
        resolution_m,
        kernel,
        np.clip(cells, 0, np.array(heights.shape) - 1),
        level=features.level,
        min_coverage=features.min_coverage,
        chunk_centers=features.chunk_centers,
        threads=threads,
    )
    out = {name: grid.values[:, j] for j, name in enumerate(grid.names)}
    out.update(slope_deg=np.degrees(grid.slope_rad), coverage=grid.coverage)
    return out


def feature_matrix(
    columns: Mapping[str, np.ndarray], inclination_deg: float | np.ndarray
) -> np.ndarray:
    """The model's input matrix (N, len(FEATURE_COLUMNS)) from sample columns (as
    :func:`feature_columns_at` gives them, or a dataset table) and the wall inclination (deg)."""
    n = len(columns[PARAMETER_NAMES[0]])
    inclination = np.broadcast_to(np.asarray(inclination_deg, dtype=float), (n,))
    return np.column_stack(
        [np.asarray(columns[name], dtype=float) for name in (*PARAMETER_NAMES, "slope_deg")]
        + [inclination]
    )


def table_matrix(table) -> np.ndarray:
    """The model's input matrix of a dataset table (its FEATURE_COLUMNS, in order, as float)."""
    return table[list(FEATURE_COLUMNS)].to_numpy(float)
