"""A run as a ROS 2 bag: ``travmap export ros2 RUN_DIR`` after the fact, or written live beside
the travmap log (``session.ros2_bag``).

The bag holds the raw inputs as a robot records them (depth Image + CameraInfo, the stereo pair
when recorded, nav_msgs/Odometry, sensor_msgs/Imu, NavSatFix, the adhesion measurements, the
camera mount and T_geo_map in /tf_static) under the ``ros2`` section's topic names, so
``travmap replay --source ros2`` replays it; and travmap's outputs: /tf (the smoothed pose),
/travmap/pose (PoseWithCovarianceStamped), /travmap/advisory and /travmap/tracker
(travmap_msgs), grid and elevation snapshots and the final grid and map as grid_map_msgs/GridMap
(one layer per travmap layer, named the same), the map as a PointCloud2 with its variance, and
the planned and driven paths (nav_msgs/Path). Ground truth (/truth/*) is not exported: a robot's
recording has none.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from travmap.frames import transform_to_pose2
from travmap.io import ros2, topics
from travmap.io.ros2 import Ros2BagWriter

STANDARD_GRAVITY_M_S2 = 9.80665
GRID_MAP_TOPIC = "/travmap/grid_map"
ELEVATION_MAP_TOPIC = "/travmap/elevation_map"
MAP_POINTS_TOPIC = "/travmap/map_points"
POSE_TOPIC = "/travmap/pose"
PLANNED_PATH_TOPIC = "/travmap/path_planned"
DRIVEN_PATH_TOPIC = "/travmap/path_driven"


def _nan(value) -> float:
    return math.nan if value is None else float(value)


class Ros2Translator:
    """Turns travmap log messages (JSON dicts, Foxglove protobufs) into ROS 2 messages, one at
    a time, as the log writer writes them or as a log is read back."""

    def __init__(self, config, bag: Ros2BagWriter, epoch_ns: int):
        from travmap.frames import Georeference

        self.config, self.bag, self.epoch_ns = config, bag, int(epoch_ns)
        self.names = config.ros2
        self.georef = Georeference.from_config(config.georeference)
        self._pose = None  # the last smoothed pose, waiting for its covariance
        self.driven: list[tuple[float, float, float]] = []
        self._camera_frame = topics.CAMERA_FRAME

    def write(self, topic: str, datatype: str, message: dict, t_ns: int) -> None:
        self.bag.write(topic, datatype, message, self.epoch_ns + t_ns)

    def on_message(self, topic: str, t_ns: int, data) -> None:
        """One travmap message (``t_ns`` since the mission start)."""
        handler = self._HANDLERS.get(topic)
        if handler is not None:
            handler(self, t_ns, data)

    # ------------------------------------------------------------------ inputs

    def _calibration(self, t_ns, msg, info_topics):
        K = np.asarray(msg.K, float).reshape(3, 3)
        P = np.asarray(msg.P, float).reshape(3, 4)
        baseline = -P[0, 3] / P[0, 0] if P[0, 0] else 0.0
        info = ros2.camera_info(self.epoch_ns + t_ns, K, msg.width, msg.height,
                                msg.frame_id or self._camera_frame, baseline)  # fmt: skip
        for topic in info_topics:
            self.write(topic, "sensor_msgs/msg/CameraInfo", info, t_ns)

    def _left_calibration(self, t_ns, msg):
        self._calibration(t_ns, msg, (self.names.depth_info_topic, self.names.left_info_topic))

    def _right_calibration(self, t_ns, msg):
        self._calibration(t_ns, msg, (self.names.right_info_topic,))

    def _image(self, topic):
        def handle(self, t_ns, msg):
            dtype = "<f4" if msg.encoding == "32FC1" else np.uint8
            image = np.frombuffer(msg.data, dtype=dtype).reshape(msg.height, msg.width)
            frame = msg.frame_id or self._camera_frame
            if msg.encoding == "32FC1":
                out = ros2.depth_image(self.epoch_ns + t_ns, image, frame,
                                       self.names.depth_encoding)  # fmt: skip
            else:
                out = ros2.grey_image(self.epoch_ns + t_ns, image, frame)
            self.write(getattr(self.names, topic), "sensor_msgs/msg/Image", out, t_ns)

        return handle

    def _static(self, t_ns, msg):
        from travmap.sources import _matrix_from_transform

        T = _matrix_from_transform(msg)
        tf = ros2.transform_stamped(
            self.epoch_ns + t_ns, T, msg.parent_frame_id, msg.child_frame_id
        )
        self.write(topics.TF_STATIC, "tf2_msgs/msg/TFMessage", {"transforms": [tf]}, t_ns)

    def _odometry(self, t_ns, data):
        from travmap.mapping.poses import planar_pose

        T = planar_pose(data["x_m"], data["y_m"], data["yaw_rad"])
        msg = {"header": ros2.header(self.epoch_ns + t_ns, self.names.odometry_frame),
               "child_frame_id": self.names.body_frame,
               "pose": {"pose": ros2.pose(T), "covariance": [0.0] * 36},
               "twist": {"twist": {"linear": {"x": 0.0, "y": 0.0, "z": 0.0},
                                   "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                         "covariance": [0.0] * 36}}  # fmt: skip
        self.write(self.names.odometry_topic, "nav_msgs/msg/Odometry", msg, t_ns)

    def _imu(self, t_ns, data):
        a = -STANDARD_GRAVITY_M_S2 * np.asarray(data["gravity_body"], float)  # specific force
        msg = {"header": ros2.header(self.epoch_ns + t_ns, self.names.body_frame),
               "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
               "orientation_covariance": [-1.0] + [0.0] * 8,  # no orientation estimate
               "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
               "angular_velocity_covariance": [-1.0] + [0.0] * 8,
               "linear_acceleration": {"x": a[0], "y": a[1], "z": a[2]},
               "linear_acceleration_covariance": [0.0] * 9}  # fmt: skip
        self.write(self.names.imu_topic, "sensor_msgs/msg/Imu", msg, t_ns)

    def _fix(self, t_ns, data):
        from pyproj import Transformer

        to_wgs84 = Transformer.from_crs(data.get("crs") or self.georef.crs, "EPSG:4979",
                                        always_xy=True)  # fmt: skip
        lon, lat, h = to_wgs84.transform(*data["position_geo_m"])
        var = float(data.get("sigma_m") or 0.0) ** 2
        msg = {"header": ros2.header(self.epoch_ns + t_ns, "prism"),
               "status": {"status": 0, "service": 0}, "latitude": lat, "longitude": lon,
               "altitude": h, "position_covariance": [var, 0, 0, 0, var, 0, 0, 0, var],
               "position_covariance_type": 3}  # fmt: skip
        self.write(self.names.fix_topic, "sensor_msgs/msg/NavSatFix", msg, t_ns)

    def _adhesion(self, t_ns, data):
        msg = {"header": ros2.header(self.epoch_ns + t_ns, self.names.body_frame),
               **{k: [_nan(v) for v in data[k]] for k in ("u_chamber_pa", "wheel_loads_n")},
               **{k: _nan(data.get(k)) for k in ("fz_n", "x_f_m", "y_f_m", "s_a", "pump_flow_m3_s")}}  # fmt: skip
        self.write(self.names.adhesion_topic, "travmap_msgs/msg/AdhesionMeasurement", msg, t_ns)

    # ------------------------------------------------------------------ travmap's outputs

    def _tf(self, t_ns, msg):
        from travmap.sources import _matrix_from_transform

        T = _matrix_from_transform(msg)
        self._pose = T
        self.driven.append(tuple(transform_to_pose2(T)))
        tf = ros2.transform_stamped(
            self.epoch_ns + t_ns, T, msg.parent_frame_id, msg.child_frame_id
        )
        self.write(topics.TF, "tf2_msgs/msg/TFMessage", {"transforms": [tf]}, t_ns)

    def _pose_covariance(self, t_ns, data):
        if self._pose is None:
            return
        msg = {"header": ros2.header(self.epoch_ns + t_ns, topics.MAP_FRAME),
               "pose": {"pose": ros2.pose(self._pose),
                        "covariance": [_nan(v) for v in data["covariance"]]}}  # fmt: skip
        self.write(POSE_TOPIC, "geometry_msgs/msg/PoseWithCovarianceStamped", msg, t_ns)

    def _advisory(self, t_ns, data):
        msg = {"header": ros2.header(self.epoch_ns + t_ns, topics.MAP_FRAME),
               "kind": data["kind"], "reason": data["reason"],
               "x_m": _nan(data["x_m"]), "y_m": _nan(data["y_m"])}  # fmt: skip
        self.write(topics.ADVISORY, "travmap_msgs/msg/Advisory", msg, t_ns)

    def _tracker(self, t_ns, data):
        numbers = ("s_a", "sigma", "p_safe", "p_risky", "p_dropoff", "measured_s_a",
                   "prior_s_a", "predicted_s_a", "x_m", "y_m", "sq_sub_median_m",
                   "sq_sub_sigma_ln", "aci_half_width")  # fmt: skip
        ahead = [p for p in data.get("physics_p_dropoff") or [] if p is not None]
        msg = {
            "physics_p_dropoff_max": max(ahead) if ahead else math.nan,
            "shift_alarm": bool(data.get("shift_alarm")),
            "header": ros2.header(self.epoch_ns + t_ns, topics.MAP_FRAME),
            **{k: _nan(data.get(k)) for k in numbers},
            "advisory": str(data.get("advisory", "")),
            "reason": str(data.get("reason", "")),
        }
        self.write(topics.TRACKER, "travmap_msgs/msg/TrackerState", msg, t_ns)

    def _snapshot(self, topic):
        def handle(self, t_ns, msg):
            layers = foxglove_grid_layers(msg)
            origin = (msg.pose.position.x, msg.pose.position.y)
            out = ros2.grid_map(self.epoch_ns + t_ns, layers, msg.cell_size.x, origin,
                                msg.frame_id or topics.MAP_FRAME)  # fmt: skip
            self.write(topic, "grid_map_msgs/msg/GridMap", out, t_ns)

        return handle

    _HANDLERS = {
        topics.CAMERA_CALIBRATION: _left_calibration,
        topics.CAMERA_RIGHT_CALIBRATION: _right_calibration,
        topics.CAMERA_DEPTH: _image(None, "depth_topic"),
        topics.CAMERA_LEFT: _image(None, "left_topic"),
        topics.CAMERA_RIGHT: _image(None, "right_topic"),
        topics.TF_STATIC: _static,
        topics.ODOMETRY: _odometry,
        topics.INCLINOMETER: _imu,
        topics.GEO_FIX: _fix,
        topics.ADHESION_MEASURED: _adhesion,
        topics.TF: _tf,
        topics.POSE_COVARIANCE: _pose_covariance,
        topics.ADVISORY: _advisory,
        topics.TRACKER: _tracker,
        topics.GRID: _snapshot(None, "/travmap/grid_snapshot"),
        topics.ELEVATION: _snapshot(None, "/travmap/elevation_snapshot"),
    }

    # ------------------------------------------------------------------ the end of the run

    def finish(self, t_ns: int, grid, elevation_map, route: np.ndarray) -> None:
        """The final grid and map (GridMap, PointCloud2) and the planned and driven paths."""
        from travmap.io.pointcloud import cell_points_map

        stamp = self.epoch_ns + t_ns
        grid_layers = {k: np.asarray(v, dtype=np.float32) for k, v in grid.layers.items()}
        grid_layers["traversable"] = grid.traversable.astype(np.float32)
        self.write(GRID_MAP_TOPIC, "grid_map_msgs/msg/GridMap",
                   ros2.grid_map(stamp, grid_layers, grid.resolution_m, grid.origin_m,
                                 topics.MAP_FRAME, ("s_a",)), t_ns)  # fmt: skip
        m = elevation_map
        layers = {name: m.layer(name) for name in ("elevation", "variance", "count",
                                                   "last_update", "interpolated")}  # fmt: skip
        self.write(ELEVATION_MAP_TOPIC, "grid_map_msgs/msg/GridMap",
                   ros2.grid_map(stamp, layers, m.resolution_m, m.origin_m, topics.MAP_FRAME,
                                 ("elevation",)), t_ns)  # fmt: skip
        points = cell_points_map(layers, 0, 0, m.resolution_m, m.origin_m)
        self.write(MAP_POINTS_TOPIC, "sensor_msgs/msg/PointCloud2",
                   ros2.point_cloud(stamp, points["xyz_m"], points["sigma_m"] ** 2,
                                    topics.MAP_FRAME), t_ns)  # fmt: skip
        headings = np.arctan2(*np.diff(route, axis=0)[:, ::-1].T) if len(route) > 1 else [0.0]
        planned = np.column_stack([route, np.append(headings, headings[-1])])
        self.write(PLANNED_PATH_TOPIC, "nav_msgs/msg/Path",
                   ros2.path_message(stamp, planned, topics.MAP_FRAME), t_ns)  # fmt: skip
        if self.driven:
            self.write(
                DRIVEN_PATH_TOPIC,
                "nav_msgs/msg/Path",
                ros2.path_message(stamp, np.array(self.driven), topics.MAP_FRAME),
                t_ns,
            )


def foxglove_grid_layers(msg) -> dict[str, np.ndarray]:
    """The float32 layers [row = y, col = x] of a foxglove.Grid that travmap wrote."""
    rows = len(msg.data) // msg.row_stride
    raw = np.frombuffer(msg.data, dtype="<f4").reshape(rows, msg.column_count, len(msg.fields))
    return {f.name: raw[:, :, f.offset // 4].copy() for f in msg.fields}


def export_ros2(run_dir: Path, out: Path, config=None) -> dict[str, int]:
    """``travmap export ros2``: a run folder (its mission.mcap, grid.npz, map.npz, config.yaml)
    as a ROS 2 bag; returns the message count per topic."""
    from travmap.config import load_config
    from travmap.errors import TravmapError
    from travmap.io.mcap_log import LogReader
    from travmap.mapping.elevation import ElevationMap
    from travmap.route import mission_path
    from travmap.traversability import load_grid

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise TravmapError(f"{run_dir}: not a run folder (travmap run writes one)")
    reader = LogReader(run_dir / "mission.mcap")
    config = config if config is not None else load_config(run_dir / "config.yaml")
    grid = load_grid(run_dir / "grid.npz")
    if not (run_dir / "map.npz").is_file():
        raise TravmapError(f"{run_dir}: no map.npz (a tiled map's run cannot be exported yet)")
    elevation_map = ElevationMap.load(run_dir / "map.npz")
    last_ns = 0
    with Ros2BagWriter(out) as bag:
        translator = Ros2Translator(config, bag, reader.epoch_ns)
        for msg in reader.messages():
            translator.on_message(msg.topic, msg.log_time_ns, msg.data)
            last_ns = max(last_ns, msg.log_time_ns)
        translator.finish(last_ns, grid, elevation_map, mission_path(config.mission))
    return bag.counts
