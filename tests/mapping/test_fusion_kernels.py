"""The compiled fusion kernels against their plain references (travmap.mapping.reference)."""

import copy

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.mapping import fusion, reference

RES = 0.002


def interpolation_case(seed: int, ny: int, nx: int, seen_fraction: float, measured_fraction: float):
    """A window inside a larger map (r0, c0 = 3, 2): heights and variances where the map is
    measured or seen, some cells interpolated earlier, a seen mask."""
    rng = np.random.default_rng(seed)
    shape = (ny + 5, nx + 4)
    seen = rng.random((ny, nx)) < seen_fraction
    known = rng.random(shape) < measured_fraction
    known[3 : 3 + ny, 2 : 2 + nx] |= seen
    elev = np.where(known, rng.normal(0.0, 0.002, shape), np.nan)
    var = np.where(known, rng.uniform(1e-8, 1e-6, shape), np.nan)
    interp = known & (rng.random(shape) < 0.3)
    interp[3 : 3 + ny, 2 : 2 + nx] &= ~seen  # a cell this frame saw is measured
    return [elev, var, interp, var.copy(), var.copy(), seen, 3, 2, 4, RES, 1.0]


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    ny=st.integers(1, 14),
    nx=st.integers(1, 14),
    seen_fraction=st.floats(0.05, 0.9),
    measured_fraction=st.floats(0.0, 0.5),
)
def test_the_interpolation_kernel_fills_exactly_what_the_reference_fills(
    seed, ny, nx, seen_fraction, measured_fraction
):
    case = interpolation_case(seed, ny, nx, seen_fraction, measured_fraction)
    fast, slow = copy.deepcopy(case), copy.deepcopy(case)
    assert fusion.interpolate_window(*fast) == reference.interpolate_window(*slow)
    for a, b in zip(fast[:5], slow[:5], strict=True):
        # the same sums in the same order, but LLVM may contract a * b + c into one fused
        # multiply-add on CPUs that have it: equal to the last bit or two, the same cells known
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=0.0)


def test_a_cell_between_seen_cells_on_its_row_and_column_takes_the_mean_of_both():
    nan = np.nan
    elev = np.array([[nan, 0.002, nan], [0.0, nan, 0.004], [nan, 0.006, nan]])
    var = np.where(np.isfinite(elev), 1e-6, nan)
    seen = np.isfinite(elev)
    args = [elev, var, np.zeros((3, 3), bool), var.copy(), var.copy(), seen, 0, 0, 2, RES, 0.0]
    assert fusion.interpolate_window(*args) == 1
    assert elev[1, 1] == (0.002 + 0.004) / 2  # row: 0.002, column: 0.004
    assert var[1, 1] == 1e-6 and args[2][1, 1]


def occlusion_case(seed: int, n_points: int):
    """A rough 40 x 60 cell window with a wave across it (so its blocks' tops differ) and some
    unknown cells, a camera 5 cm off the wall looking along it from up to 0.3 m away (long,
    shallow rays that cross many blocks), and points on the wall (some down holes)."""
    rng = np.random.default_rng(seed)
    ny, nx = 40, 60
    x0, y0 = 0.01, -0.02
    rows, cols = np.mgrid[0:ny, 0:nx]
    wave = 0.004 * np.sin(2 * np.pi * (cols / 37.0 + rows / 53.0) + rng.uniform(0, 6.3))
    elev = wave + rng.normal(0.0, 0.0007, (ny, nx))
    elev[rng.random((ny, nx)) < 0.1] = np.nan
    col = rng.integers(0, nx, n_points)
    row = rng.integers(0, ny, n_points)
    xy = np.column_stack([x0 + (col + rng.random(n_points)) * RES,
                          y0 + (row + rng.random(n_points)) * RES])  # fmt: skip
    z = np.nan_to_num(elev[row, col], nan=0.0) - 0.006 * (rng.random(n_points) < 0.2)
    points = np.column_stack([xy, z])
    origin = np.array([x0 + rng.uniform(-0.1, 0.2), y0 - rng.uniform(0.05, 0.3), 0.05])
    var = rng.uniform(1e-9, 1e-7, n_points)
    return points, var, origin, x0, y0, RES, elev, 0.03


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_the_occlusion_kernel_bounds_every_cell_the_reference_bounds_below_its_height(seed):
    case = occlusion_case(seed, 300)
    bound, bound_var = fusion.occlusion_bounds(*case)
    ref_bound, ref_var = reference.occlusion_bounds(*case)
    elev = case[6]
    below = ref_bound < elev  # where a bound can censor a cell (false at unknown cells)
    assert below.any()
    np.testing.assert_array_equal(bound[below], ref_bound[below])
    np.testing.assert_array_equal(bound_var[below], ref_var[below])
    assert np.isinf(bound[~below]).all()  # the rest bound nothing: the kernel skipped them
