"""The JSON messages of the log, as typed models: their JSON schemas (in the MCAP file, for
Foxglove and any reader) are generated from these, so the schema and the message cannot drift.

Times are seconds since the mission start (the log's stamps add the configured epoch);
positions in the map frame M (m) unless a name says otherwise; ``None`` where a value is not
finite or not known (the log is strict JSON). Message fields are validated in the tests against
the messages a mission writes; extra fields are refused (``extra="forbid"``).
"""

from __future__ import annotations

import json
from functools import cache
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

Number = float | None


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Odometry(_Message):
    """Wheel odometry: the dead-reckoned planar pose in the odometry frame and the distance driven."""

    x_m: float
    y_m: float
    yaw_rad: float
    distance_m: float


class Inclinometer(_Message):
    """Unit gravity direction in the body frame B."""

    gravity_body: list[float] = Field(min_length=3, max_length=3)


class GeoFix(_Message):
    """A prism fix in the global CRS (easting, northing, height, m) with its sigma (m)."""

    position_geo_m: list[float] = Field(min_length=3, max_length=3)
    sigma_m: float
    crs: str


class AdhesionMeasurement(_Message):
    """The robot's adhesion sensors: chamber pressures (Pa), wheel loads (N), the downforce F_z
    (N) and its point (x_F, y_F) in B (m), the measured S_A (eq. 1) and the pump flow, the
    total leak the pumps draw (m^3/s; absent in older logs)."""

    pump_flow_m3_s: Number = None
    u_chamber_pa: list[float]
    wheel_loads_n: list[float]
    fz_n: Number
    x_f_m: Number
    y_f_m: Number
    s_a: Number


class AdhesionTruth(_Message):
    """The physics model on the true wall at the true pose (simulation only)."""

    s_a: Number
    fz_n: Number
    x_f_m: Number
    y_f_m: Number
    drop_off: bool
    causes: list[str]
    u_chamber_pa: list[Number]
    flags: dict[str, bool]


class DropOff(_Message):
    """A drop-off: symptom, causes, the adhesion margins (N; pump in Pa), F_z (N) and the body
    command (v_x m/s, v_y m/s, omega rad/s) at the time; pose (x, y, yaw) in M."""

    time_s: float
    pose: list[float] = Field(min_length=3, max_length=3)
    symptom: str
    causes: list[str]
    s_a: Number
    margins_n: dict[str, Number]
    fz_n: Number
    command: list[float] = Field(min_length=3, max_length=3)


class Advisory(_Message):
    """The session's advisory to the robot, logged when it changes: what, why, when and where."""

    time_s: float
    kind: Literal["none", "slow_down", "stop", "evade", "look", "retreat"]
    reason: str
    x_m: float
    y_m: float
    route_m: list[list[float]] = Field(
        default_factory=list,
        description="the route the advice judged, (x, y) vertices (m): the planned one with "
        "the detours taken so far spliced in",
    )


class TrackerState(_Message):
    """The adhesion tracker after a measurement: the filtered S_A under the seal, its sigma, the
    class probabilities, and the map's prediction at the smoothed pose (x_m, y_m); with the
    latent stage, the wall's Sq_sub as felt (median and 95 % interval, m; sigma of ln Sq_sub)
    and the physics' prediction at ``ahead_m`` along the route (P(drop-off), S_A given no
    drop-off, the S_A mean and its online interval, null before that calibration is warm; the
    lower bound of how often its latest pairs miss the prior's interval, and its shift alarm);
    with the online calibration, its pairs, ACI's alpha_t and half-width, and the shift
    alarm's martingale and state."""

    time_s: float
    s_a: Number
    sigma: Number
    p_safe: Number
    p_risky: Number
    p_dropoff: Number
    measured_s_a: Number
    prior_s_a: Number
    advisory: str
    reason: str
    predicted_s_a: Number
    true_s_a: Number
    x_m: Number
    y_m: Number
    sq_sub_median_m: Number = None
    sq_sub_sigma_ln: Number = None
    sq_sub_lo_m: Number = None
    sq_sub_hi_m: Number = None
    latent_updates: int | None = None
    latent_driven_m: Number = None
    ahead_m: list[float] | None = None
    physics_p_dropoff: list[Number] | None = None
    physics_s_a_no_drop: list[Number] | None = None
    physics_s_a: list[Number] | None = None
    physics_s_a_lo: list[Number] | None = None
    physics_s_a_hi: list[Number] | None = None
    physics_miss_rate_lower_bound: Number = None
    physics_shift_alarm: bool | None = None
    calibration_pairs: int | None = None
    aci_alpha_t: Number = None
    aci_half_width: Number = None
    shift_martingale: Number = None
    shift_alarm: bool | None = None


class PredictionStatus(_Message):
    """The grid after a frame: its version and how many cells are known."""

    grid_version: int
    cells_known: int


class PoseCovariance(_Message):
    """The smoothed body pose's covariance (row-major 6x6 over x, y, z (m), roll, pitch, yaw
    (rad), in M; ROS's PoseWithCovariance order), beside its pose on ``/travmap/pose``."""

    frame_id: Literal["map"] = "map"
    covariance: list[float] = Field(min_length=36, max_length=36)


MESSAGE_MODELS: dict[str, type[_Message]] = {
    f"travmap.{model.__name__}": model
    for model in (
        Odometry,
        Inclinometer,
        GeoFix,
        AdhesionMeasurement,
        AdhesionTruth,
        DropOff,
        Advisory,
        TrackerState,
        PredictionStatus,
        PoseCovariance,
    )
}


def json_schema(schema_name: str) -> dict[str, Any]:
    """The JSON schema of a message model by its schema name (``travmap.Odometry``, ...)."""
    return json.loads(json_schema_bytes(schema_name))


@cache
def json_schema_bytes(schema_name: str) -> bytes:
    """:func:`json_schema` encoded, as the log stores it (generated once per name)."""
    model = MESSAGE_MODELS[schema_name]
    return json.dumps({**model.model_json_schema(), "title": schema_name}).encode()
