"""Configuration: one pydantic model per concern, composed into one :class:`Config`.

Every field carries its unit in its name (``resolution_m``) or its description.
Unknown keys are rejected everywhere (``extra="forbid"``): a misspelt key is an
error, never silently ignored. :func:`load_config` reads YAML and reports every
problem with the file, the dotted key path and what was expected.

Frames and conventions are those of DESIGN.md section 3: the map frame M is
wall-aligned (x along the wall, y up the wall, z the wall normal toward the
robot), SI units inside the code, degrees only in fields named ``*_deg``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from travmap.errors import ConfigError

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]


class _Section(BaseModel):
    """Base of every config section: strict keys, immutable, defaults validated."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


# --------------------------------------------------------------------------- robot


class RobotGeometry(_Section):
    """Geometry and mass of the CROMSCI-like robot, in the body frame B.

    The single source of geometry: the feature extractor's ring mask and the
    physics model's seal, chambers and wheels are all built from this section.
    Body frame B: x forward, y left, z away from the wall; origin at the robot
    centre on the wall plane.
    """

    outer_seal_inner_radius_m: PositiveFloat = Field(
        0.36,
        description="Inner radius of the outer seal annulus (m); the ring mask's inner radius.",
    )
    outer_seal_outer_radius_m: PositiveFloat = Field(
        0.40,
        description="Outer radius of the outer seal annulus (m); the ring mask's outer radius.",
    )
    inner_seal_radius_m: PositiveFloat = Field(
        0.15, description="Radius of the central chamber's ring seal, r_c (m)."
    )
    inner_seal_width_m: PositiveFloat = Field(
        0.02, description="Width of the central ring seal, w_i (m)."
    )
    separator_width_m: PositiveFloat = Field(
        0.02, description="Width of each radial separator between outer chambers (m)."
    )
    n_outer_chambers: int = Field(
        6,
        ge=2,
        le=24,
        description="Number of outer sector chambers (the central one comes on top).",
    )
    first_chamber_angle_deg: float = Field(
        30.0,
        description="Centre angle of outer chamber 1, from body +x toward +y (deg); the others follow "
        "every 360/n deg (default: 30, 90, ..., 330; chamber 6 at 330 deg as in the spec's scenarios).",
    )
    chamber_height_m: PositiveFloat = Field(
        0.03, description="Chamber height; chamber volume = area x height (m)."
    )
    wheel_circle_radius_m: PositiveFloat = Field(
        0.22, description="Radius r_w of the circle the wheel contacts lie on (m)."
    )
    wheel_angles_deg: tuple[float, float, float] = Field(
        (90.0, 210.0, 330.0), description="Angles of the three wheels from body +x toward +y (deg)."
    )
    wheel_patch_length_m: PositiveFloat = Field(
        0.03, description="Wheel contact patch length, along the wheel's rolling direction (m)."
    )
    wheel_patch_width_m: PositiveFloat = Field(0.01, description="Wheel contact patch width (m).")
    mass_kg: PositiveFloat = Field(45.0, description="Total robot mass (kg).")
    cog_height_m: NonNegativeFloat = Field(
        0.15, description="Height of the centre of gravity above the wall plane, h_cg (m)."
    )
    cog_offset_m: tuple[float, float] = Field(
        (0.0, 0.0), description="Lateral offset (x, y) of the centre of gravity in B (m)."
    )

    @model_validator(mode="after")
    def _check_layout(self) -> RobotGeometry:
        if self.outer_seal_inner_radius_m >= self.outer_seal_outer_radius_m:
            raise ValueError(
                "outer_seal_inner_radius_m must be smaller than outer_seal_outer_radius_m "
                f"(got {self.outer_seal_inner_radius_m} >= {self.outer_seal_outer_radius_m})"
            )
        if self.inner_seal_radius_m + self.inner_seal_width_m >= self.outer_seal_inner_radius_m:
            raise ValueError(
                "inner_seal_radius_m + inner_seal_width_m must stay inside the outer seal "
                f"(got {self.inner_seal_radius_m + self.inner_seal_width_m:.4f} m >= "
                f"outer_seal_inner_radius_m {self.outer_seal_inner_radius_m} m)"
            )
        if self.outer_chamber_area_m2 <= 0:
            raise ValueError(
                "separator_width_m is too large: the separators leave no outer chamber area "
                f"(separator_width_m={self.separator_width_m}, n_outer_chambers="
                f"{self.n_outer_chambers})"
            )
        if self.wheel_circle_radius_m >= self.outer_seal_inner_radius_m:
            raise ValueError(
                "wheel_circle_radius_m must lie inside the outer seal "
                f"(got {self.wheel_circle_radius_m} >= {self.outer_seal_inner_radius_m})"
            )
        return self

    @property
    def central_chamber_area_m2(self) -> float:
        """Area of the central chamber, pi r_c^2 (m^2)."""
        return math.pi * self.inner_seal_radius_m**2

    @property
    def outer_chamber_inner_radius_m(self) -> float:
        """Inner radius of the outer chambers: the central seal's outer edge (m)."""
        return self.inner_seal_radius_m + self.inner_seal_width_m

    @property
    def outer_chamber_area_m2(self) -> float:
        """Area of one outer sector chamber: annulus minus separators, divided by n (m^2)."""
        r1, r2 = self.outer_chamber_inner_radius_m, self.outer_seal_inner_radius_m
        annulus = math.pi * (r2**2 - r1**2)
        separators = self.n_outer_chambers * self.separator_width_m * (r2 - r1)
        return (annulus - separators) / self.n_outer_chambers

    @property
    def outer_chamber_centroid_radius_m(self) -> float:
        """Centroid radius of one outer annular sector (m)."""
        r1, r2 = self.outer_chamber_inner_radius_m, self.outer_seal_inner_radius_m
        half = math.pi / self.n_outer_chambers
        return (2.0 / 3.0) * (r2**3 - r1**3) / (r2**2 - r1**2) * math.sin(half) / half

    @property
    def chamber_angles_rad(self) -> np.ndarray:
        """Centre angles of the outer chambers in B, shape (n_outer_chambers,) (rad)."""
        step = 2.0 * math.pi / self.n_outer_chambers
        return math.radians(self.first_chamber_angle_deg) + step * np.arange(self.n_outer_chambers)

    @property
    def wheel_positions_m(self) -> np.ndarray:
        """Wheel contact centres in B, shape (3, 2) as (x, y) (m)."""
        a = np.radians(np.asarray(self.wheel_angles_deg))
        return self.wheel_circle_radius_m * np.stack([np.cos(a), np.sin(a)], axis=1)

    @property
    def outer_seal_width_m(self) -> float:
        """Width of the outer seal annulus, w_s (m)."""
        return self.outer_seal_outer_radius_m - self.outer_seal_inner_radius_m


