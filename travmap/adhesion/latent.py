"""What the robot feels, inverted: an online estimate of the wall's latent sub-grid roughness.

No height map resolves the roughness finer than its cells (specs/adhesion_model.md 5.13): the
seal's gap holds a term c_r Sq_sub exp(-q / q_0) that only the seal itself measures, as the
air it leaks and, once the pump saturates, the underpressure its chambers lose. This module
turns those measurements into a posterior over Sq_sub and carries it to the cells ahead.

- :class:`MapPhysics`: the physics of :mod:`travmap.adhesion.physics` on a PERCEIVED height
  window (the session's map, not the truth) with a uniform Sq_sub hypothesis. What it calls
  Sq_sub is therefore the *seal-equivalent* latent of that map: the uniform sub-cell
  roughness that makes the physics on these heights leak what the seal leaks. On a map at the
  wall's own resolution that is the true Sq_sub (leak-weighted over the seal ring); on a
  coarser map it also holds the roughness between the map's cells, which is what a prediction
  made on the same map needs.
- :class:`LatentRoughnessFilter`: a grid Bayes filter (filterpy.discrete_bayes) over
  ln Sq_sub. Driving diffuses it (the latent wanders along the wall, ``drift_sigma_ln_per_sqrt_m``);
  each measurement multiplies in the likelihood of the measured pump flow (log-normal) and mean
  outer-chamber underpressure (normal) under each hypothesis.
- :func:`predict_with_latent`: the model-based predictor of cells ahead: the physics on the
  perceived map at those poses, with the posterior carried to each pose's distance from the
  robot by the same drift (a wall's finish changes in patches: a place 0.6 m on may differ
  from the one the seal feels) and propagated through the physics at equal-mass quadrature
  nodes; P(drop-off), the S_A mean and S_A given no drop-off.
- :class:`LatentStage`: the three wired for a session or a dataset run, from the config.

Frames and units: poses (x_m, y_m, yaw_rad) in the map frame M; height windows [row, col] =
[iy, ix] with cell (iy, ix) centred at origin + ((ix + 0.5) res, (iy + 0.5) res); SI units.
"""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from filterpy.discrete_bayes import normalize
from scipy.ndimage import convolve1d

from travmap import polyline
from travmap.adhesion.physics import (
    PreparedWall,
    conformed_envelope,
    dropoff_score_limit,
    evaluate,
    seal_on_wall,
)
from travmap.frames import Georeference


@dataclass(frozen=True)
class SealReading:
    """The seal's measurement that carries the latent: pump flow (m^3/s) and the mean
    underpressure of the outer chambers (Pa)."""

    pump_flow_m3_s: float
    u_outer_mean_pa: float

    @classmethod
    def from_measurement(cls, data: dict) -> SealReading | None:
        """From an adhesion-measurement message (a dict); None when it lacks the pump flow or
        its values are not finite numbers (a malformed message is no evidence)."""
        try:
            flow = float(data["pump_flow_m3_s"])
            outer = np.asarray(data["u_chamber_pa"][:-1], dtype=float)
        except (KeyError, TypeError, ValueError, IndexError):
            return None
        if not (math.isfinite(flow) and flow >= 0 and outer.size and np.isfinite(outer).all()):
            return None
        return cls(flow, float(np.mean(outer)))


@dataclass(frozen=True)
class NodeReadings:
    """The physics at one pose under K Sq_sub hypotheses: ln pump flow, mean outer-chamber
    underpressure (Pa) and S_A, each (K,)."""

    ln_flow: np.ndarray
    u_outer_pa: np.ndarray
    s_a: np.ndarray


@dataclass(frozen=True)
class LatentEstimate:
    """The posterior over Sq_sub: its median (m), sigma of ln Sq_sub, the 95 % interval (m),
    how many measurements and metres of driving are behind it."""

    median_m: float
    sigma_ln: float
    lo_m: float
    hi_m: float
    updates: int
    driven_m: float

    def as_dict(self) -> dict:
        return {
            "sq_sub_median_m": self.median_m,
            "sq_sub_sigma_ln": self.sigma_ln,
            "sq_sub_lo_m": self.lo_m,
            "sq_sub_hi_m": self.hi_m,
            "latent_updates": self.updates,
            "latent_driven_m": self.driven_m,
        }


