"""The latent filter: Sq_sub recovered from what the seal measures, and the grid filter's algebra."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.adhesion.latent import (
    LatentRoughnessFilter,
    LatentStage,
    MapPhysics,
    NodeReadings,
    SealReading,
    felt_blend,
    max_physics_calls,
    p_dropoff_with_latent,
    predict_with_latent,
)
from travmap.adhesion.physics import evaluate, prepare_wall
from travmap.config import Config
from travmap.sim.sensors import measure_adhesion
from travmap.sim.surfaces import WallSpec, generate_wall

CONFIG = Config()
STEP_M = 0.05


def _drive(family: str, roughness_class: str, seed: int):
    """1 m of driving up a vertical wall without linear defects (the map physics has no ducts):
    the filter fed with noisy readings of the truth through the sim's own sensor model, the
    observation model on the true heights (a perfect map at the wall's resolution)."""
    wall = generate_wall(
        WallSpec(family, roughness_class, seed, (1.0, 2.4), (-0.5, -0.1), 0.001, defect_density=0.0)
    )
    truth = prepare_wall(wall, CONFIG.adhesion)
    ys = np.arange(0.5, 1.5 + 1e-9, STEP_M)
    poses = np.column_stack([np.zeros(len(ys)), ys, np.full(len(ys), math.pi / 2)])
    result = evaluate(truth, poses, CONFIG.robot, CONFIG.adhesion)
    physics = MapPhysics(CONFIG.robot, CONFIG.adhesion, math.pi / 2)
    window, known = physics.window(truth.surface_m, wall.resolution_m, wall.origin_m)
    assert known == 1.0
    latent = LatentRoughnessFilter()
    rng = np.random.default_rng(seed)
    noise = CONFIG.sim.sensors
    for i in range(len(ys)):
        if i:
            latent.drive(STEP_M)
        one = evaluate(truth, poses[i : i + 1], CONFIG.robot, CONFIG.adhesion)
        reading = SealReading.from_measurement(
            measure_adhesion(one, CONFIG.robot, CONFIG.adhesion, noise, rng).as_dict()
        )
        latent.update(reading, physics.readings(window, poses[i], latent.nodes_m))
    return wall, window, physics, latent, poses, result


def _seal_equivalent(physics, window, pose, flow_m3_s: float) -> float:
    """The uniform Sq_sub (m) whose physics leaks the true, noise-free flow at pose."""
    nodes = np.geomspace(1e-5, 3e-3, 41)
    ln_flow = physics.readings(window, pose, nodes).ln_flow
    return float(np.exp(np.interp(math.log(flow_m3_s), ln_flow, np.log(nodes))))


def _ring_values(wall, pose) -> np.ndarray:
    ny, nx = wall.sq_sub_m.shape
    y = wall.origin_m[1] + (np.arange(ny) + 0.5) * wall.resolution_m
    x = wall.origin_m[0] + (np.arange(nx) + 0.5) * wall.resolution_m
    r = np.hypot(x[None, :] - pose[0], y[:, None] - pose[1])
    ring = (r > CONFIG.robot.outer_seal_inner_radius_m) & (
        r < CONFIG.robot.outer_seal_outer_radius_m
    )
    return wall.sq_sub_m[ring].astype(float)


@pytest.mark.parametrize("family", ["normed", "realistic"])
@pytest.mark.parametrize("roughness_class", ["C0", "C1", "C2", "C3"])
def test_the_filter_recovers_the_walls_sq_sub_within_two_sigma_after_a_metre(
    family, roughness_class
):
    wall, window, physics, latent, poses, result = _drive(family, roughness_class, seed=5)
    estimate = latent.estimate()
    assert estimate.driven_m == pytest.approx(1.0)
    assert estimate.updates == len(poses)
    target = _seal_equivalent(physics, window, poses[-1], float(result.total_leak[-1]))
    # The target is the wall's own Sq_sub under the seal: between the ring's geometric mean and
    # its largest value (the leak weighs the widest gaps most, laminar flow ~ g^3).
    ring = _ring_values(wall, poses[-1])
    assert math.exp(np.log(ring).mean()) * 0.8 <= target <= ring.max() * 1.05
    z = (math.log(target) - math.log(estimate.median_m)) / estimate.sigma_ln
    assert abs(z) <= 2.0, (target, estimate)
    assert estimate.lo_m <= target <= estimate.hi_m
    # ... and the band is informative: narrower than a factor 1.5 either side.
    assert estimate.sigma_ln < math.log(1.5) / 2


def test_the_model_based_prediction_ahead_sees_a_drop_off_wall_from_its_latent():
    """On a C3 wall that throws the robot off, the latent learnt over the first metre makes the
    physics on the map ahead predict the drop-off; the prior alone is unsure of it."""
    wall, window, physics, latent, poses, result = _drive("normed", "C3", seed=7)
    ahead = poses[-1:] + np.array([[0.0, 0.3, 0.0]])
    truth = evaluate(prepare_wall(wall, CONFIG.adhesion), ahead, CONFIG.robot, CONFIG.adhesion)
    predicted = predict_with_latent(physics, window, ahead, latent)
    prior = predict_with_latent(physics, window, ahead, LatentRoughnessFilter())
    if truth.drop_off[0]:
        assert predicted.p_dropoff[0] >= 0.8 > prior.p_dropoff[0]
    else:
        assert predicted.p_dropoff[0] <= 0.2
        assert predicted.s_a_no_drop[0] == pytest.approx(truth.s_a[0], abs=0.1)
    assert predicted.s_a_sd[0] < prior.s_a_sd[0]


def test_a_pose_whose_seal_leaves_the_window_is_not_predicted():
    physics = MapPhysics(CONFIG.robot, CONFIG.adhesion, math.pi / 2)
    window, known = physics.window(np.zeros((200, 200)), 0.005, (0.0, 0.0))
    assert known == 1.0
    predicted = predict_with_latent(
        physics, window, np.array([[0.5, 0.5, 0.0], [0.05, 0.5, 0.0]]), LatentRoughnessFilter()
    )
    assert np.isfinite(predicted.s_a[0]) and np.isnan(predicted.s_a[1])
    assert np.isnan(predicted.p_dropoff[1])


@pytest.mark.parametrize(("inclination_deg", "advice_p"), [(0.0, 0.0), (40.0, 1.0), (90.0, 1.0)])
def test_a_saturated_downforce_is_the_labels_drop_off_and_the_advices_where_gravity_fails(
    inclination_deg, advice_p
):
    """A belief of Sq_sub 2.5 mm saturates eq. 1 (S_A 1) at every inclination: the label's
    drop-off everywhere (the datasets' physics); the alarm checks' physics of a session judges
    what the advice avoids, and on a floor, where gravity alone holds the robot, that is the
    physics' drop-off alone (none here); at 40 and 90 deg the score counts, by both searches."""
    config = Config(georeference={"wall_inclination_deg": inclination_deg})
    stage = LatentStage(config)
    rough = LatentRoughnessFilter(prior_median_m=2.5e-3, prior_sigma_ln=0.1)
    pose = np.array([[0.5, 0.5, math.pi / 2]])
    for physics, expected in ((stage.physics, 1.0), (stage.check_physics, advice_p)):
        window, _ = physics.window(np.zeros((200, 200)), 0.005, (0.0, 0.0))
        predicted = predict_with_latent(physics, window, pose, rough)
        assert predicted.s_a[0] == pytest.approx(1.0)
        assert predicted.p_dropoff[0] == expected
        assert p_dropoff_with_latent(physics, window, pose, rough)[0] == expected


def test_an_unknown_window_is_refused_by_name():
    physics = MapPhysics(CONFIG.robot, CONFIG.adhesion, math.pi / 2)
    with pytest.raises(ValueError, match="heights_m"):
        physics.window(np.full((10, 10), np.nan), 0.005, (0.0, 0.0))


def _entropy(p: np.ndarray) -> float:
    p = p[p > 0]
    return float(-(p * np.log(p)).sum())


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 5.0), st.floats(1e-5, 3e-3), st.sampled_from([0.05, 0.3, 1.5]))
def test_driving_keeps_the_belief_a_distribution_and_only_widens_it(distance_m, median_m, sigma):
    # up to the grid's ends (1e-5 .. 3e-3 m), where a zero-padded diffusion lost mass and
    # narrowed the belief (sigma 0.26128 -> 0.26118 at a median of 1.9 mm)
    latent = LatentRoughnessFilter(prior_median_m=median_m, prior_sigma_ln=sigma)
    before, entropy = latent.estimate(), _entropy(latent.belief)
    latent.drive(distance_m)
    after = latent.estimate()
    assert latent.belief.sum() == pytest.approx(1.0)
    assert np.all(latent.belief >= 0)
    assert after.sigma_ln >= before.sigma_ln - 1e-9
    assert _entropy(latent.belief) >= entropy - 1e-12
    assert after.driven_m == pytest.approx(distance_m)