# --------------------------------------------------------------------------- adhesion


class AdhesionParams(_Section):
    """Physics of the seal, chambers, pump and the adhesion score (specs/adhesion_model.md 5.2)."""

    lip_protrusion_m: NonNegativeFloat = Field(
        0.005, description="Nominal seal lip protrusion beyond the wheel plane, delta0 (m)."
    )
    seal_travel_m: PositiveFloat = Field(
        0.015, description="Seal travel before it bottoms out, delta_max (m)."
    )
    winkler_stiffness_pa_per_m: PositiveFloat = Field(
        1.0e6, description="Winkler foundation stiffness of the seal, k_w (Pa/m)."
    )
    contact_pressure_cap_pa: PositiveFloat = Field(
        1.0e4, description="Cap of the elastic contact pressure, q_max (Pa) (~inflation pressure)."
    )
    bridging_radius_m: PositiveFloat = Field(
        0.015, description="Seal tube radius r_t for the conformed envelope (m)."
    )
    pressure_share: Fraction = Field(
        0.5, description="Fraction kappa of the seal-bin pressure difference carried by the seal."
    )
    seal_friction: NonNegativeFloat = Field(
        0.3, description="Sliding friction coefficient mu_s of the seal."
    )
    seal_friction_static: NonNegativeFloat = Field(
        0.4, description="Static friction coefficient mu_s,s of the seal."
    )
    wheel_friction: NonNegativeFloat = Field(
        0.6, description="Wheel friction mu_w on dry concrete."
    )
    wheel_friction_wet: NonNegativeFloat = Field(
        0.45, description="Wheel friction mu_w on wet concrete."
    )
    subgrid_gap_factor: NonNegativeFloat = Field(
        1.0, description="c_r: sub-grid roughness gap = c_r * Sq_sub * exp(-q / q_0)."
    )
    subgrid_pressure_scale_pa: PositiveFloat = Field(
        1.0e4, description="q_0 of the sub-grid roughness gap (Pa)."
    )
    air_density_kg_m3: PositiveFloat = Field(1.2, description="Air density rho (kg/m^3).")
    air_viscosity_pa_s: PositiveFloat = Field(
        1.8e-5, description="Dynamic viscosity of air mu (Pa s)."
    )
    discharge_coefficient: PositiveFloat = Field(
        0.6, description="Orifice discharge coefficient C_d."
    )
    gas_constant_j_per_kg_k: PositiveFloat = Field(
        287.0, description="Specific gas constant of air R."
    )
    temperature_k: PositiveFloat = Field(293.0, description="Air temperature T (K).")
    n_pumps: int = Field(3, ge=1, description="Number of vacuum motors N_p in parallel.")
    pump_max_flow_m3_s: PositiveFloat = Field(
        0.045, description="Open-orifice flow of one motor, Q_max,1 (m^3/s)."
    )
    pump_max_underpressure_pa: PositiveFloat = Field(
        23000.0, description="Sealed underpressure of the motors, Delta p_max (Pa)."
    )
    pump_curve_exponent: PositiveFloat = Field(
        1.0, description="Exponent n of the pump curve Q = N_p Q_max (1 - (u/u_max)^n)."
    )
    reservoir_volume_m3: PositiveFloat = Field(
        0.020, description="Vacuum reservoir volume V_r (m^3)."
    )
    valve_max_area_m2: PositiveFloat = Field(
        4.0e-4, description="Fully open valve area per chamber, A_v,max (m^2)."
    )
    valve_time_constant_s: PositiveFloat = Field(0.05, description="Valve time constant tau_v (s).")
    setpoint_underpressure_pa: PositiveFloat = Field(
        6000.0, description="Chamber underpressure setpoint u_set (Pa)."
    )
    max_underpressure_pa: PositiveFloat = Field(
        15000.0, description="Highest allowed chamber setpoint u_max (Pa)."
    )
    inner_seal_gap_m: NonNegativeFloat = Field(
        50e-6, description="Effective gap under the inner seals between chambers (m)."
    )
    seal_line_spacing_m: PositiveFloat = Field(
        0.002,
        description="Spacing of the radial lines that sample the outer seal, at its outer edge (m).",
    )
    seal_radial_spacing_m: PositiveFloat = Field(
        0.001,
        description="Sample spacing along each radial line across the seal, and in wheel patches (m).",
    )
    network_iterations: int = Field(
        3, ge=1, le=20, description="Iterations of gap <-> pressure (steps B-D of the model)."
    )
    d_max_m: PositiveFloat = Field(
        0.11, description="S_A: distance of the point of downforce that scores 1 (m) (= r_w/2)."
    )
    fz_min_n: PositiveFloat = Field(
        1100.0, description="S_A: downforce that scores 1, F_z,min (N)."
    )
    fz_max_n: PositiveFloat = Field(
        1600.0, description="S_A: downforce that scores 0, F_z,max (N)."
    )
    score_safe_max: Fraction = Field(0.25, description="Class 'safe' when S_A <= this value.")
    score_dropoff_above: Fraction = Field(
        0.99, description="Class 'drop-off' when S_A > this value."
    )

    @model_validator(mode="after")
    def _check_thresholds(self) -> AdhesionParams:
        if self.fz_max_n <= self.fz_min_n:
            raise ValueError(
                f"fz_max_n must be larger than fz_min_n (got {self.fz_max_n} <= {self.fz_min_n})"
            )
        if self.score_safe_max >= self.score_dropoff_above:
            raise ValueError(
                "score_safe_max must be smaller than score_dropoff_above "
                f"(got {self.score_safe_max} >= {self.score_dropoff_above})"
            )
        if self.setpoint_underpressure_pa > self.max_underpressure_pa:
            raise ValueError(
                "setpoint_underpressure_pa must not exceed max_underpressure_pa "
                f"(got {self.setpoint_underpressure_pa} > {self.max_underpressure_pa})"
            )
        return self


