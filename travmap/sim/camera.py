"""The simulated stereo camera: depth and grey images of the wall, by open3d or pybullet.

Camera frame C is OpenCV's: x right, y down, z along the optical axis; pixel
(row r, col c) has its centre at image coordinates (u, v) = (c, r), so K maps
C to pixels as u = fx x/z + cx, v = fy y/z + cy. Depth is z in C (m), NaN where
no surface is hit; images are indexed [row, col].

Two renderers, chosen by measurement (tools/bench_sim.py):

- ``open3d`` (default): rays cast on the wall mesh with open3d's
  RaycastingScene; one ray per pixel centre through the configured K, so
  t_hit along the unnormalised direction K^-1 (u, v, 1) is the depth itself.
  Grey images shade a procedural albedo texture (texels of 4-8 mm, several
  pixels wide at working distance, so stereo matching has something to match)
  with a head light.
- ``pybullet``: TinyRenderer. Its depth buffer is linearised as
  z = far near / (far - (far - near) d), and it samples pixel (r, c) at
  x = (c - W/2)/f, y = (r + 1 - H/2)/f: its intrinsics have cx = W/2,
  cy = H/2 - 1, which :attr:`PyBulletRenderer.intrinsics` reports.
"""

from __future__ import annotations

import math

import numpy as np

from travmap.sensing.camera import CameraModel  # noqa: F401 - re-exported for the sim


def wall_texture(shape: tuple[int, int], resolution_m: float, seed: int) -> np.ndarray:
    """A procedural concrete albedo in [0.15, 0.95], shape [row = y, col = x] (unitless)."""
    from travmap.sim.fields import gaussian_random_field

    rng = np.random.default_rng([seed, 7])
    coarse = gaussian_random_field(shape, resolution_m, 1.0, 0.006, rng)
    fine = gaussian_random_field(shape, resolution_m, 1.0, 0.0025, rng)
    albedo = 0.55 + 0.16 * coarse + 0.08 * fine
    return np.clip(albedo, 0.15, 0.95).astype(np.float32)


def _bilinear(
    grid: np.ndarray, x0: float, y0: float, res: float, x: np.ndarray, y: np.ndarray
) -> np.ndarray:
    fx = np.clip((x - x0) / res - 0.5, 0, grid.shape[1] - 1.000001)
    fy = np.clip((y - y0) / res - 0.5, 0, grid.shape[0] - 1.000001)
    ix, iy = fx.astype(np.int64), fy.astype(np.int64)
    tx, ty = fx - ix, fy - iy
    return (1 - ty) * ((1 - tx) * grid[iy, ix] + tx * grid[iy, ix + 1]) + ty * (
        (1 - tx) * grid[iy + 1, ix] + tx * grid[iy + 1, ix + 1]
    )


