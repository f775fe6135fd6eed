"""The traversability grid planners query: an immutable, versioned snapshot of named layers.

Layers (all [row, col] = [iy, ix]; cell (iy, ix) centred at origin + ((ix + 0.5) res,
(iy + 0.5) res) in the map frame M):

- ``s_a``, ``s_a_lo``, ``s_a_hi``: predicted adhesion score and its interval;
- ``p_dropoff``: probability of a drop-off;
- ``cls``: :class:`travmap.adhesion.score.AdhesionClass` (int8; UNKNOWN where unknown);
- ``known``: bool; an unknown cell is NEVER traversable;
- ``cost``: the planner's cost per metre of a traversable cell, :func:`cell_cost` (NaN where not
  traversable);
- ``predicted_at_s``: session time the cell was last predicted (s; NaN where unknown).

A cell is the robot CENTRED there (its ring features integrate the whole seal), so the grid is
the configuration space of the robot's centre. A cell is *traversable* when it is known, not
classed drop-off, and its p_dropoff is at most the grid's ``p_dropoff_max``. Queries return numpy arrays
and never raise for points outside the grid: those are unknown. A
:class:`GridPublisher` swaps whole snapshots, so a reader never sees a mix of two.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import numpy as np

from travmap.adhesion.score import AdhesionClass
from travmap.frames import cells_of

LAYERS = ("s_a", "s_a_lo", "s_a_hi", "p_dropoff", "cls", "known", "cost", "predicted_at_s")
COST_S_A_HI_WEIGHT = 4.0
COST_P_DROPOFF_WEIGHT = 10.0


def cell_cost(s_a_hi: np.ndarray, p_dropoff: np.ndarray, p_dropoff_max: float) -> np.ndarray:
    """The cost per metre of a traversable cell: 1 + 4 s_a_hi + 10 p_dropoff / p_dropoff_max.

    1 is a perfect cell; the upper interval bound of S_A (so uncertainty costs like risk) adds
    up to 4, a drop-off probability at the traversability limit 10. Range [1, 15].
    """
    return (
        1.0
        + COST_S_A_HI_WEIGHT * np.clip(s_a_hi, 0.0, 1.0)
        + COST_P_DROPOFF_WEIGHT * np.clip(p_dropoff, 0.0, 1.0) / max(p_dropoff_max, 1e-9)
    ).astype(np.float32)


# The wire record of one point of the server's binary batch answer (little-endian, 20 bytes): the
# server writes it, travmap.client reads it.
BINARY_ANSWER = np.dtype(
    [
        ("s_a", "<f4"),
        ("s_a_lo", "<f4"),
        ("s_a_hi", "<f4"),
        ("p_dropoff", "<f4"),
        ("cls", "i1"),
        ("known", "u1"),
        ("traversable", "u1"),
        ("pad", "u1"),
    ]
)


@dataclass(frozen=True)
class PointAnswers:
    """Per point (N,): the layers at the point's cell, and whether it is traversable."""

    s_a: np.ndarray
    s_a_lo: np.ndarray
    s_a_hi: np.ndarray
    p_dropoff: np.ndarray
    cls: np.ndarray
    known: np.ndarray
    traversable: np.ndarray
    cost: np.ndarray  # per metre, NaN where not traversable


@dataclass(frozen=True)
class FootprintAnswer:
    """The worst case over the seal ring at a pose."""

    max_s_a: float
    max_p_dropoff: float
    worst_class: int
    known: bool  # every ring cell known
    traversable: bool
    cells: int


@dataclass(frozen=True)
class PathAnswer:
    """A polyline sampled at the grid resolution."""

    max_s_a: float
    max_p_dropoff: float
    crosses_unknown: bool
    traversable: bool
    first_unsafe_index: int | None  # index into the samples
    first_unsafe_m: (
        tuple[float, float] | None
    )  # map-frame (x, y) of the first non-traversable sample
    samples: int
    length_m: float


