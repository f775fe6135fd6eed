"""Mapping sessions: `travmap run` and `travmap replay` as a user runs them."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.cli import main
from travmap.config import config_from_dict, load_config
from travmap.io.mcap_log import LogWriter

SHORT = {
    "map": {"resolution_m": 0.005, "size_m": [1.6, 2.2], "origin_m": [-0.8, -0.5]},
    "sim": {
        "wall": {
            "family": "normed",
            "roughness_class": "C1",
            "seed": 2,
            "size_m": [1.6, 2.2],
            "origin_m": [-0.8, -0.5],
        },
    },
    "mission": {"waypoints_m": [[0.0, 0.0], [0.0, 1.1]], "speed_m_s": 0.1},
}


def _check_session_channels(log_path, frames: int) -> None:
    """What Foxglove shows of the session: the smoothed pose on /tf with its covariance, the
    trajectory, one advisory channel, and strict JSON of the generated schemas."""
    from mcap.reader import make_reader

    from travmap.io.mcap_log import LogReader
    from travmap.io.messages import MESSAGE_MODELS

    reader = LogReader(log_path)
    tf = [m.data for m in reader.messages({"/tf"})]
    assert len(tf) == frames - 1 or len(tf) == frames  # every fused frame after the first pose
    assert {(t.parent_frame_id, t.child_frame_id) for t in tf} == {("map", "base_link")}
    poses = list(reader.messages({"/travmap/pose"}))
    covariances = [m.data["covariance"] for m in reader.messages({"/travmap/pose_covariance"})]
    assert len(poses) == len(covariances) == len(tf)
    last = np.reshape(covariances[-1], (6, 6))
    np.testing.assert_allclose(last, last.T, atol=1e-15)
    assert np.linalg.eigvalsh(last).min() > -1e-12 and 0 < last[0, 0] < 0.01  # x sigma < 10 cm
    truth = list(reader.messages({"/truth/pose"}))[-1].data.pose.position
    estimate = poses[-1].data.pose.position
    assert abs(estimate.x - truth.x) < 0.05 and abs(estimate.y - truth.y) < 0.05
    trajectory = list(reader.messages({"/travmap/trajectory"}))
    assert trajectory and len(trajectory[-1].data.poses) > 1
    topics_seen = set()
    with open(log_path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages():
            topics_seen.add(channel.topic)
            if channel.message_encoding == "json":
                MESSAGE_MODELS[schema.name].model_validate(json.loads(message.data))
    assert "/mission/advisory" not in topics_seen


def _check_a_planner_crosses_the_served_grid(run_dir, load_tool, capsys) -> None:
    """tools/plan_ompl.py over `travmap serve` of the run's grid: from the lowest to the highest
    traversable cell of the known region, and the server's /v1/path agrees."""
    pytest.importorskip("ompl")
    from server_app import Serving

    from travmap.traversability import load_grid

    grid = load_grid(run_dir / "grid.npz")
    with Serving(run_dir / "grid.npz") as server:
        assert load_tool("plan_ompl").main(["--server", server.url, "--json", "--time", "5"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["server_says_traversable"] and not result["crosses_unknown"], result
    ys = (
        grid.origin_m[1]
        + (np.argwhere(np.asarray(grid.traversable))[:, 0] + 0.5) * grid.resolution_m
    )
    start, goal = result["waypoints_m"][0], result["waypoints_m"][-1]
    assert goal[1] - start[1] > 0.6 * (ys.max() - ys.min())  # across the known region


def _check_the_grid_covers_the_known_wall(run_dir) -> None:
    """No seams: the final grid knows exactly the cells whose ring coverage on the final map
    meets features.min_coverage (a cell = the robot centred there)."""
    from travmap.mapping.elevation import ElevationMap
    from travmap.surface.masks import kernel_from_config
    from travmap.surface.matrix import feature_columns_at
    from travmap.traversability import load_grid

    config = load_config(run_dir / "config.yaml")
    grid = load_grid(run_dir / "grid.npz")
    m = ElevationMap.load(run_dir / "map.npz")
    stride = config.features.stride_cells
    cells = np.argwhere(np.ones(grid.shape, dtype=bool))
    kernel = kernel_from_config(config.features, config.robot, m.resolution_m)
    columns = feature_columns_at(m.elevation, m.resolution_m, kernel,
                                 cells * stride + stride // 2, config.features)  # fmt: skip
    covered = (columns["coverage"] >= config.features.min_coverage).reshape(grid.shape)
    covered &= np.isfinite(columns["Sq"]).reshape(grid.shape)
    known = grid.layers["known"]
    assert covered.sum() > 1000
    np.testing.assert_array_equal(known, covered)
    assert known.any(axis=0).sum() == covered.any(axis=0).sum()  # no unknown column inside


def _config_file(tmp_path, data, name="c.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.slow
def test_run_then_replay_gives_bit_identical_map_and_grid(tmp_path, capsys, load_tool):
    # the whole wall, within the default frame budget, the rest at the end; the grid must then
    # know every covered cell, and a planner plan across it
    session = {"output_dir": str(tmp_path), "run_name": "r", "whole_wall": True}
    data = {**SHORT, "session": session}
    cfg = _config_file(tmp_path, data)
    assert main(["run", str(cfg), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    run_dir = tmp_path / "r"
    for name in (
        "mission.mcap",
        "map.npz",
        "map.tif",
        "map.laz",
        "grid.npz",
        "grid.tif",
        "report.json",
        "elevation.png",
        "s_a_map.png",
        "mission.png",
        "timeline.png",
        "config.yaml",
    ):
        assert (run_dir / name).stat().st_size > 0, name
    assert report["frames"] > 5 and report["predictions"] > 0
    assert report["map"]["accuracy_vs_truth"]["rmse_measured_m"] < 0.003
    assert report["predicted_vs_actual"]["samples"] > 0
    assert report["mission"]["message_counts"]["/travmap/tracker"] > 0
    _check_session_channels(run_dir / "mission.mcap", report["frames"])
    _check_the_grid_covers_the_known_wall(run_dir)
    _check_a_planner_crosses_the_served_grid(run_dir, load_tool, capsys)

    assert (
        main(
            ["replay", str(run_dir / "mission.mcap"), "--out", str(tmp_path / "replay"), "--quiet"]
        )
        == 0
    )
    for name in ("map.npz", "grid.npz"):
        assert (run_dir / name).read_bytes() == (tmp_path / "replay" / name).read_bytes(), name
    # what the seal felt: the latent, updated as the robot drove, the same again in the replay
    latent = report["latent"]
    assert latent["latent_updates"] >= 5 and latent["sq_sub_sigma_ln"] < 0.5
    assert latent["sq_sub_lo_m"] < latent["sq_sub_median_m"] < latent["sq_sub_hi_m"]
    replayed = json.loads((tmp_path / "replay" / "report.json").read_text())
    assert 0.0 < latent["felt_s_a"] < 1.0  # the S_A the seal measured on the wall
    for key in ("sq_sub_median_m", "sq_sub_sigma_ln", "latent_updates", "felt_s_a"):
        assert replayed["latent"][key] == latent[key], key
    assert replayed["calibration"] == report["calibration"]
    assert report["calibration"]["calibration_pairs"] > 5
    # the physics' prediction ahead paired with what the seal measured where it got to
    physics = latent["physics_calibration"]
    assert physics["calibration_pairs"] > 0
    assert replayed["latent"]["physics_calibration"] == physics
    # (a log cut part-way replays up to the cut: tests/faults/test_fault_files.py)


def test_replay_errors_exit_2(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "missing.mcap")]) == 2
    assert "missing.mcap: log file not found" in capsys.readouterr().err
    old = tmp_path / "old.mcap"
    with LogWriter(old, {"format_version": "0", "config_yaml": "{}"}):
        pass
    assert main(["replay", str(old)]) == 2
    assert "log format version 0" in capsys.readouterr().err


def test_run_with_a_bad_config_exits_2(tmp_path, capsys):
    cfg = _config_file(tmp_path, {"session": {"corridor_widht_m": 1.0}})
    assert main(["run", str(cfg)]) == 2
    assert "session.corridor_widht_m: unknown key" in capsys.readouterr().err
    cfg = _config_file(tmp_path, {"model": {"path": str(tmp_path / "none.skops")}}, "m.yaml")
    assert main(["run", str(cfg), "--quiet"]) == 2
    assert "none.skops: model file not found" in capsys.readouterr().err


def test_the_server_answers_from_a_live_session(repo_root):
    """`travmap run --serve` hands the session's publisher to the app: each new grid is served."""
    from fastapi.testclient import TestClient

    from travmap.adhesion.models import AdhesionPrediction
    from travmap.server import create_app
    from travmap.session import Session

    config = load_config(repo_root / "configs" / "default.yaml")
    session = Session(config)
    client = TestClient(create_app(session.publisher, config))
    first = client.get("/v1/meta").json()
    answer = client.post("/v1/points", json={"points": [[0.0, 1.0]]}).json()
    assert answer["known"] == [False] and answer["traversable"] == [False]  # nothing mapped yet
    rows, cols = np.indices(session.grid_shape).reshape(2, -1)
    n = len(rows)
    session.layers.write(
        np.column_stack([rows, cols]),
        AdhesionPrediction(*(np.full(n, v) for v in (0.3, 0.2, 0.4, 0.01)), None, None),
        1.0,
    )
    session.publish_grid(1.0)
    second = client.get("/v1/meta").json()
    assert second["version"] == first["version"] + 1
    answer = client.post("/v1/points", json={"points": [[0.0, 1.0]]}).json()
    assert answer["known"] == [True] and answer["s_a"] == [pytest.approx(0.3)]


def test_the_session_applies_the_configured_level_and_thresholds(repo_root):
    from travmap.errors import TravmapError
    from travmap.session import load_predictor

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["model"].update(confidence_level=0.8, dropoff_probability=0.2)
    predictor, _, _ = load_predictor(config_from_dict(data))
    assert predictor.confidence_level == 0.8 and predictor.dropoff_probability == 0.2
    data["model"]["confidence_level"] = 0.77
    with pytest.raises(TravmapError, match="model.confidence_level: 0.77 is not calibrated"):
        load_predictor(config_from_dict(data))


def test_a_map_finer_than_the_models_warns_that_its_features_are_out_of_domain(repo_root):
    """The shipped model learnt on 5 mm maps: a 2 mm session still runs, with a warning that
    names the key and both resolutions; the default map loads silently."""
    import warnings

    from travmap.session import load_predictor

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_predictor(config_from_dict(data))
    data["map"]["resolution_m"] = 0.002
    with pytest.warns(UserWarning, match=r"map.resolution_m: .* 5 mm map and this map is 2 mm"):
        predictor, meta, _ = load_predictor(config_from_dict(data))
    assert meta["map_resolution_m"] == 0.005


def _flat_wall_session(config, predictor):
    """A session on a flat, fully known map with the robot fixed at (0, 0.6) facing +y (up the
    wall), its mapper a stand-in; frames are SimpleNamespace(time_s=...)."""
    import dataclasses
    from types import SimpleNamespace

    from travmap.mapping.elevation import ElevationMap
    from travmap.mapping.mapper import MapperStats
    from travmap.session import Session, build_parts

    flat = ElevationMap.from_config(config)
    flat.elevation[:] = 0.0
    flat.variance[:] = 1e-6
    pose = np.eye(4)
    pose[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # facing +y (up the wall)
    pose[:2, 3] = (0.0, 0.6)
    mapper = SimpleNamespace(
        map=flat,
        stats=MapperStats(frames=1),
        current_pose=lambda: (pose, np.eye(6) * 1e-8),
        trajectory=lambda: np.zeros((1, 3)),
        on_frame=lambda frame, refuse_frames=None: SimpleNamespace(ignored=False),  # fused
        handle=lambda topic, time_s, data: None,
        take_changed_window=lambda: None,  # the map never changes
        registration_pending=False,
    )
    parts = dataclasses.replace(build_parts(config, predictor=predictor), mapper=mapper)
    return Session(config, parts=parts)


class _Constant:
    """A predictor answering the same S_A, interval and P(drop-off) for every row it is handed."""

    def __init__(self, p_dropoff: float):
        self.p_dropoff, self.seen = p_dropoff, []

    def predict_full(self, X, chunk_rows=4000):
        from travmap.adhesion.models import AdhesionPrediction

        self.seen.append(X)
        n = len(X)
        return AdhesionPrediction(np.full(n, 0.4), np.full(n, 0.3), np.full(n, 0.5),
                                  np.full(n, self.p_dropoff), np.zeros(n, np.int8),
                                  np.zeros(n, bool))  # fmt: skip


def test_a_session_is_built_from_parts_a_test_hands_in(repo_root):
    """The session runs its row of steps on whatever parts it is given: here a mapper whose map
    is a flat, fully known wall at a fixed pose, and a predictor that answers S_A 0.4 with the
    features it was handed; the grid then holds that answer on the corridor ahead, and only there."""
    from types import SimpleNamespace

    from travmap.surface.matrix import FEATURE_COLUMNS

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["session"] = {"whole_wall": False}  # the corridor's cells, every frame
    constant = _Constant(0.01)
    session = _flat_wall_session(config_from_dict(data), constant)
    seen = constant.seen
    session.on_frame(SimpleNamespace(time_s=1.0))
    assert seen and seen[0].shape[1] == len(FEATURE_COLUMNS)
    stamps = session.publisher.snapshot().layers["predicted_at_s"]
    assert np.nanmin(stamps) == np.nanmax(stamps) == 1.0  # the frame's time, where predicted
    np.testing.assert_allclose(seen[0][:, FEATURE_COLUMNS.index("Sq")], 0.0, atol=1e-12)
    np.testing.assert_allclose(seen[0][:, -1], 90.0)  # the wall's inclination, deg
    grid = session.publisher.snapshot()
    s_a = grid.layers["s_a"][grid.layers["known"]]
    assert s_a.size == session.stats.cells_predicted > 0 and np.allclose(s_a, 0.4)
    ahead = grid.query_points(np.array([[0.0, 1.2], [0.0, 0.2]]))
    assert ahead.known.tolist() == [True, False]  # the corridor ahead, not behind the robot
    assert math.isclose(session.estimated_pose()[2], math.pi / 2)

    # once the seal has felt the wall, an in-mission SVR (when the model file has one) takes the
    # map's features and the latent posterior: ln Sq_sub median and its sigma
    seen.clear()
    session.latent_predictor = constant
    session.latent.filter.updates = 1
    session.on_frame(SimpleNamespace(time_s=2.0))
    estimate = session.latent.estimate()
    assert seen[0].shape[1] == len(FEATURE_COLUMNS) + 2
    np.testing.assert_allclose(seen[0][:, -2], math.log(estimate.median_m))
    np.testing.assert_allclose(seen[0][:, -1], estimate.sigma_ln)


@pytest.mark.parametrize("budget, per_frame", [(100, 1), (330, 3), (1700, 5)])
def test_a_small_budget_checks_fewer_cells_a_frame_but_always_one(repo_root, budget, per_frame):
    """The alarm checks take what the frame's budget has left (cells of ring features; a check
    pose 8, a cell six poses, up to four physics calls each at the worst), after the price of
    their map window: with 100 cells only the first cell is checked (its window, about 16
    cells, leaves 10.5 poses); with 330 (38-39 poses) a next cell is taken while the poses spent
    so far (six a cell, each holding at the first call) plus a worst case of 24 fit, three in
    all; with 1,700 all five that latent.check_cells_per_frame allows. The map window is
    prepared only over the cells the budget could pay for if every pose held at one call (100:
    two seals)."""
    from types import SimpleNamespace

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["latent"] = {"check_cells_per_frame": 5}
    data["tracker"] = {"look_around": False}
    data["session"] = {"whole_wall": False, "feature_cells_per_frame": budget}
    session = _flat_wall_session(config_from_dict(data), _Constant(0.5))
    cleared, windows = [], []
    for frame in (1, 2, 3):
        before = session.latent.check_window_cells
        session.on_frame(SimpleNamespace(time_s=float(frame)))
        windows.append(session.latent.check_window_cells - before)
        p = session.publisher.snapshot().layers["p_dropoff"]
        cleared.append(int(np.sum(p == 0.0)))
    assert cleared == [0, per_frame, 2 * per_frame]  # every flagged cell here holds
    if budget == 100:  # two cells 2 cm apart: their seals' window, about 0.86 m x 0.84 m
        assert all(160 * 160 < w < 180 * 180 for w in windows[1:]), windows


@pytest.mark.parametrize("check_alarms", [True, False])
def test_the_physics_clears_the_map_models_alarms_nearest_ahead_within_the_frames_budget(
    repo_root, check_alarms
):
    """A map model that flags every cell (P 0.5) on a flat wall the physics says holds: from the
    second frame on (the first has no grid to check yet) each frame the check clears
    check_cells_per_frame more of the flagged cells near the robot: those under the route ahead
    (what the advice's go or stop reads) first, the nearest first, and leaves every other cell's
    P as the map model said; off, nothing changes. What the checks cost is taken from the
    frame's budget for the features."""
    from types import SimpleNamespace

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["latent"] = {"check_alarms": check_alarms, "check_cells_per_frame": 5}
    data["tracker"] = {"look_around": False}  # its vetting of the turn costs physics poses too
    data["session"] = {"whole_wall": False}  # the stand-in map never changes: the corridor's
    config = config_from_dict(data)  # features every frame
    session = _flat_wall_session(config, _Constant(0.5))
    budgets, windows = [], []
    cells_to_predict = session.cells_to_predict
    session.cells_to_predict = lambda pose, budget, corridor: (
        budgets.append(budget) or cells_to_predict(pose, budget, corridor)
    )
    for frame in (1, 2, 3):
        before = session.latent.check_window_cells
        session.on_frame(SimpleNamespace(time_s=float(frame)))
        windows.append(session.latent.check_window_cells - before)
        grid = session.publisher.snapshot()
        p = grid.layers["p_dropoff"][grid.layers["known"]]
        assert np.all((p == 0.0) | (p == 0.5))
        assert int(np.sum(p == 0.0)) == (5 * (frame - 1) if check_alarms else 0)
        assert int(np.sum(p == 0.5)) == len(p) - int(np.sum(p == 0.0))
    # five cells at six headings, each holding at the posterior's largest node: 30 poses, taken
    # from the budget of the frame that checked them
    from travmap.config.session import WORK_IN_FEATURE_CELLS
    from travmap.session.check import CHECK_YAW_OFFSETS_RAD

    assert len(CHECK_YAW_OFFSETS_RAD) == 6
    price = [
        30 * WORK_IN_FEATURE_CELLS["check_pose"] + w * WORK_IN_FEATURE_CELLS["check_window_cell"]
        if check_alarms
        else 0
        for w in windows
    ]
    full = config.session.feature_cells_per_frame
    if check_alarms:  # a window over the five seals, about 0.9 m x 0.9 m at 5 mm
        assert all(170 * 170 < w < 200 * 200 for w in windows[1:]), windows
        assert windows[0] == 0  # the first frame: nothing published to check yet
    assert budgets == [full, int(full - price[1]), int(full - price[2])]
    if check_alarms:
        cleared = np.argwhere(grid.layers["p_dropoff"] == 0.0)
        centres = np.asarray(grid.origin_m) + (cleared[:, ::-1] + 0.5) * grid.resolution_m
        # under the route (x = 0), the ten nearest ahead of the robot (at y = 0.6 m)
        assert np.all(np.abs(centres[:, 0]) < grid.resolution_m)
        assert np.all(centres[:, 1] >= 0.6)
        assert np.all(centres[:, 1] < 0.6 + 10 * grid.resolution_m)
        assert session.alarm_check.as_dict() == {"cells_checked": 10, "alarms_cleared": 10}
        # the checks at the headings a path drives: the route's (+y) clears them, a cell never
        # checked says nothing; the advice asks them at the default margin (30 deg)
        assert session.advice.heading_p_dropoff == session.heading_p_dropoff
        up = np.full(len(centres), math.pi / 2)
        np.testing.assert_array_equal(session.heading_p_dropoff(centres, up, up), 0.0)
        unchecked = centres[:1] + np.array([[0.3, 0.0]])
        assert np.isnan(session.heading_p_dropoff(unchecked, up[:1], up[:1])[0])


_CORRIDOR_SESSION = []


@settings(max_examples=40, deadline=None)
@given(
    x0=st.floats(-0.3, 0.3),
    y0=st.floats(-0.2, 0.4),
    heading=st.floats(0.0, 2 * math.pi),
    along=st.floats(0.0, 0.3),
)
def test_the_corridor_has_no_seam(x0, y0, heading, along):
    """Every grid cell whose centre lies inside the corridor ahead (a cell in from its edges) is
    one of its cells, at any heading: a sampling of one cell's spacing skipped a whole column
    wherever its flooring rounded two samples into one cell (grid column 68 of the default map,
    x = 0.36-0.38 m)."""
    from travmap.config import Config
    from travmap.session import Session

    if not _CORRIDOR_SESSION:
        _CORRIDOR_SESSION.append(Session(Config(session={"predict_ahead_m": 0.6})))
    session = _CORRIDOR_SESSION[0]
    direction = np.array([math.cos(heading), math.sin(heading)])
    start = np.array([x0, y0 + 1.0])
    session.route = np.array([start, start + 2.0 * direction])
    pose = np.array([*(start + along * direction), heading])
    cells = {tuple(c) for c in session.corridor_cells(pose)}
    res, half = session.grid_resolution_m, session.config.session.corridor_width_m / 2
    rows, cols = np.indices(session.grid_shape).reshape(2, -1)
    centres = np.asarray(session.grid_origin_m) + (np.stack([cols, rows], axis=1) + 0.5) * res
    offset = centres - start
    s = offset @ direction - along
    lateral = offset @ np.array([-direction[1], direction[0]])
    inside = (s >= res) & (s <= 0.6 - res) & (np.abs(lateral) <= half - res)
    inside_cells = zip(rows[inside], cols[inside], strict=True)
    missing = [(int(r), int(c)) for r, c in inside_cells if (r, c) not in cells]
    assert not missing, missing[:5]


@settings(max_examples=60, deadline=None)
@given(
    cells=st.lists(st.tuples(st.integers(-20, 60), st.integers(-20, 60)), min_size=0, max_size=80)
)
def test_unique_cells_are_numpys_unique_rows_in_row_major_order(cells):
    from travmap.session.pipeline import unique_cells

    cells = np.array(cells, dtype=np.int64).reshape(-1, 2)
    got = unique_cells(cells)
    expected = np.unique(cells, axis=0) if len(cells) else np.zeros((0, 2), dtype=np.int64)
    assert got.dtype == np.int64
    np.testing.assert_array_equal(got, expected)


def test_the_last_prediction_leaves_cells_over_unmapped_wall_unknown(repo_root):
    """At the end of a session every cell still waiting is predicted, in chunks of the backlog's
    order. A chunk whose rings reach only unmapped wall (the map changed in a window wider than
    what the camera saw) gives unknown cells, not an error; the cells over the mapped part of the
    map are predicted."""
    from travmap.adhesion.models import AdhesionPrediction

    class KnownRowsOnly(_Constant):  # as the real predictor: a row with NaN features is unknown
        def predict_full(self, X, chunk_rows=4000):
            answer = super().predict_full(X, chunk_rows)
            unknown = ~np.isfinite(X).all(axis=1)
            return AdhesionPrediction(*(np.where(unknown, np.nan, v) for v in (
                answer.s_a, answer.lo, answer.hi, answer.p_dropoff)), answer.classes,
                answer.novel)  # fmt: skip

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    session = _flat_wall_session(config_from_dict(data), KnownRowsOnly(0.01))
    m = session.mapper.map
    m.elevation[m.shape[0] // 4 :] = np.nan  # only the bottom quarter of the wall is mapped
    m.variance[m.shape[0] // 4 :] = np.inf
    windows = iter([(0, m.shape[0], 0, m.shape[1])])
    session.mapper.take_changed_window = lambda: next(windows, None)
    session.mapper.finish_refusion = lambda: None
    grid = session.finish_prediction(1.0)
    known = np.asarray(grid.layers["known"])
    rows_known = np.flatnonzero(known.any(axis=1))
    assert len(rows_known) and rows_known.max() < known.shape[0] // 4 + 1
    assert known[known.shape[0] // 8].any()  # the middle of the mapped band


@pytest.mark.parametrize("resolution_m, mask_cells", [(0.005, 3844), (0.002, 23876)])
def test_the_frames_feature_budget_pays_for_each_ring_by_its_mask_cells(
    repo_root, resolution_m, mask_cells
):
    """A cell of the budget is one ring of the default seal on a 5 mm map: on a 2 mm map a
    ring has 6.2 times its mask cells and costs that many cells of the budget, so a frame
    features 6.2 times fewer centres and its features take about the same time."""
    import warnings

    from travmap.config.session import FEATURE_CELL_MASK_CELLS
    from travmap.surface.masks import kernel_from_config

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["map"]["resolution_m"] = resolution_m
    config = config_from_dict(data)
    default = config_from_dict({})
    ring_5mm = kernel_from_config(default.features, default.robot, 0.005)
    assert FEATURE_CELL_MASK_CELLS == np.count_nonzero(ring_5mm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the 2 mm map is out of the shipped model's domain
        session = _flat_wall_session(config, _Constant(0.0))
    assert np.count_nonzero(session.kernel) == mask_cells
    assert session.feature_cell_work == pytest.approx(mask_cells / 3844)
    session.backlog.mark((0, config.map.shape[0], 0, config.map.shape[1]))  # every ring changed
    featured, _ = session.cells_to_predict(np.array([0.0, 0.6, math.pi / 2]), 1700)
    assert len(featured) == {3844: 1700, 23876: 273}[mask_cells]


def test_a_route_that_leaves_the_map_is_named_with_the_maps_keys():
    """A map that does not cover the route leaves the wall there unknown for the whole session:
    the session says how much of the route, and which keys place the map; a route on the map
    says nothing."""
    import warnings

    from travmap.session import Session

    data = {"mission": {"kind": "waypoints", "waypoints_m": [[0.0, 0.4], [0.0, 1.4]]}}
    with pytest.warns(UserWarning, match=r"mission: 0\.40 of the route's 1\.00 m lies outside the "
                      r"map \(map\.origin_m \[-1\.0, 0\.0\], map\.size_m \[2\.0, 1\.0\]"):  # fmt: skip
        Session(config_from_dict({**data, "map": {"origin_m": [-1.0, 0.0], "size_m": [2.0, 1.0]}}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Session(config_from_dict({**data, "map": {"origin_m": [-1.0, 0.0], "size_m": [2.0, 2.0]}}))


def test_the_alarm_check_takes_the_detours_a_plan_would_try_after_the_route_ahead(repo_root):
    """With a drop-off patch within the lookahead (the robot at y = 0.6 m going up x = 0; the
    patch at (0.05, 1.0) m), the session hands the check one group of cells per detour the
    advice would try, nearest offset first, between the route ahead and the corridor; a detour
    on which a check already found a cell unsafe is left out (it cannot pass), and a patch
    beyond the lookahead, or no alarm check, gives none."""
    from types import SimpleNamespace

    from travmap.frames import cells_of
    from travmap.traversability import TraversabilityGrid

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["session"] = {"whole_wall": False}
    session = _flat_wall_session(config_from_dict(data), _Constant(0.0))
    res, origin = session.grid_resolution_m, np.asarray(session.grid_origin_m)
    ny, nx = session.grid_shape
    yy, xx = np.mgrid[0:ny, 0:nx]
    x, y = origin[0] + (xx + 0.5) * res, origin[1] + (yy + 0.5) * res

    def publish(centre_y_m: float):
        p = np.where(np.hypot(x - 0.05, y - centre_y_m) < 0.1, 1.0, 0.0)
        s_a = np.where(p > 0.5, 1.0, 0.3)
        grid = TraversabilityGrid.from_layers(res, tuple(origin), s_a, s_a - 0.1, s_a + 0.1, p)
        session.publisher.publish(grid)
        return grid

    pose = session.estimated_pose()
    grid = publish(1.0)
    lines, distance = session.advice.detour_lines(session.route, pose, grid)
    assert 0 < distance <= session.config.tracker.lookahead_m and len(lines) >= 4
    groups = session.detour_cells(pose)

    def cells(line):
        return session._inside(cells_of(line.points_m, session.grid_origin_m, res))

    assert len(groups) == len(lines)
    for group, line in zip(groups, lines, strict=True):
        np.testing.assert_array_equal(group, cells(line))
    r, c = cells(lines[0])[len(cells(lines[0])) // 2]
    session.alarm_check.p_dropoff[r, c] = 0.4  # checked: unsafe
    left = session.detour_cells(pose)
    assert len(left) == len(lines) - 1
    np.testing.assert_array_equal(left[0], cells(lines[1]))
    publish(1.6)  # 1 m ahead: the go or stop does not read it yet
    assert session.detour_cells(pose) == ()
    publish(1.0)
    asked = []  # the frame step hands the check its groups in that order
    session.check_alarms = lambda pose, first=(): asked.append(first)
    session.on_frame(SimpleNamespace(time_s=1.0))
    route_ahead, *detours, corridor = asked[0]
    np.testing.assert_array_equal(route_ahead, session.route_ahead_cells(pose))
    np.testing.assert_array_equal(corridor, session.corridor_cells(pose))
    assert [len(d) for d in detours] == [len(g) for g in left]
    session.alarm_check = None
    assert session.detour_cells(pose) == ()


@pytest.mark.parametrize("detour_p_dropoff_max", [0.05, 0.02])
def test_the_check_asks_about_the_cells_a_detour_with_a_margin_could_not_pass(
    repo_root, detour_p_dropoff_max
):
    """A map model answering P 0.03 everywhere: below the stop threshold (0.05), so no alarm,
    but above a detour margin of 0.02, so no detour could pass those cells unchecked. With that
    margin the check asks the physics about them (and the flat wall holds: they clear); without
    one it leaves them alone."""
    from types import SimpleNamespace

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["latent"] = {"check_cells_per_frame": 5}
    data["tracker"] = {"look_around": False, "detour_p_dropoff_max": detour_p_dropoff_max}
    data["session"] = {"whole_wall": False}
    session = _flat_wall_session(config_from_dict(data), _Constant(0.03))
    for frame in (1, 2, 3):
        session.on_frame(SimpleNamespace(time_s=float(frame)))
    grid = session.publisher.snapshot()
    p = grid.layers["p_dropoff"][grid.layers["known"]]
    checked = 10 if detour_p_dropoff_max < 0.03 else 0
    assert session.alarm_check.as_dict() == {"cells_checked": checked, "alarms_cleared": checked}
    assert int(np.sum(p == 0.0)) == checked and int(np.sum(p == 0.03)) == len(p) - checked


@pytest.mark.parametrize("check_stall", [True, False])
def test_a_turn_on_the_spot_is_vetted_by_the_drop_off_alone_whatever_the_checks_count(
    repo_root, check_stall
):
    """A 13 mm ledge across the flat wall 5 cm ahead of the robot (at (0, 0.6), facing up it):
    driving on up, a wheel meets an edge it cannot climb (a stall) while the seal holds. With
    ``latent.check_stall`` the alarm check counts that as unsafe at the driven heading; the
    vetting of a turn on the spot never does (the turn drives no wheel forward at a heading)."""
    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["latent"] = {"check_stall": check_stall}
    session = _flat_wall_session(config_from_dict(data), _Constant(0.5))
    flat = session.mapper.map
    rows = flat.cell_centers(np.column_stack([np.arange(flat.shape[0]), np.zeros(flat.shape[0])]))
    flat.elevation[rows[:, 1] >= 0.65, :] = 0.013
    up = np.array([[0.0, 0.6, math.pi / 2]])
    p_drive = session.latent.check(flat, up, 5)[0]
    assert p_drive == (1.0 if check_stall else 0.0)
    p_turn = session.turn_p_dropoff(np.array([0.0, 0.6]), np.array([math.pi / 2, 0.0]))
    np.testing.assert_array_equal(p_turn, 0.0)


def test_the_session_finds_a_defect_on_the_seals_ring_on_its_own_map(repo_root):
    """On the session's flat map with a 30 mm dome of 0.08 m radius put on the outer seal's ring
    to the right of (0, 0.6) (at (0.38, 0.6), map frame), the session's seal_defect_place (what
    the advice places a felt hazard by) finds it there; on the flat map alone, nothing."""
    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    session = _flat_wall_session(config_from_dict(data), _Constant(0.0))
    here = np.array([0.0, 0.6])
    assert session.seal_defect_place(here) is None
    m = session.mapper.map
    rows, cols = np.indices(m.shape)
    centres = m.cell_centers(np.column_stack([rows.ravel(), cols.ravel()])).reshape(*m.shape, 2)
    r = np.hypot(*(centres - [0.38, 0.6]).transpose(2, 0, 1))
    m.elevation[:] = np.where(r <= 0.08, 0.03 * np.cos(np.pi / 2 * r / 0.08) ** 2, 0.0)
    place = session.seal_defect_place(here)
    assert place is not None and np.hypot(*(place - [0.38, 0.6])) <= m.resolution_m
    assert session.advice.seal_defect_place == session.seal_defect_place


@pytest.mark.parametrize(
    ("inclination_deg", "on_floors"), [(0.0, False), (0.0, True), (90.0, False)]
)
def test_a_floor_session_is_built_to_avoid_the_physics_drop_off_alone(inclination_deg, on_floors):
    """Where gravity alone holds the robot (a floor), the session's parts are built with no S_A
    drop-off: the grid's class limit, the tracker's drop-off class, the checks' physics, and no
    retreat on what the seal measures; a wall, or the config's key, keeps the score's 0.99."""
    from travmap.session import Session

    config = config_from_dict({
        "georeference": {"wall_inclination_deg": inclination_deg},
        "adhesion": {"score_dropoff_where_gravity_holds": on_floors},
    })  # fmt: skip
    session = Session(config)
    score_counts = inclination_deg != 0.0 or on_floors
    above = 0.99 if score_counts else math.inf
    assert session.dropoff_above == session.tracker.dropoff_above == above
    assert session.latent.check_physics.dropoff_above == above
    assert session.latent.physics.dropoff_above == 0.99  # the label's, as in the datasets
    assert session.advice.retreat_s_a == (config.tracker.retreat_s_a if score_counts else 1.0)


@pytest.mark.parametrize(
    ("inclination_deg", "on_floors", "p_grid"),
    [(0.0, False, 0.0), (0.0, True, 0.8), (90.0, False, 0.8)],
)
def test_where_gravity_holds_the_model_p_dropoff_is_no_drop_off_on_the_grid(
    repo_root, inclination_deg, on_floors, p_grid
):
    """The model's P(drop-off) is P(S_A > 0.99) as its datasets label it; where gravity alone holds
    the robot that is no fall, so a floor session's grid carries P 0 on every known cell and its
    cells stay traversable; a wall, or the config's key, keeps the model's P (the cells are then
    not traversable at P 0.8). Mission 23 of seeds 20-39 (a C3 floor) evaded on it."""
    from types import SimpleNamespace

    data = yaml.safe_load((repo_root / "configs" / "default.yaml").read_text())
    data["session"] = {"whole_wall": False}
    data["georeference"] = {"wall_inclination_deg": inclination_deg}
    data["adhesion"] = {"score_dropoff_where_gravity_holds": on_floors}
    session = _flat_wall_session(config_from_dict(data), _Constant(0.8))
    session.on_frame(SimpleNamespace(time_s=1.0))
    grid = session.publisher.snapshot()
    known = np.asarray(grid.layers["known"])
    assert known.sum() > 0
    np.testing.assert_allclose(grid.layers["p_dropoff"][known], p_grid)
    assert bool(grid.traversable[known].all()) == (p_grid == 0.0)
    ahead = session.advice.ahead(session.route, np.array([0.0, 0.6, math.pi / 2]), grid)
    assert ahead.p_dropoff == pytest.approx(p_grid)
