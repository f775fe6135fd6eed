"""The simulator: wall, sensor noise, rates, renderer (read only by travmap.sim and the simulated
source; a replay of a real recording has no simulator)."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

from pydantic import AwareDatetime, Field

from travmap.config.base import NonNegativeFloat, PositiveFloat, _Section


class WallConfig(_Section):
    """The simulated wall: a procedural concrete surface or a saved one."""

    family: Literal["normed", "realistic"] = Field("realistic", description="Generator family.")
    roughness_class: Literal["C0", "C1", "C2", "C3"] = Field("C1", description="Roughness class.")
    seed: int = Field(0, ge=0, description="Generator seed.")
    size_m: tuple[PositiveFloat, PositiveFloat] = Field(
        (4.0, 4.0), description="Wall extent (x, y) (m)."
    )
    origin_m: tuple[float, float] = Field(
        (-2.0, -0.5), description="Map-frame (x, y) of the wall's lower-left corner (m)."
    )
    resolution_m: PositiveFloat = Field(0.001, description="Wall height-grid step (m).")
    file: Path | None = Field(
        None, description="A saved wall (.npz) to use instead of generating one."
    )


class SensorNoiseConfig(_Section):
    """Noise models of the simulated robot's sensors (what the perception stages must cope with)."""

    depth_noise: bool = Field(True, description="Add the stereo noise model to rendered depth.")
    odometry_noise_fraction: NonNegativeFloat = Field(
        0.01, description="Wheel odometry: standard deviation per metre travelled, as a fraction."
    )
    odometry_slip_fraction: NonNegativeFloat = Field(
        0.02, description="Wheel odometry: systematic under-reading from wheel slip, as a fraction."
    )
    odometry_heading_noise_deg_per_m: NonNegativeFloat = Field(
        0.5, description="Wheel odometry: heading random walk (deg per sqrt(m))."
    )
    injected_slips: tuple[tuple[float, float, float], ...] = Field(
        (), description="Odometry jumps to inject: (time_s, dx_m, dy_m) added to the odometry once."
    )
    inclinometer_noise_deg: NonNegativeFloat = Field(0.05, description="Inclinometer noise (deg).")
    fix_rate_hz: NonNegativeFloat = Field(
        1.0,
        description="Georeference fixes (a prism tracked by a total station) per second; 0 = none.",
    )
    fix_noise_m: NonNegativeFloat = Field(0.002, description="Noise of a fix per axis (m).")
    pressure_noise_pa: NonNegativeFloat = Field(
        20.0, description="Chamber pressure sensor noise (Pa)."
    )
    wheel_load_noise_n: NonNegativeFloat = Field(5.0, description="Wheel load cell noise (N).")
    pump_flow_noise_ln: NonNegativeFloat = Field(
        0.05,
        description="Pump flow meter noise: standard deviation of ln(measured / true flow).",
    )


class SimConfig(_Section):
    """Simulation: wall, rates, renderer, the noise of the simulated sensors (the route it drives is
    the top-level ``mission`` section, which a session on a real robot has too)."""

    wall: WallConfig = WallConfig()
    sensors: SensorNoiseConfig = SensorNoiseConfig()
    physics_rate_hz: PositiveFloat = Field(
        120.0,
        description="pybullet step rate (Hz); 120 Hz tracks as well as 240 Hz at 1.4x the speed.",
    )
    adhesion_rate_hz: PositiveFloat = Field(
        20.0, description="Rate the adhesion model is evaluated under the robot (Hz)."
    )
    physics_resolution_m: PositiveFloat = Field(
        0.01,
        description="Cell size of the pybullet collision heightfield (m); the adhesion model uses the full wall.",
    )
    renderer: Literal["open3d", "pybullet"] = Field(
        "open3d",
        description="Depth and image renderer: open3d raycasting or pybullet's TinyRenderer.",
    )
    render_resolution_m: PositiveFloat = Field(
        0.003,
        description="Cell size of the wall mesh the camera renders (m); 3 mm renders 10 % faster than 2 mm "
        "and differs from it by 0.07 mm median, 0.8 mm p99 in depth (the stereo noise is >= 1 mm).",
    )
    log_start_utc: AwareDatetime = Field(
        datetime(2026, 1, 1, tzinfo=UTC),
        description="Wall-clock time of the mission's start in the log's stamps (ISO 8601 with a "
        "time zone, e.g. 2026-05-04T09:30:00Z); fixed by default so a seeded run's log is "
        "reproducible.",
    )
    record_depth: bool = Field(True, description="Record the (noisy) depth image of each frame.")
    record_stereo: bool = Field(
        False, description="Also record the left/right grey images for stereo matching."
    )
    texture_seed: int = Field(0, ge=0, description="Seed of the wall's visual texture.")
    wheel_torque_nm: PositiveFloat = Field(25.0, description="Drive torque limit per wheel (N m).")
    chassis_clearance_m: PositiveFloat = Field(
        0.045,
        description="Gap between the wall plane and the chassis underside (the seal spans it) (m).",
    )
    dropoff_persistence_s: PositiveFloat = Field(
        0.25,
        description="A drop-off condition of the adhesion model lasting this long is a drop-off (s).",
    )
    tethered: bool = Field(
        False,
        description="The robot hangs on a safety-rope rig that holds it with a sound wall's suction: "
        "the adhesion model still runs, but no drop-off ends the mission (for collecting data on "
        "walls that would throw the robot off; `travmap dataset` runs are tethered).",
    )
