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


def drive_simulator(
    session: Session, log_path: Path | None, on_tick=None, wall=None, on_writer=None
):
    """Drive the live simulator through the session; the controller obeys its advice when
    ``session.advisories`` is on. Returns the :class:`travmap.sim.mission.MissionSummary`."""
    from travmap.sim.mission import MissionHooks, run_mission

    def attach(writer) -> None:
        session.attach_writer(writer)
        if on_writer is not None:
            on_writer(writer)

    hooks = MissionHooks(
        advise=session.advise if session.config.session.advisories else None,
        on_frame=session.on_frame,
        on_tick=on_tick,
        on_message=session.on_message,
        on_writer=attach,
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
    ``wall``: the true wall (default: the one ``sim.wall`` describes). With ``session.ros2_bag``
    a ROS 2 bag (``mission.ros2.mcap``) is written live beside the travmap log."""
    from travmap.sim.surfaces import wall_from_config

    make_output_dir(out_dir)
    session = Session(config, predictor)
    if on_session is not None:
        on_session(session)
    wall = wall if wall is not None else wall_from_config(config.sim.wall)
    t0 = time.perf_counter()
    live_bag = (
        _LiveRos2Bag(out_dir / "mission.ros2.mcap", config) if config.session.ros2_bag else None
    )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            summary = drive_simulator(
                session,
                out_dir / "mission.mcap",
                on_tick=on_tick,
                wall=wall,
                on_writer=None if live_bag is None else live_bag.attach,
            )
        result = {
            "source": "sim",
            **summary.as_dict(),
            "session_wall_time_s": time.perf_counter() - t0,
        }
        report = write_outputs(session, out_dir, result, truth_wall=wall)
        if live_bag is not None:
            live_bag.finish(session, summary.sim_time_s)
    finally:
        if live_bag is not None:
            live_bag.close()
    return report


class _LiveRos2Bag:
    """A ROS 2 bag written as the travmap log is: every message the log writer writes is also
    translated (session.ros2_export.Ros2Translator)."""

    def __init__(self, path: Path, config: Config):
        from travmap.io.ros2 import Ros2BagWriter

        self.bag, self.config = Ros2BagWriter(path), config
        self.translator = None

    def attach(self, writer) -> None:
        from travmap.session.ros2_export import Ros2Translator

        self.translator = Ros2Translator(self.config, self.bag, writer.epoch_ns)
        writer.tee = self.translator.on_message

    def finish(self, session, time_s: float) -> None:
        if self.translator is not None:
            self.translator.finish(
                int(round(time_s * 1e9)),
                session.publisher.snapshot(),
                session.mapper.map,
                session.path,
            )

    def close(self) -> None:
        self.bag.close()


def replay_session(
    config: Config,
    log_path: Path,
    out_dir: Path,
    on_frame_done=None,
    predictor=None,
    source: str = "travmap",
) -> dict:
    """``travmap replay``: a recorded log through a session; writes out_dir and returns the report.

    ``source``: "travmap" (a travmap log) or "ros2" (a ROS 2 bag, :mod:`travmap.sources_ros2`;
    it has no ground truth, so the report leaves the accuracy figures out and says so)."""
    from travmap.io.mcap_log import LogReader
    from travmap.sim.surfaces import wall_from_config

    if source == "ros2":
        return _replay_ros2(config, log_path, out_dir, on_frame_done, predictor)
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


def _replay_ros2(config: Config, bag_path: Path, out_dir: Path, on_frame_done, predictor) -> dict:
    from travmap.sources_ros2 import check_bag, replay_ros2

    check_bag(Path(bag_path), config.ros2)  # before the output folder: a bad bag writes nothing
    make_output_dir(out_dir)
    session = Session(config, predictor)

    def frame(f):
        session.on_frame(f)
        if on_frame_done is not None:
            on_frame_done(f.time_s)

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        replayed = replay_ros2(bag_path, config, session.on_message, frame)
    result = {
        "source": "ros2",
        "log_path": str(bag_path),
        "frames_replayed": replayed.frames,
        "ros2_left_out": replayed.left_out,
        "ground_truth": "none: a ROS 2 recording has no true wall, so no accuracy figures",
        "session_wall_time_s": time.perf_counter() - t0,
    }
    return write_outputs(session, out_dir, result, truth_wall=None)
