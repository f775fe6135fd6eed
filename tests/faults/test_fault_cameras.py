"""Several cameras: one whose frames are missing, late or of the wrong size is left out and
counted, and the map and the grid say "unknown" where only it could see."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from travmap.adhesion.score import AdhesionClass
from travmap.frames import cells_of

# A rear camera looking steeply behind the robot: at the start, the wall behind it (y < 0) is
# seen by it alone (the front camera's view begins about 0.2 m ahead).
CAMERAS = [{"name": "front"}, {"name": "rear", "yaw_deg": 180.0, "pitch_deg": 60.0}]
BEHIND_M = ((-0.15, -0.4), (0.15, -0.1))  # (x0, y0), (x1, y1) in the map frame


@pytest.fixture(scope="module")
def two_cameras(recorder):
    return recorder(cameras=CAMERAS)


def _window(layer: np.ndarray, origin_m, resolution_m: float) -> np.ndarray:
    """The cells of a [row = y, col = x] layer over BEHIND_M."""
    (r0, c0), (r1, c1) = cells_of(np.array(BEHIND_M), origin_m[:2], resolution_m)
    return layer[r0:r1, c0:c1]


def _behind(session) -> tuple[np.ndarray, np.ndarray]:
    """(map cells known, grid cells' classes) over BEHIND_M."""
    m, grid = session.mapper.map, session.publisher.snapshot()
    return (_window(m.known, m.origin_m, m.resolution_m),
            _window(grid.layers["cls"], grid.origin_m, grid.resolution_m))  # fmt: skip


def _frames(recorded) -> int:
    """Frames each camera took in the recorded mission (both run at the same rate)."""
    by_camera = recorded.report["mission"]["frames_by_camera"]
    assert by_camera["front"] == by_camera["rear"] >= 20
    return by_camera["front"]


def test_the_second_camera_maps_what_the_first_never_sees(two_cameras, replay_of):
    n = _frames(two_cameras)
    cameras = two_cameras.report["cameras"]
    assert cameras == {
        name: {"frames_fused": n, "frames_left_out": 0, "frames_aligned": 0,
               "alignments_rejected": 0}
        for name in ("front", "rear")
    }  # fmt: skip
    clean = replay_of(two_cameras)
    known, cls = _behind(clean)
    assert known.mean() > 0.9
    assert np.mean(cls != AdhesionClass.UNKNOWN) > 0.1  # the grid there is predicted
    assert clean.mapper.stats.frames_by_camera == {"front": n, "rear": n}


def test_a_camera_set_to_align_to_the_map_aligns_its_frames_where_the_map_is_known(
    two_cameras, replay_of
):
    n = _frames(two_cameras)
    front, rear = two_cameras.config.cameras
    config = two_cameras.config.model_copy(
        update={"cameras": (front, rear.model_copy(update={"align_to_map": True}))}
    )
    session = replay_of(two_cameras, config=config)
    stats = session.mapper.stats
    # the rear camera looks at what the front one mapped on the way; its first frames (the wall
    # behind the start, seen by it alone) have nothing to align to
    assert "front" not in stats.aligned_by_camera
    assert n // 2 <= stats.aligned_by_camera["rear"] < n
    assert stats.alignment_rejected_by_camera == {}
    assert stats.frames_by_camera == {"front": n, "rear": n}


def _resized(frame):
    return dataclasses.replace(frame, depth_m=frame.depth_m[:-8, :])


def _late(frame):
    return dataclasses.replace(frame, time_s=frame.time_s - 1.0)


@pytest.mark.parametrize(
    ("fault", "rewrite"),
    [
        ("missing", lambda f: []),
        ("wrong size", lambda f: [_resized(f)]),
        ("late", lambda f: [_late(f)]),
    ],
)
def test_a_camera_whose_frames_are_missing_late_or_misshaped_is_left_out_and_its_view_unknown(
    two_cameras, replay_of, never_safe_when_unknown, fault, rewrite
):
    n = _frames(two_cameras)
    session = replay_of(two_cameras, frames=lambda f: rewrite(f) if f.camera == "rear" else [f])
    stats = session.mapper.stats
    assert stats.frames_by_camera == {"front": n}, fault
    left_out = 0 if fault == "missing" else n
    assert stats.ignored_by_camera == ({"rear": left_out} if left_out else {})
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
    stats, n = session.mapper.stats, _frames(two_cameras)
    assert stats.frames_by_camera == {"front": n} and stats.ignored_by_camera == {"rear": n}
    assert list(stats.ignored_reasons) == ["camera 'rear' is not configured (cameras: front)"]
