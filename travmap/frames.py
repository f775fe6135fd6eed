"""SE(3) helpers, the wall frame, and the georeference.

Transforms are 4x4 homogeneous matrices ``T_a_b`` that map points from frame b
to frame a: ``p_a = T_a_b @ p_b``. Point arrays are (N, 3), one point per row.
Tangent vectors are ordered (omega, rho): rotation first, then translation,
as in gtsam, with right perturbations ``T @ Exp(xi)``.

Frames (DESIGN.md section 3): the map frame M is wall-aligned (x along the
wall, y up the wall, z the wall normal toward the robot); the global frame is
a named CRS whose axes are (east, north, up).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

_SMALL_ANGLE = 1e-9


def check_rigid(T: np.ndarray, name: str = "T", tol: float = 1e-6) -> np.ndarray:
    """Raise ValueError naming ``name`` unless T is a 4x4 rigid transform."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be 4x4, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} contains NaN or inf")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=tol):
        raise ValueError(f"{name}: the last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=tol) or np.linalg.det(R) < 0:
        raise ValueError(
            f"{name}: the rotation block is not a proper rotation (R^T R != I or det < 0)"
        )
    return T


def make_transform(R: np.ndarray, t: Sequence[float]) -> np.ndarray:
    """The 4x4 transform with rotation R (3x3) and translation t (3,)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform, exact (no general matrix inverse)."""
    R, t = T[:3, :3], T[:3, 3]
    return make_transform(R.T, -R.T @ t)


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply T (4x4) to points (N, 3); returns (N, 3)."""
    points = np.asarray(points, dtype=float)
    return points @ T[:3, :3].T + T[:3, 3]


def skew(v: Sequence[float]) -> np.ndarray:
    """The 3x3 cross-product matrix [v]x with [v]x w = v x w."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def so3_exp(omega: Sequence[float]) -> np.ndarray:
    """Rotation matrix of the rotation vector omega (rad), Rodrigues' formula."""
    omega = np.asarray(omega, dtype=float)
    theta = float(np.linalg.norm(omega))
    K = skew(omega)
    if theta < _SMALL_ANGLE:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + math.sin(theta) / theta * K + (1 - math.cos(theta)) / theta**2 * K @ K


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (rad) of a rotation matrix; the inverse of :func:`so3_exp`.

    The angle comes from atan2(sin, cos), well conditioned everywhere; near pi
    the axis comes from the symmetric part, a a^T = (sym(R) - cos I) / (1 - cos).
    """
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    sin_theta = 0.5 * float(np.linalg.norm(w))
    cos_theta = 0.5 * (float(np.trace(R)) - 1.0)
    theta = math.atan2(sin_theta, cos_theta)
    if theta < 1e-6:
        return 0.5 * w
    if theta < 0.5 * math.pi:
        return theta / (2.0 * sin_theta) * w
    aat = (0.5 * (R + R.T) - cos_theta * np.eye(3)) / (1.0 - cos_theta)
    k = int(np.argmax(np.diag(aat)))
    axis = aat[:, k] / math.sqrt(max(aat[k, k], 1e-300))
    if np.dot(axis, w) < 0:
        axis = -axis
    return theta * axis / np.linalg.norm(axis)


def angle_difference_rad(a_rad: float, b_rad: float) -> float:
    """a - b wrapped to [-pi, pi] (rad)."""
    return math.atan2(math.sin(a_rad - b_rad), math.cos(a_rad - b_rad))


def rot_z(angle_rad: float) -> np.ndarray:
    """Rotation about z by angle_rad."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle_rad: float) -> np.ndarray:
    """Rotation about y by angle_rad."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def pose2_to_transform(x_m: float, y_m: float, yaw_rad: float, z_m: float = 0.0) -> np.ndarray:
    """T_map_body of a robot on the wall plane at (x, y) with heading yaw about M z."""
    return make_transform(rot_z(yaw_rad), (x_m, y_m, z_m))


def transform_to_pose2(T: np.ndarray) -> np.ndarray:
    """(x_m, y_m, yaw_rad) of a 4x4 body pose in its parent frame (the inverse of
    :func:`pose2_to_transform` for a pose in the plane)."""
    return np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])


def camera_mount_transform(
    position_m: Sequence[float], pitch_rad: float, yaw_rad: float = 0.0
) -> np.ndarray:
    """T_body_cam of a camera at ``position_m`` in B looking along B +x turned by ``yaw_rad``
    about B z (toward B +y), pitched down.

    Camera frame C is OpenCV's (x right, y down, z optical axis). With zero yaw and
    pitch the optical axis is B +x, C x is B -y and C y is B -z; the pitch then
    turns the axis down toward the wall (toward B -z) by ``pitch_rad``, the yaw
    turns the whole camera about B z.
    """
    level = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    # Pitching down = rotating about B +y by +pitch (x toward -z).
    return make_transform(rot_z(yaw_rad) @ rot_y(pitch_rad) @ level, position_m)


def wall_transform(
    origin_m: Sequence[float], normal_azimuth_rad: float, inclination_rad: float
) -> np.ndarray:
    """T_geo_map of a planar wall in an (east, north, up) frame.

    M z is the wall normal n (facing ``normal_azimuth_rad`` clockwise from
    north, tilted ``inclination_rad`` from the upward vertical), M y the
    up-slope direction in the wall plane (for a floor or ceiling, where there
    is none, the limit of it: away from, or toward, the azimuth), M x = y x z.
    """
    sb, cb = math.sin(inclination_rad), math.cos(inclination_rad)
    sa, ca = math.sin(normal_azimuth_rad), math.cos(normal_azimuth_rad)
    z_axis = np.array([sb * sa, sb * ca, cb])
    y_axis = np.array([-cb * sa, -cb * ca, sb])
    x_axis = np.cross(y_axis, z_axis)
    return make_transform(np.stack([x_axis, y_axis, z_axis], axis=1), origin_m)


def inclination_of(T_geo_map: np.ndarray) -> float:
    """Angle between the map z axis (wall normal) and the global up axis (rad)."""
    z_axis = T_geo_map[:3, 2]
    return math.atan2(float(np.hypot(z_axis[0], z_axis[1])), float(z_axis[2]))


class Georeference:
    """The map frame's pose in a named CRS, and conversions of map points to it.

    ``T_geo_map`` maps M points to (easting, northing, height) in ``crs``.
    Heights are passed through pyproj unchanged for a 2-D CRS, i.e. taken as
    heights above the ellipsoid when converting to WGS84.
    """

    def __init__(self, crs: str, T_geo_map: np.ndarray):
        from pyproj import CRS

        self.crs = CRS.from_user_input(crs)
        self.crs_name = crs
        self.T_geo_map = check_rigid(np.array(T_geo_map, dtype=float), "T_geo_map")
        self.T_map_geo = invert(self.T_geo_map)
        self._to_wgs84 = None

    @classmethod
    def from_config(cls, config) -> Georeference:
        """Build from a :class:`travmap.config.GeoreferenceConfig`."""
        return cls(config.crs, config.transform)

    def map_to_global(self, points_m: np.ndarray) -> np.ndarray:
        """Map-frame points (N, 3) to CRS coordinates (N, 3) (m)."""
        return transform_points(self.T_geo_map, _as_points(points_m))

    def global_to_map(self, points_geo: np.ndarray) -> np.ndarray:
        """CRS coordinates (N, 3) to map-frame points (N, 3) (m)."""
        return transform_points(self.T_map_geo, _as_points(points_geo))

    def map_to_wgs84(self, points_m: np.ndarray) -> np.ndarray:
        """Map-frame points (N, 3) to WGS84 (lon_deg, lat_deg, height_m), shape (N, 3)."""
        from pyproj import Transformer

        if self._to_wgs84 is None:
            self._to_wgs84 = Transformer.from_crs(self.crs, "EPSG:4979", always_xy=True)
        g = self.map_to_global(points_m)
        lon, lat, h = self._to_wgs84.transform(g[:, 0], g[:, 1], g[:, 2])
        return np.stack([lon, lat, h], axis=1)

    @property
    def gravity_direction_map(self) -> np.ndarray:
        """Unit vector of gravity (down) in the map frame."""
        return -self.T_map_geo[:3, :3] @ np.array([0.0, 0.0, 1.0])

    @property
    def inclination_rad(self) -> float:
        """Angle between the wall normal (M z) and the upward vertical (rad)."""
        return inclination_of(self.T_geo_map)

    @property
    def downhill_direction_map(self) -> np.ndarray:
        """Unit (x, y) of the in-plane downhill direction in M; zero for a floor or ceiling."""
        g = self.gravity_direction_map[:2]
        n = float(np.linalg.norm(g))
        return g / n if n > 1e-12 else np.zeros(2)


def cells_of(xy_m: np.ndarray, origin_m: Sequence[float], resolution_m: float) -> np.ndarray:
    """[row, col] (N, 2) int64 of the grid cells holding map points (N, 2) as (x, y) (m), for a grid
    whose cell (row, col) = (iy, ix) spans origin + ([ix, ix + 1), [iy, iy + 1)) * resolution_m.
    Cells may lie outside the grid; points must be finite."""
    xy_m = np.asarray(xy_m, dtype=float)
    return np.stack(
        [
            np.floor((xy_m[:, 1] - origin_m[1]) / resolution_m),
            np.floor((xy_m[:, 0] - origin_m[0]) / resolution_m),
        ],
        axis=1,
    ).astype(np.int64)


def _as_points(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    if points.ndim == 1 and points.shape[0] == 3:
        points = points[None, :]
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {points.shape}")
    return points
