"""A run as a ROS 2 bag, exported and written live, and back: the ROS 2 source replays it into
the native replay's map and advisories."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import yaml

from travmap.cli import main

RUN = {
    "map": {"resolution_m": 0.005, "size_m": [1.6, 2.0], "origin_m": [-0.8, -0.5]},
    "sim": {
        "wall": {
            "family": "normed",
            "roughness_class": "C1",
            "seed": 2,
            "size_m": [1.6, 2.0],
            "origin_m": [-0.8, -0.5],
        },  # fmt: skip
        "sensors": {"fix_rate_hz": 2.0},
    },
    "mission": {"waypoints_m": [[0.0, 0.0], [0.0, 0.45]], "speed_m_s": 0.1},
    "session": {"run_name": "r", "ros2_bag": True},
}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("ros2")
    data = {**RUN, "session": {**RUN["session"], "output_dir": str(root)}}
    cfg = root / "c.yaml"
    cfg.write_text(yaml.safe_dump(data))
    assert main(["run", str(cfg), "--quiet"]) == 0
    run_dir = root / "r"
    assert main(["export", "ros2", str(run_dir), "--out", str(root / "exported.mcap"), "-q"]) == 0
    return root, run_dir


def _messages(path):
    from mcap_ros2.reader import read_ros2_messages

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return list(read_ros2_messages(str(path)))


@pytest.mark.slow
@pytest.mark.parametrize("bag", ["exported.mcap", "r/mission.ros2.mcap"])
def test_every_message_decodes_with_the_expected_fields(run, bag):
    from travmap.io import ros2
    from travmap.traversability import load_grid

    root, run_dir = run
    by_topic: dict[str, list] = {}
    for m in _messages(root / bag):
        by_topic.setdefault(m.channel.topic, []).append(m)
    schemas = {t: ms[0].schema.name for t, ms in by_topic.items()}
    assert schemas["/camera/camera/depth/image_rect_raw"] == "sensor_msgs/msg/Image"
    assert schemas["/travmap/grid_map"] == "grid_map_msgs/msg/GridMap"
    assert schemas["/travmap/pose"] == "geometry_msgs/msg/PoseWithCovarianceStamped"
    assert schemas["/travmap/advisory"] == "travmap_msgs/msg/Advisory"
    assert (
        schemas["/tf"] == "tf2_msgs/msg/TFMessage" and schemas["/odom"] == "nav_msgs/msg/Odometry"
    )
    assert schemas["/fix"] == "sensor_msgs/msg/NavSatFix"
    assert "/truth/pose" not in schemas and "/truth/adhesion" not in schemas
    grid = load_grid(run_dir / "grid.npz")
    layers, res, origin = ros2.grid_map_layers(by_topic["/travmap/grid_map"][-1].ros_msg)
    assert res == grid.resolution_m and origin == pytest.approx(grid.origin_m)
    for name, layer in grid.layers.items():  # one GridMap layer per grid layer, exactly
        np.testing.assert_array_equal(layers[name], np.asarray(layer, dtype=np.float32))
    np.testing.assert_array_equal(layers["traversable"], grid.traversable.astype(np.float32))
    pose = by_topic["/travmap/pose"][-1].ros_msg
    covariance = np.reshape(pose.pose.covariance, (6, 6))
    assert pose.header.frame_id == "map" and np.all(np.diag(covariance) > 0)
    cloud = by_topic["/travmap/map_points"][-1].ros_msg
    known = np.isfinite(np.load(run_dir / "map.npz")["elevation"]).sum()
    assert cloud.width == known and cloud.point_step == 16
    driven = by_topic["/travmap/path_driven"][-1].ros_msg.poses
    assert driven[-1].pose.position.y > 0.3
    info = by_topic["/camera/camera/depth/camera_info"][0].ros_msg
    image = by_topic["/camera/camera/depth/image_rect_raw"][0].ros_msg
    assert (info.width, info.height) == (image.width, image.height)
    assert by_topic["/camera/camera/infra2/camera_info"][0].ros_msg.p[3] < 0  # the right camera
    static = {tf.child_frame_id for m in by_topic["/tf_static"] for tf in m.ros_msg.transforms}
    assert static == {"camera", "map"}


@pytest.mark.slow
def test_the_ros2_source_replays_the_bag_into_the_native_replays_map_and_advisories(run):
    from travmap.mapping.elevation import ElevationMap

    root, run_dir = run
    config = str(run_dir / "config.yaml")
    # the run's own outputs are its native replay's (tests/session/test_pipeline.py: bit-identical)
    assert main(["replay", str(root / "exported.mcap"), "--config", config,
                 "--out", str(root / "from_ros2"), "-q"]) == 0  # fmt: skip
    native = ElevationMap.load(run_dir / "map.npz")
    again = ElevationMap.load(root / "from_ros2" / "map.npz")
    known = np.isfinite(native.elevation)
    np.testing.assert_array_equal(np.isfinite(again.elevation), known)
    rms = float(np.sqrt(np.mean((native.elevation[known] - again.elevation[known]) ** 2)))
    assert known.sum() > 5_000 and rms < 1e-4
    a = json.loads((run_dir / "report.json").read_text())
    b = json.loads((root / "from_ros2" / "report.json").read_text())
    assert [e["kind"] for e in a["advisories"]] == [e["kind"] for e in b["advisories"]]
    for x, y in zip(a["advisories"], b["advisories"], strict=True):
        assert (y["time_s"], y["x_m"], y["y_m"]) == pytest.approx(
            (x["time_s"], x["x_m"], x["y_m"]), abs=1e-6
        )
    assert b["mission"]["source"] == "ros2" and "no accuracy" in b["mission"]["ground_truth"]
    assert b["map"]["accuracy_vs_truth"] is None and b["frames"] == a["frames"]
