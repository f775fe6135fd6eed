"""The probabilistic elevation map of the wall: named layers, per-cell Kalman fusion, gating, interpolation.

The map lives in the wall frame M (DESIGN.md section 3): x along the wall, y up
it, heights z toward the robot. Grids are indexed [row, col] = [iy, ix]; cell
(iy, ix) has its centre at origin + ((ix + 0.5) res, (iy + 0.5) res). An
unobserved cell has NaN elevation and infinite variance: unknown, never zero.

Layers (by name, never by index): ``elevation`` (m), ``variance`` (m^2),
``shape_variance`` (m^2: the part a levelled region sees, the sensor noise without the pose
error that moves a frame's cells together, floored at the camera's cell sigma floor),
``count`` (frames fused), ``last_update`` (s), ``interpolated`` (bool), ``censored`` (bool: a
camera ray passed below what the cell's points said, so its height is that upper bound).

Fusion of one frame (specs/mapping.md section 2):

1. per cell, the frame's points are combined by inverse sensor variance:
   h_f = sum(h_i / s_i^2) / sum(1 / s_i^2), s_f^2 = 1 / sum(1 / s_i^2);
   plus subcell_variance_gain times the points' spread in the cell beyond what
   their noise explains (a cell across a step or an edge mixes heights);
2. the pose uncertainty is added once per cell (all points of a frame share
   the pose error): s_f^2 += J S J^T, J = e_z^T [-R [p_B]x, R] for a right
   perturbation T Exp(xi), xi = (omega, rho): a Lie-group Jacobian, finite on
   a vertical wall and a ceiling (no Euler angles, no tan(pitch));
3. the cell update: h <- (s_f^2 h + s^2 h_f) / (s^2 + s_f^2),
   s^2 <- s^2 s_f^2 / (s^2 + s_f^2); an empty or interpolated cell takes h_f, s_f^2;
   The variance never falls below cell_sigma_floor_m^2: the irreducible error of
   a cell's mean, since a frame's points do not sample the cell uniformly and
   the same surface detail repeats in every frame (it does not average out).
   That error is common to the cell's frames, so it cancels in the innovation
   h_f - h: the gain uses the filter's own variance (the internal layer
   ``fusion_variance``), the floor only what the map reports (``variance``);
   otherwise a noisy far camera keeps a floored cell's gain high and overwrites
   what a near camera measured;
4. the gate: d = |h_f - h| / sqrt(s^2 + s_f^2). When d > gate, the cell keeps
   its value, its variance grows by gate_inflation (h_f - h)^2, and after
   gate_reset_frames consecutive disagreeing frames it is re-initialised.

Occluded cells (behind bumps, matching holes) between measured cells of the
same frame are filled by linear interpolation along the rows and the columns
of the frame's footprint, across gaps up to interpolation_max_gap_m, flagged
``interpolated``, with variance s^2 = s_neighbours^2 + (g Sdq_local d)^2.

Occlusion as a bound (a camera's ``occlusion_bound``): a camera sees a bug hole's rim and upper side, never
its bottom, so the points in a cell over a deep narrow defect sit above the cell's mean. A ray
that passed over the cell on its way to a hit beyond says the wall there is below the ray. A
known cell more than occlusion_bound_sigma sigmas above such a ray takes the ray's height, is
flagged ``censored``, and its variance grows by (occlusion_bound_gain * excess)^2.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from travmap.errors import TravmapError
from travmap.frames import cells_of
from travmap.mapping import fusion
from travmap.mapping.alignment import FrameAlignment, align_to_map, height_gradient
from travmap.mapping.fusion import pose_height_variances

LAYER_NAMES = (
    "elevation",
    "variance",
    "shape_variance",
    "count",
    "last_update",
    "interpolated",
    "censored",
)
# Every stored layer (the public ones and the gate's counter) with its dtype and its "unknown" value.
STORED_LAYERS = {
    "elevation": (np.float64, np.nan),
    "variance": (np.float64, np.inf),
    "shape_variance": (np.float32, np.inf),
    "count": (np.uint16, 0),
    "last_update": (np.float32, np.nan),
    "interpolated": (np.bool_, False),
    "censored": (np.bool_, False),
    "disagree": (np.uint8, 0),
    "fusion_variance": (np.float32, np.inf),
    "shape_floor_sigma": (np.float32, 0.0),
}
INTERNAL_LAYERS = ("disagree", "fusion_variance", "shape_floor_sigma")
# What a map file saved before a layer existed loads it from (the map being loaded -> array).
LOAD_FALLBACKS = {
    "shape_variance": lambda m: m.variance,
    "censored": lambda m: np.zeros(m.shape, dtype=bool),
    "fusion_variance": lambda m: m.variance,
    "shape_floor_sigma": lambda m: np.zeros(m.shape),
}
MAP_FORMAT = "travmap-elevation-map"
MAP_FORMAT_VERSION = 1


@dataclass
class FuseStats:
    """What one fusion did."""

    points_in: int = 0
    points_used: int = 0
    cells_updated: int = 0
    cells_gated: int = 0
    cells_reset: int = 0
    cells_interpolated: int = 0
    cells_censored: int = 0  # cells a ray of this frame bounded from above
    alignment: FrameAlignment | None = None  # the fine-scale correction applied, if any
    alignment_rejected: str | None = None  # why a solved correction was not applied
    ignored: str | None = None  # why the frame was ignored, if it was
    window: tuple[int, int, int, int] = (
        0,
        0,
        0,
        0,
    )  # rows [r0, r1) x cols [c0, c1) the frame touched


@dataclass(frozen=True)
class FrameView:
    """How the camera of a frame saw the wall, beyond its points: its centre in M (3,) (m),
    whether to align the frame to the map first, whether its rays bound the cells they pass
    over (needs the centre), its own cell sigma floor (m; None: the map's
    ``cell_sigma_floor_m``), how many neighbouring points share one error
    (``correlated_points``, >= 1; a stereo matcher's window: see :func:`fusion.frame_cells`),
    and a stereo matcher's error per cell that repeats from frame to frame
    (``repeating_sigma_m``, m; added to the floor in quadrature: it does not average out)."""

    origin_m: np.ndarray | None = None
    align: bool = False
    occlusion_bound: bool = False
    cell_sigma_floor_m: float | None = None
    correlated_points: float = 1.0
    repeating_sigma_m: float = 0.0

    def __post_init__(self):
        if self.occlusion_bound and self.origin_m is None:
            raise ValueError("FrameView: occlusion_bound needs the camera centre origin_m")
        if not self.correlated_points >= 1.0:
            raise ValueError(
                f"FrameView: correlated_points must be >= 1, got {self.correlated_points}"
            )


@dataclass
class _FrameCells:
    """One frame's cells on the map: the window's first row and column, its shape, the cells' flat
    window indices, map rows and columns, heights h_f (m) and sensor variances (m^2)."""

    r0: int
    c0: int
    window_shape: tuple[int, int]
    cells: np.ndarray
    rows: np.ndarray
    cols: np.ndarray
    h_f: np.ndarray
    var_f: np.ndarray

    def on_window(self, values: np.ndarray) -> np.ndarray:
        """Per-cell ``values`` (N,) laid out on the frame's window, NaN where it has no cell."""
        out = np.full(self.window_shape, np.nan)
        out[self.rows - self.r0, self.cols - self.c0] = values
        return out


def frame_slopes(frame: _FrameCells, resolution_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The surface gradient (g_x, g_y) (m/m) at a frame's cells, from the frame's own heights by
    central differences, each component shrunk by the noise of the difference: its square
    becomes max(g^2 - var(g), 0) with var(g) = (var_f before + var_f after) / (2 res)^2, so a
    noisy frame on a flat wall carries no slope. 0 where a neighbour is missing."""
    rr, cc = frame.rows - frame.r0, frame.cols - frame.c0
    own, var = frame.on_window(frame.h_f), frame.on_window(frame.var_f)
    noise_x, noise_y = np.full(own.shape, np.nan), np.full(own.shape, np.nan)
    noise_x[:, 1:-1] = var[:, 2:] + var[:, :-2]
    noise_y[1:-1, :] = var[2:, :] + var[:-2, :]
    slopes = []
    for g, noise in zip(height_gradient(own, resolution_m), (noise_x, noise_y), strict=True):
        g, noise = g[rr, cc], noise[rr, cc] / (2 * resolution_m) ** 2
        g2 = np.where(np.isfinite(g), np.maximum(g**2 - noise, 0.0), 0.0)
        slopes.append(np.where(np.isfinite(g), np.sign(g), 0.0) * np.sqrt(g2))
    return slopes[0], slopes[1]


@dataclass
class MapParams:
    """Fusion parameters (the defaults of :class:`travmap.config.MapConfig`)."""

    gate_sigma: float = 3.0
    gate_reset_frames: int = 3
    gate_inflation: float = 0.1
    process_noise_m2_per_s: float = 0.0
    interpolation_max_gap_m: float = 0.05
    interpolation_variance_gain: float = 1.0
    cell_sigma_floor_m: float = 0.0
    subcell_variance_gain: float = 0.0
    pose_floor_gain: float = 0.0
    pose_slope_variance: bool = False
    alignment_min_cells: int = 200
    alignment_shift_prior_m: float = 0.002
    alignment_max_correction_m: float = 0.005
    occlusion_bound_sigma: float = 3.0
    occlusion_bound_gain: float = 1.0
    occlusion_bound_max_rise_m: float = 0.03
    occlusion_bound_ray_step: int = 4

    @classmethod
    def from_config(cls, map_config) -> MapParams:
        return cls(
            gate_sigma=map_config.gate_sigma,
            gate_reset_frames=map_config.gate_reset_frames,
            gate_inflation=map_config.gate_inflation,
            process_noise_m2_per_s=map_config.process_noise_m2_per_s,
            interpolation_max_gap_m=map_config.interpolation_max_gap_m,
            interpolation_variance_gain=map_config.interpolation_variance_gain,
            cell_sigma_floor_m=map_config.cell_sigma_floor_m,
            subcell_variance_gain=map_config.subcell_variance_gain,
            pose_floor_gain=map_config.pose_floor_gain,
            pose_slope_variance=map_config.pose_slope_variance,
            alignment_min_cells=map_config.alignment_min_cells,
            alignment_shift_prior_m=map_config.alignment_shift_prior_m,
            alignment_max_correction_m=map_config.alignment_max_correction_m,
            occlusion_bound_sigma=map_config.occlusion_bound_sigma,
            occlusion_bound_gain=map_config.occlusion_bound_gain,
            occlusion_bound_max_rise_m=map_config.occlusion_bound_max_rise_m,
            occlusion_bound_ray_step=map_config.occlusion_bound_ray_step,
        )


@dataclass
class ElevationMap:
    """A georeferenced elevation map with named layers; see the module docstring."""

    resolution_m: float
    shape: tuple[int, int]
    origin_m: tuple[float, float]
    params: MapParams = field(default_factory=MapParams)
    crs: str | None = None
    T_geo_map: np.ndarray | None = None
    elevation: np.ndarray = field(init=False)
    variance: np.ndarray = field(init=False)
    shape_variance: np.ndarray = field(init=False)
    count: np.ndarray = field(init=False)
    last_update: np.ndarray = field(init=False)
    interpolated: np.ndarray = field(init=False)
    censored: np.ndarray = field(init=False)
    warnings: dict[str, int] = field(default_factory=dict)

    def __post_init__(self):
        if not (self.resolution_m > 0 and math.isfinite(self.resolution_m)):
            raise ValueError(f"resolution_m must be positive, got {self.resolution_m}")
        ny, nx = self.shape
        if ny < 1 or nx < 1:
            raise ValueError(f"shape must be positive, got {self.shape}")
        if self.T_geo_map is not None:
            self.T_geo_map = np.asarray(self.T_geo_map, dtype=float)
        self._allocate()

    def _allocate(self) -> None:
        """The whole map as one array per layer (a tiled map keeps tiles instead)."""
        for name, (dtype, fill) in STORED_LAYERS.items():
            setattr(self, _attribute(name), np.full(self.shape, fill, dtype=dtype))

    @classmethod
    def from_config(cls, config, **extra) -> ElevationMap:
        """The map a :class:`travmap.config.Config` describes (map section and georeference);
        ``extra``: the settings of a subclass."""
        m = config.map
        return cls(
            m.resolution_m,
            m.shape,
            tuple(m.origin_m),
            MapParams.from_config(m),
            config.georeference.crs,
            config.georeference.transform,
            **extra,
        )

    # ------------------------------------------------------------------ geometry

    @property
    def size_m(self) -> tuple[float, float]:
        return (self.shape[1] * self.resolution_m, self.shape[0] * self.resolution_m)

    def layer(self, name: str) -> np.ndarray:
        """A layer by name (see :data:`LAYER_NAMES`)."""
        if name not in LAYER_NAMES:
            raise KeyError(f"no layer {name!r}; layers: {', '.join(LAYER_NAMES)}")
        return getattr(self, name)

    @property
    def known(self) -> np.ndarray:
        """Cells with a finite elevation (measured or interpolated)."""
        return np.isfinite(self.elevation)

    def cell_centers(self, cells: np.ndarray) -> np.ndarray:
        """Map-frame (x, y) of cell centres, cells (N, 2) as [row, col] -> (N, 2)."""
        cells = np.asarray(cells)
        return np.stack(
            [
                self.origin_m[0] + (cells[:, 1] + 0.5) * self.resolution_m,
                self.origin_m[1] + (cells[:, 0] + 0.5) * self.resolution_m,
            ],
            axis=1,
        )

    def cells_of(self, xy_m: np.ndarray) -> np.ndarray:
        """[row, col] (N, 2) of the cells containing map points (N, 2); may lie outside the map."""
        return cells_of(xy_m, self.origin_m, self.resolution_m)

    def to_global(self, cells: np.ndarray) -> np.ndarray:
        """Global CRS coordinates (N, 3) of cells (N, 2) [row, col], at their elevation (0 where unknown)."""
        if self.T_geo_map is None:
            raise TravmapError("this map has no georeference (crs / T_geo_map)")
        cells = np.asarray(cells, dtype=np.int64)
        xy = self.cell_centers(cells)
        z = np.nan_to_num(self.elevation[cells[:, 0], cells[:, 1]], nan=0.0)
        points = np.column_stack([xy, z])
        return points @ self.T_geo_map[:3, :3].T + self.T_geo_map[:3, 3]

    # ------------------------------------------------------------------ windows

    def window(self, r0: int, r1: int, c0: int, c1: int) -> dict[str, np.ndarray]:
        """Writable arrays of every stored layer over rows [r0, r1) x cols [c0, c1) (in bounds).

        Here they are views; a tiled map hands out copies, so pass them back with
        :meth:`store_window` after changing them.
        """
        return {name: getattr(self, _attribute(name))[r0:r1, c0:c1] for name in STORED_LAYERS}

    def store_window(self, r0: int, c0: int, layers: dict[str, np.ndarray]) -> None:
        """Write back what :meth:`window` gave (nothing to do for views)."""

    def read(self, name: str, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        """One layer over rows [r0, r1) x cols [c0, c1); cells outside the map read as unknown."""
        dtype, fill = STORED_LAYERS[name]
        out = np.full((r1 - r0, c1 - c0), fill, dtype=dtype)
        a0, a1 = max(r0, 0), min(r1, self.shape[0])
        b0, b1 = max(c0, 0), min(c1, self.shape[1])
        if a0 < a1 and b0 < b1:
            out[a0 - r0 : a1 - r0, b0 - c0 : b1 - c0] = self.window(a0, a1, b0, b1)[name]
        return out

    def known_cells(self) -> int:
        """Cells with a finite elevation (measured or interpolated)."""
        return int(np.isfinite(self.elevation).sum())

    def overview(self, name: str, max_cells: int = 4_000_000) -> tuple[np.ndarray, int]:
        """(every step-th cell of a layer in both directions, step): a bounded-size picture of the
        map for figures and log snapshots (step 1 when the map has at most max_cells cells)."""
        ny, nx = self.shape
        step = max(1, math.ceil(math.sqrt(ny * nx / max_cells)))
        if step == 1:
            return self.read(name, 0, ny, 0, nx), 1
        strip = max(step, (256 // step) * step)
        parts = [
            self.read(name, r, min(r + strip, ny), 0, nx)[::step, ::step]
            for r in range(0, ny, strip)
        ]
        return np.vstack(parts), step

    def blank_window(self, r0: int, r1: int, c0: int, c1: int) -> ElevationMap:
        """An empty dense map over rows [r0, r1) x cols [c0, c1) of this one: same cells, same
        parameters (re-fusion builds a window afresh in it, then :meth:`replace_window`)."""
        res = self.resolution_m
        origin = (self.origin_m[0] + c0 * res, self.origin_m[1] + r0 * res)
        return ElevationMap(res, (r1 - r0, c1 - c0), origin, self.params)

    def replace_window(
        self, r0: int, c0: int, source: ElevationMap, keep_unknown: bool = False
    ) -> None:
        """Every stored layer of ``source`` (a :meth:`blank_window` filled since) replaces this
        map's cells from row r0, col c0 on; with ``keep_unknown``, only the cells ``source``
        knows (the others keep what this map has)."""
        r1, c1 = r0 + source.shape[0], c0 + source.shape[1]
        layers = self.window(r0, r1, c0, c1)
        fresh = source.window(0, source.shape[0], 0, source.shape[1])
        take = np.isfinite(fresh["elevation"]) if keep_unknown else slice(None)
        for name in STORED_LAYERS:
            layers[name][take] = fresh[name][take]
        self.store_window(r0, c0, layers)

    # ------------------------------------------------------------------ fusion

    def _warn(self, key: str, message: str) -> None:
        self.warnings[key] = self.warnings.get(key, 0) + 1
        warnings.warn(message, stacklevel=3)

    def fuse_points(
        self,
        points_map: np.ndarray,
        sensor_variance_m2: np.ndarray,
        T_map_body: np.ndarray,
        pose_covariance: np.ndarray | None,
        time_s: float,
        interpolate: bool = True,
        view: FrameView = FrameView(),
    ) -> FuseStats:
        """Fuse one frame's points (N, 3) in M with their sensor height variances (N,) (m^2).

        T_map_body: the pose the points were projected with; pose_covariance: its
        6x6 covariance on the tangent space (omega, rho), right perturbation (as
        gtsam's Pose3 marginals), or None for a perfectly known pose. A frame
        with no finite point is ignored with a counted warning (map unchanged).
        view: the camera's part (:class:`FrameView`): with ``view.align`` the frame is first
        aligned to the map's measured cells it overlaps (:mod:`travmap.mapping.alignment`;
        ``stats.alignment`` says what was applied); with ``view.occlusion_bound``, the rays from
        ``view.origin_m`` to the points bound the cells they passed over (module docstring).
        """
        points = np.asarray(points_map, dtype=np.float64)
        var = np.asarray(sensor_variance_m2, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points_map must have shape (N, 3), got {points.shape}")
        if var.shape != (points.shape[0],):
            raise ValueError(
                f"sensor_variance_m2 must have shape ({points.shape[0]},), got {var.shape}"
            )
        stats = FuseStats(points_in=points.shape[0])
        stats.ignored = self._frame_fault(points, var, T_map_body, pose_covariance, time_s)
        if stats.ignored is not None:
            return stats
        # 1. per cell, inverse-variance combination
        frame = self._frame_cells(points, var, stats, view.correlated_points)
        if frame is None:
            return stats
        if view.align:  # 1b. fine-scale alignment to the map
            frame, points = self._align(points, var, frame, stats, view.correlated_points)
        var_f, floor, shape_floor = self._with_pose_variance(
            frame, T_map_body, pose_covariance, view
        )
        w = self.window(*stats.window)  # 2. above; 3.-4. the gated update:
        self._update_cells(w, frame, var_f, floor, shape_floor, float(time_s), stats)
        if interpolate and self.params.interpolation_max_gap_m > 0:
            stats.cells_interpolated = self._interpolate(w, frame)
        if view.occlusion_bound:
            origin = np.asarray(view.origin_m, dtype=np.float64).reshape(1, 3)
            if stats.alignment is not None:  # the rays of the aligned frame
                origin = stats.alignment.apply(origin)
            stats.cells_censored = self._bound_by_rays(w, frame, points, var, origin[0])
        self.store_window(stats.window[0], stats.window[2], w)
        return stats

    def _frame_fault(self, points, var, T_map_body, pose_covariance, time_s) -> str | None:
        """Why a frame cannot be fused (counted, with a warning), or None."""
        if not math.isfinite(time_s):
            self._warn("bad_time", f"frame at time {time_s} ignored: time is not finite")
            return "time"
        if not fusion.any_valid(points, var):
            self._warn(
                "empty_frame", "frame ignored: no finite point (empty, all-NaN or inf frame)"
            )
            return "empty"
        if not (
            np.all(np.isfinite(T_map_body))
            and (pose_covariance is None or np.all(np.isfinite(pose_covariance)))
        ):
            self._warn("bad_pose", "frame ignored: its pose or pose covariance is not finite")
            return "pose"
        return None

    def _frame_cells(
        self, points, var, stats: FuseStats, correlated_points: float = 1.0
    ) -> _FrameCells | None:
        """Step 1: the frame's per-cell heights h_f and sensor variances (one compiled pass); sets
        the stats' window and points used; None when no point falls on the map."""
        r0, c0, sum_w, sum_wh, sum_wh2, n_pts, used = fusion.accumulate(
            points, var, self.origin_m[0], self.origin_m[1], self.resolution_m, *self.shape
        )
        if used == 0:
            stats.ignored = "outside"
            return None
        stats.points_used = int(used)
        r0, c0 = int(r0), int(c0)
        stats.window = (r0, r0 + sum_w.shape[0], c0, c0 + sum_w.shape[1])
        cells, rows, cols, h_f, var_f = fusion.frame_cells(
            sum_w, sum_wh, sum_wh2, n_pts, r0, c0, self.params.subcell_variance_gain,
            float(correlated_points),
        )  # fmt: skip
        return _FrameCells(r0, c0, sum_w.shape, cells, rows, cols, h_f, var_f)

    def _align(
        self, points, var, frame: _FrameCells, stats: FuseStats, correlated_points: float = 1.0
    ):
        """Step 1b: the frame's cells and points after aligning them to the map's measured cells
        (two Gauss-Newton steps); the unaligned ones when too few overlap or the correction
        exceeds alignment_max_correction_m (counted in ``stats.alignment_rejected``)."""
        p, res = self.params, self.resolution_m
        original = (frame, stats.window, stats.points_used)
        total: FrameAlignment | None = None
        moved = points
        for _ in range(2):
            w = self.window(*stats.window)
            usable = np.isfinite(w["elevation"]) & ~w["interpolated"] & np.isfinite(w["variance"])
            rr, cc = frame.rows - frame.r0, frame.cols - frame.c0
            # the gradient of the frame's own heights: of the two, the less noisy one where a
            # near camera aligns to what a far camera mapped
            gx, gy = height_gradient(frame.on_window(frame.h_f), res)
            seen = usable[rr, cc]
            step = align_to_map(
                self.origin_m[0] + (frame.cols + 0.5) * res,
                self.origin_m[1] + (frame.rows + 0.5) * res,
                frame.h_f,
                frame.var_f,
                np.where(seen, w["elevation"][rr, cc], np.nan),
                np.where(seen, w["variance"][rr, cc], np.nan),
                gx[rr, cc],
                gy[rr, cc],
                p.alignment_shift_prior_m,
                p.alignment_min_cells,
            )
            if step is None:
                break
            total = step if total is None else total.then(step)
            moved = step.apply(moved)
            aligned = self._frame_cells(moved, var, stats, correlated_points)
            if aligned is None:  # the correction moved every point off the map
                stats.ignored, total = None, None
                break
            frame = aligned
        if total is None:
            frame, stats.window, stats.points_used = original
            return frame, points
        half_extent = 0.5 * res * max(frame.window_shape)
        if total.largest_correction_m(half_extent) > p.alignment_max_correction_m:
            stats.alignment_rejected = (
                f"correction {1e3 * total.largest_correction_m(half_extent):.1f} mm > "
                f"{1e3 * p.alignment_max_correction_m:.1f} mm"
            )
            frame, stats.window, stats.points_used = original
            return frame, points
        stats.alignment = total
        return frame, moved

    def _with_pose_variance(self, frame: _FrameCells, T_map_body, pose_covariance, view):
        """Step 2: the pose part, once per cell at its centre and frame height; returns the cells'
        measurement variances, the variance floor each cell keeps (m^2) and the floor of its shape
        sigma (m), both (N,). With ``pose_slope_variance`` the pose error's motion along a sloped
        surface (:func:`pose_height_variances`) enters both floors: it is common to the frames a
        cell is seen in (the smoother's error drifts slowly), so it does not average down, and a
        levelled region still sees it."""
        sigma_floor = view.cell_sigma_floor_m
        if sigma_floor is None:
            sigma_floor = self.params.cell_sigma_floor_m
        sigma_floor = math.hypot(sigma_floor, view.repeating_sigma_m)
        floor = np.full(frame.h_f.shape, sigma_floor**2)
        if pose_covariance is None:
            return frame.var_f, floor, np.sqrt(floor)
        res = self.resolution_m
        centres = np.column_stack(
            [
                self.origin_m[0] + (frame.cols + 0.5) * res,
                self.origin_m[1] + (frame.rows + 0.5) * res,
                frame.h_f,
            ]
        )
        grad_x = grad_y = None
        if self.params.pose_slope_variance:
            grad_x, grad_y = frame_slopes(frame, res)
        pose_var, slope_var = pose_height_variances(
            centres, T_map_body, pose_covariance, grad_x, grad_y
        )
        floor += slope_var
        shape_floor = np.sqrt(floor)
        # Consecutive frames share nearly the same pose error, so its part must not average
        # down with the number of frames: the cell keeps at least this share of it.
        pose_floor = np.maximum(floor, self.params.pose_floor_gain * pose_var)
        return frame.var_f + pose_var, pose_floor, shape_floor

    def _update_cells(self, w, frame: _FrameCells, var_f, floor, shape_floor, time_s, stats):
        """Steps 3-4: the gated Kalman update of the frame's cells on the window's layers."""
        p = self.params
        gated, reset = fusion.kalman_update(
            w["elevation"],
            w["variance"],
            w["count"],
            w["last_update"],
            w["interpolated"],
            w["disagree"],
            w["fusion_variance"],
            w["shape_variance"],
            w["shape_floor_sigma"],
            frame.rows - frame.r0,
            frame.cols - frame.c0,
            frame.h_f,
            var_f,
            frame.var_f,
            time_s,
            p.gate_sigma,
            p.gate_reset_frames,
            p.gate_inflation,
            p.process_noise_m2_per_s,
            floor,
            shape_floor,
        )
        stats.cells_updated = int(frame.cells.size)
        stats.cells_gated, stats.cells_reset = int(gated), int(reset)

    def _interpolate(self, w, frame: _FrameCells) -> int:
        """Occluded cells between the frame's measured cells, on the window; returns their count."""
        seen = np.zeros(frame.window_shape, dtype=bool)
        seen.ravel()[frame.cells] = True
        return int(
            fusion.interpolate_window(
                w["elevation"],
                w["variance"],
                w["interpolated"],
                w["fusion_variance"],
                w["shape_variance"],
                seen,
                0,
                0,
                int(self.params.interpolation_max_gap_m / self.resolution_m),
                self.resolution_m,
                self.params.interpolation_variance_gain,
            )
        )

    def _bound_by_rays(self, w, frame: _FrameCells, points, var, camera_origin_m) -> int:
        """Step 5: the frame's rays bound the cells of its window they passed over."""
        p = self.params
        step = p.occlusion_bound_ray_step
        bound, bound_var = fusion.occlusion_bounds(
            np.ascontiguousarray(points[::step]),
            np.ascontiguousarray(var[::step]),
            np.ascontiguousarray(camera_origin_m, dtype=np.float64),
            self.origin_m[0] + frame.c0 * self.resolution_m,
            self.origin_m[1] + frame.r0 * self.resolution_m,
            self.resolution_m,
            w["elevation"],
            p.occlusion_bound_max_rise_m,
        )
        return int(
            fusion.apply_occlusion_bounds(
                w["elevation"],
                w["variance"],
                w["fusion_variance"],
                w["shape_variance"],
                w["censored"],
                bound,
                bound_var,
                p.occlusion_bound_sigma,
                p.occlusion_bound_gain,
            )
        )

    # ------------------------------------------------------------------ files

    def metadata(self) -> dict:
        return {
            "resolution_m": self.resolution_m,
            "shape": list(self.shape),
            "origin_m": list(self.origin_m),
            "crs": self.crs,
            "T_geo_map": None if self.T_geo_map is None else self.T_geo_map.tolist(),
            "params": self.params.__dict__,
            "warnings": self.warnings,
        }

    def save(self, path: str | Path) -> Path:
        """The native format: every layer and the georeference, lossless (.npz, written atomically)."""
        from travmap.io.files import save_npz

        arrays = {name: self.layer(name) for name in LAYER_NAMES}
        arrays.update({name: getattr(self, _attribute(name)) for name in INTERNAL_LAYERS})
        return save_npz(path, MAP_FORMAT, MAP_FORMAT_VERSION, self.metadata(), arrays)

    @classmethod
    def load(cls, path: str | Path) -> ElevationMap:
        from travmap.io.files import load_npz

        meta, data = load_npz(path, MAP_FORMAT, MAP_FORMAT_VERSION, "map file")
        m = cls(
            float(meta["resolution_m"]),
            tuple(meta["shape"]),
            tuple(meta["origin_m"]),
            MapParams(**meta["params"]),
            meta["crs"],
            None if meta["T_geo_map"] is None else np.asarray(meta["T_geo_map"]),
        )
        for name in STORED_LAYERS:  # in order: a fallback reads only layers loaded before it
            if name not in data and name not in LOAD_FALLBACKS:
                raise TravmapError(f"{path}: map file has no layer {name!r}")
            values = data[name] if name in data else LOAD_FALLBACKS[name](m)
            getattr(m, _attribute(name))[...] = values
        m.warnings = dict(meta.get("warnings", {}))
        return m

    def export_geotiff(self, path: str | Path) -> Path:
        """A GeoTIFF that GDAL reads: one band per layer (named), the CRS, NaN nodata for unknown cells.

        A floor or ceiling is a map-view raster in the configured CRS; a wall is
        a raster in its own plane, in the local engineering CRS of the map frame
        (see :mod:`travmap.io.raster`). T_geo_map and the resolution are in the
        tags either way; :meth:`export_las` places the map in 3-D.
        """
        from travmap.io.raster import write_layers_geotiff

        layers = geotiff_layers({name: self.layer(name) for name in LAYER_NAMES})
        return write_layers_geotiff(
            path, layers, self.resolution_m, self.origin_m, self.crs, self.T_geo_map
        )

    def export_las(self, path: str | Path) -> Path:
        """The known cells as a LAS/LAZ point cloud in the configured CRS (:mod:`travmap.io.pointcloud`)."""
        from travmap.io.pointcloud import write_map_las

        layers = {name: self.layer(name) for name in LAYER_NAMES}
        return write_map_las(
            path, [(0, 0, layers)], self.resolution_m, self.origin_m, self.crs, self.T_geo_map
        )


GEOTIFF_BANDS = ("elevation", "std", "count", "last_update", "interpolated")


def geotiff_layers(layers: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The GeoTIFF bands (:data:`GEOTIFF_BANDS`: float32, NaN where unknown) of a window of layers.

    layers: {name: (rows, cols) array} of every :data:`LAYER_NAMES` layer.
    """
    known = np.isfinite(layers["elevation"])
    out = {
        "elevation": layers["elevation"].astype(np.float32),
        "std": np.sqrt(layers["variance"]).astype(np.float32),
        "count": layers["count"].astype(np.float32),
        "last_update": layers["last_update"].astype(np.float32),
        "interpolated": layers["interpolated"].astype(np.float32),
    }
    out["std"][~np.isfinite(out["std"])] = np.nan
    for name in ("count", "last_update", "interpolated"):
        out[name][~known] = np.nan
    return out


def _attribute(layer: str) -> str:
    return f"_{layer}" if layer in INTERNAL_LAYERS else layer
