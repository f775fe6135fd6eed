"""ROS 2 bags without ROS: the message definitions travmap ships, CDR messages as dicts
(``mcap-ros2-support``), and the conversions between travmap's arrays and ROS 2 messages.

A datatype is named as in ROS 2's MCAP schemas, ``pkg/msg/Name``. Its definition is the
package's ``.msg`` text followed by every message it uses, each after a line of ``=`` and a
``MSG: pkg/Name`` line (ROS 2's concatenation). Stamps are ``builtin_interfaces/Time``
(``sec``, ``nanosec``) of nanoseconds since 1970 UTC. Images are [row, col]; a grid_map's
data is column-major in its own frame with the cell (0, 0) at the map's max x and max y
corner (grid_map's convention), converted here from travmap's [row = y, col = x].
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

import numpy as np

from travmap.errors import TravmapError

MSG_DIR = Path(__file__).parent / "ros2_msgs"
_SEPARATOR = "=" * 80
_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
}  # fmt: skip


def _msg_text(package: str, name: str) -> str:
    path = MSG_DIR / package / "msg" / f"{name}.msg"
    if not path.is_file():
        raise KeyError(f"no ROS 2 message definition {package}/msg/{name} in {MSG_DIR}")
    return path.read_text()


def _field_types(package: str, text: str) -> list[tuple[str, str]]:
    """(package, name) of every message a definition uses, in order."""
    used = []
    for line in text.splitlines():
        line = line.split("#")[0].strip()
        if not line:
            continue
        type_name = re.sub(r"\[.*\]$", "", line.split()[0])
        type_name = re.sub(r"<=\d+$", "", type_name)
        if type_name in _PRIMITIVES:  # constants are always primitive
            continue
        if "/" in type_name:
            pkg, _, msg = type_name.partition("/")
            msg = msg.removeprefix("msg/")
        else:
            pkg, msg = package, type_name
        if type_name == "Header":
            pkg = "std_msgs"
        used.append((pkg, msg))
    return used


@cache
def message_definition(datatype: str) -> str:
    """The concatenated ROS 2 definition of ``pkg/msg/Name`` (its dependencies after it)."""
    package, _, name = datatype.partition("/msg/")
    root = _msg_text(package, name)
    parts, seen = [root], {(package, name)}
    pending = _field_types(package, root)
    while pending:
        pkg, msg = pending.pop(0)
        if (pkg, msg) in seen:
            continue
        seen.add((pkg, msg))
        text = _msg_text(pkg, msg)
        parts.append(f"{_SEPARATOR}\nMSG: {pkg}/{msg}\n{text}")
        pending.extend(_field_types(pkg, text))
    return "\n".join(parts)


def stamp(stamp_ns: int) -> dict:
    return {"sec": int(stamp_ns // 1_000_000_000), "nanosec": int(stamp_ns % 1_000_000_000)}


def stamp_ns(msg_stamp) -> int:
    return int(msg_stamp.sec) * 1_000_000_000 + int(msg_stamp.nanosec)


def header(stamp_ns_: int, frame_id: str) -> dict:
    return {"stamp": stamp(stamp_ns_), "frame_id": frame_id}


def quaternion_xyzw(R: np.ndarray) -> dict:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def matrix_of(translation, rotation) -> np.ndarray:
    """A 4x4 transform from a ROS translation/position and quaternion (objects or dicts)."""
    from scipy.spatial.transform import Rotation

    def get(obj, key):
        return obj[key] if isinstance(obj, dict) else getattr(obj, key)

    T = np.eye(4)
    q = [get(rotation, k) for k in ("x", "y", "z", "w")]
    T[:3, :3] = Rotation.from_quat(q).as_matrix()
    T[:3, 3] = [get(translation, k) for k in ("x", "y", "z")]
    return T


def pose(T: np.ndarray) -> dict:
    t = T[:3, 3]
    return {
        "position": {"x": float(t[0]), "y": float(t[1]), "z": float(t[2])},
        "orientation": quaternion_xyzw(T[:3, :3]),
    }


def transform_stamped(stamp_ns_: int, T: np.ndarray, parent: str, child: str) -> dict:
    t = T[:3, 3]
    return {
        "header": header(stamp_ns_, parent),
        "child_frame_id": child,
        "transform": {
            "translation": {"x": float(t[0]), "y": float(t[1]), "z": float(t[2])},
            "rotation": quaternion_xyzw(T[:3, :3]),
        },
    }


# ----------------------------------------------------------------------------- images


def depth_image(stamp_ns_: int, depth_m: np.ndarray, frame_id: str, encoding: str = "32FC1"):
    """sensor_msgs/Image of a depth image [row, col] (m; NaN invalid): 32FC1 (m) or 16UC1 (mm,
    0 invalid)."""
    rows, cols = depth_m.shape
    if encoding == "32FC1":
        data, step = np.ascontiguousarray(depth_m, dtype="<f4").tobytes(), cols * 4
    elif encoding == "16UC1":
        mm = np.where(np.isfinite(depth_m), np.round(depth_m * 1000.0), 0.0)
        data, step = np.clip(mm, 0, 65535).astype("<u2").tobytes(), cols * 2
    else:
        raise ValueError(f"depth encoding: 32FC1 or 16UC1, got {encoding!r}")
    return {"header": header(stamp_ns_, frame_id), "height": rows, "width": cols,
            "encoding": encoding, "is_bigendian": 0, "step": step, "data": data}  # fmt: skip


def grey_image(stamp_ns_: int, image: np.ndarray, frame_id: str) -> dict:
    rows, cols = image.shape
    return {"header": header(stamp_ns_, frame_id), "height": rows, "width": cols,
            "encoding": "mono8", "is_bigendian": 0, "step": cols,
            "data": np.ascontiguousarray(image, dtype=np.uint8).tobytes()}  # fmt: skip


IMAGE_ENCODINGS = ("32FC1", "16UC1", "mono8", "rgb8", "bgr8")


def image_array(msg, depth_scale_m: float = 0.001) -> np.ndarray:
    """[row, col] array of a sensor_msgs/Image: depth (m, float32; NaN invalid) for 32FC1 and
    16UC1 (``depth_scale_m`` per count, 0 invalid), grey uint8 for mono8/rgb8/bgr8.
    Raises ValueError naming the encoding or the size that is wrong."""
    enc, rows, cols = msg.encoding, int(msg.height), int(msg.width)
    order = ">" if msg.is_bigendian else "<"
    sizes = {"32FC1": 4, "16UC1": 2, "mono8": 1, "rgb8": 3, "bgr8": 3}
    if enc not in sizes:
        raise ValueError(f"unsupported encoding {enc!r} (travmap reads {', '.join(sizes)})")
    data = bytes(msg.data)
    if int(msg.step) < cols * sizes[enc] or len(data) < rows * int(msg.step):
        raise ValueError(f"{enc} image of {cols}x{rows}: {len(data)} bytes, step {msg.step}")
    raw = np.frombuffer(data, dtype=np.uint8)[: rows * int(msg.step)].reshape(rows, int(msg.step))
    raw = raw[:, : cols * sizes[enc]]
    if enc == "32FC1":
        return np.ascontiguousarray(raw).view(f"{order}f4").reshape(rows, cols).astype(np.float32)
    if enc == "16UC1":
        counts = np.ascontiguousarray(raw).view(f"{order}u2").reshape(rows, cols)
        depth = counts.astype(np.float32) * np.float32(depth_scale_m)
        depth[counts == 0] = np.nan
        return depth
    if enc == "mono8":
        return np.ascontiguousarray(raw)
    rgb = raw.reshape(rows, cols, 3).astype(np.float32)
    if enc == "bgr8":
        rgb = rgb[..., ::-1]
    return np.round(rgb @ np.array([0.299, 0.587, 0.114], np.float32)).astype(np.uint8)


def camera_info(stamp_ns_: int, K: np.ndarray, width: int, height: int, frame_id: str,
                baseline_m: float = 0.0) -> dict:  # fmt: skip
    """sensor_msgs/CameraInfo of a rectified camera (no distortion); ``baseline_m`` > 0 for
    the right camera of a pair (P[0, 3] = -fx b)."""
    P = np.zeros((3, 4))
    P[:, :3] = K
    P[0, 3] = -K[0, 0] * baseline_m
    return {"header": header(stamp_ns_, frame_id), "height": int(height), "width": int(width),
            "distortion_model": "plumb_bob", "d": [0.0] * 5,
            "k": np.asarray(K, float).ravel().tolist(), "r": np.eye(3).ravel().tolist(),
            "p": P.ravel().tolist(), "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0,
                    "do_rectify": False}}  # fmt: skip


# ----------------------------------------------------------------------------- maps and grids


def grid_map(
    stamp_ns_: int,
    layers: dict[str, np.ndarray],
    resolution_m: float,
    origin_m: tuple[float, float],
    frame_id: str,
    basic_layers: tuple[str, ...] = (),
) -> dict:
    """grid_map_msgs/GridMap of travmap layers [row = y, col = x] (float32; NaN = unknown).

    grid_map stores each layer column-major in its index space, whose (0, 0) cell is at the
    map's max x and max y corner, index i growing toward -x and j toward -y.
    """
    names = list(layers)
    ny, nx = layers[names[0]].shape
    data = []
    for name in names:
        a = np.asarray(layers[name], dtype=np.float32)[::-1, ::-1].T  # (i = -x, j = -y)
        data.append({
            "layout": {"dim": [  # grid_map's column-major layout of its (nx, ny) matrix
                {"label": "column_index", "size": ny, "stride": nx * ny},
                {"label": "row_index", "size": nx, "stride": nx},
            ], "data_offset": 0},
            "data": np.asfortranarray(a).ravel(order="F").tolist(),
        })  # fmt: skip
    centre = np.eye(4)
    centre[0, 3] = origin_m[0] + nx * resolution_m / 2
    centre[1, 3] = origin_m[1] + ny * resolution_m / 2
    return {"header": header(stamp_ns_, frame_id),
            "info": {"resolution": float(resolution_m), "length_x": nx * resolution_m,
                     "length_y": ny * resolution_m, "pose": pose(centre)},
            "layers": names, "basic_layers": list(basic_layers), "data": data,
            "outer_start_index": 0, "inner_start_index": 0}  # fmt: skip


def grid_map_layers(msg) -> tuple[dict[str, np.ndarray], float, tuple[float, float]]:
    """travmap layers [row = y, col = x], resolution and origin of a grid_map_msgs/GridMap."""
    res = float(msg.info.resolution)
    nx = int(round(msg.info.length_x / res))
    ny = int(round(msg.info.length_y / res))
    layers = {}
    for name, array in zip(msg.layers, msg.data, strict=True):
        a = np.asarray(array.data, dtype=np.float32).reshape((nx, ny), order="F")
        layers[name] = a.T[::-1, ::-1].copy()
    cx, cy = msg.info.pose.position.x, msg.info.pose.position.y
    return layers, res, (cx - nx * res / 2, cy - ny * res / 2)


POINT_FIELDS = (("x", 0), ("y", 4), ("z", 8), ("variance", 12))


def point_cloud(stamp_ns_: int, xyz: np.ndarray, variance: np.ndarray, frame_id: str) -> dict:
    """sensor_msgs/PointCloud2 of (N, 3) points with a per-point height variance (float32)."""
    points = np.zeros((len(xyz), 4), dtype="<f4")
    points[:, :3], points[:, 3] = xyz, variance
    return {"header": header(stamp_ns_, frame_id), "height": 1, "width": len(xyz),
            "fields": [{"name": n, "offset": o, "datatype": 7, "count": 1}
                       for n, o in POINT_FIELDS],
            "is_bigendian": False, "point_step": 16, "row_step": 16 * len(xyz),
            "data": points.tobytes(), "is_dense": True}  # fmt: skip


def path_message(stamp_ns_: int, xy_yaw: np.ndarray, frame_id: str) -> dict:
    """nav_msgs/Path of planar poses (N, 3) = (x, y, yaw) in ``frame_id``."""
    poses = []
    for x, y, yaw in np.asarray(xy_yaw, float).reshape(-1, 3):
        q = {"x": 0.0, "y": 0.0, "z": float(np.sin(yaw / 2)), "w": float(np.cos(yaw / 2))}
        poses.append({"header": header(stamp_ns_, frame_id),
                      "pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": q}})  # fmt: skip
    return {"header": header(stamp_ns_, frame_id), "poses": poses}


class Ros2BagWriter:
    """A ROS 2 bag (MCAP, ``ros2msg`` schemas, CDR messages) written from dicts; a context manager."""

    def __init__(self, path: str | Path):
        from mcap_ros2.writer import Writer

        self.path = Path(path)
        try:
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise TravmapError(f"{self.path}: cannot write ({exc.strerror or exc})") from None
        self._writer = Writer(self._file)
        self._schemas: dict[str, object] = {}
        self.counts: dict[str, int] = {}

    def write(self, topic: str, datatype: str, message: dict, stamp_ns_: int) -> None:
        if datatype not in self._schemas:
            self._schemas[datatype] = self._writer.register_msgdef(
                datatype, message_definition(datatype)
            )
        self._writer.write_message(topic, self._schemas[datatype], message, stamp_ns_, stamp_ns_)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def close(self) -> None:
        self._writer.finish()
        self._file.close()

    def __enter__(self) -> Ros2BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
