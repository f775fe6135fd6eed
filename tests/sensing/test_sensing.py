"""Sensing: projection and its variance, SGBM depth and the disparity noise it shows."""

import math

import numpy as np
import pytest

from travmap.config import config_from_dict
from travmap.frames import pose2_to_transform
from travmap.sensing.camera import CameraModel, depth_to_points, project_depth
from travmap.sensing.stereo import StereoMatcher, apply_subpixel_correction, disparity_noise
from travmap.sim.camera import Open3DRenderer
from travmap.sim.surfaces import WallSpec, generate_wall

CFG = config_from_dict({})


def test_depth_to_points_inverts_the_pinhole():
    cam = CameraModel(CFG.camera)
    depth = np.full((cam.height, cam.width), np.nan, dtype=np.float32)
    depth[100, 300] = 2.0
    points, z = depth_to_points(depth, cam.K)
    u = cam.K[0, 0] * points[0, 0] / points[0, 2] + cam.K[0, 2]
    v = cam.K[1, 1] * points[0, 1] / points[0, 2] + cam.K[1, 2]
    assert (u, v, z[0]) == pytest.approx((300.0, 100.0, 2.0))


def test_projected_height_variance_is_the_rotated_camera_covariance():
    cam = CameraModel(CFG.camera)
    depth = np.full((cam.height, cam.width), np.nan, dtype=np.float32)
    depth[180, 240] = 1.0
    T_mc = pose2_to_transform(0.0, 0.0, 0.0) @ cam.T_body_cam
    points, variance = project_depth(depth, cam, T_mc)
    R = T_mc[:3, :3]
    s_z = 1.0 * 0.2 / (cam.K[0, 0] * 0.12)
    s_l = 1.0 * 0.3 / cam.K[0, 0]
    expected = (R[2, 0] ** 2 + R[2, 1] ** 2) * s_l**2 + R[2, 2] ** 2 * s_z**2
    assert variance[0] == pytest.approx(expected, rel=1e-6)
    assert points[0] == pytest.approx(
        T_mc[:3, :3] @ depth_to_points(depth, cam.K)[0][0] + T_mc[:3, 3]
    )


@pytest.fixture(scope="module")
def rendered_pair():
    """A frame of a wall the default sub-pixel table was not fitted on (tools/calibrate_sgbm.py
    fits on wall seeds 11-13), looking past the wall's top edge: (camera, true depth, left,
    right)."""
    cam = CameraModel(CFG.camera)
    wall = generate_wall(WallSpec("realistic", "C1", 3, (2.0, 2.5), (-1.0, -0.5), 0.002))
    renderer = Open3DRenderer(wall, cam, 0.002)
    T = pose2_to_transform(0.0, 1.2, math.pi / 2) @ cam.T_body_cam
    truth, left = renderer.depth_and_grey(T)
    right = renderer.grey(T @ cam.T_left_right)
    assert np.isnan(truth).mean() > 0.3  # the wall ends within the view
    return cam, truth, left, right


RAW_SGBM = {"sgbm_subpixel_correction_px": (), "sgbm_edge_erosion_px": 0}


def _sgbm(rendered_pair, **settings):
    cam, truth, left, right = rendered_pair
    matcher = StereoMatcher(CFG.camera.model_copy(update=settings))
    estimate = matcher.depth(left, right, cam.K, cam.baseline_m)
    return estimate, disparity_noise(estimate, truth, cam.K, cam.baseline_m)


def test_sgbm_without_its_correction_shows_the_configured_noise_and_a_sub_pixel_bias(
    rendered_pair,
):
    _, stats = _sgbm(rendered_pair, **RAW_SGBM)
    # The configured sigma_d (0.2 px) is what raw SGBM shows on simulated frames, and its
    # sub-pixel interpolation is biased by about -0.07 px (about 1 mm of depth at 0.8 m).
    assert stats["sigma_d_px"] == pytest.approx(CFG.camera.disparity_noise_px, abs=0.06)
    assert -0.10 < stats["median_error_px"] < -0.04
    assert stats["matched_fraction"] > 0.6 and stats["gross_error_fraction"] < 0.01


def test_the_sub_pixel_correction_takes_out_the_bias_and_most_of_the_locking(rendered_pair):
    _, raw = _sgbm(rendered_pair, **RAW_SGBM)
    _, corrected = _sgbm(rendered_pair, sgbm_edge_erosion_px=0)
    assert abs(corrected["median_error_px"]) < 0.03
    assert corrected["sigma_d_px"] < 0.75 * raw["sigma_d_px"]  # 0.12 against 0.20 px
    assert corrected["matched_fraction"] == raw["matched_fraction"]  # it moves, never drops


def test_matches_at_the_wall_edge_are_dropped_not_dragged_beyond_it(rendered_pair):
    _, truth, _, _ = rendered_pair
    kept, _ = _sgbm(rendered_pair, sgbm_edge_erosion_px=0)
    eroded, stats = _sgbm(rendered_pair)
    beyond = ~np.isfinite(truth)  # no wall there: a match is the window dragging the wall on
    assert np.sum(np.isfinite(eroded) & beyond) < 0.4 * np.sum(np.isfinite(kept) & beyond)
    assert np.isfinite(eroded).mean() > np.isfinite(kept).mean() - 0.03  # little else is lost
    assert stats["gross_error_fraction"] < 1e-4


def test_the_sub_pixel_correction_is_looked_up_by_sixteenths_of_a_pixel():
    offsets = np.arange(16) / 100.0  # 0.00 .. 0.15
    d = np.array([3.0, 4.0, 2.9375, 10.5, np.nan, 7.0625])
    np.testing.assert_allclose(
        apply_subpixel_correction(d, offsets),
        [3.0, 4.0, 2.9375 + 0.15, 10.5 + 0.08, np.nan, 7.0625 + 0.01],
        rtol=0, atol=1e-6,
    )  # fmt: skip


def test_stereo_input_errors():
    m = StereoMatcher(CFG.camera)
    with pytest.raises(ValueError, match="left must be a 2-D uint8"):
        m.disparity(np.zeros((10, 10), np.float32), np.zeros((10, 10), np.uint8))
    with pytest.raises(ValueError, match="differ in shape"):
        m.disparity(np.zeros((10, 10), np.uint8), np.zeros((10, 12), np.uint8))


def test_the_nearest_wall_depth_is_where_the_lowest_ray_meets_the_wall():
    cam = CameraModel(CFG.camera)  # 0.5 m above the wall, pitched 35 deg, 60 deg vertical fov
    below = math.radians(35.0) + math.atan((cam.height - 1 - cam.K[1, 2]) / cam.K[1, 1])
    expected = 0.5 / math.sin(below) * math.cos(below - math.radians(35.0))
    assert cam.nearest_wall_depth_m() == pytest.approx(expected, rel=1e-3)
    up = CameraModel(CFG.camera.model_copy(update={"pitch_deg": 0.0, "vertical_fov_deg": 2.0}))
    assert up.nearest_wall_depth_m() > 10  # nearly level: it meets the wall far ahead
    # the SGBM range that reaches it: f b / z, up to the next 16 px
    needed = cam.K[0, 0] * cam.baseline_m / expected
    assert cam.disparities_needed_px() == 16 * math.ceil(needed / 16) <= 96  # the default's 96
    hires = CameraModel(CFG.camera.model_copy(update={"width_px": 1280, "height_px": 960}))
    assert hires.disparities_needed_px() == 16 * math.ceil(needed * 960 / 360 / 16)  # f x 8/3
