"""Sessions: the pipeline of one config (``pipeline``), the advisory policy (``advice``), its parts
built from config (``build``), what it records and logs (``record``), its outputs (``report``) and
the ``travmap run`` / ``travmap replay`` commands (``commands``)."""

from travmap.session.advice import LOOK_FRAMES, LOOK_TOLERANCE_RAD, AdvicePolicy, LookAround
from travmap.session.build import SessionParts, build_parts, load_predictor, resolve_model_path
from travmap.session.commands import drive_simulator, replay_into, replay_session, run_session
from travmap.session.pipeline import Session
from travmap.session.report import write_outputs

__all__ = [
    "LOOK_FRAMES",
    "LOOK_TOLERANCE_RAD",
    "AdvicePolicy",
    "LookAround",
    "Session",
    "SessionParts",
    "build_parts",
    "drive_simulator",
    "load_predictor",
    "replay_into",
    "replay_session",
    "resolve_model_path",
    "run_session",
    "write_outputs",
]
