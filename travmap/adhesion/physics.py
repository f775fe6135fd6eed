"""The seal / chamber / pump adhesion model: ground truth for simulation.

Implements steps A-G of specs/adhesion_model.md for a CROMSCI-like robot:

A. the chassis plane through the three wheel contacts (each on the highest
   asperity under its patch);
B. the gap under every outer-seal sample: micro-gap to the conformed envelope
   (grey closing of the surface with the seal tube's paraboloid, computed once
   per wall), lift-off where the lip cannot reach, and the latent sub-grid
   roughness gap c_r Sq_sub exp(-q / q_0) that depends on the contact pressure;
C. Level-1 seal conductances: the seal is sampled by radial lines; each line
   is a series path (laminar a = 12 mu int dr / (g^3 r dtheta), orifice
   b = rho / (2 (C_d g_min l)^2)); lines of one chamber act in parallel.
   Linear defects (cracks, joints) that cross the seal are ducts of their own
   width and depth (g = w, l = d, spec B2) along their real path, however
   oblique: radial lines alone miss oblique channels (the Level-2 Reynolds
   solve in :func:`reynolds_leakage` shows it);
D. the steady pneumatic network: 7 chambers, inter-chamber inner seals, valves
   to the reservoir, the pump curve; ideal regulators hold u_set until a valve
   saturates; steps B-D iterate ``network_iterations`` times;
E. chamber forces, seal elastic load and pressure share, gravity with the
   peeling moment, the statically determinate wheel loads;
F. S_A (the paper's eq. 1) from F_z and the point of downforce;
G. the safety margins and the drop-off flag with its causes.

Frames: the map frame M for walls and poses (x, y, yaw); the body frame B
(x forward, y left, z away from the wall) for the seal, chambers and wheels.
Underpressures u = p_atm - p (Pa) are positive. SI units throughout.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from travmap.adhesion.score import adhesion_score_from_params
from travmap.config import AdhesionParams, RobotGeometry

GRAVITY_M_S2 = 9.81
N_PRESSURE_LEVELS = 24

# Drop-off causes (bit flags in AdhesionResult.cause).
CAUSE_SLIP = 1
CAUSE_DETACH = 2
CAUSE_LIFTOFF_CLIMB = 4
CAUSE_NAMES = {CAUSE_SLIP: "slip", CAUSE_DETACH: "detach", CAUSE_LIFTOFF_CLIMB: "liftoff+climb"}


# ----------------------------------------------------------------------------- geometry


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


# ----------------------------------------------------------------------------- envelope


def conformed_envelope(
    heights_m: np.ndarray, resolution_m: float, bridging_radius_m: float
) -> np.ndarray:
    """H_env: grey closing of H with the paraboloid s(u, v) = -(u^2 + v^2) / (2 r_t).

    The surface a tube of radius r_t pressed from the robot side can touch; it
    fills grooves narrower than about sqrt(8 r_t depth). Exact and O(n) per
    row: the paraboloid is separable, and each 1-D pass is the lower envelope
    of parabolas (Felzenszwalb and Huttenlocher's distance transform). NaN
    cells are treated as very low (a hole the seal cannot touch).
    """
    h = np.asarray(heights_m, dtype=np.float64)
    if h.ndim != 2:
        raise ValueError(f"heights_m must be 2-D, got {h.ndim} dimensions")
    if resolution_m <= 0 or bridging_radius_m <= 0:
        raise ValueError("resolution_m and bridging_radius_m must be positive")
    alpha = resolution_m**2 / (2.0 * bridging_radius_m)  # parabola curvature per cell^2
    low = np.nanmin(h) - 1.0 if np.isfinite(h).any() else -1.0
    f = np.where(np.isfinite(h), h, low)
    dilated = -_erode_2d(-f, alpha)
    return _erode_2d(dilated, alpha)


def _erode_2d(f: np.ndarray, alpha: float) -> np.ndarray:
    """min over (u, v) of f(x + u, y + v) + alpha (u^2 + v^2), u, v in cells."""
    out = _erode_rows(np.ascontiguousarray(f), alpha)
    return _erode_rows(np.ascontiguousarray(out.T), alpha).T.copy()


@numba.njit(cache=True, nogil=True)
def _erode_rows(f, alpha):  # pragma: no cover - compiled
    ny, n = f.shape
    out = np.empty_like(f)
    v = np.empty(n, dtype=np.int64)
    z = np.empty(n + 1)
    g = np.empty(n)
    for row in range(ny):
        for i in range(n):
            g[i] = f[row, i] / alpha
        k = 0
        v[0] = 0
        z[0] = -np.inf
        z[1] = np.inf
        for q in range(1, n):
            s = ((g[q] + q * q) - (g[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
            while s <= z[k]:
                k -= 1
                s = ((g[q] + q * q) - (g[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
            k += 1
            v[k] = q
            z[k] = s
            z[k + 1] = np.inf
        k = 0
        for q in range(n):
            while z[k + 1] < q:
                k += 1
            d = q - v[k]
            out[row, q] = alpha * (d * d + g[v[k]])
    return out


# ----------------------------------------------------------------------------- flow laws


def gap_flow(a: np.ndarray, b: np.ndarray, dp_pa: np.ndarray) -> np.ndarray:
    """Q solving dp = a Q + b Q^2 (laminar + orifice in series), signed with dp (m^3/s)."""
    a, b, dp = np.broadcast_arrays(
        np.asarray(a, float), np.asarray(b, float), np.asarray(dp_pa, float)
    )
    mag = np.abs(dp)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.where(
            b > 0,
            2.0
            * mag
            / (a + np.sqrt(a * a + 4.0 * b * mag)),  # the stable form of (-a + sqrt(.)) / 2b
            mag / a,
        )
    return np.sign(dp) * np.where(np.isfinite(q), q, 0.0)


def slit_coefficients(gap_m, length_m, path_m, params: AdhesionParams):
    """(a, b) of a slit: gap g, width l (along the seal), flow path L (across it)."""
    g = np.asarray(gap_m, dtype=float)
    if np.any(g < 0):
        raise ValueError(f"gap_m must be >= 0, got min {float(np.min(g))}")
    with np.errstate(divide="ignore"):
        a = 12.0 * params.air_viscosity_pa_s * path_m / (g**3 * length_m)
        b = params.air_density_kg_m3 / (2.0 * (params.discharge_coefficient * g * length_m) ** 2)
    return a, b


def duct_flow(width_m, depth_m, path_m, dp_pa, params: AdhesionParams) -> np.ndarray:
    """Leak of a crack crossing the seal (spec B2): a slit with g = width, l = depth."""
    a, b = slit_coefficients(width_m, depth_m, path_m, params)
    return gap_flow(a, b, dp_pa)


# ----------------------------------------------------------------------------- results


@dataclass
class AdhesionResult:
    """What the adhesion system does at each of N poses (arrays over poses, SI units).

    u_chamber: (N, n+1) chamber underpressures, outer sectors then central (Pa);
    u_reservoir: (N,) (Pa); leak_chamber: (N, n+1) leak into each chamber from
    ambient (m^3/s); valve_opening: (N, n+1) in [0, 1]; wheel_loads: (N, 3) (N);
    fz, x_f, y_f: downforce (N) and its point in B (m); s_a: eq. 1 score;
    margins: slip_hold, climb, liftoff, detach, pump (positive = OK; N or Pa);
    flags: pump_saturated, valves_saturated, seal_bottomed, seal_overreach;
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


# ----------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class PreparedWall:
    """A wall ready for the physics: crack-free surface, its conformed envelope, Sq_sub."""

    surface_m: np.ndarray  # heights with linear defects filled (they leak as ducts instead)
    envelope_m: np.ndarray
    sq_sub_m: np.ndarray
    resolution_m: float
    origin_m: tuple[float, float]
    size_m: tuple[float, float]
    defect_vertices: np.ndarray
    defect_line_id: np.ndarray
    defect_width_m: np.ndarray
    defect_depth_m: np.ndarray
    fields32: (
        np.ndarray
    )  # (ny, nx, 3) float32: envelope, surface, Sq_sub interleaved (cache-friendly)


def prepare_wall(wall, params: AdhesionParams) -> PreparedWall:
    """Precompute what every pose needs (the conformed envelope: once per wall)."""
    surface = np.asarray(wall.heights_m, dtype=np.float64) + wall.crack_fill_m
    envelope = conformed_envelope(surface, wall.resolution_m, params.bridging_radius_m)
    d = wall.defects
    return PreparedWall(
        surface_m=surface,
        envelope_m=envelope,
        sq_sub_m=np.asarray(wall.sq_sub_m, dtype=np.float64),
        resolution_m=float(wall.resolution_m),
        origin_m=tuple(wall.origin_m),
        size_m=wall.size_m,
        defect_vertices=np.ascontiguousarray(d.vertices, dtype=np.float64),
        defect_line_id=np.ascontiguousarray(d.line_id, dtype=np.int64),
        defect_width_m=np.ascontiguousarray(d.width_m, dtype=np.float64),
        defect_depth_m=np.ascontiguousarray(d.depth_m, dtype=np.float64),
        fields32=np.ascontiguousarray(
            np.stack([envelope, surface, wall.sq_sub_m], axis=-1), dtype=np.float32
        ),
    )


def gravity_components(mass_kg: float, inclination_rad: float) -> tuple[float, float]:
    """(f_n, f_t): gravity toward the wall (negative pulls off) and along it (N)."""
    w = mass_kg * GRAVITY_M_S2
    return w * math.cos(inclination_rad), w * math.sin(inclination_rad)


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
    margin = geometry.outer_seal_outer_radius_m + 2 * prepared.resolution_m
    x0, y0 = prepared.origin_m
    w, h = prepared.size_m
    off = (
        (poses[:, 0] < x0 + margin)
        | (poses[:, 0] > x0 + w - margin)
        | (poses[:, 1] < y0 + margin)
        | (poses[:, 1] > y0 + h - margin)
    )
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
    n_ch = layout.n_outer + 1
    n = poses.shape[0]
    u = np.empty((n, n_ch))
    u_r = np.empty(n)
    leak = np.empty((n, n_ch))
    valve = np.empty((n, n_ch))
    seal_el = np.empty(n)
    seal_moment = np.empty((n, 2))
    seal_p = np.empty(n)
    flags = np.zeros((n, 2), dtype=np.bool_)
    edge_a, edge_b = slit_coefficients(
        params.inner_seal_gap_m, layout.edge_length_m, layout.edge_path_m, params
    )
    scalars = np.array(
        [
            params.lip_protrusion_m,
            params.seal_travel_m,
            params.winkler_stiffness_pa_per_m,
            params.contact_pressure_cap_pa,
            params.pressure_share,
            params.subgrid_gap_factor,
            params.subgrid_pressure_scale_pa,
            params.air_viscosity_pa_s,
            params.air_density_kg_m3,
            params.discharge_coefficient,
            params.bridging_radius_m,
            params.setpoint_underpressure_pa,
            params.n_pumps * params.pump_max_flow_m3_s,
            params.pump_max_underpressure_pa,
            params.pump_curve_exponent,
            params.discharge_coefficient * params.valve_max_area_m2,
            float(params.network_iterations),
        ]
    )
    _pose_kernel(
        prepared.surface_m,
        prepared.fields32,
        prepared.origin_m[0],
        prepared.origin_m[1],
        prepared.resolution_m,
        poses,
        layout.line_angle_rad,
        layout.line_chamber,
        layout.line_dtheta_rad,
        layout.radii_m,
        layout.radial_weight_m,
        layout.wheel_xy_m,
        layout.wheel_offsets_m,
        (layout.edge_i, layout.edge_j, edge_a, edge_b),
        n_ch,
        scalars,
        prepared.defect_vertices,
        prepared.defect_line_id,
        prepared.defect_width_m,
        prepared.defect_depth_m,
        u,
        u_r,
        leak,
        valve,
        seal_el,
        seal_moment,
        seal_p,
        flags,
    )
    return _mechanics(
        u,
        u_r,
        leak,
        valve,
        seal_el,
        seal_moment,
        seal_p,
        flags,
        poses[:, 2],
        layout,
        geometry,
        params,
        inclination_rad,
        down,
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
    levels = _pressure_levels(params)
    table = np.zeros((n, n_ch, levels.size))
    with np.errstate(divide="ignore"):
        # Radial laminar resistance of a sector, 12 mu ln(R_out / R_in) / (g^3 dtheta); orifice at R_out.
        a = 12.0 * params.air_viscosity_pa_s * ln_ratio / (gaps**3 * (2 * math.pi / layout.n_outer))
        b = params.air_density_kg_m3 / (2.0 * (params.discharge_coefficient * gaps * arc) ** 2)
    table[:, : layout.n_outer, :] = gap_flow(a[..., None], b[..., None], levels[None, None, :])
    edge_a, edge_b = slit_coefficients(
        params.inner_seal_gap_m, layout.edge_length_m, layout.edge_path_m, params
    )
    u = np.empty((n, n_ch))
    u_r = np.empty(n)
    leak = np.empty((n, n_ch))
    valve = np.empty((n, n_ch))
    for k in range(n):
        _solve_network(
            table[k],
            levels,
            (layout.edge_i, layout.edge_j, edge_a, edge_b),
            _pump_tuple(params),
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


def _pump_tuple(params: AdhesionParams) -> tuple[float, float, float, float, float, float]:
    """(u_set, q_pump_max, u_pump_max, pump_n, valve_cda, rho) for the compiled network solver."""
    return (
        params.setpoint_underpressure_pa,
        params.n_pumps * params.pump_max_flow_m3_s,
        params.pump_max_underpressure_pa,
        params.pump_curve_exponent,
        params.discharge_coefficient * params.valve_max_area_m2,
        params.air_density_kg_m3,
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


def _pressure_levels(params: AdhesionParams) -> np.ndarray:
    """Underpressures at which chamber leak curves are tabulated: [0, u_set] (a regulated
    chamber never exceeds its setpoint), quadratically spaced (laminar to orifice)."""
    return params.setpoint_underpressure_pa * 1.0001 * np.linspace(0.0, 1.0, N_PRESSURE_LEVELS) ** 2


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
) -> AdhesionResult:
    """Steps E-G, vectorized over poses."""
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


# ----------------------------------------------------------------------------- compiled core


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _bilinear_weights(ny, nx, x0, y0, res, x, y):  # pragma: no cover - compiled
    """Cell (iy, ix) and the four bilinear weights of map point (x, y) on a cell-centred grid; clamped."""
    fx = (x - x0) / res - 0.5
    fy = (y - y0) / res - 0.5
    ix = int(math.floor(fx))
    iy = int(math.floor(fy))
    tx = min(max(fx - ix, 0.0), 1.0)
    ty = min(max(fy - iy, 0.0), 1.0)
    ix = min(max(ix, 0), nx - 2)
    iy = min(max(iy, 0), ny - 2)
    return iy, ix, (1 - ty) * (1 - tx), (1 - ty) * tx, ty * (1 - tx), ty * tx


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _bilinear(field, x0, y0, res, x, y):  # pragma: no cover - compiled
    """Bilinear sample of a cell-centred grid at map point (x, y); clamps at the edges."""
    iy, ix, w00, w01, w10, w11 = _bilinear_weights(
        field.shape[0], field.shape[1], x0, y0, res, x, y
    )
    return (
        w00 * field[iy, ix]
        + w01 * field[iy, ix + 1]
        + w10 * field[iy + 1, ix]
        + w11 * field[iy + 1, ix + 1]
    )


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _bilinear3(fields, x0, y0, res, x, y):  # pragma: no cover - compiled
    """:func:`_bilinear` of the three interleaved fields (ny, nx, 3) at once."""
    iy, ix, w00, w01, w10, w11 = _bilinear_weights(
        fields.shape[0], fields.shape[1], x0, y0, res, x, y
    )
    a, b, c, d = fields[iy, ix], fields[iy, ix + 1], fields[iy + 1, ix], fields[iy + 1, ix + 1]
    return (
        w00 * a[0] + w01 * b[0] + w10 * c[0] + w11 * d[0],
        w00 * a[1] + w01 * b[1] + w10 * c[1] + w11 * d[1],
        w00 * a[2] + w01 * b[2] + w10 * c[2] + w11 * d[2],
    )


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _flow(a, b, dp):  # pragma: no cover - compiled
    mag = abs(dp)
    if mag == 0.0 or not (a < np.inf):
        return 0.0
    q = 2.0 * mag / (a + math.sqrt(a * a + 4.0 * b * mag))
    return q if dp > 0 else -q


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _table_value(row, levels, u):  # pragma: no cover - compiled
    """Linear interpolation of a chamber's leak curve at underpressure u."""
    m = levels.shape[0]
    if u <= 0.0:
        return 0.0
    if u >= levels[m - 1]:
        return row[m - 1]
    lo = 0
    hi = m - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if levels[mid] <= u:
            lo = mid
        else:
            hi = mid
    t = (u - levels[lo]) / (levels[hi] - levels[lo])
    return row[lo] + t * (row[hi] - row[lo])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _inflow(i, ui, u, table, levels, edges):  # pragma: no cover - compiled
    """Net inflow into chamber i at underpressure ui: leak from ambient + inner seals (m^3/s).

    edges = (edge_i, edge_j, edge_a, edge_b): the inner-seal edges and their slit coefficients.
    """
    edge_i, edge_j, edge_a, edge_b = edges
    total = _table_value(table[i], levels, ui)
    for e in range(edge_i.shape[0]):
        if edge_i[e] == i:
            total += _flow(edge_a[e], edge_b[e], ui - u[edge_j[e]])
        elif edge_j[e] == i:
            total += _flow(edge_a[e], edge_b[e], ui - u[edge_i[e]])
    return total


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _chamber_pressures(u_r, u, table, levels, edges, pump):  # pragma: no cover - compiled
    """Gauss-Seidel over the chambers at a given reservoir underpressure u_r (u updated in place).

    A chamber holds u_set when its open valve can carry its inflow there; otherwise
    its valve is fully open and u_i solves valve flow = inflow (Illinois root).
    pump = (u_set, q_pump_max, u_pump_max, pump_n, valve_cda, rho).
    """
    u_set, _, _, _, valve_cda, rho = pump
    n_ch = table.shape[0]
    target = min(u_set, u_r)
    for i in range(n_ch):
        u[i] = target
    for _sweep in range(3):
        for i in range(n_ch):
            need = _inflow(i, target, u, table, levels, edges)
            if need <= valve_cda * math.sqrt(2.0 * max(u_r - target, 0.0) / rho):
                u[i] = target
                continue
            a = 0.0
            b = target
            fa = valve_cda * math.sqrt(2.0 * u_r / rho) - _inflow(i, 0.0, u, table, levels, edges)
            fb = valve_cda * math.sqrt(2.0 * max(u_r - b, 0.0) / rho) - need
            if fa <= 0.0:
                u[i] = 0.0
                continue
            side = 0
            for _it in range(60):
                if b - a < 0.01:
                    break
                m = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
                if not (a < m < b):
                    m = 0.5 * (a + b)
                fm = valve_cda * math.sqrt(2.0 * max(u_r - m, 0.0) / rho) - _inflow(
                    i, m, u, table, levels, edges
                )
                if fm > 0.0:
                    a, fa = m, fm
                    if side == -1:
                        fb *= 0.5
                    side = -1
                else:
                    b, fb = m, fm
                    if side == 1:
                        fa *= 0.5
                    side = 1
            u[i] = 0.5 * (a + b)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _network_residual(
    u_r,
    u,
    table,
    levels,
    edges,
    pump,
):  # pragma: no cover - compiled
    """Pump flow minus the valves' total flow at u_r (chamber pressures solved in place)."""
    _, q_pump_max, u_pump_max, pump_n, _, _ = pump
    _chamber_pressures(u_r, u, table, levels, edges, pump)
    total = 0.0
    for i in range(table.shape[0]):
        total += max(_inflow(i, u[i], u, table, levels, edges), 0.0)
    return q_pump_max * (1.0 - (u_r / u_pump_max) ** pump_n) - total


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _regulated_state(
    leak_set,
    pump,
    u_out,
    leak_out,
    valve_out,
    u_r_out,
):  # pragma: no cover - compiled
    """The fast path: every chamber regulated at u_set (no valve saturated).

    Then the inner seals carry nothing and u_r follows from the pump curve at
    the total leak. Writes the state and returns True when it holds.
    """
    u_set, q_pump_max, u_pump_max, pump_n, valve_cda, rho = pump
    demand = leak_set.sum()
    if demand >= q_pump_max:
        return False
    u_r = u_pump_max * (1.0 - demand / q_pump_max) ** (1.0 / pump_n)
    cap = valve_cda * math.sqrt(2.0 * max(u_r - u_set, 0.0) / rho)
    if u_r < u_set or leak_set.max() > cap:
        return False
    u_r_out[0] = u_r
    for i in range(leak_set.shape[0]):
        u_out[i] = u_set
        leak_out[i] = leak_set[i]
        valve_out[i] = leak_set[i] / cap if cap > 0 else 0.0
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _solve_network(
    table,
    levels,
    edges,
    pump,
    u_out,
    leak_out,
    valve_out,
    u_r_out,
):  # pragma: no cover
    """Steady state with ideal regulators: an Illinois root on u_r around Gauss-Seidel over chambers."""
    u_set, _, u_pump_max, _, valve_cda, rho = pump
    n_ch = table.shape[0]
    u = np.empty(n_ch)
    leak_set = np.empty(n_ch)
    for i in range(n_ch):
        leak_set[i] = _table_value(table[i], levels, u_set)
    if _regulated_state(
        leak_set,
        pump,
        u_out,
        leak_out,
        valve_out,
        u_r_out,
    ):
        return
    # Outer root on u_r: pump flow minus valve flows, decreasing in u_r (Illinois method).
    lo = 0.0
    hi = u_pump_max
    f_lo = _network_residual(
        lo,
        u,
        table,
        levels,
        edges,
        pump,
    )
    f_hi = _network_residual(
        hi,
        u,
        table,
        levels,
        edges,
        pump,
    )
    side = 0
    for _ in range(60):
        if hi - lo < 0.01:
            break
        m = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo + hi)
        if not (lo < m < hi):
            m = 0.5 * (lo + hi)
        f_m = _network_residual(
            m,
            u,
            table,
            levels,
            edges,
            pump,
        )
        if f_m > 0.0:
            lo, f_lo = m, f_m
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            hi, f_hi = m, f_m
            if side == 1:
                f_lo *= 0.5
            side = 1
    _network_residual(
        0.5 * (lo + hi),
        u,
        table,
        levels,
        edges,
        pump,
    )
    u_r = 0.5 * (lo + hi)
    u_r_out[0] = u_r
    for i in range(n_ch):
        u_out[i] = u[i]
        leak_out[i] = _table_value(table[i], levels, u[i])
        q_valve = max(_inflow(i, u[i], u, table, levels, edges), 0.0)
        cap = valve_cda * math.sqrt(2.0 * max(u_r - u[i], 0.0) / rho)
        valve_out[i] = min(q_valve / cap, 1.0) if cap > 0 else 1.0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _pose_kernel(
    surface,
    fields,
    x0,
    y0,
    res,
    poses,
    line_angle,
    line_chamber,
    dtheta,
    radii,
    radial_w,
    wheel_xy,
    wheel_off,
    edges,
    n_ch,
    sc,
    dv,
    dl,
    dw,
    dd,
    u_out,
    u_r_out,
    leak_out,
    valve_out,
    seal_el_out,
    seal_m_out,
    seal_p_out,
    flags_out,
):  # pragma: no cover - compiled; tested through evaluate
    delta0 = sc[0]
    delta_max = sc[1]
    k_w = sc[2]
    q_max = sc[3]
    kappa = sc[4]
    c_r = sc[5]
    q0 = sc[6]
    mu = sc[7]
    rho = sc[8]
    c_d = sc[9]
    r_t = sc[10]
    u_set = sc[11]
    q_pump_max = sc[12]
    u_pump_max = sc[13]
    pump_n = sc[14]
    valve_cda = sc[15]
    n_iter = int(sc[16])
    pump = (u_set, q_pump_max, u_pump_max, pump_n, valve_cda, rho)
    n_lines = line_angle.shape[0]
    n_r = radii.shape[0]
    r_in = radii[0]
    r_out = radii[n_r - 1]
    seal_w = r_out - r_in
    n_levels = 24  # = N_PRESSURE_LEVELS
    levels = np.empty(n_levels)
    for m in range(n_levels):
        levels[m] = u_set * 1.0001 * (m / (n_levels - 1.0)) ** 2
    g_base = np.empty((n_lines, n_r))
    sub = np.empty((n_lines, n_r))
    line_a = np.empty(n_lines)
    line_b = np.empty(n_lines)
    table = np.zeros((n_ch, n_levels))
    u = np.empty(n_ch)
    u_prev = np.empty(n_ch)
    leak_set = np.empty(n_ch)
    u_r_buf = np.empty(1)
    patch = np.empty(wheel_off.shape[0])
    off_xx = 0.0
    off_yy = 0.0
    for o in range(wheel_off.shape[0]):
        off_xx += wheel_off[o, 0] ** 2
        off_yy += wheel_off[o, 1] ** 2
    duct_a = np.empty(256)
    duct_b = np.empty(256)
    duct_ch = np.empty(256, dtype=np.int64)
    n_vert = dv.shape[0]
    for p in range(poses.shape[0]):
        px = poses[p, 0]
        py = poses[p, 1]
        cy = math.cos(poses[p, 2])
        sy_ = math.sin(poses[p, 2])
        # Step A: each wheel rests on the highest asperity of its patch above the patch's own
        # trend (least-squares plane over the symmetric patch grid), so that a smooth slope does
        # not lift the wheel by slope x half the patch; then the chassis plane through the three.
        hk = np.empty(3)
        n_off = wheel_off.shape[0]
        for k in range(3):
            mean = 0.0
            sx = 0.0
            sy = 0.0
            for o in range(n_off):
                bx = wheel_xy[k, 0] + wheel_off[o, 0]
                by = wheel_xy[k, 1] + wheel_off[o, 1]
                v = _bilinear(
                    surface, x0, y0, res, px + cy * bx - sy_ * by, py + sy_ * bx + cy * by
                )
                patch[o] = v
                mean += v
                sx += v * wheel_off[o, 0]
                sy += v * wheel_off[o, 1]
            mean /= n_off
            gx = sx / off_xx if off_xx > 0 else 0.0
            gy = sy / off_yy if off_yy > 0 else 0.0
            best = -np.inf
            for o in range(n_off):
                best = max(best, patch[o] - gx * wheel_off[o, 0] - gy * wheel_off[o, 1])
            hk[k] = best
        # z_c = c0 + c1 x + c2 y through the three wheel points (Cramer's rule).
        x1, y1 = wheel_xy[0, 0], wheel_xy[0, 1]
        x2, y2 = wheel_xy[1, 0], wheel_xy[1, 1]
        x3, y3 = wheel_xy[2, 0], wheel_xy[2, 1]
        det = x1 * (y2 - y3) - y1 * (x2 - x3) + (x2 * y3 - x3 * y2)
        c1 = (hk[0] * (y2 - y3) - y1 * (hk[1] - hk[2]) + (hk[1] * y3 - hk[2] * y2)) / det
        c2 = (x1 * (hk[1] - hk[2]) - hk[0] * (x2 - x3) + (x2 * hk[2] - x3 * hk[1])) / det
        c0 = (
            x1 * (y2 * hk[2] - y3 * hk[1])
            - y1 * (x2 * hk[2] - x3 * hk[1])
            + hk[0] * (x2 * y3 - x3 * y2)
        ) / det
        # Step B (pressure-independent part): micro-gap, lift-off, elastic contact pressure.
        bottomed = False
        overreach = False
        n_el = 0.0
        m_el_x = 0.0
        m_el_y = 0.0
        for li in range(n_lines):
            ca = math.cos(line_angle[li])
            sa = math.sin(line_angle[li])
            for s in range(n_r):
                bx = radii[s] * ca
                by = radii[s] * sa
                wx = px + cy * bx - sy_ * by
                wy = py + sy_ * bx + cy * by
                h_env, h, sub_here = _bilinear3(fields, x0, y0, res, wx, wy)
                delta = h_env - (c0 + c1 * bx + c2 * by - delta0)
                if delta > delta_max:
                    bottomed = True
                    delta = delta_max
                lift = 0.0
                if delta < 0.0:
                    lift = -delta
                    overreach = True
                g_base[li, s] = max(h_env - h, 0.0) + lift
                q = min(k_w * max(delta, 0.0), q_max)
                # The pressure-independent part of the sub-grid gap: c_r Sq_sub exp(-q_el / q_0).
                sub[li, s] = c_r * sub_here * math.exp(-q / q0)
                area = radial_w[s] * radii[s] * dtheta
                n_el += q * area
                m_el_x += q * area * bx
                m_el_y += q * area * by
        # Linear defects crossing the seal: ducts along their real path (g = w, l = d).
        n_duct = 0
        v = 0
        while v < n_vert and n_duct < 256:
            run_a = 0.0
            run_min = np.inf
            run_ang_x = 0.0
            run_ang_y = 0.0
            entry = 0
            prev_cls = 2  # none yet
            line = dl[v]
            while v < n_vert and dl[v] == line:
                rx = dv[v, 0] - px
                ry = dv[v, 1] - py
                r = math.sqrt(rx * rx + ry * ry)
                cls = -1 if r < r_in else (1 if r > r_out else 0)
                if cls == 0:
                    if prev_cls != 0:
                        entry = prev_cls
                        run_a = 0.0
                        run_min = np.inf
                        run_ang_x = 0.0
                        run_ang_y = 0.0
                    if v + 1 < n_vert and dl[v + 1] == line:
                        seg = math.sqrt(
                            (dv[v + 1, 0] - dv[v, 0]) ** 2 + (dv[v + 1, 1] - dv[v, 1]) ** 2
                        )
                    else:
                        seg = 0.0
                    w = dw[v]
                    depth = max(dd[v] - w * w / (8.0 * r_t), 1e-6)
                    run_a += 12.0 * mu * seg / (w * w * w * depth)
                    run_min = min(run_min, w * depth)
                    run_ang_x += rx
                    run_ang_y += ry
                elif prev_cls == 0 and entry != 0 and entry != cls:
                    # Crossed the seal from inside to outside, or back: a leak path.
                    bx = cy * run_ang_x + sy_ * run_ang_y
                    by = -sy_ * run_ang_x + cy * run_ang_y
                    ang = math.atan2(by, bx) - (line_angle[0] - 0.5 * dtheta)
                    ang = ang - 2 * math.pi * math.floor(ang / (2 * math.pi))
                    li = min(int(ang / dtheta), n_lines - 1)
                    duct_a[n_duct] = run_a
                    duct_b[n_duct] = rho / (2.0 * (c_d * run_min) ** 2)
                    duct_ch[n_duct] = line_chamber[li]
                    n_duct += 1
                    if n_duct >= 256:
                        break
                prev_cls = cls
                v += 1
        # Steps B-D iterated: sub-grid gaps depend on the pressure through the contact pressure.
        for i in range(n_ch):
            u[i] = u_set
        for _it in range(n_iter):
            for li in range(n_lines):
                pressure_factor = math.exp(-kappa * u[line_chamber[li]] / q0)
                a = 0.0
                gmin = np.inf
                for s in range(n_r):
                    g = g_base[li, s] + sub[li, s] * pressure_factor
                    g = max(g, 1e-9)
                    a += radial_w[s] / (g * g * g * radii[s])
                    gmin = min(gmin, g)
                line_a[li] = 12.0 * mu * a / dtheta
                line_b[li] = rho / (2.0 * (c_d * gmin * r_out * dtheta) ** 2)
            # Fast path (all chambers at u_set, no valve saturated): no leak table needed.
            all_set = True
            for i in range(n_ch):
                if u[i] != u_set:
                    all_set = False
            if all_set:
                for i in range(n_ch):
                    leak_set[i] = 0.0
                for li in range(n_lines):
                    leak_set[line_chamber[li]] += _flow(line_a[li], line_b[li], u_set)
                for d in range(n_duct):
                    leak_set[duct_ch[d]] += _flow(duct_a[d], duct_b[d], u_set)
                if _regulated_state(
                    leak_set,
                    pump,
                    u,
                    leak_out[p],
                    valve_out[p],
                    u_r_buf,
                ):
                    break
            # The leak curve of each chamber, tabulated over the pressure levels.
            for i in range(n_ch):
                for m in range(n_levels):
                    table[i, m] = 0.0
            for li in range(n_lines):
                ch = line_chamber[li]
                for m in range(n_levels):
                    table[ch, m] += _flow(line_a[li], line_b[li], levels[m])
            for d in range(n_duct):
                for m in range(n_levels):
                    table[duct_ch[d], m] += _flow(duct_a[d], duct_b[d], levels[m])
            changed = False
            for i in range(n_ch):
                u_prev[i] = u[i]
            _solve_network(
                table,
                levels,
                edges,
                pump,
                u,
                leak_out[p],
                valve_out[p],
                u_r_buf,
            )
            for i in range(n_ch):
                if abs(u[i] - u_prev[i]) > 0.01:
                    changed = True
            if not changed:
                break  # the gaps depend on u only: converged
        for i in range(n_ch):
            u_out[p, i] = u[i]
        u_r_out[p] = u_r_buf[0]
        # Pressure share on the seal: kappa dp over each line's seal area.
        share = 0.0
        for li in range(n_lines):
            share += u[line_chamber[li]] * seal_w * (0.5 * (r_in + r_out)) * dtheta
        seal_p_out[p] = kappa * share
        seal_el_out[p] = n_el
        seal_m_out[p, 0] = m_el_x
        seal_m_out[p, 1] = m_el_y
        flags_out[p, 0] = bottomed
        flags_out[p, 1] = overreach


# ----------------------------------------------------------------------------- Level 2 (validation)


def level1_leakage(
    gap_m: np.ndarray, r_in_m: float, r_out_m: float, u_pa: np.ndarray, params: AdhesionParams
) -> np.ndarray:
    """Level-1 leak per radial line of a seal strip (m^3/s): numpy reference of the kernel's law.

    gap_m: (n_theta, n_r) gap at the cell centres of the unrolled strip, row =
    angle (periodic), column = radius from r_in to r_out; u_pa: (n_theta,)
    underpressure on the inner edge. Each line is a series path with
    a = 12 mu int dr / (g^3 r dtheta) and b = rho / (2 (C_d g_min r_out dtheta)^2).
    """
    gap = np.asarray(gap_m, dtype=float)
    if np.any(gap < 0):
        raise ValueError("gap_m must be >= 0")
    n_theta, n_r = gap.shape
    dtheta = 2 * math.pi / n_theta
    dr = (r_out_m - r_in_m) / n_r
    r = r_in_m + (np.arange(n_r) + 0.5) * dr
    g = np.maximum(gap, 1e-9)
    a = 12.0 * params.air_viscosity_pa_s * (dr / (g**3 * r[None, :])).sum(axis=1) / dtheta
    b = params.air_density_kg_m3 / (
        2.0 * (params.discharge_coefficient * g.min(axis=1) * r_out_m * dtheta) ** 2
    )
    return gap_flow(a, b, np.broadcast_to(u_pa, (n_theta,)))


def reynolds_leakage(
    gap_m: np.ndarray,
    r_in_m: float,
    r_out_m: float,
    u_pa: np.ndarray,
    params: AdhesionParams,
    inertia: bool = False,
    inertia_coefficient: float = 1e-3,
    picard_iterations: int = 8,
) -> np.ndarray:
    """Level 2: 2-D Reynolds lubrication on the unrolled seal strip; leak per angle cell (m^3/s).

    Solves div(K grad u) = 0 in polar coordinates by finite volumes, with
    K = g^3 / (12 mu), u = u_pa(theta) on the inner edge (the chambers) and
    u = 0 on the outer edge (ambient), theta periodic. Returns the flow into
    the chambers through each inner-edge face. With ``inertia``, K is reduced
    to K / (1 + c_t Re), Re = rho |q| / mu (q the flux per unit width), by
    Picard iteration. Sparse direct solve (scipy); validation path only.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve

    gap = np.asarray(gap_m, dtype=float)
    if gap.ndim != 2 or np.any(gap < 0):
        raise ValueError("gap_m must be a 2-D array of gaps >= 0")
    n_theta, n_r = gap.shape
    u_in = np.broadcast_to(np.asarray(u_pa, dtype=float), (n_theta,))
    dtheta = 2 * math.pi / n_theta
    dr = (r_out_m - r_in_m) / n_r
    r = r_in_m + (np.arange(n_r) + 0.5) * dr
    k_lam = np.maximum(gap, 1e-9) ** 3 / (12.0 * params.air_viscosity_pa_s)
    k = k_lam.copy()
    idx = np.arange(n_theta * n_r).reshape(n_theta, n_r)

    def harmonic(a, b):
        return 2.0 * a * b / (a + b)

    for _ in range(picard_iterations if inertia else 1):
        g_rad = (
            harmonic(k[:, :-1], k[:, 1:])
            * (r_in_m + (np.arange(1, n_r) * dr))[None, :]
            * dtheta
            / dr
        )
        g_tan = harmonic(k, np.roll(k, -1, axis=0)) * dr / (r[None, :] * dtheta)
        g_in = k[:, 0] * r_in_m * dtheta / (0.5 * dr)
        g_out = k[:, -1] * r_out_m * dtheta / (0.5 * dr)
        # Each face between cells i and j adds g to both diagonals and -g off the diagonal.
        face_i = np.concatenate([idx[:, :-1].ravel(), idx.ravel()])
        face_j = np.concatenate([idx[:, 1:].ravel(), np.roll(idx, -1, axis=0).ravel()])
        face_g = np.concatenate([g_rad.ravel(), g_tan.ravel()])
        diag = np.zeros(n_theta * n_r)
        np.add.at(diag, face_i, face_g)
        np.add.at(diag, face_j, face_g)
        diag[idx[:, 0]] += g_in
        diag[idx[:, -1]] += g_out
        cells = np.arange(diag.size)
        matrix = coo_matrix(
            (
                np.concatenate([diag, -face_g, -face_g]),
                (np.concatenate([cells, face_i, face_j]), np.concatenate([cells, face_j, face_i])),
            ),
            shape=(diag.size, diag.size),
        ).tocsr()
        rhs = np.zeros(diag.size)
        rhs[idx[:, 0]] = g_in * u_in
        u = spsolve(matrix, rhs).reshape(n_theta, n_r)
        if inertia:
            du_dr = np.gradient(u, dr, axis=1)
            du_dt = (np.roll(u, -1, axis=0) - np.roll(u, 1, axis=0)) / (2 * dtheta * r[None, :])
            flux = k * np.hypot(du_dr, du_dt)
            k = k_lam / (
                1.0
                + inertia_coefficient * params.air_density_kg_m3 * flux / params.air_viscosity_pa_s
            )
    return g_in * (u_in - u[:, 0])
