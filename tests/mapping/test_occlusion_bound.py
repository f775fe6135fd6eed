"""Occlusion as a bound: a ray that passed over a cell to hit the wall beyond bounds it from above."""

import numpy as np
import pytest

from travmap.mapping.elevation import ElevationMap, FrameView, MapParams

RES = 0.002
I4 = np.eye(4)
ORIGIN = np.array([0.051, 0.0, 0.10])  # the camera centre, 0.1 m off the wall
DEEP = np.array([0.051, 0.0611, -0.010])  # a point 10 mm down a hole, in row 30


def plane(z=0.0, n=40_000, seed=0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, 0.1, (n, 2))
    return np.column_stack([xy, np.full(n, z)])


def fused(occlusion_bound=True, with_deep=True):
    m = ElevationMap(
        RES,
        (50, 50),
        (0.0, 0.0),
        MapParams(interpolation_max_gap_m=0.0, occlusion_bound_ray_step=1),
    )
    m.fuse_points(plane(), np.full(40_000, 1e-8), I4, None, 0.0)
    points = np.vstack([plane(seed=1), DEEP]) if with_deep else plane(seed=1)
    stats = m.fuse_points(points, np.full(len(points), 1e-8), I4, None, 1.0,
                          view=FrameView(ORIGIN, occlusion_bound=occlusion_bound))  # fmt: skip
    return m, stats


def test_the_cells_a_ray_passed_below_the_map_take_the_ray_height_and_are_censored():
    m, stats = fused()
    rise = 0.11 / 0.0611  # the ray's height gain per metre back toward the camera
    # row 29's central half (y 58.5-59.5 mm) is crossed 1.6-2.6 mm back from the hit; with
    # samples every 0.5 mm the lowest there is at 2.0 mm; row 28's at 4.0 mm; row 27's at 6.0 mm,
    # where the ray is 0.8 mm above the wall
    assert m.elevation[29, 25] == pytest.approx(-0.010 + rise * 0.0020, abs=1e-9)
    assert m.elevation[28, 25] == pytest.approx(-0.010 + rise * 0.0040, abs=1e-9)
    assert m.censored[29, 25] and m.censored[28, 25] and not m.censored[27, 25]
    assert m.elevation[27, 25] == pytest.approx(0.0, abs=1e-9)
    excess = 0.010 - rise * 0.0020
    assert m.variance[29, 25] == pytest.approx(excess**2, rel=1e-3)
    assert stats.cells_censored == 2 and m.censored.sum() == 2


def test_rays_over_a_flat_wall_bound_nothing_and_the_bound_is_off_by_default():
    m, stats = fused(with_deep=False)
    assert stats.cells_censored == 0 and not m.censored.any()
    m, stats = fused(occlusion_bound=False)
    assert stats.cells_censored == 0 and m.elevation[29, 25] == pytest.approx(0.0, abs=1e-9)


def test_the_censored_layer_survives_a_save(tmp_path):
    m, _ = fused()
    back = ElevationMap.load(m.save(tmp_path / "map.npz"))
    np.testing.assert_array_equal(back.censored, m.censored)
