"""The mapping pipeline: sensor messages in, a smoothed trajectory and a fused elevation map out.

One :class:`Mapper` consumes the same stream whether it comes from the live
simulator or a recorded log: ``handle(topic, time_s, data)`` for odometry,
inclinometer and georeference fixes (the dicts of the log's JSON channels) and
``on_frame(frame)`` for camera frames. Keyframes are made every
``keyframe_distance_m`` or ``keyframe_angle_deg`` of odometry and at every fix;
each frame is fused at the smoothed pose with its covariance. When the
smoother moves keyframes past ``refuse_translation_m`` / ``refuse_rotation_deg``,
the part of the map their frames saw is re-fused from the stored frames at the
corrected poses: into a scratch map of that window, a few frames per camera frame,
then swapped in (the frame step stays bounded; the map keeps its cells meanwhile).
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass, field

import numpy as np

from travmap.frames import Georeference, invert
from travmap.io import topics
from travmap.mapping.elevation import ElevationMap, FrameView, FuseStats
from travmap.mapping.poses import PoseSmoother, SmootherParams, inclinometer_update, planar_pose
from travmap.mapping.tiles import map_from_config
from travmap.sensing.camera import CameraModel, project_depth
from travmap.sensing.frame import Frame

# An odometry step may exceed max speed x dt by this much before it counts as a jump (timing jitter).
ODOMETRY_JUMP_SLACK_M = 0.01
ODOMETRY_JUMP_SLACK_RAD = math.radians(2.0)


@dataclass
class StoredFrame:
    """What re-fusion needs of a frame: its depth, the camera that took it (its name: the mount and
    noise model are the mapper's), its keyframe, and its offset from it."""

    time_s: float
    depth_m: np.ndarray
    K: np.ndarray
    camera: str
    keyframe: int
    T_keyframe_body: (
        np.ndarray
    )  # the body at the frame, in the keyframe's body frame (from odometry)
    window: tuple[int, int, int, int] = (0, 0, 0, 0)  # the map rows/cols it touched
    stereo_matched: bool = False  # its depth came from SGBM on its pair (correlated errors)
    gravity_body: np.ndarray | None = None  # the latest inclinometer reading at the frame


@dataclass
class RefusionJob:
    """A re-fusion under way: the frames that saw ``window`` (map rows r0:r1, cols c0:c1), fused
    afresh at the smoothed poses into a scratch map of the window, a few per camera frame
    (``map.refuse_frames_per_frame``), so the frame step stays bounded. Frames fused while it
    runs that touch the window join it; the window is swapped into the map when all are in."""

    window: tuple[int, int, int, int]
    frames: list[StoredFrame]
    scratch: ElevationMap
    done: int = 0


def _overlaps(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    """Whether two windows (r0, r1, c0, c1) share a cell."""
    return not (a[1] <= b[0] or a[0] >= b[1] or a[3] <= b[2] or a[2] >= b[3])


@dataclass
class MapperStats:
    frames: int = 0
    frames_ignored: int = 0
    refusions: int = 0
    frames_refused: int = 0
    fuse_time_s: float = 0.0
    registration_time_s: float = 0.0
    registrations: int = 0  # keyframes registered by ICP
    last_fuse: FuseStats | None = None
    ignored_reasons: dict[str, int] = field(default_factory=dict)  # frames left out, by reason
    frames_by_camera: dict[str, int] = field(default_factory=dict)  # frames fused, by camera
    ignored_by_camera: dict[str, int] = field(default_factory=dict)  # frames left out, by camera
    rejected_messages: dict[str, int] = field(default_factory=dict)  # "topic: why" -> count
    odometry_jumps: int = 0
    frames_dropped_from_refusion: int = 0  # older frames a capped re-fusion left out
    aligned_by_camera: dict[str, int] = field(default_factory=dict)  # frames aligned to the map
    alignment_rejected_by_camera: dict[str, int] = field(default_factory=dict)  # over the bound

    def count_alignment(self, camera: str, stats: FuseStats) -> None:
        """Count a fused frame's fine-scale alignment (applied or rejected) for its camera."""
        for counts, happened in (
            (self.aligned_by_camera, stats.alignment is not None),
            (self.alignment_rejected_by_camera, stats.alignment_rejected is not None),
        ):
            if happened:
                counts[camera] = counts.get(camera, 0) + 1


class Mapper:
    """Smoother + elevation map + re-fusion, built from a :class:`travmap.config.Config`."""

    def __init__(self, config, history_frames: int = 400):
        self.config = config
        self.map = map_from_config(config)
        geo = Georeference.from_config(config.georeference)
        self.smoother = PoseSmoother(
            SmootherParams.from_config(config), geo.T_geo_map, geo.gravity_direction_map
        )
        # every configured camera by name; the first maps for the planner and registers keyframes
        self.cameras = {c.name: CameraModel(c) for c in config.cameras}
        self.camera = self.cameras[config.camera.name]
        self.stats = MapperStats()
        self.history: list[StoredFrame] = []
        self.history_frames = history_frames
        self._odometry: np.ndarray | None = None
        self._odometry_time = 0.0
        self._keyframe_cloud: tuple[int, np.ndarray] | None = None
        self._matchers: dict[str, object] = {}
        self._gravity: np.ndarray | None = None
        m = config.map
        self._kf_distance = m.keyframe_distance_m
        self._kf_angle = math.radians(m.keyframe_angle_deg)
        self._refuse_t = m.refuse_translation_m
        self._refuse_r = math.radians(m.refuse_rotation_deg)
        self._refuse_max = m.refuse_max_frames
        self._refuse_per_frame = m.refuse_frames_per_frame
        self._job: RefusionJob | None = None
        self._moved_pending: set[int] = set()
        self._changed: tuple[int, int, int, int] | None = None  # see take_changed_window
        self._max_speed = m.odometry_max_speed_m_s
        self._max_turn_rate = math.radians(m.odometry_max_turn_rate_deg_s)
        self._odometry_offset = np.eye(4)  # re-basing after rejected odometry jumps
        self._last_frame_time: dict[str, float] = {}  # by camera

    # --------------------------------------------------------------- inputs

    def handle(self, topic: str, time_s: float, data: dict) -> None:
        """A sensor message (the dict of a log's JSON channel); other topics are ignored.

        A malformed message (missing or non-numeric fields, wrong sizes, non-finite
        values, a time before the previous one) is left out and counted in
        ``stats.rejected_messages`` (with a warning); the state stays unchanged.
        """
        if topic not in (topics.ODOMETRY, topics.INCLINOMETER, topics.GEO_FIX):
            return
        try:
            time_s = float(time_s)
        except (TypeError, ValueError):
            time_s = math.nan
        if not math.isfinite(time_s):
            self._reject(topic, "time not finite")
            return
        try:
            if topic == topics.ODOMETRY:
                values = [float(data[k]) for k in ("x_m", "y_m", "yaw_rad")]
            elif topic == topics.INCLINOMETER:
                values = _vector3(data["gravity_body"])
            else:
                values = _vector3(data["position_geo_m"])
        except (KeyError, TypeError, ValueError) as exc:
            what = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
            self._reject(topic, f"malformed ({what})")
            return
        if not np.all(np.isfinite(values)):
            self._reject(topic, "not finite")
            return
        if topic == topics.ODOMETRY:
            self.on_odometry(time_s, *values)
        elif topic == topics.INCLINOMETER:
            if np.linalg.norm(values) == 0:
                self._reject(topic, "zero gravity vector")
                return
            self._gravity = np.asarray(values)
        else:
            self.on_fix(time_s, np.asarray(values))

    def _reject(self, topic: str, why: str) -> None:
        key = f"{topic}: {why}"
        self.stats.rejected_messages[key] = self.stats.rejected_messages.get(key, 0) + 1
        warnings.warn(f"message on {topic} left out: {why}", stacklevel=3)

    def on_odometry(self, time_s: float, x_m: float, y_m: float, yaw_rad: float) -> None:
        """A wheel-odometry reading; an implausible step (a glitch) is left out and the odometry re-based."""
        raw = planar_pose(x_m, y_m, yaw_rad)
        if not np.all(np.isfinite(raw)):
            self._reject(topics.ODOMETRY, "not finite")
            return
        pose = self._odometry_offset @ raw
        if self._odometry is not None:
            dt = time_s - self._odometry_time
            if dt < 0:
                self._reject(topics.ODOMETRY, "out of order")
                return
            step = invert(self._odometry) @ pose
            moved = float(np.hypot(*step[:2, 3]))
            turned = abs(math.atan2(step[1, 0], step[0, 0]))
            if (
                moved > self._max_speed * dt + ODOMETRY_JUMP_SLACK_M
                or turned > self._max_turn_rate * dt + ODOMETRY_JUMP_SLACK_RAD
            ):
                # The robot cannot have made this step: keep the last pose, re-base what follows on it.
                self._odometry_offset = self._odometry @ invert(raw)
                self._odometry_time = time_s
                self.stats.odometry_jumps += 1
                self._reject(topics.ODOMETRY, "jump")
                return
        self._odometry, self._odometry_time = pose, time_s
        if not self.smoother.keyframes:
            self._new_keyframe(time_s)
            return
        delta = invert(self.smoother.keyframes[-1].odometry) @ pose
        moved = float(np.hypot(*delta[:2, 3]))
        turned = abs(math.atan2(delta[1, 0], delta[0, 0]))
        if moved >= self._kf_distance or turned >= self._kf_angle:
            self._new_keyframe(time_s)

    def on_fix(self, time_s: float, position_geo_m: np.ndarray) -> None:
        """A georeference fix (global CRS, m); the smoother's gate rejects one far off its prediction."""
        if self._odometry is None or not np.all(np.isfinite(position_geo_m)):
            return
        last = self.smoother.keyframes[-1] if self.smoother.keyframes else None
        if last is None or last.time_s < self._odometry_time:
            self._new_keyframe(self._odometry_time)  # updated, so the fix gate has its covariance
        self.smoother.add_fix(position_geo_m)
        self._update()

    def _new_keyframe(self, time_s: float) -> None:
        self.smoother.add_keyframe(time_s, self._odometry, self._gravity)
        self._update()

    def _update(self) -> None:
        self.smoother.update()
        moved = self.smoother.moved_keyframes(self._refuse_t, self._refuse_r)
        if moved:
            self._refuse(set(moved))

    def on_frame(self, frame: Frame, refuse_frames: int | None = None) -> FuseStats | None:
        """Fuse a camera frame at the smoothed pose, then take the next step of a scheduled
        re-fusion: ``refuse_frames`` stored frames (None: ``map.refuse_frames_per_frame``, and
        never more); returns what the fusion did (None before any pose)."""
        stats = self._fuse_frame(frame)
        step = self._refuse_per_frame
        self.step_refusion(step if refuse_frames is None else max(min(refuse_frames, step), 0))
        return stats

    def camera_of(self, frame: Frame) -> CameraModel | None:
        """The configured camera that took ``frame`` (None: no camera of that name)."""
        if frame.camera is None:
            return self.camera
        return self.cameras.get(frame.camera) if isinstance(frame.camera, str) else None

    def _fuse_frame(self, frame: Frame) -> FuseStats | None:
        import time

        camera = self.camera_of(frame)
        if camera is None:
            known = ", ".join(self.cameras)
            self._ignore_frame(f"camera {frame.camera!r} is not configured (cameras: {known})",
                               str(frame.camera))  # fmt: skip
            return None
        name = camera.name
        fault = frame_fault(frame, self._last_frame_time.get(name, -math.inf), camera)
        if fault is None and self._odometry is not None:
            age = self._odometry_time - frame_time_s(frame)
            if age > self.config.map.frame_max_age_s:
                fault = f"late ({age:.2f} s behind the odometry)"
        if fault is not None:
            self._ignore_frame(fault, name)
            return None
        self._last_frame_time[name] = float(frame.time_s)
        stereo_matched = (
            frame.depth_m is None and frame.left is not None and frame.right is not None
        )
        if stereo_matched:
            frame = self._stereo_depth(frame, camera)
        if self._odometry is None or not self.smoother.keyframes or frame.depth_m is None:
            self._ignore_frame("no pose or depth", name)
            return None
        started = time.perf_counter()
        T, cov = self._tilted(*self.smoother.pose_at(self._odometry), self._gravity)
        # The configured mount, not frame.T_body_cam: a log stores it as a quaternion, which does not
        # round-trip to the same matrix bits, and a replay must reproduce the run exactly.
        stats = self._fuse(frame.depth_m, frame.K, camera, T, cov, frame.time_s, stereo_matched)
        self.stats.last_fuse = stats
        if not stats.ignored:
            self._note_change(*stats.window)
        if stats.ignored:  # nothing of it in the map: keep it out of the history and the ICP too
            self._ignore_frame(stats.ignored, name, warn=False)  # the map warned already
            return stats
        index = len(self.smoother.keyframes) - 1
        kf = self.smoother.keyframes[index]
        # the first camera's frames set the pose a keyframe was fused at and register it
        if kf.fused_pose is None and camera is self.camera:
            kf.fused_pose = self.smoother.estimate[index].copy()
            if self.config.map.icp:
                icp_started = time.perf_counter()
                self._register_keyframe(index, frame)
                self.stats.registrations += 1
                self.stats.registration_time_s += time.perf_counter() - icp_started
                started += time.perf_counter() - icp_started  # not fusion time
        self.history.append(
            StoredFrame(
                frame.time_s,
                frame.depth_m,
                frame.K,
                name,
                index,
                invert(kf.odometry) @ self._odometry,
                stats.window,
                stereo_matched,
                self._gravity,
            )
        )
        if self._job is not None and _overlaps(stats.window, self._job.window):
            self._job.frames.append(self.history[-1])  # its cells are being rebuilt: it goes in too
        if len(self.history) > self.history_frames:
            self.history.pop(0)
        self.stats.frames += 1
        self.stats.frames_by_camera[name] = self.stats.frames_by_camera.get(name, 0) + 1
        self.stats.fuse_time_s += time.perf_counter() - started
        return stats

    def _tilted(
        self, T: np.ndarray, cov: np.ndarray, gravity_body: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """A frame's pose and covariance with its inclinometer reading fused in, with
        ``map.frame_inclinometer`` (off, or no reading: as given)."""
        if gravity_body is None or not self.config.map.frame_inclinometer:
            return T, cov
        p = self.smoother.params
        return inclinometer_update(
            T, cov, gravity_body, self.smoother.gravity_map, p.inclinometer_sigma_rad,
            rocking_sigma_rad=p.wall_tilt_sigma_rad,
        )  # fmt: skip

    def _ignore_frame(self, reason: str, camera: str, warn: bool = True) -> None:
        self.stats.frames_ignored += 1
        self.stats.ignored_reasons[reason] = self.stats.ignored_reasons.get(reason, 0) + 1
        self.stats.ignored_by_camera[camera] = self.stats.ignored_by_camera.get(camera, 0) + 1
        if warn:
            where = "" if camera == self.camera.name else f" of camera {camera!r}"
            warnings.warn(f"camera frame{where} ignored: {reason}", stacklevel=3)

    def _check_disparity_range(self, camera: CameraModel) -> None:
        """Warn when SGBM's disparity range cannot reach the nearest wall the camera sees: nearer
        surfaces then mismatch (a 1280x960 camera with the default 96 px maps its frames
        centimetres off), with no error to show for it."""
        c = camera.config
        needed = camera.disparities_needed_px()
        if needed > c.sgbm_num_disparities:
            reach = camera.K[0, 0] * camera.baseline_m / c.sgbm_num_disparities
            warnings.warn(
                f"camera {camera.name!r}: sgbm_num_disparities {c.sgbm_num_disparities} px reaches "
                f"depths down to {reach:.2f} m, but the wall is {camera.nearest_wall_depth_m():.2f}"
                f" m away at the image's edge: set cameras[].sgbm_num_disparities to at least "
                f"{needed}",
                stacklevel=3,
            )

    def _stereo_depth(self, frame: Frame, camera: CameraModel) -> Frame:
        """A stereo-only frame: depth from OpenCV SGBM on its rectified pair."""
        from dataclasses import replace

        from travmap.sensing.stereo import StereoMatcher

        if camera.name not in self._matchers:
            self._matchers[camera.name] = StereoMatcher(camera.config)
            self._check_disparity_range(camera)
        baseline = frame.baseline_m or camera.baseline_m
        matcher = self._matchers[camera.name]
        return replace(frame, depth_m=matcher.depth(frame.left, frame.right, frame.K, baseline))

    def _register_keyframe(self, index: int, frame: Frame) -> None:
        """ICP of this keyframe's first frame against the previous keyframe's; a factor when it converges."""
        from travmap.mapping.registration import register
        from travmap.sensing.camera import depth_to_points

        points_cam, depth = depth_to_points(frame.depth_m, frame.K, stride=3)
        # only what the camera can measure: a corrupt frame's absurd depths or intrinsics would
        # otherwise reach open3d's voxel grid (whose index overflows) and the ICP
        c = self.config.camera
        reach = (depth >= c.min_depth_m) & (depth <= c.max_depth_m)
        reach &= np.linalg.norm(points_cam, axis=1) <= 2.0 * c.max_depth_m
        points_cam = points_cam[reach]
        mount = self.camera.T_body_cam
        cloud = points_cam @ mount[:3, :3].T + mount[:3, 3]  # in the body frame
        previous = self._keyframe_cloud
        self._keyframe_cloud = (index, cloud)
        if previous is None or previous[0] != index - 1 or len(cloud) < 50 or len(previous[1]) < 50:
            return
        est = self.smoother.estimate
        initial = invert(est[index - 1]) @ est[index]
        try:
            result = register(cloud, previous[1], initial, voxel_m=self.config.map.icp_voxel_m)
        except ValueError:
            return
        # open3d's multi-threaded sums differ between runs at ~1e-15; rounded, a replay reproduces a run.
        self.smoother.add_registration(
            index - 1,
            index,
            round_significant(result.T_target_source, 9),
            round_significant(result.information, 6),
            round(result.fitness, 6),
        )

    def _fuse(
        self, depth, K, camera: CameraModel, T, cov, time_s, stereo_matched: bool = False
    ) -> FuseStats:
        stats = fuse_depth(self.map, depth, K, camera, T, cov, time_s, stereo_matched)
        self.stats.count_alignment(camera.name, stats)
        return stats

    # --------------------------------------------------------------- re-fusion

    def _refuse(self, moved: set[int]) -> None:
        """Schedule the re-fusion of what the moved keyframes' frames saw (see :class:`RefusionJob`);
        a job under way finishes first, then the next one covers every keyframe moved meanwhile."""
        self._moved_pending |= moved
        if self._job is None:
            self._start_refusion()

    def _start_refusion(self) -> None:
        moved, self._moved_pending = self._moved_pending, set()
        affected = [f for f in self.history if f.keyframe in moved]
        if not affected:
            for kf in moved:
                self.smoother.keyframes[kf].fused_pose = self.smoother.estimate[kf].copy()
            return
        r0 = min(f.window[0] for f in affected)
        r1 = max(f.window[1] for f in affected)
        c0 = min(f.window[2] for f in affected)
        c1 = max(f.window[3] for f in affected)
        overlapping = [f for f in self.history if _overlaps(f.window, (r0, r1, c0, c1))]
        self.stats.frames_dropped_from_refusion += max(len(overlapping) - self._refuse_max, 0)
        scratch = self.map.blank_window(r0, r1, c0, c1)
        self._job = RefusionJob((r0, r1, c0, c1), overlapping[-self._refuse_max :], scratch)
        # the poses the frames are now being re-fused with: the next moves are measured from them
        for kf in self.smoother.active_keyframes():
            if kf.fused_pose is not None:
                kf.fused_pose = self.smoother.estimate[kf.key].copy()

    def step_refusion(self, max_frames: int) -> None:
        """Re-fuse up to max_frames stored frames of the job under way; swap its window into the
        map when the last one is in (the map keeps its previous cells until then)."""
        job = self._job
        if job is None:
            return
        for f in job.frames[job.done : job.done + max_frames]:
            job.done += 1
            cov = self.smoother.marginal_or_none(f.keyframe)
            if cov is None:  # its keyframe left the smoother long ago
                self.stats.frames_dropped_from_refusion += 1
                continue
            T, cov = self._tilted(
                self.smoother.estimate[f.keyframe] @ f.T_keyframe_body, cov, f.gravity_body
            )
            camera = self.cameras[f.camera]
            # (the scratch window drops what falls outside it)
            fuse_depth(job.scratch, f.depth_m, f.K, camera, T, cov, f.time_s, f.stereo_matched)
            self.stats.frames_refused += 1
        if job.done < len(job.frames):
            return
        # cells only frames left out of the job saw (the cap, or keyframes gone from the
        # smoother) keep what they had: a re-fusion never turns a known cell unknown
        self.map.replace_window(job.window[0], job.window[2], job.scratch, keep_unknown=True)
        self._note_change(*job.window)
        self.stats.refusions += 1
        self._job = None
        if self._moved_pending:
            self._start_refusion()

    def finish_refusion(self) -> None:
        """Complete every scheduled re-fusion now (the end of a session: the final map)."""
        while self._job is not None:
            self.step_refusion(len(self._job.frames))

    @property
    def refusion_pending(self) -> bool:
        return self._job is not None

    @property
    def registration_pending(self) -> bool:
        """The newest keyframe's ICP registration runs with the next fused frame."""
        keyframes = self.smoother.keyframes
        return bool(self.config.map.icp and keyframes and keyframes[-1].fused_pose is None)

    def _note_change(self, r0: int, r1: int, c0: int, c1: int) -> None:
        if r1 <= r0 or c1 <= c0:
            return
        w = self._changed
        self._changed = (r0, r1, c0, c1) if w is None else (
            min(w[0], r0), max(w[1], r1), min(w[2], c0), max(w[3], c1))  # fmt: skip

    def take_changed_window(self) -> tuple[int, int, int, int] | None:
        """Map cells rows [r0, r1) x cols [c0, c1) that fusions and re-fusions changed since the
        last call (None: nothing changed); the next call starts afresh."""
        window, self._changed = self._changed, None
        return window

    # --------------------------------------------------------------- outputs

    def current_pose(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(T_map_body 4x4, its 6x6 covariance in gtsam's order: rotation, translation, in B)."""
        if self._odometry is None or not self.smoother.keyframes:
            return None
        return self._tilted(*self.smoother.pose_at(self._odometry), self._gravity)

    def trajectory(self) -> np.ndarray:
        """The smoothed keyframe poses as (N, 3) planar (x_m, y_m, yaw_rad) in M, oldest first."""
        poses = [self.smoother.estimate[kf.key] for kf in self.smoother.keyframes]
        if not poses:
            return np.zeros((0, 3))
        T = np.stack(poses)
        return np.stack([T[:, 0, 3], T[:, 1, 3], np.arctan2(T[:, 1, 0], T[:, 0, 0])], axis=1)


def frame_view(
    camera: CameraModel, T_map_cam: np.ndarray, stereo_matched: bool = False
) -> FrameView:
    """What the fusion needs of the camera beyond the points (its centre, alignment, floor, and
    for a depth SGBM matched on the frame's pair, how many pixels share one error and the error
    that repeats from frame to frame)."""
    c = camera.config
    return FrameView(
        T_map_cam[:3, 3].copy(),
        c.align_to_map,
        c.occlusion_bound,
        c.cell_sigma_floor_m,
        c.sgbm_correlated_points if stereo_matched else 1.0,
        c.sgbm_repeating_sigma_m if stereo_matched else 0.0,
    )


def fuse_depth(
    elevation_map: ElevationMap,
    depth_m,
    K,
    camera: CameraModel,
    T_map_body,
    cov,
    time_s,
    stereo_matched: bool = False,
) -> FuseStats:
    """Project a depth image [row, col] (m) of ``camera`` at body pose T_map_body (covariance
    ``cov``) and fuse it into ``elevation_map`` with what the camera's config asks for
    (``stereo_matched``: the depth is SGBM's on the frame's pair)."""
    T_map_cam = T_map_body @ camera.T_body_cam
    points, variance = project_depth(depth_m, camera, T_map_cam, K=K)
    view = frame_view(camera, T_map_cam, stereo_matched)
    return elevation_map.fuse_points(points, variance, T_map_body, cov, time_s, view=view)


def _vector3(values) -> list[float]:
    """Three numbers from a JSON list (ValueError otherwise)."""
    if not isinstance(values, list | tuple) or len(values) != 3:
        raise ValueError(f"expected 3 numbers, got {values!r:.60}")
    return [float(v) for v in values]


def frame_time_s(frame: Frame) -> float:
    """A frame's time (s), NaN when it is not a number."""
    try:
        return float(frame.time_s)
    except (TypeError, ValueError):
        return math.nan


def frame_fault(frame: Frame, last_time_s: float = -math.inf, camera=None) -> str | None:
    """Why a camera frame cannot be fused (None when it can): bad time, order, image or
    intrinsics, or (given the :class:`CameraModel` that took it) images not of its size."""
    t = frame_time_s(frame)
    if not math.isfinite(t):
        if isinstance(frame.time_s, numbers.Real):
            return "time not finite"
        return f"time {frame.time_s!r} is not a number"
    if t < last_time_s:
        return "out of order (time before the previous frame)"
    K = np.asarray(frame.K) if frame.K is not None else None
    if K is None or K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        return "intrinsics K not a finite 3x3 matrix with positive focal lengths"
    images = [("depth", frame.depth_m)] if frame.depth_m is not None else []
    images += [
        (n, im) for n, im in (("left", frame.left), ("right", frame.right)) if im is not None
    ]
    if not images:
        return "no depth and no stereo pair"
    shapes = set()
    for name, image in images:
        image = np.asarray(image)
        if image.ndim != 2 or image.size == 0 or image.dtype.kind not in "fiu":
            return f"{name} image is not a non-empty 2-D numeric array (shape {image.shape})"
        shapes.add(image.shape)
    if len(shapes) > 1:
        return f"images of different shapes {sorted(shapes)}"
    h, w = shapes.pop()
    if camera is not None and (h, w) != (camera.height, camera.width):
        return (
            f"images {w}x{h} px, not the {camera.width}x{camera.height} of camera {camera.name!r}"
        )
    if not (0 <= K[0, 2] <= w and 0 <= K[1, 2] <= h):
        return f"principal point ({K[0, 2]:.0f}, {K[1, 2]:.0f}) px outside the {w}x{h} image"
    return None


def round_significant(values: np.ndarray, digits: int) -> np.ndarray:
    """Values rounded to ``digits`` significant digits (zeros stay zero)."""
    values = np.asarray(values, dtype=float)
    with np.errstate(divide="ignore"):
        magnitude = np.where(values == 0, 1.0, 10.0 ** np.floor(np.log10(np.abs(values))))
    return np.round(values / magnitude, digits - 1) * magnitude


def map_accuracy(elevation_map: ElevationMap, truth_m: np.ndarray) -> dict:
    """RMSE and calibration of a map against true cell heights (same grid), measured and interpolated apart.

    within_1_sigma / within_2_sigma: fraction of measured cells whose true height
    lies within +-1 / +-2 standard deviations (0.683 / 0.954 when calibrated).
    """
    m = elevation_map
    known = m.known & np.isfinite(truth_m)
    measured = known & ~m.interpolated
    interp = known & m.interpolated
    err = m.elevation - truth_m
    sigma = np.sqrt(m.variance)
    out = {
        "known_cells": int(known.sum()),
        "measured_cells": int(measured.sum()),
        "interpolated_cells": int(interp.sum()),
    }
    if measured.any():
        e, s = err[measured], sigma[measured]
        out.update(
            rmse_measured_m=float(np.sqrt(np.mean(e**2))),
            within_1_sigma=float(np.mean(np.abs(e) <= s)),
            within_2_sigma=float(np.mean(np.abs(e) <= 2 * s)),
            median_sigma_m=float(np.median(s)),
        )
    if interp.any():
        e, s = err[interp], sigma[interp]
        out.update(
            rmse_interpolated_m=float(np.sqrt(np.mean(e**2))),
            within_2_sigma_interpolated=float(np.mean(np.abs(e) <= 2 * s)),
        )
    return out


def local_accuracy(
    elevation_map: ElevationMap,
    truth_m: np.ndarray,
    mask: np.ndarray,
    centres_rc: np.ndarray,
    min_coverage: float = 0.9,
    remove_shift: bool = False,
    max_shift_cells: float = 3.0,
) -> dict:
    """The map as a region statistic sees it: at each centre (row, col) of ``centres_rc`` (N, 2),
    over the cells of ``mask`` (a boolean window, odd sides, e.g. the seal ring at the map's
    resolution) that are measured, the best-fit plane of map and of truth each removed (so the
    absolute offset and tilt of the pose do not count).

    With ``remove_shift``, the region's in-plane offset does not count either: the truth is
    resampled (cubic spline) at the sub-cell shift, at most ``max_shift_cells`` along each axis,
    that best fits the levelled map (Gauss-Newton on the plane and the shift together). A shift
    of the whole region is absolute pose error along the wall; a statistic of the region, like
    the ring's ISO parameters, does not see it.

    Returns the pooled RMS of the levelled map minus the levelled truth (``rmse_local_m``), the
    share of those residuals within 1 / 2 cell shape sigma (``shape_variance``: the pose error
    that levelling removes is not in it), the median ratio of the levelled map's Sq
    to the levelled truth's (``sq_ratio_median``, 1 when the map sees the roughness as it is),
    the centres used (those with at least ``min_coverage`` of the mask measured) and, with
    ``remove_shift``, the median length of the shifts removed (``shift_median_m``).
    """
    from scipy.ndimage import map_coordinates, spline_filter

    m = elevation_map
    mask = np.asarray(mask, dtype=bool)
    hy, hx = mask.shape[0] // 2, mask.shape[1] // 2
    dy, dx = np.nonzero(mask)
    offsets = np.stack([dy - hy, dx - hx], axis=1)
    design = np.column_stack([np.ones(len(dy)), dx - hx, dy - hy]).astype(float)
    coefficients = None
    if remove_shift:
        finite = np.isfinite(truth_m)
        coefficients = spline_filter(np.where(finite, truth_m, np.nanmean(truth_m)), order=3)

    def truth_at(rows, cols):
        return map_coordinates(coefficients, [rows, cols], order=3, prefilter=False, mode="nearest")

    residuals, sigmas, ratios, shifts = [], [], [], []
    for r, c in np.asarray(centres_rc, dtype=int):
        rows, cols = r + offsets[:, 0], c + offsets[:, 1]
        inside = (rows >= 0) & (rows < m.shape[0]) & (cols >= 0) & (cols < m.shape[1])
        if inside.mean() < min_coverage:
            continue
        rows, cols, a = rows[inside], cols[inside], design[inside]
        height, truth = m.elevation[rows, cols], truth_m[rows, cols]
        ok = m.known[rows, cols] & ~m.interpolated[rows, cols] & np.isfinite(truth)
        if ok.sum() < min_coverage * len(dy):
            continue
        rows, cols, a, height, truth = rows[ok], cols[ok], a[ok], height[ok], truth[ok]
        if remove_shift:
            shift = np.zeros(2)  # (rows, cols)
            for _ in range(4):
                rr, cc = rows + shift[0], cols + shift[1]
                truth = truth_at(rr, cc)
                g_row = truth_at(rr + 0.5, cc) - truth_at(rr - 0.5, cc)  # per cell
                g_col = truth_at(rr, cc + 0.5) - truth_at(rr, cc - 0.5)
                step = np.linalg.lstsq(
                    np.column_stack([a, g_row, g_col]), height - truth, rcond=None
                )[0][3:]
                shift = np.clip(shift + step, -max_shift_cells, max_shift_cells)
            truth = truth_at(rows + shift[0], cols + shift[1])
            shifts.append(float(np.hypot(*shift)) * m.resolution_m)
        level_map = height - a @ np.linalg.lstsq(a, height, rcond=None)[0]
        level_truth = truth - a @ np.linalg.lstsq(a, truth, rcond=None)[0]
        residuals.append(level_map - level_truth)
        sigmas.append(np.sqrt(m.shape_variance[rows, cols]))
        sq_truth = float(np.sqrt(np.mean(level_truth**2)))
        if sq_truth > 0:
            ratios.append(float(np.sqrt(np.mean(level_map**2))) / sq_truth)
    if not residuals:
        return {"centres": 0}
    e, s = np.concatenate(residuals), np.concatenate(sigmas)
    out = {
        "centres": len(residuals),
        "rmse_local_m": float(np.sqrt(np.mean(e**2))),
        "within_1_sigma_local": float(np.mean(np.abs(e) <= s)),
        "within_2_sigma_local": float(np.mean(np.abs(e) <= 2 * s)),
        "sq_ratio_median": float(np.median(ratios)) if ratios else math.nan,
    }
    if remove_shift:
        out["shift_median_m"] = float(np.median(shifts))
    return out
