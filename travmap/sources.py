"""Sources of a session's data: a recorded MCAP log, replayed as the same stream the live simulator gives.

Live (:func:`travmap.sim.mission.run_mission`) and replay (:func:`replay_log`)
both deliver ``on_message(topic, time_s, dict)`` for the JSON channels and
``on_frame(Frame)`` for camera frames, in time order, so a replay reproduces a run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from travmap.io import topics
from travmap.io.mcap_log import LogReader
from travmap.sensing.frame import Frame


def _matrix_from_transform(msg) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    q = msg.rotation
    T[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    T[:3, 3] = (msg.translation.x, msg.translation.y, msg.translation.z)
    return T


def _matrix_from_pose(msg) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    q = msg.pose.orientation
    T[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    p = msg.pose.position
    T[:3, 3] = (p.x, p.y, p.z)
    return T


@dataclass
class _CameraState:
    """What a replay knows of one camera so far: intrinsics, baseline, mount, stereo images."""

    K: np.ndarray | None = None
    baseline_m: float = 0.0
    T_body_cam: np.ndarray = field(default_factory=lambda: np.eye(4))
    pending_stereo: dict[str, np.ndarray] = field(default_factory=dict)


def replay_log(
    reader: LogReader,
    on_message: Callable[[str, float, dict], None] | None = None,
    on_frame: Callable[[Frame], None] | None = None,
    baseline_m: float = 0.0,
) -> int:
    """Feed a log's messages to the callbacks in time order; returns the number of frames delivered.

    A frame is emitted at each depth image of each camera (the first on /camera/..., the others
    on /cameras/NAME/..., see :mod:`travmap.io.topics`), with that camera's latest calibration,
    its static mount and the latest true pose (when the log has one); ``Frame.camera`` names the
    camera (None for the first).
    """
    cameras: dict[str | None, _CameraState] = {}
    T_true = None
    frames = 0

    def camera(name: str | None) -> _CameraState:
        if name not in cameras:
            cameras[name] = _CameraState(baseline_m=baseline_m)
        return cameras[name]

    for msg in reader.messages():
        topic = msg.topic
        part = topics.camera_of_topic(topic)
        if topic == topics.TF_STATIC:
            is_camera, name = topics.camera_of_frame_id(msg.data.child_frame_id)
            if is_camera:
                camera(name).T_body_cam = _matrix_from_transform(msg.data)
        elif topic == topics.TRUTH_POSE:
            T_true = _matrix_from_pose(msg.data)
        elif part is not None and part[1] in ("calibration", "right/calibration"):
            state = camera(part[0])
            if part[1] == "calibration":
                state.K = np.asarray(msg.data.K, dtype=float).reshape(3, 3)
            P = np.asarray(msg.data.P, dtype=float).reshape(3, 4)
            if P[0, 0] != 0 and P[0, 3] != 0:  # the right camera (older logs: on the left's topic)
                state.baseline_m = -P[0, 3] / P[0, 0]
        elif part is not None and part[1] in ("left", "right"):
            camera(part[0]).pending_stereo[part[1]] = msg.image()
        elif part is not None and part[1] == "depth":
            state = camera(part[0])
            if state.K is None:
                continue
            frames += 1
            if on_frame is not None:
                on_frame(
                    Frame(
                        msg.time_s,
                        msg.image().copy(),
                        state.pending_stereo.get("left"),
                        state.pending_stereo.get("right"),
                        state.K,
                        state.baseline_m,
                        state.T_body_cam,
                        None if T_true is None else T_true.copy(),
                        camera=part[0],
                    )
                )
            state.pending_stereo = {}
        elif isinstance(msg.data, dict) and on_message is not None:
            on_message(topic, msg.time_s, msg.data)
    return frames