def test_a_uniform_belief_stays_uniform_as_the_robot_drives():
    # reflected at the grid's ends, the drift moves as much belief in as out at every node; the
    # zero-padded one drained the ends (the end nodes fell to 0.52 of the middle's)
    latent = LatentRoughnessFilter()
    latent.belief = np.full(len(latent.ln_grid), 1.0 / len(latent.ln_grid))
    latent.drive(1.0)
    np.testing.assert_allclose(latent.belief, 1.0 / len(latent.ln_grid), rtol=1e-12)


def test_a_reading_that_every_hypothesis_explains_alike_changes_nothing():
    latent = LatentRoughnessFilter()
    before = latent.belief.copy()
    k = len(latent.nodes_m)
    flat = NodeReadings(np.full(k, math.log(1e-3)), np.full(k, 6000.0), np.full(k, 0.3))
    latent.update(SealReading(1e-3, 6000.0), flat)
    np.testing.assert_allclose(latent.belief, before, rtol=1e-12)


def test_readings_at_one_node_pull_the_posterior_onto_it():
    latent = LatentRoughnessFilter()
    nodes = latent.nodes_m
    ln_flow = 3.0 * np.log(nodes / nodes[0]) - 9.0  # leak ~ gap^3
    readings = NodeReadings(ln_flow, np.full(len(nodes), 6000.0), np.linspace(0.3, 1.0, len(nodes)))
    for _ in range(5):
        latent.update(SealReading(math.exp(ln_flow[4]), 6000.0), readings)
    assert latent.estimate().median_m == pytest.approx(nodes[4], rel=0.05)
    assert latent.expected(readings.s_a) == pytest.approx(readings.s_a[4], abs=0.03)


