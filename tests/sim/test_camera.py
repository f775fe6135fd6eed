"""Rendered depth against a plane at a known distance (both renderers), and stereo texture."""

import math

import numpy as np
import pytest

from travmap.config import config_from_dict
from travmap.frames import pose2_to_transform
from travmap.sim.camera import CameraModel, Open3DRenderer, PyBulletRenderer
from travmap.sim.surfaces import LinearDefects, Wall
from travmap.sim.world import World


def flat_wall(size=(3.0, 4.0), res=0.002):
    ny, nx = round(size[1] / res), round(size[0] / res)
    return Wall(
        np.zeros((ny, nx)),
        res,
        (-size[0] / 2, -0.5),
        np.zeros((ny, nx), np.float32),
        np.zeros((ny, nx), np.float32),
        LinearDefects(),
    )


def plane_depth(K, T_map_cam, width, height):
    """Exact depth of the plane z = 0 per pixel: t = -o_z / d_z for d = R K^-1 (c, r, 1)."""
    cols, rows = np.meshgrid(np.arange(width), np.arange(height))
    d_cam = np.stack(
        [(cols - K[0, 2]) / K[0, 0], (rows - K[1, 2]) / K[1, 1], np.ones_like(cols, float)], -1
    )
    dz = d_cam @ T_map_cam[2, :3]
    with np.errstate(divide="ignore"):
        t = -T_map_cam[2, 3] / dz
    return np.where(dz < 0, t, np.nan)


@pytest.mark.parametrize("pitch_deg", [35.0, 60.0, 90.0])
def test_open3d_depth_of_a_plane_within_1_mm(pitch_deg):
    cfg = config_from_dict({"camera": {"pitch_deg": pitch_deg}})
    cam = CameraModel(cfg.camera)
    renderer = Open3DRenderer(flat_wall(), cam, 0.01)
    T = pose2_to_transform(0.0, 0.5, math.pi / 2) @ cam.T_body_cam
    depth = renderer.depth(T)
    expected = plane_depth(cam.K, T, cam.width, cam.height)
    valid = np.isfinite(expected) & (expected < cfg.camera.max_depth_m * 0.99) & (expected > 0)
    hit = np.isfinite(depth)
    assert hit[valid].mean() > 0.95
    err = np.abs(depth - expected)[valid & hit]
    assert err.max() < 1e-3
    if pitch_deg == 90.0:  # looking straight at the wall from 0.5 m
        assert depth[cam.height // 2, cam.width // 2] == pytest.approx(0.5, abs=1e-4)


def test_pybullet_depth_of_a_plane_within_1_mm():
    cfg = config_from_dict({"sim": {"wall": {"size_m": [3.0, 4.0], "origin_m": [-1.5, -0.5]}}})
    wall = flat_wall(res=0.01)
    with World(wall, cfg) as world:
        cam = CameraModel(cfg.camera)
        renderer = PyBulletRenderer(world.client, cam)
        world.p.resetBasePositionAndOrientation(
            world.robot, [10, 10, 10], [0, 0, 0, 1], physicsClientId=world.client
        )  # out of view
        T = pose2_to_transform(0.0, 0.8, math.pi / 2) @ cam.T_body_cam
        depth = renderer.depth(T)
        expected = plane_depth(renderer.intrinsics, T, cam.width, cam.height)
        valid = np.isfinite(expected) & (expected < 2.5) & np.isfinite(depth)
        assert valid.mean() > 0.4
        assert (
            np.abs(depth - expected)[valid].max() < 1e-3
        )  # needs the (c - W/2, r + 1 - H/2) sampling


def test_grey_images_are_textured_for_stereo():
    cfg = config_from_dict({})
    cam = CameraModel(cfg.camera)
    renderer = Open3DRenderer(flat_wall(), cam, 0.003, texture_seed=1)
    T = pose2_to_transform(0.0, 0.5, math.pi / 2) @ cam.T_body_cam
    depth, grey = renderer.depth_and_grey(T)
    seen = np.isfinite(depth)
    assert grey.dtype == np.uint8 and grey[seen].std() > 10
    assert (grey[~seen] == 0).all()
    right = renderer.grey(T @ cam.T_left_right)
    assert not np.array_equal(grey, right)  # the baseline shifts the view


def test_depth_noise_model():
    cam = CameraModel(config_from_dict({}).camera)
    z = np.array([0.5, 1.0, 2.0])
    sigma = cam.depth_sigma(z)
    np.testing.assert_allclose(sigma, z**2 * 0.2 / (cam.K[0, 0] * 0.12))
    assert sigma[2] / sigma[1] == pytest.approx(4.0)
