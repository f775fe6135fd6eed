"""The physics' second opinion on the map model's alarms near the robot.

The map model (the ring features of a 5 mm map) flags many cells a robot would pass: its P(drop-off)
carries its whole uncertainty on walls unlike its training set, and a ring outside the training
envelope gets P = 1. The physics of the seal on the same map, with the sub-grid roughness the
seal has felt on this wall so far (the latent's posterior; its prior before anything is felt),
is the better-calibrated predictor where it can be run (the in-mission protocol of
``travmap evaluate``), but it costs a few milliseconds per pose and hypothesis. So it is asked
only where it matters: about the flagged cells near the robot, a few per frame, nearest ahead
first. A checked cell's P(drop-off) becomes the smaller of the two: the check clears alarms the
physics does not confirm and never raises one (what the map model does not flag stays as it is;
what the seal itself feels is the retreat's, :mod:`travmap.session.advice`).

Grids are [row, col] = [iy, ix], cell centres at origin + ((ix + 0.5) res, (iy + 0.5) res) in the
map frame M (m).
"""

from __future__ import annotations

import numpy as np

from travmap.session.backlog import WallBacklog

CHECK_NODES = 5  # equal-mass nodes of the latent posterior per check (P in steps of 1/5)
# A grid cell is the robot centred there at ANY heading (it turns in place to look around, a
# detour heads across): the physics is asked at these headings from the route's and the worst
# counts in the grid. The wheels repeat every 120 deg, so 0-90 deg in 30 deg steps covers their
# positions; 180 and 270 deg add the load against gravity from the other sides. A path the robot
# drives can read the headings it drives at instead (:meth:`AlarmCheck.at_headings`).
CHECK_YAW_OFFSETS_RAD = tuple(np.radians((0.0, 30.0, 60.0, 90.0, 180.0, 270.0)))


def check_poses(centres: np.ndarray, heading_rad: float) -> np.ndarray:
    """The poses (K * Y, 3) a check asks the physics about: each centre (K, 2) at each of the Y
    headings heading_rad + CHECK_YAW_OFFSETS_RAD, centre by centre."""
    yaws = heading_rad + np.asarray(CHECK_YAW_OFFSETS_RAD)
    xy = np.repeat(np.asarray(centres, dtype=float), len(yaws), axis=0)
    return np.column_stack([xy, np.tile(yaws, len(centres))])


def by_heading(p_dropoff: np.ndarray, cells: int) -> np.ndarray:
    """P(drop-off) (K, Y) of each centre at each heading, from ``p_dropoff`` (K * Y,) ordered as
    :func:`check_poses`."""
    return np.asarray(p_dropoff, dtype=float).reshape(cells, len(CHECK_YAW_OFFSETS_RAD))


# A check is renewed when the posterior's nodes it was made under moved this far (ln Sq_sub).
NODES_MOVED_LN = 0.05


