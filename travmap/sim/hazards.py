"""Hazards on a simulated wall, from the wall generator's own families, and hazard missions: a
realistic wall of a roughness class and inclination, a straight route up it, one or two hazards
placed by the seed where a blind run meets them (the mission benchmark uses these).

Positions are in the map frame M (m); heights are + toward the robot (a bump), - into the wall.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from travmap.sim.defects import (
    _centres,
    _window,
    add_pits,
    add_spall,
    carve_linear_defect,
    crack_polyline,
)
from travmap.sim.fields import gaussian_random_field
from travmap.sim.surfaces import CLASSES, GAUSSIAN_SA_OVER_SQ, Wall, WallSpec, generate_wall

HAZARD_KINDS = ("lump", "pit", "ledge", "spall", "joint", "rough_patch", "bug_holes")


@dataclass(frozen=True)
class Hazard:
    """One hazard: its kind, centre (x, y) (m, M), size (radius or half-side, m), height (m: + a
    bump or raised ledge, - a pit, recess or groove depth) and heading (rad, for ledges and
    joints); ``seed`` draws its irregular parts (spall outline, rough field, holes)."""

    kind: str
    centre_m: tuple[float, float]
    size_m: float
    height_m: float
    heading_rad: float = 0.0
    seed: int = 0

    def as_dict(self) -> dict:
        return asdict(self)

    def moved(self, dx_m: float, dy_m: float) -> Hazard:
        """The same hazard with its centre moved by (dx, dy) (m)."""
        x, y = self.centre_m
        return Hazard(self.kind, (x + dx_m, y + dy_m), self.size_m, self.height_m,
                      self.heading_rad, self.seed)  # fmt: skip


def draw_hazard(rng: np.random.Generator, kind: str, centre_m: tuple[float, float]) -> Hazard:
    """A hazard of ``kind`` at ``centre_m`` with its size and height drawn from the ranges of the
    adhesion spec (4.1, 4.2) and the field's defect classes."""
    seed = int(rng.integers(0, 2**31))
    if kind == "lump":  # a concrete runner or patch repair
        return Hazard(kind, centre_m, rng.uniform(0.10, 0.18), rng.uniform(0.030, 0.045), seed=seed)
    if kind == "pit":
        return Hazard(
            kind, centre_m, rng.uniform(0.10, 0.18), -rng.uniform(0.025, 0.040), seed=seed
        )
    if kind == "ledge":  # a formwork offset: a raised or sunken panel, 2-20 mm (spec 4.2)
        height = rng.uniform(0.008, 0.020) * rng.choice([-1.0, 1.0])
        return Hazard(
            kind, centre_m, rng.uniform(0.15, 0.30), height, rng.uniform(0, math.pi), seed
        )
    if kind == "spall":
        return Hazard(
            kind, centre_m, rng.uniform(0.06, 0.12), -rng.uniform(0.010, 0.025), seed=seed
        )
    if kind == "joint":  # an open construction joint across the route, 5-20 mm wide (spec 4.2)
        heading = rng.uniform(-0.5, 0.5)  # across a route up the wall, within +-30 deg
        return Hazard(kind, centre_m, rng.uniform(0.4, 0.7), -rng.uniform(0.010, 0.020), heading,
                      seed)  # fmt: skip
    if kind == "rough_patch":  # a scarified / exposed-aggregate patch of class C3
        return Hazard(kind, centre_m, rng.uniform(0.20, 0.35), 0.0, seed=seed)
    if kind == "bug_holes":  # a dense field of surface voids, up to 15 mm across (ACI 347)
        return Hazard(kind, centre_m, rng.uniform(0.20, 0.35), -0.006, seed=seed)
    raise ValueError(f"unknown hazard kind {kind!r} (known: {', '.join(HAZARD_KINDS)})")


