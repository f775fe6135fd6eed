"""The adhesion model at poses on a wall (steps A-G of specs/adhesion_model.md): the compiled
kernel for steps A-D, then the forces, wheel loads, S_A (eq. 1), margins and drop-off causes
(steps E-G), vectorised over poses.

Frames: the map frame M for walls and poses (x, y, yaw); the body frame B (x forward, y left,
z away from the wall) for the seal, chambers and wheels. Underpressures u = p_atm - p (Pa) are
positive. SI units throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from travmap.adhesion.physics.drive import drive_traction_n, wheel_contact_angles
from travmap.adhesion.physics.envelope import PreparedWall, prepare_wall
from travmap.adhesion.physics.flow import gap_flow
from travmap.adhesion.physics.kernel import (
    DefectPolylines,
    KernelOutputs,
    WallFields,
    kernel_params,
    pose_kernel,
    seal_sampling,
)
from travmap.adhesion.physics.layout import SealLayout, seal_margin_m, seal_on_wall
from travmap.adhesion.physics.network import (
    _solve_network,
    inner_seals,
    pressure_levels,
    pump_params,
)
from travmap.adhesion.score import adhesion_score_from_params
from travmap.config import AdhesionParams, RobotGeometry

GRAVITY_M_S2 = 9.81

# Drop-off causes (bit flags in AdhesionResult.cause).
CAUSE_SLIP = 1
CAUSE_DETACH = 2
CAUSE_LIFTOFF_CLIMB = 4
CAUSE_NAMES = {CAUSE_SLIP: "slip", CAUSE_DETACH: "detach", CAUSE_LIFTOFF_CLIMB: "liftoff+climb"}


@dataclass
class AdhesionResult:
    """What the adhesion system does at each of N poses (arrays over poses, SI units).

    u_chamber: (N, n+1) chamber underpressures, outer sectors then central (Pa);
    u_reservoir: (N,) (Pa); leak_chamber: (N, n+1) leak into each chamber from
    ambient (m^3/s); valve_opening: (N, n+1) in [0, 1]; wheel_loads: (N, 3) (N);
    fz, x_f, y_f: downforce (N) and its point in B (m); s_a: eq. 1 score;
    margins: slip_hold, climb, liftoff, detach, pump, drive (positive = OK; N or Pa);
    flags: pump_saturated, valves_saturated, seal_bottomed, seal_overreach, stalled (the drive
    margin negative: a wheel meets an edge the robot cannot push it over; no drop-off by
    itself, but the cause a grinding robot's slide has);
    drop_off and cause (bit flags CAUSE_*).
    """

    u_chamber: np.ndarray
    u_reservoir: np.ndarray
    leak_chamber: np.ndarray
    valve_opening: np.ndarray
    f_chamber: np.ndarray
    n_seal_elastic: np.ndarray
    n_seal: np.ndarray
    wheel_loads: np.ndarray
    fz: np.ndarray
    x_f: np.ndarray
    y_f: np.ndarray
    s_a: np.ndarray
    margins: dict[str, np.ndarray]
    flags: dict[str, np.ndarray]
    drop_off: np.ndarray
    cause: np.ndarray
    moment_chamber: np.ndarray | None = None  # (N, 2) sum F_i r_i in B (N m)
    moment_seal: np.ndarray | None = (
        None  # (N, 2) first moment of the seal's elastic load in B (N m)
    )

    @property
    def total_leak(self) -> np.ndarray:
        """Total leak from ambient (m^3/s)."""
        return self.leak_chamber.sum(axis=1)

    def cause_names(self, i: int) -> list[str]:
        """The drop-off causes of pose i, by name."""
        return [name for bit, name in CAUSE_NAMES.items() if self.cause[i] & bit]


def gravity_components(mass_kg: float, inclination_rad: float) -> tuple[float, float]:
    """(f_n, f_t): gravity toward the wall (negative pulls off) and along it (N)."""
    w = mass_kg * GRAVITY_M_S2
    return w * math.cos(inclination_rad), w * math.sin(inclination_rad)


def gravity_holds(inclination_rad: float, wheel_friction: float) -> bool:
    """Whether gravity alone holds the robot where the surface is inclined ``inclination_rad``
    (floor 0, vertical wall pi/2, ceiling pi): it presses the robot on (cos > 0) and the
    wheels' friction against that load is at least its pull along the surface
    (mu_w cos >= sin). There the robot cannot fall or slide, with or without the vacuum; a low
    downforce (S_A's downforce term near 1) costs it nothing but grip."""
    c, s = math.cos(inclination_rad), math.sin(inclination_rad)
    return c > 0.0 and wheel_friction * c >= abs(s)


def dropoff_score_limit(params: AdhesionParams, inclination_rad: float) -> float:
    """The S_A above which a pose is a drop-off to the robot's advice, besides the physics' own
    flag: the label's ``params.score_dropoff_above`` (eq. 1's downforce criterion saturates),
    or inf where :func:`gravity_holds` unless ``params.score_dropoff_where_gravity_holds``. The
    label itself (datasets, models, the paper's classes) is the score's everywhere."""
    if params.score_dropoff_where_gravity_holds or not gravity_holds(
        inclination_rad, params.wheel_friction
    ):
        return float(params.score_dropoff_above)
    return math.inf


def evaluate(
    wall,
    poses: np.ndarray,
    geometry: RobotGeometry,
    params: AdhesionParams,
    inclination_rad: float = math.pi / 2,
    downhill_map: tuple[float, float] = (0.0, -1.0),
    prepared: PreparedWall | None = None,
) -> AdhesionResult:
    """The adhesion system at each pose (x_m, y_m, yaw_rad) in the map frame, shape (N, 3).

    wall: a :class:`travmap.sim.surfaces.Wall` (the TRUE surface) or a
    :class:`PreparedWall`. inclination_rad: angle between the wall normal and
    the upward vertical (floor 0, vertical wall pi/2, ceiling pi);
    downhill_map: unit (x, y) of the downhill direction in the wall plane.
    Raises ValueError naming ``poses`` when a seal leaves the wall.
    """
    if prepared is None:
        prepared = wall if isinstance(wall, PreparedWall) else prepare_wall(wall, params)
    poses = np.atleast_2d(np.asarray(poses, dtype=np.float64))
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3) as (x_m, y_m, yaw_rad), got {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise ValueError("poses contains NaN or inf")
    radius, res = geometry.outer_seal_outer_radius_m, prepared.resolution_m
    margin = seal_margin_m(radius, res)
    x0, y0 = prepared.origin_m
    w, h = prepared.size_m
    off = ~seal_on_wall(poses[:, :2], prepared.origin_m, prepared.size_m, res, radius)
    if off.any():
        i = int(np.argmax(off))
        raise ValueError(
            f"poses: {int(off.sum())} pose(s) put the seal off the wall (first: #{i} at "
            f"({poses[i, 0]:.3f}, {poses[i, 1]:.3f}) m; the wall spans x {x0:.3f}..{x0 + w:.3f}, "
            f"y {y0:.3f}..{y0 + h:.3f} m and the seal needs {margin:.3f} m)"
        )
    layout = SealLayout.build(geometry, params)
    down = np.asarray(downhill_map, dtype=float)
    norm = np.linalg.norm(down)
    down = down / norm if norm > 0 else np.zeros(2)
    out = KernelOutputs.empty(poses.shape[0], layout.n_outer + 1)
    pose_kernel(
        WallFields(
            prepared.surface_m,
            prepared.fields32,
            prepared.origin_m[0],
            prepared.origin_m[1],
            prepared.resolution_m,
        ),
        seal_sampling(layout),
        kernel_params(params, layout),
        DefectPolylines(
            prepared.defect_vertices,
            prepared.defect_line_id,
            prepared.defect_width_m,
            prepared.defect_depth_m,
        ),
        poses,
        out,
    )
    angles = wheel_contact_angles(
        prepared.surface_m, prepared.origin_m, prepared.resolution_m, poses,
        layout.wheel_xy_m, geometry.wheel_radius_m,
    )  # fmt: skip
    return _mechanics(
        out.u,
        out.u_r,
        out.leak,
        out.valve,
        out.seal_elastic_n,
        out.seal_moment_nm,
        out.seal_pressure_n,
        out.flags,
        poses[:, 2],
        layout,
        geometry,
        params,
        inclination_rad,
        down,
        angles,
    )


def evaluate_uniform_gaps(
    outer_gap_m: np.ndarray,
    geometry: RobotGeometry,
    params: AdhesionParams,
    inclination_rad: float = math.pi / 2,
    downhill_body: tuple[float, float] = (0.0, -1.0),
    seal_preload_n: float | None = None,
) -> AdhesionResult:
    """The network and forces for a prescribed uniform gap per outer chamber arc (spec 5.12).

    outer_gap_m: (M, n) effective gap under each outer chamber's seal arc (m),
    one row per scenario. The elastic seal preload is ``seal_preload_n`` (N),
    centred; None: a flat wall's (k_w delta0 over the seal area). The inner
    seals have the uniform gap ``params.inner_seal_gap_m``.
    """
    gaps = np.atleast_2d(np.asarray(outer_gap_m, dtype=float))
    layout = SealLayout.build(geometry, params)
    if gaps.shape[1] != layout.n_outer:
        raise ValueError(
            f"outer_gap_m must have {layout.n_outer} columns (one per chamber), got {gaps.shape[1]}"
        )
    if np.any(gaps < 0) or not np.all(np.isfinite(gaps)):
        raise ValueError(f"outer_gap_m must be finite and >= 0, got min {float(np.min(gaps))}")
    n, n_ch = gaps.shape[0], layout.n_outer + 1
    arc = 2 * math.pi * geometry.outer_seal_outer_radius_m / layout.n_outer
    w_s = geometry.outer_seal_width_m
    ln_ratio = math.log(layout.r_out_m / layout.r_in_m)
    levels = pressure_levels(params)
    table = np.zeros((n, n_ch, levels.size))
    with np.errstate(divide="ignore"):
        # Radial laminar resistance of a sector, 12 mu ln(R_out / R_in) / (g^3 dtheta); orifice at R_out.
        a = 12.0 * params.air_viscosity_pa_s * ln_ratio / (gaps**3 * (2 * math.pi / layout.n_outer))
        b = params.air_density_kg_m3 / (2.0 * (params.discharge_coefficient * gaps * arc) ** 2)
    table[:, : layout.n_outer, :] = gap_flow(a[..., None], b[..., None], levels[None, None, :])
    seals, pump = inner_seals(layout, params), pump_params(params)
    u = np.empty((n, n_ch))
    u_r = np.empty(n)
    leak = np.empty((n, n_ch))
    valve = np.empty((n, n_ch))
    for k in range(n):
        _solve_network(
            table[k],
            levels,
            seals,
            pump,
            u[k],
            leak[k],
            valve[k],
            u_r[k : k + 1],
        )
    preload = _flat_preload(layout, params) if seal_preload_n is None else seal_preload_n
    seal_el = np.full(n, preload)
    # Pressure share kappa dp w l over the seal: each sector arc at its chamber's underpressure.
    seal_p = params.pressure_share * w_s * arc * u[:, : layout.n_outer].sum(axis=1)
    flags = np.zeros((n, 2), dtype=bool)
    # Express the body-frame downhill direction as a map direction at yaw 0.
    return _mechanics(
        u,
        u_r,
        leak,
        valve,
        seal_el,
        np.zeros((n, 2)),
        seal_p,
        flags,
        np.zeros(n),
        layout,
        geometry,
        params,
        inclination_rad,
        np.asarray(downhill_body, dtype=float),
    )


def _flat_preload(layout: SealLayout, params: AdhesionParams) -> float:
    q = min(
        params.winkler_stiffness_pa_per_m * params.lip_protrusion_m, params.contact_pressure_cap_pa
    )
    return q * layout.seal_area_m2


def nominal_downforce(
    geometry: RobotGeometry, params: AdhesionParams, inclination_rad: float
) -> float:
    """F_z at u_set on a flat wall (N): the reference for the lift-off margin's N_min."""
    layout = SealLayout.build(geometry, params)
    f_n, _ = gravity_components(geometry.mass_kg, inclination_rad)
    f_ch = params.setpoint_underpressure_pa * float(layout.chamber_area_m2.sum())
    return f_ch + f_n - _flat_preload(layout, params)


def _mechanics(
    u,
    u_r,
    leak,
    valve,
    seal_el,
    seal_moment,
    seal_p,
    flags,
    yaw,
    layout: SealLayout,
    geometry: RobotGeometry,
    params: AdhesionParams,
    inclination_rad,
    downhill,
    contact_angles=None,
) -> AdhesionResult:
    """Steps E-G, vectorized over poses; ``contact_angles`` (N, 3) the edges the wheels meet
    (None: a plane)."""
    f_i = u * layout.chamber_area_m2[None, :]
    f_ch = f_i.sum(axis=1)
    m_ch = f_i @ layout.chamber_centroid_m  # first moment sum F_i r_i, (N, 2)
    f_n, f_t = gravity_components(geometry.mass_kg, inclination_rad)
    c, s = np.cos(-yaw), np.sin(-yaw)
    d_body = np.stack(
        [c * downhill[0] - s * downhill[1], s * downhill[0] + c * downhill[1]], axis=1
    )
    fz = f_ch + f_n - seal_el
    moment = (
        m_ch
        + f_n * np.asarray(geometry.cog_offset_m)[None, :]
        - seal_moment
        + geometry.cog_height_m * f_t * d_body
    )
    wheels = layout.wheel_xy_m
    system = np.vstack([np.ones(3), wheels[:, 0], wheels[:, 1]])
    rhs = np.stack([fz, moment[:, 0], moment[:, 1]], axis=0)
    loads = np.linalg.solve(system, rhs).T
    with np.errstate(divide="ignore", invalid="ignore"):
        x_f = np.where(fz > 0, moment[:, 0] / fz, np.nan)
        y_f = np.where(fz > 0, moment[:, 1] / fz, np.nan)
    s_a = adhesion_score_from_params(fz, np.nan_to_num(x_f), np.nan_to_num(y_f), params)
    s_a = np.where(fz > 0, s_a, 1.0)
    n_seal = seal_el + seal_p
    fz_nom = nominal_downforce(geometry, params, inclination_rad)
    margins = {
        "slip_hold": params.wheel_friction * fz + params.seal_friction_static * n_seal - f_t,
        "climb": params.wheel_friction * fz - (f_t + params.seal_friction * n_seal),
        "liftoff": loads.min(axis=1) - 0.05 * fz_nom,
        "detach": fz,
        "pump": u_r - params.setpoint_underpressure_pa,
    }
    if contact_angles is None:
        contact_angles = np.zeros_like(loads)
    # the climb with each wheel's traction at the edge it meets (on a plane: the climb margin)
    margins["drive"] = drive_traction_n(loads, contact_angles, params.wheel_friction) - (
        f_t + params.seal_friction * n_seal
    )
    cause = np.zeros(u.shape[0], dtype=np.int8)
    cause |= np.where(margins["slip_hold"] < 0, CAUSE_SLIP, 0).astype(np.int8)
    cause |= np.where(margins["detach"] <= 0, CAUSE_DETACH, 0).astype(np.int8)
    cause |= np.where(
        (margins["liftoff"] < 0) & (margins["climb"] < 0), CAUSE_LIFTOFF_CLIMB, 0
    ).astype(np.int8)
    flag_dict = {
        "pump_saturated": margins["pump"] < 0,
        "valves_saturated": (valve >= 1.0 - 1e-9).any(axis=1),
        "seal_bottomed": flags[:, 0].copy(),
        "seal_overreach": flags[:, 1].copy(),
        "stalled": margins["drive"] < 0,
    }
    return AdhesionResult(
        u_chamber=u,
        u_reservoir=u_r,
        leak_chamber=leak,
        valve_opening=valve,
        f_chamber=f_ch,
        n_seal_elastic=seal_el,
        n_seal=n_seal,
        wheel_loads=loads,
        fz=fz,
        x_f=x_f,
        y_f=y_f,
        s_a=s_a,
        margins=margins,
        flags=flag_dict,
        drop_off=cause != 0,
        cause=cause,
        moment_chamber=m_ch,
        moment_seal=np.asarray(seal_moment, dtype=float),
    )
