"""Scripted missions: the path from config, and a controller that follows it and obeys advisories.

All positions are in the map frame M (x along the wall, y up the wall), in m;
headings are angles from M +x toward +y, in rad. The robot is omnidirectional
(three steerable driven wheels), so the controller commands a body velocity
(v_x, v_y, omega) and keeps the body x axis along the path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from travmap.errors import TravmapError


def mission_path(mission) -> np.ndarray:
    """Waypoints (K, 2) of a :class:`travmap.config.MissionConfig` (m, map frame)."""
    if mission.kind == "waypoints":
        pts = np.asarray(mission.waypoints_m, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise TravmapError("sim.mission.waypoints_m: need at least two (x, y) waypoints")
        return pts
    x0, y0, x1, y1 = mission.region_m
    if x1 <= x0 or y1 <= y0:
        raise TravmapError(f"sim.mission.region_m: need x_min < x_max and y_min < y_max, got {mission.region_m}")
    lanes = np.arange(x0, x1 + 1e-9, mission.lane_spacing_m)
    points = []
    for k, x in enumerate(lanes):  # vertical lanes, alternating up and down the wall
        ys = (y0, y1) if k % 2 == 0 else (y1, y0)
        points += [(x, ys[0]), (x, ys[1])]
    return np.asarray(points)


def path_length(waypoints: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(waypoints, axis=0).T)))


class AdvisoryKind(str, Enum):
    """What the adhesion tracker asks the robot to do."""

    NONE = "none"
    SLOW_DOWN = "slow_down"
    STOP = "stop"
    EVADE = "evade"


@dataclass(frozen=True)
class Advisory:
    """An advisory: slow down, stop, or evade (skip the current path segment's rest)."""

    kind: AdvisoryKind = AdvisoryKind.NONE
    reason: str = ""


NO_ADVISORY = Advisory()


@dataclass
class ControllerState:
    """What the controller knows: where it is on the path and how far it got."""

    target_index: int = 1
    distance_m: float = 0.0
    finished: bool = False
    skipped_m: float = 0.0
    stopped_s: float = 0.0


class PathController:
    """Follows a waypoint path at constant speed, with a callback that may issue advisories.

    ``advise(t_s, pose_xyyaw) -> Advisory`` is called every control step. SLOW_DOWN
    drives at ``slow_speed``; STOP holds position (wheels braked); EVADE abandons
    the rest of the current segment and heads for the next waypoint (a planner
    would route around; the scripted mission just skips ahead).
    """

    def __init__(
        self,
        waypoints: np.ndarray,
        speed_m_s: float,
        slow_speed_m_s: float,
        goal_tolerance_m: float = 0.02,
        advise: Callable[[float, np.ndarray], Advisory] | None = None,
        heading_gain: float = 1.5,
    ):
        self.waypoints = np.asarray(waypoints, dtype=float)
        self.speed = speed_m_s
        self.slow_speed = slow_speed_m_s
        self.tolerance = goal_tolerance_m
        self.advise = advise
        self.heading_gain = heading_gain
        self.state = ControllerState()
        self.last_advisory = NO_ADVISORY

    @property
    def planned_length_m(self) -> float:
        return path_length(self.waypoints)

    def command(self, t_s: float, pose: np.ndarray, dt_s: float) -> tuple[float, float, float]:
        """Body-frame velocity command (v_x m/s, v_y m/s, omega rad/s) at the current pose (x, y, yaw)."""
        st = self.state
        if st.finished:
            return 0.0, 0.0, 0.0
        advisory = self.advise(t_s, pose) if self.advise is not None else NO_ADVISORY
        self.last_advisory = advisory
        if advisory.kind == AdvisoryKind.EVADE and st.target_index < len(self.waypoints) - 1:
            remaining = float(np.hypot(*(self.waypoints[st.target_index] - pose[:2])))
            st.skipped_m += remaining
            st.target_index += 1
        target = self.waypoints[st.target_index]
        delta = target - pose[:2]
        dist = float(np.hypot(*delta))
        if dist < self.tolerance:
            if st.target_index == len(self.waypoints) - 1:
                st.finished = True
                return 0.0, 0.0, 0.0
            st.target_index += 1
            target = self.waypoints[st.target_index]
            delta = target - pose[:2]
            dist = float(np.hypot(*delta))
        if advisory.kind == AdvisoryKind.STOP:
            st.stopped_s += dt_s
            return 0.0, 0.0, 0.0
        speed = self.slow_speed if advisory.kind == AdvisoryKind.SLOW_DOWN else self.speed
        speed = min(speed, dist / max(dt_s, 1e-6))
        heading = math.atan2(delta[1], delta[0])
        # World-frame velocity toward the target, expressed in the body frame.
        yaw = pose[2]
        vx_w, vy_w = speed * math.cos(heading), speed * math.sin(heading)
        c, s = math.cos(yaw), math.sin(yaw)
        err = math.atan2(math.sin(heading - yaw), math.cos(heading - yaw))
        omega = float(np.clip(self.heading_gain * err, -0.5, 0.5))
        return c * vx_w + s * vy_w, -s * vx_w + c * vy_w, omega