# --------------------------------------------------------------------------- sensing


class CameraConfig(_Section):
    """Stereo camera: pinhole intrinsics (OpenCV frame C), mount on the body, noise model.

    Camera frame C: x right, y down, z along the optical axis. The mount is given
    in the body frame B; the optical axis looks along B +x, pitched down toward
    the wall by ``pitch_deg``.
    """

    width_px: int = Field(480, ge=16, description="Image width (px).")
    height_px: int = Field(360, ge=16, description="Image height (px).")
    vertical_fov_deg: float = Field(
        60.0, gt=1, lt=170, description="Vertical field of view; sets fy = (H/2)/tan(fov/2) (deg)."
    )
    fx_px: float | None = Field(None, gt=0, description="Focal length x (px); default fy_px.")
    fy_px: float | None = Field(
        None, gt=0, description="Focal length y (px); default from vertical_fov_deg."
    )
    cx_px: float | None = Field(None, description="Principal point x (px); default (W - 1)/2.")
    cy_px: float | None = Field(None, description="Principal point y (px); default (H - 1)/2.")
    baseline_m: PositiveFloat = Field(0.12, description="Stereo baseline b (m).")
    mount_position_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.50), description="Left camera centre in the body frame B (m)."
    )
    pitch_deg: float = Field(
        35.0, ge=0, le=90, description="Optical axis pitched down from the B x-y plane (deg)."
    )
    disparity_noise_px: PositiveFloat = Field(
        0.2, description="Disparity noise sigma_d of the stereo matcher (px)."
    )
    pixel_noise_px: PositiveFloat = Field(
        0.3, description="Lateral pixel quantisation noise sigma_px (px)."
    )
    min_depth_m: PositiveFloat = Field(0.2, description="Depths below this are invalid (m).")
    max_depth_m: PositiveFloat = Field(3.0, description="Depths beyond this are invalid (m).")
    frame_rate_hz: PositiveFloat = Field(
        2.0,
        description="Camera frame rate (Hz); at 0.05 m/s, 2 Hz is a frame every 2.5 cm of travel.",
    )
    depth_quantum_m: NonNegativeFloat = Field(
        1e-4,
        description="Depth output resolution (m); 0 = unquantised. Far below the stereo noise.",
    )
    sgbm_num_disparities: int = Field(
        96, ge=16, description="SGBM disparity range (px), multiple of 16."
    )
    sgbm_block_size: int = Field(5, ge=1, description="SGBM block size (px), odd.")

    @field_validator("sgbm_num_disparities")
    @classmethod
    def _multiple_of_16(cls, v: int) -> int:
        if v % 16:
            raise ValueError(f"must be a multiple of 16 (got {v})")
        return v

    @field_validator("sgbm_block_size")
    @classmethod
    def _odd(cls, v: int) -> int:
        if v % 2 == 0:
            raise ValueError(f"must be odd (got {v})")
        return v

    @model_validator(mode="after")
    def _depth_range(self) -> CameraConfig:
        if self.min_depth_m >= self.max_depth_m:
            raise ValueError(
                f"min_depth_m must be below max_depth_m (got {self.min_depth_m} >= {self.max_depth_m})"
            )
        return self

    @property
    def intrinsics(self) -> np.ndarray:
        """The 3x3 pinhole matrix K (px)."""
        fy = self.fy_px or (self.height_px / 2.0) / math.tan(
            math.radians(self.vertical_fov_deg) / 2
        )
        fx = self.fx_px or fy
        cx = self.cx_px if self.cx_px is not None else (self.width_px - 1) / 2.0
        cy = self.cy_px if self.cy_px is not None else (self.height_px - 1) / 2.0
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------- mapping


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
    icp: bool = Field(
        True,
        description="Register each keyframe's cloud to the previous keyframe's (open3d point-to-plane ICP).",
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
        "contributions to the cleared cells are dropped (their variance grows, never shrinks), "
        "which bounds the cost when the robot revisits a place.",
    )
    smoother_window_keyframes: int = Field(
        300,
        ge=2,
        description="The smoother reads back and watches for re-fusion only the latest keyframes; "
        "older ones keep their estimate (bounded work per update on long missions).",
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


# --------------------------------------------------------------------------- features


class FeatureConfig(_Section):
    """Surface-texture features per candidate cell (specs/iso25178.md).

    The ring mask's radii are the outer seal's, from :class:`RobotGeometry`.
    """

    mask_kind: Literal["ring", "disc", "rectangle", "pie", "spokes"] = Field(
        "ring", description="Region around each cell the 13 parameters are computed on."
    )
    rectangle_size_m: tuple[PositiveFloat, PositiveFloat] = Field(
        (0.8, 0.8), description="Rectangle mask (x width, y height) (m)."
    )
    pie_sectors: tuple[int, ...] = Field(
        (0,), description="Pie mask: which of the outer chamber sectors (0-based) to include."
    )
    spoke_width_m: PositiveFloat = Field(0.02, description="Spoke mask: width of each spoke (m).")
    stride_cells: int = Field(4, ge=1, description="Candidate cells every this many map cells.")
    min_coverage: Fraction = Field(
        0.8, description="Parameters are NaN when fewer than this fraction of mask cells are valid."
    )
    level: Literal["plane", "none"] = Field(
        "plane", description="Form removal before the parameters: least-squares plane, or none."
    )
    propagate_variance: bool = Field(
        False, description="Also give a standard deviation per feature from the map variance."
    )
    chunk_centers: int = Field(
        256, ge=1, description="Centres processed per vectorized chunk (bounds memory)."
    )
    threads: int = Field(
        0,
        ge=0,
        description="Threads the chunks run on (0: one per CPU core); the features do not "
        "depend on it.",
    )


class ModelConfig(_Section):
    """The learned adhesion model and its calibrated prediction."""

    path: Path = Field(
        Path("data/models/default.skops"),
        description="Model file (skops); a relative path is looked up in the working directory, "
        "then in the travmap source tree (where the shipped model lives).",
    )
    confidence_level: float = Field(
        0.9, gt=0, lt=1, description="Coverage of the conformal interval [lo, hi]."
    )
    dropoff_probability: Fraction = Field(
        0.05,
        description="A cell is classed drop-off when P(S_A > score_dropoff_above) reaches this.",
    )
    predict_chunk_rows: int = Field(4000, ge=1, description="Rows per prediction chunk.")
    cv_folds: int = Field(5, ge=2, description="Training: folds of the grouped cross-validation.")
    n_jobs: int | None = Field(
        -1, description="Training: parallel grid-search fits (joblib; None = one, -1 = all cores)."
    )
    calibration_fraction: float = Field(
        0.2,
        gt=0,
        lt=1,
        description="Training: share of the training runs held out for calibration.",
    )
    seed: int = Field(
        0, ge=0, description="Training: seed of the calibration split and the fast SVR."
    )


class TrackerConfig(_Section):
    """The live adhesion-state filter and its advisories."""

    process_noise_per_s: NonNegativeFloat = Field(
        0.05, description="Random-walk process noise of S_A (1/s, variance rate)."
    )
    measurement_noise: PositiveFloat = Field(
        0.05, description="Standard deviation of the on-board S_A measurement."
    )
    slow_down_s_a: Fraction = Field(
        0.6,
        description="Advise slow-down when the predicted S_A ahead or the tracked S_A exceeds this.",
    )
    slow_down_p_risky: Fraction = Field(
        0.5,
        description="... and, for the tracked S_A, P(risky or worse) under the seal exceeds this.",
    )
    stop_p_dropoff: Fraction = Field(
        0.05, description="Advise stop-and-evade when P(drop-off) ahead exceeds this."
    )
    lookahead_m: PositiveFloat = Field(
        0.6, description="Distance ahead that advisories look at (m)."
    )
    stop_distance_m: PositiveFloat = Field(
        0.15,
        description="With no safe detour mapped, slow down until the hazard is this close, then stop (m).",
    )


class WallConfig(_Section):
    """The simulated wall: a procedural concrete surface or a saved one."""

    family: Literal["normed", "realistic"] = Field("realistic", description="Generator family.")
    roughness_class: Literal["C0", "C1", "C2", "C3"] = Field("C1", description="Roughness class.")
    seed: int = Field(0, ge=0, description="Generator seed.")
    size_m: tuple[PositiveFloat, PositiveFloat] = Field(
        (4.0, 4.0), description="Wall extent (x, y) (m)."
    )
    origin_m: tuple[float, float] = Field(
        (-2.0, -0.5), description="Map-frame (x, y) of the wall's lower-left corner (m)."
    )
    resolution_m: PositiveFloat = Field(0.001, description="Wall height-grid step (m).")
    file: Path | None = Field(
        None, description="A saved wall (.npz) to use instead of generating one."
    )


class SensorNoiseConfig(_Section):
    """Noise models of the simulated robot's sensors (what the perception stages must cope with)."""

    depth_noise: bool = Field(True, description="Add the stereo noise model to rendered depth.")
    odometry_noise_fraction: NonNegativeFloat = Field(
        0.01, description="Wheel odometry: standard deviation per metre travelled, as a fraction."
    )
    odometry_slip_fraction: NonNegativeFloat = Field(
        0.02, description="Wheel odometry: systematic under-reading from wheel slip, as a fraction."
    )
    odometry_heading_noise_deg_per_m: NonNegativeFloat = Field(
        0.5, description="Wheel odometry: heading random walk (deg per sqrt(m))."
    )
    injected_slips: tuple[tuple[float, float, float], ...] = Field(
        (), description="Odometry jumps to inject: (time_s, dx_m, dy_m) added to the odometry once."
    )
    inclinometer_noise_deg: NonNegativeFloat = Field(0.05, description="Inclinometer noise (deg).")
    fix_rate_hz: NonNegativeFloat = Field(
        1.0,
        description="Georeference fixes (a prism tracked by a total station) per second; 0 = none.",
    )
    fix_noise_m: NonNegativeFloat = Field(0.002, description="Noise of a fix per axis (m).")
    prism_offset_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.6), description="The prism on the robot, in the body frame B (m)."
    )
    pressure_noise_pa: NonNegativeFloat = Field(
        20.0, description="Chamber pressure sensor noise (Pa)."
    )
    wheel_load_noise_n: NonNegativeFloat = Field(5.0, description="Wheel load cell noise (N).")


