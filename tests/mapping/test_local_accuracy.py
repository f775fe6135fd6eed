"""The map as a ring statistic sees it: plane-levelled map against plane-levelled truth."""

import math

import numpy as np
import pytest

from travmap.mapping.elevation import ElevationMap
from travmap.mapping.mapper import local_accuracy
from travmap.surface.masks import ring

RES_M = 0.005


def _maps(noise_sigma_m: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    shape = (120, 120)
    truth = rng.normal(0.0, 0.002, shape)  # Sq 2 mm of white roughness
    rows, cols = np.mgrid[: shape[0], : shape[1]]
    pose_error = 0.004 + 1e-4 * cols - 2e-4 * rows  # an offset and a tilt: the pose's, not shape
    m = ElevationMap(RES_M, shape, (0.0, 0.0))
    m.elevation[:] = truth + pose_error + rng.normal(0.0, noise_sigma_m, shape)
    m.variance[:] = (noise_sigma_m**2 if noise_sigma_m > 0 else 1e-12) + 0.003**2  # + the pose's
    m.shape_variance[:] = noise_sigma_m**2 if noise_sigma_m > 0 else 1e-12
    m.count[:] = 1
    return m, truth


def test_an_offset_and_a_tilt_of_the_pose_do_not_count_and_the_roughness_is_seen_as_it_is():
    m, truth = _maps(0.0)
    out = local_accuracy(m, truth, ring(0.1, 0.2, RES_M), np.array([[60, 60], [55, 62]]))
    assert out["centres"] == 2
    assert out["rmse_local_m"] == pytest.approx(0.0, abs=1e-12)
    assert out["sq_ratio_median"] == pytest.approx(1.0, abs=1e-9)


def test_white_map_noise_shows_as_itself_with_its_shape_calibration_and_raises_the_perceived_sq():
    m, truth = _maps(0.001)
    centres = np.array([[r, c] for r in (45, 60, 75) for c in (45, 60, 75)])
    out = local_accuracy(m, truth, ring(0.1, 0.2, RES_M), centres)
    assert out["rmse_local_m"] == pytest.approx(0.001, rel=0.05)
    assert out["within_1_sigma_local"] == pytest.approx(0.683, abs=0.03)
    assert out["within_2_sigma_local"] == pytest.approx(0.954, abs=0.02)
    assert out["sq_ratio_median"] == pytest.approx(math.hypot(2.0, 1.0) / 2.0, rel=0.03)


def test_rings_that_leave_the_map_or_its_measured_cells_are_not_counted():
    m, truth = _maps(0.001)
    m.elevation[:, :20] = np.nan
    out = local_accuracy(m, truth, ring(0.1, 0.2, RES_M), np.array([[60, 5], [60, 42], [60, 60]]))
    assert out["centres"] == 1  # the first leaves the map, the second reaches unknown cells


@pytest.mark.parametrize("shift_rc", [(0.4, -1.3), (-2.2, 0.7)])
def test_a_shift_along_the_wall_counts_unless_removed_and_then_the_map_is_the_truth(shift_rc):
    """A map of a smooth rough wall (Sq about 2 mm, 3-cell correlation) seen shifted by a
    fraction of a cell and more, with an offset and a tilt: levelling alone leaves the shift's
    error; removing the best shift too leaves almost none and finds the shift."""
    from scipy.ndimage import gaussian_filter, map_coordinates

    rng = np.random.default_rng(4)
    truth = gaussian_filter(rng.normal(0.0, 1.0, (140, 140)), 3.0)
    truth *= 0.002 / truth.std()
    rows, cols = np.mgrid[:140, :140].astype(float)
    seen = map_coordinates(truth, [rows + shift_rc[0], cols + shift_rc[1]], order=3, mode="nearest")
    m = ElevationMap(RES_M, truth.shape, (0.0, 0.0))
    m.elevation[:] = seen + 0.003 + 1e-4 * cols
    m.shape_variance[:] = (5e-5) ** 2
    m.count[:] = 1
    centres = np.array([[70, 70], [66, 74]])
    plain = local_accuracy(m, truth, ring(0.1, 0.2, RES_M), centres)
    shifted = local_accuracy(m, truth, ring(0.1, 0.2, RES_M), centres, remove_shift=True)
    assert plain["rmse_local_m"] > 2e-4
    assert shifted["rmse_local_m"] < 0.05 * plain["rmse_local_m"]
    assert shifted["within_1_sigma_local"] > 0.95
    assert shifted["shift_median_m"] == pytest.approx(math.hypot(*shift_rc) * RES_M, rel=0.02)
    assert shifted["sq_ratio_median"] == pytest.approx(1.0, abs=0.01)
