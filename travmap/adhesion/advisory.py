"""What the adhesion tracker and the session's advice ask of the robot, and what its controller obeys."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class AdvisoryKind(StrEnum):
    """What the adhesion tracker asks the robot to do."""

    NONE = "none"
    SLOW_DOWN = "slow_down"
    STOP = "stop"
    EVADE = "evade"
    LOOK = "look"  # hold position and turn the body (and the camera) to look_yaw_rad
    RETREAT = "retreat"  # back away, without turning, to detour_m[0]


@dataclass(frozen=True)
class Advisory:
    """An advisory: slow down, stop, evade or look.

    An EVADE with ``detour_m`` (waypoints (K, 2), map frame, m) drives through them and
    then on along the rest of the path beyond where its last one rejoins it; without one
    the controller skips the rest of the current segment, or, on the last segment, stops
    for good (the path is blocked).
    A LOOK holds the position and turns the body to ``look_yaw_rad`` (map frame, rad), so
    the camera maps the wall beside the path before a detour is planned. A RETREAT drives
    straight to ``detour_m[0]`` (a point the robot has driven through) at the slow speed
    without turning the body, then holds there.
    """

    kind: AdvisoryKind = AdvisoryKind.NONE
    reason: str = ""
    detour_m: tuple[tuple[float, float], ...] | None = None
    look_yaw_rad: float | None = None


NO_ADVISORY = Advisory()
