"""The gtsam smoother: fixes, outliers, slips, inclinometer, ICP factors."""

import math

import numpy as np

from travmap.config import GeoreferenceConfig
from travmap.frames import Georeference
from travmap.mapping.poses import PoseSmoother, SmootherParams, planar_pose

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
