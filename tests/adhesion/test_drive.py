"""The drive over the wall's relief (travmap/adhesion/physics/drive.py): the edge each wheel
meets, the drive margin it leaves, and the simulated robot that stalls where the margin says."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.adhesion.physics import evaluate
from travmap.adhesion.physics.drive import drive_traction_n, wheel_contact_angles
from travmap.adhesion.physics.validation import wheel_contact_angles_reference
from travmap.config import AdhesionParams, RobotGeometry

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


def _flat_wall():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))
    from sim_walls import smooth_wall

    return smooth_wall()


def test_on_a_flat_wall_the_drive_margin_is_the_climb_margin():
    result = evaluate(_flat_wall(), np.array([[0.0, 0.6, 1.0], [0.1, 0.8, -2.0]]),
                      GEOMETRY, AdhesionParams())  # fmt: skip
    np.testing.assert_allclose(result.margins["drive"], result.margins["climb"], rtol=1e-12)
    assert not result.flags["stalled"].any()


def _drive_at_ledge(height_m: float) -> tuple[float, float]:
    """The simulated robot driving up a vertical wall at 5 cm/s for 8 s toward a straight
    ledge 0.3 m ahead of its centre: (progress m, the least drive margin the physics gave on
    the way, N)."""
    from sim_walls import CFG

    from travmap.sim.world import World

    wall = _flat_wall()
    y = wall.origin_m[1] + (np.arange(wall.heights_m.shape[0]) + 0.5) * wall.resolution_m
    wall.heights_m[y >= 0.9, :] += height_m
    with World(wall, CFG) as world:
        world.reset(0.0, 0.6, math.pi / 2)
        world.advance(0.5)
        world.command(0.05, 0.0, 0.0)
        least = math.inf
        for _ in range(80):
            world.advance(0.1)
            least = min(least, float(world.adhesion.margins["drive"][0]))
        return world.planar_pose()[1] - 0.6, least


def test_the_physics_stalls_where_the_simulated_robot_does_and_not_where_it_drives_over():
    """A 5 mm ledge: the robot drives over it (0.4 m in 8 s) and the drive margin stays
    positive. 17 and 25 mm: the robot stops with a wheel at the ledge, short of 0.3 m, and the
    physics names the stall (drive margin below -150 N). Between (10-14 mm) the physics is the
    more careful: it gives -110 to -170 N at 10-14 mm, where the simulated robot still gets a
    10 mm ledge behind it."""
    over, margin_over = _drive_at_ledge(0.005)
    assert over > 0.35 and margin_over > 20.0
    for height_m in (0.017, 0.025):
        progress, margin = _drive_at_ledge(height_m)
        assert progress < 0.29 and margin < -150.0
