"""The drive over the wall's relief (travmap/adhesion/physics/drive.py): the edge each wheel
meets and the traction it leaves (the margin on a whole wall and the simulated robot that
stalls where it says: tests/sim/test_truth.py, tests/sim/test_world.py)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.adhesion.physics.drive import drive_traction_n, wheel_contact_angles
from travmap.adhesion.physics.validation import wheel_contact_angles_reference
from travmap.config import RobotGeometry

GEOMETRY = RobotGeometry()
WHEELS = GEOMETRY.wheel_positions_m
R = GEOMETRY.wheel_radius_m
RES = 0.001


def ledge_wall(height_m: float, at_x_m: float = 0.5, n: int = 1000) -> np.ndarray:
    """Heights (n, n) at 1 mm, a straight ledge up by ``height_m`` where x >= ``at_x_m``."""
    x = (np.arange(n) + 0.5) * RES
    return np.where(x[None, :] >= at_x_m, height_m, 0.0) + np.zeros((n, 1))


@pytest.mark.parametrize("height_m", [0.005, 0.017, 0.03])
def test_a_wheel_driving_at_a_ledge_meets_it_at_the_closed_form_angle(height_m):
    """A sphere of radius r touches a ledge of height h with its centre path rising at
    acos((r - h) / r); the other wheels, on the flat, meet nothing."""
    front = int(np.argmax(WHEELS[:, 0]))  # the wheel farthest forward (body +x)
    x_robot = 0.5 - WHEELS[front, 0] - 0.03  # that wheel 3 cm before the ledge, driving at it
    angles = wheel_contact_angles(
        ledge_wall(height_m), (0.0, 0.0), RES, np.array([[x_robot, 0.5, 0.0]]), WHEELS, R,
        lookahead_m=0.02,
    )[0]  # fmt: skip
    assert math.degrees(angles[front]) == pytest.approx(
        math.degrees(math.acos((R - height_m) / R)), abs=2.0
    )
    assert np.all(np.delete(angles, front) < 1e-9)


def test_driving_down_a_ledge_meets_no_edge():
    front = int(np.argmax(WHEELS[:, 0]))
    x_robot = 0.5 - WHEELS[front, 0] - 0.01
    down = wheel_contact_angles(
        -ledge_wall(0.02), (0.0, 0.0), RES, np.array([[x_robot, 0.5, 0.0]]), WHEELS, R
    )
    assert np.all(down < 0.01)  # within 0.6 deg: the tilt of a chassis whose front wheel dips


@settings(max_examples=30, deadline=None)
@given(
    slope_x=st.floats(-0.5, 0.5),
    slope_y=st.floats(-0.5, 0.5),
    yaw=st.floats(-math.pi, math.pi),
)
def test_on_any_plane_no_wheel_meets_an_edge(slope_x, slope_y, yaw):
    """The whole robot on a slope stands on it: the chassis' own slope is taken out (to the
    touch's sampling, far below any edge a wheel stalls at: 0.2 rad and up)."""
    x = (np.arange(600) + 0.5) * 0.002
    plane = slope_x * x[None, :] + slope_y * x[:, None]
    angles = wheel_contact_angles(plane, (0.0, 0.0), 0.002, np.array([[0.6, 0.6, yaw]]), WHEELS, R)
    assert np.all(angles < 1e-3)


def test_the_compiled_angles_match_the_plain_reference():
    rng = np.random.default_rng(3)
    heights = rng.normal(0.0, 0.002, (300, 300))
    heights[:, 150:] += 0.012  # and a ledge
    poses = np.column_stack([rng.uniform(0.3, 0.6, 25), rng.uniform(0.3, 0.6, 25),
                             rng.uniform(-math.pi, math.pi, 25)])  # fmt: skip
    fast = wheel_contact_angles(heights, (0.0, 0.0), 0.003, poses, WHEELS, R, 0.02)
    slow = wheel_contact_angles_reference(heights, (0.0, 0.0), 0.003, poses, WHEELS, R, 0.02)
    np.testing.assert_allclose(fast, slow, rtol=0.0, atol=1e-12)
    assert fast.max() > 0.3  # the test sees edges, not only zeros


def test_a_wheel_at_its_friction_angle_neither_drives_nor_holds_back():
    mu = 0.6
    loads = np.array([[300.0, 400.0, 500.0]])
    flat = drive_traction_n(loads, np.zeros((1, 3)), mu)
    assert flat[0] == pytest.approx(mu * 1200.0)
    at_friction_angle = drive_traction_n(loads, np.array([[math.atan(mu), 0.0, 0.0]]), mu)
    assert at_friction_angle[0] == pytest.approx(mu * 900.0)
    lifted = drive_traction_n(np.array([[-50.0, 400.0, 500.0]]), np.zeros((1, 3)), mu)
    assert lifted[0] == pytest.approx(mu * 900.0)  # a lifted wheel neither drives nor is pushed
