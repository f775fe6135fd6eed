"""The mapping pipeline on simulated missions: accuracy, calibration, slips, replay."""

import numpy as np
import pytest

from travmap.config import config_from_dict
from travmap.frames import so3_log
from travmap.io.mcap_log import LogReader
from travmap.mapping.mapper import Mapper, map_accuracy
from travmap.sim.fields import downsample_mean
from travmap.sim.mission import run_mission
from travmap.sim.surfaces import WallSpec, generate_wall
from travmap.sources import replay_log

# The default config's wall. (On walls with joints the calibration falls short: see the closing note.)
WALL = {
    "family": "realistic",
    "roughness_class": "C1",
    "seed": 7,
    "size_m": [2.0, 3.0],
    "origin_m": [-1.0, -0.5],
}


def config(slips=(), **map_settings):
    return config_from_dict(
        {
            "map": {"size_m": WALL["size_m"], "origin_m": WALL["origin_m"], **map_settings},
            "sim": {
                "wall": WALL,
                "render_resolution_m": 0.003,
                "sensors": {"injected_slips": [list(s) for s in slips]},
            },
            "mission": {"waypoints_m": [[0.0, 0.4], [0.0, 1.4]], "speed_m_s": 0.05},
        }
    )


@pytest.fixture(scope="module")
def wall():
    return generate_wall(
        WallSpec("realistic", "C1", 7, tuple(WALL["size_m"]), tuple(WALL["origin_m"]), 0.001)
    )


def run(cfg, wall, log=None):
    mapper = Mapper(cfg)
    run_mission(cfg, log, wall=wall, on_frame=mapper.on_frame, on_message=mapper.handle)
    mapper.finish_refusion()
    return mapper, map_accuracy(mapper.map, downsample_mean(wall.heights_m, 5))


@pytest.fixture(scope="module")
def clean(wall, tmp_path_factory):
    log = tmp_path_factory.mktemp("map") / "clean.mcap"
    mapper, acc = run(config(), wall, log)
    return mapper, acc, log


def test_map_is_accurate_and_calibrated(clean):
    mapper, acc, _ = clean
    assert acc["measured_cells"] > 30_000
    assert acc["rmse_measured_m"] < 0.002
    assert 0.63 <= acc["within_1_sigma"] <= 0.73
    assert 0.92 <= acc["within_2_sigma"] <= 0.98
    assert mapper.smoother.stats.fixes_used > 5 and mapper.smoother.stats.icp_used > 5


def test_replaying_the_log_rebuilds_the_same_map(clean):
    live, _, log = clean
    cfg = config()
    replayed = Mapper(cfg)
    frames = replay_log(LogReader(log), replayed.handle, replayed.on_frame)
    replayed.finish_refusion()
    assert frames == live.stats.frames
    for name in ("elevation", "variance", "count", "interpolated"):
        np.testing.assert_array_equal(replayed.map.layer(name), live.map.layer(name))


def test_a_tiled_map_replays_the_log_to_the_same_map(clean, tmp_path):
    live, _, log = clean
    cfg = config(tile_cells=64, tiles_in_memory=6, tile_dir=str(tmp_path / "tiles"))
    tiled = Mapper(cfg)
    replay_log(LogReader(log), tiled.handle, tiled.on_frame)
    tiled.finish_refusion()
    assert tiled.map.tile_stats.evictions > 0  # the 2 m x 3 m map is 24 tiles, 6 held
    for name in ("elevation", "variance", "count", "interpolated"):
        np.testing.assert_array_equal(tiled.map.layer(name), live.map.layer(name))


def test_a_pending_registration_is_the_one_the_next_fused_frame_makes(clean):
    """registration_pending (the session defers the latent's update on it) says exactly which
    camera frames bring a keyframe's ICP."""
    _, _, log = clean
    mapper = Mapper(config())
    said, made = [], []

    def on_frame(frame):
        said.append(mapper.registration_pending)
        before = mapper.stats.registrations
        mapper.on_frame(frame)
        made.append(mapper.stats.registrations - before == 1)

    replay_log(LogReader(log), mapper.handle, on_frame)
    assert sum(made) >= 5 and said == made


def _replay_refusing(log, frames_per_frame: int, **map_settings):
    """The log replayed with re-fusion thresholds low enough to re-fuse often; per camera frame:
    the stored frames re-fused, the known cells, whether a re-fusion was still under way."""
    touchy = {"refuse_translation_m": 0.0003, "refuse_rotation_deg": 0.01}
    mapper = Mapper(config(refuse_frames_per_frame=frames_per_frame, **touchy, **map_settings))
    steps, known, pending = [], [], []

    def on_frame(frame):
        refused = mapper.stats.frames_refused
        mapper.on_frame(frame)
        steps.append(mapper.stats.frames_refused - refused)
        known.append(mapper.map.known_cells())
        pending.append(mapper.refusion_pending)

    replay_log(LogReader(log), mapper.handle, on_frame)
    return mapper, np.array(steps), np.array(known), np.array(pending)


def test_a_refusion_runs_a_few_frames_per_camera_frame_and_ends_where_one_at_once_does(clean):
    _, _, log = clean
    at_once, steps_at_once, _, _ = _replay_refusing(log, 10_000)
    assert at_once.stats.refusions >= 3 and steps_at_once.max() > 3  # unbounded: big steps
    mapper, steps, known, pending = _replay_refusing(log, 3)
    assert steps.max() == 3  # bounded per camera frame
    assert pending.sum() >= 3  # and some re-fusions did take several frames
    # a job under way leaves the old cells in the map (the swap only moves a few edge cells)
    assert np.all(np.diff(known) >= -0.01 * known[:-1])
    mapper.finish_refusion()
    assert not mapper.refusion_pending and mapper.stats.refusions >= 2
    # the same frames end in the same cells: only the poses they were re-fused at differ a little
    both = mapper.map.known & at_once.map.known
    assert both.sum() > 0.99 * at_once.map.known_cells()
    diff = np.abs(mapper.map.elevation[both] - at_once.map.elevation[both])
    assert np.median(diff) < 2e-4


