"""Several cameras: one whose frames are missing, late or of the wrong size is left out and
counted, and the map and the grid say "unknown" where only it could see."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from travmap.adhesion.score import AdhesionClass

# A rear camera looking steeply behind the robot: at the start, the wall behind it (y < 0) is
# seen by it alone (the front camera's view begins about 0.2 m ahead).
CAMERAS = [{"name": "front"}, {"name": "rear", "yaw_deg": 180.0, "pitch_deg": 60.0}]
BEHIND_M = ((-0.15, -0.4), (0.15, -0.1))  # (x0, y0), (x1, y1) in the map frame


@pytest.fixture(scope="module")
def two_cameras(recorder):
    return recorder(cameras=CAMERAS)


def _behind(session) -> tuple[np.ndarray, np.ndarray]:
    """(map cells known, grid cells' classes) over BEHIND_M."""
    m = session.mapper.map
    (x0, y0), (x1, y1) = BEHIND_M
    res, (ox, oy) = m.resolution_m, m.origin_m[:2]
    rows = slice(int((y0 - oy) / res), int((y1 - oy) / res))
    cols = slice(int((x0 - ox) / res), int((x1 - ox) / res))
    grid = session.publisher.snapshot()
    g, (gx, gy) = grid.resolution_m, grid.origin_m[:2]
    g_rows = slice(int((y0 - gy) / g), int((y1 - gy) / g))
    g_cols = slice(int((x0 - gx) / g), int((x1 - gx) / g))
    return m.known[rows, cols], grid.layers["cls"][g_rows, g_cols]


def test_the_second_camera_maps_what_the_first_never_sees(two_cameras, replay_of):
    report = two_cameras.report
    assert report["cameras"]["rear"]["frames_fused"] == report["cameras"]["front"]["frames_fused"]
    assert report["cameras"]["rear"]["frames_fused"] >= 20
    assert report["mission"]["frames_by_camera"] == {"front": 30, "rear": 30}
    clean = replay_of(two_cameras)
    known, cls = _behind(clean)
    assert known.mean() > 0.9
    assert np.mean(cls != AdhesionClass.UNKNOWN) > 0.1  # the grid there is predicted
    assert clean.mapper.stats.frames_by_camera == {"front": 30, "rear": 30}


def _resized(frame):
    return dataclasses.replace(frame, depth_m=frame.depth_m[:-8, :])


def _late(frame):
    return dataclasses.replace(frame, time_s=frame.time_s - 1.0)


@pytest.mark.parametrize(
    ("fault", "rewrite", "left_out"),
    [
        ("missing", lambda f: [], 0),
        ("wrong size", lambda f: [_resized(f)], 30),
        ("late", lambda f: [_late(f)], 30),
    ],
)
def test_a_camera_whose_frames_are_missing_late_or_misshaped_is_left_out_and_its_view_unknown(
    two_cameras, replay_of, never_safe_when_unknown, fault, rewrite, left_out
):
    session = replay_of(two_cameras, frames=lambda f: rewrite(f) if f.camera == "rear" else [f])
    stats = session.mapper.stats
    assert stats.frames_by_camera == {"front": 30}, fault
    assert stats.ignored_by_camera.get("rear", 0) == left_out
    assert stats.ignored_by_camera.get("front", 0) == 0
    if left_out:
        (reason,) = stats.ignored_reasons
        assert ("not the 480x360" in reason) if fault == "wrong size" else ("late" in reason)
    known, cls = _behind(session)
    assert not known.any(), fault
    assert np.all(cls == AdhesionClass.UNKNOWN)
    never_safe_when_unknown(session)


def test_a_frame_of_a_camera_the_config_does_not_have_is_left_out_and_named(two_cameras, replay_of):
    one_camera = two_cameras.config.model_copy(update={"cameras": two_cameras.config.cameras[:1]})
    session = replay_of(two_cameras, config=one_camera)
    stats = session.mapper.stats
    assert stats.frames_by_camera == {"front": 30} and stats.ignored_by_camera == {"rear": 30}
    assert list(stats.ignored_reasons) == ["camera 'rear' is not configured (cameras: front)"]
