"""ROS 2 messages without ROS: the shipped definitions, images, grid maps, clouds and paths
round-trip through mcap-ros2-support's writer and reader."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.io import ros2

STAMP = 1_700_000_000_123_456_789

TYPES = [
    "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "sensor_msgs/msg/PointCloud2",
    "sensor_msgs/msg/Imu", "sensor_msgs/msg/NavSatFix", "nav_msgs/msg/Odometry",
    "nav_msgs/msg/Path", "geometry_msgs/msg/PoseWithCovarianceStamped", "tf2_msgs/msg/TFMessage",
    "grid_map_msgs/msg/GridMap", "travmap_msgs/msg/Advisory", "travmap_msgs/msg/TrackerState",
    "travmap_msgs/msg/AdhesionMeasurement",
]  # fmt: skip


def _roundtrip(tmp_path, items):
    import warnings

    from mcap_ros2.reader import read_ros2_messages  # the reader the ROS 2 tools document

    path = tmp_path / "bag.mcap"
    with ros2.Ros2BagWriter(path) as bag:
        for topic, datatype, message in items:
            bag.write(topic, datatype, message, STAMP)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # it points at make_reader
        return {m.channel.topic: m for m in read_ros2_messages(str(path))}


@pytest.mark.parametrize("datatype", TYPES)
def test_definitions_are_concatenated_the_ros2_way_with_every_dependency(datatype):
    text = ros2.message_definition(datatype)
    sections = text.split("\n" + "=" * 80 + "\n")
    names = [s.splitlines()[0].removeprefix("MSG: ") for s in sections[1:]]
    assert len(names) == len(set(names))  # each dependency once
    for name in names:
        package, _, msg = name.partition("/")
        assert (ros2.MSG_DIR / package / "msg" / f"{msg}.msg").read_text() in text
    if "std_msgs/Header header" in text:
        assert "std_msgs/Header" in names and "builtin_interfaces/Time" in names


def test_every_shipped_package_carries_its_licence():
    for package in {t.split("/")[0] for t in TYPES} | {"std_msgs", "geometry_msgs"}:
        assert (ros2.MSG_DIR / package / "LICENSE").stat().st_size > 0, package


def test_depth_images_round_trip_in_both_encodings_and_camera_info_keeps_the_baseline(tmp_path):
    depth = np.array([[0.5, np.nan, 1.25], [2.0, 0.1234, 3.0]], dtype=np.float32)
    K = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
    got = _roundtrip(tmp_path, [
        ("/f", "sensor_msgs/msg/Image", ros2.depth_image(STAMP, depth, "cam", "32FC1")),
        ("/u", "sensor_msgs/msg/Image", ros2.depth_image(5, depth, "cam", "16UC1")),
        ("/i", "sensor_msgs/msg/CameraInfo", ros2.camera_info(5, K, 3, 2, "cam", 0.05)),
    ])  # fmt: skip
    np.testing.assert_array_equal(ros2.image_array(got["/f"].ros_msg), depth)
    mm = ros2.image_array(got["/u"].ros_msg)
    assert np.isnan(mm[0, 1]) and np.nanmax(np.abs(mm - depth)) <= 0.0005 + 1e-7
    info = got["/i"].ros_msg
    assert list(info.k) == K.ravel().tolist() and info.p[3] == pytest.approx(-300.0 * 0.05)
    assert got["/f"].ros_msg.header.stamp.sec == 1_700_000_000
    assert got["/f"].ros_msg.header.stamp.nanosec == 123_456_789


def test_an_unknown_encoding_or_a_short_image_is_named():
    class Msg:
        encoding, height, width, step, is_bigendian, data = "yuv422", 2, 2, 4, 0, bytes(8)

    with pytest.raises(ValueError, match="unsupported encoding 'yuv422'"):
        ros2.image_array(Msg)
    Msg.encoding, Msg.data = "32FC1", bytes(4)
    with pytest.raises(ValueError, match="32FC1 image of 2x2: 4 bytes"):
        ros2.image_array(Msg)


@settings(max_examples=15, deadline=None)
@given(rows=st.integers(1, 7), cols=st.integers(1, 9), seed=st.integers(0, 99))
def test_grid_map_layers_round_trip_exactly(tmp_path_factory, rows, cols, seed):
    rng = np.random.default_rng(seed)
    layers = {"s_a": rng.random((rows, cols)).astype(np.float32),
              "known": (rng.random((rows, cols)) > 0.5).astype(np.float32)}  # fmt: skip
    layers["s_a"][0, 0] = np.nan
    msg = ros2.grid_map(0, layers, 0.005, (-0.3, 1.2), "map", ("s_a",))
    got = _roundtrip(tmp_path_factory.mktemp("g"), [("/g", "grid_map_msgs/msg/GridMap", msg)])
    back, res, origin = ros2.grid_map_layers(got["/g"].ros_msg)
    assert res == 0.005 and origin == pytest.approx((-0.3, 1.2))
    for name in layers:
        np.testing.assert_array_equal(back[name], layers[name])


def test_grid_map_index_0_0_is_the_max_x_max_y_corner_and_its_pose_the_centre():
    layer = np.zeros((3, 4), dtype=np.float32)  # [row = y, col = x]
    layer[2, 3] = 7.0  # the cell at max x, max y
    layer[0, 3] = 5.0  # max x, min y: grid_map index (0, ny - 1)
    msg = ros2.grid_map(0, {"a": layer}, 0.1, (1.0, 2.0), "map")
    data = msg["data"][0]["data"]
    assert data[0] == 7.0  # column-major, (0, 0) first
    assert data[(3 - 1) * 4 + 0] == 5.0  # element (i = 0, j = 2): j * nx + i
    assert msg["info"]["length_x"] == pytest.approx(0.4)
    centre = msg["info"]["pose"]["position"]
    assert (centre["x"], centre["y"]) == pytest.approx((1.2, 2.15))
    dims = msg["data"][0]["layout"]["dim"]
    assert [d["label"] for d in dims] == ["column_index", "row_index"]
    assert [d["size"] for d in dims] == [3, 4]


def test_point_cloud_and_path_decode_with_their_fields(tmp_path):
    xyz = np.array([[0.0, 1.0, 0.002], [0.5, -1.0, -0.001]])
    got = _roundtrip(tmp_path, [
        ("/c", "sensor_msgs/msg/PointCloud2", ros2.point_cloud(0, xyz, np.array([1e-6, 4e-6]),
                                                              "map")),
        ("/p", "nav_msgs/msg/Path", ros2.path_message(0, np.array([[0, 0, 0], [1, 2, np.pi / 2]]),
                                                      "map")),
    ])  # fmt: skip
    cloud = got["/c"].ros_msg
    assert [f.name for f in cloud.fields] == ["x", "y", "z", "variance"]
    points = np.frombuffer(bytes(cloud.data), dtype="<f4").reshape(-1, 4)
    np.testing.assert_allclose(points[:, :3], xyz, atol=1e-7)
    np.testing.assert_allclose(points[:, 3], [1e-6, 4e-6], rtol=1e-6)
    pose = got["/p"].ros_msg.poses[1].pose
    assert (pose.position.x, pose.position.y) == (1.0, 2.0)
    assert pose.orientation.z == pytest.approx(np.sin(np.pi / 4))
