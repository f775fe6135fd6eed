"""The elevation map, its fusion, and the georeference of the map frame M."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pydantic import Field, field_validator, model_validator

from travmap.config.base import NonNegativeFloat, PositiveFloat, _Section


class MapConfig(_Section):
    """The elevation map in the wall frame M and its fusion parameters (specs/mapping.md).

    Grids are indexed [row, col] = [iy, ix]; cell (iy, ix) has its centre at
    origin + ((ix + 0.5) res, (iy + 0.5) res) in M.
    """

    resolution_m: PositiveFloat = Field(0.005, description="Cell size (m).")
    size_m: tuple[PositiveFloat, PositiveFloat] = Field(
        (4.0, 4.0), description="Map extent (x along the wall, y up the wall) (m)."
    )
    origin_m: tuple[float, float] = Field(
        (-2.0, -0.5), description="Map-frame (x, y) of the lower-left corner of cell (0, 0) (m)."
    )
    gate_sigma: PositiveFloat = Field(
        3.0, description="Mahalanobis gate on |h_f - h| / sqrt(var + var_f) (dimensionless)."
    )
    gate_reset_frames: int = Field(
        3, ge=1, description="Consecutive gated frames after which a cell is re-initialised."
    )
    gate_inflation: NonNegativeFloat = Field(
        0.1, description="Variance inflation of a gated cell: factor x squared residual."
    )
    process_noise_m2_per_s: NonNegativeFloat = Field(
        0.0, description="Height process noise q added as q * dt to observed cells (m^2/s)."
    )
    interpolation_max_gap_m: NonNegativeFloat = Field(
        0.05, description="Largest occluded gap filled by linear interpolation (m); 0 disables."
    )
    interpolation_variance_gain: NonNegativeFloat = Field(
        1.0, description="g in var = var_neighbours + (g Sdq_local d)^2 for interpolated cells."
    )
    cell_sigma_floor_m: NonNegativeFloat = Field(
        0.0006,
        description="Floor of a cell's height sigma (m): the irreducible error of a cell's mean height (the "
        "points of every frame sample the same detail of the cell, so it does not average out). 0.6 mm "
        "calibrates the map on simulated C1 walls (68 % / 95 % of true heights within 1 / 2 sigma).",
    )
    subcell_variance_gain: NonNegativeFloat = Field(
        1.0,
        description="Adds this times the spread of a frame's points within a cell, beyond their noise, to "
        "the cell's frame variance: a cell across a step or an edge mixes heights.",
    )
    pose_floor_gain: NonNegativeFloat = Field(
        0.1,
        description="A cell's variance stays above this share of its latest frame's pose variance: the pose "
        "errors of consecutive frames are correlated and do not average down (0 = treat them as independent).",
    )
    pose_slope_variance: bool = Field(
        False,
        description="Carry the pose error along the wall into a cell's variance floors through the surface's "
        "slope (the frame's own height gradient, its noise taken out): on a wall steep at the cell's scale, a "
        "millimetre of position error is a millimetre of height error at a fixed cell, common to the frames "
        "and not removed by levelling a region. Off by default: with the smoother's in-plane sigma it turns "
        "C1 maps conservative (README: Status, near-field sensing).",
    )
    icp: bool = Field(
        True,
        description="Register each keyframe's cloud to the previous keyframe's (open3d point-to-plane ICP).",
    )
    frame_inclinometer: bool = Field(
        False,
        description="Fuse each frame at its pose corrected by the latest inclinometer reading (an "
        "extended Kalman update of the tilt between keyframes); off: a frame takes its tilt "
        "from the newest keyframe.",
    )
    icp_voxel_m: PositiveFloat = Field(
        0.02, description="Voxel size the ICP clouds are thinned to (m)."
    )
    keyframe_distance_m: PositiveFloat = Field(
        0.05, description="Keyframe spacing by distance (m)."
    )
    keyframe_angle_deg: PositiveFloat = Field(
        5.0, description="Keyframe spacing by rotation (deg)."
    )
    refuse_translation_m: PositiveFloat = Field(
        0.002, description="Re-fuse a keyframe's cells when the smoother moves it further (m)."
    )
    refuse_rotation_deg: PositiveFloat = Field(
        0.1, description="Re-fuse a keyframe's cells when the smoother rotates it further (deg)."
    )
    refuse_frames_per_frame: int = Field(
        8,
        ge=2,
        description="A re-fusion runs in steps of at most this many stored frames, one step per "
        "camera frame, off the message path (the frame step stays bounded); the re-fused cells "
        "replace the old ones when all its frames are in.",
    )
    tile_cells: int = Field(
        0,
        ge=0,
        description="0: the map is one array per layer. N >= 8: the map is kept in N x N-cell tiles, "
        "the latest-used tiles_in_memory in memory and the rest on disk in tile_dir (large walls).",
    )
    tiles_in_memory: int = Field(
        64, ge=4, description="Tiles held in memory by a tiled map (each N x N x 24 bytes)."
    )
    tile_dir: Path | None = Field(
        None, description="Folder for the tiles of a tiled map (default: a temporary folder)."
    )
    refuse_max_frames: int = Field(
        40,
        ge=1,
        description="A re-fusion re-fuses at most this many stored frames (the latest); older "
        "contributions to the cells they see are dropped (their variance grows, never shrinks), "
        "cells only older frames saw keep their values; this bounds the cost when the robot "
        "revisits a place.",
    )
    smoother_window_keyframes: int = Field(
        300,
        ge=2,
        description="The smoother reads back and watches for re-fusion only the latest keyframes; "
        "older ones keep their estimate (bounded work per update on long missions).",
    )
    alignment_min_cells: int = Field(
        200,
        ge=6,
        description="A camera with align_to_map aligns a frame to the map only where it overlaps "
        "at least this many measured cells; otherwise the frame is fused as it is.",
    )
    alignment_shift_prior_m: PositiveFloat = Field(
        0.002,
        description="Prior sigma of a frame's in-plane shift in the alignment (m): on a flat wall "
        "the shift is not observable and stays near 0.",
    )
    alignment_max_correction_m: PositiveFloat = Field(
        0.005,
        description="An alignment that would move a frame's points by more than this (height "
        "offset plus tilt over the frame, or shift) is not applied and is counted (m): a pose "
        "error that large is the smoother's to fix, not the map's.",
    )
    occlusion_bound_sigma: PositiveFloat = Field(
        3.0,
        description="How far above a ray (in sigmas of the cell and the ray's point) a cell must "
        "be to be bounded by it.",
    )
    occlusion_bound_gain: NonNegativeFloat = Field(
        1.0,
        description="A bounded cell's variance grows by (this * how far it was above the ray)^2: "
        "the wall may lie that much deeper again.",
    )
    occlusion_bound_ray_step: int = Field(
        4,
        ge=1,
        description="The occlusion bound traces every n-th point's ray: it needs a few rays per "
        "cell, and a near-field camera has tens.",
    )
    occlusion_bound_max_rise_m: PositiveFloat = Field(
        0.03,
        description="A ray is traced back from its hit until it is this far above it (m); it "
        "bounds only the cells it passes below that.",
    )
    frame_max_age_s: PositiveFloat = Field(
        0.25,
        description="A camera frame older than the latest odometry by more than this is late: it "
        "is left out and counted (fused at the robot's latest pose it would land where the robot "
        "no longer was) (s).",
    )
    odometry_max_speed_m_s: PositiveFloat = Field(
        0.5,
        description="An odometry step faster than this is a glitch (a jump the robot cannot make): it is "
        "counted and left out, the odometry is re-based on the last good reading (m/s).",
    )
    odometry_max_turn_rate_deg_s: PositiveFloat = Field(
        90.0, description="The same guard on the heading rate of the odometry (deg/s)."
    )

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape (n_rows = ny, n_cols = nx)."""
        return (
            int(round(self.size_m[1] / self.resolution_m)),
            int(round(self.size_m[0] / self.resolution_m)),
        )


