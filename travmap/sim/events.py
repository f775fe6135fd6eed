"""Events of a simulated mission that the log carries (the shape of io.topics.DROP_OFF)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class DropOffEvent:
    """A drop-off: when, where, what the dynamics showed, and why.

    causes: the adhesion model's failure causes (slip, detach, liftoff+climb), the margins that
    were negative, or, when every adhesion margin was positive, "locomotion" (the robot moved
    without the adhesion failing: wheel traction or steering); margins_n: the adhesion margins
    then (N; pump in Pa), fz_n: the downforce (N), command: the body-velocity command
    (v_x m/s, v_y m/s, omega rad/s).
    """

    time_s: float
    pose: tuple[float, float, float]
    symptom: str  # "slid", "detached", "tipped", "adhesion lost" (the model's condition persisted)
    causes: list[str] = field(default_factory=list)
    s_a: float = float("nan")
    margins_n: dict[str, float] = field(default_factory=dict)
    fz_n: float = float("nan")
    command: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def as_dict(self) -> dict:
        return {
            "time_s": self.time_s,
            "pose": list(self.pose),
            "symptom": self.symptom,
            "causes": self.causes,
            "s_a": self.s_a,
            "margins_n": self.margins_n,
            "fz_n": self.fz_n,
            "command": list(self.command),
        }
