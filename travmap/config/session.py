"""The session: the mission it drives, where its outputs go, and the HTTP API that serves its grid."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field

from travmap.config.base import PositiveFloat, _Section


class MissionConfig(_Section):
    """The scripted mission: a path (waypoints, or a lawnmower over a region) and its speed."""

    kind: Literal["waypoints", "lawnmower"] = Field(
        "waypoints", description="How the path is given."
    )
    waypoints_m: tuple[tuple[float, float], ...] = Field(
        ((0.0, 0.4), (0.0, 2.4)),
        description="Waypoints (x, y) in the map frame (m), for kind 'waypoints'.",
    )
    region_m: tuple[float, float, float, float] = Field(
        (-0.5, 0.5, 0.5, 2.0),
        description="Lawnmower region (x_min, y_min, x_max, y_max) of the robot centre (m).",
    )
    lane_spacing_m: PositiveFloat = Field(0.4, description="Lawnmower lane spacing (m).")
    speed_m_s: PositiveFloat = Field(0.05, description="Nominal driving speed (m/s).")
    slow_speed_m_s: PositiveFloat = Field(
        0.02, description="Speed under a slow-down advisory (m/s)."
    )
    goal_tolerance_m: PositiveFloat = Field(
        0.02, description="A waypoint counts as reached within this (m)."
    )
    duration_limit_s: PositiveFloat = Field(1200.0, description="Mission time limit (simulated s).")
    hold_limit_s: PositiveFloat = Field(
        30.0,
        description="A robot held still by a stop advisory this long without a break ends its "
        "mission there, blocked (it waits for the operator) (simulated s).",
    )
    release_check_s: float = Field(
        1.0,
        ge=0.0,
        description="Simulation: the robot starts on the safety rope, held as on a sound wall, and "
        "is let go after this long once the advice is not a stop (an operator checks the "
        "vacuum before letting go: a start that does not hold stays on the rope, and after "
        "hold_limit_s the mission ends there, blocked). Without advice it is let go after this "
        "long regardless; 0: released at once (simulated s).",
    )
    start_offset_m: tuple[float, float] = Field(
        (0.0, 0.0),
        description="Simulation: the robot is placed this far (x, y) from the route's first "
        "waypoint (a placement error the controller corrects) (m).",
    )
    start_yaw_offset_deg: float = Field(
        0.0,
        description="Simulation: ... and turned this far from the route's first heading (deg).",
    )


# The unit of the frame's work budget: a cell of ring features, i.e. one ring of the default seal
# on a 5 mm map (its mask has FEATURE_CELL_MASK_CELLS map cells). A ring costs in proportion to its
# mask cells, so a centre's features on a finer map or under a larger seal cost more cells of
# the budget (a 2 mm map's ring: 6.2).
FEATURE_CELL_MASK_CELLS = 3844
# The frame's other heavy work, in cells of ring features of about the same time at their most,
# a ring at full coverage (measured on one core with tools/bench_session.py and a plain
# feature_grid, the default seal: a cell 0.11 ms at 5 and at 2 mm; a ring with unknown cells
# costs less, in a session 0.03-0.05 ms a cell; a stored frame re-fused 17-35 ms, a keyframe's
# ICP 70-105 ms, a pose of the seal physics at the adhesion section's sampling, one pose a call
# as a latent update asks, 10 ms with its window, at the checks' sampling, many poses a call as
# the alarm checks and the prediction ahead ask, 0.4 ms where the seal holds to 0.85 ms over a
# hazard, and the map window a check prepares, 65 ns a cell): each takes its share of
# feature_cells_per_frame first, the alarm checks theirs before the features.
WORK_IN_FEATURE_CELLS = {
    "refused_frame": 300,
    "registration": 950,
    "physics_pose": 48,  # a latent update's pose (the adhesion section's seal sampling)
    "check_pose": 8,  # an alarm check's or the prediction ahead's (latent.check_seal_*)
    "check_window_cell": 0.0006,  # a map cell of the window a check prepares (its envelope)
}


class SessionConfig(_Section):
    """A mapping session: where its data come from and where its outputs go."""

    ros2_bag: bool = Field(
        False,
        description="Also write the run as a ROS 2 bag, live (runs/NAME/mission.ros2.mcap; "
        "topics of the ros2 section; see `travmap export ros2`).",
    )
    output_dir: Path = Field(Path("runs"), description="Directory the run folder is created in.")
    run_name: str = Field(
        "default",
        min_length=1,
        pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$",
        description="Name of the run folder inside output_dir (letters, digits, '_', '-', '.'; "
        "no path separators).",
    )
    corridor_width_m: PositiveFloat = Field(
        1.0,
        description="Width of the corridor along the route that gets predictions (m); wide enough "
        "to find a detour beside a defect.",
    )
    predict_ahead_m: PositiveFloat = Field(
        1.0, description="Length of that corridor ahead of the robot's progress on the path (m)."
    )
    whole_wall: bool = Field(
        True,
        description="Predict every mapped cell, not only the corridor: a cell's ring features "
        "are computed again when the map under its ring changed (they depend on nothing else), "
        "within feature_cells_per_frame: the corridor's first, the never featured first, then "
        "the longest waiting, then the nearest; the cells still waiting at the end of the "
        "session are predicted then. The corridor's cells are predicted every frame from their "
        "latest features. false: the corridor only, all of its cells every frame.",
    )
    feature_cells_per_frame: int = Field(
        1700,
        ge=0,
        description="With whole_wall: the frame's budget for the ring features, in cells of ring "
        f"features (one ring of the default seal on a 5 mm map, {FEATURE_CELL_MASK_CELLS:,} mask "
        "cells, about 0.11 ms on one core at full coverage; a ring with k times as many mask cells, on a finer map "
        "or under a larger seal, counts k cells). The work since the last "
        "frame takes its share first (a re-fused frame "
        f"{WORK_IN_FEATURE_CELLS['refused_frame']} cells, a keyframe's ICP "
        f"{WORK_IN_FEATURE_CELLS['registration']}, one pose of the latent's seal physics "
        f"{WORK_IN_FEATURE_CELLS['physics_pose']}, one of the alarm checks' and the prediction "
        f"ahead's {WORK_IN_FEATURE_CELLS['check_pose']}, a map cell of a check's window "
        f"{WORK_IN_FEATURE_CELLS['check_window_cell']:g}); the frame's alarm checks take theirs "
        "next, as many of latent.check_cells_per_frame as what is left pays for (at least one), "
        "and the features the rest. 0: no features while driving (every "
        "cell stays unknown until the end of the session).",
    )
    snapshot_every_s: PositiveFloat = Field(
        5.0, description="Map and grid snapshots go to the log this often (s)."
    )
    advisories: bool = Field(
        True,
        description="The simulated mission obeys the tracker's advisories (false: drive blind).",
    )


class ServerConfig(_Section):
    """The HTTP API for planners."""

    host: str = Field("127.0.0.1", description="Address to bind.")
    port: int = Field(8765, ge=1, le=65535, description="TCP port.")
    token_env: str = Field(
        "TRAVMAP_TOKEN", description="Environment variable holding an optional bearer token."
    )
    max_request_bytes: int = Field(
        4_000_000, ge=1024, description="Largest accepted request body (bytes)."
    )
    max_points_per_request: int = Field(
        200_000, ge=1, description="Largest point batch per request."
    )
