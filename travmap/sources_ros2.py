"""A ROS 2 bag (MCAP, e.g. ``ros2 bag record -s mcap``) as a travmap source: the same
(topic, time_s, dict) messages and camera frames a simulated mission or a travmap log gives.

Topic names and frames come from the ``ros2`` config section. Depth images (16UC1, 32FC1) with
their CameraInfo, or, without depth, a rectified stereo pair (left and right with their
CameraInfo; SGBM in the mapper); nav_msgs/Odometry (planar x, y, yaw of its pose, in
``ros2.odometry_frame``); gravity from sensor_msgs/Imu's linear acceleration (in the body frame,
the camera's frame, or a frame /tf_static places on the body); NavSatFix fixes (WGS84, turned
into the configured CRS); travmap_msgs/AdhesionMeasurement. Times are seconds since the bag's
first message. A recording that cannot be replayed (no CameraInfo, an unknown encoding, images
whose size disagrees with their CameraInfo, odometry in another frame, none of the topics)
raises :class:`TravmapError` naming the topic and the problem; a single bad message later on is
left out and counted (``left_out``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from travmap.errors import TravmapError
from travmap.io import ros2, topics
from travmap.sensing.frame import Frame


def is_ros2_bag(path: str | Path) -> bool:
    """An MCAP file whose schemas are ROS 2 message definitions (or with the ros2 profile)."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as fh:
            if fh.read(8) != b"\x89MCAP0\r\n":
                return False
            fh.seek(0)
            reader = make_reader(fh)
            if reader.get_header().profile == "ros2":
                return True
            summary = reader.get_summary()
            return summary is not None and any(
                s.encoding == "ros2msg" for s in summary.schemas.values()
            )
    except Exception:  # noqa: BLE001 - anything unreadable is not a ROS 2 bag
        return False


@dataclass
class Ros2Replay:
    """What a replay delivered and what it left out (reason -> count)."""

    frames: int = 0
    messages: int = 0
    left_out: dict[str, int] = field(default_factory=dict)

    def leave_out(self, topic: str, why: str) -> None:
        key = f"{topic}: {why}"
        self.left_out[key] = self.left_out.get(key, 0) + 1


def _bag_topics(path: Path) -> dict[str, str]:
    """{topic: schema name} of a bag (from its summary, else by reading it)."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        if summary is not None:
            return {
                ch.topic: summary.schemas[ch.schema_id].name if ch.schema_id else ""
                for ch in summary.channels.values()
            }
        found = {}
        for schema, channel, _ in reader.iter_messages():
            found[channel.topic] = schema.name if schema else ""
        return found


def check_bag(path: Path, names) -> dict[str, str]:
    """The bag's topics, after the checks a replay needs; raises TravmapError naming the topic."""
    present = _bag_topics(path)
    wanted = [
        names.depth_topic, names.depth_info_topic, names.left_topic, names.right_topic,
        names.odometry_topic, names.imu_topic, names.fix_topic, names.adhesion_topic,
    ]  # fmt: skip
    if not any(t in present for t in wanted):
        raise TravmapError(
            f"{path}: none of the configured ros2 topics ({', '.join(wanted)}) is in the bag; "
            f"it has {', '.join(sorted(present)) or 'no topics'} (set them in the ros2 section)"
        )
    if names.depth_topic in present:
        needed = [(names.depth_topic, "sensor_msgs/msg/Image"),
                  (names.depth_info_topic, "sensor_msgs/msg/CameraInfo")]  # fmt: skip
    elif names.left_topic in present or names.right_topic in present:
        needed = [(t, "sensor_msgs/msg/Image") for t in (names.left_topic, names.right_topic)]
        needed += [(t, "sensor_msgs/msg/CameraInfo")
                   for t in (names.left_info_topic, names.right_info_topic)]  # fmt: skip
    else:
        raise TravmapError(
            f"{path}: no camera images: neither {names.depth_topic} (depth) nor "
            f"{names.left_topic} + {names.right_topic} (a stereo pair)"
        )
    for topic, schema in needed:
        if topic not in present:
            raise TravmapError(f"{path}: {topic}: missing ({schema} needed for the camera)")
        if present[topic] != schema:
            raise TravmapError(f"{path}: {topic}: {present[topic]}, expected {schema}")
    return present