class Open3DRenderer:
    """Depth and grey images of a wall by ray casting its triangle mesh (open3d RaycastingScene)."""

    def __init__(
        self, wall, camera: CameraModel, resolution_m: float = 0.002, texture_seed: int = 0
    ):
        import open3d as o3d

        from travmap.sim.fields import downsample_mean

        self._o3d = o3d
        self.camera = camera
        self.intrinsics = camera.K
        factor = max(int(round(resolution_m / wall.resolution_m)), 1)
        heights = downsample_mean(wall.heights_m, factor)
        res = wall.resolution_m * factor
        ny, nx = heights.shape
        x = wall.origin_m[0] + (np.arange(nx) + 0.5) * res
        y = wall.origin_m[1] + (np.arange(ny) + 0.5) * res
        xx, yy = np.meshgrid(x, y)
        vertices = np.stack([xx, yy, heights], axis=-1).reshape(-1, 3).astype(np.float32)
        idx = np.arange(ny * nx, dtype=np.uint32).reshape(ny, nx)
        a, b, c, d = (
            idx[:-1, :-1].ravel(),
            idx[:-1, 1:].ravel(),
            idx[1:, :-1].ravel(),
            idx[1:, 1:].ravel(),
        )
        triangles = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor(vertices), o3d.core.Tensor(triangles))
        self.texture = wall_texture((ny, nx), res, texture_seed)
        self._tex_origin = (wall.origin_m[0], wall.origin_m[1], res)
        self._rays_cam = camera.pixel_rays().astype(np.float64)
        self.n_triangles = int(triangles.shape[0])
        self._max_depth_m = camera.config.max_depth_m * 1.01

    def for_camera(self, camera: CameraModel) -> Open3DRenderer:
        """A renderer of another camera on this one's wall mesh and texture (no copy of them)."""
        import copy

        other = copy.copy(self)
        other.camera = camera
        other.intrinsics = camera.K
        other._rays_cam = camera.pixel_rays().astype(np.float64)
        other._max_depth_m = camera.config.max_depth_m * 1.01
        return other

    def _cast(self, T_map_cam: np.ndarray, with_normals: bool = True):
        """Cast the pixel rays that point toward the wall (d_z < 0); the others cannot hit.
        Returns (t_hit (H, W), directions (H, W, 3), normals (H, W, 3) or None).

        (Culling further, to the wall's slab and extent, was measured to cost more than
        it saves: embree's misses are cheap, its hits cost about 0.3 us each.)
        """
        R, t = T_map_cam[:3, :3], T_map_cam[:3, 3]
        directions = self._rays_cam @ R.T
        flat = directions.reshape(-1, 3)
        shape = directions.shape[:2]
        candidate = flat[:, 2] < 0
        n_candidates = int(np.count_nonzero(candidate))
        every = n_candidates == flat.shape[0]  # a camera looking at the wall: no mask to apply
        t_hit = None if every else np.full(flat.shape[0], np.inf, dtype=np.float32)
        normals = np.zeros((flat.shape[0], 3), dtype=np.float32) if with_normals else None
        if n_candidates:
            rays = np.empty((n_candidates, 6), dtype=np.float32)
            rays[:, :3] = t
            rays[:, 3:] = flat if every else flat[candidate]
            ans = self.scene.cast_rays(self._o3d.core.Tensor(rays))
            hit = ans["t_hit"].numpy()
            if every:
                t_hit = np.array(hit, dtype=np.float32)
            else:
                t_hit[candidate] = hit
            if with_normals:
                normals[candidate] = ans["primitive_normals"].numpy()
        t_hit[t_hit > self._max_depth_m] = np.inf
        return (
            t_hit.reshape(shape),
            directions,
            None if normals is None else normals.reshape(*shape, 3),
        )

    def depth(self, T_map_cam: np.ndarray) -> np.ndarray:
        """Depth (H, W) float32 (m) seen from camera pose T_map_cam; NaN where nothing is hit
        (or beyond the sensor's maximum depth)."""
        t_hit, _, _ = self._cast(T_map_cam, with_normals=False)
        t_hit[np.isinf(t_hit)] = np.nan
        return t_hit

    def depth_and_grey(self, T_map_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Depth (m) and a grey image (uint8), both (H, W)."""
        t_hit, directions, normals = self._cast(T_map_cam)
        hit = np.isfinite(t_hit)
        depth = np.where(hit, t_hit, np.nan).astype(np.float32)
        points = T_map_cam[:3, 3] + directions * np.where(hit, t_hit, 0.0)[..., None]
        x0, y0, res = self._tex_origin
        albedo = _bilinear(self.texture, x0, y0, res, points[..., 0], points[..., 1])
        unit = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
        shade = 0.35 + 0.65 * np.abs(np.sum(unit * normals, axis=-1))
        grey = np.where(hit, albedo * shade * 255.0, 0.0)
        return depth, np.clip(grey, 0, 255).astype(np.uint8)

    def grey(self, T_map_cam: np.ndarray) -> np.ndarray:
        return self.depth_and_grey(T_map_cam)[1]


class PyBulletRenderer:
    """Depth and grey images by pybullet's TinyRenderer, in an existing pybullet client."""

    def __init__(
        self, client_id: int, camera: CameraModel, near_m: float = 0.05, far_m: float = 5.0
    ):
        import pybullet

        self._p = pybullet
        self.client = client_id
        self.camera = camera
        self.near, self.far = near_m, far_m
        f = (camera.height / 2.0) / math.tan(math.radians(camera.config.vertical_fov_deg) / 2)
        self.intrinsics = np.array(
            [[f, 0.0, camera.width / 2.0], [0.0, f, camera.height / 2.0 - 1.0], [0, 0, 1]]
        )
        self.projection = pybullet.computeProjectionMatrixFOV(
            camera.config.vertical_fov_deg, camera.width / camera.height, near_m, far_m
        )

    def _image(self, T_map_cam: np.ndarray):
        eye = T_map_cam[:3, 3]
        target = eye + T_map_cam[:3, 2]
        up = -T_map_cam[:3, 1]  # C y points down
        view = self._p.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist())
        _, _, rgb, depth_buffer, _ = self._p.getCameraImage(
            self.camera.width,
            self.camera.height,
            view,
            self.projection,
            renderer=self._p.ER_TINY_RENDERER,
            physicsClientId=self.client,
        )
        return np.asarray(rgb, dtype=np.uint8).reshape(
            self.camera.height, self.camera.width, 4
        ), np.asarray(depth_buffer, dtype=np.float64).reshape(self.camera.height, self.camera.width)

    def linearize(self, depth_buffer: np.ndarray) -> np.ndarray:
        """OpenGL depth buffer d in [0, 1] to metric depth z = far near / (far - (far - near) d)."""
        z = self.far * self.near / (self.far - (self.far - self.near) * depth_buffer)
        return np.where(depth_buffer >= 1.0, np.nan, z).astype(np.float32)

    def depth(self, T_map_cam: np.ndarray) -> np.ndarray:
        return self.linearize(self._image(T_map_cam)[1])

    def depth_and_grey(self, T_map_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rgb, buffer = self._image(T_map_cam)
        grey = (0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]).astype(np.uint8)
        return self.linearize(buffer), grey
