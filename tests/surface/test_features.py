"""feature_grid: same numbers as the reference on every centre, vectorized, with variance."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.ndimage import gaussian_filter

from travmap.surface.features import FeatureGrid, feature_grid, grid_centers
from travmap.surface.iso25178 import PARAMETER_NAMES, areal_parameters
from travmap.surface.masks import pie, ring


def reference(heights, res, kernel, centers, **kwargs):
    """areal_parameters on the kernel placed at each centre; outside the map = NaN."""
    ry, rx = kernel.shape[0] // 2, kernel.shape[1] // 2
    padded = np.full((heights.shape[0] + 2 * ry, heights.shape[1] + 2 * rx), np.nan)
    padded[ry : ry + heights.shape[0], rx : rx + heights.shape[1]] = heights
    dx, dy = (res, res) if np.isscalar(res) else res
    rows = []
    for r, c in centers:
        window = padded[r : r + 2 * ry + 1, c : c + 2 * rx + 1]
        if not np.isfinite(window[kernel]).any():
            rows.append([math.nan] * 13)
            continue
        p = areal_parameters(window, dx, dy, mask=kernel, **kwargs)
        rows.append([p[k] for k in PARAMETER_NAMES])
    return np.array(rows)


def rough_map(shape, seed=0):
    rng = np.random.default_rng(seed)
    h = gaussian_filter(rng.standard_normal(shape), 2.0) * 1e-3
    y, x = np.mgrid[0 : shape[0], 0 : shape[1]]
    return h + 2e-4 * x - 1e-4 * y


# The absolute floor of each parameter's comparison: the rounding error of the difference it
# is computed from. Ssk and Sku divide a third or fourth moment by Sq^3 or Sq^4, so a skewness
# near 0 carries about n * eps of it (1e-13 seen); Sdr is 100 * (area ratio - 1) (2e-14 seen).
CANCELLATION_FLOOR = {"Ssk": 1e-11, "Sku": 1e-11, "Sdr": 1e-12}


def assert_same(values, expected):
    """Equal to 1e-9 relative; values at cancellation level (a skewness or an Sdr near 0) are
    compared with their parameter's absolute floor instead (:data:`CANCELLATION_FLOOR`; 1e-14
    for the rest)."""
    both_nan = np.isnan(values) & np.isnan(expected)
    assert not np.any(np.isnan(values) ^ np.isnan(expected))
    rel = np.abs(values - expected) / np.maximum(np.abs(expected), 1e-300)
    floor = np.array([CANCELLATION_FLOOR.get(name, 1e-14) for name in PARAMETER_NAMES])
    assert np.all(both_nan | (rel <= 1e-9) | (np.abs(values - expected) < floor))


def test_matches_reference_with_holes_borders_and_low_coverage():
    res = 0.01
    kernel = ring(0.18, 0.20, res)
    h = rough_map((120, 90), seed=1)
    h[40:55, 30:70] = np.nan  # an occluded patch
    centers = np.array([[60, 45], [5, 5], [0, 89], [119, 0], [47, 50], [100, 20], [30, 80]])
    fg = feature_grid(h, res, kernel, centers, min_coverage=0.3)
    assert isinstance(fg, FeatureGrid) and fg.names == PARAMETER_NAMES
    assert fg.values.shape == (7, 13) and fg.coverage.shape == (7,)
    assert_same(fg.values, reference(h, res, kernel, centers, min_coverage=0.3))
    assert fg.coverage[1] < 0.5  # a corner centre: most of the ring is off the map


def test_matches_reference_on_the_paper_ring_at_5mm():
    res = 0.005
    kernel = ring(0.36, 0.40, res)
    h = rough_map((200, 240), seed=2)
    centers = grid_centers(h.shape, 37, margin=10)
    fg = feature_grid(h, res, kernel, centers, min_coverage=0.2)
    assert_same(fg.values, reference(h, res, kernel, centers, min_coverage=0.2))


def test_non_square_cells_and_no_leveling():
    dx, dy = 0.004, 0.006
    kernel = ring(0.1, 0.14, dx, dy)
    h = rough_map((90, 110), seed=3)
    centers = grid_centers(h.shape, 13)
    fg = feature_grid(h, (dx, dy), kernel, centers, level=None, min_coverage=0.1)
    assert_same(fg.values, reference(h, (dx, dy), kernel, centers, level=None, min_coverage=0.1))
    assert np.isnan(fg.gradient).all()  # no plane fitted


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 5))
def test_matches_reference_on_random_asymmetric_kernels(seed, sector):
    res = 0.02
    kernel = pie(0.1, 0.3, res, 6, [0, sector])  # not symmetric: catches a row/col swap
    h = rough_map((50, 61), seed)
    h[np.random.default_rng(seed).random(h.shape) < 0.05] = np.nan
    centers = np.random.default_rng(seed + 1).integers(0, [50, 61], size=(12, 2))
    fg = feature_grid(h, res, kernel, centers, min_coverage=0.0)
    assert_same(fg.values, reference(h, res, kernel, centers, min_coverage=0.0))


def test_plane_gradient_and_slope_follow_row_col_convention():
    res = 0.01
    ny, nx = 80, 100  # asymmetric map
    y, x = np.mgrid[0:ny, 0:nx]
    h = 0.1 * x * res + 0.3 * y * res  # dz/dx = 0.1, dz/dy = 0.3
    fg = feature_grid(h, res, ring(0.1, 0.15, res), np.array([[40, 50], [20, 70]]))
    np.testing.assert_allclose(fg.gradient, [[0.1, 0.3], [0.1, 0.3]], rtol=1e-9)
    np.testing.assert_allclose(fg.slope_rad, math.atan(math.hypot(0.1, 0.3)), rtol=1e-9)
    np.testing.assert_allclose(fg.column("Sq"), 0.0, atol=1e-12)  # texture, not tilt


def test_monte_carlo_std_of_sq_on_white_noise():
    # Flat map, N(0, sigma^2) per cell over K ring cells: std(Sq) = sigma / sqrt(2 K).
    res, sigma = 0.005, 1e-3
    kernel = ring(0.36, 0.40, res)
    h = np.zeros((200, 200))
    centers = np.array([[100, 100]])
    fg = feature_grid(h, res, kernel, centers, variance=np.full(h.shape, sigma**2), n_samples=64)
    expected = sigma / math.sqrt(2 * kernel.sum())
    assert fg.std[0, PARAMETER_NAMES.index("Sq")] == pytest.approx(expected, rel=0.3)
    zero = feature_grid(
        h + 1e-3 * np.random.default_rng(0).random(h.shape),
        res,
        kernel,
        centers,
        variance=np.zeros(h.shape),
        n_samples=4,
    )
    np.testing.assert_allclose(zero.std, 0.0, atol=1e-15)


def test_reproducible_monte_carlo():
    h = rough_map((60, 60))
    var = np.full(h.shape, 1e-8)
    k = ring(0.1, 0.14, 0.01)
    a = feature_grid(h, 0.01, k, np.array([[30, 30]]), variance=var, seed=5)
    b = feature_grid(h, 0.01, k, np.array([[30, 30]]), variance=var, seed=5)
    np.testing.assert_array_equal(a.std, b.std)


def test_chunking_and_threads_do_not_change_results():
    h = rough_map((60, 60))
    k = ring(0.1, 0.14, 0.01)
    c = grid_centers(h.shape, 3)
    whole = feature_grid(h, 0.01, k, c).values
    np.testing.assert_array_equal(feature_grid(h, 0.01, k, c, chunk_centers=7).values, whole)
    np.testing.assert_array_equal(
        feature_grid(h, 0.01, k, c, chunk_centers=7, threads=3).values, whole
    )


def test_a_ring_larger_than_the_map_is_unknown_not_an_error():
    """A window clipped at the map's edge can be smaller than the ring: the cells it misses are
    unknown, so the ring falls below coverage (NaN), or keeps what it sees when allowed to."""
    heights = rough_map((30, 30))
    big = np.ones((41, 41), bool)
    grid = feature_grid(heights, 0.01, big, np.array([[10, 10], [15, 15]]))
    assert np.isnan(grid.values).all()
    assert np.allclose(grid.coverage, 900 / 41**2)  # the map's 30 x 30 cells of the 41 x 41
    seen = feature_grid(heights, 0.01, big, np.array([[15, 15]]), min_coverage=0.5)
    assert np.isfinite(seen.values).all()
    assert seen.values[0, 1] > 0  # Sq of what the ring sees


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"heights": np.zeros(10)}, "heights must be a 2-D"),
        ({"resolution_m": -0.01}, "dx_m must be a positive"),
        ({"kernel": np.ones((4, 5), bool)}, "kernel must have odd sizes"),
        ({"centers": np.array([[1, 2, 3]])}, "centers must have shape"),
        ({"centers": np.array([[1, 99]])}, "centers: 1 centre"),
        ({"heights": np.full((30, 30), np.nan)}, "heights has no finite value"),
        ({"variance": np.zeros((3, 3))}, "variance must have the shape"),
        ({"threads": 0}, "threads must be >= 1"),
    ],
)
def test_bad_input_names_the_argument(kwargs, match):
    args = {
        "heights": rough_map((30, 30)),
        "resolution_m": 0.01,
        "kernel": ring(0.05, 0.08, 0.01),
        "centers": np.array([[10, 10]]),
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        feature_grid(**args)
