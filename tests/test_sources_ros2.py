"""A ROS 2 bag as a source: what a RealSense recording gives, and the bad recordings a user
brings (each refused with the topic and the problem, or, one bad frame, left out and counted)."""

import numpy as np
import pytest

from travmap.cli import main
from travmap.config import Config, config_from_dict
from travmap.io import ros2
from travmap.sources_ros2 import is_ros2_bag, replay_ros2

EPOCH = 1_767_225_600 * 10**9
NAMES = Config().ros2
K = np.array([[200.0, 0, 31.5], [0, 200.0, 23.5], [0, 0, 1]])


def _odometry(t_ns, x, y, yaw, frame="odom"):
    q = {"x": 0.0, "y": 0.0, "z": float(np.sin(yaw / 2)), "w": float(np.cos(yaw / 2))}
    zero = {"x": 0.0, "y": 0.0, "z": 0.0}
    return {
        "header": ros2.header(t_ns, frame),
        "child_frame_id": "base_link",
        "pose": {
            "pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": q},
            "covariance": [0.0] * 36,
        },
        "twist": {"twist": {"linear": zero, "angular": zero}, "covariance": [0.0] * 36},
    }


def _bag(path, frames=3, size=(64, 48), info_size=(64, 48), encoding="16UC1", odom_frame="odom",
         info=True, bad_frame=None, imu_frame="base_link"):  # fmt: skip
    """A small RealSense-like recording: depth + CameraInfo, odometry, IMU, /tf_static."""
    with ros2.Ros2BagWriter(path) as bag:
        mount = np.eye(4)
        mount[:3, 3] = (0.0, 0.0, 0.5)
        tf = ros2.transform_stamped(EPOCH, mount, "base_link", "camera_depth_optical_frame")
        bag.write("/tf_static", "tf2_msgs/msg/TFMessage", {"transforms": [tf]}, EPOCH)
        for k in range(frames):
            t = EPOCH + (k + 1) * 100_000_000
            bag.write(NAMES.odometry_topic, "nav_msgs/msg/Odometry",
                      _odometry(t, 0.0, 0.01 * k, np.pi / 2, odom_frame), t)  # fmt: skip
            imu = {"header": ros2.header(t, imu_frame),
                   "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                   "orientation_covariance": [-1.0] + [0.0] * 8,
                   "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
                   "angular_velocity_covariance": [0.0] * 9,
                   "linear_acceleration": {"x": -9.81, "y": 0.0, "z": 0.0},
                   "linear_acceleration_covariance": [0.0] * 9}  # fmt: skip
            bag.write(NAMES.imu_topic, "sensor_msgs/msg/Imu", imu, t)
            if info:
                bag.write(
                    NAMES.depth_info_topic,
                    "sensor_msgs/msg/CameraInfo",
                    ros2.camera_info(t, K, *info_size, "camera_depth_optical_frame"),
                    t,
                )
            shape = (size[1], size[0]) if k != bad_frame else (size[1] // 2, size[0])
            depth = np.full(shape, 0.5, dtype=np.float32)
            msg = ros2.depth_image(t, depth, "camera_depth_optical_frame", "16UC1")
            msg["encoding"] = encoding
            bag.write(NAMES.depth_topic, "sensor_msgs/msg/Image", msg, t)
    return path


def test_a_realsense_like_bag_gives_frames_odometry_and_gravity_in_the_body_frame(tmp_path):
    path = _bag(tmp_path / "ok.mcap")
    assert is_ros2_bag(path)
    frames, messages = [], []
    result = replay_ros2(path, Config(), lambda *m: messages.append(m), frames.append)
    assert result.frames == 3 and not result.left_out
    first = frames[0]
    assert first.time_s == pytest.approx(0.1) and first.depth_m.shape == (48, 64)
    assert np.nanmax(np.abs(first.depth_m - 0.5)) < 1e-6  # 500 mm counts at 1 mm
    np.testing.assert_allclose(first.K, K)
    assert first.T_body_cam[2, 3] == pytest.approx(0.5)  # the mount from /tf_static
    odometry = [d for topic, _, d in messages if topic == "/odometry"]
    assert odometry[2]["y_m"] == pytest.approx(0.02) and odometry[2]["yaw_rad"] == pytest.approx(
        np.pi / 2
    )
    assert odometry[2]["distance_m"] == pytest.approx(0.02)
    gravity = [d["gravity_body"] for topic, _, d in messages if topic == "/inclinometer"]
    np.testing.assert_allclose(gravity[0], [1.0, 0.0, 0.0])  # specific force -x: gravity +x


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"info": False}, "/camera/camera/depth/camera_info: missing"),
        ({"encoding": "yuv422"}, "/camera/camera/depth/image_rect_raw: depth encoding 'yuv422'"),
        ({"info_size": (640, 480)}, "image_rect_raw: image of 64x48 but its CameraInfo"),
        ({"odom_frame": "map"}, "/odom: odometry in frame 'map', configured ros2.odometry_frame"),
        ({"imu_frame": "imu_link"}, "/camera/camera/imu: frame 'imu_link' is not placed"),
    ],
)
def test_bad_recordings_exit_2_naming_the_topic_and_the_problem(tmp_path, capsys, kwargs, message):
    path = _bag(tmp_path / "bad.mcap", **kwargs)
    out = tmp_path / "out"
    assert main(["replay", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err


def test_a_bag_with_none_of_the_configured_topics_is_refused(tmp_path, capsys):
    path = tmp_path / "other.mcap"
    with ros2.Ros2BagWriter(path) as bag:
        bag.write("/chatter", "std_msgs/msg/String", {"data": "hi"}, EPOCH)
    assert main(["replay", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "none of the configured ros2 topics" in err and "/chatter" in err
    assert not (tmp_path / "o").exists()  # nothing written for a bag that cannot replay


def test_one_bad_frame_later_on_is_left_out_and_counted_never_fused(tmp_path):
    path = _bag(tmp_path / "one_bad.mcap", frames=4, bad_frame=2)
    frames = []
    result = replay_ros2(path, Config(), None, frames.append)
    assert result.frames == 3 and len(frames) == 3
    assert result.left_out == {
        "/camera/camera/depth/image_rect_raw: image of 64x24 but its CameraInfo on "
        "/camera/camera/depth/camera_info says 64x48": 1
    }


def test_topics_come_from_the_ros2_section(tmp_path):
    path = _bag(tmp_path / "ok.mcap")
    from travmap.errors import TravmapError

    with pytest.raises(TravmapError, match="/di: missing"):
        replay_ros2(path, config_from_dict({"ros2": {"depth_info_topic": "/di"}}))
    with pytest.raises(TravmapError, match="no camera images: neither /d"):
        replay_ros2(path, config_from_dict({"ros2": {"depth_topic": "/d"}}))


def test_a_stereo_pair_without_depth_replays_as_stereo_frames_for_sgbm(tmp_path):
    """A simulated stereo mission's pair (left + right mono8 with their CameraInfo) as a bag
    without depth: the source hands the mapper the same pair, intrinsics and baseline."""
    from travmap.io.mcap_log import LogReader
    from travmap.session.ros2_export import Ros2Translator
    from travmap.sim.mission import run_mission

    cfg = config_from_dict({
        "sim": {"wall": {"family": "normed", "roughness_class": "C1", "seed": 4,
                         "size_m": [1.2, 1.5], "origin_m": [-0.6, -0.2], "resolution_m": 0.002},
                "render_resolution_m": 0.006, "record_stereo": True, "record_depth": False},
        "mission": {"waypoints_m": [[0.0, 0.3], [0.0, 0.45]], "speed_m_s": 0.1},
    })  # fmt: skip
    native = []
    run_mission(cfg, tmp_path / "m.mcap", on_frame=native.append)
    reader = LogReader(tmp_path / "m.mcap")
    with ros2.Ros2BagWriter(tmp_path / "stereo.mcap") as bag:
        translator = Ros2Translator(cfg, bag, reader.epoch_ns)
        for msg in reader.messages():
            translator.on_message(msg.topic, msg.log_time_ns, msg.data)
    frames = []
    result = replay_ros2(tmp_path / "stereo.mcap", cfg, None, frames.append)
    assert result.frames == len(native) > 0 and not result.left_out
    for got, want in zip(frames, native, strict=True):
        assert got.depth_m is None and got.time_s == pytest.approx(want.time_s, abs=1e-9)
        np.testing.assert_array_equal(got.left, want.left)
        np.testing.assert_array_equal(got.right, want.right)
        np.testing.assert_allclose(got.K, want.K)
        assert got.baseline_m == pytest.approx(want.baseline_m)
        np.testing.assert_allclose(got.T_body_cam, want.T_body_cam, atol=1e-12)