class LocalizationConfig(_Section):
    """The noise the pose smoother assumes for the robot's own sensors (specs/mapping.md 4).

    A property of the robot's odometry, inclinometer and georeference fixes, so a replay of a real
    recording carries its own; the simulator's noise (``sim.sensors``) is the truth it is tested
    against and is configured apart.
    """

    odometry_noise_fraction: PositiveFloat = Field(
        0.01, description="Wheel odometry: translation noise per metre driven, as a fraction."
    )
    odometry_slip_fraction: NonNegativeFloat = Field(
        0.02,
        description="Wheel odometry: systematic under-reading from slip, as a fraction; the "
        "smoother adds it to the noise.",
    )
    odometry_heading_noise_deg_per_m: PositiveFloat = Field(
        0.5, description="Wheel odometry: heading random walk (deg per sqrt(m))."
    )
    inclinometer_noise_deg: PositiveFloat = Field(
        0.05, description="Inclinometer noise, standard deviation per axis (deg)."
    )
    fix_noise_m: PositiveFloat = Field(
        0.003, description="Georeference fix noise per axis, as the smoother weighs it (m)."
    )


class GeoreferenceConfig(_Section):
    """Pose of the wall frame M in a named CRS: the transform T_geo_map.

    Give either ``T_geo_map`` (a 4x4 rigid transform, rows of the matrix) or the
    wall description ``origin_m`` + ``wall_normal_azimuth_deg`` +
    ``wall_inclination_deg``, from which T_geo_map is built: M z is the wall
    normal, M y the up-slope direction in the wall plane, M x = y cross z. The
    CRS axes are taken as (east, north, up), as for a projected CRS with heights.
    """

    crs: str = Field("EPSG:32632", description="CRS of the global frame (anything pyproj reads).")
    origin_m: tuple[float, float, float] = Field(
        (410000.0, 5478000.0, 240.0),
        description="Map origin in the CRS: easting, northing, height (m).",
    )
    wall_normal_azimuth_deg: float = Field(
        180.0,
        description="Horizontal direction the wall faces (its normal), clockwise from north (deg).",
    )
    wall_inclination_deg: float = Field(
        90.0,
        ge=0,
        le=180,
        description="Angle between the wall normal and the upward vertical: floor 0, wall 90, ceiling 180 (deg).",
    )
    T_geo_map: (
        tuple[
            tuple[float, float, float, float],
            tuple[float, float, float, float],
            tuple[float, float, float, float],
            tuple[float, float, float, float],
        ]
        | None
    ) = Field(None, description="Explicit 4x4 T_geo_map; overrides the wall description.")

    @field_validator("crs")
    @classmethod
    def _known_crs(cls, v: str) -> str:
        from pyproj import CRS
        from pyproj.exceptions import CRSError

        try:
            CRS.from_user_input(v)
        except CRSError as exc:
            raise ValueError(f"unknown CRS {v!r} ({exc})") from None
        return v

    @model_validator(mode="after")
    def _check_transform(self) -> GeoreferenceConfig:
        if self.T_geo_map is not None:
            wall_fields = {"origin_m", "wall_normal_azimuth_deg", "wall_inclination_deg"}
            both = wall_fields & self.model_fields_set
            if both:
                raise ValueError(
                    "give either T_geo_map or the wall description, not both "
                    f"(also set: {', '.join(sorted(both))})"
                )
            from travmap.frames import check_rigid

            check_rigid(np.asarray(self.T_geo_map, dtype=float), "T_geo_map")
        return self

    @property
    def transform(self) -> np.ndarray:
        """T_geo_map as a 4x4 array."""
        if self.T_geo_map is not None:
            return np.asarray(self.T_geo_map, dtype=float)
        from travmap.frames import wall_transform

        return wall_transform(
            self.origin_m,
            math.radians(self.wall_normal_azimuth_deg),
            math.radians(self.wall_inclination_deg),
        )
