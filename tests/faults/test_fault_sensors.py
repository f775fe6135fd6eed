"""Faulty sensor streams through a replayed session: each fault is counted and left out, the map is
unchanged by what could not be used, and nothing unmapped is ever classified."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from travmap.mapping.mapper import map_accuracy

LAYERS = ("elevation", "variance", "count", "interpolated")


def _same_map(a, b) -> None:
    for name in LAYERS:
        np.testing.assert_array_equal(a.mapper.map.layer(name), b.mapper.map.layer(name), name)
    for name in ("s_a", "p_dropoff"):
        np.testing.assert_array_equal(a.layers.arrays[name], b.layers.arrays[name], name)


def test_the_clean_replay_is_the_reference(
    recorded, clean_replay, truth_heights, replay_with, never_safe_when_unknown
):
    acc = map_accuracy(clean_replay.mapper.map, truth_heights)
    assert acc["rmse_measured_m"] < 0.002
    assert clean_replay.mapper.stats.ignored_reasons == {"no pose or depth": 1} or (
        not clean_replay.mapper.stats.ignored_reasons
    )
    assert not clean_replay.mapper.stats.rejected_messages
    never_safe_when_unknown(clean_replay)


def _shift_cx(dx_px: float) -> np.ndarray:
    shift = np.zeros((3, 3))
    shift[0, 2] = dx_px
    return shift


def test_nan_inf_empty_misshaped_and_out_of_order_frames_change_nothing(
    recorded, clean_replay, replay_with, never_safe_when_unknown
):
    def bad_frames(frame):
        depth = frame.depth_m
        return [
            replace(frame, depth_m=np.full_like(depth, np.nan)),
            replace(frame, depth_m=np.full_like(depth, np.inf)),
            replace(frame, depth_m=np.zeros((0, 0), np.float32)),
            replace(frame, depth_m=depth[..., None].repeat(2, axis=2)),
            replace(frame, depth_m=depth.ravel()),
            replace(frame, depth_m=depth[:10, :10]),  # not the camera's configured size
            replace(frame, K=frame.K + _shift_cx(5000.0)),
            replace(frame, K=np.full((3, 3), np.nan)),
            replace(frame, time_s=float("nan")),
            frame,
            replace(frame, time_s=frame.time_s - 1.0),  # older than the frame before
        ]

    faulty = replay_with(frames=bad_frames)
    _same_map(faulty, clean_replay)
    reasons = faulty.mapper.stats.ignored_reasons
    n = clean_replay.mapper.stats.frames
    assert reasons["out of order (time before the previous frame)"] >= n
    assert reasons["time not finite"] >= n
    assert reasons["intrinsics K not a finite 3x3 matrix with positive focal lengths"] >= n
    assert sum(v for k, v in reasons.items() if k.startswith("depth image is not")) >= 3 * n
    assert sum(v for k, v in reasons.items() if k.startswith("principal point")) >= n
    assert reasons["images 10x10 px, not the 480x360 of camera 'front'"] >= n
    assert faulty.mapper.map.warnings["empty_frame"] >= 2 * (n - 1)  # the NaN and inf copies
    # the steps after the mapping ran for each fused frame and for the first bad copy, later than
    # the frame before (but the very first: no pose yet); a copy no later runs nothing more
    steps = clean_replay.stats.predictions
    assert steps > 10
    assert 2 * steps - 1 <= faulty.stats.predictions <= 2 * steps
    never_safe_when_unknown(faulty)


def test_malformed_messages_are_counted_and_change_nothing(
    recorded, clean_replay, replay_with, never_safe_when_unknown
):
    def bad_messages(topic, time_s, data):
        out = []
        if topic == "/odometry":
            out += [
                (topic, time_s, {k: v for k, v in data.items() if k != "x_m"}),
                (topic, time_s, {**data, "y_m": "up"}),
                (topic, time_s, {**data, "yaw_rad": float("nan")}),
                (topic, float("inf"), data),
            ]
        elif topic == "/inclinometer":
            out += [(topic, time_s, {"gravity_body": [0.0, 1.0]})]
        elif topic == "/georeference/fix":
            out += [(topic, time_s, {"position_geo_m": [float("nan"), 0.0, 0.0]})]
        return [*out, (topic, time_s, data)]

    faulty = replay_with(messages=bad_messages)
    _same_map(faulty, clean_replay)
    rejected = faulty.mapper.stats.rejected_messages
    assert rejected["/odometry: malformed (missing field 'x_m')"] > 10
    assert rejected["/odometry: not finite"] > 10
    assert rejected["/odometry: time not finite"] > 10
    assert any(k.startswith("/odometry: malformed (could not convert") for k in rejected)
    assert any(k.startswith("/inclinometer: malformed (expected 3 numbers") for k in rejected)
    assert rejected["/georeference/fix: not finite"] >= 3


def test_dropped_frames_keep_the_map_accurate(
    recorded, clean_replay, truth_heights, replay_with, never_safe_when_unknown
):
    kept = replay_with(frames=lambda f: [f] if int(round(f.time_s * 10)) % 2 else [])
    clean = map_accuracy(clean_replay.mapper.map, truth_heights)
    acc = map_accuracy(kept.mapper.map, truth_heights)
    assert acc["known_cells"] >= 0.9 * clean["known_cells"]
    # half the frames: at most sqrt(2) the noise, and the variances say so (still calibrated)
    assert acc["rmse_measured_m"] <= 1.45 * clean["rmse_measured_m"]
    assert acc["within_2_sigma"] >= 0.9
    never_safe_when_unknown(kept)


def test_a_dead_camera_leaves_the_wall_unknown_and_never_gives_the_all_clear(
    recorded, clean_replay, replay_with, never_safe_when_unknown
):
    from travmap.adhesion.score import AdhesionClass

    out = replay_with(frames=lambda f: [])  # odometry, fixes, adhesion measurements, but no camera
    assert not out.mapper.map.known.any()
    cls = out.publisher.snapshot().layers["cls"]
    assert np.all(cls == AdhesionClass.UNKNOWN) and np.all(np.isnan(out.layers.arrays["s_a"]))
    assert out.stats.measurements > 10
    kinds = {a["kind"] for a in out.record.advisories}
    assert kinds == {"slow_down"}, (
        out.record.advisories
    )  # "the path ahead is not mapped yet", never "none"
    assert clean_replay.publisher.snapshot().layers["known"].any()


def test_an_odometry_jump_is_left_out_and_does_not_smear_the_map(
    recorded, clean_replay, truth_heights, replay_with, never_safe_when_unknown
):
    def jump(topic, time_s, data):
        if topic == "/odometry" and time_s >= 4.0:
            data = {**data, "x_m": data["x_m"] + 0.3}  # from 4 s on, the wheels read 0.3 m off
        return [(topic, time_s, data)]

    out = replay_with(messages=jump)
    assert out.mapper.stats.odometry_jumps == 1
    clean = map_accuracy(clean_replay.mapper.map, truth_heights)
    acc = map_accuracy(out.mapper.map, truth_heights)
    assert acc["rmse_measured_m"] <= 1.2 * clean["rmse_measured_m"]
    assert (
        acc["known_cells"] <= 1.05 * clean["known_cells"]
    )  # no smeared copy of the wall beside it
    pose, _ = out.mapper.current_pose()
    ref, _ = clean_replay.mapper.current_pose()
    assert np.linalg.norm(pose[:3, 3] - ref[:3, 3]) < 0.01


@pytest.mark.parametrize("offset_m", [0.5, 5.0])
def test_a_far_off_fix_is_rejected_and_does_not_move_the_map(
    recorded, clean_replay, truth_heights, offset_m, replay_with, never_safe_when_unknown
):
    seen = {"n": 0}

    def wild(topic, time_s, data):
        if topic == "/georeference/fix":
            seen["n"] += 1
            if seen["n"] == 3:
                p = data["position_geo_m"]
                data = {**data, "position_geo_m": [p[0] + offset_m, p[1], p[2] - offset_m]}
        return [(topic, time_s, data)]

    out = replay_with(messages=wild)
    assert out.mapper.smoother.stats.fixes_rejected == 1
    clean = map_accuracy(clean_replay.mapper.map, truth_heights)
    acc = map_accuracy(out.mapper.map, truth_heights)
    assert acc["rmse_measured_m"] <= 1.1 * clean["rmse_measured_m"]
    pose, _ = out.mapper.current_pose()
    ref, _ = clean_replay.mapper.current_pose()
    assert np.linalg.norm(pose[:3, 3] - ref[:3, 3]) < 0.005