class _Ros2Stream:
    """The per-message conversions of one replay (state: calibration, mount, odometry)."""

    def __init__(self, path: Path, config, on_message, on_frame, result: Ros2Replay):
        from travmap.frames import Georeference
        from travmap.sensing.camera import CameraModel

        self.path, self.names, self.result = path, config.ros2, result
        self.on_message, self.on_frame = on_message, on_frame
        self.georef = Georeference.from_config(config.georeference)
        self.T_body_cam = CameraModel(config.camera).T_body_cam
        self.static: dict[str, tuple[str, np.ndarray]] = {}  # child -> (parent, T_parent_child)
        self.info: dict[str, tuple[np.ndarray, int, int, float]] = {}
        self.checked: set[str] = set()
        self.pending: dict[str, tuple[int, np.ndarray, str]] = {}  # stereo halves by topic
        self.distance_m, self.last_xy = 0.0, None
        self.to_crs = None

    def fail_or_leave_out(self, topic: str, why: str) -> None:
        """The first message of a topic that is wrong stops the replay; later ones are counted."""
        if topic not in self.checked:
            raise TravmapError(f"{self.path}: {topic}: {why}")
        self.result.leave_out(topic, why)

    def mount(self, frame_id: str) -> np.ndarray | None:
        """T_body_frame from /tf_static (a chain up to the body frame), else None."""
        T, frame = np.eye(4), frame_id
        for _ in range(16):
            if frame == self.names.body_frame:
                return T
            if frame not in self.static:
                return None
            parent, T_parent_child = self.static[frame]
            T, frame = T_parent_child @ T, parent
        return None

    # -------------------------------------------------------------- per topic

    def tf_static(self, t_s, msg) -> None:
        for tf in msg.transforms:
            tr = tf.transform
            T = ros2.matrix_of(tr.translation, tr.rotation)
            self.static[tf.child_frame_id] = (tf.header.frame_id, T)

    def camera_info(self, topic, msg) -> None:
        K = np.asarray(msg.k, float).reshape(3, 3)
        P = np.asarray(msg.p, float).reshape(3, 4)
        baseline = -P[0, 3] / P[0, 0] if P[0, 0] and P[0, 3] else 0.0
        if not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
            self.fail_or_leave_out(topic, f"intrinsics K {K.ravel().tolist()} are not a camera's")
            return
        self.info[topic] = (K, int(msg.width), int(msg.height), baseline)
        self.checked.add(topic)

    def image(self, topic, info_topic, msg, depth: bool):
        """The [row, col] array of an image message, checked against its CameraInfo; None when
        it is left out."""
        if info_topic not in self.info:
            self.fail_or_leave_out(topic, f"no CameraInfo on {info_topic} before the image")
            return None
        _, width, height, _ = self.info[info_topic]
        if depth and msg.encoding not in ("32FC1", "16UC1"):
            self.fail_or_leave_out(topic, f"depth encoding {msg.encoding!r}: 16UC1 or 32FC1")
            return None
        if (int(msg.width), int(msg.height)) != (width, height):
            self.fail_or_leave_out(topic, f"image of {msg.width}x{msg.height} but its CameraInfo "
                                          f"on {info_topic} says {width}x{height}")  # fmt: skip
            return None
        try:
            array = ros2.image_array(msg, self.names.depth_scale_m)
        except ValueError as exc:
            self.fail_or_leave_out(topic, str(exc))
            return None
        self.checked.add(topic)
        return array

    def camera_mount(self, frame_id: str) -> np.ndarray:
        T = self.mount(frame_id) if frame_id else None
        return self.T_body_cam if T is None else T

    def depth(self, t_s, msg) -> None:
        depth = self.image(self.names.depth_topic, self.names.depth_info_topic, msg, True)
        if depth is None:
            return
        K, _, _, _ = self.info[self.names.depth_info_topic]
        baseline = self.info.get(self.names.right_info_topic, (None, 0, 0, 0.0))[3]
        self.deliver(Frame(t_s, depth, None, None, K, baseline,
                           self.camera_mount(msg.header.frame_id)))  # fmt: skip

    def stereo(self, topic, info_topic, t_s, msg) -> None:
        image = self.image(topic, info_topic, msg, False)
        if image is None:
            return
        stamp = ros2.stamp_ns(msg.header.stamp)
        self.pending[topic] = (stamp, image, msg.header.frame_id)
        left = self.pending.get(self.names.left_topic)
        right = self.pending.get(self.names.right_topic)
        if left is None or right is None or left[0] != right[0]:
            return
        K, _, _, _ = self.info[self.names.left_info_topic]
        baseline = self.info[self.names.right_info_topic][3]
        if baseline <= 0:
            self.fail_or_leave_out(self.names.right_info_topic,
                                   "no baseline: P[0, 3] must be -fx * baseline")  # fmt: skip
            return
        self.pending.clear()
        self.deliver(Frame(t_s, None, left[1], right[1], K, baseline, self.camera_mount(left[2])))

    def deliver(self, frame: Frame) -> None:
        self.result.frames += 1
        if self.on_frame is not None:
            self.on_frame(frame)

    def odometry(self, t_s, msg) -> None:
        topic = self.names.odometry_topic
        if msg.header.frame_id != self.names.odometry_frame:
            self.fail_or_leave_out(topic, f"odometry in frame {msg.header.frame_id!r}, "
                                          f"configured ros2.odometry_frame is "
                                          f"{self.names.odometry_frame!r}")  # fmt: skip
            return
        self.checked.add(topic)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        if self.last_xy is not None:
            self.distance_m += math.hypot(p.x - self.last_xy[0], p.y - self.last_xy[1])
        self.last_xy = (p.x, p.y)
        self.emit(
            topics.ODOMETRY,
            t_s,
            {"x_m": p.x, "y_m": p.y, "yaw_rad": yaw, "distance_m": self.distance_m},
        )

    def imu(self, t_s, msg) -> None:
        topic = self.names.imu_topic
        a = msg.linear_acceleration
        specific_force = np.array([a.x, a.y, a.z], float)
        norm = float(np.linalg.norm(specific_force))
        if not np.isfinite(norm) or norm < 1.0:
            self.result.leave_out(topic, "no gravity in the linear acceleration")
            return
        T = self.mount(msg.header.frame_id) if msg.header.frame_id else np.eye(4)
        if T is None:
            self.fail_or_leave_out(topic, f"frame {msg.header.frame_id!r} is not placed on "
                                          f"{self.names.body_frame!r} by /tf_static")  # fmt: skip
            return
        self.checked.add(topic)
        gravity_body = T[:3, :3] @ (-specific_force / norm)
        self.emit(topics.INCLINOMETER, t_s, {"gravity_body": gravity_body.tolist()})

    def fix(self, t_s, msg) -> None:
        from pyproj import Transformer

        if msg.status.status < 0:
            self.result.leave_out(self.names.fix_topic, "no fix (status < 0)")
            return
        if self.to_crs is None:
            self.to_crs = Transformer.from_crs("EPSG:4979", self.georef.crs, always_xy=True)
        e, n, h = self.to_crs.transform(msg.longitude, msg.latitude, msg.altitude)
        sigma = math.sqrt(max(float(msg.position_covariance[0]), 0.0))
        self.emit(
            topics.GEO_FIX,
            t_s,
            {"position_geo_m": [e, n, h], "sigma_m": sigma, "crs": self.georef.crs_name},
        )

    def adhesion(self, t_s, msg) -> None:
        self.emit(topics.ADHESION_MEASURED, t_s, {
            "u_chamber_pa": list(msg.u_chamber_pa), "wheel_loads_n": list(msg.wheel_loads_n),
            "fz_n": msg.fz_n, "x_f_m": msg.x_f_m, "y_f_m": msg.y_f_m, "s_a": msg.s_a,
            "pump_flow_m3_s": getattr(msg, "pump_flow_m3_s", float("nan")),
        })  # fmt: skip

    def emit(self, topic, t_s, data) -> None:
        self.result.messages += 1
        if self.on_message is not None:
            self.on_message(topic, t_s, data)


