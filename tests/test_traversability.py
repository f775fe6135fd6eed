"""TraversabilityGrid queries against hand-built grids; unknown is never traversable; snapshots."""

import math
import threading

import numpy as np
import pytest

from travmap.adhesion.score import AdhesionClass
from travmap.frames import wall_transform
from travmap.traversability import GridPublisher, TraversabilityGrid, ring_offsets


def grid(s_a, p=None, **kw):
    s_a = np.asarray(s_a, dtype=float)
    p = np.zeros_like(s_a) if p is None else np.asarray(p, dtype=float)
    return TraversabilityGrid.from_layers(0.1, (1.0, 2.0), s_a, s_a - 0.05, s_a + 0.05, p, **kw)


def test_row_col_convention_on_an_asymmetric_grid():
    s_a = np.full((2, 3), 0.3)  # 2 rows (y) x 3 cols (x)
    s_a[1, 2] = 0.9
    g = grid(s_a)
    ans = g.query_points(np.array([[1.25, 2.15], [1.05, 2.05]]))  # col 2, row 1; col 0, row 0
    np.testing.assert_allclose(ans.s_a, [0.9, 0.3], rtol=1e-6)
    np.testing.assert_array_equal(ans.cls, [AdhesionClass.RISKY, AdhesionClass.RISKY])


def test_classes_and_traversability():
    g = grid([[0.1, 0.5, 1.0]], p=[[0.0, 0.01, 0.5]])
    np.testing.assert_array_equal(
        g.layer("cls")[0], [AdhesionClass.SAFE, AdhesionClass.RISKY, AdhesionClass.DROP_OFF]
    )
    np.testing.assert_array_equal(g.traversable[0], [True, True, False])
    g2 = grid([[0.5]], p=[[0.2]])  # risky but likely to drop off
    assert not g2.traversable[0, 0]


def test_unknown_cells_and_outside_points_are_never_traversable():
    g = grid([[0.1, np.nan]])
    ans = g.query_points(np.array([[1.05, 2.05], [1.15, 2.05], [9.0, 9.0], [np.nan, 2.0]]))
    np.testing.assert_array_equal(ans.known, [True, False, False, False])
    np.testing.assert_array_equal(ans.traversable, [True, False, False, False])
    np.testing.assert_array_equal(ans.cls[1:], [AdhesionClass.UNKNOWN] * 3)
    assert np.isnan(ans.s_a[1:]).all()


