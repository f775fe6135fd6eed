"""The stereo camera model: intrinsics, mount, depth to points, and the per-pixel noise model.

Camera frame C is OpenCV's: x right, y down, z along the optical axis. Pixel
(row r, col c) has its centre at image coordinates (u, v) = (c, r). Depth is
z in C (m); NaN marks invalid pixels. Images and depth maps are [row, col].

Noise (specs/mapping.md section 1): along the optical axis
sigma_z = z^2 sigma_d / (f b); laterally sigma_lat = z sigma_px / f.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from travmap.frames import camera_mount_transform, make_transform


class CameraModel:
    """Intrinsics, mount and stereo baseline of a :class:`travmap.config.CameraConfig`."""

    def __init__(self, config):
        self.config = config
        self.width = config.width_px
        self.height = config.height_px
        self.K = config.intrinsics
        self.baseline_m = config.baseline_m
        self.name = config.name
        self.T_body_cam = camera_mount_transform(
            config.mount_position_m, math.radians(config.pitch_deg), math.radians(config.yaw_deg)
        )
        # The right camera sits baseline_m along the left camera's +x.
        self.T_left_right = make_transform(np.eye(3), (config.baseline_m, 0.0, 0.0))

    def depth_sigma(self, depth_m: np.ndarray) -> np.ndarray:
        """Stereo depth noise sigma_z = z^2 sigma_d / (f b) (m), per pixel."""
        return depth_m**2 * self.config.disparity_noise_px / (self.K[0, 0] * self.baseline_m)

    def pixel_rays(self, K: np.ndarray | None = None) -> np.ndarray:
        """Unnormalised ray directions K^-1 (c, r, 1) per pixel, shape (H, W, 3), in C (z = 1)."""
        K = self.K if K is None else K
        cols, rows = np.meshgrid(
            np.arange(self.width, dtype=float), np.arange(self.height, dtype=float)
        )
        return np.stack(
            [(cols - K[0, 2]) / K[0, 0], (rows - K[1, 2]) / K[1, 1], np.ones_like(cols)], axis=-1
        )

    def nearest_wall_depth_m(self) -> float:
        """The smallest depth (m, along the optical axis) at which a pixel's ray meets a flat wall
        under the robot (the plane z = 0 of the body frame B); inf when no ray meets it."""
        rays = self.pixel_rays().reshape(-1, 3)[:: max(1, self.width // 64)]
        R, p = self.T_body_cam[:3, :3], self.T_body_cam[:3, 3]
        down = rays @ R[2]  # each ray's z in B per unit of depth
        with np.errstate(divide="ignore"):
            depth = np.where(down < 0, -p[2] / down, np.inf)
        return float(depth.min())

    def wall_footprint_m(self, pixel_step: int = 4) -> np.ndarray:
        """(N, 2) where the rays of every ``pixel_step``-th pixel meet a flat wall under the robot
        (the plane z = 0 of the body frame B), within the camera's depth range: (x, y) in B (m).
        The band of the wall the camera sees when the robot stands on a flat wall."""
        rays = self.pixel_rays().reshape(-1, 3)[::pixel_step]
        R, p = self.T_body_cam[:3, :3], self.T_body_cam[:3, 3]
        down = rays @ R[2]
        hits = down < 0
        depth = -p[2] / down[hits]
        near_enough = (depth >= self.config.min_depth_m) & (depth <= self.config.max_depth_m)
        points = p + (rays[hits][near_enough] * depth[near_enough, None]) @ R.T
        return points[:, :2]

    def disparities_needed_px(self) -> int:
        """The SGBM disparity range (px, a multiple of 16) that reaches the nearest wall this
        camera sees (:meth:`nearest_wall_depth_m`); 16 when it sees none."""
        nearest = self.nearest_wall_depth_m()
        needed = self.K[0, 0] * self.baseline_m / nearest if math.isfinite(nearest) else 0.0
        return int(16 * max(math.ceil(needed / 16), 1))

    def lateral_sigma(self, depth_m: np.ndarray) -> np.ndarray:
        """Lateral point noise sigma_lat = z sigma_px / f (m), per pixel."""
        return depth_m * self.config.pixel_noise_px / self.K[0, 0]


def depth_to_points(
    depth_m: np.ndarray, K: np.ndarray, stride: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Points in C from a depth image: (N, 3) points and their (N,) depths, valid pixels only.

    stride: use every stride-th pixel in both directions (1 = all).
    """
    depth = np.asarray(depth_m, dtype=np.float64)[::stride, ::stride]
    rows, cols = np.nonzero(np.isfinite(depth) & (depth > 0))
    z = depth[rows, cols]
    u = cols * stride
    v = rows * stride
    x = (u - K[0, 2]) / K[0, 0] * z
    y = (v - K[1, 2]) / K[1, 1] * z
    return np.stack([x, y, z], axis=1), z


def project_depth(
    depth_m: np.ndarray,
    camera: CameraModel,
    T_map_cam: np.ndarray,
    stride: int = 1,
    K: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Depth image -> map-frame points (N, 3) and each point's sensor height variance (N,) (m^2).

    The camera-frame covariance diag(s_lat^2, s_lat^2, s_z^2) is rotated into M:
    the height variance is e_z^T R_MC Sigma_C R_MC^T e_z = sum_i R_MC[2, i]^2 Sigma_C[i, i].
    """
    K = camera.K if K is None else K
    depth = np.ascontiguousarray(depth_m, dtype=np.float32)
    if depth.ndim != 2:
        raise ValueError(f"depth_m must be a 2-D image [row, col], got {depth.ndim} dimensions")
    f = float(K[0, 0])
    k_z = camera.config.disparity_noise_px / (f * camera.baseline_m)  # sigma_z = k_z z^2
    k_l = camera.config.pixel_noise_px / f  # sigma_lat = k_l z
    return _project(
        depth,
        np.ascontiguousarray(K, dtype=np.float64),
        np.ascontiguousarray(T_map_cam, dtype=np.float64),
        int(stride),
        k_z,
        k_l,
    )


@numba.njit(cache=True, nogil=True)
def _project(
    depth, K, T, stride, k_z, k_l
):  # pragma: no cover - compiled; tested through project_depth
    h, w = depth.shape
    n = 0
    for r in range(0, h, stride):
        for c in range(0, w, stride):
            z = depth[r, c]
            if np.isfinite(z) and z > 0:
                n += 1
    points = np.empty((n, 3))
    variance = np.empty(n)
    lat_w = T[2, 0] ** 2 + T[2, 1] ** 2
    ax_w = T[2, 2] ** 2
    k = 0
    for r in range(0, h, stride):
        for c in range(0, w, stride):
            z = depth[r, c]
            if not (np.isfinite(z) and z > 0):
                continue
            z = float(z)
            x = (c - K[0, 2]) / K[0, 0] * z
            y = (r - K[1, 2]) / K[1, 1] * z
            for i in range(3):
                points[k, i] = T[i, 0] * x + T[i, 1] * y + T[i, 2] * z + T[i, 3]
            s_z = k_z * z * z
            s_l = k_l * z
            variance[k] = lat_w * s_l * s_l + ax_w * s_z * s_z
            k += 1
    return points, variance
