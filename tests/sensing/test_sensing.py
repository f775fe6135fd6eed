"""Sensing: projection and its variance, SGBM depth and the disparity noise it shows."""

import math

import numpy as np
import pytest

from travmap.config import config_from_dict
from travmap.frames import pose2_to_transform
from travmap.sensing.camera import CameraModel, depth_to_points, project_depth
from travmap.sensing.stereo import StereoMatcher, disparity_noise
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


def test_sgbm_on_a_rendered_pair_shows_the_configured_disparity_noise():
    cam = CameraModel(CFG.camera)
    wall = generate_wall(WallSpec("realistic", "C1", 3, (2.0, 2.5), (-1.0, -0.5), 0.002))
    renderer = Open3DRenderer(wall, cam, 0.002)
    T = pose2_to_transform(0.0, 0.5, math.pi / 2) @ cam.T_body_cam
    truth, left = renderer.depth_and_grey(T)
    right = renderer.grey(T @ cam.T_left_right)
    estimate = StereoMatcher(CFG.camera).depth(left, right, cam.K, cam.baseline_m)
    stats = disparity_noise(estimate, truth, cam.K, cam.baseline_m)
    # The configured sigma_d (0.2 px) is what SGBM shows on simulated frames.
    assert stats["sigma_d_px"] == pytest.approx(CFG.camera.disparity_noise_px, abs=0.06)
    assert stats["matched_fraction"] > 0.6 and stats["gross_error_fraction"] < 0.01


def test_stereo_input_errors():
    m = StereoMatcher(CFG.camera)
    with pytest.raises(ValueError, match="left must be a 2-D uint8"):
        m.disparity(np.zeros((10, 10), np.float32), np.zeros((10, 10), np.uint8))
    with pytest.raises(ValueError, match="differ in shape"):
        m.disparity(np.zeros((10, 10), np.uint8), np.zeros((10, 12), np.uint8))
