"""Sampling geometry of the seals, chambers and wheels in the body frame B (x forward, y left,
z away from the wall), built once per (RobotGeometry, AdhesionParams): the radial lines across the
outer seal, the chamber areas and centroids, the inner-seal edges, the wheel patches."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from travmap.config import AdhesionParams, RobotGeometry


@dataclass(frozen=True)
class SealLayout:
    """Sampling geometry of the seals, chambers and wheels in the body frame.

    Chamber index 0..n-1: the outer sectors (sector k centred on
    first_chamber_angle + k 360/n deg); index n: the central chamber.
    """

    n_outer: int
    line_angle_rad: np.ndarray  # (L,) radial line angles in B
    line_chamber: np.ndarray  # (L,) outer chamber of each line
    line_dtheta_rad: float  # angular width of one line
    radii_m: np.ndarray  # (S,) sample radii across the seal, R_in .. R_out
    radial_weight_m: np.ndarray  # (S,) trapezoid weights of the radial integral
    wheel_xy_m: np.ndarray  # (3, 2) wheel centres in B
    wheel_offsets_m: np.ndarray  # (P, 2) patch sample offsets around a wheel centre
    chamber_area_m2: np.ndarray  # (n + 1,)
    chamber_centroid_m: np.ndarray  # (n + 1, 2)
    edge_i: np.ndarray  # (E,) inner-seal edges between chambers i and j
    edge_j: np.ndarray
    edge_length_m: np.ndarray  # (E,) seal length along the edge
    edge_path_m: np.ndarray  # (E,) flow path length (seal width)
    r_out_m: float
    r_in_m: float

    @classmethod
    def build(cls, geometry: RobotGeometry, params: AdhesionParams) -> SealLayout:
        """The layout for a geometry and parameters (cached: both are immutable)."""
        return _build_layout(geometry, params)

    @classmethod
    def _build(cls, geometry: RobotGeometry, params: AdhesionParams) -> SealLayout:
        r_in, r_out = geometry.outer_seal_inner_radius_m, geometry.outer_seal_outer_radius_m
        n = geometry.n_outer_chambers
        n_lines = max(int(math.ceil(2 * math.pi * r_out / params.seal_line_spacing_m)), 4 * n)
        n_lines += (-n_lines) % n  # the same number of lines per chamber
        dtheta = 2 * math.pi / n_lines
        first = math.radians(geometry.first_chamber_angle_deg)
        step = 2 * math.pi / n
        angles = first - 0.5 * step + (np.arange(n_lines) + 0.5) * dtheta
        chamber = (np.arange(n_lines) * n) // n_lines
        n_r = max(int(math.ceil((r_out - r_in) / params.seal_radial_spacing_m)) + 1, 3)
        radii = np.linspace(r_in, r_out, n_r)
        weights = np.full(n_r, radii[1] - radii[0])
        weights[[0, -1]] *= 0.5
        # Wheel patch samples: length along B x (the driving direction), width along B y.
        sx = np.arange(
            -0.5 * geometry.wheel_patch_length_m,
            0.5 * geometry.wheel_patch_length_m + 1e-12,
            params.seal_radial_spacing_m,
        )
        sy = np.arange(
            -0.5 * geometry.wheel_patch_width_m,
            0.5 * geometry.wheel_patch_width_m + 1e-12,
            params.seal_radial_spacing_m,
        )
        offsets = np.stack(np.meshgrid(sx, sy, indexing="ij"), axis=-1).reshape(-1, 2)
        chamber_angles = geometry.chamber_angles_rad
        centroid_r = geometry.outer_chamber_centroid_radius_m
        areas = np.append(
            np.full(n, geometry.outer_chamber_area_m2), geometry.central_chamber_area_m2
        )
        centroids = np.vstack(
            [
                centroid_r * np.stack([np.cos(chamber_angles), np.sin(chamber_angles)], 1),
                np.zeros((1, 2)),
            ]
        )
        ring_mid = geometry.inner_seal_radius_m + 0.5 * geometry.inner_seal_width_m
        sep_len = r_in - geometry.outer_chamber_inner_radius_m
        edge_i = np.concatenate([np.arange(n), np.arange(n)])
        edge_j = np.concatenate([np.full(n, n), (np.arange(n) + 1) % n])
        edge_length = np.concatenate([np.full(n, 2 * math.pi * ring_mid / n), np.full(n, sep_len)])
        edge_path = np.concatenate(
            [np.full(n, geometry.inner_seal_width_m), np.full(n, geometry.separator_width_m)]
        )
        return cls(
            n_outer=n,
            line_angle_rad=angles,
            line_chamber=chamber.astype(np.int64),
            line_dtheta_rad=dtheta,
            radii_m=radii,
            radial_weight_m=weights,
            wheel_xy_m=geometry.wheel_positions_m,
            wheel_offsets_m=offsets,
            chamber_area_m2=areas,
            chamber_centroid_m=centroids,
            edge_i=edge_i.astype(np.int64),
            edge_j=edge_j.astype(np.int64),
            edge_length_m=edge_length,
            edge_path_m=edge_path,
            r_out_m=r_out,
            r_in_m=r_in,
        )

    @property
    def seal_area_m2(self) -> float:
        return math.pi * (self.r_out_m**2 - self.r_in_m**2)


@functools.lru_cache(maxsize=32)
def _build_layout(geometry: RobotGeometry, params: AdhesionParams) -> SealLayout:
    return SealLayout._build(geometry, params)


def seal_margin_m(seal_radius_m: float, resolution_m: float) -> float:
    """How far a robot centre must stay inside a wall's edges for its whole outer seal (radius
    ``seal_radius_m``) to lie on the wall's height grid (cell ``resolution_m``), in m: the radius
    and two cells (the bilinear samples of the seal's outer edge)."""
    return seal_radius_m + 2 * resolution_m


def seal_on_wall(
    xy_m: np.ndarray, origin_m, size_m, resolution_m: float, seal_radius_m: float
) -> np.ndarray:
    """True where a robot centred at (x, y) (N, 2) (m, map frame) keeps its seal on a wall with
    lower-left corner ``origin_m`` and extent ``size_m`` (x, y) (m)."""
    xy = np.atleast_2d(np.asarray(xy_m, dtype=float))
    margin = seal_margin_m(seal_radius_m, resolution_m)
    lo = np.asarray(origin_m, dtype=float) + margin
    hi = np.asarray(origin_m, dtype=float) + np.asarray(size_m, dtype=float) - margin
    return np.all((xy >= lo) & (xy <= hi), axis=1)
