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
from enum import StrEnum

import numpy as np

from travmap import polyline
from travmap.errors import TravmapError
from travmap.frames import angle_difference_rad

MAX_TURN_RATE_RAD_S = 0.5  # the controller's yaw-rate limit


def mission_path(mission) -> np.ndarray:
    """Waypoints (K, 2) of a :class:`travmap.config.MissionConfig` (m, map frame)."""
    if mission.kind == "waypoints":
        pts = np.asarray(mission.waypoints_m, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise TravmapError("sim.mission.waypoints_m: need at least two (x, y) waypoints")
        return pts
    x0, y0, x1, y1 = mission.region_m
    if x1 <= x0 or y1 <= y0:
        raise TravmapError(
            f"sim.mission.region_m: need x_min < x_max and y_min < y_max, got {mission.region_m}"
        )
    lanes = np.arange(x0, x1 + 1e-9, mission.lane_spacing_m)
    points = []
    for k, x in enumerate(lanes):  # vertical lanes, alternating up and down the wall
        ys = (y0, y1) if k % 2 == 0 else (y1, y0)
        points += [(x, ys[0]), (x, ys[1])]
    return np.asarray(points)


def path_length(waypoints: np.ndarray) -> float:
    """Length of a waypoint path (m)."""
    return polyline.length(np.asarray(waypoints, dtype=float))


class AdvisoryKind(StrEnum):
    """What the adhesion tracker asks the robot to do."""

    NONE = "none"
    SLOW_DOWN = "slow_down"
    STOP = "stop"
    EVADE = "evade"
    LOOK = "look"  # hold position and turn the body (and the camera) to look_yaw_rad


@dataclass(frozen=True)
class Advisory:
    """An advisory: slow down, stop, or evade.

    An EVADE with ``detour_m`` (waypoints (K, 2), map frame) drives through them and
    then on along the rest of the path; without one the controller skips the rest of
    the current segment, or, on the last segment, stops for good (the path is blocked).
    A LOOK holds the position and turns the body to ``look_yaw_rad``, so the camera
    maps the wall beside the path before a detour is planned.
    """

    kind: AdvisoryKind = AdvisoryKind.NONE
    reason: str = ""
    detour_m: tuple[tuple[float, float], ...] | None = None
    look_yaw_rad: float | None = None  # LOOK: the heading to turn to (map frame)


NO_ADVISORY = Advisory()


@dataclass
class ControllerState:
    """What the controller knows: where it is on the path and how far it got."""

    target_index: int = 1
    distance_m: float = 0.0
    finished: bool = False
    skipped_m: float = 0.0
    stopped_s: float = 0.0
    blocked: bool = False
    detours: int = 0
    best_progress_m: float = 0.0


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
        self.planned = self.waypoints.copy()
        self.speed = speed_m_s
        self.slow_speed = slow_speed_m_s
        self.tolerance = goal_tolerance_m
        self.advise = advise
        self.heading_gain = heading_gain
        self.state = ControllerState()
        self.last_advisory = NO_ADVISORY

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
                self.waypoints = np.vstack([pose[:2], detour, self.waypoints[st.target_index :]])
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
        if advisory.kind == AdvisoryKind.STOP:
            st.stopped_s += dt_s
            return 0.0, 0.0, 0.0
        if advisory.kind == AdvisoryKind.LOOK and advisory.look_yaw_rad is not None:
            st.stopped_s += dt_s
            return 0.0, 0.0, self._turn_rate(advisory.look_yaw_rad, pose[2])
        speed = self.slow_speed if advisory.kind == AdvisoryKind.SLOW_DOWN else self.speed
        speed = min(speed, dist / max(dt_s, 1e-6))
        heading = math.atan2(delta[1], delta[0])
        # World-frame velocity toward the target, expressed in the body frame.
        yaw = pose[2]
        vx_w, vy_w = speed * math.cos(heading), speed * math.sin(heading)
        c, s = math.cos(yaw), math.sin(yaw)
        return c * vx_w + s * vy_w, -s * vx_w + c * vy_w, self._turn_rate(heading, yaw)

    def _turn_rate(self, target_yaw_rad: float, yaw_rad: float) -> float:
        """Yaw rate toward a heading (rad/s): proportional, limited to MAX_TURN_RATE_RAD_S."""
        err = angle_difference_rad(target_yaw_rad, yaw_rad)
        return float(np.clip(self.heading_gain * err, -MAX_TURN_RATE_RAD_S, MAX_TURN_RATE_RAD_S))


# ----------------------------------------------------------------------------- running a mission


@dataclass
class MissionSummary:
    """What a simulated mission did (times in s, distances in m)."""

    sim_time_s: float
    wall_time_s: float
    frames: int
    planned_m: float
    covered_m: float
    finished: bool
    drop_off: dict | None
    log_path: str | None = None
    log_bytes: int = 0
    render_time_s: float = 0.0
    advisories: dict[str, int] | None = None
    message_counts: dict[str, int] | None = None
    blocked: bool = False
    detours: int = 0
    rope_holds: int = 0  # tethered: times the rope caught the robot (World.rope_holds)

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    @property
    def rendered_fps(self) -> float:
        return self.frames / self.render_time_s if self.render_time_s > 0 else float("nan")

    @property
    def coverage(self) -> float:
        return self.covered_m / self.planned_m if self.planned_m > 0 else 0.0

    def as_dict(self) -> dict:
        return {
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": self.real_time_factor,
            "frames": self.frames,
            "rendered_fps": self.rendered_fps,
            "planned_m": self.planned_m,
            "covered_m": self.covered_m,
            "coverage": self.coverage,
            "finished": self.finished,
            "drop_off": self.drop_off,
            "log_path": self.log_path,
            "log_bytes": self.log_bytes,
            "log_mb_per_sim_minute": (self.log_bytes / 1e6) / (self.sim_time_s / 60)
            if self.sim_time_s
            else 0.0,
            "advisories": self.advisories,
            "message_counts": self.message_counts,
            "blocked": self.blocked,
            "detours": self.detours,
        }


def log_metadata(config, wall) -> dict[str, str]:
    """The metadata a mission log carries: config, wall provenance, georeference."""
    import json as _json

    from travmap.config import config_to_yaml

    return {
        "config_yaml": config_to_yaml(config),
        "wall_family": wall.family,
        "wall_roughness_class": wall.roughness_class,
        "wall_seed": str(wall.seed),
        "wall_generator": _json.dumps(wall.metadata, default=str),
        "crs": config.georeference.crs,
        "T_geo_map": _json.dumps(config.georeference.transform.tolist()),
    }


def run_mission(
    config,
    log_path=None,
    advise: Callable[[float, np.ndarray], Advisory] | None = None,
    on_frame: Callable | None = None,
    on_tick: Callable[[float, int], bool | None] | None = None,
    wall=None,
    on_message: Callable[[str, float, dict], None] | None = None,
    on_writer: Callable | None = None,
):
    """Simulate the configured mission; optionally record it to an MCAP log.

    advise(t_s, pose) -> Advisory is asked every control tick (the tracker's hook);
    on_frame(frame) gets every camera :class:`travmap.sensing.frame.Frame`;
    on_message(topic, time_s, data) gets every JSON message the log would hold (the
    same dicts), so a live consumer sees exactly what a replay of the log sees;
    on_tick(sim_time_s, frames) reports progress and ends the mission early by returning True;
    on_writer(writer) gets the log writer once it is open (to add channels of its own). Returns a :class:`MissionSummary`.
    """
    import time as _time
    from pathlib import Path

    from travmap.frames import Georeference
    from travmap.io.mcap_log import LogWriter
    from travmap.sensing.frame import Frame
    from travmap.sim import sensors
    from travmap.sim.camera import CameraModel, Open3DRenderer, PyBulletRenderer
    from travmap.sim.surfaces import wall_from_config
    from travmap.sim.world import World

    started = _time.perf_counter()
    sim = config.sim
    wall = wall if wall is not None else wall_from_config(sim.wall)
    path = mission_path(sim.mission)
    margin = config.robot.outer_seal_outer_radius_m + 2 * wall.resolution_m
    inside = wall.contains(path[:, 0], path[:, 1], margin)
    if not inside.all():
        x, y = path[np.argmax(~inside)]
        raise TravmapError(
            f"sim.mission: waypoint ({x:.3f}, {y:.3f}) m puts the seal off the wall (it needs {margin:.3f} m "
            f"inside the wall of size {wall.size_m} m at {wall.origin_m})"
        )
    georef = Georeference.from_config(config.georeference)
    rng = np.random.default_rng([sim.wall.seed, sim.texture_seed, 2024])
    camera = CameraModel(config.camera)
    world = World(wall, config)
    writer = None
    try:
        renderer = (
            Open3DRenderer(wall, camera, sim.render_resolution_m, sim.texture_seed)
            if sim.renderer == "open3d"
            else PyBulletRenderer(world.client, camera)
        )
        yaw0 = math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0])
        world.reset(path[0, 0], path[0, 1], yaw0)
        controller = PathController(
            path,
            sim.mission.speed_m_s,
            sim.mission.slow_speed_m_s,
            sim.mission.goal_tolerance_m,
            advise,
        )
        odometry = sensors.WheelOdometry(sim.sensors, world.planar_pose(), rng)
        if log_path is not None:
            writer = LogWriter(Path(log_path), log_metadata(config, wall))
            if on_writer is not None:
                on_writer(writer)
            writer.write_transform("/tf_static", 0, camera.T_body_cam, "base_link", "camera")
        tick_hz = sim.adhesion_rate_hz
        steps_per_tick = max(int(round(sim.physics_rate_hz / tick_hz)), 1)
        camera_every = max(int(round(tick_hz / config.camera.frame_rate_hz)), 1)
        fix_every = (
            max(int(round(tick_hz / sim.sensors.fix_rate_hz)), 1)
            if sim.sensors.fix_rate_hz > 0
            else 0
        )
        frames, render_time, tick = 0, 0.0, 0
        advisories: dict[str, int] = {}
        last_advisory = AdvisoryKind.NONE
        while True:
            pose = world.planar_pose()
            vx, vy, omega = controller.command(world.time_s, pose, 1.0 / tick_hz)
            advisory = controller.last_advisory
            if advisory.kind != AdvisoryKind.NONE:
                advisories[advisory.kind.value] = advisories.get(advisory.kind.value, 0) + 1
            world.command(vx, vy, omega)
            for _ in range(steps_per_tick):
                world.step()
            tick += 1
            t = world.time_s
            t_ns = int(round(t * 1e9))
            T_mb = world.T_map_body()
            pose = world.planar_pose()
            reading = odometry.update(t, pose)

            def emit(topic: str, data: dict, schema: str, t: float = t, t_ns: int = t_ns) -> None:
                """Log a JSON message and hand it to the live consumer, at this tick's time."""
                if writer is not None:
                    writer.write_json(topic, t_ns, data, schema)
                if on_message is not None:
                    on_message(topic, t, data)

            if writer is not None:
                writer.write_transform("/tf", t_ns, T_mb, "map", "base_link")
                writer.write_pose("/truth/pose", t_ns, T_mb)
            emit("/odometry", reading.__dict__, "travmap.Odometry")
            g = sensors.inclinometer(
                T_mb[:3, :3], world.gravity_map, sim.sensors.inclinometer_noise_deg, rng
            )
            emit("/inclinometer", {"gravity_body": g.tolist()}, "travmap.Inclinometer")
            if advisory.kind != last_advisory:
                emit(
                    "/mission/advisory",
                    {"kind": advisory.kind.value, "reason": advisory.reason},
                    "travmap.Advisory",
                )
            if world.adhesion is not None:
                res = world.adhesion
                measured = sensors.measure_adhesion(
                    res, config.robot, config.adhesion, sim.sensors, rng
                )
                emit("/adhesion/measured", measured.as_dict(), "travmap.AdhesionMeasurement")
                emit(
                    "/truth/adhesion",
                    {
                        "s_a": float(res.s_a[0]),
                        "fz_n": float(res.fz[0]),
                        "x_f_m": float(res.x_f[0]),
                        "y_f_m": float(res.y_f[0]),
                        "drop_off": bool(res.drop_off[0]),
                        "causes": res.cause_names(0),
                        "u_chamber_pa": res.u_chamber[0].tolist(),
                        "flags": {k: bool(v[0]) for k, v in res.flags.items()},
                    },
                    "travmap.AdhesionTruth",
                )
            if fix_every and tick % fix_every == 0:
                fix = sensors.prism_fix(T_mb, georef, sim.sensors, rng)
                emit(
                    "/georeference/fix",
                    {
                        "position_geo_m": fix.tolist(),
                        "sigma_m": sim.sensors.fix_noise_m,
                        "crs": config.georeference.crs,
                    },
                    "travmap.GeoFix",
                )
            last_advisory = advisory.kind
            if tick % camera_every == 0:
                r0 = _time.perf_counter()
                T_mc = T_mb @ camera.T_body_cam
                want_grey = sim.record_stereo
                if want_grey:
                    depth, left = renderer.depth_and_grey(T_mc)
                    right = renderer.grey(T_mc @ camera.T_left_right)
                else:
                    depth, left, right = renderer.depth(T_mc), None, None
                render_time += _time.perf_counter() - r0
                if sim.sensors.depth_noise:
                    noisy = sensors.noisy_depth(depth, camera, rng, config.camera)
                else:
                    noisy = sensors.sensor_depth(depth, config.camera)
                frames += 1
                if writer is not None:
                    writer.write_calibration(
                        "/camera/calibration",
                        t_ns,
                        renderer.intrinsics,
                        camera.width,
                        camera.height,
                        camera.baseline_m,
                    )
                    if sim.record_depth:
                        writer.write_image("/camera/depth", t_ns, noisy)
                    if want_grey:
                        writer.write_image("/camera/left", t_ns, left, "camera")
                        writer.write_image("/camera/right", t_ns, right, "camera_right")
                if on_frame is not None:
                    on_frame(
                        Frame(
                            t,
                            noisy if sim.record_depth else None,
                            left,
                            right,
                            renderer.intrinsics,
                            camera.baseline_m,
                            camera.T_body_cam,
                            T_mb,
                        )
                    )
            if on_tick is not None and on_tick(t, frames):
                break
            if world.drop_off is not None:
                emit("/events/drop_off", world.drop_off.as_dict(), "travmap.DropOff")
                break
            if controller.state.finished or t >= sim.mission.duration_limit_s:
                break
        covered = controller.progress_m(world.planar_pose())
        summary = MissionSummary(
            sim_time_s=world.time_s,
            wall_time_s=_time.perf_counter() - started,
            frames=frames,
            planned_m=controller.planned_length_m,
            covered_m=covered,
            finished=controller.state.finished and not controller.state.blocked,
            blocked=controller.state.blocked,
            detours=controller.state.detours,
            drop_off=world.drop_off.as_dict() if world.drop_off else None,
            render_time_s=render_time,
            advisories=advisories,
            rope_holds=world.rope_holds,
        )
    finally:
        world.close()
        if writer is not None:
            writer.close()
    if writer is not None:
        summary.log_path = str(writer.path)
        summary.log_bytes = writer.path.stat().st_size
        summary.message_counts = dict(writer.counts)
    return summary
