"""A mapping session: source -> mapping -> features ahead -> calibrated S_A -> grid -> tracker -> outputs.

One :class:`Session` is built from one :class:`travmap.config.Config`. The live
simulator (:meth:`Session.run_sim`) and a recorded log (:meth:`Session.replay`)
feed it through the same two entry points, :meth:`on_message` and
:meth:`on_frame`, in the same order, so a replay reproduces a run bit for bit.
Per camera frame the pipeline is a row of small steps::

    fuse the frame -> pick the corridor cells ahead -> ring features -> predict S_A
      -> publish the grid -> advise

and per adhesion measurement: predict the tracker, fuse the map's prior for the
region under the seal, fuse the measurement, advise.
"""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from travmap import __version__, polyline
from travmap.adhesion.advisory import Advisory, AdvisoryKind
from travmap.adhesion.score import AdhesionClass
from travmap.adhesion.tracker import AdhesionTracker
from travmap.config import Config, config_to_yaml
from travmap.dataset import FEATURE_COLUMNS
from travmap.errors import TravmapError
from travmap.frames import Georeference, angle_difference_rad
from travmap.io.files import atomic_write_bytes, atomic_write_text, make_output_dir
from travmap.mapping.mapper import Mapper
from travmap.mapping.tiles import TiledElevationMap
from travmap.route import mission_path
from travmap.surface.features import feature_grid
from travmap.surface.masks import kernel_from_config
from travmap.traversability import GridPublisher, TraversabilityGrid

OWN_TOPIC_PREFIX = "/travmap/"
# Memory bounds of a long session (the log holds everything): the timeline is thinned past this many
# entries, the advisories list keeps the latest changes.
TIMELINE_MAX_ENTRIES = 20_000
SNAPSHOT_MAX_CELLS = 1_000_000  # map snapshots in the log are decimated beyond this
ADVISORIES_KEPT = 2_000
TOPIC_MEASURED = "/adhesion/measured"
TOPIC_TRUTH = "/truth/adhesion"
TOPIC_DROPOFF = "/events/drop_off"
# Detour geometry along the route (m): the longest hazard stretch one detour passes, how far
# before its first flagged cell the detour leaves the route, how far past its last one it
# turns back, and where it rejoins the route after that.
DETOUR_HAZARD_SPAN_M = 0.8
DETOUR_RUN_IN_M = 0.1
DETOUR_RUN_OUT_M = 0.35
DETOUR_REJOIN_M = 0.25
# Looking around before giving up at a hazard: turn this far left and right of the path (the camera
# looks along the body x axis), hold each heading for LOOK_FRAMES camera frames.
LOOK_ANGLE_RAD = math.radians(90.0)  # sideways: the wall beside the robot, where a detour starts
LOOK_TOLERANCE_RAD = math.radians(3.0)
LOOK_FRAMES = 2
LOOK_AGAIN_AFTER_M = 0.1


def resolve_model_path(path: Path) -> Path:
    """A relative model path: the working directory first, then the travmap source tree."""
    if path.is_absolute() or path.exists():
        return path
    in_tree = Path(__file__).resolve().parents[1] / path
    return in_tree if in_tree.exists() else path


def load_predictor(config: Config):
    """The deployed predictor of the configured model file, checked against this travmap's features."""
    from travmap.adhesion.models import check_features, load_model

    path = resolve_model_path(Path(config.model.path))
    bundle, meta = load_model(path)
    check_features(meta, FEATURE_COLUMNS)
    if "deployed" not in bundle:
        raise TravmapError(f"{path}: the model file has no deployed predictor")
    predictor = bundle["deployed"]
    level = config.model.confidence_level
    if not np.isclose(predictor.levels_, level).any():
        levels = ", ".join(f"{c:g}" for c in predictor.levels_)
        raise TravmapError(
            f"model.confidence_level: {level:g} is not calibrated in {path} (it has {levels})"
        )
    predictor.set_params(
        confidence_level=level,
        dropoff_probability=config.model.dropoff_probability,
        safe_max=config.adhesion.score_safe_max,
        dropoff_above=config.adhesion.score_dropoff_above,
    )
    return predictor, meta, path


