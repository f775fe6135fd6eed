"""Fine-scale alignment of a frame to the map: recovers a known offset, tilt and shift."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.mapping.alignment import FrameAlignment, align_to_map, height_gradient
from travmap.mapping.elevation import ElevationMap, FrameView, MapParams

RES = 0.002
I4 = np.eye(4)


def surface(x, y):
    """A smooth wall with a 40 mm and a 26 mm wave, 1 mm amplitude (m)."""
    return 1e-3 * (np.sin(2 * np.pi * x / 0.04) + np.cos(2 * np.pi * y / 0.026))


def gradient(x, y):
    gx = 1e-3 * 2 * np.pi / 0.04 * np.cos(2 * np.pi * x / 0.04)
    gy = -1e-3 * 2 * np.pi / 0.026 * np.sin(2 * np.pi * y / 0.026)
    return gx, gy


def cells(n=60):
    c = (np.arange(n) + 0.5) * RES
    xx, yy = np.meshgrid(c, c)
    return xx.ravel(), yy.ravel()


@settings(max_examples=20, deadline=None)
@given(
    dz=st.floats(-2e-3, 2e-3),
    a=st.floats(-5e-3, 5e-3),
    b=st.floats(-5e-3, 5e-3),
    dx=st.floats(-4e-4, 4e-4),
    dy=st.floats(-4e-4, 4e-4),
)
def test_align_to_map_recovers_offset_tilt_and_shift(dz, a, b, dx, dy):
    x, y = cells()
    x0, y0 = x.mean(), y.mean()
    # the frame saw the surface displaced by (dx, dy) and offset by dz + tilt
    h_frame = surface(x - dx, y - dy) + dz + a * (x - x0) + b * (y - y0)
    gx, gy = gradient(x, y)
    n = x.size
    out = align_to_map(x, y, h_frame, np.full(n, 1e-10), surface(x, y), np.full(n, 1e-10),
                       gx, gy, shift_prior_m=0.01, min_cells=100)  # fmt: skip
    assert out is not None and out.cells == n
    # linearised in the shift: exact to O(|d|^2 |h''|) = 0.1 um here
    assert out.dz_m == pytest.approx(dz, abs=2e-6)
    assert out.slope_x == pytest.approx(a, abs=1e-4) and out.slope_y == pytest.approx(b, abs=1e-4)
    assert out.dx_m == pytest.approx(dx, abs=2e-5) and out.dy_m == pytest.approx(dy, abs=2e-5)
    assert out.rms_after_m < 0.1 * out.rms_before_m + 1e-6


def test_a_flat_wall_leaves_the_shift_to_its_prior_and_too_little_overlap_aligns_nothing():
    x, y = cells()
    n = x.size
    out = align_to_map(x, y, np.full(n, 1e-3), np.full(n, 1e-8), np.zeros(n), np.full(n, 1e-8),
                       np.zeros(n), np.zeros(n), 0.002, 100)  # fmt: skip
    assert out.dz_m == pytest.approx(1e-3) and out.dx_m == 0.0 and out.dy_m == 0.0
    missing = np.full(n, np.nan)
    assert align_to_map(x, y, np.zeros(n), np.full(n, 1e-8), missing, missing,
                        np.zeros(n), np.zeros(n), 0.002, 100) is None  # fmt: skip


def test_apply_removes_the_correction_and_corrections_compose():
    rng = np.random.default_rng(1)
    p = rng.uniform(-0.1, 0.1, (50, 3))
    c = FrameAlignment(1e-3, 2e-3, -1e-3, 3e-4, -2e-4, centre_m=(0.02, -0.01))
    seen = p.copy()
    seen[:, 0] += c.dx_m
    seen[:, 1] += c.dy_m
    seen[:, 2] += c.dz_m + c.slope_x * (seen[:, 0] - 0.02) + c.slope_y * (seen[:, 1] + 0.01)
    np.testing.assert_allclose(c.apply(seen), p, atol=1e-8)  # the tilt at the shifted x: 1e-9
    d = FrameAlignment(-5e-4, 1e-3, 1e-3, 1e-4, 1e-4, centre_m=(0.0, 0.0))
    both = c.then(d)
    assert both.dz_m == pytest.approx(1e-3 - 5e-4 + 2e-3 * (0 - 0.02) - 1e-3 * (0 + 0.01))
    # up to the second-order term (tilt times shift): 1e-3 * 3e-4
    np.testing.assert_allclose(both.apply(p), d.apply(c.apply(p)), atol=5e-7)


def test_height_gradient_is_nan_next_to_unknown_cells():
    h = np.add.outer(np.arange(4.0), 2 * np.arange(5.0)) * RES  # g_y = 1, g_x = 2
    h[2, 2] = np.nan
    gx, gy = height_gradient(h, RES)
    assert gx[1, 2] == pytest.approx(2.0) and gy[1, 1] == pytest.approx(1.0)
    assert np.isnan(gx[2, 1]) and np.isnan(gy[1, 2]) and np.isnan(gx[0, 0])


def frame_points(dx=0.0, dy=0.0, dz=0.0, n=200_000, seed=0):
    """A dense frame of the wave surface over 0.12 m x 0.12 m, displaced by (dx, dy, dz)."""
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0.0, 0.12, n), rng.uniform(0.0, 0.12, n)
    return np.column_stack([x + dx, y + dy, surface(x, y) + dz]), np.full(n, 1e-10)


@pytest.mark.parametrize("align", [False, True])
def test_an_aligned_frame_with_a_pose_error_does_not_blur_the_map(align):
    params = MapParams(interpolation_max_gap_m=0.0, cell_sigma_floor_m=0.0006)  # the gate passes
    m = ElevationMap(RES, (60, 60), (0.0, 0.0), params)
    m.fuse_points(*frame_points(), I4, None, 0.0)
    first = m.elevation.copy()
    # the next frame's pose is off by 0.8 mm along the wall and 1 mm off it
    stats = m.fuse_points(
        *frame_points(8e-4, 0.0, 1e-3, seed=1), I4, None, 1.0, view=FrameView(align=align)
    )
    inner = (slice(5, -5), slice(5, -5))
    change = np.sqrt(np.mean((m.elevation - first)[inner] ** 2))
    if align:
        assert stats.alignment is not None
        assert stats.alignment.dz_m == pytest.approx(1e-3, abs=5e-5)
        assert stats.alignment.dx_m == pytest.approx(8e-4, abs=1e-4)
        assert change < 2e-5  # the map keeps its shape
    else:
        assert stats.alignment is None and change > 3e-4  # offset and smear, half each


def test_an_alignment_larger_than_the_bound_is_not_applied_and_is_said():
    m = ElevationMap(RES, (60, 60), (0.0, 0.0),
                     MapParams(interpolation_max_gap_m=0.0, alignment_max_correction_m=0.002))  # fmt: skip
    m.fuse_points(*frame_points(), I4, None, 0.0)
    stats = m.fuse_points(*frame_points(dz=4e-3, seed=1), I4, None, 1.0, view=FrameView(align=True))
    assert stats.alignment is None and "4.0 mm > 2.0 mm" in stats.alignment_rejected


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), outliers=st.floats(0.0, 0.3))
def test_the_compiled_irls_solves_what_the_dense_reference_solves(seed, outliers):
    from travmap.mapping import reference

    rng = np.random.default_rng(seed)
    x, y = cells(30)
    n = x.size
    gx, gy = gradient(x, y)
    h_map = surface(x, y)
    h_frame = surface(x - 2e-4, y + 1e-4) + 1e-3 + rng.normal(0, 2e-4, n)
    h_frame[rng.random(n) < outliers] += 5e-3  # rim cells the frame sees differently
    h_map[rng.random(n) < 0.1] = np.nan
    var_frame, var_map = rng.uniform(1e-9, 1e-7, n), rng.uniform(1e-9, 1e-7, n)
    out = align_to_map(x, y, h_frame, var_frame, h_map, var_map, gx, gy, 0.002, 10)
    want = reference.align_to_map(x, y, h_frame, var_frame, h_map, var_map, gx, gy, 0.002)
    got = [out.dz_m, out.slope_x, out.slope_y, out.dx_m, out.dy_m]
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-12)
