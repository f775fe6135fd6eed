"""SE(3) helpers, the wall frame and the georeference."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import Transformer

from travmap.config import GeoreferenceConfig
from travmap.frames import (
    Georeference,
    camera_mount_transform,
    check_rigid,
    inclination_of,
    invert,
    so3_exp,
    so3_log,
    transform_points,
    wall_transform,
)

angles = st.floats(-math.pi, math.pi, allow_nan=False)


@given(st.tuples(angles, angles, angles))
def test_so3_log_inverts_exp(v):
    omega = np.array(v)
    if np.linalg.norm(omega) >= math.pi:
        omega *= (math.pi - 1e-9) / np.linalg.norm(omega)
    R = so3_exp(omega)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(so3_exp(so3_log(R)), R, atol=1e-9)


def test_so3_log_near_pi():
    R = so3_exp([0.0, math.pi, 0.0])
    np.testing.assert_allclose(so3_exp(so3_log(R)), R, atol=1e-9)


@settings(max_examples=50)
@given(st.floats(0, 360), st.floats(0, 180))
def test_wall_transform_is_rigid_and_z_is_the_normal(az, incl):
    T = wall_transform((1.0, 2.0, 3.0), math.radians(az), math.radians(incl))
    check_rigid(T)
    assert math.degrees(inclination_of(T)) == pytest.approx(incl, abs=1e-9)


def test_vertical_south_wall_axes():
    T = wall_transform((0, 0, 0), math.radians(180.0), math.radians(90.0))
    np.testing.assert_allclose(T[:3, 0], [1, 0, 0], atol=1e-12)  # x along the wall: east
    np.testing.assert_allclose(T[:3, 1], [0, 0, 1], atol=1e-12)  # y up the wall
    np.testing.assert_allclose(T[:3, 2], [0, -1, 0], atol=1e-12)  # z: the normal, south


def test_gravity_and_inclination_of_walls():
    vertical = Georeference.from_config(GeoreferenceConfig())
    np.testing.assert_allclose(vertical.gravity_direction_map, [0, -1, 0], atol=1e-12)
    assert vertical.inclination_rad == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(vertical.downhill_direction_map, [0, -1], atol=1e-12)
    ceiling = Georeference.from_config(GeoreferenceConfig(wall_inclination_deg=180.0))
    np.testing.assert_allclose(ceiling.gravity_direction_map, [0, 0, 1], atol=1e-12)  # pulls off
    np.testing.assert_allclose(ceiling.downhill_direction_map, [0, 0])


def test_map_to_global_round_trip_within_1e_9_m():
    geo = Georeference.from_config(GeoreferenceConfig())
    rng = np.random.default_rng(0)
    pts = rng.uniform(-50, 50, size=(1000, 3))
    back = geo.global_to_map(geo.map_to_global(pts))
    assert np.max(np.abs(back - pts)) < 1e-9


def test_map_to_wgs84_round_trip():
    geo = Georeference.from_config(GeoreferenceConfig())
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0], [-3.0, 0.5, 0.01]])
    llh = geo.map_to_wgs84(pts)
    # The default origin (UTM 32N 410000 E, 5478000 N) is near Kaiserslautern.
    assert llh[0, 0] == pytest.approx(7.76, abs=0.02) and llh[0, 1] == pytest.approx(
        49.44, abs=0.02
    )
    assert llh[1, 2] == pytest.approx(242.0)  # 2 m up the vertical wall
    back = Transformer.from_crs("EPSG:4979", "EPSG:32632", always_xy=True).transform(
        llh[:, 0], llh[:, 1], llh[:, 2]
    )
    np.testing.assert_allclose(geo.global_to_map(np.stack(back, axis=1)), pts, atol=1e-6)


def test_camera_mount_meets_wall_071_ahead():
    T_bc = camera_mount_transform((0.0, 0.0, 0.5), math.radians(35.0))
    origin, axis = T_bc[:3, 3], T_bc[:3, 2]
    t = -origin[2] / axis[2]
    hit = origin + t * axis
    assert hit[0] == pytest.approx(0.714, abs=1e-3) and hit[1] == pytest.approx(0.0)
    # C x is to the robot's right (B -y), C y points down toward the wall side.
    np.testing.assert_allclose(T_bc[:3, 0], [0, -1, 0], atol=1e-12)
    assert T_bc[2, 1] < 0


def test_invert_and_transform_points():
    T = wall_transform((5.0, -2.0, 1.0), 0.3, 1.1)
    p = np.array([[0.1, 0.2, 0.3]])
    np.testing.assert_allclose(transform_points(invert(T), transform_points(T, p)), p, atol=1e-12)
    np.testing.assert_allclose(invert(T) @ T, np.eye(4), atol=1e-12)


def test_check_rigid_names_the_argument():
    with pytest.raises(ValueError, match="T_x must be 4x4"):
        check_rigid(np.eye(3), "T_x")
    with pytest.raises(ValueError, match="points must have shape"):
        Georeference.from_config(GeoreferenceConfig()).map_to_global(np.zeros((4, 2)))


@given(st.floats(-20, 20), st.floats(-20, 20))
def test_angle_difference_is_wrapped_and_equal_modulo_a_turn(a, b):
    from travmap.frames import angle_difference_rad

    d = angle_difference_rad(a, b)
    assert -math.pi <= d <= math.pi
    turns = (a - b - d) / (2 * math.pi)
    assert abs(turns - round(turns)) < 1e-9


@pytest.mark.parametrize("yaw_deg", [90.0, 180.0, -45.0])
def test_a_yawed_camera_mount_meets_the_wall_as_far_away_in_the_turned_direction(yaw_deg):
    T_bc = camera_mount_transform((0.1, 0.0, 0.5), math.radians(35.0), math.radians(yaw_deg))
    origin, axis = T_bc[:3, 3], T_bc[:3, 2]
    hit = origin + (-origin[2] / axis[2]) * axis
    yaw = math.radians(yaw_deg)
    np.testing.assert_allclose(
        hit[:2] - origin[:2], 0.714 * np.array([math.cos(yaw), math.sin(yaw)]), atol=1e-3
    )
    # still a right-handed rotation, C x still horizontal (in the B x-y plane)
    assert np.linalg.det(T_bc[:3, :3]) == pytest.approx(1.0) and T_bc[2, 0] == pytest.approx(0.0)