@dataclass
class LookAround:
    """A look-around in progress: the headings still to face (rad, map frame, in order) and the
    frame count at which the robot began facing the first of them (None while it still turns)."""

    headings_rad: list[float]
    facing_since_frame: int | None = None

    def heading(self, yaw_rad: float, frame: int) -> float | None:
        """The heading to turn to at ``frame`` with the robot at ``yaw_rad``; each is held for
        LOOK_FRAMES frames once faced (within LOOK_TOLERANCE_RAD); None when all have been."""
        if abs(angle_difference_rad(yaw_rad, self.headings_rad[0])) <= LOOK_TOLERANCE_RAD:
            if self.facing_since_frame is None:
                self.facing_since_frame = frame
            elif frame - self.facing_since_frame >= LOOK_FRAMES:
                self.headings_rad.pop(0)
                self.facing_since_frame = None
                if not self.headings_rad:
                    return None
        return self.headings_rad[0]


@dataclass
class SessionStats:
    frames: int = 0
    predictions: int = 0
    cells_predicted: int = 0
    measurements: int = 0
    timings_s: dict[str, float] = field(default_factory=dict)

    def add_time(self, stage: str, seconds: float) -> None:
        self.timings_s[stage] = self.timings_s.get(stage, 0.0) + seconds


class Session:
    """The pipeline of one config; feed it with :meth:`on_message` and :meth:`on_frame`."""

    def __init__(self, config: Config, predictor=None):
        self.config = config
        self.mapper = Mapper(config)
        if predictor is None:
            predictor, self.model_meta, self.model_path = load_predictor(config)
        else:
            self.model_meta, self.model_path = {}, None
        self.predictor = predictor
        self.geo = Georeference.from_config(config.georeference)
        self.inclination_deg = math.degrees(self.geo.inclination_rad)
        self.path = mission_path(config.mission)
        self.route = self.path.copy()  # the path being driven: the plan with its detours
        self._pending_detour: Advisory | None = None
        self._look: LookAround | None = None
        self._looked_at_m: float | None = None  # where on the route the robot last looked around
        stride = config.features.stride_cells
        m = config.map
        self.stride = stride
        self.grid_resolution_m = m.resolution_m * stride
        ny, nx = m.shape
        self.grid_shape = (ny // stride, nx // stride)
        self.grid_origin_m = tuple(m.origin_m)
        self.layers = {
            name: np.full(self.grid_shape, np.nan, dtype=np.float32)
            for name in ("s_a", "s_a_lo", "s_a_hi", "p_dropoff")
        }
        self.kernel = kernel_from_config(config.features, config.robot, m.resolution_m)
        self._feature_threads = config.features.threads or _cpu_cores()
        self.publisher = GridPublisher()
        self.tracker = AdhesionTracker(
            config.tracker, config.adhesion.score_safe_max, config.adhesion.score_dropoff_above
        )
        self.stats = SessionStats()
        self.timeline: list[
            dict
        ] = []  # thinned past TIMELINE_MAX_ENTRIES; the log keeps every entry
        self.along_path = AlongPathError()  # predicted against actual S_A over every measurement
        self.advisories: list[dict] = []  # the latest ADVISORIES_KEPT changes; counted all along
        self.advisory_counts: dict[str, int] = {}
        self.drop_offs: list[dict] = []
        self._advisory = Advisory()
        self._writer = None
        self._last_snapshot_s = -math.inf
        self._pose: np.ndarray | None = None
        self._truth: dict | None = None
        from scipy.stats import norm

        self._z = float(norm.ppf(0.5 + config.model.confidence_level / 2))
        self.publish_grid(0.0)

    # ----------------------------------------------------------------- inputs

    def on_message(self, topic: str, time_s: float, data: dict) -> None:
        """A JSON message of the source (the same dicts a log holds); the session's own are ignored."""
        if topic.startswith(OWN_TOPIC_PREFIX):
            return
        self.mapper.handle(topic, time_s, data)
        if topic == TOPIC_TRUTH:
            self._truth = data
        elif topic == TOPIC_MEASURED:
            self.on_measurement(time_s, float(data.get("s_a", float("nan"))))
        elif topic == TOPIC_DROPOFF:
            self.drop_offs.append({"time_s": time_s, **data})

    def on_frame(self, frame) -> None:
        """A camera frame: the per-frame row of steps."""
        t0 = time.perf_counter()
        self.mapper.on_frame(frame)
        self.stats.add_time("mapping", time.perf_counter() - t0)
        self.stats.frames += 1
        pose = self.estimated_pose()
        if pose is None:
            return
        cells = self.corridor_cells(pose)
        self.predict_cells(cells)
        grid = self.publish_grid(frame.time_s)
        self.update_advisory(frame.time_s, pose, grid)
        self.log_snapshot(frame.time_s, grid)

    # ----------------------------------------------------------------- steps

    def estimated_pose(self) -> np.ndarray | None:
        """(x, y, yaw) of the smoothed body pose in the map frame, or None before the first pose."""
        current = self.mapper.current_pose()
        if current is None:
            return None
        T = current[0]
        return np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])

    def corridor_cells(self, pose: np.ndarray) -> np.ndarray:
        """Grid cells [row, col] (N, 2) within corridor_width_m/2 of the planned path, from the
        robot's progress to predict_ahead_m ahead."""
        s0 = polyline.progress(self.route, pose[:2])
        res = self.grid_resolution_m
        centre, heading = polyline.points_between(
            self.route, s0, s0 + self.config.session.predict_ahead_m, res
        )
        half = self.config.session.corridor_width_m / 2
        offsets = np.arange(-half, half + 1e-9, res)
        normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
        points = (centre[:, None, :] + offsets[None, :, None] * normal[:, None, :]).reshape(-1, 2)
        rows = np.floor((points[:, 1] - self.grid_origin_m[1]) / res).astype(np.int64)
        cols = np.floor((points[:, 0] - self.grid_origin_m[0]) / res).astype(np.int64)
        inside = (
            (rows >= 0) & (rows < self.grid_shape[0]) & (cols >= 0) & (cols < self.grid_shape[1])
        )
        return np.unique(np.stack([rows[inside], cols[inside]], axis=1), axis=0)

    def predict_cells(self, cells: np.ndarray) -> None:
        """Ring features on the current map at the cells' centres, then S_A, interval, P(drop-off)."""
        if len(cells) == 0 or self.mapper.stats.frames == 0:
            return
        t0 = time.perf_counter()
        m = self.mapper.map
        map_cells = cells * self.stride + self.stride // 2
        map_cells = np.minimum(map_cells, np.array(m.shape) - 1)
        # only the part of the map the masks reach (a tiled map reads it from its tiles)
        reach = np.array(self.kernel.shape) // 2 + 1
        (r0, c0), (r1, c1) = map_cells.min(axis=0) - reach, map_cells.max(axis=0) + reach + 1
        r0, c0 = max(int(r0), 0), max(int(c0), 0)
        r1, c1 = min(int(r1), m.shape[0]), min(int(c1), m.shape[1])
        grid = feature_grid(
            m.read("elevation", r0, r1, c0, c1),
            self.config.map.resolution_m,
            self.kernel,
            map_cells - np.array([r0, c0]),
            level=self.config.features.level,
            min_coverage=self.config.features.min_coverage,
            chunk_centers=self.config.features.chunk_centers,
            threads=self._feature_threads,
        )
        X = np.column_stack(
            [grid.values, np.degrees(grid.slope_rad), np.full(len(cells), self.inclination_deg)]
        )
        t1 = time.perf_counter()
        self.stats.add_time("features", t1 - t0)
        prediction = self.predictor.predict_full(X, self.config.model.predict_chunk_rows)
        self.stats.add_time("prediction", time.perf_counter() - t1)
        r, c = cells[:, 0], cells[:, 1]
        self.layers["s_a"][r, c] = prediction.s_a
        self.layers["s_a_lo"][r, c] = prediction.lo
        self.layers["s_a_hi"][r, c] = prediction.hi
        self.layers["p_dropoff"][r, c] = prediction.p_dropoff
        self.stats.predictions += 1
        self.stats.cells_predicted += len(cells)

    def publish_grid(self, time_s: float) -> TraversabilityGrid:
        a = self.config.adhesion
        grid = TraversabilityGrid.from_layers(
            self.grid_resolution_m,
            self.grid_origin_m,
            self.layers["s_a"],
            self.layers["s_a_lo"],
            self.layers["s_a_hi"],
            self.layers["p_dropoff"],
            time_s=time_s,
            crs=self.config.georeference.crs,
            T_geo_map=self.config.georeference.transform,
            p_dropoff_max=self.config.model.dropoff_probability,
            safe_max=a.score_safe_max,
            dropoff_above=a.score_dropoff_above,
        )
        return self.publisher.publish(grid)

    def ahead(self, pose: np.ndarray, grid: TraversabilityGrid) -> tuple[float, float, bool]:
        """Largest P(drop-off) and S_A on the planned path within lookahead_m, and whether all is known."""
        s0 = polyline.progress(self.route, pose[:2])
        points, _ = polyline.points_between(
            self.route, s0, s0 + self.config.tracker.lookahead_m, grid.resolution_m
        )
        answers = grid.query_points(points)
        known = bool(answers.known.all())
        p = float(np.nanmax(answers.p_dropoff)) if answers.known.any() else float("nan")
        s = float(np.nanmax(answers.s_a)) if answers.known.any() else float("nan")
        return p, s, known

    def on_measurement(self, time_s: float, s_a_measured: float) -> None:
        """An on-board adhesion measurement: tracker predict, map prior, measurement, advisory."""
        self.stats.measurements += 1
        pose = self.estimated_pose()
        grid = self.publisher.snapshot()
        self.tracker.predict(time_s)
        prior = float("nan")
        if pose is not None:
            here = grid.query_points(pose[None, :2])
            if here.known[0]:
                prior = float(here.s_a[0])
                sigma = float(here.s_a_hi[0] - here.s_a_lo[0]) / (2 * self._z)
                self.tracker.apply_prior(prior, sigma)
        self.tracker.apply_measurement(s_a_measured)
        if pose is not None:
            self.update_advisory(time_s, pose, grid)
        state = self.tracker.state()
        truth = self._truth or {}
        entry = {
            **state.as_dict(),
            "predicted_s_a": prior,
            "true_s_a": truth.get("s_a"),
            "x_m": None if pose is None else float(pose[0]),
            "y_m": None if pose is None else float(pose[1]),
        }
        self.timeline.append(entry)
        if len(self.timeline) > TIMELINE_MAX_ENTRIES:
            half = (
                len(self.timeline) // 2
            )  # every other one of the older half: the whole run, coarser
            self.timeline[:half] = self.timeline[:half:2]
        self.along_path.add(prior, truth.get("s_a"))
        self._log_json("/travmap/tracker", time_s, entry)

    def update_advisory(self, time_s: float, pose: np.ndarray, grid: TraversabilityGrid) -> None:
        p, s, known = self.ahead(pose, grid)
        kind, reason = self.tracker.advise(p, s, known)
        detour = look_yaw = None
        if kind == "evade":
            detour, distance = self.plan_detour(pose, grid)
            if detour is not None:
                self._look = None
            if (
                detour is None
                and distance > self.config.tracker.stop_distance_m
                and self._look is None  # a look-around once begun is finished
            ):
                kind = "slow_down"
                reason += f"; no safe detour mapped yet, the hazard is {distance:.2f} m ahead"
            elif detour is not None:
                reason += f"; detour {len(detour)} waypoints, {detour[0][2]:+.2f} m aside"
                points = [d[:2] for d in detour]
                self._pending_detour = Advisory(AdvisoryKind.EVADE, reason, tuple(points))
                s_resume = polyline.progress(self.route, np.asarray(points[-1]))
                rest = polyline.after(self.route, s_resume)
                self.route = np.vstack([pose[None, :2], np.asarray(points), rest])
            else:
                look_yaw = self._look_around(pose)
                if look_yaw is not None:
                    kind = "look"
                    reason += "; no safe detour mapped yet: turning to map beside the path"
                else:
                    reason += "; no safe detour in the mapped corridor: stopping here"
        if kind != self._advisory.kind.value:
            entry = {
                "time_s": time_s,
                "kind": kind,
                "reason": reason,
                "x_m": float(pose[0]),
                "y_m": float(pose[1]),
            }
            self.advisories.append(entry)
            self.advisory_counts[kind] = self.advisory_counts.get(kind, 0) + 1
            if len(self.advisories) > ADVISORIES_KEPT:
                del self.advisories[: len(self.advisories) - ADVISORIES_KEPT]
            self._log_json("/travmap/advisory", time_s, entry, "travmap.Advisory")
        self._advisory = Advisory(
            AdvisoryKind(kind), reason, look_yaw_rad=look_yaw if kind == "look" else None
        )

    def _look_around(self, pose: np.ndarray) -> float | None:
        """Before giving up at a hazard with no mapped detour: the heading to turn to next (left of
        the path, right of it, back along it, each held for LOOK_FRAMES frames), or None once the
        robot has looked from here (then it stops)."""
        s0 = polyline.progress(self.route, pose[:2])
        if self._look is None:
            if self._looked_at_m is not None and abs(s0 - self._looked_at_m) < LOOK_AGAIN_AFTER_M:
                return None
            _, heading = polyline.points_at(self.route, [s0])
            h = float(heading[0])
            self._look = LookAround([h + LOOK_ANGLE_RAD, h - LOOK_ANGLE_RAD, h])
        target = self._look.heading(float(pose[2]), self.stats.frames)
        if target is None:
            self._look, self._looked_at_m = None, s0
        return target

    def advise(self, t_s: float, pose: np.ndarray) -> Advisory:
        """The mission controller's hook: the current advisory (a detour is handed over once)."""
        if self._pending_detour is not None:
            detour, self._pending_detour = self._pending_detour, None
            self._advisory = Advisory(AdvisoryKind.SLOW_DOWN, "following a detour")
            return detour
        return self._advisory

    def plan_detour(self, pose: np.ndarray, grid: TraversabilityGrid):
        """(waypoints [(x, y, offset)] around the drop-off cells ahead on the route, through known,
        traversable cells at the smallest lateral offset that works, or None; and the distance
        along the route to the first drop-off cell (m, inf when there is none))."""
        res = grid.resolution_m
        thr = self.config.tracker.stop_p_dropoff
        s0 = polyline.progress(self.route, pose[:2])
        pts, _ = polyline.points_between(
            self.route, s0, s0 + self.config.tracker.lookahead_m + DETOUR_HAZARD_SPAN_M, res
        )
        answers = grid.query_points(pts)
        bad = np.flatnonzero(answers.known & (answers.p_dropoff > thr))
        if len(bad) == 0:
            return None, math.inf
        distance = float(bad[0] * res)
        s_bad0 = s0 + bad[0] * res
        s_bad1 = s0 + bad[bad * res <= bad[0] * res + DETOUR_HAZARD_SPAN_M].max() * res
        total = polyline.length(self.route)
        s_a = max(s0 + 0.05, s_bad0 - DETOUR_RUN_IN_M)
        s_b = min(s_bad1 + DETOUR_RUN_OUT_M, total)
        s_r = min(s_b + DETOUR_REJOIN_M, total)
        margin = self.config.robot.outer_seal_outer_radius_m + 0.05
        m = self.mapper.map
        lo = np.array(m.origin_m) + margin
        hi = np.array(m.origin_m) + np.array(m.size_m) - margin
        (pa, pb, pr), heading = polyline.points_at(self.route, [s_a, s_b, s_r])
        na = np.array([-np.sin(heading[0]), np.cos(heading[0])])
        nb = np.array([-np.sin(heading[1]), np.cos(heading[1])])
        # Offsets every 0.1 m, nearest first, within the corridor (nothing beyond it is predicted).
        steps = np.arange(0.1, self.config.session.corridor_width_m / 2 + 1e-9, 0.1)
        for d in np.column_stack([steps, -steps]).ravel():
            a, b = pa + d * na, pb + d * nb
            legs = np.array([pose[:2], a, b, pr])
            if np.any(legs[1:] < lo) or np.any(legs[1:] > hi):
                continue
            samples, _ = polyline.points_between(legs, 0.0, polyline.length(legs), res)
            q = grid.query_points(samples[1:])
            # Mapped and safe within the lookahead; beyond it, nothing known to be unsafe (the rest
            # is checked as the robot gets there, as on the planned path: unknown slows it down).
            near = np.arange(1, len(samples)) * res <= self.config.tracker.lookahead_m
            safe = q.known & (q.p_dropoff <= thr)
            if np.all(safe[near]) and not np.any(q.known[~near] & (q.p_dropoff[~near] > thr)):
                return [(*a, float(d)), (*b, float(d)), (*pr, 0.0)], distance
        return None, distance

    # ----------------------------------------------------------------- log channels

    def attach_writer(self, writer) -> None:
        self._writer = writer

    def _log_json(
        self, topic: str, time_s: float, data: dict, schema: str = "travmap.Json"
    ) -> None:
        if self._writer is not None:
            self._writer.write_json(topic, int(round(time_s * 1e9)), _json_safe(data), schema)

    def log_snapshot(self, time_s: float, grid: TraversabilityGrid) -> None:
        if self._writer is None:
            return
        t_ns = int(round(time_s * 1e9))
        self._writer.write_json(
            "/travmap/prediction",
            t_ns,
            {"grid_version": grid.version, "cells_known": int(grid.layers["known"].sum())},
        )
        if time_s - self._last_snapshot_s >= self.config.session.snapshot_every_s:
            self._last_snapshot_s = time_s
            self._writer.write_grid(
                "/travmap/grid",
                t_ns,
                {k: grid.layers[k] for k in ("s_a", "s_a_lo", "s_a_hi", "p_dropoff")},
                grid.resolution_m,
                grid.origin_m,
            )
            m = self.mapper.map
            elevation, step = m.overview("elevation", SNAPSHOT_MAX_CELLS)
            variance, _ = m.overview("variance", SNAPSHOT_MAX_CELLS)
            self._writer.write_grid(
                "/travmap/elevation",
                t_ns,
                {"elevation": elevation, "sigma": np.sqrt(variance)},
                m.resolution_m * step,
                m.origin_m,
            )

    # ----------------------------------------------------------------- sources

    def run_sim(self, log_path: Path | None, on_tick=None, wall=None):
        """Drive the live simulator; the mission controller obeys the session's advisories."""
        from travmap.sim.mission import run_mission

        return run_mission(
            self.config,
            log_path,
            advise=self.advise if self.config.session.advisories else None,
            on_frame=self.on_frame,
            on_tick=on_tick,
            wall=wall,
            on_message=self.on_message,
            on_writer=self.attach_writer,
        )

    def replay(self, reader, on_frame_done=None) -> int:
        """Feed a recorded log through the same entry points; returns the number of frames."""
        from travmap.sources import replay_log

        def frame(f):
            self.on_frame(f)
            if on_frame_done is not None:
                on_frame_done(f.time_s)

        return replay_log(reader, self.on_message, frame)


