"""MCAP mission logs: read back message for message, metadata, truncation, bad files."""

import warnings

import numpy as np
import pytest

from travmap.config import config_from_dict
from travmap.errors import TravmapError
from travmap.io.mcap_log import LogReader, LogWriter
from travmap.sim.mission import run_mission

CFG = config_from_dict(
    {
        "sim": {
            "wall": {
                "family": "normed",
                "roughness_class": "C1",
                "seed": 4,
                "size_m": [1.2, 1.5],
                "origin_m": [-0.6, -0.2],
                "resolution_m": 0.002,
            },
            "render_resolution_m": 0.006,
            "record_stereo": True,
        },
        "mission": {"waypoints_m": [[0.0, 0.3], [0.0, 0.6]], "speed_m_s": 0.1},
    }
)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "mission.mcap"
    frames = []
    summary = run_mission(CFG, path, on_frame=frames.append)
    return path, summary, frames


def test_log_reads_back_message_for_message(recorded):
    path, summary, frames = recorded
    reader = LogReader(path)
    counts = {}
    times = []
    for msg in reader:
        counts[msg.topic] = counts.get(msg.topic, 0) + 1
        times.append(msg.log_time_ns)
    assert counts == summary.message_counts
    assert times == sorted(times)  # time order
    depth = [m.image() for m in reader.messages({"/camera/depth"})]
    assert len(depth) == len(frames) == summary.frames
    for logged, live in zip(depth, frames, strict=True):
        np.testing.assert_array_equal(logged, live.depth_m)  # bit-identical to what the session saw
    left = next(iter(reader.messages({"/camera/left"}))).image()
    np.testing.assert_array_equal(left, frames[0].left)
    assert not reader.truncated


def test_log_metadata_carries_config_and_wall(recorded):
    path, _, _ = recorded
    reader = LogReader(path)
    assert reader.metadata["wall_seed"] == "4" and reader.metadata["wall_family"] == "normed"
    assert config_from_dict(__import__("yaml").safe_load(reader.config_yaml())) == CFG
    first = {m.topic: m for m in reader}
    assert first["/camera/calibration"].schema_name == "foxglove.CameraCalibration"
    assert first["/truth/pose"].schema_name == "foxglove.PoseInFrame"
    assert first["/odometry"].schema_name == "travmap.Odometry"
    assert set(first["/truth/adhesion"].data) >= {"s_a", "drop_off", "causes"}
    assert "/tf" not in first  # the true pose is /truth/pose; /tf is the session's estimate


def test_the_left_cameras_calibration_has_no_baseline_and_the_right_ones_does(recorded):
    path, _, frames = recorded
    reader = LogReader(path)
    left = next(iter(reader.messages({"/camera/calibration"}))).data
    right = next(iter(reader.messages({"/camera/right/calibration"}))).data
    fx = left.K[0]
    assert list(left.P) == [fx, 0, left.K[2], 0, 0, left.K[4], left.K[5], 0, 0, 0, 1, 0]
    assert right.P[3] == pytest.approx(-fx * CFG.camera.baseline_m)
    assert right.frame_id == left.frame_id == "camera" and list(left.D) == [0.0] * 5
    assert frames[0].baseline_m == pytest.approx(CFG.camera.baseline_m)  # what replay reads


def test_static_transforms_are_the_mount_and_the_georeference(recorded):
    from travmap.sources import _matrix_from_transform

    reader = LogReader(recorded[0])
    static = {m.data.child_frame_id: m.data for m in reader.messages({"/tf_static"})}
    assert static["camera"].parent_frame_id == "base_link"
    assert static["map"].parent_frame_id == "geo"
    np.testing.assert_allclose(
        _matrix_from_transform(static["map"]), CFG.georeference.transform, atol=1e-9
    )


def test_stamps_are_of_the_configured_epoch_and_times_from_the_mission_start(recorded, tmp_path):
    from datetime import UTC, datetime

    from mcap.reader import make_reader

    path = recorded[0]
    epoch_ns = round(datetime(2026, 1, 1, tzinfo=UTC).timestamp() * 1e9)
    with open(path, "rb") as fh:
        stamps = [m.log_time for _, _, m in make_reader(fh).iter_messages()]
    assert min(stamps) >= epoch_ns and max(stamps) < epoch_ns + 60 * 10**9
    reader = LogReader(path)
    assert reader.epoch_ns == epoch_ns
    pose = next(iter(reader.messages({"/truth/pose"})))
    assert 0 <= pose.time_s < 1.0  # back to seconds since the start
    stamp = pose.data.timestamp
    assert stamp.seconds * 10**9 + stamp.nanos == epoch_ns + pose.log_time_ns


def test_every_json_message_is_strict_json_of_its_generated_schema(recorded):
    import json

    from mcap.reader import make_reader

    from travmap.io.messages import MESSAGE_MODELS

    seen = set()
    with open(recorded[0], "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages():
            if channel.message_encoding != "json":
                continue
            assert schema.encoding == "jsonschema"
            assert json.loads(schema.data)["title"] == schema.name
            data = json.loads(message.data, parse_constant=lambda c: pytest.fail(c))
            MESSAGE_MODELS[schema.name].model_validate(data)
            seen.add(schema.name)
    assert seen >= {"travmap.Odometry", "travmap.AdhesionMeasurement", "travmap.AdhesionTruth"}


def test_truncated_log_reads_up_to_the_cut_with_a_warning(recorded, tmp_path):
    path, summary, _ = recorded
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    reader = LogReader(cut)
    with pytest.warns(UserWarning, match="truncated"):
        messages = list(reader)
    assert 0 < len(messages) < sum(summary.message_counts.values())
    assert reader.truncated
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(list(LogReader(path))) == sum(
            summary.message_counts.values()
        )  # the full log: no warning


def test_bad_log_files_are_named(tmp_path):
    with pytest.raises(TravmapError, match="nolog.mcap: log file not found"):
        LogReader(tmp_path / "nolog.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"definitely not mcap")
    with pytest.raises(TravmapError, match="junk.mcap: not an MCAP file"):
        LogReader(junk)
    other = tmp_path / "other.mcap"
    with LogWriter(other, {}) as w:
        w.write_json(
            "/x", 0, {"x_m": 1, "y_m": 0, "yaw_rad": 0, "distance_m": 1}, "travmap.Odometry"
        )
        with pytest.raises(ValueError, match="unknown message schema 'travmap.Nothing'"):
            w.write_json("/y", 0, {}, "travmap.Nothing")
    import mcap.writer

    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as fh:
        writer = mcap.writer.Writer(fh)
        writer.start()
        writer.finish()
    with pytest.raises(TravmapError, match="not a travmap log"):
        LogReader(foreign)
    # A log from another (future) format version.
    future = tmp_path / "future.mcap"
    with open(future, "wb") as fh:
        writer = mcap.writer.Writer(fh)
        writer.start()
        writer.add_metadata("travmap", {"format_version": "99", "travmap_version": "9.0"})
        writer.finish()
    with pytest.raises(TravmapError, match="log format version 99"):
        LogReader(future)
    assert len(list(LogReader(other))) == 1
