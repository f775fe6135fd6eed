"""ElevationMap: the fusion and gating math against hand-computed values, layers, files."""

import math

import numpy as np
import pytest
import rasterio

from travmap.config import config_from_dict
from travmap.errors import TravmapError
from travmap.mapping.elevation import ElevationMap, FrameView, MapParams
from travmap.mapping.fusion import pose_height_variances

I4 = np.eye(4)


def small_map(**params):
    return ElevationMap(0.01, (3, 5), (0.0, 0.0), MapParams(**params))  # 3 rows (y) x 5 cols (x)


def pts(*xyz):
    return np.array(xyz, dtype=float)


def test_row_col_convention_on_an_asymmetric_map():
    m = small_map(interpolation_max_gap_m=0.0)
    m.fuse_points(
        pts([0.035, 0.015, 0.002]), np.array([1e-6]), I4, None, 0.0
    )  # x -> col 3, y -> row 1
    assert m.known.sum() == 1 and m.elevation[1, 3] == pytest.approx(0.002)
    np.testing.assert_allclose(m.cell_centers(np.array([[1, 3]])), [[0.035, 0.015]])
    np.testing.assert_array_equal(m.cells_of(np.array([[0.035, 0.015]])), [[1, 3]])


def test_inverse_variance_combination_within_a_frame():
    m = small_map()
    m.fuse_points(
        pts([0.005, 0.005, 1.0], [0.006, 0.004, 2.0]), np.array([1e-6, 4e-6]), I4, None, 0.0
    )
    w1, w2 = 1e6, 0.25e6
    assert m.elevation[0, 0] == pytest.approx((1.0 * w1 + 2.0 * w2) / (w1 + w2))  # 1.2
    assert m.variance[0, 0] == pytest.approx(1 / (w1 + w2))  # 8e-7, not 1e-6 / 2 or 1e-6
    assert m.count[0, 0] == 1 and m.last_update[0, 0] == 0.0


@pytest.mark.parametrize(("correlated", "expected"), [(1.0, 2.5e-7), (2.0, 5e-7), (25.0, 1e-6)])
def test_points_that_share_one_error_count_as_fewer_measurements_of_a_cell(correlated, expected):
    # four points of 1e-6 m^2 in one cell, one in the next; n points sharing errors in groups of
    # `correlated` are max(n / correlated, 1) measurements
    m = small_map()
    four = pts(*[[0.002 + 0.002 * i, 0.005, 1.0] for i in range(4)], [0.015, 0.005, 1.0])
    m.fuse_points(four, np.full(5, 1e-6), I4, None, 0.0,
                  view=FrameView(correlated_points=correlated))  # fmt: skip
    assert m.variance[0, 0] == pytest.approx(expected)
    assert m.variance[0, 1] == pytest.approx(1e-6)  # one point is one measurement
    assert m.elevation[0, 0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="correlated_points must be >= 1"):
        FrameView(correlated_points=0.5)


def test_kalman_update_across_frames():
    m = small_map()
    m.fuse_points(pts([0.005, 0.005, 0.010]), np.array([4e-6]), I4, None, 0.0)
    m.fuse_points(pts([0.005, 0.005, 0.012]), np.array([1e-6]), I4, None, 1.0)
    # h = (s_f^2 h + s^2 h_f) / (s^2 + s_f^2) = (1e-6 * 0.010 + 4e-6 * 0.012) / 5e-6
    assert m.elevation[0, 0] == pytest.approx(0.0116)
    assert m.variance[0, 0] == pytest.approx(4e-6 * 1e-6 / 5e-6)
    assert m.count[0, 0] == 2 and m.last_update[0, 0] == 1.0