def replay_ros2(
    path: str | Path,
    config,
    on_message: Callable[[str, float, dict], None] | None = None,
    on_frame: Callable[[Frame], None] | None = None,
) -> Ros2Replay:
    """Feed a ROS 2 bag's messages to the callbacks in time order (see the module docstring)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    if not path.is_file():
        raise TravmapError(f"{path}: ROS 2 bag not found")
    present = check_bag(path, config.ros2)
    names, result = config.ros2, Ros2Replay()
    stream = _Ros2Stream(path, config, on_message, on_frame, result)
    handlers = {
        topics.TF_STATIC: lambda t, m: stream.tf_static(t, m),
        names.depth_info_topic: lambda t, m: stream.camera_info(names.depth_info_topic, m),
        names.left_info_topic: lambda t, m: stream.camera_info(names.left_info_topic, m),
        names.right_info_topic: lambda t, m: stream.camera_info(names.right_info_topic, m),
        names.depth_topic: stream.depth,
        names.left_topic: lambda t, m: stream.stereo(names.left_topic, names.left_info_topic, t, m),
        names.right_topic: lambda t, m: stream.stereo(
            names.right_topic, names.right_info_topic, t, m
        ),
        names.odometry_topic: stream.odometry,
        names.imu_topic: stream.imu,
        names.fix_topic: stream.fix,
        names.adhesion_topic: stream.adhesion,
    }
    if names.depth_topic in present:  # a bag with both: depth wins, the pair is not read
        for topic in (names.left_topic, names.right_topic):
            handlers.pop(topic, None)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        t0 = None
        for _, channel, message, ros_msg in reader.iter_decoded_messages(
            topics=list(handlers), log_time_order=True
        ):
            t0 = message.log_time if t0 is None else t0
            stamp = getattr(getattr(ros_msg, "header", None), "stamp", None)
            t_ns = ros2.stamp_ns(stamp) if stamp is not None and stamp.sec else message.log_time
            handlers[channel.topic]((t_ns - t0) * 1e-9, ros_msg)
    return result
