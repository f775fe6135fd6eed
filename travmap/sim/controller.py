"""The simulated robot's path controller: follows the route and obeys the session's advisories.

All positions are in the map frame M (x along the wall, y up the wall), in m;
headings are angles from M +x toward +y, in rad. The robot is omnidirectional
(three steerable driven wheels), so the controller commands a body velocity
(v_x, v_y, omega) and keeps the body x axis along the path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from travmap import polyline
from travmap.adhesion.advisory import NO_ADVISORY, Advisory, AdvisoryKind
from travmap.frames import angle_difference_rad
from travmap.route import path_length

MAX_TURN_RATE_RAD_S = 0.5  # the controller's yaw-rate limit
# At a corner of the route the direction of travel turns at most this fast, at CORNER_SPEED_FRACTION
# of the speed: a swerve drive that re-steers its wheels at full speed scrubs them sideways, and on
# a wall that shoves the robot downhill (a slide with every adhesion margin positive).
TRAVEL_TURN_RATE_RAD_S = 0.5
CORNER_SPEED_FRACTION = 0.1


def _in_body(vx_w: float, vy_w: float, yaw_rad: float) -> tuple[float, float]:
    """A map-frame velocity (m/s) in the body frame of a robot at ``yaw_rad``."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return c * vx_w + s * vy_w, -s * vx_w + c * vy_w


@dataclass
class ControllerState:
    """What the controller knows: where it is on the path and how far it got."""

    target_index: int = 1
    distance_m: float = 0.0
    finished: bool = False
    skipped_m: float = 0.0
    stopped_s: float = 0.0
    held_s: float = 0.0  # held still by STOP since the last other advisory
    blocked: bool = False
    detours: int = 0
    best_progress_m: float = 0.0