def test_gate_uses_both_variances_inflates_then_resets():
    m = small_map(gate_sigma=3.0, gate_reset_frames=3, gate_inflation=0.1)
    m.fuse_points(pts([0.005, 0.005, 0.0]), np.array([1e-6]), I4, None, 0.0)
    # d = 0.004 / sqrt(1e-6 + 1e-6) = 2.83 <= 3: accepted (the map's variance alone would reject it)
    m.fuse_points(pts([0.005, 0.005, 0.004]), np.array([1e-6]), I4, None, 1.0)
    assert m.elevation[0, 0] == pytest.approx(0.002)
    h, s2 = m.elevation[0, 0], m.variance[0, 0]  # 0.002, 5e-7
    # A jump of 10 mm: d = 0.008 / sqrt(1.5e-6) = 6.5 > 3: kept, variance += 0.1 * 0.008^2
    stats = m.fuse_points(pts([0.005, 0.005, 0.010]), np.array([1e-6]), I4, None, 2.0)
    assert stats.cells_gated == 1 and m.elevation[0, 0] == h
    assert m.variance[0, 0] == pytest.approx(s2 + 0.1 * 0.008**2)
    # Persistent evidence wins: with the inflated variance the next frame passes the gate,
    # d = 0.008 / sqrt(6.9e-6 + 1e-6) = 2.85, and the new value dominates.
    s2 = 5e-7 + 0.1 * 0.008**2
    stats = m.fuse_points(pts([0.005, 0.005, 0.010]), np.array([1e-6]), I4, None, 3.0)
    assert stats.cells_gated == 0
    assert m.elevation[0, 0] == pytest.approx((1e-6 * 0.002 + s2 * 0.010) / (s2 + 1e-6))


def test_the_floor_is_reported_but_does_not_raise_the_gain_of_a_noisier_frame():
    # A precise frame (1e-10) then a noisy one (1e-6) under a 0.6 mm floor: the floor stands for
    # an error the two frames share, so the gain is the filter's, 1e-10 / (1e-10 + 1e-6), not
    # the floored 3.6e-7 / (3.6e-7 + 1e-6) = 0.26 that let a far camera overwrite a near one.
    m = small_map(cell_sigma_floor_m=0.0006)
    m.fuse_points(pts([0.005, 0.005, 0.000]), np.array([1e-10]), I4, None, 0.0)
    assert m.variance[0, 0] == pytest.approx(3.6e-7)
    m.fuse_points(pts([0.005, 0.005, 0.002]), np.array([1e-6]), I4, None, 1.0)
    assert m.elevation[0, 0] == pytest.approx(0.002 * 1e-10 / (1e-10 + 1e-6), abs=1e-12)
    assert m.variance[0, 0] == pytest.approx(3.6e-7)
    # the gate still weighs the innovation against the reported variance: 2 mm against
    # sqrt(3.6e-7 + 1e-6) = 1.17 mm is 1.7 sigma, accepted
    assert m.count[0, 0] == 2 and m._disagree[0, 0] == 0


def test_the_shape_variance_carries_the_sensor_noise_without_the_pose_part():
    # a pose sigma of 2 mm off the wall moves every cell of a frame together; two frames of
    # 1 mm sensor noise: the gain is 5e-6 / (5e-6 + 5e-6) = 0.5 on the total variances, the
    # height's variance 2.5e-6, its sensor part 0.5^2 * 1e-6 + 0.5^2 * 1e-6 = 5e-7
    cov = np.diag([0.0, 0.0, 0.0, 0.0, 0.0, 4e-6])
    m = small_map(cell_sigma_floor_m=0.0001)
    m.fuse_points(pts([0.005, 0.005, 0.0]), np.array([1e-6]), I4, cov, 0.0)
    assert m.variance[0, 0] == pytest.approx(5e-6) and m.shape_variance[0, 0] == pytest.approx(1e-6)
    m.fuse_points(pts([0.005, 0.005, 0.001]), np.array([1e-6]), I4, cov, 1.0)
    assert m.elevation[0, 0] == pytest.approx(0.0005)
    assert m.variance[0, 0] == pytest.approx(2.5e-6)
    assert m.shape_variance[0, 0] == pytest.approx(5e-7, rel=1e-6)
    # and it keeps the camera's floor: 0.1 mm
    m.fuse_points(pts([0.015, 0.005, 0.0]), np.array([1e-12]), I4, None, 2.0)
    assert m.shape_variance[0, 1] == pytest.approx(1e-8)


def test_a_camera_may_bring_its_own_sigma_floor():
    m = small_map(cell_sigma_floor_m=0.0006)
    m.fuse_points(pts([0.005, 0.005, 0.0]), np.array([1e-10]), I4, None, 0.0)
    m.fuse_points(pts([0.015, 0.005, 0.0]), np.array([1e-10]), I4, None, 0.0,
                  view=FrameView(cell_sigma_floor_m=0.0002))  # fmt: skip
    assert m.variance[0, 0] == pytest.approx(3.6e-7) and m.variance[0, 1] == pytest.approx(4e-8)