def test_a_measurement_without_a_pump_flow_is_no_reading():
    assert SealReading.from_measurement({"u_chamber_pa": [1.0] * 7, "s_a": 0.3}) is None
    assert SealReading.from_measurement({"u_chamber_pa": [1.0] * 7, "pump_flow_m3_s": None}) is None
    assert SealReading.from_measurement({"u_chamber_pa": "x", "pump_flow_m3_s": 0.01}) is None
    assert SealReading.from_measurement({"u_chamber_pa": [1.0] * 7, "pump_flow_m3_s": "a"}) is None
    assert (
        SealReading.from_measurement({"u_chamber_pa": [math.nan] * 7, "pump_flow_m3_s": 1.0})
        is None
    )
    reading = SealReading.from_measurement(
        {"u_chamber_pa": [2.0] * 6 + [9.0], "pump_flow_m3_s": 0.01}
    )
    assert reading == SealReading(0.01, 2.0)


class _MapWindow:
    """A stand-in for the session's map: one height layer [row, col], NaN outside."""

    def __init__(self, heights_m: np.ndarray, resolution_m: float, origin_m):
        self.heights_m, self.resolution_m, self.origin_m = heights_m, resolution_m, origin_m

    def read(self, layer, r0, r1, c0, c1):
        out = np.full((r1 - r0, c1 - c0), np.nan, dtype=np.float32)
        rr = slice(max(r0, 0), min(r1, self.heights_m.shape[0]))
        cc = slice(max(c0, 0), min(c1, self.heights_m.shape[1]))
        out[rr.start - r0 : rr.stop - r0, cc.start - c0 : cc.stop - c0] = self.heights_m[rr, cc]
        return out


def test_the_check_clears_a_flat_map_confirms_a_groove_and_refuses_an_unmapped_seal():
    """The physics' second opinion (prior latent): a flat wall holds, a 30 mm deep, 0.1 m wide
    groove under the seal leaks it off; a seal over unmapped wall gets no opinion."""
    stage = LatentStage(CONFIG)
    flat = np.zeros((400, 300))
    poses = np.array([[0.0, -0.5, math.pi / 2], [0.0, 0.0, math.pi / 2]])
    np.testing.assert_array_equal(stage.check(_MapWindow(flat, 0.005, (-0.75, -1.0)), poses), 0.0)
    groove = flat.copy()
    groove[:, 140:160] = -0.03
    np.testing.assert_array_equal(stage.check(_MapWindow(groove, 0.005, (-0.75, -1.0)), poses), 1.0)
    half = flat.copy()
    half[200:, :] = np.nan  # y >= 0 unmapped: the second seal is half over it
    partly = stage.check(_MapWindow(half, 0.005, (-0.75, -1.0)), poses)
    assert partly[0] == 0.0 and np.isnan(partly[1])