class MissionConfig(_Section):
    """The scripted mission: a path (waypoints, or a lawnmower over a region) and its speed."""

    kind: Literal["waypoints", "lawnmower"] = Field(
        "waypoints", description="How the path is given."
    )
    waypoints_m: tuple[tuple[float, float], ...] = Field(
        ((0.0, 0.4), (0.0, 2.4)),
        description="Waypoints (x, y) in the map frame (m), for kind 'waypoints'.",
    )
    region_m: tuple[float, float, float, float] = Field(
        (-0.5, 0.5, 0.5, 2.0),
        description="Lawnmower region (x_min, y_min, x_max, y_max) of the robot centre (m).",
    )
    lane_spacing_m: PositiveFloat = Field(0.4, description="Lawnmower lane spacing (m).")
    speed_m_s: PositiveFloat = Field(0.05, description="Nominal driving speed (m/s).")
    slow_speed_m_s: PositiveFloat = Field(
        0.02, description="Speed under a slow-down advisory (m/s)."
    )
    goal_tolerance_m: PositiveFloat = Field(
        0.02, description="A waypoint counts as reached within this (m)."
    )
    duration_limit_s: PositiveFloat = Field(1200.0, description="Mission time limit (simulated s).")


class SimConfig(_Section):
    """Simulation: wall, mission, rates, renderer, sensors."""

    wall: WallConfig = WallConfig()
    mission: MissionConfig = MissionConfig()
    sensors: SensorNoiseConfig = SensorNoiseConfig()
    physics_rate_hz: PositiveFloat = Field(
        120.0,
        description="pybullet step rate (Hz); 120 Hz tracks as well as 240 Hz at 1.4x the speed.",
    )
    adhesion_rate_hz: PositiveFloat = Field(
        20.0, description="Rate the adhesion model is evaluated under the robot (Hz)."
    )
    physics_resolution_m: PositiveFloat = Field(
        0.01,
        description="Cell size of the pybullet collision heightfield (m); the adhesion model uses the full wall.",
    )
    renderer: Literal["open3d", "pybullet"] = Field(
        "open3d",
        description="Depth and image renderer: open3d raycasting or pybullet's TinyRenderer.",
    )
    render_resolution_m: PositiveFloat = Field(
        0.003,
        description="Cell size of the wall mesh the camera renders (m); 3 mm renders 10 % faster than 2 mm "
        "and differs from it by 0.07 mm median, 0.8 mm p99 in depth (the stereo noise is >= 1 mm).",
    )
    record_depth: bool = Field(True, description="Record the (noisy) depth image of each frame.")
    record_stereo: bool = Field(
        False, description="Also record the left/right grey images for stereo matching."
    )
    texture_seed: int = Field(0, ge=0, description="Seed of the wall's visual texture.")
    wheel_radius_m: PositiveFloat = Field(
        0.05, description="Radius of the (spherical) simulated wheels (m)."
    )
    wheel_torque_nm: PositiveFloat = Field(25.0, description="Drive torque limit per wheel (N m).")
    chassis_clearance_m: PositiveFloat = Field(
        0.045,
        description="Gap between the wall plane and the chassis underside (the seal spans it) (m).",
    )
    dropoff_persistence_s: PositiveFloat = Field(
        0.25,
        description="A drop-off condition of the adhesion model lasting this long is a drop-off (s).",
    )
    tethered: bool = Field(
        False,
        description="The robot hangs on a safety-rope rig that holds it with a sound wall's suction: "
        "the adhesion model still runs, but no drop-off ends the mission (for collecting data on "
        "walls that would throw the robot off; `travmap dataset` runs are tethered).",
    )


