"""The advisory policy: from the grid ahead and the tracker, what the robot should do next.

Evade around drop-off cells ahead on the route through mapped, traversable cells (a detour), look
beside the path first when no detour is mapped yet, slow down while the hazard is still far, stop
when nothing else works. The policy returns an :class:`Advice`; it never logs and never touches
the map. Positions are in the map frame M (m), headings from M +x toward +y (rad).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from travmap import polyline
from travmap.adhesion.advisory import Advisory, AdvisoryKind
from travmap.frames import angle_difference_rad
from travmap.traversability import TraversabilityGrid

# Detour geometry along the route (m): the longest hazard stretch one detour passes, how far
# before its first flagged cell the detour leaves the route, how far past its last one it
# turns back, and where it rejoins the route after that.
DETOUR_HAZARD_SPAN_M = 0.8
DETOUR_RUN_IN_M = 0.1
DETOUR_RUN_OUT_M = 0.35
DETOUR_REJOIN_M = 0.25
DETOUR_OFFSET_STEP_M = 0.1  # lateral offsets tried, nearest first
DETOUR_WALL_MARGIN_M = 0.05  # beyond the seal's radius, between a detour and the map's edge
# Looking around before giving up at a hazard: turn this far left and right of the path (the camera
# looks along the body x axis), hold each heading for LOOK_FRAMES camera frames.
LOOK_ANGLE_RAD = math.radians(90.0)  # sideways: the wall beside the robot, where a detour starts
LOOK_TOLERANCE_RAD = math.radians(3.0)
LOOK_FRAMES = 2
LOOK_AGAIN_AFTER_M = 0.1
TURN_CHECK_STEP_RAD = math.radians(15.0)  # a turn on the spot is vetted at headings this apart
# Once stopped at a hazard, the robot moves on toward it only when the hazard is this much further
# than stop_distance_m (the map refining it, the pose estimate) (m): without it the advice
# alternated stop / slow down at every tick while the distance hovered at stop_distance_m.
STOP_HYSTERESIS_M = 0.05
# A retreat begins after this many measurements in a row at or above tracker.retreat_s_a.
RETREAT_AFTER_MEASUREMENTS = 2
DRIVEN_SPACING_M = 0.005  # the driven path is remembered at this spacing
DRIVEN_MEMORY_FACTOR = 4.0  # ... over this many times the straight distance a retreat goes
# A felt hazard lies in the direction of travel over this much of the driven path, in a straight
# line, reached within its last LEADING_EDGE_MAX_POINTS points (else it has hardly driven yet, or
# the path curled).
LEADING_EDGE_BASE_M = 0.03
LEADING_EDGE_MAX_POINTS = 12
# A retreat is done within the controller's goal tolerance (where it holds) plus this (the pose
# estimate's error).
RETREAT_ESTIMATE_MARGIN_M = 0.015
# After a corner of a path the body's yaw settles on the new direction within this (m): the
# controller turns the direction of travel at 0.5 rad/s at a tenth of the speed, and the yaw
# follows it at a gain of 1.5 /s (time constant 0.67 s, about 3 cm at the mission speed).
YAW_LAG_M = 0.1


@dataclass
class LookAround:
    """A look-around in progress: the headings still to face (rad, map frame, in order) and the
    frame count at which the robot began facing the first of them (None while it still turns)."""

    headings_rad: list[float]
    facing_since_frame: int | None = None

    def heading(self, yaw_rad: float, frame: int) -> float | None:
        """The heading to turn to at ``frame`` with the robot at ``yaw_rad``; each is held for
        LOOK_FRAMES frames once faced (within LOOK_TOLERANCE_RAD); None when all have been."""
        if abs(angle_difference_rad(yaw_rad, self.headings_rad[0])) <= LOOK_TOLERANCE_RAD:
            if self.facing_since_frame is None:
                self.facing_since_frame = frame
            elif frame - self.facing_since_frame >= LOOK_FRAMES:
                self.headings_rad.pop(0)
                self.facing_since_frame = None
                if not self.headings_rad:
                    return None
        return self.headings_rad[0]


@dataclass(frozen=True)
class Advice:
    """One decision of the policy: the advisory in force and, when a detour was planned, the
    detour for the controller (handed over once) and the route with it."""

    advisory: Advisory
    detour: Advisory | None = None
    route: np.ndarray | None = None


@dataclass(frozen=True)
class Ahead:
    """The grid along the route within the lookahead: largest P(drop-off) and S_A (NaN when
    nothing there is known) and whether all of it is known."""

    p_dropoff: float
    s_a: float
    known: bool


@dataclass(frozen=True)
class DetourLine:
    """One detour a plan tries: its lateral offset from the route (m, + left), its waypoints
    [(x, y, offset)], the points of its path from one step beyond the robot (N, 2) at the grid's
    resolution with their headings (N,) (rad), which of them lie within the lookahead (N,), and
    the range of yaws the robot has at each (:func:`driven_yaw_bounds`; (N,) each, rad)."""

    offset_m: float
    waypoints: tuple[tuple[float, float, float], ...]
    points_m: np.ndarray
    headings_rad: np.ndarray
    near: np.ndarray
    yaw_lo_rad: np.ndarray
    yaw_hi_rad: np.ndarray


class AdvicePolicy:
    """Decides the advisory from the grid and the tracker; keeps the look-around state.

    tracker: the ``tracker`` config section (lookahead, thresholds, stop distance);
    corridor_width_m: the width of the predicted corridor (detours stay inside it);
    seal_radius_m: the outer seal's radius; map_bounds_m: ((x0, y0), (x1, y1)) of the map;
    slide_margin_n: s_a_hi -> a lower bound of the friction margin against sliding (N), or None;
    goal_tolerance_m: the controller's (a retreat ends within it of its point);
    turn_p_dropoff: (xy (2,), headings (N,)) -> P(drop-off) (N,) of the robot centred at xy at
    each heading (the physics on the map; NaN where it cannot say), or None: a look-around turns
    on the spot only where every heading it sweeps has P at most stop_p_dropoff (on an overhang
    the seal's hold depends on the heading; a turn through a bad one has dropped robots off);
    heading_p_dropoff: (points (N, 2), yaw_lo (N,), yaw_hi (N,)) -> P(drop-off) (N,) of the robot
    there with its yaw in that range (the alarm checks' answers at those headings; NaN where
    none says), or None: a path the robot drives (the route ahead, a detour) then reads the
    smaller of the grid's P (the robot at any heading) and that one (:meth:`path_p_dropoff`).
    retreat_on_s_a: whether a measured S_A of tracker.retreat_s_a starts a retreat (False where
    gravity alone holds the robot: a low downforce cannot make it fall there).
    A detour is accepted only with room to spare: within the lookahead every cell on its path and
    ``detour_clearance_m`` either side is known, its P(drop-off) at most detour_p_dropoff_max, its
    upper S_A at most detour_s_a_hi_max and (when that is positive) its slide margin at least
    detour_slide_margin_n; beyond the lookahead no known cell there has P(drop-off) above
    detour_beyond_p_dropoff_max (it is checked as the robot gets there). The defaults add no
    margin to the stop threshold (see the config fields).
    """

    def __init__(
        self,
        tracker,
        corridor_width_m: float,
        seal_radius_m: float,
        map_bounds_m,
        slide_margin_n=None,
        goal_tolerance_m: float = 0.02,
        turn_p_dropoff=None,
        heading_p_dropoff=None,
        retreat_on_s_a: bool = True,
    ):
        self.tracker = tracker
        # the S_A the seal measures that starts a retreat (1: never, where it cannot mean a fall)
        self.retreat_s_a = float(tracker.retreat_s_a) if retreat_on_s_a else 1.0
        self.turn_p_dropoff = turn_p_dropoff
        self.heading_p_dropoff = heading_p_dropoff
        self.turn_refused: str | None = None  # why the last look-around did not start
        # seal_defect_place(xy) -> where on the outer seal's ring round xy the map shows the
        # defect (x, y), or None: the place of a felt hazard, when set (the pipeline's map)
        self.seal_defect_place = None
        # slide_margin_n(s_a_hi) -> a lower bound of the friction margin against sliding (N)
        self.slide_margin_n = slide_margin_n
        self.corridor_width_m = corridor_width_m
        self.seal_radius_m = float(seal_radius_m)
        margin = seal_radius_m + DETOUR_WALL_MARGIN_M
        (x0, y0), (x1, y1) = map_bounds_m
        self.detour_lo = np.array([x0, y0]) + margin
        self.detour_hi = np.array([x1, y1]) - margin
        self.look: LookAround | None = None
        self.stopped_at_hazard = False  # the last decision was a STOP for a hazard ahead
        self.looked_at_m: float | None = None  # where on the route the robot last looked around
        # What the seal felt: the path driven (x, y), the measurements in a row at or above
        # retreat_s_a, the point a retreat goes to, and the felt hazards: where each was felt
        # (on the seal's ring where the map shows the defect, the seal's leading edge, or the
        # robot's place) and the radius round it that is drop-off; how the latest was placed.
        self.retreat_tolerance_m = goal_tolerance_m + RETREAT_ESTIMATE_MARGIN_M
        # only as much of the driven path as a retreat can use (a path that curls takes more)
        retreat_reach_m = DRIVEN_MEMORY_FACTOR * (tracker.retreat_m + self.retreat_tolerance_m)
        self.driven: deque[np.ndarray] = deque(
            maxlen=math.ceil(retreat_reach_m / DRIVEN_SPACING_M) + 2
        )
        self.high_in_a_row = 0
        self.retreat_to: np.ndarray | None = None
        self.felt_hazards: list[np.ndarray] = []
        self.felt_radii_m: list[float] = []
        self.felt_how = ""

    def ahead(self, route: np.ndarray, pose: np.ndarray, grid: TraversabilityGrid) -> Ahead:
        """The grid on the route from one cell ahead of the robot to ``lookahead_m`` ahead
        (:func:`route_ahead`; a flagged cell under the robot once made it plan a detour at
        every tick, mission 26 of seeds 20-39)."""
        _, points, headings = route_ahead(route, pose, self.tracker.lookahead_m, grid.resolution_m)
        answers = grid.query_points(points)
        known = bool(answers.known.all())
        if not answers.known.any():
            return Ahead(float("nan"), float("nan"), known)
        lo, hi = driven_yaw_bounds(float(pose[2]), headings, grid.resolution_m)
        p = self.path_p_dropoff(grid, points, lo, hi, answers)
        return Ahead(float(np.nanmax(p)), float(np.nanmax(answers.s_a)), known)

    def path_p_dropoff(self, grid, points, yaw_lo, yaw_hi, answers=None) -> np.ndarray:
        """P(drop-off) (N,) of the robot at path points (N, 2) with its yaw in [yaw_lo, yaw_hi]
        (N,) there: the grid's (any heading), lowered to the alarm checks' answer at those
        headings where one says (``heading_p_dropoff``); 1 on a felt hazard whatever a check
        says; NaN where the grid knows nothing. ``answers``: the grid's query of the points."""
        answers = grid.query_points(points) if answers is None else answers
        p = np.asarray(answers.p_dropoff, dtype=float)
        if self.heading_p_dropoff is None or len(p) == 0:
            return p
        at = np.asarray(self.heading_p_dropoff(points, yaw_lo, yaw_hi), dtype=float)
        p = np.where(np.isfinite(at) & answers.known, np.fmin(p, at), p)
        if self.felt_hazards:
            felt = self.felt(points, margin_m=grid.resolution_m * math.sqrt(0.5))
            p = np.where(felt & answers.known, 1.0, p)
        return p

    def mark_felt_hazards(
        self, layers: dict[str, np.ndarray], resolution_m: float, origin_m
    ) -> dict[str, np.ndarray]:
        """The grid's layers (s_a, s_a_lo, s_a_hi, p_dropoff; [row = y, col = x]) with the cells
        that reach into a felt hazard (their centre within its radius plus half a cell's
        diagonal of its place) set to drop-off (S_A 1 in [retreat_s_a, 1],
        P(drop-off) 1): the robot there was felt to fail, whatever the map predicted. A route
        checked at cell centres then keeps clear of the whole felt disc, not only of the cells
        whose centre lies in it. The grid is how the policy's own decisions (and planners) see
        felt hazards. Copies only when there is one; the other layers pass through unchanged."""
        if not self.felt_hazards:
            return layers
        ny, nx = layers["s_a"].shape
        x = origin_m[0] + (np.arange(nx) + 0.5) * resolution_m
        y = origin_m[1] + (np.arange(ny) + 0.5) * resolution_m
        centres = np.stack(np.meshgrid(x, y), axis=-1).reshape(-1, 2)
        felt = self.felt(centres, margin_m=resolution_m * math.sqrt(0.5)).reshape(ny, nx)
        out = dict(layers)
        for name, value in (("s_a", 1.0), ("s_a_lo", self.tracker.retreat_s_a), ("s_a_hi", 1.0),
                            ("p_dropoff", 1.0)):  # fmt: skip
            out[name] = np.where(felt, value, layers[name])
        return out

    def add_felt_hazard(self, place_m, radius_m: float | None = None) -> None:
        """A felt hazard at ``place_m`` (x, y): robot positions within ``radius_m`` of it
        (default felt_hazard_radius_m) are drop-off from now on."""
        self.felt_hazards.append(np.asarray(place_m, dtype=float).copy())
        self.felt_radii_m.append(
            self.tracker.felt_hazard_radius_m if radius_m is None else float(radius_m)
        )

    def felt(self, points: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """(N,) whether each robot position (N, 2) lies within a felt hazard's radius (plus
        ``margin_m``) of its place."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.zeros(len(points), dtype=bool)
        for place, radius in zip(self.felt_hazards, self.felt_radii_m, strict=True):
            out |= np.hypot(*(points - place).T) <= radius + margin_m
        return out

    def travel_direction(self) -> np.ndarray | None:
        """The unit direction (2,) the robot drove over its last LEADING_EDGE_BASE_M (straight
        line, map frame), or None when its remembered path is not that long within its last
        LEADING_EDGE_MAX_POINTS points (it has hardly driven yet, or the path curled)."""
        path, i = self._first_back(LEADING_EDGE_BASE_M)
        if i is None or i > LEADING_EDGE_MAX_POINTS:
            return None
        step = path[0] - path[i]
        return step / np.hypot(*step)

    def felt_place(self, xy: np.ndarray) -> tuple[np.ndarray, float, str]:
        """(place, radius, how it was found) of the hazard the seal felt with the robot at
        ``xy``. With tracker.felt_hazard_on_seal, a point of the outer seal's ring, with every
        robot position within the seal's radius plus felt_hazard_radius_m of it (the seal would
        reach it again): where the map shows the defect on the ring (``seal_defect_place``,
        with tracker.felt_hazard_from_map), else, driving (not in a look-around), the seal's
        leading edge in the direction of travel, where a defect meets the seal first. Else the
        robot's place and felt_hazard_radius_m."""
        radius = self.tracker.felt_hazard_radius_m
        if not self.tracker.felt_hazard_on_seal:
            return xy.copy(), radius, "where the robot stands"
        if self.tracker.felt_hazard_from_map and self.seal_defect_place is not None:
            place = self.seal_defect_place(xy)
            if place is not None:
                return np.asarray(place, dtype=float), self.seal_radius_m + radius, "on the map"
        direction = self.travel_direction() if self.look is None else None
        if direction is None:
            return xy.copy(), radius, "where the robot stands"
        return xy + self.seal_radius_m * direction, self.seal_radius_m + radius, "ahead"

    def feel(self, pose: np.ndarray, measured_s_a: float | None) -> Advice | None:
        """What the seal measures, before any map: a RETREAT back along the driven path when it
        measures retreat_s_a or more twice in a row (a felt hazard, :meth:`felt_place`), until
        the robot is back there; None otherwise."""
        xy = np.asarray(pose[:2], dtype=float)
        if not self.driven or np.hypot(*(xy - self.driven[-1])) >= DRIVEN_SPACING_M:
            self.driven.append(xy.copy())
        limit = self.retreat_s_a
        high = measured_s_a is not None and limit < 1.0 and measured_s_a >= limit
        self.high_in_a_row = self.high_in_a_row + 1 if high else 0
        fresh = self.retreat_to is None and not self.felt(xy).any()  # not felt here before
        if fresh and self.high_in_a_row >= RETREAT_AFTER_MEASUREMENTS:
            place, radius, how = self.felt_place(xy)
            self.add_felt_hazard(place, radius)
            self.felt_how = f"felt at ({place[0]:.3f}, {place[1]:.3f}) m, {how}"
            # done within the tolerance of it, the robot is then retreat_m clear of where it
            # stood and clear of every felt hazard
            target = self.back_along_driven(
                self.tracker.retreat_m + self.retreat_tolerance_m, self.retreat_tolerance_m
            )
            if np.hypot(*(xy - target)) > self.retreat_tolerance_m:  # else: no room, it holds
                self.retreat_to = target
            self.look = None
        if self.retreat_to is None:
            return None
        if np.hypot(*(xy - self.retreat_to)) <= self.retreat_tolerance_m:
            self.retreat_to = None
            return None
        x, y = self.retreat_to
        reason = f"backing away to ({x:.3f}, {y:.3f}) m"
        if high:
            reason = (
                f"the seal measures S_A {measured_s_a:.2f} >= {limit} ({self.felt_how}): {reason}"
            )
        return Advice(Advisory(AdvisoryKind.RETREAT, reason, ((float(x), float(y)),)))

    def felt_too_often(self) -> bool:
        """Whether the latest felt hazard has tracker.felt_hazards_to_stop of them (itself
        included) within tracker.felt_hazard_cluster_m."""
        limit = self.tracker.felt_hazards_to_stop
        if limit <= 0 or len(self.felt_hazards) < limit:
            return False
        places = np.asarray(self.felt_hazards)
        near = np.hypot(*(places - places[-1]).T) <= self.tracker.felt_hazard_cluster_m
        return int(near.sum()) >= limit

    def back_along_driven(
        self, distance_m: float, felt_margin_m: float | None = None
    ) -> np.ndarray:
        """The first point back along the driven path at least ``distance_m`` in a straight line
        from the robot's latest position (a path that curved back on itself is walked further)
        and, with ``felt_margin_m``, more than that beyond every felt hazard's radius; the
        oldest point remembered when none is."""
        path, i = self._first_back(distance_m, felt_margin_m)
        return path[-1 if i is None else i].copy()

    def _first_back(self, distance_m: float, felt_margin_m: float | None = None):
        """(the driven path from the robot's latest position back (N, 2), the index of its first
        point at least ``distance_m`` from there in a straight line and, with ``felt_margin_m``,
        more than that beyond every felt hazard's radius; None when there is none)."""
        path = np.array(list(reversed(self.driven)))
        ok = np.hypot(*(path - path[0]).T) >= distance_m
        if felt_margin_m is not None:
            ok &= ~self.felt(path, margin_m=felt_margin_m)
        far = np.flatnonzero(ok)
        return path, (int(far[0]) if len(far) else None)

    def decide(
        self,
        route: np.ndarray,
        pose: np.ndarray,
        grid: TraversabilityGrid,
        tracker,
        frame: int,
        plan: np.ndarray | None = None,
    ) -> Advice:
        """The advice at ``pose`` (x, y, yaw) on ``route`` (K, 2), from the grid and the tracker
        (an :class:`travmap.adhesion.tracker.AdhesionTracker`); ``frame``: camera frames so far.
        The grid carries the felt hazards (:meth:`mark_felt_hazards`), as planners see them.
        ``plan`` (K', 2): the mission's own path, which a detour is laid beside and rejoins
        (:meth:`detour_lines`); None: the route."""
        felt = self.feel(pose, tracker.last_measured)
        if felt is not None:
            return felt
        if self.felt_too_often():
            tr = self.tracker
            return Advice(Advisory(AdvisoryKind.STOP,
                                   f"felt {tr.felt_hazards_to_stop} hazards within "
                                   f"{tr.felt_hazard_cluster_m} m where the map said safe: "
                                   "waiting for the operator"))  # fmt: skip
        if self.felt(pose[:2]).any():  # no room to back away (the route's start): hold still
            return Advice(Advisory(AdvisoryKind.STOP, "on a felt hazard with no room to back away"))
        ahead = self.ahead(route, pose, grid)
        kind, reason = tracker.advise(ahead.p_dropoff, ahead.s_a, ahead.known)
        stopped, self.stopped_at_hazard = self.stopped_at_hazard, False
        if kind != AdvisoryKind.EVADE:
            # the look-around was for the hazard that cleared: a later one starts its own (it
            # used to resume this one metres on, and every frame the alarm flickered there)
            self.look = None
            return Advice(Advisory(kind, reason))
        detour, distance = self.plan_detour(route, pose, grid, plan)
        if detour is not None:
            self.look = None
            reason += f"; detour {len(detour)} waypoints, {detour[0][2]:+.2f} m aside"
            points = tuple(d[:2] for d in detour)
            rejoined = route if plan is None else plan
            new_route = polyline.splice(rejoined, pose[:2], np.asarray(points))
            return Advice(
                Advisory(kind, reason),
                detour=Advisory(AdvisoryKind.EVADE, reason, points),
                route=new_route,
            )
        stop_distance = self.tracker.stop_distance_m + (STOP_HYSTERESIS_M if stopped else 0.0)
        if distance > stop_distance and self.look is None:
            # a look-around once begun is finished
            reason += f"; no safe detour mapped yet, the hazard is {distance:.2f} m ahead"
            return Advice(Advisory(AdvisoryKind.SLOW_DOWN, reason))
        look_yaw = self.look_around(route, pose, frame) if self.tracker.look_around else None
        if look_yaw is not None:
            reason += "; no safe detour mapped yet: turning to map beside the path"
            return Advice(Advisory(AdvisoryKind.LOOK, reason, look_yaw_rad=look_yaw))
        # a STOP, not the tracker's EVADE: an EVADE without a detour tells the mission controller
        # to skip ahead to its next waypoint, over the hazard
        if self.turn_refused is not None:
            reason += f"; no safe detour mapped, and {self.turn_refused}: stopping here"
        else:
            reason += "; no safe detour in the mapped corridor: stopping here"
        self.stopped_at_hazard = True
        return Advice(Advisory(AdvisoryKind.STOP, reason))

    def look_around(self, route: np.ndarray, pose: np.ndarray, frame: int) -> float | None:
        """Before giving up at a hazard with no mapped detour: the heading to turn to next (left of
        the path, right of it, back along it, each held for LOOK_FRAMES frames), or None once the
        robot has looked from here (then it stops)."""
        s0 = polyline.progress(route, pose[:2])
        if self.look is None:
            if self.looked_at_m is not None and abs(s0 - self.looked_at_m) < LOOK_AGAIN_AFTER_M:
                return None
            _, heading = polyline.points_at(route, [s0])
            h = float(heading[0])
            targets = [h + LOOK_ANGLE_RAD, h - LOOK_ANGLE_RAD, h]
            self.turn_refused = self.turn_refusal(pose, targets)
            if self.turn_refused is not None:
                self.looked_at_m = s0  # nor from anywhere near here
                return None
            self.look = LookAround(targets)
        target = self.look.heading(float(pose[2]), frame)
        if target is None:
            self.look, self.looked_at_m = None, s0
        return target

    def turn_refusal(self, pose: np.ndarray, targets: list[float]) -> str | None:
        """Why turning on the spot at ``pose`` (x, y, yaw) to face ``targets`` (rad, in order,
        each the shorter way round) is not safe, or None: the physics' P(drop-off) at every
        TURN_CHECK_STEP_RAD of the headings swept must be at most stop_p_dropoff (NaN: it
        cannot vouch for that heading)."""
        if self.turn_p_dropoff is None:
            return None
        swept = swept_headings(float(pose[2]), targets, TURN_CHECK_STEP_RAD)
        p = np.asarray(self.turn_p_dropoff(np.asarray(pose[:2], dtype=float), swept), dtype=float)
        bad = ~(p <= self.tracker.stop_p_dropoff)
        if not bad.any():
            return None
        worst = int(np.argmax(np.where(np.isnan(p), np.inf, p)))
        turn_deg = math.degrees(angle_difference_rad(float(swept[worst]), float(pose[2])))
        said = "cannot be vetted" if np.isnan(p[worst]) else f"has P(drop-off) {p[worst]:.2f}"
        return (
            f"turning on the spot to look around is not safe here (the seal turned "
            f"{turn_deg:+.0f} deg {said}, {int(bad.sum())} of {len(swept)} headings swept)"
        )

    def detour_holds(self, grid, line: DetourLine) -> bool:
        """Whether the detour ``line`` is safe with room to spare (see the class docstring), its
        P(drop-off) read at the yaws the robot has on it (:meth:`path_p_dropoff`)."""
        tr = self.tracker
        heading, near = line.headings_rad, line.near
        normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
        offsets = (0.0, tr.detour_clearance_m, -tr.detour_clearance_m)
        for offset in offsets if tr.detour_clearance_m > 0 else (0.0,):
            points = line.points_m + offset * normal
            q = grid.query_points(points)
            p = self.path_p_dropoff(grid, points, line.yaw_lo_rad, line.yaw_hi_rad, q)
            holds = q.known & (p <= tr.detour_p_dropoff_max) & (q.s_a_hi <= tr.detour_s_a_hi_max)
            if self.slide_margin_n is not None and tr.detour_slide_margin_n > 0:
                holds &= self.slide_margin_n(q.s_a_hi) >= tr.detour_slide_margin_n
            if not np.all(holds[near]):
                return False
            if np.any(q.known[~near] & (p[~near] > tr.detour_beyond_p_dropoff_max)):
                return False
        return True

    def detour_lines(
        self,
        route: np.ndarray,
        pose: np.ndarray,
        grid: TraversabilityGrid,
        plan: np.ndarray | None = None,
    ) -> tuple[list[DetourLine], float]:
        """(the detours a plan would try around the drop-off cells ahead on the route, nearest
        lateral offset first, within the corridor and the map's bounds; the distance along the
        route to the first drop-off cell (m, inf when there is none: then no line)). ``plan``
        (K, 2): the mission's own path, which the lines are laid beside (offsets across it,
        rejoining it) where the hazard on the route lies beside it; None: the route."""
        res = grid.resolution_m
        thr = self.tracker.stop_p_dropoff
        lookahead = self.tracker.lookahead_m
        s0, pts, route_headings = route_ahead(route, pose, lookahead + DETOUR_HAZARD_SPAN_M, res)
        answers = grid.query_points(pts)
        lo, hi = driven_yaw_bounds(float(pose[2]), route_headings, res)
        p = self.path_p_dropoff(grid, pts, lo, hi, answers)
        ahead_m = (np.flatnonzero(answers.known & (p > thr)) + 1) * res
        if len(ahead_m) == 0:
            return [], math.inf
        distance = float(ahead_m[0])
        s_bad0 = s0 + distance
        s_bad1 = s0 + ahead_m[ahead_m <= distance + DETOUR_HAZARD_SPAN_M].max()
        reference = route if plan is None else plan
        if plan is not None:  # the hazard's span and the robot, as progress along the plan
            (h0, h1), _ = polyline.points_at(route, [s_bad0, s_bad1])
            s0 = polyline.progress(plan, pose[:2])
            s_bad0, s_bad1 = sorted((polyline.progress(plan, h0), polyline.progress(plan, h1)))
        total = polyline.length(reference)
        s_a = max(s0 + 0.05, s_bad0 - DETOUR_RUN_IN_M)
        s_b = min(max(s_bad1 + DETOUR_RUN_OUT_M, s_a + res), total)
        s_r = min(s_b + DETOUR_REJOIN_M, total)
        (pa, pb, pr, _), heading = polyline.points_at(reference, [s_a, s_b, s_r, s_bad0])
        # Aside means across the route where the hazard lies, at both ends of the side leg: on
        # a route a detour or a retreat spliced, the run-in or the run-out can fall on a leg
        # that crosses the route, and its own normal would shift the line along the route.
        normal = np.array([-np.sin(heading[3]), np.cos(heading[3])])
        # Offsets nearest first, within the corridor (nothing beyond it is predicted).
        steps = np.arange(
            DETOUR_OFFSET_STEP_M, self.corridor_width_m / 2 + 1e-9, DETOUR_OFFSET_STEP_M
        )
        lines = []
        for d in np.column_stack([steps, -steps]).ravel():
            a, b = pa + d * normal, pb + d * normal
            legs = np.array([pose[:2], a, b, pr])
            if np.any(legs[1:] < self.detour_lo) or np.any(legs[1:] > self.detour_hi):
                continue
            samples, headings = polyline.points_between(legs, 0.0, polyline.length(legs), res)
            near = np.arange(1, len(samples)) * res <= lookahead
            waypoints = ((*a, float(d)), (*b, float(d)), (*pr, 0.0))
            lo, hi = driven_yaw_bounds(float(pose[2]), headings[1:], res)
            lines.append(DetourLine(float(d), waypoints, samples[1:], headings[1:], near, lo, hi))
        return lines, distance

    def plan_detour(
        self,
        route: np.ndarray,
        pose: np.ndarray,
        grid: TraversabilityGrid,
        plan: np.ndarray | None = None,
    ):
        """(waypoints [(x, y, offset)] around the drop-off cells ahead on the route, through known,
        traversable cells at the smallest lateral offset that works, or None; and the distance
        along the route to the first drop-off cell (m, inf when there is none)). ``plan``: as
        :meth:`detour_lines`."""
        lines, distance = self.detour_lines(route, pose, grid, plan)
        for line in lines:
            if self.detour_holds(grid, line):
                return list(line.waypoints), distance
        return None, distance


def route_ahead(route: np.ndarray, pose: np.ndarray, reach_m: float, step_m: float):
    """(the robot's progress s0 on ``route`` (m), the route's points (N, 2) at s0 + step_m,
    s0 + 2 step_m, ... up to s0 + reach_m, the route's heading at each (N,) (rad)): what lies
    ahead of the robot, for the go or stop and for the hazard a detour passes alike. Not the
    robot's own place: it stands there, and what its seal measures there decides (a retreat)."""
    s0 = polyline.progress(route, pose[:2])
    points, headings = polyline.points_between(route, s0 + step_m, s0 + reach_m, step_m)
    return s0, points, headings


def driven_yaw_bounds(yaw_rad: float, headings_rad: np.ndarray, step_m: float):
    """(lo, hi) (N,) each: the range of yaws (rad, unwrapped from ``yaw_rad``, lo <= hi) a robot
    now at ``yaw_rad`` has at each of N path points ``step_m`` apart ahead of it whose direction
    of travel is ``headings_rad`` (N,): the headings over the YAW_LAG_M before the point and at
    it, and the robot's own yaw while that lag reaches back to where it stands."""
    headings = np.asarray(headings_rad, dtype=float)
    if len(headings) == 0:
        return headings.copy(), headings.copy()
    sequence = np.unwrap(np.concatenate([[yaw_rad], headings]))
    lag = max(int(math.ceil(YAW_LAG_M / step_m - 1e-9)), 1)
    padded = np.concatenate([np.full(lag, sequence[0]), sequence])
    windows = np.lib.stride_tricks.sliding_window_view(padded, lag + 1)[1:]
    return windows.min(axis=1), windows.max(axis=1)


def swept_headings(yaw_rad: float, targets: list[float], step_rad: float) -> np.ndarray:
    """The headings (rad) a turn on the spot sweeps from ``yaw_rad`` through ``targets`` in
    order, each the shorter way round, at most ``step_rad`` apart, both ends included."""
    out = [yaw_rad]
    at = yaw_rad
    for target in targets:
        turn = angle_difference_rad(target, at)
        n = max(int(math.ceil(abs(turn) / step_rad)), 1)
        out.extend(at + turn * np.arange(1, n + 1) / n)
        at += turn
    return np.asarray(out)