class MapPhysics:
    """The adhesion physics on a perceived height window, at uniform Sq_sub hypotheses.

    geometry, params: :class:`travmap.config.RobotGeometry`, :class:`AdhesionParams`;
    inclination_rad and downhill_map as in :func:`travmap.adhesion.physics.evaluate`;
    ``stall_unsafe``: what it calls a drop-off includes a stall (the drive margin negative),
    as the alarm checks may ask (``latent.check_stall``); ``dropoff_above``: the S_A above
    which it calls a pose a drop-off besides the physics' own flag (None: the label's,
    ``params.score_dropoff_above``; inf: none, what the advice asks where gravity alone holds
    the robot: :func:`travmap.adhesion.physics.dropoff_score_limit`).
    """

    def __init__(
        self,
        geometry,
        params,
        inclination_rad: float,
        downhill_map=(0.0, -1.0),
        stall_unsafe: bool = False,
        dropoff_above: float | None = None,
    ):
        self.geometry, self.params = geometry, params
        self.stall_unsafe = bool(stall_unsafe)  # a stall counts with the drop-offs
        self.poses_evaluated = 0  # pose evaluations so far (the frame's work budget counts them)
        self.inclination_rad = float(inclination_rad)
        self.downhill_map = tuple(float(v) for v in downhill_map)
        # the S_A above which a pose is a drop-off besides the physics' own flag (inf: none)
        self.dropoff_above = float(
            params.score_dropoff_above if dropoff_above is None else dropoff_above
        )

    def window(
        self, heights_m: np.ndarray, resolution_m: float, origin_m
    ) -> tuple[PreparedWall, float]:
        """A prepared window (heights [row, col], unknown cells NaN) and its known fraction;
        its Sq_sub channel is scratch (see :meth:`at`).

        Unknown cells take the window's median height: the physics needs a surface there, and
        the caller decides from the known fraction whether the answer means anything.
        """
        h = np.asarray(heights_m, dtype=np.float64)
        known = np.isfinite(h)
        fraction = float(known.mean()) if h.size else 0.0
        if not known.any():
            raise ValueError("heights_m: the window has no known cell")
        h = np.where(known, h, float(np.median(h[known])))
        envelope = conformed_envelope(h, resolution_m, self.params.bridging_radius_m)
        ny, nx = h.shape
        prepared = PreparedWall(
            surface_m=h,
            envelope_m=envelope,
            sq_sub_m=np.zeros_like(h),
            resolution_m=float(resolution_m),
            origin_m=(float(origin_m[0]), float(origin_m[1])),
            size_m=(nx * float(resolution_m), ny * float(resolution_m)),
            defect_vertices=np.zeros((0, 2)),
            defect_line_id=np.zeros(0, dtype=np.int64),
            defect_width_m=np.zeros(0),
            defect_depth_m=np.zeros(0),
            fields32=np.ascontiguousarray(
                np.stack([envelope, h, np.zeros_like(h)], axis=-1), dtype=np.float32
            ),
        )
        return prepared, fraction

    def fits(self, prepared: PreparedWall, poses: np.ndarray) -> np.ndarray:
        """True where the seal at pose (N, 3) lies inside the window."""
        return seal_on_wall(
            np.asarray(poses)[:, :2],
            prepared.origin_m,
            prepared.size_m,
            prepared.resolution_m,
            self.geometry.outer_seal_outer_radius_m,
        )

    def at(self, prepared: PreparedWall, poses: np.ndarray, sq_sub_m: float):
        """The physics at poses (N, 3) with a uniform Sq_sub (m): an AdhesionResult.

        The window's Sq_sub channel is the hypothesis of the latest call (it is overwritten in
        place: a window is a scratch surface of :meth:`window`, not a wall of the simulator).
        """
        prepared.fields32[..., 2] = sq_sub_m
        return evaluate(
            prepared,
            poses,
            self.geometry,
            self.params,
            self.inclination_rad,
            self.downhill_map,
        )

    def readings(
        self, prepared: PreparedWall, pose: np.ndarray, nodes_m: np.ndarray, threads: int = 1
    ) -> NodeReadings:
        """What the seal would measure at one pose (3,) if the latent were each Sq_sub node (K,);
        the nodes split over ``threads`` threads (each on its own copy of the window's fields:
        a call writes its hypothesis into them)."""
        pose = np.asarray(pose, dtype=float)[None, :]
        nodes_m = np.asarray(nodes_m, dtype=float)
        flow, u, s_a = (np.empty(len(nodes_m)) for _ in range(3))
        self.poses_evaluated += len(nodes_m)  # counted here, on the calling thread

        def run(ks: np.ndarray) -> None:
            window = prepared
            if threads > 1:
                window = dataclasses.replace(prepared, fields32=prepared.fields32.copy())
            for k in ks:  # one compiled kernel call per node
                r = self.at(window, pose, float(nodes_m[k]))
                flow[k] = math.log(max(float(r.total_leak[0]), 1e-12))
                u[k] = float(r.u_chamber[0, :-1].mean())
                s_a[k] = float(r.s_a[0])

        chunks = np.array_split(np.arange(len(nodes_m)), max(min(threads, len(nodes_m)), 1))
        if len(chunks) == 1:
            run(chunks[0])
        else:
            with ThreadPoolExecutor(len(chunks)) as pool:
                list(pool.map(run, chunks))
        return NodeReadings(flow, u, s_a)


