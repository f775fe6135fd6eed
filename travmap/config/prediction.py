"""Ring features, the learned model, and the live tracker: what turns a map into advice."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from travmap.config.base import Fraction, NonNegativeFloat, PositiveFloat, _Section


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
    look_around: bool = Field(
        True,
        description="With no safe detour mapped when the hazard is stop_distance_m ahead, turn in "
        "place left and right of the path to map beside it before stopping (false: stop there).",
    )
    look_around_vetted: bool = Field(
        True,
        description="A look-around turns on the spot only where the physics on the map (with the "
        "latent as felt so far) finds P(drop-off) at most stop_p_dropoff at every heading it "
        "sweeps, every 15 deg (on an overhang the seal's hold depends on the heading); elsewhere "
        "the robot stops. Needs the latent section enabled (false: turn wherever it stops).",
    )
    detour_p_dropoff_max: Fraction = Field(
        0.05,
        description="A detour is accepted only where P(drop-off) is at most this within the "
        "lookahead; below stop_p_dropoff it leaves room to spare (the default leaves none: "
        "today's predictor flags half the known cells of a hazard mission above 0.02).",
    )
    detour_beyond_p_dropoff_max: Fraction = Field(
        0.5,
        description="Beyond the lookahead a detour is refused where a known cell's P(drop-off) "
        "exceeds this (there the map model's P is mostly not yet checked by the physics; each "
        "cell is vetted at detour_p_dropoff_max as it comes within the lookahead). 0.05, the "
        "default until session 33, refused most detours on the map model's unvetted P alone "
        "(above 0.05 on 58 % of the known cells of bench mission 1, a C1 wall the blind robot "
        "crosses). Measured with felt_hazard_on_seal (session 33, missions whose start holds): "
        "no advised drop-off on bench seeds 0-39; median coverage 0.90 / 0.70 (seeds 0-19 / "
        "20-39; 0.69 / 0.77 with 0.05), 8 of 14 and 8 of 16 at 80 % or more (7 and 7), alarms "
        "with no hazard near 0 % / 5.0 % (0 % / 4.1 %).",
    )
    detour_s_a_hi_max: Fraction = Field(
        1.0,
        description="... and the upper bound of the S_A interval at most this (1: not checked; "
        "today's 90 % intervals are about 0.6 wide).",
    )
    detour_slide_margin_n: NonNegativeFloat = Field(
        0.0,
        description="... and, when positive, the friction margin against sliding down the wall, "
        "bounded from that upper S_A (F_z >= F_z,max - S_A,hi (F_z,max - F_z,min)), at least "
        "this (N).",
    )
    detour_clearance_m: NonNegativeFloat = Field(
        0.0,
        description="The cells this far either side of a detour's path must pass too (the robot "
        "does not drive its path exactly; corners are rounded) (m).",
    )
    retreat_s_a: Fraction = Field(
        0.9,
        description="When the S_A the seal measures reaches this (twice in a row), the robot backs "
        "away along the path it drove, whatever the map says: the wall under the seal is worse than "
        "it looked (a rough patch or a bug-hole field finer than the map). The default sits two "
        "measurement sigmas (tracker.measurement_noise) below the drop-off class: rough walls "
        "the robot holds on measure 0.8 and more. 1 = never.",
    )
    retreat_m: PositiveFloat = Field(
        0.15,
        description="A retreat goes back along the driven path until the robot is at least this "
        "far, in a straight line, from where it felt the hazard (m).",
    )
    felt_hazard_radius_m: NonNegativeFloat = Field(
        0.1,
        description="Where a retreat began, robot positions within this are taken as drop-off "
        "(no route or detour goes through them) for the rest of the session; with "
        "felt_hazard_on_seal and the robot driving, within this beyond the outer seal's radius "
        "of the seal's leading edge there (m).",
    )
    detour_from_plan: bool = Field(
        False,
        description="Lay every detour beside the mission's own path (offsets across it where "
        "the hazard lies, rejoining it), also when the robot is already on a detour or backed "
        "away behind one. false: beside the route as it is, earlier detours and all, aside "
        "across the route where the hazard lies. Measured (session 34, bench, missions whose "
        "start holds): median coverage 0.64 / 0.93 on seeds 0-19 / 20-39 with it, against "
        "0.80 / 0.85 without: mission 36 gets round its pit, missions 1 and 21 stop sooner "
        "(the offsets from the plan reach less far from a route already aside); no drop-off "
        "either way. Off until a detour can reach beyond the corridor's half width from the "
        "plan where a felt hazard blocks it.",
    )
    felt_hazard_from_map: bool = Field(
        True,
        description="With felt_hazard_on_seal: place a felt hazard where the elevation map "
        "departs most from its plane on the outer seal's ring round the robot (at least 5 mm "
        "and 4 robust standard deviations of the seal's disc; a lump or pit beside the robot "
        "meets the ring at its side, not ahead), and at the leading edge only where the map "
        "shows no such departure (a rough patch, an unmapped ring). false: the leading edge "
        "always (session 33).",
    )
    felt_hazard_on_seal: bool = Field(
        True,
        description="Locate a hazard the seal felt on the outer seal's ring: where the map "
        "shows the defect (felt_hazard_from_map), else, driving, at the seal's leading edge (in "
        "the direction of travel, where a defect meets the seal first): robot positions within "
        "the outer seal's radius plus felt_hazard_radius_m of "
        "it are drop-off (no route or detour brings the seal back over it) and the retreat "
        "goes back until the robot is clear of it. Not shown on the map and felt in a "
        "look-around (turning on the spot) or before the robot has driven 3 cm: where it stood. "
        "false: always where the robot stood (session 32 and before; "
        "with detour_beyond_p_dropoff_max 0.5 a second detour then brought the seal back onto "
        "a C3 patch it had felt, bench mission 5).",
    )
    felt_hazards_to_stop: int = Field(
        2,
        ge=0,
        description="Once the seal has felt this many hazards within felt_hazard_cluster_m of "
        "one another, the robot stops for good after backing away from the last (a STOP: it "
        "waits for the operator and ends blocked after mission.hold_limit_s): the map said "
        "safe there and was wrong that often, so no further detour there is trusted. 0: never.",
    )
    felt_hazard_cluster_m: NonNegativeFloat = Field(
        0.3,
        description="Felt hazards this close to one another count as one place for "
        "felt_hazards_to_stop (m; about the seal's radius: the leak can be anywhere under it).",
    )

    @model_validator(mode="after")
    def _detour_margin(self) -> TrackerConfig:
        if self.detour_p_dropoff_max > self.stop_p_dropoff:
            raise ValueError(
                f"detour_p_dropoff_max ({self.detour_p_dropoff_max}) must not exceed "
                f"stop_p_dropoff ({self.stop_p_dropoff}): a detour needs room to spare"
            )
        if self.felt_hazard_radius_m >= self.retreat_m:
            raise ValueError(
                f"felt_hazard_radius_m ({self.felt_hazard_radius_m}) must be below retreat_m "
                f"({self.retreat_m}): a retreat must end outside the hazard it felt"
            )
        return self


def resolve_model_path(path: Path) -> Path:
    """A relative model path: the working directory first, then the travmap source tree."""
    if path.is_absolute() or path.exists():
        return path
    in_tree = Path(__file__).resolve().parents[2] / path
    return in_tree if in_tree.exists() else path


class LatentConfig(_Section):
    """The online estimate of the wall's latent sub-grid roughness Sq_sub from what the seal
    measures (pump flow, chamber underpressures), through the physics on the perceived map."""

    enabled: bool = Field(
        True, description="Estimate the latent while driving (needs the pump flow measurement)."
    )
    update_spacing_m: PositiveFloat = Field(
        0.05,
        description="Distance driven between two updates (m); each costs one physics call per "
        "physics node on the map under the seal.",
    )
    min_known_fraction: Fraction = Field(
        0.6,
        description="Skip an update when less than this fraction of the map window under the seal "
        "is known (unknown cells are not evidence).",
    )
    sq_sub_min_m: PositiveFloat = Field(1e-5, description="Lower end of the latent's grid (m).")
    sq_sub_max_m: PositiveFloat = Field(3e-3, description="Upper end of the latent's grid (m).")
    grid_nodes: int = Field(121, ge=8, description="Nodes of the filter's grid in ln Sq_sub.")
    physics_nodes: int = Field(
        9, ge=3, description="Sq_sub hypotheses the physics is evaluated at per update."
    )
    prior_median_m: PositiveFloat = Field(
        2e-4, description="Prior median of Sq_sub before anything is felt (m)."
    )
    prior_sigma_ln: PositiveFloat = Field(1.5, description="Prior sigma of ln Sq_sub.")
    drift_sigma_ln_per_sqrt_m: NonNegativeFloat = Field(
        0.5,
        description="How fast the latent may change along the wall: sigma of ln Sq_sub per "
        "sqrt(m) driven.",
    )
    flow_sigma_ln: PositiveFloat = Field(
        0.25,
        description="Sigma of ln(pump flow) between the physics on the map and the measurement "
        "(sensor and model error).",
    )
    pressure_sigma_pa: PositiveFloat = Field(
        150.0,
        description="Sigma of the mean outer-chamber underpressure between the physics on the map "
        "and the measurement (Pa).",
    )
    bias_memory_m: PositiveFloat = Field(
        2.0,
        description="Driving over which the physics' S_A bias on this wall (measured - predicted "
        "under the seal) is averaged (m).",
    )
    bias_prior_weight: NonNegativeFloat = Field(
        3.0,
        description="Pseudo-measurements of zero bias the average is shrunk with (0: none).",
    )
    felt_weight: float = Field(
        0.3,
        ge=0.0,
        le=1.0,
        description="Share of the wall's felt S_A (what the seal measured, averaged over "
        "bias_memory_m of driving) in the physics' predicted S_A ahead: (1 - w) physics + w "
        "felt, once something was felt. The physics at a place ahead carries the map's noise "
        "and the latent's spread there; the level felt along the wall carries neither, nor "
        "any hazard ahead. P(drop-off) stays the physics'. 0: the physics alone. 0.3: the "
        "least in-mission MSE on the realistic training walls of configs/in_mission.yaml "
        "(dataset seed 7, samples with >= 1 m driven; 0.2-0.4 within 1 %).",
    )
    predict_ahead_m: tuple[NonNegativeFloat, ...] = Field(
        (0.2, 0.4, 0.6),
        description="Distances ahead on the route where each update also predicts with the physics "
        "and the latent (P(drop-off), S_A given no drop-off; in the session's log, with the "
        "checks' seal sampling check_seal_*); empty: none (m).",
    )

    check_alarms: bool = Field(
        True,
        description="Ask the physics on the map (with the latent as felt so far; its prior before "
        "anything is felt) about every grid cell near the robot that the map model flags "
        "(P(drop-off) above tracker.detour_p_dropoff_max, what a detour must pass; by default "
        "tracker.stop_p_dropoff), at six headings (a cell is the robot centred there at any "
        "heading): the cell's P(drop-off) becomes the smaller of the map model's and "
        "the physics' worst. It only clears alarms, never raises one.",
    )
    check_cells_per_frame: int = Field(
        12,
        ge=1,
        description="Flagged cells checked per camera frame (the route's within the lookahead "
        "first; with a drop-off there, then those of each detour the advice would try, nearest "
        "offset first, leaving out detours a check already found unsafe; then the corridor's, "
        "then the others; in each the never checked, ahead, nearest): as many as the frame's "
        "budget (session.feature_cells_per_frame) has left after the work since the last "
        "frame pays for if each needed every step of its search, at least one; what they "
        "cost is taken from that budget before the whole wall's features.",
    )
    check_heading_margin_deg: NonNegativeFloat = Field(
        30.0,
        description="A path the robot drives (the route ahead, a detour) reads a checked cell at "
        "the checks' headings within this of the yaws the robot has there (the path's heading, "
        "over the last 0.1 m for the yaw's lag after a corner); with none that near, the worst "
        "of all six (the grid's, for a robot at any heading). 180: the worst of all (the "
        "default until session 32). Before the physics had the drive, narrower margins (15-30 "
        "deg) each cost an advised drop-off after a detour: a stall on a lump's or a spall's "
        "flank the checks could not see. With check_stall, 30 deg gave no drop-off on bench "
        "seeds 0-39 and median coverage 0.69 / 0.77 (seeds 0-19 / 20-39, missions whose start "
        "holds) against 0.64 / 0.52 with 180 (deg).",
    )
    check_radius_m: PositiveFloat = Field(
        1.2,
        description="Only flagged cells this close to the robot are checked (the lookahead, a "
        "detour's span and its offset) (m).",
    )
    check_seal_line_spacing_m: PositiveFloat = Field(
        0.005,
        description="The checks' spacing of the radial lines that sample the outer seal, at its "
        "outer edge (m): as fine as the map carries (the adhesion section's spacing is for the "
        "simulator's 1 mm wall and costs about 3.6x more a pose).",
    )
    check_stall: bool = Field(
        True,
        description="The alarm checks count a stall (the drive margin negative: a wheel meets an "
        "edge the robot cannot push it over, travmap.adhesion.physics.drive) as unsafe, beside "
        "the label's drop-off, in each heading's answer (a path reads those within "
        "check_heading_margin_deg of its yaws); off: they judge the label alone. With the worst "
        "of all headings (check_heading_margin_deg 180) it cost coverage (session 31). The "
        "vetting of a turn on the spot (tracker.look_around_vetted) never counts it: the turn "
        "drives no wheel forward; nor does anything where gravity alone holds the robot "
        "(adhesion.score_dropoff_where_gravity_holds): stalled there, it stands.",
    )
    check_seal_radial_spacing_m: PositiveFloat = Field(
        0.0025,
        description="The checks' sample spacing along each radial line and in the wheel patches "
        "(m).",
    )
    check_again_after_s: PositiveFloat = Field(
        4.0,
        description="A check is renewed no sooner than this after it was made, and only when the "
        "map under the seal changed or the latent's posterior moved since (s).",
    )

    @model_validator(mode="after")
    def _check_grid(self) -> LatentConfig:
        if self.sq_sub_min_m >= self.sq_sub_max_m:
            raise ValueError(
                f"sq_sub_min_m ({self.sq_sub_min_m}) must be below sq_sub_max_m ({self.sq_sub_max_m})"
            )
        if not self.sq_sub_min_m <= self.prior_median_m <= self.sq_sub_max_m:
            raise ValueError(
                f"prior_median_m ({self.prior_median_m}) must lie within sq_sub_min_m..sq_sub_max_m"
            )
        return self


class CalibrationConfig(_Section):
    """Online calibration: intervals adapted from the residuals the robot measures (MAPIE's
    adaptive conformal inference) and a shift alarm (MAPIE's online martingale test; with a
    prior from other walls, its RiskMonitoring)."""

    enabled: bool = Field(True, description="Adapt the intervals and watch for a shift.")
    spacing_m: PositiveFloat = Field(
        0.03,
        description="Distance driven between two (predicted, measured) pairs (m): closer pairs "
        "see the same cells under the seal and are not new evidence.",
    )
    gamma: PositiveFloat = Field(
        0.01, description="ACI step: how fast alpha_t follows misses and hits."
    )
    warmup_pairs: int = Field(
        30, ge=10, description="Pairs before ACI replaces the model's own intervals."
    )
    alarm_level: Fraction = Field(
        0.01,
        description="Test level of the shift alarm (false-alarm probability over a mission).",
    )
    alarm_burn_in: int = Field(30, ge=1, description="Pairs before the alarm may be raised.")
    alarm_window_pairs: int = Field(
        100,
        ge=10,
        description="A calibration that starts from pairs of other walls (the physics', from the "
        "model file) raises its shift alarm when this wall's latest this many pairs miss the "
        "interval of those walls more often than they did (MAPIE's RiskMonitoring, one-sided); "
        "it clears when they no longer do.",
    )
    apply_to_grid: bool = Field(
        True,
        description="New predictions take the ACI interval (the prediction -/+ its half-width) "
        "instead of the model's conformal interval once ACI is warm.",
    )
    shift_alarm_slows_down: bool = Field(
        True, description="While the shift alarm is raised, advise slowing down."
    )