class SessionConfig(_Section):
    """A mapping session: where its data come from and where its outputs go."""

    source: Literal["sim", "log"] = Field("sim", description="Live simulator or a recorded log.")
    log_path: Path | None = Field(None, description="MCAP log to replay when source is 'log'.")
    output_dir: Path = Field(Path("runs"), description="Directory the run folder is created in.")
    run_name: str = Field(
        "default",
        min_length=1,
        pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$",
        description="Name of the run folder inside output_dir (letters, digits, '_', '-', '.'; "
        "no path separators).",
    )
    corridor_width_m: PositiveFloat = Field(
        1.0,
        description="Width of the corridor along the route that gets predictions (m); wide enough "
        "to find a detour beside a defect.",
    )
    predict_ahead_m: PositiveFloat = Field(
        1.0, description="Length of that corridor ahead of the robot's progress on the path (m)."
    )
    snapshot_every_s: PositiveFloat = Field(
        5.0, description="Map and grid snapshots go to the log this often (s)."
    )
    advisories: bool = Field(
        True,
        description="The simulated mission obeys the tracker's advisories (false: drive blind).",
    )


class ServerConfig(_Section):
    """The HTTP API for planners."""

    host: str = Field("127.0.0.1", description="Address to bind.")
    port: int = Field(8765, ge=1, le=65535, description="TCP port.")
    token_env: str = Field(
        "TRAVMAP_TOKEN", description="Environment variable holding an optional bearer token."
    )
    max_request_bytes: int = Field(
        4_000_000, ge=1024, description="Largest accepted request body (bytes)."
    )
    max_points_per_request: int = Field(
        200_000, ge=1, description="Largest point batch per request."
    )


