"""The seal/chamber/pump model: spec 5.12 reference scenarios and the behaviours the spec names."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from travmap.adhesion.physics import (
    CAUSE_DETACH,
    CAUSE_LIFTOFF_CLIMB,
    CAUSE_SLIP,
    conformed_envelope,
    dropoff_score_limit,
    duct_flow,
    evaluate,
    evaluate_uniform_gaps,
    gravity_holds,
    prepare_wall,
)
from travmap.adhesion.physics.validation import level1_leakage, reynolds_leakage
from travmap.config import AdhesionParams, RobotGeometry
from travmap.sim.defects import add_spall, add_step, carve_linear_defect
from travmap.sim.surfaces import LinearDefects, Wall

GEO, PAR = RobotGeometry(), AdhesionParams()
UM = 1e-6

# specs/adhesion_model.md 5.12: gap per outer chamber (sectors at 30, 90, ..., 330 deg).
SCENARIOS = {
    # name: (gaps, u_r kPa, outer u kPa, sum Q L/s, F_ch, F_z, (x_F, y_F), N_k, S_A, climb)
    "smooth 50 um": (
        [50 * UM] * 6,
        23.0,
        [6.0] * 6,
        0.2,
        2185,
        1685,
        (0.0, -0.039),
        (361, 662, 662),
        0.36,
        330,
    ),
    "rough 200 um": (
        [200 * UM] * 6,
        21.0,
        [6.0] * 6,
        11.8,
        2185,
        1685,
        (0.0, -0.039),
        (361, 662, 662),
        0.36,
        330,
    ),
    "very rough 400 um": (
        [400 * UM] * 6,
        15.1,
        [6.0] * 6,
        46.2,
        2185,
        1685,
        (0.0, -0.039),
        (361, 662, 662),
        0.36,
        330,
    ),
    "sector 6 gap 2 mm": (
        [100 * UM] * 5 + [2e-3],
        16.6,
        [6, 6, 6, 6, 6, 3.2],
        37.4,
        2047,
        1547,
        (-0.020, -0.031),
        (371, 671, 505),
        0.34,
        254,
    ),
    "sector 6 gap 5 mm": (
        [100 * UM] * 5 + [5e-3],
        16.2,
        [6, 6, 6, 6, 6, 0.6],
        40.2,
        1920,
        1420,
        (-0.043, -0.022),
        (379, 680, 361),
        0.44,
        184,
    ),
    "all 800 um": (
        [800 * UM] * 6,
        6.9,
        [4.3] * 6,
        94.5,
        1691,
        1191,
        (0.0, -0.056),
        (197, 497, 497),
        0.82,
        59,
    ),
    "all 1.2 mm": (
        [1.2e-3] * 6,
        5.3,
        [2.2] * 6,
        103.9,
        1016,
        516,
        (0.0, -0.128),
        (-28, 272, 272),
        1.00,
        -314,
    ),
}
# Hold margins differ on purpose: spec 5.10 defines slip_hold with the STATIC seal friction
# (mu_s,s = 0.4 in 5.2), while the 5.12 table was computed with the sliding 0.3. With 0.4 the
# margins are (N): 890, 890, 890, 798, 713, 565, 115 (the table: 811, 811, 811, 721, 638, 489, 51).
HOLD_STATIC = [890, 890, 890, 798, 713, 565, 115]


@pytest.fixture(scope="module")
def scenarios():
    gaps = np.array([row[0] for row in SCENARIOS.values()])
    return evaluate_uniform_gaps(gaps, GEO, PAR, seal_preload_n=500.0)


def rel(expected, tol=0.05, abs_=0.0):
    return pytest.approx(expected, rel=tol, abs=abs_)


@pytest.mark.parametrize("k,name", list(enumerate(SCENARIOS)))
def test_reference_scenarios_within_5_percent(scenarios, k, name):
    _, u_r, u_outer, q, f_ch, fz, xy, loads, s_a, climb = SCENARIOS[name]
    r = scenarios
    assert r.u_reservoir[k] / 1e3 == rel(u_r), "u_r"
    assert r.u_chamber[k, :6] / 1e3 == rel(u_outer, abs_=0.05), "outer chambers"
    assert r.u_chamber[k, 6] / 1e3 == rel(min(6.0, u_r), abs_=0.05), "central chamber"
    assert r.total_leak[k] * 1e3 == rel(q, abs_=0.02), "leak"
    assert r.f_chamber[k] == rel(f_ch), "F_ch"
    assert r.fz[k] == rel(fz), "F_z"
    assert (r.x_f[k], r.y_f[k]) == rel(xy, abs_=0.002), "point of downforce"
    assert r.wheel_loads[k] == rel(loads, abs_=5.0), "wheel loads"
    assert r.s_a[k] == rel(s_a, abs_=0.01), "S_A"
    assert r.margins["climb"][k] == rel(climb, abs_=5.0), "climb margin"
    assert r.margins["slip_hold"][k] == rel(HOLD_STATIC[k], abs_=5.0), "hold margin (static)"


def test_regulators_mask_degradation_until_the_pump_saturates(scenarios):
    s_a = scenarios.s_a
    assert s_a[0] == pytest.approx(s_a[1]) == pytest.approx(s_a[2])  # 50 -> 400 um: masked
    assert not scenarios.flags["valves_saturated"][2]  # 400 um: regulated, 46 L/s
    assert scenarios.flags["valves_saturated"][5]  # 800 um: valves wide open, u_r near u_set
    assert scenarios.margins["pump"][6] < 0  # 1.2 mm: the reservoir falls below the setpoint
    assert s_a[5] > s_a[2] + 0.4  # S_A jumps once the regulators run out


def test_local_defect_empties_only_its_chamber_and_moves_the_load(scenarios):
    u = scenarios.u_chamber[4]
    assert u[5] < 1000 and np.all(u[[0, 1, 2, 3, 4, 6]] == pytest.approx(6000))
    assert scenarios.x_f[4] < -0.03  # the load centre moves away from the 330 deg sector


def test_drop_off_causes_are_reported_separately(scenarios):
    assert scenarios.drop_off.tolist() == [False] * 6 + [True]
    assert scenarios.cause[6] == CAUSE_LIFTOFF_CLIMB
    assert scenarios.cause_names(6) == ["liftoff+climb"]
    # Slip: wet, slippery wall (low friction).
    slippery = AdhesionParams(wheel_friction=0.1, seal_friction_static=0.05, seal_friction=0.05)
    r = evaluate_uniform_gaps(np.array([[50 * UM] * 6]), GEO, slippery, seal_preload_n=500.0)
    assert r.cause[0] == CAUSE_SLIP
    # Detach: on a ceiling with the chambers empty (2 mm under every sector), gravity pulls off.
    r = evaluate_uniform_gaps(
        np.array([[2e-3] * 6]), GEO, PAR, inclination_rad=math.pi, seal_preload_n=500.0
    )
    assert r.cause[0] & CAUSE_DETACH and r.fz[0] <= 0 and r.s_a[0] == 1.0


def test_laminar_leakage_scales_with_gap_cubed():
    r = evaluate_uniform_gaps(
        np.array([[10 * UM] * 6, [20 * UM] * 6]), GEO, PAR, seal_preload_n=500.0
    )
    assert r.total_leak[1] / r.total_leak[0] == pytest.approx(8.0, rel=0.03)


@pytest.mark.parametrize(
    "w,d,q_l_s",
    [(0.3e-3, 5e-3, 0.06), (1e-3, 10e-3, 0.57), (3e-3, 15e-3, 2.7), (15e-3, 10e-3, 9.0)],
)
def test_crack_crossings_match_spec_b2(w, d, q_l_s):
    # The spec's values have one or two significant digits (0.06 L/s is 0.057).
    assert duct_flow(w, d, 0.04, 6000.0, PAR) * 1e3 == pytest.approx(q_l_s, rel=0.06)


# ----------------------------------------------------------------------------- on surfaces


def flat_wall(size=1.4, res=0.001, sq_sub=40 * UM, tilt=(0.0, 0.0)):
    n = int(round(size / res))
    x = -0.5 * size + (np.arange(n) + 0.5) * res
    heights = tilt[0] * x[None, :] + tilt[1] * x[:, None]
    return Wall(
        heights,
        res,
        (-0.5 * size, -0.5 * size),
        np.full((n, n), sq_sub, np.float32),
        np.zeros((n, n), np.float32),
        LinearDefects(),
    )


def test_flat_wall_is_the_nominal_case():
    r = evaluate(flat_wall(), np.array([[0.0, 0.0, 0.0]]), GEO, PAR)
    assert r.u_chamber[0] == pytest.approx(6000.0)
    assert r.n_seal_elastic[0] == pytest.approx(5000.0 * math.pi * (0.4**2 - 0.36**2), rel=0.01)
    assert r.y_f[0] == pytest.approx(-0.15 * 45 * 9.81 / r.fz[0], rel=1e-6)  # peeling alone
    assert not r.drop_off[0]


def test_chassis_follows_a_tilted_plane():
    poses = np.array([[0.0, 0.0, 0.3], [0.1, -0.1, 2.0]])
    flat = evaluate(flat_wall(), poses, GEO, PAR)
    tilted = evaluate(flat_wall(tilt=(0.05, -0.03)), poses, GEO, PAR)
    np.testing.assert_allclose(tilted.fz, flat.fz, rtol=1e-6)
    np.testing.assert_allclose(tilted.s_a, flat.s_a, atol=1e-6)


def test_yaw_rotates_gravity_into_the_body_frame():
    r = evaluate(flat_wall(), np.array([[0.0, 0.0, math.pi / 2]]), GEO, PAR)
    # Facing +y (up the wall): downhill is body -x, so the load centre moves to -x.
    assert r.x_f[0] == pytest.approx(-0.039, abs=0.001) and abs(r.y_f[0]) < 1e-6


def test_single_hairline_crack_is_harmless():
    wall = flat_wall()
    verts = np.stack(
        [np.linspace(-0.6, 0.6, 601), np.full(601, 0.05)], axis=1
    )  # crosses the seal twice
    width, depth = np.full(601, 0.3e-3), np.full(601, 5e-3)
    carve_linear_defect(
        wall.heights_m, wall.crack_fill_m, wall.resolution_m, wall.origin_m, verts, width, depth
    )
    wall.defects.add(verts, width, depth)
    pose = np.array([[0.0, 0.0, 0.0]])
    clean, cracked = evaluate(flat_wall(), pose, GEO, PAR), evaluate(wall, pose, GEO, PAR)
    extra = cracked.total_leak[0] - clean.total_leak[0]
    assert extra * 1e3 == pytest.approx(2 * 0.06, rel=0.25)  # two crossings of ~0.06 L/s (spec B2)
    assert cracked.s_a[0] == pytest.approx(clean.s_a[0], abs=1e-6)
    assert not cracked.drop_off[0]


def test_local_recess_under_one_chamber_empties_it():
    wall = flat_wall()
    # A 100 mm recess, 30 mm deep, under the seal at 330 deg (chamber 6) of a robot at yaw 0.
    # (An 80 mm x 15 mm spall leaks about 21 L/s: its open valve still carries that.)
    a = math.radians(330.0)
    add_spall(
        wall.heights_m,
        wall.resolution_m,
        wall.origin_m,
        np.random.default_rng(0),
        (0.38 * math.cos(a), 0.38 * math.sin(a)),
        0.10,
        0.03,
    )
    r = evaluate(wall, np.array([[0.0, 0.0, 0.0]]), GEO, PAR)
    u = r.u_chamber[0]
    assert u[5] < 5000.0  # chamber 6 saturated
    assert np.all(u[[0, 1, 2, 3, 4]] == pytest.approx(6000.0))
    assert r.leak_chamber[0, 5] > 10 * r.leak_chamber[0, 0]
    assert r.x_f[0] < -0.005  # the load moves away from the defect


def _across_step(height_m):
    wall = flat_wall(size=2.0)
    add_step(
        wall.heights_m, wall.resolution_m, wall.origin_m, (0.0, 0.0), 0.0, height_m
    )  # x > 0 offset
    xs = np.linspace(-0.5, 0.5, 41)
    return xs, evaluate(wall, np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)]), GEO, PAR)


def test_a_15mm_step_is_rated_hazardous_before_it_is_a_drop_off():
    xs, r = _across_step(-0.015)
    assert r.s_a.max() == 1.0 and not r.drop_off.any()
    assert r.s_a[0] == pytest.approx(
        r.s_a[-1], abs=1e-6
    )  # fully on either level: nominal (float32 fields)
    assert r.s_a[0] < 0.4
    straddle = np.abs(xs) < 0.3  # the lip lifts off the low side or bottoms out on the high side
    assert (r.flags["seal_overreach"] | r.flags["seal_bottomed"])[straddle].all()


@pytest.mark.parametrize("height_m", [-0.03, 0.03])
def test_a_30mm_step_drops_the_robot_off_while_straddled(height_m):
    xs, r = _across_step(height_m)
    assert not r.drop_off[0] and not r.drop_off[-1]
    assert r.drop_off.any() and (r.cause[r.drop_off] & CAUSE_LIFTOFF_CLIMB).all()
    assert np.abs(xs[r.drop_off]).max() < 0.4  # only while the seal straddles the step


def test_inclination_floor_wall_ceiling():
    pose = np.array([[0.0, 0.0, 0.0]])
    floor = evaluate(flat_wall(), pose, GEO, PAR, inclination_rad=0.0)
    wall = evaluate(flat_wall(), pose, GEO, PAR, inclination_rad=math.pi / 2)
    ceiling = evaluate(flat_wall(), pose, GEO, PAR, inclination_rad=math.pi)
    weight = 45 * 9.81
    assert floor.fz[0] - wall.fz[0] == pytest.approx(weight, rel=1e-6)
    assert wall.fz[0] - ceiling.fz[0] == pytest.approx(weight, rel=1e-6)
    assert abs(floor.y_f[0]) < 1e-9 and abs(ceiling.y_f[0]) < 1e-9  # no peeling moment


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 180.0), st.floats(0.1, 1.2))
def test_gravity_holds_on_floors_and_slopes_up_to_the_wheels_friction_angle(incl_deg, mu):
    """mu cos(beta) >= sin(beta) with gravity pressing the robot on: beta <= atan(mu), the
    friction angle (31 deg at the default mu_w 0.6); never on a vertical wall or overhang."""
    friction_angle = math.degrees(math.atan(mu))
    assume(abs(incl_deg - friction_angle) > 1e-6)
    assert gravity_holds(math.radians(incl_deg), mu) == (incl_deg < friction_angle)


def test_the_score_makes_a_drop_off_only_where_gravity_does_not_hold_unless_asked():
    asked = PAR.model_copy(update={"score_dropoff_where_gravity_holds": True})
    assert dropoff_score_limit(PAR, 0.0) == math.inf
    assert dropoff_score_limit(PAR, math.radians(30.0)) == math.inf
    for inclination_deg in (32.0, 90.0, 135.0, 180.0):
        assert dropoff_score_limit(PAR, math.radians(inclination_deg)) == PAR.score_dropoff_above
    assert dropoff_score_limit(asked, 0.0) == PAR.score_dropoff_above


# ----------------------------------------------------------------------------- Level 1 vs Level 2


def _strip(n_theta=2880, n_r=40, background=20 * UM):
    r_in, r_out = 0.36, 0.40
    dtheta, dr = 2 * math.pi / n_theta, (r_out - r_in) / n_r
    th = (np.arange(n_theta) + 0.5) * dtheta
    r = r_in + (np.arange(n_r) + 0.5) * dr
    return th, r, np.full((n_theta, n_r), background)


def test_level2_equals_level1_and_the_closed_form_on_a_uniform_gap():
    _, _, gap = _strip()
    q2 = reynolds_leakage(gap, 0.36, 0.40, 6000.0, PAR).sum()
    q1 = level1_leakage(gap, 0.36, 0.40, 6000.0, PAR).sum()
    exact = 2 * math.pi * (20 * UM) ** 3 * 6000 / (12 * 1.8e-5 * math.log(0.40 / 0.36))
    assert q2 == pytest.approx(exact, rel=1e-4) and q1 == pytest.approx(exact, rel=1e-4)


@pytest.mark.parametrize("alpha_deg", [0.0, 30.0, 60.0])
def test_level1_lines_miss_oblique_channels_that_the_duct_law_catches(alpha_deg):
    th, r, gap = _strip()
    background_q = level1_leakage(gap, 0.36, 0.40, 6000.0, PAR).sum()
    x, y = r[None, :] * np.cos(th[:, None]), r[None, :] * np.sin(th[:, None])
    th0, a, width, g_c = 1.0, math.radians(alpha_deg), 0.006, 0.2e-3
    centre = 0.38 * np.array([math.cos(th0), math.sin(th0)])
    direction = math.cos(a) * np.array([math.cos(th0), math.sin(th0)]) + math.sin(a) * np.array(
        [-math.sin(th0), math.cos(th0)]
    )
    dist = np.abs((x - centre[0]) * -direction[1] + (y - centre[1]) * direction[0])
    one_crossing = np.abs(np.angle(np.exp(1j * (th[:, None] - th0)))) < 0.5
    gap = np.where((dist < width / 2) & one_crossing, g_c, gap)
    level2 = reynolds_leakage(gap, 0.36, 0.40, 6000.0, PAR).sum() - background_q
    level1 = level1_leakage(gap, 0.36, 0.40, 6000.0, PAR).sum() - background_q
    duct = (
        g_c**3 * width * 6000.0 / (12 * 1.8e-5 * 0.04 / math.cos(a))
    )  # laminar duct along its path
    assert duct == pytest.approx(level2, rel=0.15)
    if alpha_deg == 0.0:
        assert level1 > 0.75 * level2  # radial lines see a radial channel
    else:
        assert level1 < 0.02 * level2  # ... but not an oblique one: hence the duct term


def test_level2_inertia_reduces_large_gap_flow():
    _, _, gap = _strip(n_theta=720, n_r=20, background=0.5e-3)
    lam = reynolds_leakage(gap, 0.36, 0.40, 6000.0, PAR).sum()
    inert = reynolds_leakage(gap, 0.36, 0.40, 6000.0, PAR, inertia=True).sum()
    assert inert < 0.8 * lam


# ----------------------------------------------------------------------------- envelope


def test_envelope_bridges_a_groove_to_the_membrane_intrusion():
    res, r_t = 0.0005, 0.015
    h = np.zeros((40, 400))
    width_cells = 21  # 10.5 mm groove (cell centres), 8 mm deep
    h[:, 190 : 190 + width_cells] = -0.008
    env = conformed_envelope(h, res, r_t)
    half = 0.5 * (width_cells + 1) * res  # the tube rests on the last cells of the rim
    assert env[20, 200] == pytest.approx(-(half**2) / (2 * r_t), rel=0.02)  # = -w^2 / (8 r_t)
    assert np.all(env >= h - 1e-15)
    np.testing.assert_allclose(conformed_envelope(env, res, r_t), env, atol=1e-12)  # idempotent
    np.testing.assert_allclose(conformed_envelope(np.zeros((30, 30)), res, r_t), 0.0, atol=1e-15)


# ----------------------------------------------------------------------------- bad input


def test_bad_parameters_name_the_field():
    with pytest.raises(ValueError, match="outer_gap_m must be finite and >= 0"):
        evaluate_uniform_gaps(np.array([[-1e-4] * 6]), GEO, PAR)
    with pytest.raises(ValueError, match="outer_gap_m must have 6 columns"):
        evaluate_uniform_gaps(np.array([[1e-4] * 5]), GEO, PAR)
    with pytest.raises(ValueError, match="inner_seal_radius_m"):
        RobotGeometry(inner_seal_radius_m=0.35)  # chambers that do not fit the seal
    with pytest.raises(ValueError, match="separator_width_m"):
        RobotGeometry(separator_width_m=0.5)
    with pytest.raises(ValueError, match="poses: 1 pose"):
        evaluate(flat_wall(), np.array([[0.6, 0.0, 0.0]]), GEO, PAR)  # the seal leaves the wall
    with pytest.raises(ValueError, match="poses must have shape"):
        evaluate(flat_wall(), np.zeros((2, 2)), GEO, PAR)
    with pytest.raises(ValueError, match="gap_m must be >= 0"):
        duct_flow(-1e-3, 1e-3, 0.04, 100.0, PAR)


def test_prepared_wall_is_reused():
    wall = flat_wall()
    prepared = prepare_wall(wall, PAR)
    a = evaluate(prepared, np.array([[0.0, 0.0, 0.0]]), GEO, PAR)
    b = evaluate(wall, np.array([[0.0, 0.0, 0.0]]), GEO, PAR)
    assert a.s_a[0] == b.s_a[0]