def test_a_bounded_check_takes_whole_groups_while_their_worst_case_fits_and_always_the_first():
    """LatentStage.check with max_poses: groups of poses (a cell's headings) in order, the next
    taken only while the physics poses of the call stay within max_poses even if each of its
    poses needed every search step; the first group always. The groups taken get the answers of
    the unbounded check; the window it prepared is counted once per call."""
    stage = LatentStage(CONFIG)
    groove = np.zeros((400, 300))
    groove[:, 140:160] = -0.03  # x in [-0.05, 0.05): drops off at every node
    wall = _MapWindow(groove, 0.005, (-0.75, -1.0))
    xy = np.array([[-0.4, -0.5], [0.0, -0.5], [0.4, -0.5], [0.0, 0.0], [-0.4, 0.0]])
    poses = np.column_stack([np.repeat(xy, 2, axis=0), np.tile([0.0, math.pi / 2], 5)])
    full = stage.check(wall, poses)
    worst = 2 * max_physics_calls(5)  # a group of two poses, at most 4 calls each
    taken = {}
    for max_poses in (0, worst - 1, worst, 2 * worst, 3 * worst, 1e9):
        before, cells = stage.check_physics.poses_evaluated, stage.check_window_cells
        p = stage.check(wall, poses, group=2, max_poses=max_poses)
        np.testing.assert_array_equal(p, full[: len(p)])
        spent = stage.check_physics.poses_evaluated - before
        taken[max_poses] = len(p) // 2
        assert len(p) % 2 == 0 and len(p) >= 2
        assert len(p) == 2 or spent <= max_poses, (max_poses, spent)
        if len(p) < len(poses):  # the next group might have needed more than was left
            assert spent + worst > max_poses, (max_poses, spent)
        assert stage.check_window_cells - cells == stage.check_window_size(wall, poses) > 0
    # the holding seals cost one call a pose, the groove's two: more than the worst case says
    assert taken == {0: 1, worst - 1: 1, worst: 1, 2 * worst: 4, 3 * worst: 5, 1e9: 5}, taken
    with pytest.raises(ValueError, match="groups of 4"):
        stage.check(wall, poses, group=4)


@pytest.mark.parametrize("n_nodes, calls", [(1, 1), (2, 2), (3, 3), (5, 4), (9, 5), (17, 6)])
def test_the_search_needs_at_most_the_largest_node_the_smallest_and_a_bisection(n_nodes, calls):
    assert max_physics_calls(n_nodes) == calls


def _windows_and_poses(seed: int):
    """Perceived-like windows (noise of 0.3-3 mm, some with a groove or a lump) on walls of every
    inclination, and poses in them, for the physics' properties."""
    rng = np.random.default_rng(seed)
    for inclination in (0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4):
        physics = MapPhysics(CONFIG.robot, CONFIG.adhesion, inclination)
        for trial in range(3):
            heights = rng.normal(0.0, rng.choice([0.3e-3, 1e-3, 3e-3]), (240, 240))
            if trial == 1:
                heights[:, 100 : 100 + rng.integers(2, 20)] -= rng.uniform(0.005, 0.04)
            if trial == 2:
                heights[60:120, 60:120] += rng.uniform(0.01, 0.04)
            window, _ = physics.window(heights, 0.005, (-0.6, -0.6))
            poses = np.column_stack(
                [rng.uniform(-0.1, 0.1, 4), rng.uniform(-0.1, 0.1, 4), rng.uniform(0, 6.28, 4)]
            )
            yield physics, window, poses


def test_the_drop_off_is_monotone_in_sq_sub_and_the_short_cut_p_matches_the_full_one():
    """What p_dropoff_with_latent's early exit rests on: along 12 Sq_sub nodes a pose never holds
    again once it dropped at a smaller node; and its P equals predict_with_latent's."""
    nodes = np.geomspace(1e-5, 3e-3, 12)
    wide = LatentRoughnessFilter(prior_sigma_ln=2.0)  # nodes from nothing to a C3 wall's
    for physics, window, poses in _windows_and_poses(seed=1):
        drops = np.array(
            [
                (lambda r: r.drop_off | (r.s_a > CONFIG.adhesion.score_dropoff_above))(
                    physics.at(window, poses, float(s))
                )
                for s in nodes
            ]
        )
        assert np.all(np.diff(drops.astype(int), axis=0) >= 0), drops.astype(int)
        full = predict_with_latent(physics, window, poses, wide).p_dropoff
        before = physics.poses_evaluated
        np.testing.assert_array_equal(p_dropoff_with_latent(physics, window, poses, wide), full)
        # the search: 1 physics call for a pose that holds at the largest node, 2 for one that
        # drops at the smallest, at most max_physics_calls(5) = 2 + ceil(log2(5 - 1)) = 4 for
        # the others
        calls = physics.poses_evaluated - before
        holds, drops_all = np.sum(full == 0.0), np.sum(full == 1.0)
        others = len(poses) - holds - drops_all
        assert max_physics_calls(5) == 4
        assert calls <= holds + 2 * drops_all + 4 * others, (calls, full)
        assert calls >= holds + 2 * drops_all + 3 * others


