"""The simulated robot's sensors and their noise (:class:`travmap.config.SensorNoiseConfig`).

- wheel odometry: dead reckoning from the true body-frame motion, under-reading
  by the slip fraction, with per-metre noise, a heading random walk, and
  injected jumps (to test the smoother);
- inclinometer: the gravity direction in the body frame, with angular noise;
- georeference fixes: a prism on the robot tracked by a total station, in the
  global CRS, at ``fix_rate_hz`` with ``fix_noise_m`` per axis;
- the on-board adhesion measurement: chamber pressure sensors and wheel load
  cells give the measured F_z, (x_F, y_F) and S_A;
- stereo depth noise: sigma_z = z^2 sigma_d / (f b) per pixel.

All randomness comes from one seeded generator, so a mission is reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from travmap.adhesion.physics import AdhesionResult
from travmap.adhesion.score import adhesion_score_from_params
from travmap.frames import Georeference, angle_difference_rad, so3_exp, transform_points


@dataclass
class OdometryReading:
    """Dead-reckoned planar pose in the map frame, and the distance travelled (m, rad)."""

    x_m: float
    y_m: float
    yaw_rad: float
    distance_m: float


class WheelOdometry:
    """Dead reckoning from the true motion, with slip, noise and injected jumps."""

    def __init__(self, noise, start_pose: np.ndarray, rng: np.random.Generator):
        self.noise = noise
        self.rng = rng
        self.estimate = np.array(start_pose, dtype=float)
        self.previous_true = np.array(start_pose, dtype=float)
        self.distance_m = 0.0
        self._pending_slips = sorted(noise.injected_slips)

    def update(self, t_s: float, true_pose: np.ndarray) -> OdometryReading:
        delta = true_pose[:2] - self.previous_true[:2]
        yaw0 = self.previous_true[2]
        c, s = math.cos(yaw0), math.sin(yaw0)
        body = np.array([c * delta[0] + s * delta[1], -s * delta[0] + c * delta[1]])
        step = float(np.hypot(*body))
        measured = body * (1.0 - self.noise.odometry_slip_fraction)
        measured += self.rng.normal(0.0, self.noise.odometry_noise_fraction * step, 2)
        dyaw = angle_difference_rad(true_pose[2], yaw0)
        dyaw += self.rng.normal(
            0.0, math.radians(self.noise.odometry_heading_noise_deg_per_m) * math.sqrt(step)
        )
        mid = self.estimate[2] + 0.5 * dyaw
        cm, sm = math.cos(mid), math.sin(mid)
        self.estimate[:2] += [
            cm * measured[0] - sm * measured[1],
            sm * measured[0] + cm * measured[1],
        ]
        self.estimate[2] += dyaw
        while self._pending_slips and self._pending_slips[0][0] <= t_s:
            _, dx, dy = self._pending_slips.pop(0)
            self.estimate[:2] += (dx, dy)
        self.distance_m += step
        self.previous_true = np.array(true_pose, dtype=float)
        return OdometryReading(
            float(self.estimate[0]),
            float(self.estimate[1]),
            float(self.estimate[2]),
            self.distance_m,
        )


def inclinometer(
    R_map_body: np.ndarray, gravity_map: np.ndarray, noise_deg: float, rng: np.random.Generator
) -> np.ndarray:
    """Measured unit gravity direction in the body frame (3,)."""
    g_body = R_map_body.T @ (gravity_map / np.linalg.norm(gravity_map))
    tilt = so3_exp(np.array([*rng.normal(0.0, math.radians(noise_deg), 2), 0.0]))
    return tilt @ g_body


def prism_fix(
    T_map_body: np.ndarray,
    georef: Georeference,
    prism_offset_m,
    noise,
    rng: np.random.Generator,
) -> np.ndarray:
    """Measured prism position in the global CRS (easting, northing, height) (m); the prism sits at
    ``prism_offset_m`` (x, y, z) in the body frame B."""
    prism_map = transform_points(T_map_body, np.asarray(prism_offset_m, dtype=float)[None, :])
    return georef.map_to_global(prism_map)[0] + rng.normal(0.0, noise.fix_noise_m, 3)


@dataclass
class AdhesionMeasurement:
    """What the robot's own sensors say about its adhesion."""

    u_chamber_pa: np.ndarray
    wheel_loads_n: np.ndarray
    fz_n: float
    x_f_m: float
    y_f_m: float
    s_a: float
    pump_flow_m3_s: float = float("nan")

    def as_dict(self) -> dict:
        return {
            "pump_flow_m3_s": self.pump_flow_m3_s,
            "u_chamber_pa": self.u_chamber_pa.tolist(),
            "wheel_loads_n": self.wheel_loads_n.tolist(),
            "fz_n": self.fz_n,
            "x_f_m": self.x_f_m,
            "y_f_m": self.y_f_m,
            "s_a": self.s_a,
        }


def measure_adhesion(
    result: AdhesionResult,
    geometry,
    params,
    noise,
    rng: np.random.Generator,
    flow_rng: np.random.Generator | None = None,
) -> AdhesionMeasurement:
    """Pressure sensors, load cells and the pump's flow meter -> measured F_z, (x_F, y_F),
    S_A (eq. 1) and the pump flow (the total leak, m^3/s), its noise drawn from ``flow_rng``
    (default: ``rng``)."""
    u = result.u_chamber[0] + rng.normal(0.0, noise.pressure_noise_pa, result.u_chamber.shape[1])
    loads = result.wheel_loads[0] + rng.normal(0.0, noise.wheel_load_noise_n, 3)
    fz = float(loads.sum())
    wheels = geometry.wheel_positions_m
    if fz > 0:
        x_f, y_f = (loads @ wheels) / fz
    else:
        x_f = y_f = float("nan")
    s_a = (
        float(adhesion_score_from_params(fz, np.nan_to_num(x_f), np.nan_to_num(y_f), params))
        if fz > 0
        else 1.0
    )
    flow_noise = (flow_rng if flow_rng is not None else rng).normal(0.0, noise.pump_flow_noise_ln)
    flow = float(result.total_leak[0]) * math.exp(flow_noise)
    return AdhesionMeasurement(u, loads, fz, float(x_f), float(y_f), s_a, flow)


def noisy_depth(depth_m: np.ndarray, camera, rng: np.random.Generator, config) -> np.ndarray:
    """Depth with the stereo noise model, invalid outside [min_depth_m, max_depth_m] (NaN)."""
    noisy = depth_m + camera.depth_sigma(depth_m) * rng.standard_normal(depth_m.shape)
    return sensor_depth(noisy, config)


def sensor_depth(depth_m: np.ndarray, config) -> np.ndarray:
    """What the depth sensor outputs: quantised to ``depth_quantum_m``, NaN outside its range."""
    if config.depth_quantum_m > 0:
        depth_m = np.round(depth_m / config.depth_quantum_m) * config.depth_quantum_m
    valid = (depth_m >= config.min_depth_m) & (depth_m <= config.max_depth_m)
    return np.where(valid, depth_m, np.nan).astype(np.float32)
