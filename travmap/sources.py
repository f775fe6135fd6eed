"""Sources of a session's data: a recorded MCAP log, replayed as the same stream the live simulator gives.

Live (:func:`travmap.sim.mission.run_mission`) and replay (:func:`replay_log`)
both deliver ``on_message(topic, time_s, dict)`` for the JSON channels and
``on_frame(Frame)`` for camera frames, in time order, so a replay reproduces a run.
"""

from __future__ import annotations

from collections.abc import Callable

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


def replay_log(
    reader: LogReader,
    on_message: Callable[[str, float, dict], None] | None = None,
    on_frame: Callable[[Frame], None] | None = None,
    baseline_m: float = 0.0,
) -> int:
    """Feed a log's messages to the callbacks in time order; returns the number of frames delivered.

    A frame is emitted at each depth image, with the latest calibration, the
    static camera mount and the latest true pose (when the log has one).
    """
    K = None
    T_body_cam = np.eye(4)
    T_true = None
    frames = 0
    pending_stereo: dict[str, np.ndarray] = {}
    for msg in reader.messages():
        topic = msg.topic
        if topic in (topics.CAMERA_CALIBRATION, topics.CAMERA_RIGHT_CALIBRATION):
            if topic == topics.CAMERA_CALIBRATION:
                K = np.asarray(msg.data.K, dtype=float).reshape(3, 3)
            P = np.asarray(msg.data.P, dtype=float).reshape(3, 4)
            if P[0, 0] != 0 and P[0, 3] != 0:  # the right camera (older logs: on the left's topic)
                baseline_m = -P[0, 3] / P[0, 0]
        elif topic == topics.TF_STATIC:
            if msg.data.child_frame_id == topics.CAMERA_FRAME:
                T_body_cam = _matrix_from_transform(msg.data)
        elif topic == topics.TRUTH_POSE:
            T_true = _matrix_from_pose(msg.data)
        elif topic in (topics.CAMERA_LEFT, topics.CAMERA_RIGHT):
            pending_stereo[topic] = msg.image()
        elif topic == topics.CAMERA_DEPTH:
            if K is None:
                continue
            frames += 1
            if on_frame is not None:
                on_frame(
                    Frame(
                        msg.time_s,
                        msg.image().copy(),
                        pending_stereo.get(topics.CAMERA_LEFT),
                        pending_stereo.get(topics.CAMERA_RIGHT),
                        K,
                        baseline_m,
                        T_body_cam,
                        None if T_true is None else T_true.copy(),
                    )
                )
            pending_stereo = {}
        elif isinstance(msg.data, dict) and on_message is not None:
            on_message(topic, msg.time_s, msg.data)
    return frames