def test_threads_split_the_poses_without_changing_the_prediction():
    physics = MapPhysics(CONFIG.robot, CONFIG.adhesion, math.pi / 2)
    heights = np.random.default_rng(3).normal(0.0, 1.5e-3, (260, 260))
    window, _ = physics.window(heights, 0.005, (-0.65, -0.65))
    poses = np.column_stack(
        [np.linspace(-0.15, 0.15, 5), np.linspace(0.1, -0.1, 5), np.full(5, math.pi / 2)]
    )
    one = predict_with_latent(physics, window, poses, LatentRoughnessFilter(), threads=1)
    three = predict_with_latent(physics, window, poses, LatentRoughnessFilter(), threads=3)
    np.testing.assert_array_equal(one.p_dropoff, three.p_dropoff)
    for a, b in zip(dataclasses.astuple(one), dataclasses.astuple(three), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0)  # the reductions' last bits


def test_the_physics_counts_every_pose_it_evaluates_whatever_the_threads():
    """The frame's work budget charges the seal physics per pose evaluated (latent updates and
    alarm checks alike): readings at K nodes are K poses, a prediction N poses per node."""
    physics = MapPhysics(CONFIG.robot, CONFIG.adhesion, math.pi / 2)
    window, _ = physics.window(np.zeros((200, 200)), 0.005, (-0.5, -0.5))
    pose = np.array([0.0, 0.0, math.pi / 2])
    physics.readings(window, pose, np.geomspace(1e-5, 1e-3, 4))
    assert physics.poses_evaluated == 4
    poses = np.tile(pose, (3, 1))
    predict_with_latent(physics, window, poses, LatentRoughnessFilter(), n_nodes=5, threads=2)
    assert physics.poses_evaluated == 4 + 5 * 3
    p = p_dropoff_with_latent(physics, window, poses, LatentRoughnessFilter(), n_nodes=5)
    assert np.all(p == 0.0) and physics.poses_evaluated == 4 + 15 + 3  # one node: all held


def test_readings_split_over_threads_are_the_readings_of_one_thread():
    """Each thread writes its hypothesis into its own copy of the window's fields: no thread
    reads another's Sq_sub."""
    physics = MapPhysics(CONFIG.robot, CONFIG.adhesion, math.pi / 2)
    heights = np.random.default_rng(4).normal(0.0, 1.0e-3, (220, 220))
    window, _ = physics.window(heights, 0.005, (-0.55, -0.55))
    pose, nodes = np.array([0.0, 0.0, math.pi / 2]), np.geomspace(1e-5, 3e-3, 7)
    one = physics.readings(window, pose, nodes, threads=1)
    three = physics.readings(window, pose, nodes, threads=3)
    for a, b in zip(dataclasses.astuple(one), dataclasses.astuple(three), strict=True):
        np.testing.assert_array_equal(a, b)
    assert len(set(np.round(one.ln_flow, 6))) > 1  # the nodes differ, so a mix-up would show


def test_a_deferred_update_waits_for_the_next_measurement_and_the_filter_still_drives():
    """While deferred (the session's next frame brings a keyframe's ICP) a due update does not
    run, the filter only diffuses with the distance driven; the next measurement not deferred
    updates it."""
    flat = _MapWindow(np.zeros((400, 300)), 0.005, (-0.75, -1.0))
    route = np.array([[0.0, -0.6], [0.0, 0.4]])
    data = {"u_chamber_pa": [9000.0] * 6 + [8000.0], "pump_flow_m3_s": 0.001, "s_a": 0.3}
    stage, driven_only = LatentStage(CONFIG), LatentStage(CONFIG).filter
    for i, defer in enumerate((True, True, False)):
        pose = np.array([0.0, -0.5 + 0.06 * i, math.pi / 2])
        assert stage.on_measurement(data, pose, flat, route, defer=defer) is (not defer)
        if defer:
            if i:
                driven_only.drive(0.06)
            np.testing.assert_array_equal(stage.filter.belief, driven_only.belief)
    assert stage.filter.updates == 1 and stage.ahead is not None


def _ln_moments(latent: LatentRoughnessFilter, belief: np.ndarray) -> tuple[float, float]:
    mean = float(belief @ latent.ln_grid)
    return mean, float(math.sqrt(belief @ (latent.ln_grid - mean) ** 2))