class AlarmCheck:
    """Per grid cell the physics' P(drop-off) of its latest check (NaN: none or not mappable),
    when that check was made (s, simulated or log time) and what it was made under.

    shape, resolution_m, origin_m: the prediction grid; threshold_p: a cell is an alarm above it
    (the session's: ``tracker.detour_p_dropoff_max``, what a detour must pass, at most
    ``tracker.stop_p_dropoff``); settings: the ``latent`` section (its ``check_*`` fields);
    stride, reach_map_cells: grid cell g is centred on map cell g stride + stride // 2 and its
    physics reads the map within reach_map_cells of that centre.

    A check stays valid until the map under the seal changes (:meth:`map_changed`) or the
    posterior's nodes move: only then, and no sooner than check_again_after_s after it, is the
    cell due again. Nothing else enters the physics' answer. Each check keeps its answer per
    heading too (the headings :func:`check_poses` asks at from the route's then), for a path
    that knows the headings the robot drives it at (:meth:`at_headings`).
    """

    def __init__(
        self,
        shape,
        resolution_m: float,
        origin_m,
        threshold_p: float,
        settings,
        stride: int = 1,
        reach_map_cells: int = 0,
    ):
        self.p_dropoff = np.full(shape, np.nan)
        self.checked_at_s = np.full(shape, -np.inf)
        self.nodes_ln = np.full((*shape, 2), np.nan)  # ln of the smallest and largest node then
        # the check's answer at each of its headings, and the route's heading they are offsets of
        self.p_by_heading = np.full((*shape, len(CHECK_YAW_OFFSETS_RAD)), np.nan)
        self.heading_rad = np.full(shape, np.nan)
        self.changed = WallBacklog(shape, stride, reach_map_cells)  # map changed since the check
        self.resolution_m = float(resolution_m)
        self.origin_m = np.asarray(origin_m, dtype=float)
        self.threshold_p = float(threshold_p)
        self.settings = settings
        self.checked = 0  # cell checks made
        self.cleared = 0  # of them, checks that did not confirm the map model's alarm

    def map_changed(self, window: tuple[int, int, int, int]) -> None:
        """Map cells rows [r0, r1) x cols [c0, c1) changed: the checks whose seal reads them
        are to be renewed."""
        self.changed.mark(window)

    def due(
        self,
        p_dropoff: np.ndarray,
        pose: np.ndarray,
        heading_rad: float,
        time_s: float,
        nodes_m: np.ndarray | None = None,
        first: tuple[np.ndarray, ...] = (),
    ):
        """The cells to check now: flagged in ``p_dropoff`` [row, col], within check_radius_m of
        the robot at pose (x, y, ...), never checked, or checked check_again_after_s ago or more
        and since then the map under it changed or the posterior's nodes ``nodes_m`` (the
        check's quadrature, m; None: not compared) moved. Those in the groups ``first`` (each
        (N, 2) [row, col]; the session's: the route within the lookahead, which the advice's go
        or stop reads, then each detour it would try, then the corridor it plans detours in)
        before the others, an earlier group before a later one; within a group the never
        checked first, then those ahead of the robot (along heading_rad), then the nearest; at
        most check_cells_per_frame.
        Returns (cells (K, 2) [row, col], centres (K, 2) m)."""
        s, res = self.settings, self.resolution_m
        reach = int(np.ceil(s.check_radius_m / res)) + 1
        col, row = ((np.asarray(pose[:2]) - self.origin_m) // res).astype(int)
        r0, c0 = max(row - reach, 0), max(col - reach, 0)
        r1 = min(row + reach + 1, p_dropoff.shape[0])
        c1 = min(col + reach + 1, p_dropoff.shape[1])
        if r1 <= r0 or c1 <= c0:
            return np.zeros((0, 2), dtype=int), np.zeros((0, 2))
        p = p_dropoff[r0:r1, c0:c1]
        window = (slice(r0, r1), slice(c0, c1))
        never = ~np.isfinite(self.checked_at_s[window])
        stale = ~self._valid(window, time_s, nodes_m)
        with np.errstate(invalid="ignore"):
            cells = np.argwhere((p > self.threshold_p) & (never | stale))
        cells = cells + np.array([r0, c0])
        centres = self.origin_m + (cells[:, ::-1] + 0.5) * res
        offset = centres - np.asarray(pose[:2], dtype=float)
        distance = np.hypot(offset[:, 0], offset[:, 1])
        inside = distance <= s.check_radius_m
        cells, centres, offset, distance = (
            cells[inside],
            centres[inside],
            offset[inside],
            distance[inside],
        )
        behind = offset @ np.array([np.cos(heading_rad), np.sin(heading_rad)]) < 0
        again = np.isfinite(self.checked_at_s[cells[:, 0], cells[:, 1]])
        group = np.full(p.shape, len(first), dtype=np.int32)  # over the window; in none: last
        for rank, wanted in reversed(list(enumerate(first))):  # a cell's earliest group wins
            wanted = np.asarray(wanted, dtype=int).reshape(-1, 2) - np.array([r0, c0])
            inside = np.all((wanted >= 0) & (wanted < np.array(p.shape)), axis=1)
            group[wanted[inside, 0], wanted[inside, 1]] = rank
        rank = group[cells[:, 0] - r0, cells[:, 1] - c0]
        order = np.lexsort((distance, behind, again, rank))[: s.check_cells_per_frame]
        return cells[order], centres[order]

    def record(
        self,
        cells: np.ndarray,
        p_dropoff: np.ndarray,
        time_s: float,
        nodes_m=None,
        heading_rad: float | None = None,
    ) -> None:
        """The physics' P(drop-off) at cells (K, 2), checked at time_s under the posterior's
        nodes ``nodes_m`` (m) (NaN: the map under the seal too unknown; such a cell keeps the
        map model's value until its next check). With ``heading_rad`` (the route's heading then),
        ``p_dropoff`` is (K, Y): the answer at each of the :func:`check_poses` headings from it
        (:func:`by_heading`), and a cell's P is their worst (NaN when one has no answer);
        without, (K,): the worst alone."""
        r, c = cells[:, 0], cells[:, 1]
        p_dropoff = np.asarray(p_dropoff, dtype=float)
        if heading_rad is None:
            self.p_by_heading[r, c] = np.nan
            self.heading_rad[r, c] = np.nan
        else:
            self.p_by_heading[r, c] = p_dropoff
            self.heading_rad[r, c] = heading_rad
            p_dropoff = p_dropoff.max(axis=1)
        self.p_dropoff[r, c] = p_dropoff
        self.checked_at_s[r, c] = time_s
        self.changed.dirty[r, c] = False
        if nodes_m is not None:
            self.nodes_ln[r, c] = np.log([np.min(nodes_m), np.max(nodes_m)])
        self.checked += len(cells)
        self.cleared += int(np.sum(p_dropoff <= self.threshold_p))

    def _valid(self, window, time_s: float, nodes_m) -> np.ndarray:
        """Which checks of the cells in ``window`` (slices) still hold at time_s under the
        posterior's nodes ``nodes_m`` (m; None: not compared): made less than
        check_again_after_s ago, or with neither the map under the seal nor the nodes moved
        since."""
        moved = self.changed.dirty[window].copy()
        if nodes_m is not None:
            now = np.log([np.min(nodes_m), np.max(nodes_m)])
            with np.errstate(invalid="ignore"):
                moved |= (np.abs(self.nodes_ln[window] - now) > NODES_MOVED_LN).any(axis=-1)
        with np.errstate(invalid="ignore"):  # never checked: -inf - -inf
            fresh = time_s - self.checked_at_s[window] < self.settings.check_again_after_s
        return fresh | ~moved

    def at_headings(
        self,
        points_m: np.ndarray,
        yaw_lo_rad: np.ndarray,
        yaw_hi_rad: np.ndarray,
        margin_rad: float,
    ) -> np.ndarray:
        """P(drop-off) (N,) of the robot centred at each point (N, 2) (m, map frame) with its yaw
        anywhere in [yaw_lo_rad, yaw_hi_rad] (N,) (rad, unwrapped, lo <= hi): the largest of
        the point's cell's check at the headings within ``margin_rad`` of that range. NaN where
        the cell has no check with headings, none of them falls in the range, or one that does
        has no answer: nothing said for those headings."""
        idx, row, col = self._cells_of(points_m)
        out = np.full(len(np.asarray(points_m).reshape(-1, 2)), np.nan)
        ref = self.heading_rad[row, col]
        has = np.isfinite(ref)
        idx, row, col, ref = idx[has], row[has], col[has], ref[has]
        if len(idx) == 0:
            return out
        samples = self.p_by_heading[row, col]  # (n, Y)
        yaws = ref[:, None] + np.asarray(CHECK_YAW_OFFSETS_RAD)[None, :]
        lo = np.asarray(yaw_lo_rad, dtype=float)[idx, None] - margin_rad
        width = np.asarray(yaw_hi_rad, dtype=float)[idx, None] + margin_rad - lo
        inside = np.mod(yaws - lo, 2.0 * np.pi) <= width
        worst = np.where(inside, samples, -np.inf).max(axis=1)
        unanswered = (inside & np.isnan(samples)).any(axis=1) | ~inside.any(axis=1)
        out[idx] = np.where(unanswered, np.nan, worst)
        return out

    def worst_at(self, points_m: np.ndarray) -> np.ndarray:
        """P(drop-off) (N,) of the latest check of each point's cell (N, 2) (m), the worst of its
        headings (NaN: not checked, or off the grid)."""
        idx, row, col = self._cells_of(points_m)
        out = np.full(len(np.asarray(points_m).reshape(-1, 2)), np.nan)
        out[idx] = self.p_dropoff[row, col]
        return out

    def _cells_of(self, points_m: np.ndarray):
        """(indices of the points (N, 2) (m) that lie on the grid, their cells' rows, cols)."""
        points = np.asarray(points_m, dtype=float).reshape(-1, 2)
        col, row = np.floor((points - self.origin_m) / self.resolution_m).astype(int).T
        ny, nx = self.p_dropoff.shape
        idx = np.flatnonzero((row >= 0) & (row < ny) & (col >= 0) & (col < nx))
        return idx, row[idx], col[idx]

    def apply(self, layers: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The layers with each checked cell's p_dropoff the smaller of the map model's and the
        physics' (a check counts until the cell is checked again); copies only p_dropoff, the
        other layers pass through."""
        p = layers["p_dropoff"]
        checked = np.isfinite(self.p_dropoff) & np.isfinite(p)  # unknown cells stay unknown
        if not checked.any():
            return layers
        out = dict(layers)
        out["p_dropoff"] = np.where(checked, np.fmin(p, self.p_dropoff), p).astype(p.dtype)
        return out

    def as_dict(self) -> dict:
        return {"cells_checked": self.checked, "alarms_cleared": self.cleared}