def add_hazard(wall: Wall, hazard: Hazard) -> None:
    """Put the hazard into the wall's heights (and its sub-grid roughness, defect ducts), in place."""
    h, res, origin = wall.heights_m, wall.resolution_m, wall.origin_m
    rng = np.random.default_rng(hazard.seed)
    cx, cy = hazard.centre_m
    size = hazard.size_m
    if hazard.kind in ("lump", "pit"):
        add_pits(
            h, res, origin, np.array([[cx, cy]]), np.array([size]), np.array([-hazard.height_m])
        )
    elif hazard.kind == "ledge":
        r0, r1, c0, c1 = _window(h.shape, res, origin, cx - 1.5 * size, cx + 1.5 * size,
                                 cy - 1.5 * size, cy + 1.5 * size)  # fmt: skip
        x, y = _centres(res, origin, r0, r1, c0, c1)
        c, s = math.cos(hazard.heading_rad), math.sin(hazard.heading_rad)
        u, v = (x - cx) * c + (y - cy) * s, -(x - cx) * s + (y - cy) * c
        inside = size - np.maximum(np.abs(u), np.abs(v))  # > 0 inside the square panel
        h[r0:r1, c0:c1] += hazard.height_m * 0.5 * (1.0 + np.tanh(inside / 0.001))
    elif hazard.kind == "spall":
        add_spall(h, res, origin, rng, (cx, cy), 2 * size, -hazard.height_m)
    elif hazard.kind == "joint":
        direction = np.array([math.cos(hazard.heading_rad), math.sin(hazard.heading_rad)])
        start = np.array([cx, cy]) - size * direction
        verts = crack_polyline(rng, tuple(start), hazard.heading_rad, 2 * size, step_m=0.004,
                               turn_sigma_rad=0.02)  # fmt: skip
        width = rng.uniform(0.005, 0.02)
        widths, depths = np.full(len(verts), width), np.full(len(verts), -hazard.height_m)
        carve_linear_defect(h, wall.crack_fill_m, res, origin, verts, widths, depths)
        wall.defects.add(verts, widths, depths)
    elif hazard.kind in ("rough_patch", "bug_holes"):
        r0, r1, c0, c1 = _window(h.shape, res, origin, cx - size, cx + size, cy - size, cy + size)
        x, y = _centres(res, origin, r0, r1, c0, c1)
        disc = np.hypot(x - cx, y - cy) <= size
        if hazard.kind == "rough_patch":
            c3 = CLASSES["C3"]
            sq = rng.uniform(*c3.sa_range_m) / GAUSSIAN_SA_OVER_SQ
            field = gaussian_random_field((r1 - r0, c1 - c0), res, sq, 0.004, rng)
            h[r0:r1, c0:c1] += np.where(disc, field, 0.0)
            sq_sub = rng.uniform(*c3.sq_sub_range_m)
            wall.sq_sub_m[r0:r1, c0:c1] = np.where(disc, sq_sub, wall.sq_sub_m[r0:r1, c0:c1])
        else:
            n = int(rng.poisson(rng.uniform(150.0, 600.0) * math.pi * size**2))
            r = size * np.sqrt(rng.random(n))
            a = rng.uniform(0, 2 * math.pi, n)
            centres = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])
            add_pits(h, res, origin, centres, rng.uniform(0.001, 0.0075, n),
                     rng.uniform(0.001, -hazard.height_m, n))  # fmt: skip
    else:
        raise ValueError(f"unknown hazard kind {hazard.kind!r}")
    wall.metadata.setdefault("hazards", []).append(hazard.as_dict())


@dataclass(frozen=True)
class HazardMission:
    """A seeded hazard mission: the wall (realistic, class, seed), its inclination (deg), the route
    (waypoints (x, y), m) and the hazards on it, in the order the route meets them."""

    seed: int
    roughness_class: str
    inclination_deg: float
    wall_seed: int
    wall_size_m: tuple[float, float]
    wall_origin_m: tuple[float, float]
    route_m: tuple[tuple[float, float], ...]
    hazards: tuple[Hazard, ...]

    @property
    def kinds(self) -> str:
        """The hazards' kinds, ``+``-joined in the order the route meets them."""
        return "+".join(h.kind for h in self.hazards)

    def wall(self) -> Wall:
        wall = generate_wall(WallSpec("realistic", self.roughness_class, self.wall_seed,
                                      self.wall_size_m, self.wall_origin_m, 0.001))  # fmt: skip
        for hazard in self.hazards:
            add_hazard(wall, hazard)
        return wall

    def config_data(self, base: dict) -> dict:
        """A config (as a dict) for this mission: ``base`` with the mission's wall size, map,
        inclination and route (the wall itself comes from :meth:`wall`, saved to a file)."""
        data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
        data["georeference"] = {**data.get("georeference", {}),
                                "wall_inclination_deg": self.inclination_deg}  # fmt: skip
        data["map"] = {**data.get("map", {}), "size_m": list(self.wall_size_m),
                       "origin_m": list(self.wall_origin_m)}  # fmt: skip
        sim = dict(data.get("sim", {}))
        sim["wall"] = {**sim.get("wall", {}), "size_m": list(self.wall_size_m),
                       "origin_m": list(self.wall_origin_m)}  # fmt: skip
        data["sim"] = sim
        data["mission"] = {**data.get("mission", {}), "kind": "waypoints",
                           "waypoints_m": [list(p) for p in self.route_m]}  # fmt: skip
        return data