@settings(max_examples=30, deadline=None)
@given(st.floats(0.05, 1.0), st.floats(1.2e-4, 2.5e-4), st.floats(0.1, 0.3))
def test_the_belief_ahead_adds_the_drift_over_the_distance_in_closed_form(
    distance_m, median_m, sigma_ln
):
    """A Gaussian belief in ln Sq_sub carried distance_m ahead: the same mean, variance
    sigma^2 + drift^2 distance (the random walk the filter drives with), the belief here kept.
    (Beliefs whose tails stay on the grid: the grid's ends truncate a wider one.)"""
    latent = LatentRoughnessFilter(prior_median_m=median_m, prior_sigma_ln=sigma_ln)
    here = latent.belief.copy()
    ahead = latent.belief_at(distance_m)
    np.testing.assert_array_equal(latent.belief, here)
    mean0, sd0 = _ln_moments(latent, here)
    mean1, sd1 = _ln_moments(latent, ahead)
    expected = math.sqrt(sd0**2 + latent.drift_sigma_ln_per_sqrt_m**2 * distance_m)
    assert ahead.sum() == pytest.approx(1.0)
    assert mean1 == pytest.approx(mean0, abs=0.01)
    assert sd1 == pytest.approx(expected, rel=0.03)
    np.testing.assert_array_equal(latent.belief_at(0.0), here)


def test_driving_there_and_looking_there_agree():
    """The belief 0.8 m ahead is the belief after driving 0.8 m (without a reading between)."""
    latent = LatentRoughnessFilter(prior_median_m=5e-4, prior_sigma_ln=0.2)
    ahead = latent.belief_at(0.8)
    latent.drive(0.8)
    np.testing.assert_allclose(ahead, latent.belief, atol=1e-12)


def test_a_pose_farther_ahead_is_less_certain_and_none_means_here():
    """A latent felt just below the drop-off makes the physics hold here; 1 m on, the drift
    makes a drop-off possible (P grows with the distance), and the S_A spread over the posterior
    grows with it. No distance is the robot's own place."""
    physics = MapPhysics(CONFIG.robot, CONFIG.adhesion, math.pi / 2)
    heights = np.random.default_rng(5).normal(0.0, 1e-3, (240, 240))
    window, _ = physics.window(heights, 0.005, (-0.6, -0.6))
    pose = np.array([[0.0, 0.0, math.pi / 2]])
    nodes = np.geomspace(1e-5, 3e-3, 40)
    drops = [bool(physics.at(window, pose, float(s)).drop_off[0]) or
             float(physics.at(window, pose, float(s)).s_a[0]) > CONFIG.adhesion.score_dropoff_above
             for s in nodes]  # fmt: skip
    assert any(drops) and not drops[0]
    threshold = float(nodes[int(np.argmax(drops))])
    latent = LatentRoughnessFilter(prior_median_m=threshold / 1.35, prior_sigma_ln=0.05)
    poses = np.repeat(pose, 3, axis=0)
    predicted = predict_with_latent(physics, window, poses, latent, ahead_m=[0.0, 0.3, 1.0])
    assert predicted.p_dropoff[0] == 0.0
    assert 0.0 < predicted.p_dropoff[1] <= predicted.p_dropoff[2] < 1.0
    assert predicted.s_a_sd[0] < predicted.s_a_sd[2]
    here = predict_with_latent(physics, window, pose, latent)
    assert here.s_a[0] == predicted.s_a[0] and here.p_dropoff[0] == predicted.p_dropoff[0]
    short_cut = p_dropoff_with_latent(physics, window, poses, latent, ahead_m=[0.0, 0.3, 1.0])
    np.testing.assert_array_equal(short_cut, predicted.p_dropoff)


def test_the_stage_measures_distances_from_where_it_last_felt_the_wall():
    stage = LatentStage(CONFIG)
    np.testing.assert_array_equal(stage.distance_from_robot(np.array([[1.0, 2.0]])), [0.0])
    stage.on_measurement({"s_a": 0.3}, np.array([0.0, 1.0, 0.0]), None, np.array([[0, 0], [0, 3]]))
    np.testing.assert_allclose(
        stage.distance_from_robot(np.array([[0.0, 1.0], [0.3, 1.4]])), [0.0, 0.5]
    )


def _drive_straight(stage, flat, to_y_m: float, s_a_measured: float, from_y_m: float = -0.7):
    """Measurements every 1 cm up the route from from_y_m to to_y_m on the map ``flat``."""
    route = np.array([[0.0, -0.7], [0.0, 1.5]])
    data = {"u_chamber_pa": [9000.0] * 6 + [8000.0], "pump_flow_m3_s": 0.001, "s_a": s_a_measured}
    for y in np.arange(from_y_m, to_y_m + 1e-9, 0.01):
        stage.on_measurement(data, np.array([0.0, y, math.pi / 2]), flat, route)


