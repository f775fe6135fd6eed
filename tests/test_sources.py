"""Replaying a recorded log as the stream a live session sees: frames and messages, in order."""

import numpy as np
import pytest

from travmap.frames import pose2_to_transform
from travmap.io import topics
from travmap.io.mcap_log import LogReader, LogWriter
from travmap.sources import replay_log


def _log(path, with_calibration=True):
    K = np.array([[300.0, 0.0, 15.5], [0.0, 300.0, 11.5], [0.0, 0.0, 1.0]])
    T_mount = pose2_to_transform(0.1, 0.0, 0.0, 0.5)
    with LogWriter(path, {"format_version": "1", "config_yaml": "{}"}) as log:
        log.write_transform(topics.TF_STATIC, 0, T_mount, "base_link", "camera")
        for k in range(3):
            t_ns = int((k + 1) * 0.5e9)
            log.write_json(topics.ODOMETRY, t_ns, {"x_m": 0.0, "y_m": 0.1 * k, "yaw_rad": 1.57},
                           topics.SCHEMAS[topics.ODOMETRY])  # fmt: skip
            log.write_pose(topics.TRUTH_POSE, t_ns, pose2_to_transform(0.0, 0.1 * k, 1.57))
            if with_calibration:
                log.write_calibration(topics.CAMERA_CALIBRATION, t_ns, K, 32, 24, 0.12)
            log.write_image(topics.CAMERA_DEPTH, t_ns, np.full((24, 32), 0.8 + k, np.float32))
            log.write_json(topics.TRACKER, t_ns, {"s_a": 0.3}, topics.SCHEMAS[topics.TRACKER])
    return K, T_mount


def test_a_log_replays_as_frames_with_their_calibration_mount_and_pose(tmp_path):
    K, T_mount = _log(tmp_path / "m.mcap")
    frames, messages = [], []
    n = replay_log(LogReader(tmp_path / "m.mcap"), lambda *m: messages.append(m), frames.append)
    assert n == 3 and len(frames) == 3
    for k, f in enumerate(frames):
        assert f.time_s == 0.5 * (k + 1)
        np.testing.assert_allclose(f.K, K)
        np.testing.assert_allclose(f.T_body_cam, T_mount, atol=1e-12)
        assert f.baseline_m == 0.12 and float(f.depth_m[0, 0]) == np.float32(0.8 + k)
        np.testing.assert_allclose(f.T_map_body_true[:3, 3], [0.0, 0.1 * k, 0.0], atol=1e-9)
    odometry = [m for m in messages if m[0] == topics.ODOMETRY]
    assert [m[2]["y_m"] for m in odometry] == [0.0, 0.1, 0.2]
    # travmap's own channels reach the consumer too; the session is the one that ignores them
    assert [m[0] for m in messages].count(topics.TRACKER) == 3
    times = [m[1] for m in messages]
    assert times == sorted(times)


def test_depth_before_any_calibration_is_not_a_frame(tmp_path):
    _log(tmp_path / "m.mcap", with_calibration=False)
    frames = []
    assert replay_log(LogReader(tmp_path / "m.mcap"), None, frames.append) == 0 and frames == []


def test_each_camera_of_a_log_replays_on_its_own_topics_with_its_own_calibration_and_mount(
    tmp_path,
):
    K_far = np.array([[300.0, 0.0, 15.5], [0.0, 300.0, 11.5], [0.0, 0.0, 1.0]])
    K_near = np.array([[200.0, 0.0, 7.5], [0.0, 200.0, 5.5], [0.0, 0.0, 1.0]])
    T_far, T_near = pose2_to_transform(0.1, 0.0, 0.0, 0.5), pose2_to_transform(0.3, 0.0, 0.2, 0.2)
    near = topics.camera_topics("near", first=False)
    assert near.depth == "/cameras/near/depth" and near.frame_id == "camera_near"
    with LogWriter(tmp_path / "m.mcap", {"format_version": "1", "config_yaml": "{}"}) as log:
        log.write_transform(topics.TF_STATIC, 0, T_far, "base_link", "camera")
        log.write_transform(topics.TF_STATIC, 0, T_near, "base_link", near.frame_id)
        for k in range(2):
            t_ns = int((k + 1) * 0.5e9)
            log.write_calibration(topics.CAMERA_CALIBRATION, t_ns, K_far, 32, 24)
            log.write_calibration(topics.CAMERA_RIGHT_CALIBRATION, t_ns, K_far, 32, 24, 0.12)
            log.write_image(topics.CAMERA_DEPTH, t_ns, np.full((24, 32), 0.8, np.float32))
            log.write_calibration(
                near.calibration, t_ns + 1, K_near, 16, 12, frame_id="camera_near"
            )
            log.write_calibration(near.right_calibration, t_ns + 1, K_near, 16, 12, 0.018,
                                  frame_id="camera_near")  # fmt: skip
            log.write_image(near.depth, t_ns + 1, np.full((12, 16), 0.15, np.float32))
    frames = []
    assert replay_log(LogReader(tmp_path / "m.mcap"), None, frames.append) == 4
    assert [f.camera for f in frames] == [None, "near", None, "near"]
    for f in frames:
        far = f.camera is None
        np.testing.assert_allclose(f.K, K_far if far else K_near)
        np.testing.assert_allclose(f.T_body_cam, T_far if far else T_near, atol=1e-12)
        assert f.baseline_m == pytest.approx(0.12 if far else 0.018)
        assert f.depth_m.shape == ((24, 32) if far else (12, 16))