MISSION_CLASSES = ("C0", "C1", "C2", "C3")
MISSION_INCLINATIONS_DEG = (90.0, 45.0, 135.0, 0.0, 90.0)
# where along the route (fractions of its length) the first and the second hazard are placed:
# past the seal's reach at the start, apart from each other
HAZARD_SPANS = ((0.4, 0.7), (0.75, 0.95))
HAZARD_ASIDE_M = 0.25  # a hazard's centre is at most this far beside the route
MIN_WALL_WIDTH_M = 1.0  # the seal and a hazard beside the route
DEFAULT_WALL_WIDTH_M = 2.0  # the missions' walls across the route, unless told (m)


def hazard_mission(
    seed: int,
    kind: str | None = None,
    route_length_m: float = 2.6,
    hazards: int = 1,
    wall_width_m: float = DEFAULT_WALL_WIDTH_M,
) -> HazardMission:
    """Mission ``seed``: the class, inclination and hazard kind cycle with the seed (so any 20
    consecutive seeds cover every class, four inclinations and every kind); the wall seed, the
    hazard's place (40-70 % along the route, up to 0.25 m beside it) and its size are drawn.
    ``hazards`` = 2 adds a second hazard 75-95 % along the route, of the kind three places on
    in the cycle (``kind`` names the first one's only); the first hazard and the wall are the
    same as with one. ``wall_width_m``: the wall's width across the route, which runs up its
    middle (room for detours: the seal's centre stays its radius and a margin inside the wall);
    the hazards are placed alike, but a wall of another size is another draw of the
    generator."""
    if not 1 <= hazards <= len(HAZARD_SPANS):
        raise ValueError(f"hazards must be 1 to {len(HAZARD_SPANS)}, got {hazards}")
    if not wall_width_m >= MIN_WALL_WIDTH_M:
        raise ValueError(f"wall_width_m must be at least {MIN_WALL_WIDTH_M} (the seal and a "
                         f"hazard beside the route), got {wall_width_m}")  # fmt: skip
    rng = np.random.default_rng([seed, 2026])
    width, height = float(wall_width_m), route_length_m + 1.4
    origin = (-width / 2, -0.5)
    start, end = (0.0, origin[1] + 0.9), (0.0, origin[1] + 0.9 + route_length_m)

    def place(k: int) -> tuple[float, float]:  # hazard k's centre, drawn within its span
        along = rng.uniform(*HAZARD_SPANS[k]) * route_length_m
        return float(rng.uniform(-HAZARD_ASIDE_M, HAZARD_ASIDE_M)), start[1] + along

    centre = place(0)
    kinds = [kind or HAZARD_KINDS[seed % len(HAZARD_KINDS)]]
    kinds += [HAZARD_KINDS[(seed + 3 * k) % len(HAZARD_KINDS)] for k in range(1, hazards)]
    wall_seed = int(rng.integers(1000, 100000))
    placed = [draw_hazard(rng, kinds[0], centre)]
    for k in range(1, hazards):
        placed.append(draw_hazard(rng, kinds[k], place(k)))
    return HazardMission(
        seed=seed,
        roughness_class=MISSION_CLASSES[seed % len(MISSION_CLASSES)],
        inclination_deg=MISSION_INCLINATIONS_DEG[seed % len(MISSION_INCLINATIONS_DEG)],
        wall_seed=wall_seed,
        wall_size_m=(width, height),
        wall_origin_m=origin,
        route_m=(start, end),
        hazards=tuple(placed),
    )