def test_the_prediction_ahead_is_paired_with_what_the_seal_measures_when_it_gets_there():
    """Each update's farthest prediction (0.6 m on) waits for the seal; arriving there, the
    measured S_A makes a pair of the physics' own calibration. Before its warm-up there is no
    interval; a prior from other walls gives one at once, scaled by the physics' own spread."""
    flat = _MapWindow(np.zeros((600, 300)), 0.005, (-0.75, -1.0))
    stage = LatentStage(CONFIG)
    _drive_straight(stage, flat, 0.7, 0.42)
    # updates every 5 cm from -0.7 m; those up to 0.1 m predicted places the seal reached by 0.7
    assert stage.calibration.pairs == pytest.approx(17, abs=1)
    assert stage.ahead["physics_s_a_lo"] == [None] * 3  # 17 pairs < calibration.warmup_pairs

    rng = np.random.default_rng(0)
    predicted = rng.uniform(0.2, 0.5, 200)
    prior = {"scale_floor": 0.06, "predicted": predicted, "scale": np.full(200, 0.06),
             "measured": predicted + 0.06 * rng.normal(size=200)}  # fmt: skip
    warm = LatentStage(CONFIG, physics_prior=prior)
    _drive_straight(warm, flat, -0.5, 0.42)
    ahead = warm.ahead
    half = (np.array(ahead["physics_s_a_hi"]) - np.array(ahead["physics_s_a_lo"])) / 2
    np.testing.assert_allclose(half, 1.645 * 0.06, rtol=0.2)  # a flat wall: every node agrees
    assert all(lo <= s <= hi for lo, s, hi in zip(ahead["physics_s_a_lo"], ahead["physics_s_a"],
                                                 ahead["physics_s_a_hi"], strict=True))  # fmt: skip


def test_the_felt_s_a_forgets_over_the_bias_memory_and_takes_its_share_of_the_s_a_ahead():
    """The wall's felt S_A is the measured S_A averaged with forgetting exp(-spacing / memory)
    per update (closed form: a geometric series); ``latent.felt_weight`` of it replaces as
    much of the physics' S_A ahead, and P(drop-off) stays the physics'."""
    flat = _MapWindow(np.zeros((600, 300)), 0.005, (-0.75, -1.0))
    stage, blended = (
        LatentStage(CONFIG.model_copy(update={"latent": CONFIG.latent.model_copy(
            update={"felt_weight": w})}))
        for w in (0.0, 0.25)
    )  # fmt: skip
    assert math.isnan(stage.felt_s_a)  # nothing felt yet
    for each in (stage, blended):
        _drive_straight(each, flat, -0.2, 0.42)
    assert stage.felt_s_a == pytest.approx(0.42, abs=1e-12)
    first = stage.filter.updates
    for each in (stage, blended):
        _drive_straight(each, flat, 0.5, 0.8, from_y_m=-0.19)
    k = stage.filter.updates - first
    keep = math.exp(-CONFIG.latent.update_spacing_m / CONFIG.latent.bias_memory_m)
    old = sum(keep ** (k + i) for i in range(first))  # the weight left of the 0.42 readings
    new = sum(keep**i for i in range(k))
    assert k >= 10
    assert stage.felt_s_a == pytest.approx((0.42 * old + 0.8 * new) / (old + new), rel=1e-9)
    assert blended.felt_s_a == stage.felt_s_a  # the weight changes no estimate
    physics = np.array(stage.ahead["physics_s_a"])
    np.testing.assert_allclose(
        blended.ahead["physics_s_a"], 0.75 * physics + 0.25 * blended.felt_s_a, rtol=1e-12
    )
    assert blended.ahead["physics_p_dropoff"] == stage.ahead["physics_p_dropoff"]
    np.testing.assert_array_equal(felt_blend(physics, math.nan, 0.25), physics)


def test_a_prior_too_small_for_the_level_is_left_out_with_a_warning():
    # 12 pairs, of which 7 are unusable (no prediction, or no scale): 5 left
    prior = {"scale_floor": 0.06, "predicted": [0.3] * 5 + [None] * 4 + [0.3] * 3,
             "measured": [0.3] * 12, "scale": [0.06] * 9 + [0.0] * 3}  # fmt: skip
    prior["predicted"] = [math.nan if v is None else v for v in prior["predicted"]]
    with pytest.warns(UserWarning, match="5 usable pairs, too few for a 90% interval"):
        stage = LatentStage(CONFIG, physics_prior=prior)
    assert stage.calibration.interval(np.array([0.3])) is None  # warms up on this wall