# ----------------------------------------------------------------------------- outputs


def write_outputs(session: Session, out_dir: Path, summary: dict, truth_wall=None) -> dict:
    """Final map and grid (native + GeoTIFF), report.json and the PNG figures; returns the report."""
    from travmap.mapping.mapper import map_accuracy
    from travmap.traversability import export_grid_geotiff, save_grid

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    m = session.mapper.map
    grid = session.publisher.snapshot()
    tiled = isinstance(m, TiledElevationMap)
    if tiled:  # a large wall: its tiles and an index, and a sparse tiled GeoTIFF
        written.append(m.save(out_dir / "map_tiles"))
    else:
        written.append(m.save(out_dir / "map.npz"))
    written.append(m.export_geotiff(out_dir / "map.tif"))
    written.append(save_grid(grid, out_dir / "grid.npz"))
    written.append(export_grid_geotiff(grid, out_dir / "grid.tif"))
    written.append(atomic_write_text(out_dir / "config.yaml", config_to_yaml(session.config)))
    accuracy = None
    if truth_wall is not None and not tiled:
        from travmap.sim.surfaces import downsample_mean

        factor = max(int(round(m.resolution_m / truth_wall.resolution_m)), 1)
        truth = downsample_mean(truth_wall.heights_m, factor)
        if truth.shape == m.elevation.shape:
            accuracy = map_accuracy(m, truth)
    along = session.along_path.summary()
    counts = {c.name.lower(): int((grid.layers["cls"] == c).sum()) for c in AdhesionClass}
    report = {
        "travmap_version": __version__,
        "source": summary.get("source"),
        "mission": summary,
        "frames": session.stats.frames,
        "measurements": session.stats.measurements,
        "predictions": session.stats.predictions,
        "cells_predicted": session.stats.cells_predicted,
        "timings_s": {k: round(v, 3) for k, v in session.stats.timings_s.items()},
        "map": {
            "known_cells": m.known_cells(),
            "accuracy_vs_truth": accuracy,
            "smoother": {
                k: v
                for k, v in vars(session.mapper.smoother.stats).items()
                if isinstance(v, int | float)
            },
            "refusions": session.mapper.stats.refusions,
            "frames_refused": session.mapper.stats.frames_refused,
            "frames_dropped_from_refusion": session.mapper.stats.frames_dropped_from_refusion,
        },
        "inputs_left_out": {
            "frames_by_reason": dict(session.mapper.stats.ignored_reasons),
            "messages_by_reason": dict(session.mapper.stats.rejected_messages),
            "odometry_jumps": session.mapper.stats.odometry_jumps,
            "fixes_rejected": session.mapper.smoother.stats.fixes_rejected,
            "map_warnings": dict(m.warnings),
        },
        "grid": {"version": grid.version, "classes": counts},
        "predicted_vs_actual": along,
        "advisories": session.advisories,
        "advisory_counts": dict(session.advisory_counts),
        "drop_offs": session.drop_offs,
        "model": None if session.model_path is None else str(session.model_path),
    }
    written.append(
        atomic_write_text(out_dir / "report.json", json.dumps(_json_safe(report), indent=2) + "\n")
    )
    written += _figures(session, grid, out_dir)
    report["written"] = [str(p) for p in written]
    return report