def test_a_matchers_repeating_error_adds_to_the_floor_in_quadrature():
    # floor 0.3 mm, repeating 0.4 mm: sqrt(0.09 + 0.16) = 0.5 mm, for the reported and the
    # shape variance alike; a frame without it keeps the bare floor
    m = small_map(cell_sigma_floor_m=0.0006)
    view = FrameView(cell_sigma_floor_m=0.0003, repeating_sigma_m=0.0004)
    m.fuse_points(pts([0.005, 0.005, 0.0]), np.array([1e-12]), I4, None, 0.0, view=view)
    m.fuse_points(pts([0.015, 0.005, 0.0]), np.array([1e-12]), I4, None, 0.0,
                  view=FrameView(cell_sigma_floor_m=0.0003))  # fmt: skip
    assert m.variance[0, 0] == pytest.approx(2.5e-7) and m.shape_variance[0, 0] == pytest.approx(
        2.5e-7
    )
    assert m.variance[0, 1] == pytest.approx(9e-8)


def test_only_frames_matched_by_sgbm_carry_the_cameras_repeating_error():
    from travmap.config import CameraConfig
    from travmap.mapping.mapper import frame_view
    from travmap.sensing.camera import CameraModel

    camera = CameraModel(CameraConfig(sgbm_repeating_sigma_m=0.0003, sgbm_block_size=7))
    assert frame_view(camera, I4, stereo_matched=True).repeating_sigma_m == 0.0003
    assert frame_view(camera, I4, stereo_matched=True).correlated_points == 49.0
    depth_frame = frame_view(camera, I4, stereo_matched=False)
    assert depth_frame.repeating_sigma_m == 0.0 and depth_frame.correlated_points == 1.0


def test_gate_resets_a_cell_after_k_disagreeing_frames():
    m = small_map(
        gate_sigma=3.0, gate_reset_frames=3, gate_inflation=0.0
    )  # no inflation: only the reset
    m.fuse_points(pts([0.005, 0.005, 0.0]), np.array([1e-6]), I4, None, 0.0)
    for t in (1.0, 2.0):
        assert (
            m.fuse_points(pts([0.005, 0.005, 0.010]), np.array([1e-9]), I4, None, t).cells_gated
            == 1
        )
        assert m.elevation[0, 0] == 0.0
    stats = m.fuse_points(pts([0.005, 0.005, 0.010]), np.array([1e-9]), I4, None, 3.0)
    assert stats.cells_reset == 1
    assert m.elevation[0, 0] == pytest.approx(0.010) and m.variance[0, 0] == pytest.approx(1e-9)


def test_pose_variance_is_the_lie_group_jacobian():
    S = np.diag([1e-6, 4e-6, 9e-6, 1e-8, 4e-8, 9e-8])  # omega x, y, z; rho x, y, z
    p = np.array([[0.3, 0.2, 0.0]])
    # Identity pose: dz = omega_x * y - omega_y * x + rho_z
    expected = 1e-6 * 0.2**2 + 4e-6 * 0.3**2 + 9e-8
    assert pose_height_variances(p, I4, S)[0][0] == pytest.approx(expected)
    # A vertical-wall robot heading up (yaw 90 deg): finite, and the same for the rotated point.
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    q = (T[:3, :3] @ p[0])[None, :]
    assert pose_height_variances(q, T, S)[0][0] == pytest.approx(expected)


def _height_error_at_fixed_position(p_map, T, xi, grad):
    """First-order height error at the point's map position (x, y) after the right
    perturbation T Exp(xi) moves a plane of gradient ``grad`` through the point: the point moves
    by dp = R (omega x p_B + rho), and the plane's height at (x, y) by dz - g . (dx, dy)."""
    R, t = T[:3, :3], T[:3, 3]
    p_body = R.T @ (p_map - t)
    dp = R @ (np.cross(xi[:3], p_body) + xi[3:])
    return dp[2] - grad[0] * dp[0] - grad[1] * dp[1]


