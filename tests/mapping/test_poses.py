"""The gtsam smoother: fixes, outliers, slips, inclinometer, ICP factors."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.config import GeoreferenceConfig
from travmap.frames import Georeference, so3_exp, so3_log, wall_transform
from travmap.mapping.poses import (
    PoseSmoother,
    SmootherParams,
    inclinometer_update,
    planar_pose,
)

GEO = Georeference.from_config(GeoreferenceConfig())
LEVER = np.array([0.0, 0.0, 0.6])


def smoother():
    return PoseSmoother(SmootherParams(), GEO.T_geo_map, GEO.gravity_direction_map)


def fix_of(T):
    return GEO.map_to_global((T[:3, :3] @ LEVER + T[:3, 3])[None, :])[0]


def gravity_body(T):
    return T[:3, :3].T @ GEO.gravity_direction_map


def drive(s, truth, odometry, fixes=None):
    for k, (T_true, T_odo) in enumerate(zip(truth, odometry, strict=True)):
        s.add_keyframe(float(k), T_odo, gravity_body(T_true))
        if fixes is not None and fixes[k] is not None:
            s.add_fix(fixes[k])
        s.update()


def test_exact_measurements_give_the_true_trajectory_and_finite_marginals():
    truth = [planar_pose(0.0, 0.05 * k, math.pi / 2) for k in range(10)]
    s = smoother()
    drive(s, truth, truth, [fix_of(T) for T in truth])
    err = max(np.linalg.norm(s.estimate[k][:3, 3] - truth[k][:3, 3]) for k in range(10))
    assert err < 1e-4
    cov = s.marginal(9)
    assert cov.shape == (6, 6) and np.all(np.isfinite(cov)) and np.all(np.linalg.eigvalsh(cov) > 0)
    # The wall contact bounds roll and pitch; the fixes bound the position to millimetres.
    assert np.sqrt(cov[0, 0]) < math.radians(0.3) and np.sqrt(cov[3, 3]) < 0.005


def test_a_wild_fix_is_rejected_and_does_not_move_the_estimate():
    truth = [planar_pose(0.0, 0.05 * k, math.pi / 2) for k in range(8)]
    fixes = [fix_of(T) for T in truth]
    s = smoother()
    drive(s, truth, truth, fixes)
    before = s.estimate[7].copy()
    s.add_keyframe(
        8.0, planar_pose(0.0, 0.40, math.pi / 2), gravity_body(planar_pose(0.0, 0.4, math.pi / 2))
    )
    assert not s.add_fix(fixes[7] + np.array([1.0, 0.0, 0.0]))  # 1 m off
    s.update()
    assert s.stats.fixes_rejected == 1
    assert np.linalg.norm(s.estimate[7][:3, 3] - before[:3, 3]) < 1e-3
    assert np.linalg.norm(s.estimate[8][:3, 3] - [0.0, 0.4, 0.0]) < 0.005


def test_an_odometry_slip_is_corrected_by_consistent_fixes():
    truth = [planar_pose(0.0, 0.05 * k, math.pi / 2) for k in range(16)]
    odometry = [T.copy() for T in truth]
    for k in range(8, 16):
        odometry[k][0, 3] += 0.10  # a 10 cm slip sideways at keyframe 8
    s = smoother()
    drive(s, truth, odometry, [fix_of(T) for T in truth])
    err = np.linalg.norm(s.estimate[15][:3, 3] - truth[15][:3, 3])
    assert err < 0.005
    assert s.stats.fixes_used >= 15


def test_inclinometer_and_wall_contact_bound_the_tilt():
    truth = [planar_pose(0.0, 0.05 * k, math.pi / 2) for k in range(6)]
    odometry = [T.copy() for T in truth]
    s = smoother()
    drive(s, truth, odometry, [fix_of(T) for T in truth])
    R = s.estimate[5][:3, :3]
    assert math.degrees(math.acos(np.clip(R[2, 2], -1, 1))) < 0.05


def test_low_fitness_registrations_are_rejected():
    s = smoother()
    s.add_keyframe(0.0, planar_pose(0, 0, 0))
    s.add_keyframe(1.0, planar_pose(0.05, 0, 0))
    assert not s.add_registration(0, 1, planar_pose(0.05, 0, 0), np.eye(6) * 1e4, fitness=0.1)
    assert s.add_registration(0, 1, planar_pose(0.05, 0, 0), np.eye(6) * 1e4, fitness=0.9)
    assert s.stats.icp_rejected == 1 and s.stats.icp_used == 1


def test_a_long_drive_keeps_a_bounded_graph_and_the_same_trajectory():
    """Past 2 x window_keyframes the graph is rebuilt on its latest window (marginal prior): the
    estimates stay those of the full graph, and the graph stops growing."""
    truth = [planar_pose(0.002 * k, 0.05 * k, math.pi / 2) for k in range(70)]
    odometry = [T.copy() for T in truth]
    for T in odometry[30:]:
        T[0, 3] += 0.01  # an odometry error the fixes correct
    fixes = [fix_of(T) if k % 3 == 0 else None for k, T in enumerate(truth)]
    full = smoother()
    drive(full, truth, odometry, fixes)
    windowed = PoseSmoother(
        SmootherParams(window_keyframes=10), GEO.T_geo_map, GEO.gravity_direction_map
    )
    drive(windowed, truth, odometry, fixes)
    assert windowed.stats.rebases >= 2
    assert windowed.isam.size() <= 2 * 10 + 1 < full.isam.size()
    for k in (5, 35, 69):
        np.testing.assert_allclose(windowed.estimate[k][:3, 3], full.estimate[k][:3, 3], atol=2e-3)
    assert np.all(np.isfinite(windowed.marginal(windowed._base - 1)))  # frozen when just dropped
    assert windowed.marginal_or_none(5) is None  # long dropped: not kept (bounded memory)
    assert len(windowed._frozen_marginals) <= 10
    err = np.linalg.norm(windowed.estimate[69][:3, 3] - truth[69][:3, 3])
    assert err < 0.005


def _tilted_pose(yaw_rad, tilt_rad):
    T = planar_pose(0.1, 0.4, yaw_rad)
    T_true = T.copy()
    T_true[:3, :3] = T[:3, :3] @ so3_exp(tilt_rad)
    return T, T_true


PRIOR = np.diag([0.5e-3**2] * 3 + [2e-3**2] * 3)
PRIOR[0, 4] = PRIOR[4, 0] = 0.3 * 0.5e-3 * 2e-3  # a rotation-translation cross term


@settings(max_examples=40, deadline=None)
@given(
    yaw=st.floats(-math.pi, math.pi),
    tilt=st.lists(st.floats(-6e-3, 6e-3), min_size=3, max_size=3),
    inclination_deg=st.sampled_from([0.0, 45.0, 90.0, 135.0]),
)
def test_an_exact_reading_takes_out_the_tilt_it_sees_and_nothing_else(yaw, tilt, inclination_deg):
    """The chassis rocked by ``tilt`` since the keyframe: an exact reading with a rocking prior
    that allows it brings the gravity the pose predicts onto the measured one, and leaves the
    translation and its variance where they were (and, on a vertical wall, the roll about
    gravity)."""
    g_map = wall_transform((0.0, 0.0, 0.0), 0.0, math.radians(inclination_deg))[
        :3, :3
    ].T @ np.array([0.0, 0.0, -1.0])
    T, T_true = _tilted_pose(yaw, np.array(tilt))
    measured = T_true[:3, :3].T @ g_map
    T2, cov2 = inclinometer_update(T, PRIOR, measured, g_map, 1e-6, rocking_sigma_rad=0.01)
    # one linearised step: what is left is of second order in the tilt (0.5 |tilt|^2 at most
    # over 20,000 random draws), against the first-order miss before it
    tilt_sq = float(np.dot(tilt, tilt))
    assert np.linalg.norm(T2[:3, :3].T @ g_map - measured) < 0.75 * tilt_sq + 1e-9
    np.testing.assert_array_equal(T2[:3, 3], T[:3, 3])
    np.testing.assert_array_equal(cov2[3:, 3:], PRIOR[3:, 3:])
    if inclination_deg == 90.0:  # gravity in the wall plane: the roll about it is not seen
        u = T[:3, :3].T @ g_map
        correction = so3_log(T[:3, :3].T @ T2[:3, :3])
        assert abs(correction @ u) < 1e-9 + 0.02 * np.linalg.norm(correction)
    np.testing.assert_allclose(cov2, cov2.T, atol=1e-18)
    assert np.all(np.linalg.eigvalsh(cov2) > 0)


def test_the_updated_covariance_describes_the_error_left():
    """Tilts drawn from the prior (keyframe variance plus rocking), readings with their noise: the
    rotation error left after the update has the covariance the update reports (mean squared
    Mahalanobis distance 3 over 3 rotations, within its sampling spread)."""
    rng = np.random.default_rng(4)
    g_map = np.array([0.0, -1.0, 0.0])  # a vertical wall
    sigma, rocking = math.radians(0.05), 4e-3
    distances = []
    for _ in range(1500):
        T = planar_pose(0.0, 0.0, rng.uniform(-math.pi, math.pi))
        u = T[:3, :3].T @ g_map
        in_plane = np.diag([1.0, 1.0, 0.0])
        prior_rot = PRIOR[:3, :3] + rocking**2 * (in_plane - np.outer(in_plane @ u, in_plane @ u))
        tilt = rng.multivariate_normal(np.zeros(3), prior_rot)
        T_true = T.copy()
        T_true[:3, :3] = T[:3, :3] @ so3_exp(tilt)
        noisy = T_true[:3, :3].T @ g_map + rng.normal(0.0, sigma, 3)
        T2, cov2 = inclinometer_update(T, PRIOR, noisy, g_map, sigma, rocking_sigma_rad=rocking)
        error = so3_log(T2[:3, :3].T @ T_true[:3, :3])
        distances.append(error @ np.linalg.solve(cov2[:3, :3], error))
    assert 2.8 < np.mean(distances) < 3.2