class LatentRoughnessFilter:
    """A grid Bayes filter over ln Sq_sub (filterpy.discrete_bayes).

    The grid spans [sq_sub_min_m, sq_sub_max_m] with ``n_grid`` log-spaced nodes; the prior is
    log-normal (``prior_median_m``, ``prior_sigma_ln``). :meth:`drive` diffuses the belief by
    ``drift_sigma_ln_per_sqrt_m`` sqrt(distance) (reflected at the grid's ends, so the belief's
    entropy and spread never fall); :meth:`update` multiplies in the likelihood
    of one :class:`SealReading` given the physics' readings at ``physics_nodes`` (K log-spaced
    nodes, interpolated in ln Sq_sub onto the grid).
    """

    def __init__(
        self,
        sq_sub_min_m: float = 1e-5,
        sq_sub_max_m: float = 3e-3,
        n_grid: int = 121,
        physics_nodes: int = 9,
        prior_median_m: float = 2e-4,
        prior_sigma_ln: float = 1.5,
        drift_sigma_ln_per_sqrt_m: float = 0.5,
        flow_sigma_ln: float = 0.25,
        pressure_sigma_pa: float = 150.0,
    ):
        if not 0 < sq_sub_min_m < sq_sub_max_m:
            raise ValueError(
                f"sq_sub_min_m and sq_sub_max_m must satisfy 0 < min < max, got "
                f"{sq_sub_min_m} and {sq_sub_max_m}"
            )
        self.ln_grid = np.linspace(math.log(sq_sub_min_m), math.log(sq_sub_max_m), int(n_grid))
        self.nodes_m = np.geomspace(sq_sub_min_m, sq_sub_max_m, int(physics_nodes))
        self.drift_sigma_ln_per_sqrt_m = float(drift_sigma_ln_per_sqrt_m)
        self.flow_sigma_ln = float(flow_sigma_ln)
        self.pressure_sigma_pa = float(pressure_sigma_pa)
        prior = np.exp(-0.5 * ((self.ln_grid - math.log(prior_median_m)) / prior_sigma_ln) ** 2)
        self.belief = normalize(prior)
        self.updates = 0
        self.driven_m = 0.0
        self._undiffused_m = 0.0

    @property
    def _step_ln(self) -> float:
        return float(self.ln_grid[1] - self.ln_grid[0])

    def drive(self, distance_m: float) -> None:
        """The robot drove distance_m: the latent may have changed by drift sqrt(distance)."""
        if not distance_m > 0:
            return
        self.driven_m += float(distance_m)
        self._undiffused_m += float(distance_m)
        diffused = self._diffused(self.belief, self._undiffused_m)
        if diffused is not None:  # below half a grid step it waits until it adds up
            self.belief = diffused
            self._undiffused_m = 0.0

    def _diffused(self, belief: np.ndarray, distance_m: float) -> np.ndarray | None:
        """``belief`` after the latent's drift over distance_m; None below half a grid step."""
        sigma_cells = (
            self.drift_sigma_ln_per_sqrt_m * math.sqrt(max(distance_m, 0.0)) / self._step_ln
        )
        if sigma_cells < 0.5:
            return None
        half = int(math.ceil(4 * sigma_cells))
        offsets = np.arange(-half, half + 1)
        kernel = np.exp(-0.5 * (offsets / sigma_cells) ** 2)
        # reflected at the grid's ends: the latent stays in its range. filterpy's predict pads
        # with zeros (the mass drifting past an end was lost and the renormalised belief could
        # narrow) and its spline shift left values of -1e-66
        return normalize(convolve1d(belief, kernel / kernel.sum(), mode="reflect"))

    def belief_at(self, distance_m: float = 0.0) -> np.ndarray:
        """The belief about the latent distance_m (m) from where the robot is now: the drift of
        the latent over that distance (and over what was driven since the last diffusion) added,
        as the filter's own random-walk model has it. The latent is felt under the seal; a place
        ahead may differ by drift sqrt(distance)."""
        diffused = self._diffused(self.belief, self._undiffused_m + max(float(distance_m), 0.0))
        return self.belief if diffused is None else diffused

    def log_likelihood(self, reading: SealReading, nodes: NodeReadings) -> np.ndarray:
        """ln P(reading | Sq_sub) on the grid, from the physics' readings at :attr:`nodes_m`."""
        ln_nodes = np.log(self.nodes_m)
        ln_flow = np.interp(self.ln_grid, ln_nodes, nodes.ln_flow)
        u = np.interp(self.ln_grid, ln_nodes, nodes.u_outer_pa)
        z_flow = (math.log(max(reading.pump_flow_m3_s, 1e-12)) - ln_flow) / self.flow_sigma_ln
        z_u = (reading.u_outer_mean_pa - u) / self.pressure_sigma_pa
        return -0.5 * (z_flow**2 + z_u**2)

    def update(self, reading: SealReading, nodes: NodeReadings) -> None:
        """Fuse one reading (Bayes' rule on the grid)."""
        log_post = np.log(np.maximum(self.belief, 1e-300)) + self.log_likelihood(reading, nodes)
        self.belief = normalize(np.exp(log_post - log_post.max()))
        self.updates += 1

    def expected(self, values_at_nodes: np.ndarray) -> float:
        """The posterior mean of a quantity known at :attr:`nodes_m` (interpolated in ln Sq_sub)."""
        return float(self.belief @ np.interp(self.ln_grid, np.log(self.nodes_m), values_at_nodes))

    def estimate(self) -> LatentEstimate:
        """The posterior's median, sigma of ln Sq_sub and 95 % interval."""
        cdf = np.cumsum(self.belief)
        quantile = lambda q: float(np.exp(np.interp(q, cdf, self.ln_grid)))  # noqa: E731
        mean = float(self.belief @ self.ln_grid)
        sigma = float(math.sqrt(max(self.belief @ (self.ln_grid - mean) ** 2, 0.0)))
        return LatentEstimate(
            quantile(0.5), sigma, quantile(0.025), quantile(0.975), self.updates, self.driven_m
        )

    def quadrature(self, n: int = 5, ahead_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """n equal-mass nodes of the posterior (m) and their weights (sum 1): the conditional
        median of each of n equal-probability slices; of the belief ``ahead_m`` (m) from the
        robot (:meth:`belief_at`)."""
        cdf = np.cumsum(self.belief_at(ahead_m))
        q = (np.arange(n) + 0.5) / n
        return np.exp(np.interp(q, cdf, self.ln_grid)), np.full(n, 1.0 / n)


@dataclass(frozen=True)
class LatentPrediction:
    """The model-based prediction at N poses: S_A mean over the posterior, P(drop-off), S_A
    given no drop-off (NaN where every node drops off) and the S_A spread (sd over nodes).

    A drop-off is what the label calls one: the physics' drop-off (it falls or slides) or an
    S_A above ``score_dropoff_above`` (the downforce criterion of eq. 1 saturates); with the
    alarm checks' physics, what the advice calls one (:attr:`LatentStage.check_physics`).
    """

    s_a: np.ndarray
    p_dropoff: np.ndarray
    s_a_no_drop: np.ndarray
    s_a_sd: np.ndarray


# S_A. The physics' spread over the latent posterior is 0 for about half the samples of the
# training walls (every hypothesis agrees), where it still misses by the model's own error
# (median 0.04, 90 % 0.13 with no drop-off predicted); where the posterior straddles a
# drop-off it misses by about twice its spread. This floor balances the two (on the
# training walls of configs/in_mission.yaml, seed 7: mean 90 % width 0.42 against 0.45 at 0.02).
PHYSICS_SCALE_FLOOR = 0.06


def felt_blend(physics_s_a, felt_s_a, weight: float) -> np.ndarray:
    """The predicted S_A ahead (N,): the physics' (N,) with ``weight`` of the wall's felt S_A
    (a scalar or (N,); NaN: nothing felt yet, the physics alone), ``latent.felt_weight``."""
    physics_s_a = np.asarray(physics_s_a, dtype=float)
    felt = np.broadcast_to(np.asarray(felt_s_a, dtype=float), physics_s_a.shape)
    return np.where(np.isfinite(felt), (1.0 - weight) * physics_s_a + weight * felt, physics_s_a)


def physics_scale(s_a_sd, floor: float = PHYSICS_SCALE_FLOOR) -> np.ndarray:
    """The model-based predictor's own scale (N,) for its normalised intervals: its S_A spread
    over the latent posterior (``LatentPrediction.s_a_sd``), floored at ``floor``."""
    return np.maximum(np.asarray(s_a_sd, dtype=float), floor)


def prior_scale_floor(prior: dict | None) -> float:
    """The scale floor a calibration prior was recorded with (:data:`PHYSICS_SCALE_FLOOR`
    without a prior): its scales and this wall's must be floored alike."""
    return PHYSICS_SCALE_FLOOR if prior is None else float(prior["scale_floor"])


def physics_calibration(config, prior: dict | None = None):
    """The online intervals of the model-based predictor (``calibration`` section, at
    ``model.confidence_level``): MAPIE's ACI on residuals normalised by its own scale, warm
    from ``prior`` (the training walls' pairs a model file carries, ``physics_calibration_prior``
    in its metadata) or after ``calibration.warmup_pairs`` pairs of this wall; None when the
    calibration is off. A prior too small for the level is left out, with a warning."""
    import warnings

    from travmap.adhesion.online import online_calibration, pairs_needed, usable_prior_pairs

    pairs = None if prior is None else (prior["predicted"], prior["measured"], prior["scale"])
    needed = pairs_needed(config.model.confidence_level)
    usable = 0 if pairs is None else int(usable_prior_pairs(pairs).sum())
    if pairs is not None and usable < needed:
        warnings.warn(
            f"the physics' calibration prior has {usable} usable pairs, too few for a "
            f"{config.model.confidence_level:.0%} interval (it needs {needed}): its intervals "
            "warm up on this wall",
            stacklevel=2,
        )
        pairs = None
    return online_calibration(config, normalised=True, prior=pairs)


def _physics_at_node(
    physics, prepared, poses, sq_sub_m: float, pool, threads: int, stall_unsafe: bool | None = None
):
    """(S_A, drop-off as the label defines it) at poses (N, 3) under one Sq_sub (m), the poses
    split over ``threads`` threads of ``pool`` (the compiled kernel releases the GIL); a stall
    counts as a drop-off where ``stall_unsafe`` says (None: ``physics.stall_unsafe``)."""
    chunks = np.array_split(poses, max(min(threads, len(poses)), 1))
    run = pool.map if len(chunks) > 1 else map
    results = list(run(lambda c: physics.at(prepared, c, sq_sub_m), chunks))
    physics.poses_evaluated += len(poses)  # counted here, on the calling thread
    s_a = np.concatenate([r.s_a for r in results])
    drop = np.concatenate([r.drop_off for r in results]) | (s_a > physics.dropoff_above)
    if physics.stall_unsafe if stall_unsafe is None else stall_unsafe:
        drop |= np.concatenate([r.flags["stalled"] for r in results])
    return s_a, drop


AHEAD_BAND_M = 0.05  # poses this close in distance from the robot share one diffused belief


def ahead_bands(ahead_m, n: int) -> list[tuple[float, np.ndarray]]:
    """Poses grouped by their distance from the robot (``ahead_m``: a scalar or (n,) m), each
    band's distance rounded to AHEAD_BAND_M: [(distance_m, pose indices)]."""
    d = np.broadcast_to(np.asarray(ahead_m, dtype=float), (n,))
    band = np.round(np.where(np.isfinite(d), np.maximum(d, 0.0), 0.0) / AHEAD_BAND_M).astype(int)
    return [(b * AHEAD_BAND_M, np.flatnonzero(band == b)) for b in np.unique(band)]


def predict_with_latent(
    physics: MapPhysics,
    prepared: PreparedWall,
    poses: np.ndarray,
    latent: LatentRoughnessFilter,
    n_nodes: int = 5,
    threads: int = 1,
    ahead_m=0.0,
) -> LatentPrediction:
    """The physics on the perceived window at poses (N, 3), the latent posterior propagated
    through it at ``n_nodes`` equal-mass nodes; the poses of one node split over ``threads``
    threads. ``ahead_m`` (a scalar or (N,), m): each pose's distance from the robot,
    whose belief is diffused by the latent's drift over it (:meth:`LatentRoughnessFilter.
    belief_at`): what is felt here says less about a place farther on. Poses whose seal
    leaves the window: NaN."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    n = len(poses)
    out = {k: np.full(n, np.nan) for k in ("s_a", "p_dropoff", "s_a_no_drop", "s_a_sd")}
    inside = physics.fits(prepared, poses)
    if not inside.any():
        return LatentPrediction(**out)
    with ThreadPoolExecutor(max(threads, 1)) as pool:
        for distance_m, band in ahead_bands(ahead_m, n):
            rows = band[inside[band]]
            if len(rows) == 0:
                continue
            nodes, weights = latent.quadrature(n_nodes, distance_m)
            s_a = np.empty((n_nodes, len(rows)))
            drop = np.empty_like(s_a)
            for k, s in enumerate(nodes):
                s_a[k], drop[k] = _physics_at_node(
                    physics, prepared, poses[rows], float(s), pool, threads
                )
            mean = weights @ s_a
            keep = (1.0 - drop) * weights[:, None]
            with np.errstate(invalid="ignore", divide="ignore"):
                no_drop = (keep * s_a).sum(axis=0) / keep.sum(axis=0)
            out["s_a"][rows] = mean
            out["p_dropoff"][rows] = weights @ drop
            out["s_a_no_drop"][rows] = no_drop
            out["s_a_sd"][rows] = np.sqrt(np.maximum(weights @ (s_a - mean) ** 2, 0.0))
    return LatentPrediction(**out)


def p_dropoff_with_latent(
    physics: MapPhysics,
    prepared: PreparedWall,
    poses: np.ndarray,
    latent: LatentRoughnessFilter,
    n_nodes: int = 5,
    threads: int = 1,
    ahead_m=0.0,
    stall_unsafe: bool | None = None,
) -> np.ndarray:
    """P(drop-off) alone (N,) of :func:`predict_with_latent`, with fewer physics calls.

    The drop-off is monotone in Sq_sub (a wider sub-grid gap only leaks more;
    ``tests/adhesion/test_latent.py`` checks it): a pose drops at every node from some node up,
    so P is the weight of that suffix and a search finds where it starts. A pose is asked at the
    largest node first (one that holds there holds everywhere: P = 0 from one physics call), then
    at the smallest (one that drops there drops everywhere: P = 1 from two), then by bisection
    in between: at most :func:`max_physics_calls` (n_nodes) calls a pose. ``ahead_m`` as in
    :func:`predict_with_latent`; ``stall_unsafe``: whether a stall counts (None: as
    ``physics.stall_unsafe`` says). Poses whose seal leaves the window: NaN.
    """
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    out = np.full(len(poses), np.nan)
    fits = physics.fits(prepared, poses)
    for distance_m, band in ahead_bands(ahead_m, len(poses)):
        rows = band[fits[band]]
        if len(rows):
            nodes, weights = latent.quadrature(n_nodes, distance_m)
            out[rows] = _p_dropoff_at_nodes(
                physics, prepared, poses[rows], nodes, weights, threads, stall_unsafe
            )
    return out


def max_physics_calls(n_nodes: int) -> int:
    """The most physics calls :func:`p_dropoff_with_latent` makes a pose with ``n_nodes`` nodes:
    the largest node, the smallest, then a bisection of the ``n_nodes - 2`` between."""
    return 1 if n_nodes <= 1 else 2 + math.ceil(math.log2(n_nodes - 1))


def _p_dropoff_at_nodes(
    physics, prepared, poses, nodes, weights, threads: int, stall_unsafe: bool | None = None
) -> np.ndarray:
    """P(drop-off) (N,) at poses (N, 3) that all fit the window, by the search of
    :func:`p_dropoff_with_latent` over the quadrature ``nodes`` (m) and ``weights``."""
    order = np.argsort(nodes, kind="stable")
    nodes, weights = nodes[order], weights[order]
    k, n = len(nodes), len(poses)
    # per pose: it holds at node index lo and drops at hi (lo = -1, hi = k: not yet asked)
    lo = np.full(n, -1)
    hi = np.full(n, k)
    with ThreadPoolExecutor(max(threads, 1)) as pool:

        def ask(rows: np.ndarray, at: np.ndarray) -> None:
            for j in np.unique(at):
                these = rows[at == j]
                _, drop = _physics_at_node(
                    physics, prepared, poses[these], float(nodes[j]), pool, threads, stall_unsafe
                )
                hi[these[drop]] = j
                lo[these[~drop]] = j

        ask(np.arange(n), np.full(n, k - 1))
        first = np.flatnonzero(hi == k - 1)
        if k > 1 and len(first):
            ask(first, np.zeros(len(first), dtype=int))
        while True:
            rows = np.flatnonzero((hi - lo > 1) & (lo >= 0) & (hi < k))
            if len(rows) == 0:
                break
            ask(rows, (lo[rows] + hi[rows]) // 2)
    tail = np.concatenate([np.cumsum(weights[::-1])[::-1], [0.0]])  # weight of nodes j..k-1
    return tail[hi]


WINDOW_MARGIN_M = 0.03  # beyond the seal's outer radius: the bilinear samples and the envelope


def latent_filter(latent) -> LatentRoughnessFilter:
    """The filter of a :class:`travmap.config.LatentConfig`."""
    return LatentRoughnessFilter(
        sq_sub_min_m=latent.sq_sub_min_m,
        sq_sub_max_m=latent.sq_sub_max_m,
        n_grid=latent.grid_nodes,
        physics_nodes=latent.physics_nodes,
        prior_median_m=latent.prior_median_m,
        prior_sigma_ln=latent.prior_sigma_ln,
        drift_sigma_ln_per_sqrt_m=latent.drift_sigma_ln_per_sqrt_m,
        flow_sigma_ln=latent.flow_sigma_ln,
        pressure_sigma_pa=latent.pressure_sigma_pa,
    )


ARRIVAL_RADIUS_M = 0.02  # a prediction ahead is paired once the seal's centre is this close
MAX_AWAITING = 64  # predictions ahead waiting for the seal (0.6 m at 5 cm spacing: 12)


class LatentStage:
    """The latent filter of one session or dataset run (config sections ``latent``, ``robot``,
    ``adhesion``, ``georeference``), fed with measurements at the smoothed pose.

    Per adhesion measurement that carries a pump flow: drive the filter by the distance the pose
    moved; every ``update_spacing_m`` take the map window under the seal and the route ahead,
    run the physics on it under the filter's hypotheses, fuse the reading, and predict
    P(drop-off) and S_A at ``predict_ahead_m`` along the route (:attr:`ahead`, for the log;
    with the checks' sampling, :attr:`check_physics`). The map is any object with
    ``read(layer, r0, r1, c0, c1)``, ``resolution_m`` and ``origin_m`` (an ElevationMap).
    """

    def __init__(self, config, threads: int = 1, physics_prior: dict | None = None):
        self.settings = config.latent
        self.threads = max(int(threads), 1)  # for the physics of the updates
        geo = Georeference.from_config(config.georeference)
        self.physics = MapPhysics(
            config.robot, config.adhesion, geo.inclination_rad, tuple(geo.downhill_direction_map)
        )
        # the alarm checks and the prediction ahead sample the seal as finely as the map
        # carries (their own sampling)
        check_params = config.adhesion.model_copy(
            update={
                "seal_line_spacing_m": config.latent.check_seal_line_spacing_m,
                "seal_radial_spacing_m": config.latent.check_seal_radial_spacing_m,
            }
        )
        # ... and judge what the advice avoids: where gravity alone holds the robot, neither a
        # saturated score nor a stall (stalled there, it stands), unless the config asks
        # (adhesion.score_dropoff_where_gravity_holds: the limit is then finite)
        advice_above = dropoff_score_limit(config.adhesion, geo.inclination_rad)
        self.check_physics = MapPhysics(
            config.robot, check_params, geo.inclination_rad, tuple(geo.downhill_direction_map),
            stall_unsafe=config.latent.check_stall and math.isfinite(advice_above),
            dropoff_above=advice_above,
        )  # fmt: skip
        self.filter = latent_filter(config.latent)
        self.check_window_cells = 0  # map cells prepared for the checks so far (the budget's)
        self.radius_m = config.robot.outer_seal_outer_radius_m
        self._last_pose: np.ndarray | None = None
        self._since_update_m = math.inf
        self.skipped_unknown = 0
        self.ahead: dict | None = None  # the latest physics prediction of the route ahead
        self._bias_sum = 0.0  # forgetting sums of (measured - physics) S_A under the seal
        self._bias_weight = 0.0
        self._felt_sum = 0.0  # ... and of the measured S_A itself
        # the prediction ahead's own residuals: each update's farthest prediction waits until
        # the seal gets there; what it measured then is the pair
        self.calibration = physics_calibration(config, physics_prior)
        self._scale_floor = prior_scale_floor(physics_prior)
        self._awaiting: list[tuple[np.ndarray, float, float]] = []  # (xy, S_A, scale)

    def _track_bias(self, measured, predicted: float) -> None:
        """What the physics on this map misses here: measured - predicted S_A under the seal,
        averaged with forgetting over ``bias_memory_m`` of driving."""
        try:
            measured = float(measured)
        except (TypeError, ValueError):
            return
        if not (math.isfinite(measured) and math.isfinite(predicted)):
            return
        keep = math.exp(-self.settings.update_spacing_m / self.settings.bias_memory_m)
        self._bias_sum = self._bias_sum * keep + (measured - predicted)
        self._felt_sum = self._felt_sum * keep + measured
        self._bias_weight = self._bias_weight * keep + 1.0

    @property
    def bias(self) -> float:
        """The physics' S_A bias on this wall so far, shrunk toward 0 by
        ``bias_prior_weight`` pseudo-measurements."""
        return self._bias_sum / (self._bias_weight + self.settings.bias_prior_weight)

    @property
    def felt_s_a(self) -> float:
        """The S_A the seal measured on this wall so far, averaged with the bias' forgetting
        over ``bias_memory_m`` of driving (at the latent's updates); NaN before any."""
        if self._bias_weight == 0.0:
            return math.nan
        return self._felt_sum / self._bias_weight

    def estimate(self) -> LatentEstimate:
        return self.filter.estimate()

    def shift_alarm(self) -> bool:
        """Whether the physics calibration's shift alarm is up: its predictions ahead have
        stopped matching what the seal measures there (False without that calibration)."""
        return self.calibration is not None and self.calibration.state().shift_alarm

    def distance_from_robot(self, xy_m: np.ndarray) -> np.ndarray:
        """(N,) distance (m) of points (N, 2) in M from the robot's pose at the latest
        measurement (0 before any): how far the latent felt there has to carry."""
        xy_m = np.atleast_2d(np.asarray(xy_m, dtype=float))
        if self._last_pose is None:
            return np.zeros(len(xy_m))
        return np.hypot(*(xy_m[:, :2] - self._last_pose[:2]).T)

    def on_measurement(
        self, data: dict, pose: np.ndarray, elevation_map, route, defer: bool = False
    ) -> bool:
        """One measurement (a message dict) at the smoothed pose (3,); True when it updated.
        ``defer``: drive the filter but leave a due update to a later measurement (the session
        defers it while the mapper's next frame brings a keyframe's ICP, so the two heavy steps
        do not fall into one frame step)."""
        if self._last_pose is not None:
            step = float(np.hypot(*(pose[:2] - self._last_pose[:2])))
            self.filter.drive(step)
            self._since_update_m += step
        self._last_pose = np.array(pose, dtype=float)
        self._pair_arrivals(pose, data.get("s_a"))
        reading = SealReading.from_measurement(data)
        if reading is None or self._since_update_m < self.settings.update_spacing_m or defer:
            return False
        poses = np.vstack([pose[None, :], self._poses_ahead(pose, route)])
        window = self.window(elevation_map, poses)
        if window is None or window[1][0] < self.settings.min_known_fraction:
            self.skipped_unknown += 1  # try again half a spacing on, not at every measurement
            self._since_update_m = self.settings.update_spacing_m / 2
            return False
        prepared, known = window
        nodes = self.physics.readings(prepared, pose, self.filter.nodes_m, self.threads)
        self.filter.update(reading, nodes)
        self._track_bias(data.get("s_a"), self.filter.expected(nodes.s_a))
        self._since_update_m = 0.0
        self._predict_ahead(prepared, poses[1:], known[1:])
        return True

    def _pair_arrivals(self, pose: np.ndarray, measured) -> None:
        """Pair the predictions ahead whose place the seal is now over (within
        :data:`ARRIVAL_RADIUS_M`) with the S_A it measures there."""
        if self.calibration is None or not self._awaiting:
            return
        try:
            measured = float(measured)
        except (TypeError, ValueError):
            return
        waiting = []
        for xy, predicted, scale in self._awaiting:
            if math.hypot(*(pose[:2] - xy)) <= ARRIVAL_RADIUS_M:
                self.calibration.observe(predicted, measured, scale)
            else:
                waiting.append((xy, predicted, scale))
        self._awaiting = waiting

    def _await(self, xy: np.ndarray, predicted: float, scale: float) -> None:
        if self.calibration is None or not math.isfinite(predicted):
            return
        # a detour leaves some places never driven: only the latest few wait
        self._awaiting = [*self._awaiting[-(MAX_AWAITING - 1) :], (xy.copy(), predicted, scale)]

    def _poses_ahead(self, pose: np.ndarray, route) -> np.ndarray:
        distances = np.asarray(self.settings.predict_ahead_m, dtype=float)
        if distances.size == 0:
            return np.zeros((0, 3))
        s0 = polyline.progress(route, pose[:2])
        xy, heading = polyline.points_at(route, s0 + distances)
        return np.column_stack([xy, heading])

    def _window_bounds(self, elevation_map, poses: np.ndarray):
        """The map cells (r0, r1, c0, c1) of the window over every pose's seal, and its corner
        (x, y) m in the map frame."""
        res = elevation_map.resolution_m
        half = self.radius_m + WINDOW_MARGIN_M
        lo = (poses[:, :2].min(axis=0) - half - np.asarray(elevation_map.origin_m)) / res
        hi = (poses[:, :2].max(axis=0) + half - np.asarray(elevation_map.origin_m)) / res
        c0, r0 = (int(v) for v in np.floor(lo))
        c1, r1 = (int(v) for v in np.ceil(hi))
        origin = (elevation_map.origin_m[0] + c0 * res, elevation_map.origin_m[1] + r0 * res)
        return (r0, r1, c0, c1), origin

    def window(self, elevation_map, poses: np.ndarray):
        """The prepared map window over every pose's seal, and each seal's known fraction."""
        res = elevation_map.resolution_m
        (r0, r1, c0, c1), origin = self._window_bounds(elevation_map, poses)
        heights = elevation_map.read("elevation", r0, r1, c0, c1).astype(np.float64)
        if not np.isfinite(heights).any():
            return None
        prepared, _ = self.physics.window(heights, res, origin)
        known = np.isfinite(heights)
        centres, index = np.unique(poses[:, :2], axis=0, return_inverse=True)
        fractions = np.array([self._known_fraction(known, origin, res, c) for c in centres])
        return prepared, fractions[index.ravel()]

    def _known_fraction(self, known: np.ndarray, origin, res: float, centre: np.ndarray) -> float:
        """The mapped fraction of the seal's disc at ``centre`` (x, y) m in a window's ``known``
        cells [row, col] (the window's corner ``origin`` (x, y) m, cells ``res`` m)."""
        col, row = (centre - np.asarray(origin)) / res
        reach = int(math.ceil(self.radius_m / res)) + 1
        r0, c0 = max(int(row) - reach, 0), max(int(col) - reach, 0)
        r1, c1 = (
            min(int(row) + reach + 1, known.shape[0]),
            min(int(col) + reach + 1, known.shape[1]),
        )
        y = (np.arange(r0, r1) + 0.5) * res + origin[1]
        x = (np.arange(c0, c1) + 0.5) * res + origin[0]
        disc = (x[None, :] - centre[0]) ** 2 + (y[:, None] - centre[1]) ** 2 <= self.radius_m**2
        return float(known[r0:r1, c0:c1][disc].mean()) if disc.any() else 0.0

    def check(
        self,
        elevation_map,
        poses: np.ndarray,
        n_nodes: int = 5,
        threads: int = 1,
        *,
        group: int = 1,
        max_poses: float | None = None,
        stall_unsafe: bool | None = None,
    ) -> np.ndarray:
        """P(drop-off) (N,) of the physics on the map under each pose (N, 3) with the posterior
        as it is now (the prior before anything is felt), diffused by each pose's distance from
        the robot (:meth:`LatentRoughnessFilter.belief_at`), on ``threads`` threads: a second
        opinion on cells the map model flags, with the checks' seal sampling
        (:attr:`check_physics`). NaN where less than ``min_known_fraction`` of a seal's disc is
        mapped.

        ``max_poses``: the poses are taken in groups of ``group`` (a cell's headings), in order,
        while the physics poses this call evaluates stay within ``max_poses`` even if every pose
        of the next group needed :func:`max_physics_calls`; the first group always. Returns the
        answers of the groups taken (the first ``len(result)`` poses). The map window prepared
        for them is counted in :attr:`check_window_cells`. ``stall_unsafe``: whether a stall
        counts as unsafe (None: as ``latent.check_stall`` says)."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        if group < 1 or len(poses) % group:
            raise ValueError(f"group: {len(poses)} poses do not split into groups of {group}")
        window = self.window(elevation_map, poses)
        if window is None:
            return np.full(len(poses), np.nan)
        prepared, known = window
        self.check_window_cells += prepared.surface_m.size
        ahead_m = self.distance_from_robot(poses)
        groups = len(poses) // group
        worst = group * max_physics_calls(n_nodes)  # physics poses of one group at most
        p = np.full(len(poses), np.nan)
        taken, start = 0, self.check_physics.poses_evaluated
        while taken < groups:
            spent = self.check_physics.poses_evaluated - start
            fit = groups if max_poses is None else int((max_poses - spent) // worst)
            if fit < 1 and taken > 0:
                break
            rows = slice(taken * group, (taken + max(fit, 1)) * group)
            p[rows] = p_dropoff_with_latent(
                self.check_physics, prepared, poses[rows], self.filter, n_nodes, threads,
                ahead_m=ahead_m[rows], stall_unsafe=stall_unsafe,
            )  # fmt: skip
            taken = min(taken + max(fit, 1), groups)
        p = np.where(known >= self.settings.min_known_fraction, p, np.nan)
        return p[: taken * group]

    def check_window_size(self, elevation_map, poses: np.ndarray) -> int:
        """Cells of the map window :meth:`check` prepares for ``poses`` (N, 3) (0 for none)."""
        if len(poses) == 0:
            return 0
        (r0, r1, c0, c1), _ = self._window_bounds(elevation_map, np.asarray(poses, dtype=float))
        return max(r1 - r0, 0) * max(c1 - c0, 0)

    def _predict_ahead(self, prepared, poses: np.ndarray, known: np.ndarray) -> None:
        if len(poses) == 0:
            return
        usable = known >= self.settings.min_known_fraction
        prediction = predict_with_latent(
            self.check_physics,
            prepared,
            poses,
            self.filter,
            threads=self.threads,
            ahead_m=self.distance_from_robot(poses),
        )
        p = np.where(usable, prediction.p_dropoff, np.nan)
        s = np.where(usable, np.clip(prediction.s_a_no_drop + self.bias, 0.0, 1.0), np.nan)
        mean = np.where(
            usable, felt_blend(prediction.s_a, self.felt_s_a, self.settings.felt_weight), np.nan
        )
        scale = physics_scale(prediction.s_a_sd, self._scale_floor)
        interval = None if self.calibration is None else self.calibration.interval(mean, scale)
        lo, hi = (np.full(len(poses), np.nan),) * 2 if interval is None else interval
        farthest = int(np.argmax(self.settings.predict_ahead_m))
        self._await(poses[farthest, :2], float(mean[farthest]), float(scale[farthest]))

        def listed(values):
            return [None if not math.isfinite(v) else float(v) for v in values]

        self.ahead = {
            "ahead_m": list(self.settings.predict_ahead_m),
            "physics_p_dropoff": listed(p),
            "physics_s_a_no_drop": listed(s),
            "physics_s_a": listed(mean),
            "physics_s_a_lo": listed(lo),
            "physics_s_a_hi": listed(hi),
        }
        if self.calibration is not None:
            state = self.calibration.state()
            bound = state.miss_rate_lower_bound  # NaN: no prior (a martingale alarm) or no pair
            self.ahead["physics_miss_rate_lower_bound"] = None if math.isnan(bound) else bound
            self.ahead["physics_shift_alarm"] = state.shift_alarm
