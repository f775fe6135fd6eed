"""Mission logs in MCAP (opens in Foxglove): record and read back.

Channels use Foxglove's well-known protobuf schemas where one fits
(``foxglove.RawImage`` for depth and grey images, ``foxglove.CameraCalibration``,
``foxglove.FrameTransform`` for the TF tree, ``foxglove.PoseInFrame`` for poses,
``foxglove.PosesInFrame`` for the trajectory, ``foxglove.Grid`` for maps) and
JSON for the rest, each with the JSON schema generated from its typed model in
:mod:`travmap.io.messages` (strict JSON: a non-finite number is ``null``). The
file's metadata record ``travmap`` holds the format version, the travmap
version, the epoch, the full config (YAML) and the wall's family, class and seed.

Stamps (log_time = publish_time = the protobuf timestamps) are nanoseconds of a
real epoch: ``epoch_ns`` (the metadata's ``epoch_ns``, UTC) plus the time since
the mission start; :class:`LogMessage` gives the time since the start back.
Messages are written in time order into zstd chunks of at most ``chunk_size``
bytes; an image is larger than a chunk, so it is flushed as soon as it is
written. A log cut off in the middle (a killed run) reads up to the last
complete chunk, with a warning.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from travmap.errors import TravmapError
from travmap.io.files import json_safe
from travmap.io.messages import MESSAGE_MODELS, json_schema_bytes

LOG_FORMAT_VERSION = "1"
METADATA_NAME = "travmap"
DEFAULT_CHUNK_BYTES = 64 * 1024


def _timestamp(stamp_ns: int):
    from google.protobuf.timestamp_pb2 import Timestamp

    return Timestamp(seconds=stamp_ns // 1_000_000_000, nanos=stamp_ns % 1_000_000_000)


def _quaternion_xyzw(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return float(x), float(y), float(z), float(w)


class LogWriter:
    """Writes one mission to an MCAP file. Use as a context manager, or call :meth:`close`.

    Every ``t_ns`` argument is the time since the mission start (ns); ``epoch_ns``
    (ns since 1970-01-01 UTC) is added to make the stamps.
    """

    def __init__(
        self,
        path: str | Path,
        metadata: dict[str, str],
        chunk_bytes: int = DEFAULT_CHUNK_BYTES,
        epoch_ns: int = 0,
    ):
        from mcap.writer import CompressionType, Writer

        from travmap import __version__

        self.path = Path(path)
        try:
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise TravmapError(
                f"{self.path}: cannot write the log ({exc.strerror or exc})"
            ) from None
        self._writer = Writer(self._file, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"travmap {__version__}")
        self.epoch_ns = int(epoch_ns)
        meta = {
            "format_version": LOG_FORMAT_VERSION,
            "travmap_version": __version__,
            "epoch_ns": str(self.epoch_ns),
            **metadata,
        }
        self._writer.add_metadata(METADATA_NAME, {k: str(v) for k, v in meta.items()})
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self._closed = False
        # Called with (topic, t_ns, data) for every message written: a JSON dict or a protobuf
        # (a ROS 2 bag written live beside the log hangs here).
        self.tee = None

    def _channel(
        self, topic: str, schema_name: str, encoding: str, schema_data: bytes, schema_encoding: str
    ) -> int:
        if topic not in self._channels:
            if schema_name not in self._schemas:
                self._schemas[schema_name] = self._writer.register_schema(
                    schema_name, schema_encoding, schema_data
                )
            self._channels[topic] = self._writer.register_channel(
                topic, encoding, self._schemas[schema_name]
            )
        return self._channels[topic]

    def write_json(self, topic: str, t_ns: int, data: dict[str, Any], schema_name: str) -> None:
        """A JSON message of a :mod:`travmap.io.messages` model (by schema name); strict JSON."""
        if schema_name not in MESSAGE_MODELS:
            raise ValueError(f"{topic}: unknown message schema {schema_name!r}")
        schema = json_schema_bytes(schema_name)  # generated once per name
        channel = self._channel(topic, schema_name, "json", schema, "jsonschema")
        safe = json_safe(data)
        self._add(topic, channel, t_ns, json.dumps(safe, allow_nan=False).encode())
        if self.tee is not None:
            self.tee(topic, t_ns, safe)

    def write_proto(self, topic: str, t_ns: int, message) -> None:
        """A protobuf message (a Foxglove schema)."""
        from mcap_protobuf.schema import build_file_descriptor_set

        name = message.DESCRIPTOR.full_name
        if name not in self._schemas:
            data = build_file_descriptor_set(type(message)).SerializeToString()
        else:
            data = b""
        channel = self._channel(topic, name, "protobuf", data, "protobuf")
        self._add(topic, channel, t_ns, message.SerializeToString())
        if self.tee is not None:
            self.tee(topic, t_ns, message)

    def _add(self, topic: str, channel: int, t_ns: int, data: bytes) -> None:
        try:
            stamp = self.epoch_ns + t_ns
            self._writer.add_message(channel, log_time=stamp, data=data, publish_time=stamp)
        except OSError as exc:
            self._failed(exc)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _failed(self, exc: OSError):
        """A write failed (full disk, removed drive): stop with a message; what was flushed stays readable."""
        self._closed = True
        try:
            self._file.close()
        except OSError:
            pass
        raise TravmapError(
            f"{self.path}: cannot write the log ({exc.strerror or exc}); "
            "it reads back up to the last complete chunk"
        ) from None

    # --------------------------------------------------------------- Foxglove helpers

    def write_image(
        self, topic: str, t_ns: int, image: np.ndarray, frame_id: str = "camera"
    ) -> None:
        """A depth image (float32 m -> 32FC1) or a grey image (uint8 -> mono8), [row, col]."""
        from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

        if image.dtype == np.float32:
            encoding, step = "32FC1", image.shape[1] * 4
            data = np.ascontiguousarray(image, dtype="<f4").tobytes()
        elif image.dtype == np.uint8:
            encoding, step = "mono8", image.shape[1]
            data = np.ascontiguousarray(image).tobytes()
        else:
            raise ValueError(f"image: float32 depth or uint8 grey expected, got {image.dtype}")
        msg = RawImage(
            timestamp=_timestamp(self.epoch_ns + t_ns),
            frame_id=frame_id,
            width=image.shape[1],
            height=image.shape[0],
            encoding=encoding,
            step=step,
            data=data,
        )
        self.write_proto(topic, t_ns, msg)

    def write_calibration(
        self,
        topic: str,
        t_ns: int,
        K: np.ndarray,
        width: int,
        height: int,
        baseline_m: float = 0.0,
        frame_id: str = "camera",
    ) -> None:
        """The calibration of a rectified camera: intrinsics K (3x3, px), no distortion.

        ``baseline_m`` = 0 is the left (reference) camera of a pair, P = [K | 0]; the
        right camera of a rectified pair has its projection P[0, 3] = -fx b (the ROS
        convention), in the left camera's ``frame_id``.
        """
        from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration

        P = np.zeros((3, 4))
        P[:, :3] = K
        P[0, 3] = -K[0, 0] * baseline_m
        msg = CameraCalibration(
            timestamp=_timestamp(self.epoch_ns + t_ns),
            frame_id=frame_id,
            width=width,
            height=height,
            distortion_model="plumb_bob",
            D=[0.0] * 5,
            K=K.ravel().tolist(),
            R=np.eye(3).ravel().tolist(),
            P=P.ravel().tolist(),
        )
        self.write_proto(topic, t_ns, msg)

    def write_transform(
        self, topic: str, t_ns: int, T: np.ndarray, parent: str, child: str
    ) -> None:
        from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
        from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
        from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

        x, y, z, w = _quaternion_xyzw(T[:3, :3])
        msg = FrameTransform(
            timestamp=_timestamp(self.epoch_ns + t_ns),
            parent_frame_id=parent,
            child_frame_id=child,
            translation=Vector3(x=T[0, 3], y=T[1, 3], z=T[2, 3]),
            rotation=Quaternion(x=x, y=y, z=z, w=w),
        )
        self.write_proto(topic, t_ns, msg)

    def write_pose(self, topic: str, t_ns: int, T: np.ndarray, frame_id: str = "map") -> None:
        from foxglove_schemas_protobuf.Point3_pb2 import Point3  # noqa: F401 - registers the type
        from foxglove_schemas_protobuf.Pose_pb2 import Pose
        from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
        from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
        from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

        x, y, z, w = _quaternion_xyzw(T[:3, :3])
        pose = Pose(
            position=Vector3(x=T[0, 3], y=T[1, 3], z=T[2, 3]),
            orientation=Quaternion(x=x, y=y, z=z, w=w),
        )
        self.write_proto(
            topic,
            t_ns,
            PoseInFrame(timestamp=_timestamp(self.epoch_ns + t_ns), frame_id=frame_id, pose=pose),
        )

    def write_trajectory(
        self, topic: str, t_ns: int, poses: np.ndarray, frame_id: str = "map"
    ) -> None:
        """A foxglove.PosesInFrame of planar poses (N, 3) = (x, y, yaw) in ``frame_id``."""
        from foxglove_schemas_protobuf.Pose_pb2 import Pose
        from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame

        msg = PosesInFrame(timestamp=_timestamp(self.epoch_ns + t_ns), frame_id=frame_id)
        for x, y, yaw in np.asarray(poses, dtype=float).reshape(-1, 3):
            pose = Pose()
            pose.position.x, pose.position.y = x, y
            pose.orientation.z, pose.orientation.w = np.sin(yaw / 2), np.cos(yaw / 2)
            msg.poses.append(pose)
        self.write_proto(topic, t_ns, msg)

    def write_grid(
        self,
        topic: str,
        t_ns: int,
        layers: dict[str, np.ndarray],
        resolution_m: float,
        origin_m: tuple[float, float],
        frame_id: str = "map",
    ) -> None:
        """A foxglove.Grid of float32 layers [row = y, col = x] (NaN = unknown), origin at the map cell (0, 0) corner."""
        from foxglove_schemas_protobuf.Grid_pb2 import Grid
        from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
        from foxglove_schemas_protobuf.Pose_pb2 import Pose

        names = list(layers)
        stack = np.stack([np.asarray(layers[n], dtype="<f4") for n in names], axis=-1)
        ny, nx, k = stack.shape
        msg = Grid(
            timestamp=_timestamp(self.epoch_ns + t_ns),
            frame_id=frame_id,
            pose=Pose(),
            column_count=nx,
            row_stride=nx * k * 4,
            cell_stride=k * 4,
            fields=[
                PackedElementField(name=n, offset=4 * i, type=PackedElementField.FLOAT32)
                for i, n in enumerate(names)
            ],
            data=np.ascontiguousarray(stack).tobytes(),
        )
        msg.cell_size.x = resolution_m
        msg.cell_size.y = resolution_m
        msg.pose.position.x, msg.pose.position.y = float(origin_m[0]), float(origin_m[1])
        msg.pose.orientation.w = 1.0
        self.write_proto(topic, t_ns, msg)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._writer.finish()
                self._file.close()
            except OSError as exc:
                self._failed(exc)

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ----------------------------------------------------------------------------- reading


@dataclass
class LogMessage:
    """One message: topic, time since the mission start (ns), schema name, decoded data.

    data: a dict for JSON channels, a protobuf message for Foxglove channels
    (:meth:`image` turns a RawImage into a numpy array).
    """

    topic: str
    log_time_ns: int
    schema_name: str
    data: Any

    @property
    def time_s(self) -> float:
        return self.log_time_ns * 1e-9

    def image(self) -> np.ndarray:
        """The [row, col] array of a foxglove.RawImage (float32 for 32FC1, uint8 for mono8)."""
        msg = self.data
        dtype = {"32FC1": "<f4", "mono8": np.uint8}.get(msg.encoding)
        if dtype is None:
            raise TravmapError(f"{self.topic}: unsupported image encoding {msg.encoding!r}")
        return np.frombuffer(msg.data, dtype=dtype).reshape(msg.height, msg.width)


class LogReader:
    """Reads a travmap MCAP log in time order; a truncated log reads up to its last complete chunk.

    ``metadata``: the travmap metadata record (format version, config YAML, wall).
    Raises :class:`TravmapError` naming the file when it is missing, not MCAP,
    or from an incompatible travmap log format.
    """

    def __init__(self, path: str | Path, check_version: bool = True):
        self.path = Path(path)
        if not self.path.is_file():
            raise TravmapError(f"{self.path}: log file not found")
        self.truncated = False
        self.corrupt_messages: dict[str, int] = {}  # skipped messages, by reason
        self.metadata: dict[str, str] = {}
        with open(self.path, "rb") as fh:
            head = fh.read(8)
        if head != b"\x89MCAP0\r\n":
            raise TravmapError(f"{self.path}: not an MCAP file")
        for _ in self._records(collect_metadata_only=True):
            pass
        try:
            self.epoch_ns = int(self.metadata.get("epoch_ns", "0"))
        except ValueError:
            raise TravmapError(
                f"{self.path}: metadata epoch_ns {self.metadata['epoch_ns']!r} is not an integer"
            ) from None
        if check_version:
            version = self.metadata.get("format_version")
            if version is None:
                raise TravmapError(
                    f"{self.path}: not a travmap log (no '{METADATA_NAME}' metadata)"
                )
            if version != LOG_FORMAT_VERSION:
                raise TravmapError(
                    f"{self.path}: log format version {version} (travmap {self.metadata.get('travmap_version')}); "
                    f"this travmap reads version {LOG_FORMAT_VERSION}"
                )

    def _records(self, collect_metadata_only: bool = False) -> Iterator:
        from mcap.records import Metadata
        from mcap.stream_reader import StreamReader

        with open(self.path, "rb") as fh:
            reader = StreamReader(fh, skip_magic=False, emit_chunks=False)
            try:
                for record in reader.records:
                    if isinstance(record, Metadata) and record.name == METADATA_NAME:
                        self.metadata = dict(record.metadata)
                        if collect_metadata_only:
                            return
                    yield record
            except Exception as exc:  # noqa: BLE001 - any cut or corrupt record ends the readable part
                self.truncated = True
                if not collect_metadata_only:
                    warnings.warn(
                        f"{self.path}: the log is truncated or corrupt ({type(exc).__name__}: {exc}); "
                        "read up to the last complete record",
                        stacklevel=3,
                    )

    def messages(self, topics: set[str] | None = None) -> Iterator[LogMessage]:
        """Decoded messages in time order (the writer writes in time order), optionally filtered by topic."""
        from mcap.records import Channel, Message, Schema
        from mcap_protobuf.decoder import DecoderFactory

        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        decoders: dict[int, Any] = {}
        factory = DecoderFactory()
        for record in self._records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    self._bad_message(f"message on unknown channel {record.channel_id}")
                    continue
                if topics is not None and channel.topic not in topics:
                    continue
                schema = schemas.get(channel.schema_id)
                name = schema.name if schema else ""
                try:
                    if channel.message_encoding == "json":
                        data = json.loads(record.data)
                    elif channel.message_encoding == "protobuf":
                        if channel.id not in decoders:
                            decoders[channel.id] = factory.decoder_for("protobuf", schema)
                        data = decoders[channel.id](record.data)
                    else:
                        data = record.data
                except Exception as exc:  # noqa: BLE001 - a corrupt message is skipped, not fatal
                    self._bad_message(
                        f"{channel.topic}: undecodable message ({type(exc).__name__})"
                    )
                    continue
                yield LogMessage(channel.topic, record.log_time - self.epoch_ns, name, data)

    def _bad_message(self, why: str) -> None:
        self.corrupt_messages[why] = self.corrupt_messages.get(why, 0) + 1
        warnings.warn(f"{self.path}: {why}; skipped", stacklevel=4)

    def config_yaml(self) -> str:
        """The config the log was recorded with (YAML)."""
        if "config_yaml" not in self.metadata:
            raise TravmapError(f"{self.path}: the log has no recorded config")
        return self.metadata["config_yaml"]

    def __iter__(self) -> Iterator[LogMessage]:
        return self.messages()
