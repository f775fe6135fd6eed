"""A mapping session: source -> mapping -> features ahead -> calibrated S_A -> grid -> advice.

One :class:`Session` is built from one :class:`travmap.config.Config` (its parts by
:func:`travmap.session.build.build_parts`, or handed in). The live simulator and a recorded
log feed it through the same two entry points, :meth:`Session.on_message` and
:meth:`Session.on_frame`, in the same order, so a replay reproduces a run bit for bit.
Per camera frame the pipeline is a row of small steps::

    fuse the frame -> pick the corridor cells ahead -> ring features -> predict S_A
      -> publish the grid -> advise -> log

and per adhesion measurement: predict the tracker, fuse the map's prior for the region under
the seal, fuse the measurement, advise, record.

Grids are indexed [row, col] = [iy, ix]; cell (iy, ix) of the prediction grid has its centre at
origin + ((ix + 0.5) res, (iy + 0.5) res) in the map frame M, res = map resolution x stride.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from travmap import polyline
from travmap.adhesion.advisory import Advisory, AdvisoryKind
from travmap.adhesion.latent import WINDOW_MARGIN_M
from travmap.config.session import FEATURE_CELL_MASK_CELLS, WORK_IN_FEATURE_CELLS
from travmap.frames import Georeference, cells_of, transform_to_pose2
from travmap.io import topics
from travmap.mapping.mapper import frame_time_s
from travmap.route import mission_path
from travmap.session.backlog import WallBacklog
from travmap.session.build import SessionParts, build_parts, cpu_cores
from travmap.session.check import (
    CHECK_NODES,
    CHECK_YAW_OFFSETS_RAD,
    AlarmCheck,
    by_heading,
    check_poses,
)
from travmap.session.record import SessionChannels, SessionRecord
from travmap.surface.departure import ring_departure
from travmap.surface.matrix import feature_columns_at, feature_matrix
from travmap.traversability import TraversabilityGrid

PREDICTION_LAYERS = ("s_a", "s_a_lo", "s_a_hi", "p_dropoff", "predicted_at_s")
FLUSH_CHUNK_CELLS = 4096  # cells per prediction call when the backlog is emptied at the end
FELT_DEFECT_MIN_DEPARTURE_M = 0.005  # a felt hazard is placed on the map's departure beyond this


@dataclass
class SessionStats:
    frames: int = 0
    predictions: int = 0
    cells_predicted: int = 0
    measurements: int = 0
    cells_featured: int = 0  # ring features computed (a cell's prediction may reuse its last ones)
    timings_s: dict[str, float] = field(default_factory=dict)

    def add_time(self, stage: str, seconds: float) -> None:
        self.timings_s[stage] = self.timings_s.get(stage, 0.0) + seconds


def unique_cells(cells: np.ndarray) -> np.ndarray:
    """The distinct grid cells of cells (N, 2) [row, col] in row-major order (np.unique(cells,
    axis=0), without its sort: a mask over the cells' bounding box)."""
    if len(cells) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    r0, c0 = cells.min(axis=0)
    r1, c1 = cells.max(axis=0)
    hit = np.zeros((r1 - r0 + 1, c1 - c0 + 1), dtype=bool)
    hit[cells[:, 0] - r0, cells[:, 1] - c0] = True
    return np.argwhere(hit) + np.array([r0, c0])


class PredictionLayers:
    """The latest prediction per grid cell (NaN = never predicted), float32 [row, col]."""

    def __init__(self, shape: tuple[int, int]):
        self.arrays = {name: np.full(shape, np.nan, dtype=np.float32) for name in PREDICTION_LAYERS}

    def write(self, cells: np.ndarray, prediction, time_s: float) -> None:
        """The prediction (s_a, lo, hi, p_dropoff per row) of cells (N, 2) [row, col] at time_s."""
        r, c = cells[:, 0], cells[:, 1]
        self.arrays["predicted_at_s"][r, c] = time_s
        self.arrays["s_a"][r, c] = prediction.s_a
        self.arrays["s_a_lo"][r, c] = prediction.lo
        self.arrays["s_a_hi"][r, c] = prediction.hi
        self.arrays["p_dropoff"][r, c] = prediction.p_dropoff


class FeatureCache:
    """The model's input row of every grid cell as last computed (NaN: never), [row, col, F]."""

    def __init__(self, shape: tuple[int, int]):
        self.shape = shape
        self.rows: np.ndarray | None = None  # allocated with the first rows (F known then)

    def write(self, cells: np.ndarray, X: np.ndarray) -> None:
        if self.rows is None:
            self.rows = np.full((*self.shape, X.shape[1]), np.nan)
        self.rows[cells[:, 0], cells[:, 1]] = X

    def read(self, cells: np.ndarray) -> np.ndarray:
        return self.rows[cells[:, 0], cells[:, 1]]


def _warn_if_the_route_leaves_the_map(path: np.ndarray, map_config) -> None:
    """Warn, naming the keys, when part of the mission's route (K, 2) (m, map frame) lies outside
    the map's extent: the map there stays unknown, so nothing on that part is ever predicted."""
    import warnings

    points, _ = polyline.densify(path, 0.01)
    (x0, y0), (w, h) = map_config.origin_m, map_config.size_m
    inside = (points[:, 0] >= x0) & (points[:, 0] <= x0 + w)
    inside &= (points[:, 1] >= y0) & (points[:, 1] <= y0 + h)
    if inside.all():
        return
    outside_m = polyline.length(path) * float(np.mean(~inside))
    warnings.warn(
        f"mission: {outside_m:.2f} of the route's {polyline.length(path):.2f} m lies outside the "
        f"map (map.origin_m {list(map_config.origin_m)}, map.size_m {list(map_config.size_m)}: "
        f"x {x0:g}..{x0 + w:g} m, y {y0:g}..{y0 + h:g} m); the wall there stays unknown and is "
        "never predicted",
        stacklevel=3,
    )


class Session:
    """The pipeline of one config; feed it with :meth:`on_message` and :meth:`on_frame`."""

    def __init__(self, config, predictor=None, parts: SessionParts | None = None):
        self.config = config
        parts = parts if parts is not None else build_parts(config, predictor)
        self.parts = parts
        self.mapper, self.predictor, self.kernel = parts.mapper, parts.predictor, parts.kernel
        self.tracker, self.advice, self.publisher = parts.tracker, parts.advice, parts.publisher
        self.model_meta, self.model_path = parts.model_meta, parts.model_path
        self.latent = parts.latent
        self.calibration = parts.calibration
        self.latent_predictor = parts.latent_predictor
        self._paired_at: np.ndarray | None = None  # where the last calibration pair was taken
        geo = Georeference.from_config(config.georeference)
        self.inclination_deg = math.degrees(geo.inclination_rad)
        # the grid's drop-off class, the tracker's (inf: no S_A, where gravity alone holds)
        self.dropoff_above = self.tracker.dropoff_above
        self.path = mission_path(config.mission)
        _warn_if_the_route_leaves_the_map(self.path, config.map)
        self.route = self.path.copy()  # the path being driven: the plan with its detours
        # what detours are laid beside and rejoin: the plan, or the route as it is
        self._detour_plan = self.path if config.tracker.detour_from_plan else None
        self.stride = config.features.stride_cells
        m = config.map
        self.grid_resolution_m = m.resolution_m * self.stride
        ny, nx = m.shape
        self.grid_shape = (ny // self.stride, nx // self.stride)
        self.grid_origin_m = tuple(m.origin_m)
        self.layers = PredictionLayers(self.grid_shape)
        self.features = FeatureCache(self.grid_shape)
        # what one centre's ring features cost, in cells of the frame's budget
        self.feature_cell_work = (
            max(int(np.count_nonzero(self.kernel)), 1) / FEATURE_CELL_MASK_CELLS
        )
        self._work_done: dict[str, int] = {}  # the other work's counters at the last frame
        self.backlog = (
            WallBacklog(self.grid_shape, self.stride, max(self.kernel.shape) // 2)
            if config.session.whole_wall
            else None
        )
        self.alarm_check = (
            AlarmCheck(
                self.grid_shape,
                self.grid_resolution_m,
                self.grid_origin_m,
                # what a detour must pass: at most stop_p_dropoff (the config keeps it so)
                config.tracker.detour_p_dropoff_max,
                config.latent,
                self.stride,
                math.ceil((self.latent.radius_m + WINDOW_MARGIN_M) / m.resolution_m),
            )
            if self.latent is not None and config.latent.check_alarms
            else None
        )
        self._feature_threads = config.features.threads or cpu_cores()
        if self.latent is not None and config.tracker.look_around_vetted:
            self.advice.turn_p_dropoff = self.turn_p_dropoff
        # at a 180 deg margin a path reads what the grid already holds: not wired
        self._reads_headings = (
            self.alarm_check is not None and config.latent.check_heading_margin_deg < 180.0
        )
        if self._reads_headings:
            self.advice.heading_p_dropoff = self.heading_p_dropoff
        self.advice.seal_defect_place = self.seal_defect_place
        self.stats = SessionStats()
        self.record = SessionRecord()
        self.channels = SessionChannels(config.session.snapshot_every_s)
        self._advisory = Advisory()
        self._pending_detour: Advisory | None = None
        self._truth: dict | None = None
        self._time_s = -math.inf  # of the latest frame that ran the steps: its predictions' time
        from scipy.stats import norm

        self._z = float(norm.ppf(0.5 + config.model.confidence_level / 2))
        self.publish_grid(0.0)

    # ----------------------------------------------------------------- inputs

    def on_message(self, topic: str, time_s: float, data: dict) -> None:
        """A JSON message of the source (the same dicts a log holds); the session's own are ignored."""
        if topic.startswith(topics.OWN_PREFIX):
            return
        self.mapper.handle(topic, time_s, data)
        if topic == topics.TRUTH_ADHESION:
            self._truth = data
        elif topic == topics.ADHESION_MEASURED:
            s_a = data.get("s_a")  # null in the log where the live message had NaN
            self.on_measurement(time_s, float("nan") if s_a is None else float(s_a), data)
        elif topic == topics.DROP_OFF:
            self.record.drop_offs.append({"time_s": time_s, **data})

    def on_frame(self, frame) -> None:
        """A camera frame: the per-frame row of steps.

        The steps after the mapping run for a frame the mapper fused, and for a frame it left
        out only when it is later than the last frame that ran them (with a broken camera the
        advisory still follows the robot over the map it has: the corridor at the new pose is
        predicted, but no backlog work or alarm check is taken, since the map did not change);
        a repeated or out-of-order frame runs nothing more."""
        t0 = time.perf_counter()
        fusion = self.mapper.on_frame(frame, self._refusion_frames())
        self.stats.add_time("mapping", time.perf_counter() - t0)
        self.stats.frames += 1
        time_s = frame_time_s(frame)
        fused = fusion is not None and not fusion.ignored
        if not fused and not time_s > self._time_s:  # NaN is never later
            return
        self._time_s = time_s
        current = self.mapper.current_pose()
        if current is None:
            return
        self.channels.pose(frame.time_s, *current)
        pose = transform_to_pose2(current[0])
        corridor = self.corridor_cells(pose)
        if fused:
            self._mark_changed()
            # on the grid as last published; costs first
            self.check_alarms(
                pose, (self.route_ahead_cells(pose), *self.detour_cells(pose), corridor)
            )
            self.predict_cells(*self.cells_to_predict(pose, self._work_left(), corridor))
        else:  # the map did not change: the corridor at the new pose, nothing of the backlog
            self.predict_cells(*self.cells_to_predict(pose, 0, corridor))
        grid = self.publish_grid(frame.time_s)
        self.update_advisory(frame.time_s, pose, grid)
        self.channels.snapshot(frame.time_s, grid, self.mapper.map, self.mapper.trajectory)

    def on_measurement(self, time_s: float, s_a_measured: float, data: dict | None = None) -> None:
        """An on-board adhesion measurement (``data``: the whole message): tracker predict, map
        prior, measurement, the latent roughness, advisory."""
        self.stats.measurements += 1
        pose = self.estimated_pose()
        if self.latent is not None and pose is not None and data is not None:
            t0 = time.perf_counter()
            defer = self.mapper.registration_pending  # the next frame brings its ICP
            if self.latent.on_measurement(data, pose, self.mapper.map, self.route, defer):
                self.tracker.set_latent(self.latent.estimate())
            self.tracker.set_physics_shift_alarm(
                self.latent.shift_alarm(), self.config.calibration.shift_alarm_slows_down
            )
            self.stats.add_time("latent", time.perf_counter() - t0)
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
            self._pair_for_calibration(pose, prior, s_a_measured)
            self.update_advisory(time_s, pose, grid)
        truth = self._truth or {}
        entry = {
            **self.tracker.state().as_dict(),
            **(self.latent.ahead or {} if self.latent is not None else {}),
            "predicted_s_a": prior,
            "true_s_a": truth.get("s_a"),
            "x_m": None if pose is None else float(pose[0]),
            "y_m": None if pose is None else float(pose[1]),
        }
        self.record.add_timeline(entry)
        self.record.along_path.add(prior, truth.get("s_a"))
        self.channels.json(topics.TRACKER, time_s, entry)

    # ----------------------------------------------------------------- steps

    def _pair_for_calibration(self, pose: np.ndarray, predicted: float, measured: float) -> None:
        """A (predicted, measured) pair for the online calibration, one per spacing driven."""
        c = self.calibration
        if c is None or not (math.isfinite(predicted) and math.isfinite(measured)):
            return
        spacing = self.config.calibration.spacing_m
        if self._paired_at is not None and np.hypot(*(pose[:2] - self._paired_at)) < spacing:
            return
        self._paired_at = pose[:2].copy()
        c.observe(predicted, measured)
        self.tracker.set_calibration(c.state(), self.config.calibration.shift_alarm_slows_down)

    def estimated_pose(self) -> np.ndarray | None:
        """(x, y, yaw) of the smoothed body pose in the map frame, or None before the first pose."""
        current = self.mapper.current_pose()
        if current is None:
            return None
        return transform_to_pose2(current[0])

    def route_ahead_cells(self, pose: np.ndarray) -> np.ndarray:
        """Grid cells [row, col] (N, 2) under the route from the robot's progress to
        tracker.lookahead_m ahead: those the advice's go or stop reads."""
        s0 = polyline.progress(self.route, pose[:2])
        res = self.grid_resolution_m
        points, _ = polyline.points_between(
            self.route, s0, s0 + self.config.tracker.lookahead_m, res / 2
        )
        return self._inside(cells_of(points, self.grid_origin_m, res))

    def detour_cells(self, pose: np.ndarray) -> tuple[np.ndarray, ...]:
        """Grid cells [row, col] of each detour the advice would try now around a drop-off
        within the lookahead (nearest offset first; :meth:`AdvicePolicy.detour_lines` on the
        grid as last published), leaving out the detours on which a check already found a cell
        above what a detour must pass (tracker.detour_p_dropoff_max; at the headings the robot
        drives the detour at where the check has them; the map model flagged it too, so the cell
        stays above it): what a detour plan reads, for the alarm check to take after the route ahead
        and before the rest of the corridor. Empty without alarm checks or such a drop-off."""
        if self.alarm_check is None:
            return ()
        try:
            grid = self.publisher.snapshot()
        except LookupError:
            return ()
        lines, distance = self.advice.detour_lines(self.route, pose, grid, self._detour_plan)
        if distance > self.config.tracker.lookahead_m:
            return ()
        must_pass = self.alarm_check.threshold_p  # tracker.detour_p_dropoff_max
        groups = []
        for line in lines:
            checked = self.alarm_check.worst_at(line.points_m)  # NaN: not checked
            if self._reads_headings:
                at = self.heading_p_dropoff(line.points_m, line.yaw_lo_rad, line.yaw_hi_rad)
                checked = np.where(np.isfinite(at), at, checked)
            with np.errstate(invalid="ignore"):
                unsafe = checked > must_pass
            cells = self._inside(
                cells_of(line.points_m, self.grid_origin_m, self.grid_resolution_m)
            )
            if len(cells) and not unsafe.any():
                groups.append(cells)
        return tuple(groups)

    def _inside(self, cells: np.ndarray) -> np.ndarray:
        """The distinct cells [row, col] of ``cells`` (N, 2) that lie on the grid."""
        rows, cols = cells.T
        inside = (
            (rows >= 0) & (rows < self.grid_shape[0]) & (cols >= 0) & (cols < self.grid_shape[1])
        )
        return unique_cells(np.stack([rows[inside], cols[inside]], axis=1))

    def corridor_cells(self, pose: np.ndarray) -> np.ndarray:
        """Grid cells [row, col] (N, 2) within corridor_width_m/2 of the route, from the robot's
        progress to predict_ahead_m ahead."""
        s0 = polyline.progress(self.route, pose[:2])
        res = self.grid_resolution_m
        # sampled at half a cell both ways: a sample spacing of one cell skips a whole row or
        # column wherever the samples' flooring rounds two of them into one cell (a seam)
        centre, heading = polyline.points_between(
            self.route, s0, s0 + self.config.session.predict_ahead_m, res / 2
        )
        half = self.config.session.corridor_width_m / 2
        offsets = np.arange(-half, half + 1e-9, res / 2)
        normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
        points = (centre[:, None, :] + offsets[None, :, None] * normal[:, None, :]).reshape(-1, 2)
        return self._inside(cells_of(points, self.grid_origin_m, res))

    def cells_to_predict(
        self, pose: np.ndarray, budget_cells: int | None = None, corridor: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(cells whose ring features are computed now, cells predicted from their features).

        Corridor only: the corridor ahead, both. ``session.whole_wall``: features for as many
        cells as ``budget_cells`` (cells of ring features, :attr:`feature_cell_work` a centre;
        None: all) pays for, of the cells whose ring saw the map change since their features
        (the others' are what they would be again), in the backlog's order: the corridor's
        first, the never featured first, then the longest waiting, then the nearest the robot;
        predictions for those and for the whole corridor (its features from the cache: the
        latent and the calibration move every cell's prediction). ``corridor``:
        :meth:`corridor_cells` at pose, if known."""
        cells = self.corridor_cells(pose) if corridor is None else corridor
        if self.backlog is None:
            return cells, cells
        here = cells_of(pose[None, :2], self.grid_origin_m, self.grid_resolution_m)[0]
        centres = None if budget_cells is None else int(budget_cells / self.feature_cell_work)
        featured = self.backlog.take(here, centres, first=cells)
        predicted = unique_cells(np.concatenate([cells, featured]))
        return featured, predicted

    def work_counters(self) -> dict[str, int]:
        """The session's work so far in the units its frame budget prices
        (:data:`WORK_IN_FEATURE_CELLS`): re-fused frames, keyframe registrations, the latent's
        physics (its updates' poses, and the poses of the prediction ahead and of the alarm
        checks, at their coarser sampling, with the checks' map windows' cells)."""
        mapper = self.mapper.stats
        latent = self.latent
        return {"refused_frame": mapper.frames_refused, "registration": mapper.registrations,
                "physics_pose": self._latent_poses(),
                "check_pose": latent.check_physics.poses_evaluated if latent is not None else 0,
                "check_window_cell": latent.check_window_cells if latent is not None else 0}  # fmt: skip

    def _work_since(self) -> tuple[dict[str, int], float]:
        """The work counters now, and what the work since the last frame's features cost (cells
        of ring features)."""
        done, last = self.work_counters(), self._work_done
        return done, sum(WORK_IN_FEATURE_CELLS[k] * (done[k] - last.get(k, 0)) for k in done)

    def _work_left(self) -> int:
        """The frame's work budget (cells of ring features) less what the work since the last
        frame's features cost (:meth:`_work_since`); the features take it, and the count starts
        again."""
        self._work_done, spent = self._work_since()
        return max(int(self.config.session.feature_cells_per_frame - spent), 0)

    def _refusion_frames(self) -> int:
        """Stored frames a re-fusion under way may re-fuse this frame: half of what the frame's
        budget has left after the latent's physics since the last frame and the keyframe ICP
        the frame brings pay for (at least one, at most ``map.refuse_frames_per_frame``): a
        frame that follows a latent update or registers a keyframe re-fuses fewer, so they do
        not pile up in one frame step."""
        since = self._latent_poses() - self._work_done.get("physics_pose", 0)
        left = (
            self.config.session.feature_cells_per_frame
            - since * WORK_IN_FEATURE_CELLS["physics_pose"]
            - self.mapper.registration_pending * WORK_IN_FEATURE_CELLS["registration"]
        )
        return max(left // (2 * WORK_IN_FEATURE_CELLS["refused_frame"]), 1)

    def _latent_poses(self) -> int:
        """Poses the latent's seal physics evaluated so far (its updates; 0 without a latent)."""
        return self.latent.physics.poses_evaluated if self.latent is not None else 0

    def _mark_changed(self) -> None:
        """Hand what the mapper changed since last time to the backlog and the alarm check."""
        changed = self.mapper.take_changed_window()
        if changed is None:
            return
        if self.backlog is not None:
            self.backlog.mark(changed)
        if self.alarm_check is not None:
            self.alarm_check.map_changed(changed)

    def finish_prediction(self, time_s: float) -> TraversabilityGrid:
        """Predict every cell still in the backlog (the end of a session: the final grid covers
        the whole known wall) and publish the grid; re-fusions still under way complete first."""
        self.mapper.finish_refusion()
        if self.backlog is not None:
            self._mark_changed()
            cells = self.backlog.take(None, None)
            for i in range(0, len(cells), FLUSH_CHUNK_CELLS):
                chunk = cells[i : i + FLUSH_CHUNK_CELLS]
                self.predict_cells(chunk, chunk)
        return self.publish_grid(time_s)

    def predict_cells(self, featured: np.ndarray, predicted: np.ndarray | None = None) -> None:
        """Ring features on the current map at the ``featured`` cells' centres (kept in the
        feature cache), then S_A, interval and P(drop-off) of the ``predicted`` cells (default:
        the featured ones) from the cache; P(drop-off) is 0 where gravity alone holds the robot
        (``dropoff_above`` inf: :func:`travmap.session.build.advice_dropoff_above`)."""
        predicted = featured if predicted is None else predicted
        if len(predicted) == 0 or self.mapper.stats.frames == 0:
            return
        t0 = time.perf_counter()
        if len(featured):
            self.features.write(featured, self._ring_features(featured))
        if self.features.rows is None:  # nothing featured yet: every cell is still unknown
            return
        X = self.features.read(predicted)
        t1 = time.perf_counter()
        self.stats.add_time("features", t1 - t0)
        prediction = self._predict(X)
        if self.calibration is not None and self.config.calibration.apply_to_grid:
            adapted = self.calibration.interval(prediction.s_a)
            if adapted is not None:  # the model's own interval stays where it vouches for nothing
                lo, hi = (np.where(prediction.novel, own, new) for own, new in
                          zip((prediction.lo, prediction.hi), adapted, strict=True))  # fmt: skip
                prediction = dataclasses.replace(prediction, lo=lo, hi=hi)
        if not math.isfinite(self.dropoff_above):
            # gravity alone holds the robot: what the model's label calls a drop-off (S_A 1, the
            # downforce criterion) cannot make it fall, and nothing else does on this wall
            known_p = np.where(np.isnan(prediction.p_dropoff), np.nan, 0.0)
            prediction = dataclasses.replace(prediction, p_dropoff=known_p)
        self.stats.add_time("prediction", time.perf_counter() - t1)
        self.layers.write(predicted, prediction, self._time_s)
        self.stats.predictions += 1
        self.stats.cells_predicted += len(predicted)
        self.stats.cells_featured += len(featured)

    def check_alarms(self, pose: np.ndarray, first: tuple[np.ndarray, ...] = ()) -> None:
        """The physics' second opinion on up to ``latent.check_cells_per_frame`` cells near the
        robot that the grid as last published flags, those in the groups ``first`` (cells
        [row, col]: the route ahead, the corridor) first, in order: as many as what the frame's
        budget has left after the work since the last frame pays for (at least one); what they
        cost (their poses and map window) is taken from the budget for the features."""
        if self.alarm_check is None or self.mapper.stats.frames == 0:
            return
        t0 = time.perf_counter()
        _, heading = polyline.points_at(self.route, [polyline.progress(self.route, pose[:2])])
        nodes, _ = self.latent.filter.quadrature(CHECK_NODES)
        cells, centres = self.alarm_check.due(
            self.layers.arrays["p_dropoff"], pose, float(heading[0]), self._time_s, nodes,
            first=first,
        )  # fmt: skip
        if len(cells):
            headings = len(CHECK_YAW_OFFSETS_RAD)
            _, spent = self._work_since()
            left = self.config.session.feature_cells_per_frame - spent
            # no more cells than the budget pays for if every pose held at one call: the map
            # window is prepared over those alone
            cells = cells[: max(int(left // (headings * WORK_IN_FEATURE_CELLS["check_pose"])), 1)]
            poses = check_poses(centres[: len(cells)], float(heading[0]))
            left -= (
                self.latent.check_window_size(self.mapper.map, poses)
                * WORK_IN_FEATURE_CELLS["check_window_cell"]
            )
            p_dropoff = self.latent.check(
                self.mapper.map, poses, CHECK_NODES, self._feature_threads, group=headings,
                max_poses=max(left, 0.0) / WORK_IN_FEATURE_CELLS["check_pose"],
            )  # fmt: skip
            cells = cells[: len(p_dropoff) // headings]
            self.alarm_check.record(
                cells, by_heading(p_dropoff, len(cells)), self._time_s, nodes,
                heading_rad=float(heading[0]),
            )  # fmt: skip
        self.stats.add_time("alarm_check", time.perf_counter() - t0)

    def heading_p_dropoff(
        self, points_m: np.ndarray, yaw_lo_rad: np.ndarray, yaw_hi_rad: np.ndarray
    ) -> np.ndarray:
        """P(drop-off) (N,) of the robot at each point (N, 2) (map frame, m) with its yaw in
        [yaw_lo_rad, yaw_hi_rad] (N,): the alarm checks' answers at those headings, within
        latent.check_heading_margin_deg (:meth:`AlarmCheck.at_headings`); NaN where no check
        says."""
        return self.alarm_check.at_headings(
            points_m,
            yaw_lo_rad,
            yaw_hi_rad,
            math.radians(self.config.latent.check_heading_margin_deg),
        )

    def seal_defect_place(self, xy_m: np.ndarray) -> np.ndarray | None:
        """Where (x, y) (map frame, m) on the outer seal's ring of the robot centred at ``xy_m``
        the current elevation map departs most from its plane, by FELT_DEFECT_MIN_DEPARTURE_M or
        more (:func:`ring_departure`), or None (no such departure, or the ring not mapped)."""
        m, robot = self.mapper.map, self.config.robot
        res = m.resolution_m
        reach = math.ceil(robot.outer_seal_outer_radius_m / res) + 1
        row, col = cells_of(np.asarray(xy_m, dtype=float)[None, :2], m.origin_m, res)[0]
        r0, c0 = row - reach, col - reach
        heights = m.read("elevation", r0, row + reach + 1, c0, col + reach + 1)
        found = ring_departure(
            heights,
            np.asarray(m.origin_m, dtype=float) + np.array([c0, r0]) * res,
            res,
            np.asarray(xy_m, dtype=float),
            robot.outer_seal_inner_radius_m,
            robot.outer_seal_outer_radius_m,
            FELT_DEFECT_MIN_DEPARTURE_M,
        )
        return None if found is None else found[0]

    def turn_p_dropoff(self, xy_m: np.ndarray, headings_rad: np.ndarray) -> np.ndarray:
        """P(drop-off) (N,) of the robot centred at ``xy_m`` (map frame, m) at each heading (N,)
        (rad): the physics on the current map with the latent as felt so far, at the checks'
        sampling (NaN where too little of the seal is mapped). Counted in the frame's budget as
        the alarm checks are. A stall never counts here (whatever ``latent.check_stall``): it is
        of driving forward at a heading, and a turn on the spot rolls the wheels along their
        circle round the centre, which the drive model does not judge."""
        poses = np.column_stack([np.broadcast_to(np.asarray(xy_m, dtype=float), (len(headings_rad), 2)),
                                 np.asarray(headings_rad, dtype=float)])  # fmt: skip
        return self.latent.check(
            self.mapper.map, poses, CHECK_NODES, self._feature_threads, stall_unsafe=False
        )

    def _ring_features(self, cells: np.ndarray) -> np.ndarray:
        """The model's input rows (N, F) of grid cells (N, 2) [row, col] on the current map."""
        m = self.mapper.map
        map_cells = cells * self.stride + self.stride // 2
        map_cells = np.minimum(map_cells, np.array(m.shape) - 1)
        # only the part of the map the masks reach (a tiled map reads it from its tiles)
        reach = np.array(self.kernel.shape) // 2 + 1
        (r0, c0), (r1, c1) = map_cells.min(axis=0) - reach, map_cells.max(axis=0) + reach + 1
        r0, c0 = max(int(r0), 0), max(int(c0), 0)
        r1, c1 = min(int(r1), m.shape[0]), min(int(c1), m.shape[1])
        columns = feature_columns_at(
            m.read("elevation", r0, r1, c0, c1),
            self.config.map.resolution_m,
            self.kernel,
            map_cells - np.array([r0, c0]),
            self.config.features,
            threads=self._feature_threads,
        )
        return feature_matrix(columns, self.inclination_deg)

    def _predict(self, X: np.ndarray):
        """The deployed model on the map's features or, once the seal has felt the wall and the
        model file has one, the in-mission SVR on them and the latent posterior."""
        rows = self.config.model.predict_chunk_rows
        felt = self.latent is not None and self.latent.filter.updates > 0
        if self.latent_predictor is None or not felt:
            return self.predictor.predict_full(X, rows)
        estimate = self.latent.estimate()
        latent = np.tile([math.log(estimate.median_m), estimate.sigma_ln], (len(X), 1))
        return self.latent_predictor.predict_full(np.hstack([X, latent]), rows)

    def publish_grid(self, time_s: float) -> TraversabilityGrid:
        """The current layers as a new immutable grid snapshot, with the felt hazards drop-off."""
        a = self.config.adhesion
        layers = self.layers.arrays
        if self.alarm_check is not None:
            layers = self.alarm_check.apply(layers)
        layers = self.advice.mark_felt_hazards(layers, self.grid_resolution_m, self.grid_origin_m)
        grid = TraversabilityGrid.from_layers(
            self.grid_resolution_m,
            self.grid_origin_m,
            layers["s_a"],
            layers["s_a_lo"],
            layers["s_a_hi"],
            layers["p_dropoff"],
            time_s=time_s,
            crs=self.config.georeference.crs,
            T_geo_map=self.config.georeference.transform,
            p_dropoff_max=self.config.model.dropoff_probability,
            safe_max=a.score_safe_max,
            dropoff_above=self.dropoff_above,
            predicted_at_s=layers["predicted_at_s"],
        )
        return self.publisher.publish(grid)

    def update_advisory(self, time_s: float, pose: np.ndarray, grid: TraversabilityGrid) -> None:
        """Ask the advisory policy; take over a detour's route; record and log a change (with
        the route the policy judged: the planned one with the detours taken so far)."""
        judged_route = self.route
        advice = self.advice.decide(
            judged_route, pose, grid, self.tracker, self.stats.frames, plan=self._detour_plan
        )
        if advice.detour is not None:
            self._pending_detour, self.route = advice.detour, advice.route
        advisory = advice.advisory
        if advisory.kind != self._advisory.kind:
            entry = {
                "time_s": time_s,
                "kind": advisory.kind.value,
                "reason": advisory.reason,
                "x_m": float(pose[0]),
                "y_m": float(pose[1]),
                "route_m": np.round(np.asarray(judged_route, dtype=float), 4).tolist(),
            }
            self.record.add_advisory(entry)
            self.channels.json(topics.ADVISORY, time_s, entry)
        self._advisory = advisory

    # ----------------------------------------------------------------- the controller's hook

    def advise(self, t_s: float, pose: np.ndarray) -> Advisory:
        """The mission controller's hook: the current advisory (a detour is handed over once)."""
        if self._pending_detour is not None:
            detour, self._pending_detour = self._pending_detour, None
            self._advisory = Advisory(AdvisoryKind.SLOW_DOWN, "following a detour")
            return detour
        return self._advisory

    def attach_writer(self, writer) -> None:
        """Log the session's own channels to this log writer."""
        self.channels.attach(writer)
