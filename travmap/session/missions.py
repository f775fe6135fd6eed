"""Hazard missions run through a session, blind and advised, and what they did: the mission
benchmark (``tools/bench_missions.py``) and the value tests use this.

A false alarm is a stop, detour or look-around advisory where the route it judged (the plan with
the detours taken before it, :func:`judged_route`) is truly safe within the lookahead: the
physics on the TRUE wall (:class:`travmap.sim.truth.TrueAdhesion`) finds no drop-off (a fall:
slip, detach, lift-off and climb) at any pose along it. Beside it, the looser count #20 names:
an alarm with no hazard within the lookahead (:func:`judge_alarm`): none of the mission's
hazards reaches under the seal on that route from the robot to the lookahead
(:func:`hazard_within_lookahead`), and the wall there is not itself one (that physics finds no
drop-off as the label defines it there: a fall, or S_A in the drop-off class, the downforce
below its rated minimum; a wall too rough to hold is a hazard wherever it is, not only where the
mission placed one), nor was the wall under the seal one at the robot's true pose when the alarm
was given (the log's truth, :func:`truth_under_seal`). The benchmark adds what the simulator
itself showed: an alarm is not without hazard where the blind run of the same mission dropped
off within the lookahead ahead of it (:func:`blind_drop_off_ahead`; a fall the quasi-static
physics did not foresee, e.g. a slide under the drive's own load, is still a fall). A mission's
start holds when that physics, at the start pose, finds neither a drop-off nor S_A in the
drop-off class: where it does not, the robot is in trouble before it moves (the benchmark
reports those apart). Every run starts on the safety rope (``mission.release_check_s``): an advised
robot whose advice is a stop is not let go; a blind one is, regardless.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from travmap import polyline
from travmap.config import config_from_dict
from travmap.session.build import advice_dropoff_above
from travmap.session.commands import run_session
from travmap.sim.hazards import DEFAULT_WALL_WIDTH_M, HazardMission
from travmap.sim.truth import TrueAdhesion

ALARM_KINDS = ("stop", "evade", "look", "retreat")
ROUTE_SAMPLE_M = 0.02


@dataclass
class MissionOutcome:
    """What one run of a hazard mission did (distances in m, times in s)."""

    seed: int
    advised: bool
    roughness_class: str
    inclination_deg: float
    hazard: str
    drop_off: dict | None
    drop_off_after_detour: bool
    start_holds: bool
    coverage: float
    finished: bool
    blocked: bool
    released: bool  # the rope let go at the start (the advice allowed it)
    detours: int
    alarms: int
    false_alarms: int
    sim_time_s: float
    wall_time_s: float
    alarms_without_hazard: int = 0  # alarms with no hazard within the lookahead
    wall_width_m: float = DEFAULT_WALL_WIDTH_M  # outcomes written before it: the default
    # each alarm: time_s, kind, x_m, y_m, route_m, truly_safe, without_hazard (judge_alarm) and
    # under_seal_s_a (the true S_A under the seal then, truth_under_seal; None without one)
    alarm_records: list[dict] | None = None

    def as_dict(self) -> dict:
        return asdict(self)


def label_fails(result, dropoff_above: float) -> np.ndarray:
    """(N,) where the physics' ``result`` (an AdhesionResult of N poses) is a drop-off as the
    label defines one: a fall, or S_A above ``dropoff_above`` (the downforce criterion
    saturated; the missions pass the advice's, inf where gravity alone holds the robot:
    :func:`travmap.session.build.advice_dropoff_above`)."""
    return np.asarray(result.drop_off, bool) | (np.asarray(result.s_a) > dropoff_above)


def _route_ahead(truth: TrueAdhesion, route: np.ndarray, xy_m, lookahead_m: float):
    """The physics at the poses on ``route`` from the point nearest ``xy_m`` to ``lookahead_m``
    ahead (robot heading along the route; only those whose seal is on the wall), or None."""
    s0 = polyline.progress(route, np.asarray(xy_m, dtype=float))
    points, heading = polyline.points_between(route, s0, s0 + lookahead_m, ROUTE_SAMPLE_M)
    on = truth.seal_on_wall(points)
    if not on.any():
        return None
    return truth.at(np.column_stack([points[on], heading[on]]))


def hazard_reach_m(hazard, points_m: np.ndarray) -> np.ndarray:
    """(N,) distance (m) from points (N, 2) to the hazard's footprint (0 inside): a disc of its
    size for lumps, pits, spalls, rough patches and bug-hole fields; the circle round a ledge's
    square panel; the segment of a joint (2 x size long, along its heading)."""
    p = np.atleast_2d(np.asarray(points_m, dtype=float)) - np.asarray(hazard.centre_m, dtype=float)
    if hazard.kind == "joint":
        direction = np.array([np.cos(hazard.heading_rad), np.sin(hazard.heading_rad)])
        along = np.clip(p @ direction, -hazard.size_m, hazard.size_m)
        return np.hypot(*(p - along[:, None] * direction).T)
    radius = hazard.size_m * (np.sqrt(2.0) if hazard.kind == "ledge" else 1.0)
    return np.maximum(np.hypot(p[:, 0], p[:, 1]) - radius, 0.0)


def hazard_within_lookahead(
    hazard, route: np.ndarray, xy_m, lookahead_m: float, seal_radius_m: float
) -> bool:
    """Whether the hazard reaches under the seal (``seal_radius_m``) anywhere from the robot at
    ``xy_m`` along ``route`` to ``lookahead_m`` ahead of its nearest point."""
    s0 = polyline.progress(route, np.asarray(xy_m, dtype=float))
    points, _ = polyline.points_between(route, s0, s0 + lookahead_m, ROUTE_SAMPLE_M)
    points = np.vstack([np.asarray(xy_m, dtype=float)[None, :], points])
    return bool(np.any(hazard_reach_m(hazard, points) <= seal_radius_m))


def judge_alarm(
    truth: TrueAdhesion,
    hazards,
    route: np.ndarray,
    xy_m,
    lookahead_m: float,
    seal_radius_m: float,
    dropoff_above: float,
    under_seal: dict | None = None,
) -> tuple[bool, bool]:
    """(false alarm, alarm without hazard) of an alarm at ``xy_m``: the route within
    ``lookahead_m`` is truly safe (the physics finds no fall at any pose on it, robot heading
    along the route); and, besides, it has no drop-off as the label defines it (no fall and S_A
    at most ``dropoff_above``) and none of the mission's ``hazards`` reaches under the seal there
    (:func:`hazard_within_lookahead`). ``under_seal``: the physics under the seal at the robot's
    true pose when the alarm was given (a TRUTH_ADHESION message, :func:`truth_under_seal`), or
    None; its fall or label drop-off counts too (the route's poses head along the route, and a
    robot turning onto a detour is not: mission 31 of seeds 20-39 retreated at S_A 1.0, its
    route's poses read 0.94)."""
    result = _route_ahead(truth, route, xy_m, lookahead_m)
    truly_safe = result is None or not bool(result.drop_off.any())
    label_safe = result is None or not bool(label_fails(result, dropoff_above).any())
    if under_seal is not None:  # the label's rule on the one pose the log gives
        seal = SimpleNamespace(drop_off=np.array([under_seal["drop_off"]], bool),
                               s_a=np.array([under_seal["s_a"]], float))  # fmt: skip
        truly_safe &= not bool(seal.drop_off[0])
        label_safe &= not bool(label_fails(seal, dropoff_above)[0])
    placed = any(
        hazard_within_lookahead(h, route, xy_m, lookahead_m, seal_radius_m) for h in hazards
    )
    return truly_safe, label_safe and not placed


def truth_under_seal(log_path: Path, times_s) -> list[dict | None]:
    """The physics under the robot's seal at its true pose at each of ``times_s`` (s): the
    latest TRUTH_ADHESION message of the log at ``log_path`` at or before that time (a
    simulated run's; None before the first one, and for every time where the log has none)."""
    from travmap.io import topics
    from travmap.io.mcap_log import LogReader

    stamps, messages = [], []
    for message in LogReader(log_path).messages({topics.TRUTH_ADHESION}):
        stamps.append(message.time_s)
        messages.append(message.data)
    # the latest at or before each time, within a microsecond (times pass through JSON)
    at = np.searchsorted(np.asarray(stamps, dtype=float), np.asarray(times_s, float) + 1e-6) - 1
    return [messages[i] if i >= 0 else None for i in at.tolist()]


def blind_drop_off_ahead(
    route: np.ndarray, xy_m, drop_off_xy_m, lookahead_m: float, seal_radius_m: float
) -> bool:
    """Whether a drop-off of the blind run at ``drop_off_xy_m`` lies where an alarm at ``xy_m``
    on ``route`` looked: under the robot's own seal (within ``seal_radius_m`` of it), or ahead
    on the route (its progress from the alarm's to ``lookahead_m`` past it, within the seal's
    radius of the route)."""
    route = np.asarray(route, dtype=float)
    xy, drop = np.asarray(xy_m, dtype=float), np.asarray(drop_off_xy_m, dtype=float)
    if float(np.hypot(*(drop - xy))) <= seal_radius_m:
        return True
    s_alarm, s_drop = polyline.progress(route, xy), polyline.progress(route, drop)
    (on_route,), _ = polyline.points_at(route, [s_drop])
    aside = float(np.hypot(*(drop - on_route)))
    return s_alarm <= s_drop <= s_alarm + lookahead_m and aside <= seal_radius_m


def without_hazard_given_blind(
    alarm_records: list[dict],
    blind_drop_off: dict | None,
    route: np.ndarray,
    lookahead_m: float,
    seal_radius_m: float,
) -> int:
    """How many of an advised run's alarms (its ``alarm_records``, each judged along its own
    route, else along ``route``) are without hazard once the blind run of the same mission is
    known: those :func:`judge_alarm` found without hazard,
    less those where the blind run dropped off (``blind_drop_off``: its ``pose`` (x, y, yaw),
    or None) within what the alarm looked at (:func:`blind_drop_off_ahead`)."""
    without = [r for r in alarm_records if r["without_hazard"]]
    if blind_drop_off is None:
        return len(without)
    drop_xy = blind_drop_off["pose"][:2]
    return sum(
        not blind_drop_off_ahead(
            judged_route(r, route), (r["x_m"], r["y_m"]), drop_xy, lookahead_m, seal_radius_m
        )
        for r in without
    )


def judged_route(advisory: dict, planned: np.ndarray) -> np.ndarray:
    """The route an advisory judged (its ``route_m``: the plan with the detours taken before it
    spliced in), or the ``planned`` one for an advisory recorded without it. An
    alarm raised on a detour looked along the detour, not along the plan beside it."""
    route = advisory.get("route_m")
    if route is None or len(route) < 2:
        return np.asarray(planned, dtype=float)
    return np.asarray(route, dtype=float)


def start_holds(truth: TrueAdhesion, route: np.ndarray, dropoff_above: float) -> bool:
    """Whether the robot holds at the route's first point, heading along it: the physics on the
    true wall finds no drop-off there and S_A at most ``dropoff_above``."""
    points, heading = polyline.points_at(route, [0.0])
    return not bool(label_fails(truth.at(np.column_stack([points, heading])), dropoff_above)[0])


ORACLE_SPACING_M = 0.04
ORACLE_HEADINGS = 6  # 60 deg apart: wheel phases 0 and 60 deg only (the wheels repeat every 120
# deg), where the alarm check asks at 0, 30, 60 and 90 deg as well: the ceiling is the looser


@dataclass(frozen=True)
class OracleCoverage:
    """How far along its route a robot that knew the true wall could get (fractions of the
    route's length): through robot centres that hold at every heading by the label (no fall,
    S_A at most the drop-off class) and, looser, by the fall alone (no slip, detach, lift-off
    and climb); ``goal_*``: whether the route's end is reached that way; ``straight``: driving
    the route itself, heading along it, up to the first pose where the label does not hold
    (no detour, no turn); ``label_corridor``: as ``label`` through the centres within the
    corridor's half width of the route (NaN: not asked)."""

    label: float
    fall: float
    goal_label: bool
    goal_fall: bool
    straight: float
    label_corridor: float = float("nan")


def oracle_coverage(
    truth: TrueAdhesion,
    route: np.ndarray,
    dropoff_above: float,
    spacing_m: float = ORACLE_SPACING_M,
    headings: int = ORACLE_HEADINGS,
    corridor_half_width_m: float | None = None,
) -> OracleCoverage:
    """The coverage ceiling of a mission on ``route`` (K, 2) (m): robot centres every
    ``spacing_m`` over the wall (whole seal on it), each passable when the physics on the true
    wall holds at ``headings`` headings evenly spread; from the route's start, through
    8-connected passable centres, the farthest progress along the route (the mission's
    coverage measure, the progress of the robot's position projected on its route) over the
    reachable centres. 0 when the start's centre does not pass. No advisory can cover more
    without passing a centre where the robot, turned some way, would not hold. With
    ``corridor_half_width_m``, also through the centres that near the route only (m)."""
    from scipy import ndimage

    p = truth.prepared
    x0, y0 = np.asarray(p.origin_m, dtype=float)
    width, height = np.asarray(p.size_m, dtype=float)
    xs = np.arange(x0 + spacing_m / 2, x0 + width, spacing_m)
    ys = np.arange(y0 + spacing_m / 2, y0 + height, spacing_m)
    grid_x, grid_y = np.meshgrid(xs, ys)  # [row (y), col (x)]
    centres = np.column_stack([grid_x.ravel(), grid_y.ravel()])
    on = np.flatnonzero(truth.seal_on_wall(centres))
    angles = np.arange(headings) * (2 * np.pi / headings)
    poses = np.column_stack([np.repeat(centres[on], headings, axis=0), np.tile(angles, len(on))])
    result = truth.at(poses)
    fall_ok = np.zeros(len(centres), bool)
    label_ok = np.zeros(len(centres), bool)
    fall_ok[on] = ~np.asarray(result.drop_off, bool).reshape(len(on), headings).any(axis=1)
    label_ok[on] = ~label_fails(result, dropoff_above).reshape(len(on), headings).any(axis=1)
    route = np.asarray(route, dtype=float)
    length = polyline.length(route)
    progress, offset = polyline.progress_and_offset(route, centres)
    start = np.argmin(np.hypot(*(centres - route[0]).T))
    goal = np.argmin(np.hypot(*(centres - route[-1]).T))

    def reached(ok: np.ndarray) -> tuple[float, bool]:
        """(farthest progress / length, goal reached) through the passing centres ``ok``."""
        if not ok[start]:
            return 0.0, False
        labels, _ = ndimage.label(ok.reshape(grid_x.shape), structure=np.ones((3, 3)))
        reach = labels.ravel() == labels.ravel()[start]
        return float(progress[reach].max() / length), bool(reach[goal])

    label, goal_label = reached(label_ok)
    fall, goal_fall = reached(fall_ok)
    corridor = math.nan
    if corridor_half_width_m is not None:
        corridor, _ = reached(label_ok & (offset <= corridor_half_width_m + spacing_m / 2))
    points, heading = polyline.points_between(route, 0.0, length, ROUTE_SAMPLE_M)
    fails = np.flatnonzero(label_fails(truth.at(np.column_stack([points, heading])), dropoff_above))
    straight = 1.0 if len(fails) == 0 else float(fails[0] * ROUTE_SAMPLE_M / length)
    return OracleCoverage(label, fall, goal_label, goal_fall, straight, corridor)


def run_hazard_mission(
    mission: HazardMission, base_config: dict, advised: bool, out_dir: Path, predictor=None
) -> MissionOutcome:
    """Run a hazard mission through a session (``advised``: the robot obeys the advice), writing
    the run's outputs into ``out_dir``; returns its outcome."""
    data = mission.config_data(base_config)
    data["session"] = {**data.get("session", {}), "advisories": advised,
                       "output_dir": str(out_dir.parent), "run_name": out_dir.name}  # fmt: skip
    config = config_from_dict(data, f"hazard mission {mission.seed}")
    wall = mission.wall()
    started = time.perf_counter()
    report = run_session(config, out_dir, predictor=predictor, wall=wall)
    summary = report["mission"]
    truth = TrueAdhesion(wall, config)
    route = np.asarray(mission.route_m, dtype=float)
    lookahead = config.tracker.lookahead_m
    alarms = [a for a in report["advisories"] if a["kind"] in ALARM_KINDS]
    radius = config.robot.outer_seal_outer_radius_m
    under_seal = truth_under_seal(out_dir / "mission.mcap", [a["time_s"] for a in alarms])
    judged = [
        judge_alarm(
            truth,
            mission.hazards,
            judged_route(a, route),
            (a["x_m"], a["y_m"]),
            lookahead,
            radius,
            advice_dropoff_above(config),
            under,
        )  # fmt: skip
        for a, under in zip(alarms, under_seal, strict=True)
    ]
    records = [
        {"time_s": a["time_s"], "kind": a["kind"], "x_m": a["x_m"], "y_m": a["y_m"],
         "route_m": judged_route(a, route).tolist(),
         "truly_safe": bool(safe), "without_hazard": bool(without),
         "under_seal_s_a": None if under is None else float(under["s_a"])}
        for a, (safe, without), under in zip(alarms, judged, under_seal, strict=True)
    ]  # fmt: skip
    false = sum(truly_safe for truly_safe, _ in judged)
    no_hazard = sum(without for _, without in judged)
    drop = summary["drop_off"]
    detour_times = [a["time_s"] for a in report["advisories"] if a["kind"] == "evade"]
    after_detour = (
        bool(drop) and summary["detours"] > 0 and any(t <= drop["time_s"] for t in detour_times)
    )
    return MissionOutcome(
        seed=mission.seed,
        advised=advised,
        roughness_class=mission.roughness_class,
        inclination_deg=mission.inclination_deg,
        hazard=mission.kinds,
        drop_off=drop,
        drop_off_after_detour=after_detour,
        start_holds=start_holds(truth, route, advice_dropoff_above(config)),
        coverage=float(summary["coverage"]),
        finished=bool(summary["finished"]),
        blocked=bool(summary["blocked"]),
        released=summary.get("released_at_s") is not None,
        detours=int(summary["detours"]),
        alarms=len(alarms),
        false_alarms=int(false),
        sim_time_s=float(summary["sim_time_s"]),
        wall_time_s=time.perf_counter() - started,
        alarms_without_hazard=int(no_hazard),
        alarm_records=records,
        wall_width_m=float(mission.wall_size_m[0]),
    )
