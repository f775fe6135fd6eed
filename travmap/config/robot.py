"""The robot: its geometry (the one source of seal, chamber, wheel and ring-mask geometry) and the
physics parameters of its seal, chambers and pump (specs/adhesion_model.md 5.2)."""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field, model_validator

from travmap.config.base import Fraction, NonNegativeFloat, PositiveFloat, _Section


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
    wheel_radius_m: PositiveFloat = Field(
        0.05,
        description="Wheel radius (m): the edge a wheel can roll over (the drive margin) and the "
        "simulated wheels' spheres.",
    )
    mass_kg: PositiveFloat = Field(45.0, description="Total robot mass (kg).")
    cog_height_m: NonNegativeFloat = Field(
        0.15, description="Height of the centre of gravity above the wall plane, h_cg (m)."
    )
    cog_offset_m: tuple[float, float] = Field(
        (0.0, 0.0), description="Lateral offset (x, y) of the centre of gravity in B (m)."
    )
    prism_offset_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.6),
        description="The georeference prism (tracked by a total station) on the robot, in B (m).",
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
    score_dropoff_where_gravity_holds: bool = Field(
        False,
        description="Whether an S_A above score_dropoff_above is a drop-off to a session's "
        "advice (the grid's class, the alarm checks, the tracker's state, a retreat on what the "
        "seal measures) where gravity alone holds the robot: it presses the robot on and the "
        "wheels' friction outlasts the pull along the surface, wheel_friction cos(inclination) "
        ">= sin(inclination) (floors and slopes up to 31 deg at the default friction). False: "
        "there only the physics' drop-off counts (eq. 1's downforce term saturates on a rough "
        "floor the robot cannot fall off), and the alarm checks count no stall. The datasets' "
        "label and the models' classes are the score's either way.",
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
