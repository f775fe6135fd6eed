"""Procedural concrete walls: seeded, reproducible height fields with defects.

A :class:`Wall` is the TRUE surface in the map frame M (DESIGN.md section 3):
heights z (m) toward the robot, positive = bump, negative = crack, hole,
recess; indexed [row, col] = [iy, ix]; cell (iy, ix) has its centre at
origin + ((ix + 0.5) res, (iy + 0.5) res). Beside the heights it carries the
latent sub-grid roughness Sq_sub per cell (what no height map resolves,
specs/adhesion_model.md 5.5) and the linear defects (cracks, joints) as
polylines, because a crack narrower than a cell leaks as a duct of its own
width and depth (spec B2), not as a cell-wide groove.

Two families, as in the paper:

- ``normed``: fine-grained training patches, one roughness class or one
  defect kind per patch, Gaussian autocorrelation, correlation lengths 2-6 mm;
- ``realistic``: coarser test walls that training never sees: a self-affine
  spectrum (Hurst 0.8) rolled off at 8-25 mm, formwork waviness, blended class
  mixtures and several defect kinds at once, including formwork tie holes.

Roughness classes C0-C3 follow specs/adhesion_model.md 4.1; defect sizes 4.2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from travmap.sim.defects import add_defects
from travmap.sim.fields import gaussian_random_field

Family = Literal["normed", "realistic"]
ROUGHNESS_CLASSES = ("C0", "C1", "C2", "C3")
DEFECT_KINDS = ("bug_holes", "crack", "joint", "spall", "step", "tie_holes")
WALL_FORMAT_VERSION = 1


@dataclass(frozen=True)
class RoughnessClass:
    """Resolved roughness (Sa range, m) and latent sub-grid roughness (Sq_sub range, m)."""

    name: str
    sa_range_m: tuple[float, float]
    sq_sub_range_m: tuple[float, float]
    bug_hole_density_per_m2: float


# specs/adhesion_model.md 4.1 (Sa resolved, Sq_sub), with bug holes "sparse" to "more".
CLASSES: dict[str, RoughnessClass] = {
    "C0": RoughnessClass("C0", (0.05e-3, 0.15e-3), (0.03e-3, 0.08e-3), 15.0),
    "C1": RoughnessClass("C1", (0.15e-3, 0.5e-3), (0.08e-3, 0.2e-3), 40.0),
    "C2": RoughnessClass("C2", (0.5e-3, 1.5e-3), (0.2e-3, 0.5e-3), 20.0),
    "C3": RoughnessClass("C3", (1.5e-3, 3.0e-3), (0.5e-3, 1.0e-3), 5.0),
}
GAUSSIAN_SA_OVER_SQ = math.sqrt(2.0 / math.pi)


@dataclass
class LinearDefects:
    """Polylines of cracks and joints in the map frame.

    vertices: (M, 2) map-frame (x, y) (m); line_id: (M,) which polyline each
    vertex belongs to (consecutive vertices of one id form its segments);
    width_m, depth_m: (M,) aperture and depth at each vertex (m).
    """

    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    line_id: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    width_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    depth_m: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def add(self, vertices: np.ndarray, width_m: np.ndarray, depth_m: np.ndarray) -> None:
        next_id = int(self.line_id.max()) + 1 if self.line_id.size else 0
        self.vertices = np.concatenate([self.vertices, vertices])
        self.line_id = np.concatenate(
            [self.line_id, np.full(len(vertices), next_id, dtype=np.int64)]
        )
        self.width_m = np.concatenate([self.width_m, width_m])
        self.depth_m = np.concatenate([self.depth_m, depth_m])

    def __len__(self) -> int:
        return int(np.unique(self.line_id).size)


@dataclass
class Wall:
    """A true wall surface: heights, latent sub-grid roughness, linear defects, provenance.

    heights_m: (ny, nx) float64, [row = y, col = x], map frame z (m).
    sq_sub_m: (ny, nx) float32 latent sub-grid roughness per cell (m).
    crack_fill_m: (ny, nx) float32, the depth the linear defects carved into
    heights (so that heights + crack_fill is the surface without them) (m).
    """

    heights_m: np.ndarray
    resolution_m: float
    origin_m: tuple[float, float]
    sq_sub_m: np.ndarray
    crack_fill_m: np.ndarray
    defects: LinearDefects
    family: str = "normed"
    roughness_class: str = "C0"
    seed: int = 0
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights_m.shape

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent (x, y) (m)."""
        return (self.shape[1] * self.resolution_m, self.shape[0] * self.resolution_m)

    def cell_centers_x(self) -> np.ndarray:
        return self.origin_m[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution_m

    def cell_centers_y(self) -> np.ndarray:
        return self.origin_m[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution_m

    def contains(self, x_m: np.ndarray, y_m: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """True where (x, y) lies inside the wall, at least margin_m from its edges."""
        x0, y0 = self.origin_m
        w, h = self.size_m
        return (
            (x_m >= x0 + margin_m)
            & (x_m <= x0 + w - margin_m)
            & (y_m >= y0 + margin_m)
            & (y_m <= y0 + h - margin_m)
        )

    def save(self, path: str | Path) -> Path:
        """Write a compressed .npz (no pickled objects), atomically; metadata as JSON."""
        from travmap.io.files import save_npz

        meta = {
            "resolution_m": self.resolution_m,
            "origin_m": list(self.origin_m),
            "family": self.family,
            "roughness_class": self.roughness_class,
            "seed": self.seed,
            "metadata": self.metadata,
        }
        arrays = {
            "heights_m": self.heights_m,
            "sq_sub_m": self.sq_sub_m,
            "crack_fill_m": self.crack_fill_m,
            "defect_vertices": self.defects.vertices,
            "defect_line_id": self.defects.line_id,
            "defect_width_m": self.defects.width_m,
            "defect_depth_m": self.defects.depth_m,
        }
        return save_npz(path, "travmap-wall", WALL_FORMAT_VERSION, meta, arrays)

    @classmethod
    def load(cls, path: str | Path) -> Wall:
        """Read a wall written by :meth:`save`; errors name the file."""
        from travmap.io.files import load_npz

        meta, data = load_npz(path, "travmap-wall", WALL_FORMAT_VERSION, "wall file")
        defects = LinearDefects(
            data["defect_vertices"],
            data["defect_line_id"],
            data["defect_width_m"],
            data["defect_depth_m"],
        )
        return cls(
            heights_m=data["heights_m"],
            resolution_m=float(meta["resolution_m"]),
            origin_m=tuple(meta["origin_m"]),
            sq_sub_m=data["sq_sub_m"],
            crack_fill_m=data["crack_fill_m"],
            defects=defects,
            family=meta["family"],
            roughness_class=meta["roughness_class"],
            seed=int(meta["seed"]),
            metadata=meta.get("metadata", {}),
        )


# ----------------------------------------------------------------------------- walls


@dataclass(frozen=True)
class WallSpec:
    """Generator settings of one wall (recorded in its metadata and in datasets)."""

    family: Family
    roughness_class: str
    seed: int
    size_m: tuple[float, float]
    origin_m: tuple[float, float]
    resolution_m: float
    defect: str | None = None  # normed: the one defect kind (None: roughness only)
    defect_density: float = 1.0  # realistic: multiplies the default defect counts


def _class_draws(rng: np.random.Generator, cls: RoughnessClass) -> tuple[float, float]:
    sa = rng.uniform(*cls.sa_range_m)
    sq_sub = rng.uniform(*cls.sq_sub_range_m)
    return sa / GAUSSIAN_SA_OVER_SQ, sq_sub


def _smooth_field(shape, res, rng, length_m) -> np.ndarray:
    return gaussian_random_field(shape, res, 1.0, length_m, rng)


def generate_wall(spec: WallSpec) -> Wall:
    """Generate a wall from its spec; the same spec always gives the same wall."""
    if spec.roughness_class not in CLASSES:
        raise ValueError(
            f"roughness_class must be one of {', '.join(CLASSES)}, got {spec.roughness_class!r}"
        )
    if spec.family not in ("normed", "realistic"):
        raise ValueError(f"family must be 'normed' or 'realistic', got {spec.family!r}")
    if spec.defect is not None and spec.defect not in DEFECT_KINDS:
        raise ValueError(
            f"defect must be one of {', '.join(DEFECT_KINDS)} or None, got {spec.defect!r}"
        )
    if spec.resolution_m <= 0 or min(spec.size_m) <= 0:
        raise ValueError("resolution_m and size_m must be positive")
    nx = int(round(spec.size_m[0] / spec.resolution_m))
    ny = int(round(spec.size_m[1] / spec.resolution_m))
    if nx < 8 or ny < 8:
        raise ValueError(f"size_m {spec.size_m} is too small for resolution_m {spec.resolution_m}")
    rng = np.random.default_rng(
        [
            spec.seed,
            0 if spec.family == "normed" else 1,
            ROUGHNESS_CLASSES.index(spec.roughness_class),
        ]
    )
    if spec.family == "normed":
        return _normed(spec, (ny, nx), rng)
    return _realistic(spec, (ny, nx), rng)


def _new_wall(spec: WallSpec, heights, sq_sub, meta) -> Wall:
    return Wall(
        heights_m=heights,
        resolution_m=spec.resolution_m,
        origin_m=tuple(spec.origin_m),
        sq_sub_m=sq_sub.astype(np.float32),
        crack_fill_m=np.zeros(heights.shape, np.float32),
        defects=LinearDefects(),
        family=spec.family,
        roughness_class=spec.roughness_class,
        seed=spec.seed,
        metadata=meta,
    )


def _normed(spec: WallSpec, shape, rng) -> Wall:
    cls = CLASSES[spec.roughness_class]
    res = spec.resolution_m
    sq, sq_sub = _class_draws(rng, cls)
    corr = rng.uniform(0.002, 0.006)
    heights = gaussian_random_field(shape, res, sq, corr, rng, acf="gaussian")
    sub = np.full(shape, sq_sub)
    meta = {
        "generator": "normed",
        "sq_m": sq,
        "corr_length_m": corr,
        "acf": "gaussian",
        "sq_sub_m": sq_sub,
        "defect": spec.defect,
        "defects": [],
    }
    wall = _new_wall(spec, heights, sub, meta)
    if spec.defect is not None:
        add_defects(
            wall,
            rng,
            {spec.defect: 1.0},
            True,
            CLASSES[wall.roughness_class].bug_hole_density_per_m2,
        )
    return wall


def _realistic(spec: WallSpec, shape, rng) -> Wall:
    res = spec.resolution_m
    primary = CLASSES[spec.roughness_class]
    idx = ROUGHNESS_CLASSES.index(spec.roughness_class)
    secondary = CLASSES[
        ROUGHNESS_CLASSES[min(idx + 1, 3)]
        if rng.random() < 0.5
        else ROUGHNESS_CLASSES[max(idx - 1, 0)]
    ]
    sq1, sub1 = _class_draws(rng, primary)
    sq2, sub2 = _class_draws(rng, secondary)
    corr = rng.uniform(0.008, 0.025)
    base = gaussian_random_field(shape, res, 1.0, corr, rng, acf="self_affine", hurst=0.8)
    # Blend two classes with a smooth mask (patches of about 0.3-0.6 m).
    blend = 1.0 / (1.0 + np.exp(-3.0 * _smooth_field(shape, res, rng, rng.uniform(0.3, 0.6))))
    share = rng.uniform(0.15, 0.4)
    weight2 = np.clip((blend - (1 - share)) / 0.1 + 0.5, 0.0, 1.0)
    amplitude = sq1 * (1 - weight2) + sq2 * weight2
    heights = base * amplitude
    # Formwork waviness: long wavelengths, sub-millimetre to millimetre amplitude (flatness
    # tolerances of formed surfaces are a few mm over 1.5-3 m).
    waviness_m = rng.uniform(0.3e-3, 1.5e-3)
    heights += gaussian_random_field(shape, res, waviness_m, rng.uniform(0.5, 1.5), rng)
    sub = (sub1 * (1 - weight2) + sub2 * weight2) * np.exp(
        0.2 * _smooth_field(shape, res, rng, 0.2)
    )
    meta = {
        "generator": "realistic",
        "acf": "self_affine",
        "hurst": 0.8,
        "corr_length_m": corr,
        "classes": [primary.name, secondary.name],
        "sq_m": [sq1, sq2],
        "secondary_share": share,
        "sq_sub_m": [sub1, sub2],
        "waviness_m": waviness_m,
        "defects": [],
    }
    wall = _new_wall(spec, heights, sub, meta)
    area = spec.size_m[0] * spec.size_m[1]
    counts = {
        "bug_holes": 1.0,
        "crack": 0.6 * area,
        "joint": 0.15 * area,
        "spall": 0.25 * area,
        "step": 0.08 * area,
        "tie_holes": 0.5,
    }
    add_defects(
        wall,
        rng,
        {k: v * spec.defect_density for k, v in counts.items()},
        False,
        CLASSES[wall.roughness_class].bug_hole_density_per_m2,
    )
    return wall


def wall_from_config(config, base_dir: Path | None = None) -> Wall:
    """The wall a :class:`travmap.config.WallConfig` describes: loaded from its file, or generated."""
    if config.file is not None:
        path = Path(config.file)
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        return Wall.load(path)
    return generate_wall(
        WallSpec(
            config.family,
            config.roughness_class,
            config.seed,
            tuple(config.size_m),
            tuple(config.origin_m),
            config.resolution_m,
        )
    )