@dataclass(frozen=True)
class TraversabilityGrid:
    """One snapshot. Build with :meth:`from_layers`; its arrays are read-only."""

    resolution_m: float
    origin_m: tuple[float, float]
    layers: dict[str, np.ndarray]
    version: int = 0
    time_s: float = 0.0
    crs: str | None = None
    T_geo_map: np.ndarray | None = None
    p_dropoff_max: float = 0.05
    _traversable: np.ndarray = field(default=None, repr=False, compare=False)

    @classmethod
    def from_layers(
        cls,
        resolution_m: float,
        origin_m: tuple[float, float],
        s_a,
        s_a_lo,
        s_a_hi,
        p_dropoff,
        known=None,
        version: int = 0,
        time_s: float = 0.0,
        crs: str | None = None,
        T_geo_map: np.ndarray | None = None,
        p_dropoff_max: float = 0.05,
        safe_max: float = 0.25,
        dropoff_above: float = 0.99,
        predicted_at_s=None,
    ) -> TraversabilityGrid:
        """A snapshot from layer arrays (copied, frozen); ``known`` defaults to finite s_a; cls,
        cost and traversable are derived; ``predicted_at_s`` (s) defaults to unknown (NaN)."""
        from travmap.adhesion.score import classify

        if not (resolution_m > 0 and math.isfinite(resolution_m)):
            raise ValueError(f"resolution_m must be positive, got {resolution_m}")
        arrays = {"s_a": s_a, "s_a_lo": s_a_lo, "s_a_hi": s_a_hi, "p_dropoff": p_dropoff}
        arrays = {k: np.array(v, dtype=np.float32) for k, v in arrays.items()}
        shape = arrays["s_a"].shape
        if len(shape) != 2:
            raise ValueError(f"s_a must be 2-D [row, col], got shape {shape}")
        for name, a in arrays.items():
            if a.shape != shape:
                raise ValueError(f"{name} must have the shape of s_a {shape}, got {a.shape}")
        known = np.isfinite(arrays["s_a"]) if known is None else np.array(known, dtype=bool)
        if known.shape != shape:
            raise ValueError(f"known must have the shape of s_a {shape}, got {known.shape}")
        known &= np.isfinite(arrays["s_a"]) & np.isfinite(arrays["p_dropoff"])
        for name in arrays:
            arrays[name][~known] = np.nan
        cls_layer = classify(arrays["s_a"], safe_max, dropoff_above)
        cls_layer[~known] = AdhesionClass.UNKNOWN
        arrays["cls"] = cls_layer
        arrays["known"] = known
        traversable = (
            known & (cls_layer != AdhesionClass.DROP_OFF) & (arrays["p_dropoff"] <= p_dropoff_max)
        )
        cost = cell_cost(arrays["s_a_hi"], arrays["p_dropoff"], p_dropoff_max)
        cost[~traversable] = np.nan
        arrays["cost"] = cost
        stamp = (
            np.full(shape, np.nan, dtype=np.float32)
            if predicted_at_s is None
            else np.array(predicted_at_s, dtype=np.float32)
        )
        if stamp.shape != shape:
            raise ValueError(
                f"predicted_at_s must have the shape of s_a {shape}, got {stamp.shape}"
            )
        stamp[~known] = np.nan
        arrays["predicted_at_s"] = stamp
        for a in (*arrays.values(), traversable):
            a.setflags(write=False)
        return cls(
            float(resolution_m),
            (float(origin_m[0]), float(origin_m[1])),
            arrays,
            int(version),
            float(time_s),
            crs,
            None if T_geo_map is None else np.asarray(T_geo_map, dtype=float),
            float(p_dropoff_max),
            traversable,
        )

    # ------------------------------------------------------------------ geometry

    @property
    def shape(self) -> tuple[int, int]:
        return self.layers["s_a"].shape

    @property
    def traversable(self) -> np.ndarray:
        """Known, not drop-off, p_dropoff <= p_dropoff_max; (rows, cols), read-only."""
        return self._traversable

    def layer(self, name: str) -> np.ndarray:
        if name not in self.layers:
            raise KeyError(f"no layer {name!r}; layers: {', '.join(LAYERS)}")
        return self.layers[name]

    def cells_of(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, inside) of map points (N, 2)."""
        xy = np.asarray(xy_m, dtype=float)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise ValueError(f"points must have shape (N, 2) as (x, y), got {xy.shape}")
        finite = np.isfinite(xy).all(axis=1)
        # Clip into a margin of two cells first: a far-away point stays outside instead of
        # overflowing int64 (one beyond float range becomes +-inf on the way, which the clip handles).
        res, origin = self.resolution_m, np.asarray(self.origin_m, dtype=float)
        lo, hi = origin - 2 * res, origin + (np.asarray(self.shape[::-1]) + 2) * res
        near = np.clip(np.where(finite[:, None], xy, 0.0), lo, hi)
        rows, cols = cells_of(near, origin, res).T
        rows, cols = np.clip(rows, -1, self.shape[0]), np.clip(cols, -1, self.shape[1])
        inside = (
            finite & (rows >= 0) & (rows < self.shape[0]) & (cols >= 0) & (cols < self.shape[1])
        )
        return np.where(inside, rows, 0), np.where(inside, cols, 0), inside

    def global_to_map(self, points_geo: np.ndarray) -> np.ndarray:
        """Global CRS (E, N, H) (N, 3) -> map-frame (x, y) (N, 2), by T_geo_map."""
        if self.T_geo_map is None:
            raise ValueError("this grid has no georeference: query in map coordinates")
        p = np.asarray(points_geo, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"global points must have shape (N, 3) as (E, N, H), got {p.shape}")
        R, t = self.T_geo_map[:3, :3], self.T_geo_map[:3, 3]
        return ((p - t) @ R)[:, :2]

    # ------------------------------------------------------------------ queries

    def query_points(self, points: np.ndarray, frame: str = "map") -> PointAnswers:
        """Layers at points: (N, 2) map (x, y), or (N, 3) global (E, N, H) with frame='global'."""
        if frame == "global":
            points = self.global_to_map(points)
        elif frame != "map":
            raise ValueError(f"frame must be 'map' or 'global', got {frame!r}")
        rows, cols, inside = self.cells_of(points)
        out = {}
        for name in ("s_a", "s_a_lo", "s_a_hi", "p_dropoff", "cost"):
            out[name] = np.where(inside, self.layers[name][rows, cols], np.nan).astype(np.float32)
        known = inside & self.layers["known"][rows, cols]
        cls_values = np.where(inside, self.layers["cls"][rows, cols], AdhesionClass.UNKNOWN).astype(
            np.int8
        )
        return PointAnswers(
            known=known, cls=cls_values, traversable=inside & self._traversable[rows, cols], **out
        )

    def footprint(self, x_m: float, y_m: float, ring_offsets_m: np.ndarray) -> FootprintAnswer:
        """The worst case over the ring cells of a robot centred at (x, y).

        ring_offsets_m: (K, 2) offsets of the seal ring's cells from the robot centre
        (e.g. :func:`ring_offsets`); rotation invariant for a ring.
        """
        answers = self.query_points(np.asarray(ring_offsets_m) + [x_m, y_m])
        known = bool(answers.known.all())
        with np.errstate(all="ignore"):
            max_s_a = float(np.nanmax(answers.s_a)) if answers.known.any() else math.nan
            max_p = float(np.nanmax(answers.p_dropoff)) if answers.known.any() else math.nan
        worst = int(answers.cls.max()) if len(answers.cls) else int(AdhesionClass.UNKNOWN)
        return FootprintAnswer(
            max_s_a, max_p, worst, known, bool(answers.traversable.all()), len(answers.cls)
        )

    def path(self, polyline_m: np.ndarray) -> PathAnswer:
        """A polyline (K, 2) in M, sampled every resolution_m: worst values and the first unsafe point."""
        from travmap import polyline

        pts = polyline.check(polyline_m)
        xy, _ = polyline.densify(pts, self.resolution_m)
        length = polyline.length(pts)
        answers = self.query_points(xy)
        bad = ~answers.traversable
        first = int(np.argmax(bad)) if bad.any() else None
        with np.errstate(all="ignore"):
            max_s_a = float(np.nanmax(answers.s_a)) if answers.known.any() else math.nan
            max_p = float(np.nanmax(answers.p_dropoff)) if answers.known.any() else math.nan
        return PathAnswer(
            max_s_a,
            max_p,
            bool((~answers.known).any()),
            first is None,
            first,
            None if first is None else (float(xy[first, 0]), float(xy[first, 1])),
            len(xy),
            length,
        )

    def region(
        self, x_min_m: float, y_min_m: float, x_max_m: float, y_max_m: float
    ) -> dict[str, np.ndarray]:
        """A window of every layer and of ``traversable`` covering the map box, clipped to the
        grid, with its own origin."""
        if not (x_max_m > x_min_m and y_max_m > y_min_m):
            raise ValueError("region needs x_min < x_max and y_min < y_max")
        res, (x0, y0) = self.resolution_m, self.origin_m
        eps = 1e-9  # a box edge on a cell edge, up to rounding, does not take the next cell
        ny, nx = self.shape

        def index(value_m, origin_m, n, rounding):
            cells = float(
                np.clip((value_m - origin_m) / res, -1.0, n + 1.0)
            )  # clipped first: no overflow
            return int(np.clip(rounding(cells), 0, n))

        c0 = index(x_min_m, x0, nx, lambda v: math.floor(v + eps))
        c1 = index(x_max_m, x0, nx, lambda v: math.ceil(v - eps))
        r0 = index(y_min_m, y0, ny, lambda v: math.floor(v + eps))
        r1 = index(y_max_m, y0, ny, lambda v: math.ceil(v - eps))
        window = {name: a[r0:r1, c0:c1] for name, a in self.layers.items()}
        window["traversable"] = self._traversable[r0:r1, c0:c1]
        window["origin_m"] = np.array([x0 + c0 * res, y0 + r0 * res])
        return window


GRID_FORMAT = "travmap-traversability-grid"
GRID_FORMAT_VERSION = 1


def save_grid(grid: TraversabilityGrid, path):
    """The native grid file: every layer, the version and the georeference (.npz, atomic, no pickle)."""
    from travmap.io.files import save_npz

    meta = {
        "resolution_m": grid.resolution_m,
        "origin_m": list(grid.origin_m),
        "grid_version": grid.version,
        "time_s": grid.time_s,
        "crs": grid.crs,
        "p_dropoff_max": grid.p_dropoff_max,
        "T_geo_map": None if grid.T_geo_map is None else grid.T_geo_map.tolist(),
    }
    names = ("s_a", "s_a_lo", "s_a_hi", "p_dropoff", "known", "predicted_at_s")
    arrays = {name: grid.layers[name] for name in names}
    return save_npz(path, GRID_FORMAT, GRID_FORMAT_VERSION, meta, arrays)


def load_grid(path) -> TraversabilityGrid:
    """Read a grid written by :func:`save_grid`; errors name the file."""
    from travmap.io.files import load_npz

    meta, data = load_npz(path, GRID_FORMAT, GRID_FORMAT_VERSION, "grid file")
    return TraversabilityGrid.from_layers(
        meta["resolution_m"],
        tuple(meta["origin_m"]),
        data["s_a"],
        data["s_a_lo"],
        data["s_a_hi"],
        data["p_dropoff"],
        data["known"],
        version=int(meta["grid_version"]),
        time_s=float(meta["time_s"]),
        crs=meta["crs"],
        T_geo_map=None if meta["T_geo_map"] is None else np.asarray(meta["T_geo_map"]),
        p_dropoff_max=float(meta["p_dropoff_max"]),
        predicted_at_s=data.get("predicted_at_s"),  # older grid files have none
    )


def export_grid_geotiff(grid: TraversabilityGrid, path):
    """The grid as a GeoTIFF: one float32 band per layer (cls and known NaN where unknown)."""
    from travmap.io.raster import write_layers_geotiff

    layers = {name: np.asarray(grid.layers[name], dtype=np.float32) for name in grid.layers}
    for name in ("cls", "known"):
        layers[name] = np.where(grid.layers["known"], layers[name], np.nan).astype(np.float32)
    return write_layers_geotiff(
        path, layers, grid.resolution_m, grid.origin_m, grid.crs, grid.T_geo_map
    )


def ring_offsets(inner_radius_m: float, outer_radius_m: float, resolution_m: float) -> np.ndarray:
    """(K, 2) map offsets of the ring's cell centres (the outer seal), for :meth:`footprint`."""
    from travmap.surface.masks import ring

    kernel = ring(inner_radius_m, outer_radius_m, resolution_m)
    rows, cols = np.nonzero(kernel)
    c = kernel.shape[0] // 2
    return np.stack([(cols - c) * resolution_m, (rows - c) * resolution_m], axis=1)


class GridPublisher:
    """Holds the current snapshot; :meth:`publish` replaces it atomically, with a new version number."""

    def __init__(self, grid: TraversabilityGrid | None = None):
        self._lock = threading.Lock()
        self._grid = grid
        self._version = grid.version if grid is not None else 0

    def publish(self, grid: TraversabilityGrid) -> TraversabilityGrid:
        """Make ``grid`` the current snapshot; returns it with its version set (monotone)."""
        from dataclasses import replace

        with self._lock:
            self._version += 1
            snapshot = replace(grid, version=self._version)
            self._grid = snapshot  # one reference assignment: readers see the old or the new, whole
        return snapshot

    def snapshot(self) -> TraversabilityGrid:
        grid = self._grid
        if grid is None:
            raise LookupError("no grid has been published yet")
        return grid