@pytest.mark.parametrize("yaw_deg", [0.0, 90.0, 37.0])
def test_pose_variance_with_a_slope_is_that_of_the_height_at_a_fixed_position(yaw_deg):
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6)) * np.array([1e-3, 1e-3, 1e-3, 2e-3, 2e-3, 1e-3])
    S = A @ A.T  # a full covariance: every cross term counts
    T = np.eye(4)
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = [0.1, -0.2, 0.3]
    p = np.array([0.4, 0.1, 0.02])
    grad = np.array([0.7, -1.2])
    # J by its columns: the error for each unit perturbation
    J = np.array([_height_error_at_fixed_position(p, T, e, grad) for e in np.eye(6)])
    J_slope = J - np.array([_height_error_at_fixed_position(p, T, e, (0, 0)) for e in np.eye(6)])
    total, slope = pose_height_variances(p[None], T, S, grad[:1], grad[1:])
    assert total[0] == pytest.approx(J @ S @ J)
    assert slope[0] == pytest.approx(J_slope @ S @ J_slope)
    flat_total, flat_slope = pose_height_variances(p[None], T, S)
    J_flat = J - J_slope
    assert flat_total[0] == pytest.approx(J_flat @ S @ J_flat)
    assert flat_slope[0] == 0.0


def test_the_slope_of_a_frame_is_its_planes_and_noise_alone_carries_none():
    from travmap.mapping.elevation import _FrameCells, frame_slopes

    rows, cols = np.mgrid[0:5, 0:6]
    rows, cols = rows.ravel(), cols.ravel()
    res = 0.002

    def frame(h, var):
        return _FrameCells(10, 20, (5, 6), np.arange(30), rows + 10, cols + 20, h, var)

    plane = 0.5 * cols * res - 0.25 * rows * res
    gx, gy = frame_slopes(frame(plane, np.zeros(30)), res)
    inner = (cols > 0) & (cols < 5)
    np.testing.assert_allclose(gx[inner], 0.5)
    assert np.all(gx[~inner] == 0.0)  # a missing neighbour: no slope
    np.testing.assert_allclose(gy[(rows > 0) & (rows < 4)], -0.25)
    # heights that differ by less than their noise explains carry no slope
    noisy = np.random.default_rng(0).normal(0.0, 1e-4, 30)
    gx, gy = frame_slopes(frame(noisy, np.full(30, 1e-6)), res)
    assert np.all(gx == 0.0) and np.all(gy == 0.0)


def test_a_sloped_cell_keeps_the_pose_errors_slope_part_in_both_floors_only_when_asked():
    S = np.diag([0, 0, 0, 4e-6, 4e-6, 0])  # 2 mm of position error along the wall, none off it
    xs = (np.arange(5) + 0.5) * 0.01
    points = np.column_stack([xs, np.full(5, 0.015), 0.5 * xs])  # z = 0.5 x along row 1
    variances = {}
    for on in (False, True):
        m = small_map(pose_slope_variance=on, interpolation_max_gap_m=0.0)
        for k in range(20):  # twenty frames: the slope part must not average down
            m.fuse_points(points, np.full(5, 1e-10), I4, S, float(k))
        variances[on] = (m.variance[1, 2], m.shape_variance[1, 2])
    assert variances[False][0] < 1e-9 and variances[False][1] < 1e-9
    assert variances[True][0] == pytest.approx(0.5**2 * 4e-6, rel=1e-3)
    assert variances[True][1] == pytest.approx(0.5**2 * 4e-6, rel=1e-3)


def test_pose_variance_enters_once_per_cell_not_per_point():
    m = small_map()
    S = np.diag([0, 0, 0, 0, 0, 1e-6])
    m.fuse_points(np.tile([0.005, 0.005, 0.0], (100, 1)), np.full(100, 1e-4), I4, S, 0.0)
    assert m.variance[0, 0] == pytest.approx(1e-4 / 100 + 1e-6)


@pytest.mark.parametrize(
    "bad", [np.full((5, 3), np.nan), np.full((2, 3), np.inf), np.zeros((0, 3))]
)
def test_nan_inf_and_empty_frames_are_ignored_with_a_counted_warning(bad):
    m = small_map()
    m.fuse_points(pts([0.005, 0.005, 0.001]), np.array([1e-6]), I4, None, 0.0)
    before = (m.elevation.copy(), m.variance.copy(), m.count.copy())
    with pytest.warns(UserWarning, match="frame ignored"):
        stats = m.fuse_points(bad, np.ones(len(bad)), I4, None, 1.0)
    assert stats.ignored == "empty" and m.warnings["empty_frame"] == 1
    for a, b in zip(before, (m.elevation, m.variance, m.count), strict=True):
        np.testing.assert_array_equal(a, b)


