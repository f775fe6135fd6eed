"""A simulated mission: the robot drives the configured route on the simulated wall, its sensors
record, and a consumer (a session, a dataset run) sees every message and camera frame.

One control tick is a row of small steps (:class:`MissionRun`)::

    control (advice -> wheel command -> physics steps) -> sensors (odometry, inclinometer,
      adhesion, fix) -> camera frame (render, noise, log, hand over) -> end?

The order of the steps, and so of every random draw, is fixed: a mission is reproducible
from its config alone. Positions are in the map frame M (m), headings from M +x toward +y (rad).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from travmap.adhesion.advisory import Advisory, AdvisoryKind
from travmap.errors import TravmapError
from travmap.io import topics
from travmap.route import mission_path
from travmap.sensing.camera import CameraModel
from travmap.sensing.frame import Frame
from travmap.sim import sensors
from travmap.sim.controller import PathController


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
    released_at_s: float | None = 0.0  # when the rope let go at the start (None: never)
    frames_by_camera: dict[str, int] | None = None  # frames rendered, by camera name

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
            "frames_by_camera": self.frames_by_camera,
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
            "released_at_s": self.released_at_s,
            "rope_holds": self.rope_holds,
        }


def log_metadata(config, wall) -> dict[str, str]:
    """The metadata a mission log carries: config, wall provenance, georeference."""
    import json

    from travmap.config import config_to_yaml

    return {
        "config_yaml": config_to_yaml(config),
        "wall_family": wall.family,
        "wall_roughness_class": wall.roughness_class,
        "wall_seed": str(wall.seed),
        "wall_generator": json.dumps(wall.metadata, default=str),
        "crs": config.georeference.crs,
        "T_geo_map": json.dumps(config.georeference.transform.tolist()),
    }


def check_route_on_wall(path: np.ndarray, wall, seal_radius_m: float, what: str) -> None:
    """Raise a TravmapError naming ``what`` when a waypoint (x, y) puts the seal off the wall."""
    from travmap.adhesion.physics import seal_margin_m, seal_on_wall

    inside = seal_on_wall(path, wall.origin_m, wall.size_m, wall.resolution_m, seal_radius_m)
    if not inside.all():
        x, y = path[np.argmax(~inside)]
        raise TravmapError(
            f"{what}: waypoint ({x:.3f}, {y:.3f}) m puts the seal off the wall (it needs "
            f"{seal_margin_m(seal_radius_m, wall.resolution_m):.3f} m inside the wall of size "
            f"{wall.size_m} m at {wall.origin_m})"
        )


@dataclass
class MissionHooks:
    """What a consumer of a simulated mission hands in (every hook is optional).

    advise(t_s, pose) -> Advisory is asked every control tick (the session's advice);
    on_frame(frame) gets every camera :class:`travmap.sensing.frame.Frame`;
    on_message(topic, time_s, data) gets every JSON message the log would hold (the same dicts),
    so a live consumer sees exactly what a replay of the log sees;
    on_tick(sim_time_s, frames) reports progress and ends the mission early by returning True;
    on_writer(writer) gets the log writer once it is open (to add channels of its own).
    """

    advise: Callable[[float, np.ndarray], Advisory] | None = None
    on_frame: Callable | None = None
    on_tick: Callable[[float, int], bool | None] | None = None
    on_message: Callable[[str, float, dict], None] | None = None
    on_writer: Callable | None = None


@dataclass
class SimCamera:
    """One simulated camera: its model (with its config), renderer, noise stream, log topics and
    the control ticks between its frames (set from its frame rate)."""

    model: CameraModel
    renderer: object
    rng: np.random.Generator
    topics: topics.CameraTopics
    every: int = 1


class MissionRun:
    """One simulated mission in progress: world, renderer, sensors, controller and log writer.

    Built from the config's ``mission`` (the route and speeds), ``sim`` (wall, rates, noise),
    ``camera``, ``robot``, ``adhesion`` and ``georeference`` sections. :meth:`tick` advances one
    control period; :meth:`summary` says what happened; :meth:`close` releases the simulator.
    """

    def __init__(self, config, wall, log_path: Path | None, hooks: MissionHooks):
        from travmap.frames import Georeference
        from travmap.io.mcap_log import LogWriter
        from travmap.sim.world import World

        self.started_s = time.perf_counter()
        self.config, self.sim, self.wall, self.hooks = config, config.sim, wall, hooks
        path = mission_path(config.mission)
        check_route_on_wall(path, wall, config.robot.outer_seal_outer_radius_m, "mission")
        self.georef = Georeference.from_config(config.georeference)
        self.rng = np.random.default_rng([self.sim.wall.seed, self.sim.texture_seed, 2024])
        # the pump's flow meter has a stream of its own: adding a sensor changes no other's noise
        self.flow_rng = np.random.default_rng([self.sim.wall.seed, self.sim.texture_seed, 2025])
        self.world = World(wall, config)
        self.writer = None
        try:
            self.cameras = self._build_cameras(config)
            m = config.mission
            yaw0 = math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0])
            x0, y0 = path[0] + np.asarray(m.start_offset_m, dtype=float)
            self.world.reset(x0, y0, yaw0 + math.radians(m.start_yaw_offset_deg))
            # on the rope until the release check lets go (see MissionConfig.release_check_s)
            self.released_at_s: float | None = None
            if m.release_check_s > 0:
                self.world.hold_on_rope()
            else:
                self.released_at_s = 0.0
            self.controller = PathController(
                path,
                m.speed_m_s,
                m.slow_speed_m_s,
                m.goal_tolerance_m,
                hooks.advise,
                hold_limit_s=m.hold_limit_s,
            )
            self.odometry = sensors.WheelOdometry(
                self.sim.sensors, self.world.planar_pose(), self.rng
            )
            if log_path is not None:
                self.writer = LogWriter(
                    Path(log_path),
                    log_metadata(config, wall),
                    epoch_ns=round(self.sim.log_start_utc.timestamp() * 1e9),
                )
                if hooks.on_writer is not None:
                    hooks.on_writer(self.writer)
                for cam in self.cameras:
                    self.writer.write_transform(
                        topics.TF_STATIC,
                        0,
                        cam.model.T_body_cam,
                        topics.BODY_FRAME,
                        cam.topics.frame_id,
                    )
                self.writer.write_transform(
                    topics.TF_STATIC,
                    0,
                    config.georeference.transform,
                    topics.GEO_FRAME,
                    topics.MAP_FRAME,
                )
        except BaseException:
            self.close()
            raise
        self.tick_hz = self.sim.adhesion_rate_hz
        self.steps_per_tick = max(int(round(self.sim.physics_rate_hz / self.tick_hz)), 1)
        for cam in self.cameras:
            cam.every = max(int(round(self.tick_hz / cam.model.config.frame_rate_hz)), 1)
        fix_hz = self.sim.sensors.fix_rate_hz
        self.fix_every = max(int(round(self.tick_hz / fix_hz)), 1) if fix_hz > 0 else 0
        self.frames, self.render_time_s, self.ticks = 0, 0.0, 0
        self.frames_by_camera = {cam.model.name: 0 for cam in self.cameras}
        self.advisories: dict[str, int] = {}

    # ------------------------------------------------------------------ one tick

    def tick(self) -> bool:
        """One control period: control, sensors, camera; True when the mission has ended."""
        advisory = self.control()
        t = self.world.time_s
        T_mb = self.world.T_map_body()
        self.log_pose(t, T_mb)
        self.emit_sensors(t, T_mb, advisory)
        for cam in self.cameras:
            if self.ticks % cam.every == 0:
                self.camera_frame(t, T_mb, cam)
        return self.ended(t)

    def _build_cameras(self, config) -> list[SimCamera]:
        """One :class:`SimCamera` per configured camera; open3d renderers share one wall mesh.
        The first camera draws its noise from the mission's stream (as with one camera), every
        other from a stream of its own: adding a camera changes no other sensor's noise."""
        from travmap.sim.camera import Open3DRenderer, PyBulletRenderer

        out, mesh = [], None
        for i, cam_config in enumerate(config.cameras):
            model = CameraModel(cam_config)
            if self.sim.renderer == "open3d":
                if mesh is None:
                    mesh = Open3DRenderer(
                        self.wall, model, self.sim.render_resolution_m, self.sim.texture_seed
                    )
                renderer = mesh.for_camera(model)
            else:
                renderer = PyBulletRenderer(self.world.client, model)
            rng = (
                self.rng
                if i == 0
                else np.random.default_rng([self.sim.wall.seed, self.sim.texture_seed, 2026, i])
            )
            out.append(SimCamera(model, renderer, rng, topics.camera_topics(model.name, i == 0)))
        return out

    def control(self) -> Advisory:
        """Ask the controller (and through it the advice) for a command; step the physics."""
        pose = self.world.planar_pose()
        t = self.world.time_s
        vx, vy, omega = self.controller.command(t, pose, 1.0 / self.tick_hz)
        advisory = self.controller.last_advisory
        if self.released_at_s is None:
            # on the rope: let go once the check is done and the advice is not a stop (a STOP
            # held for hold_limit_s ends the mission there, still on the rope)
            if t >= self.config.mission.release_check_s and advisory.kind != AdvisoryKind.STOP:
                self.world.release_rope()
                self.released_at_s = t
            else:
                vx = vy = omega = 0.0
        if advisory.kind != AdvisoryKind.NONE:
            self.advisories[advisory.kind.value] = self.advisories.get(advisory.kind.value, 0) + 1
        self.world.command(vx, vy, omega)
        for _ in range(self.steps_per_tick):
            self.world.step()
        self.ticks += 1
        return advisory

    def emit(self, topic: str, data: dict, t: float) -> None:
        """Log a JSON message and hand it to the live consumer."""
        if self.writer is not None:
            self.writer.write_json(topic, int(round(t * 1e9)), data, topics.SCHEMAS[topic])
        if self.hooks.on_message is not None:
            self.hooks.on_message(topic, t, data)

    def log_pose(self, t: float, T_mb: np.ndarray) -> None:
        if self.writer is not None:
            t_ns = int(round(t * 1e9))
            self.writer.write_pose(topics.TRUTH_POSE, t_ns, T_mb, topics.MAP_FRAME)

    def emit_sensors(self, t: float, T_mb: np.ndarray, advisory: Advisory) -> None:
        """Odometry, inclinometer, adhesion (measured and true), a fix; counts the advisories obeyed."""
        noise = self.sim.sensors
        reading = self.odometry.update(t, self.world.planar_pose())
        self.emit(topics.ODOMETRY, reading.__dict__, t)
        g = sensors.inclinometer(
            T_mb[:3, :3], self.world.gravity_map, noise.inclinometer_noise_deg, self.rng
        )
        self.emit(topics.INCLINOMETER, {"gravity_body": g.tolist()}, t)
        if self.world.adhesion is not None:
            res = self.world.adhesion
            measured = sensors.measure_adhesion(
                res, self.config.robot, self.config.adhesion, noise, self.rng, self.flow_rng
            )
            self.emit(topics.ADHESION_MEASURED, measured.as_dict(), t)
            self.emit(topics.TRUTH_ADHESION, topics.adhesion_truth_message(res), t)
        if self.fix_every and self.ticks % self.fix_every == 0:
            fix = sensors.prism_fix(
                T_mb, self.georef, self.config.robot.prism_offset_m, noise, self.rng
            )
            self.emit(
                topics.GEO_FIX,
                {
                    "position_geo_m": fix.tolist(),
                    "sigma_m": noise.fix_noise_m,
                    "crs": self.config.georeference.crs,
                },
                t,
            )

    def camera_frame(self, t: float, T_mb: np.ndarray, cam: SimCamera) -> None:
        """Render a camera at the true pose, add the sensor noise, log it on the camera's topics
        and hand it over (Frame.camera: None for the first camera, as a replay of the log has
        it: the first camera's topics do not carry its name)."""
        sim, camera, renderer, names = self.sim, cam.model, cam.renderer, cam.topics
        r0 = time.perf_counter()
        T_mc = T_mb @ camera.T_body_cam
        if sim.record_stereo:
            depth, left = renderer.depth_and_grey(T_mc)
            right = renderer.grey(T_mc @ camera.T_left_right)
        else:
            depth, left, right = renderer.depth(T_mc), None, None
        self.render_time_s += time.perf_counter() - r0
        if sim.sensors.depth_noise:
            noisy = sensors.noisy_depth(depth, camera, cam.rng, camera.config)
        else:
            noisy = sensors.sensor_depth(depth, camera.config)
        self.frames += 1
        self.frames_by_camera[camera.name] += 1
        if self.writer is not None:
            t_ns = int(round(t * 1e9))
            K, w, h = renderer.intrinsics, camera.width, camera.height
            self.writer.write_calibration(names.calibration, t_ns, K, w, h,
                                          frame_id=names.frame_id)  # fmt: skip
            self.writer.write_calibration(
                names.right_calibration, t_ns, K, w, h, camera.baseline_m, frame_id=names.frame_id
            )
            if sim.record_depth:
                self.writer.write_image(names.depth, t_ns, noisy, names.frame_id)
            if sim.record_stereo:
                self.writer.write_image(names.left, t_ns, left, names.frame_id)
                self.writer.write_image(names.right, t_ns, right, f"{names.frame_id}_right")
        if self.hooks.on_frame is not None:
            self.hooks.on_frame(
                Frame(
                    t,
                    noisy if sim.record_depth else None,
                    left,
                    right,
                    renderer.intrinsics,
                    camera.baseline_m,
                    camera.T_body_cam,
                    T_mb,
                    camera=None if cam is self.cameras[0] else camera.name,
                )
            )

    def ended(self, t: float) -> bool:
        """The consumer stopped it, the robot dropped off, the route is done or time is up."""
        if self.hooks.on_tick is not None and self.hooks.on_tick(t, self.frames):
            return True
        if self.world.drop_off is not None:
            self.emit(topics.DROP_OFF, self.world.drop_off.as_dict(), t)
            return True
        return self.controller.state.finished or t >= self.config.mission.duration_limit_s

    # ------------------------------------------------------------------ the end

    def summary(self) -> MissionSummary:
        st = self.controller.state
        world = self.world
        return MissionSummary(
            sim_time_s=world.time_s,
            wall_time_s=time.perf_counter() - self.started_s,
            frames=self.frames,
            frames_by_camera=dict(self.frames_by_camera),
            planned_m=self.controller.planned_length_m,
            covered_m=self.controller.progress_m(world.planar_pose()),
            finished=st.finished and not st.blocked,
            blocked=st.blocked,
            detours=st.detours,
            drop_off=world.drop_off.as_dict() if world.drop_off else None,
            render_time_s=self.render_time_s,
            advisories=self.advisories,
            rope_holds=world.rope_holds,
            released_at_s=self.released_at_s,
        )

    def close(self) -> None:
        self.world.close()
        if self.writer is not None:
            self.writer.close()


def run_mission(config, log_path=None, wall=None, hooks: MissionHooks | None = None, **hook_fns):
    """Simulate the configured mission; optionally record it to an MCAP log.

    ``hooks`` (or the same as keywords: advise, on_frame, on_tick, on_message, on_writer) are
    described in :class:`MissionHooks`. Returns a :class:`MissionSummary`.
    """
    from travmap.sim.surfaces import wall_from_config

    hooks = hooks if hooks is not None else MissionHooks(**hook_fns)
    wall = wall if wall is not None else wall_from_config(config.sim.wall)
    run = MissionRun(config, wall, log_path, hooks)
    try:
        while not run.tick():
            pass
        summary = run.summary()
    finally:
        run.close()
    if run.writer is not None:
        summary.log_path = str(run.writer.path)
        summary.log_bytes = run.writer.path.stat().st_size
        summary.message_counts = dict(run.writer.counts)
    return summary