DEFECT_KIND_NAMES = ("none", "bug_holes", "crack", "joint", "spall", "step", "tie_holes")


class DatasetSplitConfig(_Section):
    """One split of a training dataset: how many simulated runs, over which walls and inclinations."""

    family: Literal["normed", "realistic"] = Field(
        "normed", description="Wall generator family of this split's runs."
    )
    runs: int = Field(10, ge=0, description="Simulated runs (one wall each).")
    roughness_classes: tuple[Literal["C0", "C1", "C2", "C3"], ...] = Field(
        ("C0", "C1", "C2", "C3"),
        min_length=1,
        description="Roughness classes drawn uniformly per run.",
    )
    defect_kinds: tuple[Literal[DEFECT_KIND_NAMES], ...] = Field(  # type: ignore[valid-type]
        ("none", "bug_holes", "crack", "joint", "spall", "step"),
        min_length=1,
        description="normed: the one defect kind per wall, drawn uniformly ('none' = roughness only); "
        "realistic walls always carry their own defect mixture.",
    )
    defect_density_range: tuple[NonNegativeFloat, NonNegativeFloat] = Field(
        (0.5, 2.0),
        description="realistic: multiplier of the default defect counts, drawn uniformly.",
    )
    inclinations_deg: tuple[Annotated[float, Field(ge=0, le=180)], ...] = Field(
        (0.0, 45.0, 90.0, 135.0),
        min_length=1,
        description="Wall inclinations drawn uniformly per run (0 floor, 90 vertical, 180 ceiling) (deg).",
    )
    note: str = Field(
        "", description="Free text recorded in the dataset metadata (what this split stands for)."
    )