def _cpu_cores() -> int:
    """CPU cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _json_safe(value):
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    return value


class AlongPathError:
    """Predicted (the map's prior under the seal) against actual S_A, accumulated per measurement."""

    def __init__(self):
        self.measured = self.samples = 0
        self.sum = self.sum_sq = self.sum_abs = 0.0

    def add(self, predicted: float | None, actual: float | None) -> None:
        if actual is None or not math.isfinite(actual):
            return
        self.measured += 1
        if predicted is None or not math.isfinite(predicted):
            return
        e = predicted - actual
        self.samples += 1
        self.sum, self.sum_sq, self.sum_abs = (
            self.sum + e,
            self.sum_sq + e * e,
            self.sum_abs + abs(e),
        )

    def summary(self) -> dict:
        if not self.samples:
            return {"samples": 0}
        n = self.samples
        return {
            "samples": n,
            "share_of_path_predicted": n / max(self.measured, 1),
            "mse": self.sum_sq / n,
            "mae": self.sum_abs / n,
            "bias": self.sum / n,
        }


def _figures(session: Session, grid: TraversabilityGrid, out_dir: Path) -> list[Path]:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []

    def save(fig, name):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        written.append(atomic_write_bytes(out_dir / name, buf.getvalue()))

    m = session.mapper.map
    extent = [
        m.origin_m[0],
        m.origin_m[0] + m.size_m[0],
        m.origin_m[1],
        m.origin_m[1] + m.size_m[1],
    ]
    xy = np.array([[e["x_m"], e["y_m"]] for e in session.timeline if e["x_m"] is not None]).reshape(
        -1, 2
    )
    fig, ax = plt.subplots(figsize=(5, 6))
    elevation, _ = m.overview("elevation")
    im = ax.imshow(elevation * 1e3, origin="lower", extent=extent, cmap="viridis")
    fig.colorbar(im, ax=ax, label="elevation (mm)")
    ax.set_title("elevation map (map frame)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    save(fig, "elevation.png")

    fig, ax = plt.subplots(figsize=(5, 6))
    im = ax.imshow(
        grid.layers["s_a"], origin="lower", extent=extent, cmap="RdYlGn_r", vmin=0, vmax=1
    )
    fig.colorbar(im, ax=ax, label="predicted S_A (white: unknown)")
    ax.plot(session.path[:, 0], session.path[:, 1], "k--", lw=1, label="planned")
    if len(xy):
        ax.plot(xy[:, 0], xy[:, 1], "b-", lw=1.5, label="driven")
    drop = grid.layers["cls"] == AdhesionClass.DROP_OFF
    if drop.any():
        r, c = np.nonzero(drop)
        ax.plot(
            grid.origin_m[0] + (c + 0.5) * grid.resolution_m,
            grid.origin_m[1] + (r + 0.5) * grid.resolution_m,
            "x",
            color="k",
            ms=3,
            label="drop-off cells",
        )
    for d in session.drop_offs:
        ax.plot(*d.get("pose", [np.nan, np.nan])[:2], "r*", ms=12, label="drop-off")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("adhesion score ahead of the robot")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    save(fig, "s_a_map.png")

    fig, ax = plt.subplots(figsize=(8, 3.2))
    t = np.array([e["time_s"] for e in session.timeline])

    def col(key):
        return np.array([np.nan if e[key] is None else e[key] for e in session.timeline], float)

    if len(t):
        ax.plot(t, col("measured_s_a"), ".", ms=1.5, color="0.6", label="measured S_A")
        ax.plot(t, col("s_a"), "-", color="tab:blue", lw=1.2, label="tracked S_A")
        ax.plot(t, col("predicted_s_a"), "-", color="tab:orange", lw=1, label="map prediction")
        if any(e["true_s_a"] is not None for e in session.timeline):
            ax.plot(t, col("true_s_a"), "-", color="k", lw=0.6, alpha=0.6, label="true S_A")
    colors = {"slow_down": "gold", "stop": "red", "evade": "magenta", "look": "cyan"}
    for i, a in enumerate(session.advisories):
        if a["kind"] == "none":
            continue
        end = (
            session.advisories[i + 1]["time_s"]
            if i + 1 < len(session.advisories)
            else (t[-1] if len(t) else a["time_s"])
        )
        ax.axvspan(a["time_s"], end, color=colors.get(a["kind"], "grey"), alpha=0.2, lw=0)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("S_A")
    ax.set_title("tracked adhesion (bands: slow-down yellow, stop red, evade magenta, look cyan)")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    save(fig, "timeline.png")
    return written


# ----------------------------------------------------------------------------- commands


def run_session(
    config: Config, out_dir: Path, on_tick=None, predictor=None, on_session=None
) -> dict:
    """``travmap run``: the live simulator through a session; writes out_dir and returns the report."""
    from travmap.sim.surfaces import wall_from_config

    make_output_dir(out_dir)
    session = Session(config, predictor)
    if on_session is not None:
        on_session(session)
    wall = wall_from_config(config.sim.wall)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = session.run_sim(out_dir / "mission.mcap", on_tick=on_tick, wall=wall)
    result = {"source": "sim", **summary.as_dict(), "session_wall_time_s": time.perf_counter() - t0}
    return write_outputs(session, out_dir, result, truth_wall=wall)


def replay_session(
    config: Config, log_path: Path, out_dir: Path, on_frame_done=None, predictor=None
) -> dict:
    """``travmap replay``: a recorded log through a session; writes out_dir and returns the report."""
    from travmap.io.mcap_log import LogReader
    from travmap.sim.surfaces import wall_from_config

    reader = LogReader(log_path)
    make_output_dir(out_dir)
    session = Session(config, predictor)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frames = session.replay(reader, on_frame_done)
    truth = None
    try:
        truth = wall_from_config(config.sim.wall)
    except (TravmapError, OSError, ValueError):
        truth = None
    result = {
        "source": "log",
        "log_path": str(log_path),
        "log_truncated": reader.truncated,
        "frames_replayed": frames,
        "session_wall_time_s": time.perf_counter() - t0,
    }
    return write_outputs(session, out_dir, result, truth_wall=truth)