class PathController:
    """Follows a waypoint path at constant speed, with a callback that may issue advisories.

    ``advise(t_s, pose_xyyaw) -> Advisory`` is called every control step. SLOW_DOWN
    drives at ``slow_speed``; STOP holds position (wheels braked), and after
    ``hold_limit_s`` held without a break the mission ends there, blocked; EVADE with a
    detour drives the detour, then the path beyond where the detour rejoins it
    (:func:`travmap.polyline.splice`, as the session's own route); EVADE without one abandons
    the rest of the current segment and heads for the next waypoint (a planner would route
    around; the scripted mission just skips ahead).
    """

    def __init__(
        self,
        waypoints: np.ndarray,
        speed_m_s: float,
        slow_speed_m_s: float,
        goal_tolerance_m: float = 0.02,
        advise: Callable[[float, np.ndarray], Advisory] | None = None,
        heading_gain: float = 1.5,
        hold_limit_s: float = math.inf,
    ):
        self.waypoints = np.asarray(waypoints, dtype=float)
        self.planned = self.waypoints.copy()
        self.speed = speed_m_s
        self.slow_speed = slow_speed_m_s
        self.tolerance = goal_tolerance_m
        self.advise = advise
        self.heading_gain = heading_gain
        self.hold_limit_s = hold_limit_s
        self.state = ControllerState()
        self.last_advisory = NO_ADVISORY
        self.travel_heading_rad: float | None = None  # direction of travel commanded last (M)

    @property
    def planned_length_m(self) -> float:
        return path_length(self.planned)

    def progress_m(self, pose: np.ndarray) -> float:
        """How far along the ORIGINAL planned path the robot has come (m): the furthest arc length
        of its nearest path point within 0.6 m, so a detour around a defect still counts."""
        st = self.state
        along, distance = polyline.project(self.planned, pose[:2])
        reach = np.where(distance <= 0.6, along, 0.0)
        if st.finished and not st.blocked:
            st.best_progress_m = self.planned_length_m - st.skipped_m
        elif reach.size:
            st.best_progress_m = max(st.best_progress_m, float(reach.max()))
        return st.best_progress_m

    def command(self, t_s: float, pose: np.ndarray, dt_s: float) -> tuple[float, float, float]:
        """Body-frame velocity command (v_x m/s, v_y m/s, omega rad/s) at the current pose (x, y, yaw)."""
        st = self.state
        if st.finished:
            return 0.0, 0.0, 0.0
        advisory = self.advise(t_s, pose) if self.advise is not None else NO_ADVISORY
        self.last_advisory = advisory
        self.progress_m(pose)
        if advisory.kind == AdvisoryKind.EVADE:
            if advisory.detour_m:
                detour = np.asarray(advisory.detour_m, dtype=float).reshape(-1, 2)
                # the rest of the path from here (any earlier detour's legs among it) beyond
                # where this detour rejoins it: never back to an earlier detour's waypoints
                rest = np.vstack([pose[:2], self.waypoints[st.target_index :]])
                self.waypoints = polyline.splice(rest, pose[:2], detour)
                st.target_index = 1
                st.detours += 1
            elif st.target_index < len(self.waypoints) - 1:
                remaining = float(np.hypot(*(self.waypoints[st.target_index] - pose[:2])))
                st.skipped_m += remaining
                st.target_index += 1
            else:
                st.blocked = True
                st.finished = True
                return 0.0, 0.0, 0.0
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
        if advisory.kind == AdvisoryKind.RETREAT and advisory.detour_m:
            st.held_s = 0.0
            return self._back_away(np.asarray(advisory.detour_m[0], dtype=float), pose, dt_s)
        if advisory.kind == AdvisoryKind.STOP:
            st.stopped_s += dt_s
            st.held_s += dt_s
            if st.held_s >= self.hold_limit_s:
                st.blocked = st.finished = True
            return 0.0, 0.0, 0.0
        st.held_s = 0.0
        if advisory.kind == AdvisoryKind.LOOK and advisory.look_yaw_rad is not None:
            st.stopped_s += dt_s
            return 0.0, 0.0, self._turn_rate(advisory.look_yaw_rad, pose[2])
        speed = self.slow_speed if advisory.kind == AdvisoryKind.SLOW_DOWN else self.speed
        speed = min(speed, dist / max(dt_s, 1e-6))
        heading, cornering = self._travel_heading(math.atan2(delta[1], delta[0]), dt_s)
        if cornering:
            speed *= CORNER_SPEED_FRACTION
        # World-frame velocity toward the target, expressed in the body frame.
        vx_w, vy_w = speed * math.cos(heading), speed * math.sin(heading)
        return (*_in_body(vx_w, vy_w, pose[2]), self._turn_rate(heading, pose[2]))

    def _back_away(self, target: np.ndarray, pose: np.ndarray, dt_s: float):
        """Straight to ``target`` (M, m) at the slow speed, the body's heading kept (no turn on
        the spot where the seal is failing); held once there."""
        delta = target - pose[:2]
        dist = float(np.hypot(*delta))
        if dist < self.tolerance:
            return 0.0, 0.0, 0.0
        speed = min(self.slow_speed, dist / max(dt_s, 1e-6))
        return (*_in_body(*(speed * delta / dist), pose[2]), 0.0)

    def _travel_heading(self, target_rad: float, dt_s: float) -> tuple[float, bool]:
        """The direction of travel toward ``target_rad`` (M, rad), turned at most
        TRAVEL_TURN_RATE_RAD_S x dt_s from the last one; and whether that limit holds it back."""
        last = self.travel_heading_rad
        step = TRAVEL_TURN_RATE_RAD_S * dt_s
        error = 0.0 if last is None else angle_difference_rad(target_rad, last)
        if abs(error) <= step:
            self.travel_heading_rad = target_rad
            return target_rad, False
        self.travel_heading_rad = last + math.copysign(step, error)
        return self.travel_heading_rad, True

    def _turn_rate(self, target_yaw_rad: float, yaw_rad: float) -> float:
        """Yaw rate toward a heading (rad/s): proportional, limited to MAX_TURN_RATE_RAD_S."""
        err = angle_difference_rad(target_yaw_rad, yaw_rad)
        return float(np.clip(self.heading_gain * err, -MAX_TURN_RATE_RAD_S, MAX_TURN_RATE_RAD_S))
