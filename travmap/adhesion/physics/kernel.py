"""The compiled per-pose core of the adhesion model: steps A-D of the adhesion spec (5.4-5.7).

Per pose (x, y, yaw) in the map frame M: the chassis plane through the three wheel contacts (A),
the gap under every seal sample (B), the Level-1 conductances of the radial lines and of the
linear defects that cross the seal as ducts (C), and the pneumatic network iterated with the
pressure-dependent sub-grid gap (D). Steps E-G (forces, score, margins) are vectorised numpy in
:mod:`travmap.adhesion.physics.model`.

Inputs are named structures (:class:`SealSampling`, :class:`KernelParams`, :class:`WallFields`,
:class:`DefectPolylines`), outputs one :class:`KernelOutputs`; nothing is packed by position.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from travmap.adhesion.physics.flow import _flow
from travmap.adhesion.physics.network import (
    N_PRESSURE_LEVELS,
    InnerSeals,
    PumpParams,
    _regulated_state,
    _solve_network,
    inner_seals,
    pump_params,
)
from travmap.config import AdhesionParams

MAX_DUCTS = 256  # linear-defect crossings of the seal counted per pose


class KernelParams(NamedTuple):
    """The scalar parameters of steps A-D (SI units, names as in the adhesion spec)."""

    lip_protrusion_m: float  # delta0
    seal_travel_m: float  # delta_max
    winkler_stiffness_pa_per_m: float  # k_w
    contact_pressure_cap_pa: float  # q_max
    pressure_share: float  # kappa
    subgrid_gap_factor: float  # c_r
    subgrid_pressure_scale_pa: float  # q_0
    air_viscosity_pa_s: float  # mu
    air_density_kg_m3: float  # rho
    discharge_coefficient: float  # C_d
    bridging_radius_m: float  # r_t
    network_iterations: int
    pump: PumpParams
    inner: InnerSeals


def kernel_params(params: AdhesionParams, layout) -> KernelParams:
    return KernelParams(
        lip_protrusion_m=params.lip_protrusion_m,
        seal_travel_m=params.seal_travel_m,
        winkler_stiffness_pa_per_m=params.winkler_stiffness_pa_per_m,
        contact_pressure_cap_pa=params.contact_pressure_cap_pa,
        pressure_share=params.pressure_share,
        subgrid_gap_factor=params.subgrid_gap_factor,
        subgrid_pressure_scale_pa=params.subgrid_pressure_scale_pa,
        air_viscosity_pa_s=params.air_viscosity_pa_s,
        air_density_kg_m3=params.air_density_kg_m3,
        discharge_coefficient=params.discharge_coefficient,
        bridging_radius_m=params.bridging_radius_m,
        network_iterations=int(params.network_iterations),
        pump=pump_params(params),
        inner=inner_seals(layout, params),
    )


class SealSampling(NamedTuple):
    """Where the kernel samples the seal and the wheels, in the body frame B."""

    line_angle_rad: np.ndarray  # (L,) radial line angles
    line_chamber: np.ndarray  # (L,) int64 outer chamber of each line
    dtheta_rad: float  # angular width of one line
    radii_m: np.ndarray  # (S,) sample radii across the seal, R_in .. R_out
    radial_weight_m: np.ndarray  # (S,) trapezoid weights of the radial integral
    wheel_xy_m: np.ndarray  # (3, 2) wheel centres
    wheel_offsets_m: np.ndarray  # (P, 2) patch samples around a wheel centre
    n_chambers: int  # outer chambers + the central one


def seal_sampling(layout) -> SealSampling:
    return SealSampling(
        layout.line_angle_rad,
        layout.line_chamber,
        layout.line_dtheta_rad,
        layout.radii_m,
        layout.radial_weight_m,
        layout.wheel_xy_m,
        layout.wheel_offsets_m,
        layout.n_outer + 1,
    )


class WallFields(NamedTuple):
    """The prepared wall on its cell-centred grid [row = y, col = x] with origin (x0, y0) (m)."""

    surface_m: np.ndarray  # (ny, nx) heights, linear defects filled
    fields32: np.ndarray  # (ny, nx, 3) float32: envelope, surface, Sq_sub
    x0_m: float
    y0_m: float
    resolution_m: float


class DefectPolylines(NamedTuple):
    """Linear defects (cracks, joints) as polylines: vertices (V, 2) in M with their line id,
    width and depth per vertex (m)."""

    vertices_m: np.ndarray
    line_id: np.ndarray
    width_m: np.ndarray
    depth_m: np.ndarray


class KernelOutputs(NamedTuple):
    """Per pose (first axis N): chamber underpressures (N, n_ch) (Pa), reservoir (N,) (Pa), leak
    (N, n_ch) (m^3/s), valve openings (N, n_ch), seal elastic load (N,) (N) and its first moment
    (N, 2) (N m), the seal's pressure share (N,) (N), flags (N, 2): bottomed, overreach."""

    u: np.ndarray
    u_r: np.ndarray
    leak: np.ndarray
    valve: np.ndarray
    seal_elastic_n: np.ndarray
    seal_moment_nm: np.ndarray
    seal_pressure_n: np.ndarray
    flags: np.ndarray

    @classmethod
    def empty(cls, n_poses: int, n_chambers: int) -> KernelOutputs:
        return cls(
            np.empty((n_poses, n_chambers)),
            np.empty(n_poses),
            np.empty((n_poses, n_chambers)),
            np.empty((n_poses, n_chambers)),
            np.empty(n_poses),
            np.empty((n_poses, 2)),
            np.empty(n_poses),
            np.zeros((n_poses, 2), dtype=np.bool_),
        )