def test_wrong_shapes_raise():
    m = small_map()
    with pytest.raises(ValueError, match="points_map must have shape"):
        m.fuse_points(np.zeros((4, 2)), np.ones(4), I4, None, 0.0)
    with pytest.raises(ValueError, match="sensor_variance_m2 must have shape"):
        m.fuse_points(np.zeros((4, 3)), np.ones(3), I4, None, 0.0)


def test_interpolation_fills_gaps_flags_them_and_never_overwrites():
    m = ElevationMap(0.01, (1, 8), (0.0, 0.0), MapParams(interpolation_max_gap_m=0.05))
    xs = np.array([0.005, 0.055])  # cells 0 and 5: a 4-cell gap
    m.fuse_points(
        np.column_stack([xs, [0.005, 0.005], [0.0, 0.010]]), np.array([1e-6, 1e-6]), I4, None, 0.0
    )
    np.testing.assert_allclose(m.elevation[0, :6], [0.0, 0.002, 0.004, 0.006, 0.008, 0.010])
    np.testing.assert_array_equal(m.interpolated[0, :6], [False, True, True, True, True, False])
    # variance: neighbours' + (g slope d)^2, slope = 0.2, d = 1 or 2 cells
    assert m.variance[0, 1] == pytest.approx(1e-6 + (0.2 * 0.01) ** 2)
    assert m.variance[0, 2] == pytest.approx(1e-6 + (0.2 * 0.02) ** 2)
    assert np.isnan(m.elevation[0, 7])  # outside the seen span: unknown
    m.fuse_points(pts([0.025, 0.005, 0.1]), np.array([1e-6]), I4, None, 1.0)  # a real measurement
    assert m.elevation[0, 2] == pytest.approx(0.1) and not m.interpolated[0, 2]


def test_gaps_wider_than_the_limit_stay_unknown():
    m = ElevationMap(0.01, (1, 12), (0.0, 0.0), MapParams(interpolation_max_gap_m=0.03))
    m.fuse_points(
        pts([0.005, 0.005, 0.0], [0.105, 0.005, 0.0]), np.array([1e-6, 1e-6]), I4, None, 0.0
    )
    assert m.known.sum() == 2


def test_native_file_round_trip_is_lossless(tmp_path):
    cfg = config_from_dict({"map": {"size_m": [0.5, 0.3], "origin_m": [-0.25, 0.0]}})
    m = ElevationMap.from_config(cfg)
    rng = np.random.default_rng(0)
    m.fuse_points(
        np.column_stack(
            [rng.uniform(-0.25, 0.25, 500), rng.uniform(0, 0.3, 500), rng.normal(0, 1e-3, 500)]
        ),
        np.full(500, 1e-6),
        I4,
        np.eye(6) * 1e-9,
        3.5,
    )
    back = ElevationMap.load(m.save(tmp_path / "map.npz"))
    for name in ("elevation", "variance", "count", "last_update", "interpolated"):
        np.testing.assert_array_equal(back.layer(name), m.layer(name))
    np.testing.assert_array_equal(back._fusion_variance, m._fusion_variance)
    assert back.crs == m.crs and np.array_equal(back.T_geo_map, m.T_geo_map)
    with pytest.raises(TravmapError, match="map file not found"):
        ElevationMap.load(tmp_path / "none.npz")


def test_a_map_file_saved_before_the_shape_and_censored_layers_loads(tmp_path):
    from travmap.io.files import load_npz, save_npz
    from travmap.mapping.elevation import MAP_FORMAT, MAP_FORMAT_VERSION

    m = small_map(cell_sigma_floor_m=0.0006)
    m.fuse_points(pts([0.005, 0.005, 0.001], [0.025, 0.015, -0.002]), np.array([1e-8, 1e-8]),
                  I4, None, 0.0)  # fmt: skip
    meta, arrays = load_npz(m.save(tmp_path / "new.npz"), MAP_FORMAT, MAP_FORMAT_VERSION, "map")
    new_layers = ("shape_variance", "censored", "fusion_variance", "shape_floor_sigma")
    old_params = {k: v for k, v in meta.pop("params").items()
                  if not k.startswith(("alignment_", "occlusion_bound_"))}  # fmt: skip
    meta = {k: v for k, v in meta.items() if k not in ("format", "version")}
    old = {k: v for k, v in arrays.items() if k not in new_layers}
    path = save_npz(tmp_path / "old.npz", MAP_FORMAT, MAP_FORMAT_VERSION,
                    {**meta, "params": old_params}, old)  # fmt: skip
    back = ElevationMap.load(path)
    np.testing.assert_array_equal(back.elevation, m.elevation)
    np.testing.assert_allclose(back.shape_variance, back.variance, rtol=1e-6)  # all it can know
    assert not back.censored.any()
    # and it fuses on: a second frame updates the cell with the filter's own variance
    back.fuse_points(pts([0.005, 0.005, 0.001]), np.array([1e-8]), I4, None, 1.0)
    assert back.count[0, 0] == 2 and back.elevation[0, 0] == pytest.approx(0.001)
    without_count = {k: v for k, v in old.items() if k != "count"}
    broken = save_npz(tmp_path / "broken.npz", MAP_FORMAT, MAP_FORMAT_VERSION,
                      {**meta, "params": old_params}, without_count)  # fmt: skip
    with pytest.raises(TravmapError, match="broken.npz: map file has no layer 'count'"):
        ElevationMap.load(broken)