def test_a_capped_refusion_keeps_the_cells_only_the_frames_it_left_out_saw(clean):
    mapper, _, log = clean
    capped, _, known, _ = _replay_refusing(log, 10_000, refuse_max_frames=2)
    capped.finish_refusion()
    assert capped.stats.frames_dropped_from_refusion > 10 and capped.stats.refusions >= 3
    # no re-fusion turns a known cell unknown, however few frames it re-fuses
    assert np.all(np.diff(known) >= 0)
    assert capped.map.known_cells() >= 0.999 * mapper.map.known_cells()


@pytest.mark.slow
def test_a_10cm_odometry_slip_the_guard_misses_is_corrected_by_the_fixes(clean, wall):
    _, acc_clean, _ = clean
    # a guard loose enough to let the jump through: the smoother and the re-fusion must repair it
    cfg = config(slips=[(10.0, 0.10, 0.0)], odometry_max_speed_m_s=100.0)
    mapper, acc = run(cfg, wall)  # halfway through the 20 s mission
    assert mapper.stats.odometry_jumps == 0
    assert acc["rmse_measured_m"] <= 1.5 * acc_clean["rmse_measured_m"]
    assert mapper.stats.refusions >= 1  # the smoother moved keyframes and the map was re-fused
    pose, _ = mapper.current_pose()
    assert abs(pose[0, 3]) < 0.01  # the fixes pulled the trajectory back from the 10 cm slip


def test_stereo_only_frames_are_matched_with_sgbm_and_the_map_is_calibrated(wall):
    base = config().model_dump(mode="json")
    base["sim"].update({"record_depth": False, "record_stereo": True})
    base["mission"]["waypoints_m"] = [[0.0, 0.4], [0.0, 1.0]]
    cfg = config_from_dict(base)
    mapper, acc = run(cfg, wall)
    assert mapper.stats.frames >= 20 and acc["measured_cells"] > 90_000
    # with SGBM's sub-pixel correction, the edge erosion and its correlated errors counted, as
    # accurate and calibrated as the depth model's map (1.9 mm; 2.7 mm and 34 % / 74 % without)
    assert acc["rmse_measured_m"] < 0.0022
    assert 0.63 <= acc["within_1_sigma"] <= 0.73
    assert 0.92 <= acc["within_2_sigma"] <= 0.98


def test_an_sgbm_range_that_cannot_reach_the_wall_is_named_with_the_range_it_needs(wall):
    import warnings

    from travmap.sensing.camera import CameraModel

    hires = config_from_dict({"camera": {"width_px": 1280, "height_px": 960}})
    mapper = Mapper(hires)
    with pytest.warns(UserWarning, match=r"sgbm_num_disparities 96 px .* at least 2[0-9]{2}"):
        mapper._check_disparity_range(CameraModel(hires.camera))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the default camera's 96 px reach its nearest wall
        Mapper(config())._check_disparity_range(CameraModel(config().camera))


def _tilt_errors_mrad(frame_inclinometer: bool) -> np.ndarray:
    """Per frame, the body-frame rotation error (x, y, z) of the pose a frame is fused at against
    the truth (mrad), on a C3 wall the chassis rocks on, every sensor exact."""
    cfg = config_from_dict(
        {
            "map": {"size_m": [1.0, 1.4], "origin_m": [-0.5, -0.1],
                    "frame_inclinometer": frame_inclinometer},
            "sim": {
                "wall": {"family": "normed", "roughness_class": "C3", "seed": 9,
                         "size_m": [1.0, 1.4], "origin_m": [-0.5, -0.1], "resolution_m": 0.002},
                "render_resolution_m": 0.004,
                "sensors": {"odometry_slip_fraction": 0.0, "odometry_noise_fraction": 0.0,
                            "odometry_heading_noise_deg_per_m": 0.0,
                            "inclinometer_noise_deg": 0.0, "fix_noise_m": 0.0},
            },
            "mission": {"waypoints_m": [[0.0, 0.4], [0.0, 0.7]], "speed_m_s": 0.05},
            "session": {"advisories": False},
        }
    )  # fmt: skip
    mapper, errors = Mapper(cfg), []

    def on_frame(frame):
        mapper.on_frame(frame)
        T, _ = mapper.current_pose()
        errors.append(so3_log(T[:3, :3].T @ frame.T_map_body_true[:3, :3]))

    run_mission(cfg, None, on_frame=on_frame, on_message=mapper.handle)
    return 1e3 * np.array(errors)


def test_each_frame_takes_the_tilt_the_inclinometer_sees_since_its_keyframe():
    """Driving up a vertical C3 wall the chassis rocks between keyframes. With
    ``map.frame_inclinometer`` a frame's tilt about the horizontal axis (body y: gravity is
    along -x) follows the inclinometer; the roll about gravity (x) it cannot see stays as
    it was."""
    before, after = _tilt_errors_mrad(False), _tilt_errors_mrad(True)
    assert before[:, 1].std() > 1.0  # the rocking the keyframes' tilt misses
    assert after[:, 1].std() < 0.3 * before[:, 1].std()
    assert abs(after[:, 0].std() - before[:, 0].std()) < 0.1 * before[:, 0].std()