# ----------------------------------------------------------------------------- compiled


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
def _chassis_plane(wall, seal, px, py, cy, sy_, patch):  # pragma: no cover - compiled
    """Step A: (c0, c1, c2) of z_c = c0 + c1 x + c2 y in B through the three wheel contacts.

    Each wheel rests on the highest asperity of its patch above the patch's own trend
    (least-squares plane over the symmetric patch grid), so that a smooth slope does not lift
    the wheel by slope x half the patch. ``patch``: a work buffer of P samples.
    """
    wheel_xy, wheel_off = seal.wheel_xy_m, seal.wheel_offsets_m
    n_off = wheel_off.shape[0]
    off_xx = 0.0
    off_yy = 0.0
    for o in range(n_off):
        off_xx += wheel_off[o, 0] ** 2
        off_yy += wheel_off[o, 1] ** 2
    hk = np.empty(3)
    for k in range(3):
        mean = 0.0
        sx = 0.0
        sy = 0.0
        for o in range(n_off):
            bx = wheel_xy[k, 0] + wheel_off[o, 0]
            by = wheel_xy[k, 1] + wheel_off[o, 1]
            v = _bilinear(
                wall.surface_m,
                wall.x0_m,
                wall.y0_m,
                wall.resolution_m,
                px + cy * bx - sy_ * by,
                py + sy_ * bx + cy * by,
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
    # Through the three wheel points (Cramer's rule).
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
    return c0, c1, c2


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _seal_gaps(wall, seal, kp, px, py, cy, sy_, plane, g_base, sub):  # pragma: no cover
    """Step B, its pressure-independent part, at every seal sample (line, radius): the micro-gap
    plus lift-off into ``g_base``, c_r Sq_sub exp(-q_el / q_0) into ``sub``; returns the elastic
    seal load (N), its first moment (x, y) in B (N m) and the bottomed / overreach flags."""
    c0, c1, c2 = plane
    delta0, delta_max = kp.lip_protrusion_m, kp.seal_travel_m
    k_w, q_max = kp.winkler_stiffness_pa_per_m, kp.contact_pressure_cap_pa
    c_r, q0 = kp.subgrid_gap_factor, kp.subgrid_pressure_scale_pa
    radii, dtheta = seal.radii_m, seal.dtheta_rad
    bottomed = False
    overreach = False
    n_el = 0.0
    m_el_x = 0.0
    m_el_y = 0.0
    for li in range(seal.line_angle_rad.shape[0]):
        ca = math.cos(seal.line_angle_rad[li])
        sa = math.sin(seal.line_angle_rad[li])
        for s in range(radii.shape[0]):
            bx = radii[s] * ca
            by = radii[s] * sa
            wx = px + cy * bx - sy_ * by
            wy = py + sy_ * bx + cy * by
            h_env, h, sub_here = _bilinear3(
                wall.fields32, wall.x0_m, wall.y0_m, wall.resolution_m, wx, wy
            )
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
            sub[li, s] = c_r * sub_here * math.exp(-q / q0)
            area = seal.radial_weight_m[s] * radii[s] * dtheta
            n_el += q * area
            m_el_x += q * area * bx
            m_el_y += q * area * by
    return n_el, m_el_x, m_el_y, bottomed, overreach


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _defect_ducts(defects, seal, kp, px, py, cy, sy_, duct_a, duct_b, duct_ch):  # pragma: no cover
    """Step C for linear defects: each crossing of the seal (inside to outside or back) is a duct
    along its real path (g = width, l = depth, the tube's bridging depth taken off), however
    oblique; its (a, b) and chamber go into the buffers. Returns the number of ducts."""
    dv, dl, dw, dd = defects.vertices_m, defects.line_id, defects.width_m, defects.depth_m
    radii, dtheta = seal.radii_m, seal.dtheta_rad
    line_angle, n_lines = seal.line_angle_rad, seal.line_angle_rad.shape[0]
    r_in = radii[0]
    r_out = radii[radii.shape[0] - 1]
    mu, rho, c_d = kp.air_viscosity_pa_s, kp.air_density_kg_m3, kp.discharge_coefficient
    r_t = kp.bridging_radius_m
    n_vert = dv.shape[0]
    n_duct = 0
    v = 0
    while v < n_vert and n_duct < MAX_DUCTS:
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
                    seg = math.sqrt((dv[v + 1, 0] - dv[v, 0]) ** 2 + (dv[v + 1, 1] - dv[v, 1]) ** 2)
                else:
                    seg = 0.0
                w = dw[v]
                depth = max(dd[v] - w * w / (8.0 * r_t), 1e-6)
                run_a += 12.0 * mu * seg / (w * w * w * depth)
                run_min = min(run_min, w * depth)
                run_ang_x += rx
                run_ang_y += ry
            elif prev_cls == 0 and entry != 0 and entry != cls:
                bx = cy * run_ang_x + sy_ * run_ang_y
                by = -sy_ * run_ang_x + cy * run_ang_y
                ang = math.atan2(by, bx) - (line_angle[0] - 0.5 * dtheta)
                ang = ang - 2 * math.pi * math.floor(ang / (2 * math.pi))
                li = min(int(ang / dtheta), n_lines - 1)
                duct_a[n_duct] = run_a
                duct_b[n_duct] = rho / (2.0 * (c_d * run_min) ** 2)
                duct_ch[n_duct] = seal.line_chamber[li]
                n_duct += 1
                if n_duct >= MAX_DUCTS:
                    break
            prev_cls = cls
            v += 1
    return n_duct


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _line_conductances(seal, kp, u, g_base, sub, line_a, line_b):  # pragma: no cover - compiled
    """Step C for the radial lines at chamber underpressures ``u``: the sub-grid gap shrinks with
    the contact pressure's pressure share; series laminar ``line_a``, orifice ``line_b``."""
    radii, radial_w, dtheta = seal.radii_m, seal.radial_weight_m, seal.dtheta_rad
    r_out = radii[radii.shape[0] - 1]
    mu, rho, c_d = kp.air_viscosity_pa_s, kp.air_density_kg_m3, kp.discharge_coefficient
    for li in range(seal.line_angle_rad.shape[0]):
        pressure_factor = math.exp(
            -kp.pressure_share * u[seal.line_chamber[li]] / kp.subgrid_pressure_scale_pa
        )
        a = 0.0
        gmin = np.inf
        for s in range(radii.shape[0]):
            g = g_base[li, s] + sub[li, s] * pressure_factor
            g = max(g, 1e-9)
            a += radial_w[s] / (g * g * g * radii[s])
            gmin = min(gmin, g)
        line_a[li] = 12.0 * mu * a / dtheta
        line_b[li] = rho / (2.0 * (c_d * gmin * r_out * dtheta) ** 2)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _leak_table(seal, line_a, line_b, ducts, n_duct, levels, table):  # pragma: no cover
    """Each chamber's leak curve (lines and ducts into it) at the pressure levels, into ``table``."""
    duct_a, duct_b, duct_ch = ducts
    for i in range(table.shape[0]):
        for m in range(levels.shape[0]):
            table[i, m] = 0.0
    for li in range(line_a.shape[0]):
        ch = seal.line_chamber[li]
        for m in range(levels.shape[0]):
            table[ch, m] += _flow(line_a[li], line_b[li], levels[m])
    for d in range(n_duct):
        for m in range(levels.shape[0]):
            table[duct_ch[d], m] += _flow(duct_a[d], duct_b[d], levels[m])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _network_state(
    seal, kp, g_base, sub, ducts, n_duct, levels, work, u, leak, valve, u_r_buf
):  # pragma: no cover - compiled
    """Steps B-D iterated: conductances at the current pressures, the regulated fast path (all
    chambers at u_set), else the leak table and the network solve; until the pressures settle
    (the gaps depend on them only). Writes u, leak, valve (one pose) and u_r_buf[0]."""
    line_a, line_b, table, u_prev, leak_set = work
    duct_a, duct_b, duct_ch = ducts
    u_set = kp.pump.setpoint_pa
    n_ch = u.shape[0]
    for i in range(n_ch):
        u[i] = u_set
    for _it in range(kp.network_iterations):
        _line_conductances(seal, kp, u, g_base, sub, line_a, line_b)
        all_set = True
        for i in range(n_ch):
            if u[i] != u_set:
                all_set = False
        if all_set:
            for i in range(n_ch):
                leak_set[i] = 0.0
            for li in range(line_a.shape[0]):
                leak_set[seal.line_chamber[li]] += _flow(line_a[li], line_b[li], u_set)
            for d in range(n_duct):
                leak_set[duct_ch[d]] += _flow(duct_a[d], duct_b[d], u_set)
            if _regulated_state(leak_set, kp.pump, u, leak, valve, u_r_buf):
                break
        _leak_table(seal, line_a, line_b, ducts, n_duct, levels, table)
        for i in range(n_ch):
            u_prev[i] = u[i]
        _solve_network(table, levels, kp.inner, kp.pump, u, leak, valve, u_r_buf)
        changed = False
        for i in range(n_ch):
            if abs(u[i] - u_prev[i]) > 0.01:
                changed = True
        if not changed:
            break


@numba.njit(cache=True, nogil=True, error_model="numpy")
def pose_kernel(wall, seal, kp, defects, poses, out):  # pragma: no cover - compiled
    """Steps A-D at every pose (N, 3) as (x_m, y_m, yaw_rad) in M; writes ``out`` (KernelOutputs)."""
    n_lines = seal.line_angle_rad.shape[0]
    n_r = seal.radii_m.shape[0]
    n_ch = seal.n_chambers
    u_set = kp.pump.setpoint_pa
    levels = np.empty(N_PRESSURE_LEVELS)
    for m in range(N_PRESSURE_LEVELS):
        levels[m] = u_set * 1.0001 * (m / (N_PRESSURE_LEVELS - 1.0)) ** 2
    g_base = np.empty((n_lines, n_r))
    sub = np.empty((n_lines, n_r))
    work = (
        np.empty(n_lines),
        np.empty(n_lines),
        np.zeros((n_ch, N_PRESSURE_LEVELS)),
        np.empty(n_ch),
        np.empty(n_ch),
    )
    ducts = (np.empty(MAX_DUCTS), np.empty(MAX_DUCTS), np.empty(MAX_DUCTS, dtype=np.int64))
    u = np.empty(n_ch)
    u_r_buf = np.empty(1)
    patch = np.empty(seal.wheel_offsets_m.shape[0])
    r_in = seal.radii_m[0]
    r_out = seal.radii_m[n_r - 1]
    for p in range(poses.shape[0]):
        px, py = poses[p, 0], poses[p, 1]
        cy, sy_ = math.cos(poses[p, 2]), math.sin(poses[p, 2])
        plane = _chassis_plane(wall, seal, px, py, cy, sy_, patch)
        n_el, m_el_x, m_el_y, bottomed, overreach = _seal_gaps(
            wall, seal, kp, px, py, cy, sy_, plane, g_base, sub
        )
        n_duct = _defect_ducts(defects, seal, kp, px, py, cy, sy_, ducts[0], ducts[1], ducts[2])
        _network_state(
            seal,
            kp,
            g_base,
            sub,
            ducts,
            n_duct,
            levels,
            work,
            u,
            out.leak[p],
            out.valve[p],
            u_r_buf,
        )
        for i in range(n_ch):
            out.u[p, i] = u[i]
        out.u_r[p] = u_r_buf[0]
        # Pressure share on the seal: kappa dp over each line's seal area.
        share = 0.0
        for li in range(n_lines):
            share += (
                u[seal.line_chamber[li]] * (r_out - r_in) * (0.5 * (r_in + r_out)) * seal.dtheta_rad
            )
        out.seal_pressure_n[p] = kp.pressure_share * share
        out.seal_elastic_n[p] = n_el
        out.seal_moment_nm[p, 0] = m_el_x
        out.seal_moment_nm[p, 1] = m_el_y
        out.flags[p, 0] = bottomed
        out.flags[p, 1] = overreach
