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

from travmap.frames import cells_of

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


def downsample_mean(heights: np.ndarray, factor: int) -> np.ndarray:
    """Block means of factor x factor cells, [row = y, col = x] (the surface on a coarser grid).

    Cell (iy, ix) of the result covers cells [factor iy, factor (iy + 1)) x [factor ix, ...)
    of the input, so the origin stays the same; a partial last block is dropped.
    """
    if factor < 1:
        raise ValueError(f"factor must be >= 1, got {factor}")
    ny, nx = (heights.shape[0] // factor) * factor, (heights.shape[1] // factor) * factor
    blocks = heights[:ny, :nx].reshape(ny // factor, factor, nx // factor, factor)
    return blocks.mean(axis=(1, 3))


# ----------------------------------------------------------------------------- random fields


def gaussian_random_field(
    shape: tuple[int, int],
    resolution_m: float,
    sq_m: float,
    corr_length_m: float,
    rng: np.random.Generator,
    acf: Literal["gaussian", "exponential", "self_affine"] = "gaussian",
    hurst: float = 0.8,
) -> np.ndarray:
    """Zero-mean stationary Gaussian field by FFT synthesis, scaled to exactly ``sq_m``.

    acf: 'gaussian' R(r) = Sq^2 exp(-r^2 / l^2); 'exponential' R(r) = Sq^2
    exp(-r / l); 'self_affine' a power spectrum ~ (1 + (k l / 2 pi)^2)^-(1 + H),
    flat below the roll-off 2 pi / l and self-affine with Hurst H above it.
    For 'gaussian' and 'exponential', l is the 1/e correlation length.
    The field is periodic over the array (the FFT's), shape [row = y, col = x].
    """
    if sq_m < 0 or corr_length_m <= 0:
        raise ValueError(f"sq_m must be >= 0 and corr_length_m > 0, got {sq_m}, {corr_length_m}")
    ny, nx = shape
    kx = 2 * np.pi * np.fft.rfftfreq(nx, d=resolution_m)
    ky = 2 * np.pi * np.fft.fftfreq(ny, d=resolution_m)
    k2 = ky[:, None] ** 2 + kx[None, :] ** 2
    ell = corr_length_m
    if acf == "gaussian":
        psd = np.exp(-k2 * ell**2 / 4.0)
    elif acf == "exponential":
        psd = (1.0 + k2 * ell**2) ** -1.5
    elif acf == "self_affine":
        psd = (1.0 + k2 * (ell / (2 * np.pi)) ** 2) ** -(1.0 + hurst)
    else:
        raise ValueError(f"acf must be 'gaussian', 'exponential' or 'self_affine', got {acf!r}")
    psd[0, 0] = 0.0
    noise = np.fft.rfft2(rng.standard_normal(shape))
    field_ = np.fft.irfft2(noise * np.sqrt(psd), s=shape)
    std = field_.std()
    return field_ * (sq_m / std) if std > 0 else field_


def correlation_length(
    z: np.ndarray, resolution_m: float, threshold: float = 1.0 / math.e
) -> float:
    """Lag (m) where the radially averaged autocorrelation first falls below ``threshold``."""
    z = z - z.mean()
    spectrum = np.abs(np.fft.rfft2(z)) ** 2
    acf = np.fft.irfft2(spectrum, s=z.shape)
    acf /= acf[0, 0]
    ny, nx = z.shape
    dy = np.minimum(np.arange(ny), ny - np.arange(ny))
    dx = np.minimum(np.arange(nx), nx - np.arange(nx))
    r = np.hypot(dy[:, None], dx[None, :])
    bins = np.round(r).astype(int)
    limit = min(ny, nx) // 2
    keep = bins < limit
    radial = np.bincount(bins[keep], acf[keep]) / np.maximum(np.bincount(bins[keep]), 1)
    below = np.flatnonzero(radial < threshold)
    if below.size == 0:
        return math.inf
    i = int(below[0])
    # Linear interpolation between lags i - 1 and i.
    a, b = radial[i - 1], radial[i]
    return (i - 1 + (a - threshold) / (a - b)) * resolution_m


# ----------------------------------------------------------------------------- defects


def _window(shape, res, origin, x0, x1, y0, y1):
    """Index ranges (r0, r1, c0, c1) of the cells whose centres fall in [x0, x1] x [y0, y1]."""
    c0 = max(int(math.floor((x0 - origin[0]) / res)), 0)
    c1 = min(int(math.ceil((x1 - origin[0]) / res)) + 1, shape[1])
    r0 = max(int(math.floor((y0 - origin[1]) / res)), 0)
    r1 = min(int(math.ceil((y1 - origin[1]) / res)) + 1, shape[0])
    return r0, r1, c0, c1


def _centres(res, origin, r0, r1, c0, c1):
    x = origin[0] + (np.arange(c0, c1) + 0.5) * res
    y = origin[1] + (np.arange(r0, r1) + 0.5) * res
    return x[None, :], y[:, None]


def add_pits(
    heights: np.ndarray,
    res: float,
    origin,
    centres_xy: np.ndarray,
    radii_m: np.ndarray,
    depths_m: np.ndarray,
) -> None:
    """Paraboloid pits (bug holes, tie holes): depth d (1 - (r/R)^2) inside radius R, in place."""
    for (cx, cy), radius, depth in zip(centres_xy, radii_m, depths_m, strict=True):
        r0, r1, c0, c1 = _window(
            heights.shape, res, origin, cx - radius, cx + radius, cy - radius, cy + radius
        )
        if r0 >= r1 or c0 >= c1:
            continue
        x, y = _centres(res, origin, r0, r1, c0, c1)
        rr = ((x - cx) ** 2 + (y - cy) ** 2) / radius**2
        heights[r0:r1, c0:c1] += np.where(rr < 1.0, -depth * (1.0 - rr), 0.0)


def crack_polyline(
    rng: np.random.Generator,
    start_xy: tuple[float, float],
    heading_rad: float,
    length_m: float,
    step_m: float = 0.002,
    turn_sigma_rad: float = 0.08,
    persistence: float = 0.97,
) -> np.ndarray:
    """A tortuous crack path, (M, 2) vertices.

    The heading wanders as an AR(1) process around its mean direction, so the
    crack meanders at the millimetre scale but keeps its trend.
    """
    from scipy.signal import lfilter

    n = max(int(length_m / step_m), 2)
    wander = lfilter([1.0], [1.0, -persistence], rng.normal(0.0, turn_sigma_rad, n - 1))
    headings = heading_rad + wander
    steps = np.stack([np.cos(headings), np.sin(headings)], axis=1) * step_m
    return np.concatenate([[start_xy], np.asarray(start_xy) + np.cumsum(steps, axis=0)])


def crack_widths(
    rng: np.random.Generator, n: int, median_m: float = 0.2e-3, p95_m: float = 1.5e-3
) -> np.ndarray:
    """Lognormal widths along a crack: one base draw, slow variation along it."""
    sigma = math.log(p95_m / median_m) / 1.6449
    base = median_m * math.exp(rng.normal(0.0, sigma))
    wiggle = np.exp(np.convolve(rng.normal(0.0, 0.25, n + 40), np.ones(41) / 41, mode="valid"))[:n]
    return np.clip(base * wiggle, 0.05e-3, 5e-3)


def carve_linear_defect(
    wall_heights: np.ndarray,
    crack_fill: np.ndarray,
    res: float,
    origin,
    vertices: np.ndarray,
    width_m: np.ndarray,
    depth_m: np.ndarray,
) -> None:
    """Carve a polyline groove into the heights (at least one cell wide), recording the fill."""
    seg_len = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    # Resample densely (half a cell) so every cell the defect crosses is hit.
    n = max(int(seg_len.sum() / (0.5 * res)), 2)
    s = np.concatenate([[0.0], np.cumsum(seg_len)])
    t = np.linspace(0.0, s[-1], n)
    px = np.interp(t, s, vertices[:, 0])
    py = np.interp(t, s, vertices[:, 1])
    w = np.interp(t, s, width_m)
    d = np.interp(t, s, depth_m)
    half = np.maximum(0.5 * w, 0.5 * res)  # sub-cell cracks occupy the cell they cross
    reach = int(math.ceil(half.max() / res)) + 1
    iy, ix = cells_of(np.column_stack([px, py]), origin, res).T
    carve = np.zeros_like(wall_heights)
    for oy in range(-reach, reach + 1):
        for ox in range(-reach, reach + 1):
            cx, cy = ix + ox, iy + oy
            ok = (cx >= 0) & (cx < wall_heights.shape[1]) & (cy >= 0) & (cy < wall_heights.shape[0])
            centre_x = origin[0] + (cx + 0.5) * res
            centre_y = origin[1] + (cy + 0.5) * res
            dist = np.hypot(centre_x - px, centre_y - py)
            inside = ok & (dist <= half + 0.5 * res * (w < res))
            np.maximum.at(carve, (cy[inside], cx[inside]), d[inside])
    wall_heights -= carve
    crack_fill += carve.astype(crack_fill.dtype)


def add_step(
    heights: np.ndarray,
    res: float,
    origin,
    point_xy,
    normal_rad: float,
    height_m: float,
    blur_m: float = 0.001,
) -> None:
    """A step/edge: the half plane beyond a line through point_xy (along normal_rad) offset by height_m."""
    x, y = _centres(res, origin, 0, heights.shape[0], 0, heights.shape[1])
    signed = (x - point_xy[0]) * math.cos(normal_rad) + (y - point_xy[1]) * math.sin(normal_rad)
    heights += height_m * 0.5 * (1.0 + np.tanh(signed / max(blur_m, 1e-6)))


def add_spall(
    heights: np.ndarray,
    res: float,
    origin,
    rng: np.random.Generator,
    centre_xy,
    size_m: float,
    depth_m: float,
) -> None:
    """A spall: an irregular, rough-bottomed depression size_m across and depth_m deep."""
    radius = 0.5 * size_m
    r0, r1, c0, c1 = _window(
        heights.shape,
        res,
        origin,
        centre_xy[0] - radius * 1.4,
        centre_xy[0] + radius * 1.4,
        centre_xy[1] - radius * 1.4,
        centre_xy[1] + radius * 1.4,
    )
    if r0 >= r1 or c0 >= c1:
        return
    x, y = _centres(res, origin, r0, r1, c0, c1)
    angle = np.arctan2(y - centre_xy[1], x - centre_xy[0])
    # Irregular outline: radius modulated by a few random harmonics.
    outline = radius * (
        1.0
        + sum(
            rng.uniform(-0.15, 0.15) * np.cos(k * angle + rng.uniform(0, 2 * np.pi))
            for k in (2, 3, 5)
        )
    )
    r = np.hypot(x - centre_xy[0], y - centre_xy[1])
    profile = np.clip(1.0 - (r / outline) ** 4, 0.0, 1.0)
    bottom = gaussian_random_field((r1 - r0, c1 - c0), res, 0.15 * depth_m, 0.005, rng)
    heights[r0:r1, c0:c1] -= profile * depth_m + np.where(profile > 0, bottom * profile, 0.0)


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
        _add_defects(wall, rng, {spec.defect: 1.0}, normed=True)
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
    _add_defects(wall, rng, {k: v * spec.defect_density for k, v in counts.items()}, normed=False)
    return wall


def _add_defects(
    wall: Wall, rng: np.random.Generator, kinds: dict[str, float], normed: bool
) -> None:
    """Add defects; for 'normed' exactly one of the kind, placed in the middle third."""
    h, res, origin = wall.heights_m, wall.resolution_m, wall.origin_m
    w, hh = wall.size_m
    x0, y0 = origin

    def where(n):
        if normed:
            return np.stack(
                [x0 + w * rng.uniform(1 / 3, 2 / 3, n), y0 + hh * rng.uniform(1 / 3, 2 / 3, n)],
                axis=1,
            )
        return np.stack([x0 + w * rng.random(n), y0 + hh * rng.random(n)], axis=1)

    cls = CLASSES[wall.roughness_class]
    log = wall.metadata["defects"]
    for kind, amount in kinds.items():
        n = 1 if normed else int(rng.poisson(amount))
        if kind == "bug_holes":
            # Uniform over the patch; a normed bug-hole patch is densely pitted.
            density = rng.uniform(50.0, 300.0) if normed else cls.bug_hole_density_per_m2 * amount
            n = int(rng.poisson(density * w * hh))
            centres = np.stack([x0 + w * rng.random(n), y0 + hh * rng.random(n)], axis=1)
            add_pits(
                h, res, origin, centres, rng.uniform(0.001, 0.0075, n), rng.uniform(0.001, 0.005, n)
            )
            log.append({"kind": kind, "count": n})
        elif kind == "tie_holes" and n:
            # Formwork tie holes: a grid of ~25 mm holes, 0.5-0.75 m apart (realistic only).
            pitch = rng.uniform(0.5, 0.75)
            gx = np.arange(x0 + rng.uniform(0.1, pitch), x0 + w, pitch)
            gy = np.arange(y0 + rng.uniform(0.1, pitch), y0 + hh, pitch)
            centres = np.array([(a, b) for a in gx for b in gy]).reshape(-1, 2)
            if len(centres):
                add_pits(
                    h,
                    res,
                    origin,
                    centres,
                    np.full(len(centres), rng.uniform(0.01, 0.015)),
                    np.full(len(centres), rng.uniform(0.005, 0.02)),
                )
            log.append({"kind": kind, "count": len(centres), "pitch_m": pitch})
        elif kind == "crack":
            for _ in range(n):
                start = where(1)[0]
                length = rng.uniform(0.3, 1.5)
                heading = rng.uniform(0, 2 * np.pi)
                if normed:
                    start = start - 0.5 * length * np.array([math.cos(heading), math.sin(heading)])
                verts = crack_polyline(rng, tuple(start), heading, length)
                widths = crack_widths(rng, len(verts))
                depths = np.minimum(widths * rng.uniform(5, 50), 0.03)
                carve_linear_defect(h, wall.crack_fill_m, res, origin, verts, widths, depths)
                wall.defects.add(verts, widths, depths)
                log.append(
                    {"kind": kind, "length_m": length, "median_width_m": float(np.median(widths))}
                )
        elif kind == "joint":
            for _ in range(n):
                horizontal = rng.random() < 0.5
                centre = where(1)[0]
                if horizontal:
                    verts = np.array([[x0, centre[1]], [x0 + w, centre[1]]])
                else:
                    verts = np.array([[centre[0], y0], [centre[0], y0 + hh]])
                verts = np.linspace(
                    verts[0], verts[1], int(np.linalg.norm(verts[1] - verts[0]) / 0.004) + 2
                )
                width = rng.uniform(0.005, 0.02)
                depth = rng.uniform(0.005, 0.015)
                widths, depths = np.full(len(verts), width), np.full(len(verts), depth)
                carve_linear_defect(h, wall.crack_fill_m, res, origin, verts, widths, depths)
                wall.defects.add(verts, widths, depths)
                log.append(
                    {"kind": kind, "width_m": width, "depth_m": depth, "horizontal": horizontal}
                )
        elif kind == "spall":
            for _ in range(n):
                size, depth = rng.uniform(0.02, 0.10), rng.uniform(0.005, 0.02)
                add_spall(h, res, origin, rng, where(1)[0], size, depth)
                log.append({"kind": kind, "size_m": size, "depth_m": depth})
        elif kind == "step":
            for _ in range(n):
                height = rng.uniform(0.002, 0.02) * rng.choice([-1.0, 1.0])
                normal = rng.choice([0.0, np.pi / 2, np.pi, -np.pi / 2]) + rng.normal(0, 0.1)
                add_step(h, res, origin, where(1)[0], float(normal), float(height))
                log.append({"kind": kind, "height_m": float(height), "normal_rad": float(normal)})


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
