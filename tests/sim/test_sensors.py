"""The simulated robot's sensors: odometry, inclinometer, the prism fix, the adhesion sensors."""

import math

import numpy as np
import pytest
from sim_walls import smooth_wall

from travmap.config import config_from_dict
from travmap.frames import Georeference, pose2_to_transform
from travmap.sim import sensors
from travmap.sim.truth import TrueAdhesion


def test_noise_free_odometry_integrates_the_true_motion_and_slip_under_reads_it():
    noise = config_from_dict(
        {
            "sim": {
                "sensors": {
                    "odometry_noise_fraction": 0.0,
                    "odometry_heading_noise_deg_per_m": 0.0,
                    "odometry_slip_fraction": 0.0,
                }
            }
        }  # fmt: skip
    ).sim.sensors
    odo = sensors.WheelOdometry(noise, np.array([0.0, 0.0, math.pi / 2]), np.random.default_rng(0))
    for k in range(1, 11):
        reading = odo.update(0.1 * k, np.array([0.0, 0.1 * k, math.pi / 2]))
    assert (reading.x_m, reading.y_m) == (pytest.approx(0.0, abs=1e-12), pytest.approx(1.0))
    assert reading.distance_m == pytest.approx(1.0)
    slipping = noise.model_copy(update={"odometry_slip_fraction": 0.02})
    odo = sensors.WheelOdometry(slipping, np.array([0.0, 0.0, 0.0]), np.random.default_rng(0))
    assert odo.update(1.0, np.array([1.0, 0.0, 0.0])).x_m == pytest.approx(0.98)


def test_the_prism_fix_is_the_robots_prism_offset_carried_into_the_global_crs():
    config = config_from_dict({"robot": {"prism_offset_m": [0.1, -0.2, 0.6]}})
    geo = Georeference.from_config(config.georeference)
    noise = config.sim.sensors.model_copy(update={"fix_noise_m": 0.0})
    T = pose2_to_transform(0.3, 1.2, math.pi / 2)
    fix = sensors.prism_fix(T, geo, config.robot.prism_offset_m, noise, np.random.default_rng(1))
    # body (0.1, -0.2, 0.6) at yaw 90 deg: map (0.3 + 0.2, 1.2 + 0.1, 0.6)
    np.testing.assert_allclose(fix, geo.map_to_global(np.array([[0.5, 1.3, 0.6]]))[0], atol=1e-9)


def test_the_inclinometer_reads_gravity_in_the_body_frame():
    g = sensors.inclinometer(np.eye(3), np.array([0.0, -9.81, 0.0]), 0.0, np.random.default_rng(0))
    np.testing.assert_allclose(g, [0.0, -1.0, 0.0], atol=1e-12)


def test_noise_free_adhesion_sensors_measure_the_physics_score():
    config = config_from_dict(
        {"sim": {"sensors": {"pressure_noise_pa": 0.0, "wheel_load_noise_n": 0.0}}}
    )
    truth = TrueAdhesion(smooth_wall(), config).at(np.array([[0.0, 0.8, math.pi / 2]]))
    measured = sensors.measure_adhesion(
        truth, config.robot, config.adhesion, config.sim.sensors, np.random.default_rng(0)
    )
    assert measured.s_a == pytest.approx(float(truth.s_a[0]), abs=1e-6)
    assert measured.fz_n == pytest.approx(float(truth.fz[0]), rel=1e-6)
