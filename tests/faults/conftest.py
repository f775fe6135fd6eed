"""One short recorded mission the fault cases replay with faults injected (the same session path as
`travmap replay`), and helpers to inject them."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from travmap.config import Config, config_from_dict
from travmap.io.mcap_log import LogReader
from travmap.session import Session, load_predictor, run_session
from travmap.sim.fields import downsample_mean
from travmap.sim.surfaces import wall_from_config
from travmap.sources import replay_log

MISSION = {
    "map": {"resolution_m": 0.005, "size_m": [1.6, 2.0], "origin_m": [-0.8, -0.5]},
    "sim": {
        "wall": {
            "family": "normed",
            "roughness_class": "C1",
            "seed": 2,
            "size_m": [1.6, 2.0],
            "origin_m": [-0.8, -0.5],
        },
    },
    "mission": {"waypoints_m": [[0.0, 0.0], [0.0, 0.8]], "speed_m_s": 0.1},
}


@dataclass
class Recorded:
    config: Config
    run_dir: Path
    report: dict
    predictor: object

    @property
    def log(self) -> Path:
        return self.run_dir / "mission.mcap"


@pytest.fixture(scope="session")
def mission_dict():
    return MISSION


def record_mission(out: Path, **sections) -> Recorded:
    """MISSION (with ``sections`` laid over it) run once with `travmap run`'s session into
    ``out`` (about 25 s)."""
    config = config_from_dict({**MISSION, **sections, "session": {"output_dir": str(out.parent)}})
    predictor, _, _ = load_predictor(config)
    report = run_session(config, out, predictor=predictor)
    return Recorded(config, out, report, predictor)


@pytest.fixture(scope="session")
def recorded(tmp_path_factory) -> Recorded:
    """The mission run once with `travmap run`'s session (about 25 s)."""
    return record_mission(tmp_path_factory.mktemp("faults") / "run")


@pytest.fixture(scope="session")
def recorder(tmp_path_factory):
    """recorder(**sections) -> Recorded: MISSION with other sections, recorded once per call."""
    return lambda **sections: record_mission(tmp_path_factory.mktemp("faults") / "run", **sections)


@pytest.fixture(scope="session")
def replay_of():
    """replay_of(recorded, frames=..., messages=..., config=...) -> Session (see :func:`replay`)."""
    return replay


@pytest.fixture(scope="session")
def clean_replay(recorded) -> Session:
    """The recorded log replayed unchanged: the reference of the fault cases."""
    return replay(recorded)


@pytest.fixture(scope="session")
def truth_heights(recorded) -> np.ndarray:
    wall = wall_from_config(recorded.config.sim.wall)
    factor = int(round(recorded.config.map.resolution_m / wall.resolution_m))
    return downsample_mean(wall.heights_m, factor)


@pytest.fixture(scope="session")
def replay_with(recorded):
    """replay_with(frames=..., messages=..., config=...) -> Session: the recorded log with faults."""
    return lambda **faults: replay(recorded, **faults)


@pytest.fixture(scope="session")
def never_safe_when_unknown():
    return assert_unknown_is_never_safe


def replay(recorded: Recorded, frames=None, messages=None, config: Config | None = None) -> Session:
    """Replay the recorded log through a Session; ``frames(frame) -> [frames]`` and
    ``messages(topic, time_s, data) -> [(topic, time_s, data)]`` rewrite the stream (the faults)."""
    session = Session(config or recorded.config, recorded.predictor)

    def on_frame(frame):
        for f in frames(frame) if frames else [frame]:
            session.on_frame(f)

    def on_message(topic, time_s, data):
        for m in messages(topic, time_s, data) if messages else [(topic, time_s, data)]:
            session.on_message(*m)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        replay_log(LogReader(recorded.log), on_message, on_frame)
    return session


def assert_unknown_is_never_safe(session: Session) -> None:
    """No grid cell is classified (safe, risky or drop-off) unless the seal ring around it is mapped
    (coverage >= min_coverage on the final map); an unclassified cell has no S_A."""
    from scipy.signal import fftconvolve

    from travmap.adhesion.score import AdhesionClass

    grid = session.publisher.snapshot()
    cls = grid.layers["cls"]
    kernel = session.kernel.astype(float)
    known = session.mapper.map.known.astype(float)
    coverage = fftconvolve(known, kernel[::-1, ::-1], mode="same") / kernel.sum()
    s = session.stride
    at_cells = coverage[s // 2 :: s, s // 2 :: s][: cls.shape[0], : cls.shape[1]]
    classified = cls != AdhesionClass.UNKNOWN
    assert classified.any()
    assert np.all(at_cells[classified] >= session.config.features.min_coverage - 0.02)
    assert np.all(np.isnan(grid.layers["s_a"][~classified]))