def _default_splits() -> dict[str, DatasetSplitConfig]:
    return {
        "train": DatasetSplitConfig(family="normed", runs=63),
        "train_extra": DatasetSplitConfig(family="normed", runs=13),
        "test": DatasetSplitConfig(family="realistic", runs=20),
    }


class DatasetConfig(_Section):
    """Training data for the adhesion model: features on the PERCEIVED map, labels from the physics.

    Each run simulates the robot on a fresh wall (stereo frames, smoothing,
    fusion, as in a session); when the robot is ``lookahead_m`` short of a
    sample pose, the 13 ring features are taken from the map as it is then; the
    label is the physics S_A on the TRUE wall at that pose.
    """

    seed: int = Field(
        0, ge=0, description="Dataset seed; every run's wall and noise derive from it."
    )
    splits: dict[str, DatasetSplitConfig] = Field(
        default_factory=_default_splits,
        description="Named splits (train, train_extra, test, ...), each a set of runs.",
    )
    wall_size_m: tuple[PositiveFloat, PositiveFloat] = Field(
        (1.6, 2.6), description="Wall extent (x, y) of every run (m)."
    )
    path_length_m: PositiveFloat = Field(
        1.6, description="Length of each run's straight path up or down the wall (m)."
    )
    samples_per_run: int = Field(40, ge=1, description="Sample poses per run.")
    lateral_range_m: NonNegativeFloat = Field(
        0.2, description="Sample poses lie up to this far left or right of the path (m)."
    )
    lookahead_m: PositiveFloat = Field(
        0.6, description="A sample's features are taken when the robot is this far short of it (m)."
    )
    speed_m_s: PositiveFloat = Field(0.1, description="Driving speed of the runs (m/s).")
    tethered: bool = Field(
        True,
        description="Runs hang on a safety rope (`sim.tethered`): a wall that would throw the robot "
        "off still gets driven, seen and labelled, so its hazards reach the dataset.",
    )
    stall_timeout_s: PositiveFloat = Field(
        60.0,
        description="A run ends when the robot has not advanced 1 cm along its path for this long "
        "(simulated s): a robot that cannot climb records nothing more, so waiting for the "
        "mission's duration limit only costs time.",
    )
    workers: int = Field(
        2, ge=0, description="Dask worker processes of the local cluster (0 = run in this process)."
    )

    @model_validator(mode="after")
    def _check_geometry(self) -> DatasetConfig:
        if not self.splits:
            raise ValueError("splits must name at least one split")
        if self.lookahead_m >= self.path_length_m:
            raise ValueError(
                f"lookahead_m ({self.lookahead_m}) must be shorter than path_length_m "
                f"({self.path_length_m})"
            )
        return self


