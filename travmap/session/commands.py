"""``travmap run`` and ``travmap replay``: a session fed by the live simulator or by a recorded log,
then its outputs written."""

from __future__ import annotations

import time
import warnings
from pathlib import Path

from travmap.config import Config
from travmap.errors import TravmapError
from travmap.io.files import make_output_dir
from travmap.session.pipeline import Session
from travmap.session.report import write_outputs


def drive_simulator(session: Session, log_path: Path | None, on_tick=None, wall=None):
    """Drive the live simulator through the session; the controller obeys its advice when
    ``session.advisories`` is on. Returns the :class:`travmap.sim.mission.MissionSummary`."""
    from travmap.sim.mission import MissionHooks, run_mission

    hooks = MissionHooks(
        advise=session.advise if session.config.session.advisories else None,
        on_frame=session.on_frame,
        on_tick=on_tick,
        on_message=session.on_message,
        on_writer=session.attach_writer,
    )
    return run_mission(session.config, log_path, wall=wall, hooks=hooks)


def replay_into(session: Session, reader, on_frame_done=None) -> int:
    """Feed a recorded log through the session's entry points; returns the number of frames."""
    from travmap.sources import replay_log

    def frame(f):
        session.on_frame(f)
        if on_frame_done is not None:
            on_frame_done(f.time_s)

    return replay_log(reader, session.on_message, frame)


def run_session(
    config: Config, out_dir: Path, on_tick=None, predictor=None, on_session=None, wall=None
) -> dict:
    """``travmap run``: the live simulator through a session; writes out_dir and returns the report.
    ``wall``: the true wall (default: the one ``sim.wall`` describes)."""
    from travmap.sim.surfaces import wall_from_config

    make_output_dir(out_dir)
    session = Session(config, predictor)
    if on_session is not None:
        on_session(session)
    wall = wall if wall is not None else wall_from_config(config.sim.wall)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = drive_simulator(session, out_dir / "mission.mcap", on_tick=on_tick, wall=wall)
    result = {"source": "sim", **summary.as_dict(), "session_wall_time_s": time.perf_counter() - t0}
    return write_outputs(session, out_dir, result, truth_wall=wall)


def replay_session(
    config: Config, log_path: Path, out_dir: Path, on_frame_done=None, predictor=None
) -> dict:
    """``travmap replay``: a recorded log through a session; writes out_dir and returns the report."""
    from travmap.io.mcap_log import LogReader
    from travmap.sim.surfaces import wall_from_config

    reader = LogReader(log_path)
    make_output_dir(out_dir)
    session = Session(config, predictor)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frames = replay_into(session, reader, on_frame_done)
    truth = None
    try:
        truth = wall_from_config(config.sim.wall)
    except (TravmapError, OSError, ValueError):
        truth = None
    result = {
        "source": "log",
        "log_path": str(log_path),
        "log_truncated": reader.truncated,
        "frames_replayed": frames,
        "session_wall_time_s": time.perf_counter() - t0,
    }
    return write_outputs(session, out_dir, result, truth_wall=truth)