def test_the_physics_shift_alarm_rises_where_the_seal_measures_far_from_the_physics_ahead():
    """A prior from walls where the physics ahead was right to about +-0.06 (its scale); on this
    wall the seal measures 0.6 where the physics (a flat map) predicts about 0.35: the pairs
    miss the prior's interval far more often than the prior did, and RiskMonitoring raises
    the alarm. Measuring what the physics predicts (residuals smaller than the prior's) raises
    none: the alarm is one-sided."""
    flat = _MapWindow(np.zeros((600, 300)), 0.005, (-0.75, -1.0))
    rng = np.random.default_rng(1)
    predicted = rng.uniform(0.2, 0.5, 200)
    prior = {"scale_floor": 0.06, "predicted": predicted, "scale": np.full(200, 0.06),
             "measured": predicted + 0.06 * rng.normal(size=200)}  # fmt: skip
    agrees, departs = (LatentStage(CONFIG, physics_prior=prior) for _ in range(2))
    _drive_straight(agrees, flat, 0.7, 0.35)
    _drive_straight(departs, flat, 0.7, 0.6)
    assert agrees.calibration.pairs == departs.calibration.pairs >= 15
    assert agrees.ahead["physics_s_a"][0] == pytest.approx(0.35, abs=0.03)
    assert not agrees.shift_alarm() and agrees.ahead["physics_shift_alarm"] is False
    assert departs.shift_alarm() and departs.ahead["physics_shift_alarm"] is True
    state = departs.calibration.state()
    assert state.miss_rate_lower_bound > state.miss_rate_threshold > 0.1


@pytest.mark.parametrize("ledge_m, pose_y_m", [(0.013, 0.60), (0.013, 0.62), (0.015, 0.62)])
def test_a_check_that_counts_stalls_refuses_a_ledge_the_label_lets_through(ledge_m, pose_y_m):
    """A 13-15 mm ledge across a flat vertical window at y 0.65 m, the robot (driving up the wall)
    just short of it: a wheel meets an edge it cannot climb (drive margin < 0) but the seal holds.
    The label's physics gives P(drop-off) 0; with ``stall_unsafe`` (``latent.check_stall``) 1."""
    res = 0.002
    heights = np.zeros((600, 500))  # x -0.5..0.5, y 0..1.2
    y = (np.arange(600) + 0.5) * res
    heights[y >= 0.65, :] = ledge_m
    pose = np.array([[0.0, pose_y_m, math.pi / 2]])
    for stall_unsafe, expected in ((False, 0.0), (True, 1.0)):
        physics = MapPhysics(CONFIG.robot, CONFIG.adhesion, math.pi / 2, stall_unsafe=stall_unsafe)
        window, _ = physics.window(heights, res, (-0.5, 0.0))
        result = physics.at(window, pose, 1e-4)
        assert result.flags["stalled"][0] and result.margins["drive"][0] < -50.0
        assert not result.drop_off[0] and result.s_a[0] < 0.5
        p = predict_with_latent(physics, window, pose, LatentRoughnessFilter()).p_dropoff[0]
        assert p == expected
        # the search's answer agrees, and a caller may leave the stall out whatever the physics
        # says (a turn on the spot: :meth:`travmap.session.pipeline.Session.turn_p_dropoff`)
        latent = LatentRoughnessFilter()
        assert p_dropoff_with_latent(physics, window, pose, latent)[0] == expected
        assert p_dropoff_with_latent(physics, window, pose, latent, stall_unsafe=False)[0] == 0


def test_a_stall_where_gravity_holds_the_robot_is_no_drop_off_for_the_alarm_checks():
    """A 40 mm ledge across a floor, the robot just short of it: a wheel cannot climb it (drive
    margin < 0) and the seal holds. With ``latent.check_stall`` a session's alarm checks count a
    stall (the test above), but not on a floor, where gravity alone holds the robot: stalled
    there, it stands (P 0); a physics asked to count it there does (P 1)."""
    res = 0.002
    heights = np.zeros((600, 500))
    heights[(np.arange(600) + 0.5) * res >= 0.65, :] = 0.040
    pose = np.array([[0.0, 0.60, math.pi / 2]])
    floor = LatentStage(Config(georeference={"wall_inclination_deg": 0.0}))
    assert floor.settings.check_stall and not floor.check_physics.stall_unsafe
    assert LatentStage(Config()).check_physics.stall_unsafe  # a vertical wall
    asked_floor = Config(
        georeference={"wall_inclination_deg": 0.0},
        adhesion={"score_dropoff_where_gravity_holds": True},
    )
    assert LatentStage(asked_floor).check_physics.stall_unsafe  # the config asks for it
    asked = MapPhysics(CONFIG.robot, CONFIG.adhesion, 0.0, stall_unsafe=True)
    for physics, expected in ((floor.check_physics, 0.0), (asked, 1.0)):
        window, _ = physics.window(heights, res, (-0.5, 0.0))
        result = physics.at(window, pose, 1e-4)
        assert result.flags["stalled"][0] and result.margins["drive"][0] < -10.0
        assert not result.drop_off[0] and result.s_a[0] < 0.9
        latent = LatentRoughnessFilter()
        assert predict_with_latent(physics, window, pose, latent).p_dropoff[0] == expected
        assert p_dropoff_with_latent(physics, window, pose, latent)[0] == expected