class Config(_Section):
    """The whole travmap configuration, one section per concern."""

    robot: RobotGeometry = RobotGeometry()
    adhesion: AdhesionParams = AdhesionParams()
    camera: CameraConfig = CameraConfig()
    map: MapConfig = MapConfig()
    georeference: GeoreferenceConfig = GeoreferenceConfig()
    features: FeatureConfig = FeatureConfig()
    model: ModelConfig = ModelConfig()
    tracker: TrackerConfig = TrackerConfig()
    sim: SimConfig = SimConfig()
    session: SessionConfig = SessionConfig()
    server: ServerConfig = ServerConfig()
    dataset: DatasetConfig = DatasetConfig()


# --------------------------------------------------------------------------- loading


def _format_errors(source: str, exc: ValidationError) -> str:
    lines = []
    for err in exc.errors(include_url=False):
        path = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key (not in the schema; see `travmap config schema`)"
        elif "input" in err and err["type"] not in ("missing",):
            shown = repr(err["input"])
            if len(shown) > 60:
                shown = shown[:57] + "..."
            msg = f"{msg} (got {shown})"
        lines.append(f"{source}: {path}: {msg}")
    return "\n".join(lines)


def config_from_dict(data: dict[str, Any], source: str = "<config>") -> Config:
    """Validate a plain mapping into a :class:`Config`; errors name ``source`` and the key path."""
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: the top level must be a mapping of sections, got {type(data).__name__}"
        )
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_errors(source, exc)) from None


def load_config(path: str | Path | None = None) -> Config:
    """Read a YAML config file; ``None`` gives the built-in defaults.

    Relative paths inside the file (model, wall file, log, output directory)
    are relative to the working directory, as on any command line.
    """
    if path is None:
        return Config()
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"{path}{where}: invalid YAML: {problem}") from None
    if data is None:
        data = {}
    return config_from_dict(data, str(path))


class _ConfigDumper(yaml.SafeDumper):
    """Block style for sections, flow style for lists (vectors read as ``[x, y]``)."""


_ConfigDumper.add_representer(
    list,
    lambda dumper, data: dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True),
)


def config_to_yaml(config: Config) -> str:
    """The effective config, every default filled in, as YAML."""
    data = config.model_dump(mode="json")
    return yaml.dump(data, Dumper=_ConfigDumper, sort_keys=False, width=100)


def config_json_schema() -> dict[str, Any]:
    """The JSON schema of :class:`Config`."""
    return Config.model_json_schema()
