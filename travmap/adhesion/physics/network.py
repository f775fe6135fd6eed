"""The steady pneumatic network (adhesion spec 5.7): chambers, inner seals between them, valves to
the reservoir, the pump curve; ideal regulators hold the setpoint until a valve saturates.
Underpressures u = p_atm - p (Pa) are positive; flows in m^3/s at ambient density."""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from travmap.adhesion.physics.flow import _flow, slit_coefficients
from travmap.config import AdhesionParams

# Underpressures at which each chamber's leak curve is tabulated, in [0, u_set].
N_PRESSURE_LEVELS = 24


class PumpParams(NamedTuple):
    """The pump and valves as the compiled solver reads them (SI units)."""

    setpoint_pa: float  # u_set of every chamber regulator
    max_flow_m3_s: float  # open-orifice flow of all pumps together, N_p Q_max,1
    max_underpressure_pa: float  # sealed underpressure of the pump curve
    curve_exponent: float  # n of Q_p = Q_max (1 - (u_r / u_max)^n)
    valve_cda_m2: float  # C_d A_v,max of one chamber valve
    air_density_kg_m3: float


class InnerSeals(NamedTuple):
    """The inner-seal edges between chambers i and j with their slit coefficients (a, b)."""

    edge_i: np.ndarray  # (E,) int64
    edge_j: np.ndarray  # (E,) int64
    edge_a: np.ndarray  # (E,) laminar coefficient (Pa s / m^3)
    edge_b: np.ndarray  # (E,) orifice coefficient (Pa s^2 / m^6)


def pump_params(params: AdhesionParams) -> PumpParams:
    return PumpParams(
        setpoint_pa=params.setpoint_underpressure_pa,
        max_flow_m3_s=params.n_pumps * params.pump_max_flow_m3_s,
        max_underpressure_pa=params.pump_max_underpressure_pa,
        curve_exponent=params.pump_curve_exponent,
        valve_cda_m2=params.discharge_coefficient * params.valve_max_area_m2,
        air_density_kg_m3=params.air_density_kg_m3,
    )


def inner_seals(layout, params: AdhesionParams) -> InnerSeals:
    """The inner seals of a :class:`SealLayout` with the uniform gap ``inner_seal_gap_m``."""
    edge_a, edge_b = slit_coefficients(
        params.inner_seal_gap_m, layout.edge_length_m, layout.edge_path_m, params
    )
    return InnerSeals(layout.edge_i, layout.edge_j, edge_a, edge_b)


def pressure_levels(params: AdhesionParams) -> np.ndarray:
    """Underpressures at which chamber leak curves are tabulated: [0, u_set] (a regulated
    chamber never exceeds its setpoint), quadratically spaced (laminar to orifice)."""
    return params.setpoint_underpressure_pa * 1.0001 * np.linspace(0.0, 1.0, N_PRESSURE_LEVELS) ** 2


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

    edges: the :class:`InnerSeals` between chambers and their slit coefficients.
    """
    edge_i, edge_j, edge_a, edge_b = edges.edge_i, edges.edge_j, edges.edge_a, edges.edge_b
    total = _table_value(table[i], levels, ui)
    for e in range(edge_i.shape[0]):
        if edge_i[e] == i:
            total += _flow(edge_a[e], edge_b[e], ui - u[edge_j[e]])
        elif edge_j[e] == i:
            total += _flow(edge_a[e], edge_b[e], ui - u[edge_i[e]])
    return total


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _illinois_point(a, fa, b, fb):  # pragma: no cover - compiled
    """The next point of the Illinois root in the bracket [a, b]: the secant's zero, or the
    middle where the secant leaves the bracket."""
    m = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
    if not (a < m < b):
        m = 0.5 * (a + b)
    return m


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _illinois_update(a, fa, b, fb, side, m, fm):  # pragma: no cover - compiled
    """One bracket update of the Illinois (modified regula falsi) root of a decreasing function
    with f(a) > 0 >= f(b): the new (a, fa, b, fb, side) after evaluating f(m) = fm."""
    if fm > 0.0:
        if side == -1:
            fb *= 0.5
        return m, fm, b, fb, -1
    if side == 1:
        fa *= 0.5
    return a, fa, m, fm, 1


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _chamber_pressures(u_r, u, table, levels, edges, pump):  # pragma: no cover - compiled
    """Gauss-Seidel over the chambers at a given reservoir underpressure u_r (u updated in place).

    A chamber holds u_set when its open valve can carry its inflow there; otherwise
    its valve is fully open and u_i solves valve flow = inflow (Illinois root).
    pump: the :class:`PumpParams`.
    """
    u_set, valve_cda, rho = pump.setpoint_pa, pump.valve_cda_m2, pump.air_density_kg_m3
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
                m = _illinois_point(a, fa, b, fb)
                fm = valve_cda * math.sqrt(2.0 * max(u_r - m, 0.0) / rho) - _inflow(
                    i, m, u, table, levels, edges
                )
                a, fa, b, fb, side = _illinois_update(a, fa, b, fb, side, m, fm)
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
    q_pump_max, u_pump_max = pump.max_flow_m3_s, pump.max_underpressure_pa
    pump_n = pump.curve_exponent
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
    u_set, q_pump_max = pump.setpoint_pa, pump.max_flow_m3_s
    u_pump_max, pump_n = pump.max_underpressure_pa, pump.curve_exponent
    valve_cda, rho = pump.valve_cda_m2, pump.air_density_kg_m3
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
    u_set, u_pump_max = pump.setpoint_pa, pump.max_underpressure_pa
    valve_cda, rho = pump.valve_cda_m2, pump.air_density_kg_m3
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
        m = _illinois_point(lo, f_lo, hi, f_hi)
        f_m = _network_residual(
            m,
            u,
            table,
            levels,
            edges,
            pump,
        )
        lo, f_lo, hi, f_hi, side = _illinois_update(lo, f_lo, hi, f_hi, side, m, f_m)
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