def test_points_beyond_float_range_are_outside_without_a_warning():
    import warnings

    g = grid([[0.1, 0.2]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning would fail here
        rows, cols, inside = g.cells_of(np.array([[1.7e308, -1.7e308], [-1.7e308, 1e308]]))
    assert not inside.any() and (rows == 0).all() and (cols == 0).all()


def test_layers_are_read_only():
    g = grid([[0.1]])
    with pytest.raises(ValueError):
        g.layer("s_a")[0, 0] = 0.0


def test_footprint_is_the_worst_case_over_the_ring():
    s_a = np.full((21, 21), 0.2)
    g = TraversabilityGrid.from_layers(0.01, (0.0, 0.0), s_a, s_a, s_a, np.zeros_like(s_a))
    ring = ring_offsets(0.06, 0.08, 0.01)
    clean = g.footprint(0.105, 0.105, ring)
    assert clean.traversable and clean.known and clean.max_s_a == pytest.approx(0.2)
    s_a[10, 17] = 1.0  # a drop-off cell 0.07 m to the +x side, on the ring
    g = TraversabilityGrid.from_layers(0.01, (0.0, 0.0), s_a, s_a, s_a, np.zeros_like(s_a))
    hit = g.footprint(0.105, 0.105, ring)
    assert not hit.traversable and hit.worst_class == AdhesionClass.DROP_OFF and hit.max_s_a == 1.0
    assert g.footprint(0.105, 0.105, ring * 0.5).traversable  # a smaller ring misses it
    edge = g.footprint(0.005, 0.105, ring)  # half the ring off the grid: unknown
    assert not edge.known and not edge.traversable


def test_path_query_finds_the_first_unsafe_point_and_unknown_crossings():
    s_a = np.full((1, 10), 0.3)
    s_a[0, 6] = 1.0
    g = grid(s_a)
    ans = g.path(np.array([[1.05, 2.05], [1.95, 2.05]]))
    assert not ans.traversable and ans.max_s_a == pytest.approx(1.0)
    assert ans.first_unsafe_m[0] == pytest.approx(1.65, abs=0.051)
    assert ans.length_m == pytest.approx(0.9) and not ans.crosses_unknown
    ok = g.path(np.array([[1.05, 2.05], [1.55, 2.05]]))
    assert ok.traversable and ok.first_unsafe_index is None
    off = g.path(np.array([[1.05, 2.05], [0.5, 2.05]]))  # leaves the grid
    assert off.crosses_unknown and not off.traversable


def test_region_window_and_its_origin():
    g = grid(np.arange(12, dtype=float).reshape(3, 4) / 20)
    w = g.region(1.1, 2.1, 1.3, 2.3)
    assert w["s_a"].shape == (2, 2)
    np.testing.assert_allclose(w["origin_m"], [1.1, 2.1])
    np.testing.assert_allclose(w["s_a"][0, 0], 5 / 20, rtol=1e-6)


def test_global_coordinates_through_the_georeference():
    T = wall_transform((410000.0, 5478000.0, 240.0), math.radians(180.0), math.radians(90.0))
    s_a = np.full((2, 3), 0.3)
    s_a[1, 2] = 0.8
    g = grid(s_a, T_geo_map=T)
    p_map = np.array([[1.25, 2.15, 0.0]])  # map (x, y, z) of cell (1, 2)
    p_geo = p_map @ T[:3, :3].T + T[:3, 3]
    assert g.query_points(p_geo, frame="global").s_a[0] == pytest.approx(0.8)
    with pytest.raises(ValueError, match="frame must be"):
        g.query_points(p_geo, frame="utm")


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="s_a_lo must have the shape"):
        TraversabilityGrid.from_layers(
            0.1, (0, 0), np.zeros((2, 2)), np.zeros((3, 2)), np.zeros((2, 2)), np.zeros((2, 2))
        )
    with pytest.raises(ValueError, match="points must have shape"):
        grid([[0.1]]).query_points(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="path must have shape"):
        grid([[0.1]]).path(np.zeros((0, 2)))


def test_snapshots_are_atomic_under_concurrent_readers():
    publisher = GridPublisher()
    publisher.publish(grid(np.full((50, 50), 0.0)))
    stop = threading.Event()
    mixed = []

    def reader():
        while not stop.is_set():
            snap = publisher.snapshot()
            values = snap.layer("s_a")
            v = float(values[0, 0])
            # a mix of two snapshots, or layers that do not belong to the snapshot's version
            if not np.all(values == v) or abs(v * 1000 - (snap.version - 1)) > 1e-3:
                mixed.append(snap.version)

    threads = [threading.Thread(target=reader) for _ in range(4)]
    for t in threads:
        t.start()
    for k in range(1, 200):
        publisher.publish(grid(np.full((50, 50), float(k) / 1000)))
    stop.set()
    for t in threads:
        t.join()
    assert publisher.snapshot().version == 200
    assert not mixed


def test_the_cost_layer_is_its_documented_function_and_unknown_where_not_traversable(tmp_path):
    from travmap.traversability import cell_cost, load_grid, save_grid

    s_a = np.array([[0.1, 0.5, 1.0], [np.nan, 0.2, 0.2]])
    hi = s_a + 0.1
    p = np.array([[0.0, 0.02, 0.9], [0.0, 0.2, 0.01]])
    stamps = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    g = TraversabilityGrid.from_layers(0.1, (0.0, 0.0), s_a, s_a, hi, p, p_dropoff_max=0.05,
                                       predicted_at_s=stamps)  # fmt: skip
    cost = g.layers["cost"]
    assert cost[0, 0] == pytest.approx(1 + 4 * 0.2 + 10 * 0.0 / 0.05)
    assert cost[0, 1] == pytest.approx(1 + 4 * 0.6 + 10 * 0.02 / 0.05)
    np.testing.assert_array_equal(np.isnan(cost), ~g.traversable)  # drop-off, unknown, p > max
    assert float(np.nanmin(cell_cost(np.zeros(1), np.zeros(1), 0.05))) == 1.0
    assert float(cell_cost(np.ones(1), np.full(1, 0.05), 0.05)[0]) == pytest.approx(15.0)
    np.testing.assert_array_equal(g.layers["predicted_at_s"][0], [1.0, 2.0, 3.0])
    assert np.isnan(g.layers["predicted_at_s"][1, 0])  # unknown: never predicted
    back = load_grid(save_grid(g, tmp_path / "g.npz"))
    np.testing.assert_array_equal(back.layers["predicted_at_s"], g.layers["predicted_at_s"])
    np.testing.assert_array_equal(back.layers["cost"], g.layers["cost"])
    answers = g.query_points(np.array([[0.05, 0.05], [0.25, 0.05], [9.0, 9.0]]))
    assert answers.cost[0] == pytest.approx(cost[0, 0]) and np.isnan(answers.cost[1:]).all()


def test_where_no_score_is_a_drop_off_a_saturated_cell_is_risky_and_follows_its_p():
    """A session where gravity alone holds the robot builds its grid with dropoff_above inf
    (travmap.session.build.advice_dropoff_above): S_A 1 is then risky, and traversable as long as
    its P(drop-off) is at most p_dropoff_max; with the paper's 0.99 it is drop-off, never."""
    s_a = np.ones((2, 2))
    p = np.array([[0.0, 0.5], [0.01, 0.2]])
    floor = TraversabilityGrid.from_layers(0.1, (0.0, 0.0), s_a, s_a, s_a, p,
                                           dropoff_above=math.inf)  # fmt: skip
    wall = TraversabilityGrid.from_layers(0.1, (0.0, 0.0), s_a, s_a, s_a, p)
    assert (floor.layers["cls"] == AdhesionClass.RISKY).all()
    np.testing.assert_array_equal(floor.traversable, p <= 0.05)
    assert (wall.layers["cls"] == AdhesionClass.DROP_OFF).all() and not wall.traversable.any()
