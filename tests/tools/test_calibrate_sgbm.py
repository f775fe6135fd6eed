"""tools/calibrate_sgbm.py: the sub-pixel table recovers a known locking curve, and the residual
statistics see its effect."""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def calibrate_sgbm(load_tool):
    return load_tool("calibrate_sgbm")


def _locked_pairs(offsets, noise_px, rng, frames=3, shape=(120, 160)):
    """(measured, true) disparity images: measured on the 1/16 px grid, true = measured +
    offsets[fraction] + white noise; a few unmatched pixels."""
    pairs = []
    for _ in range(frames):
        measured = np.round(rng.uniform(20.0, 40.0, shape) * 16) / 16
        k = np.rint((measured % 1.0) * 16).astype(int) % 16
        true = measured + offsets[k] + rng.normal(0.0, noise_px, shape)
        measured[rng.random(shape) < 0.05] = np.nan
        pairs.append((measured.astype(np.float32), true))
    return pairs


def test_the_table_is_the_median_error_per_sixteenth_of_a_pixel(calibrate_sgbm):
    rng = np.random.default_rng(3)
    offsets = 0.2 * np.sin(np.arange(16) * 2 * np.pi / 16)
    pairs = _locked_pairs(offsets, 0.05, rng)
    table, sigma, count = calibrate_sgbm.subpixel_table(pairs)
    np.testing.assert_allclose(table, offsets, atol=0.01)
    np.testing.assert_allclose(sigma, 0.05, rtol=0.15)
    assert count.sum() == pytest.approx(0.95 * 3 * 120 * 160, rel=0.01)


def test_the_table_takes_the_locking_out_of_the_residuals(calibrate_sgbm):
    rng = np.random.default_rng(4)
    offsets = 0.2 * np.sin(np.arange(16) * 2 * np.pi / 16) - 0.06
    pairs = _locked_pairs(offsets, 0.05, rng)
    table, _, _ = calibrate_sgbm.subpixel_table(pairs)
    raw = calibrate_sgbm.residual_stats(pairs, None)
    fixed = calibrate_sgbm.residual_stats(pairs, table)
    assert raw["median_px"] == pytest.approx(0.06, abs=0.03)  # measured - true: minus the offset
    assert abs(fixed["median_px"]) < 0.005
    assert fixed["sigma_px"] == pytest.approx(0.05, rel=0.15)
    assert fixed["sigma_px"] < 0.5 * raw["sigma_px"]
    assert fixed["correlation_area_px"] < 3  # white noise left: no spread beyond its pixel