def _geotiff_map(inclination_deg):
    cfg = config_from_dict(
        {
            "map": {"size_m": [0.05, 0.03], "origin_m": [0.0, 0.0], "resolution_m": 0.01},
            "georeference": {"wall_inclination_deg": inclination_deg},
        }
    )
    m = ElevationMap.from_config(cfg)
    m.fuse_points(
        pts([0.005, 0.025, 0.003], [0.045, 0.005, -0.002]), np.array([1e-6, 1e-6]), I4, None, 0.0
    )
    return m


def test_geotiff_export_reads_back_with_rasterio(tmp_path):
    m = _geotiff_map(90.0)
    path = m.export_geotiff(tmp_path / "map.tif")
    with rasterio.open(path) as src:
        assert src.count == 5 and src.descriptions[0] == "elevation"
        elevation = src.read(1)
        assert np.isnan(src.nodata)
        assert elevation[0, 0] == pytest.approx(0.003)  # row 0 = top of the wall (y 0.025)
        assert elevation[2, 4] == pytest.approx(-0.002)
        assert np.isnan(elevation[1, 1])  # unknown stays unknown
        # in the wall plane: the top-left pixel's centre is the map cell (0.005, 0.025)
        assert src.xy(0, 0) == pytest.approx((0.005, 0.025))
        assert "travmap wall frame M" in src.crs.to_wkt()


def test_las_export_places_the_map_in_the_configured_crs_within_a_millimetre(tmp_path):
    import laspy
    from pyproj import CRS

    from travmap.frames import Georeference

    m = _geotiff_map(90.0)
    path = m.export_las(tmp_path / "map.laz")
    with laspy.open(path) as reader:
        assert reader.header.are_points_compressed  # .laz: compressed (lazrs)
    las = laspy.read(path)
    assert las.header.parse_crs() == CRS.from_user_input("EPSG:32632")
    assert len(las.points) == 2 and las.header.version.minor == 4
    georef = Georeference(m.crs, m.T_geo_map)
    # the two known corner cells: (row 2, col 0) at z 3 mm and (row 0, col 4) at z -2 mm
    cells = np.array([[0.005, 0.025, 0.003], [0.045, 0.005, -0.002]])
    expected = georef.map_to_global(cells)
    got = np.stack([las.x, las.y, las.z], axis=1)
    order = np.argsort(got[:, 2])[::-1]  # the higher cell (y 0.025) first
    np.testing.assert_allclose(got[order], expected, atol=1e-3)
    # and back through T_geo_map to the map frame
    np.testing.assert_allclose(georef.global_to_map(got[order]), cells, atol=1e-3)
    assert np.all(np.asarray(las.sigma_m) > 0) and np.all(np.asarray(las.count) == 1)


def test_geotiff_of_a_floor_has_an_affine_geotransform(tmp_path):
    m = _geotiff_map(0.0)
    with rasterio.open(m.export_geotiff(tmp_path / "floor.tif")) as src:
        x, y = src.xy(0, 0)  # centre of the top-left pixel
        expected = m.T_geo_map @ np.array([0.005, 0.025, 0.0, 1.0])
        assert (x, y) == pytest.approx((expected[0], expected[1]), abs=1e-6)


def test_to_global_uses_the_georeference():
    m = _geotiff_map(90.0)
    g = m.to_global(np.array([[2, 0]]))
    assert g[0] == pytest.approx(
        [410000.005, 5478000.0 - 0.003, 240.025]
    )  # z toward the robot: south
    assert math.isfinite(g[0, 2])
