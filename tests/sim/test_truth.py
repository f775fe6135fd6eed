"""The ground truth of a simulated wall, and hazard missions built from the generator's families."""

import math

import numpy as np
import pytest
from sim_walls import smooth_wall

from travmap.adhesion.physics import evaluate
from travmap.config import AdhesionParams, RobotGeometry, config_from_dict
from travmap.frames import Georeference
from travmap.sim.hazards import HAZARD_KINDS, add_hazard, draw_hazard, hazard_mission
from travmap.sim.truth import TrueAdhesion


def test_true_adhesion_is_the_physics_at_the_configured_inclination():
    config = config_from_dict({"georeference": {"wall_inclination_deg": 45.0}})
    wall = smooth_wall()
    poses = np.array([[0.0, 0.8, math.pi / 2], [0.1, 1.0, 0.0]])
    geo = Georeference.from_config(config.georeference)
    expected = evaluate(wall, poses, config.robot, config.adhesion, geo.inclination_rad,
                        tuple(geo.downhill_direction_map))  # fmt: skip
    got = TrueAdhesion(wall, config).at(poses)
    np.testing.assert_array_equal(got.s_a, expected.s_a)
    np.testing.assert_array_equal(got.fz, expected.fz)


def test_the_seal_is_on_the_wall_only_with_its_radius_and_two_cells_inside():
    wall = smooth_wall()  # x -0.7..0.7, y -0.2..2.0 at 2 mm
    truth = TrueAdhesion(wall, config_from_dict({}))
    inside = truth.seal_on_wall(np.array([[0.0, 1.0], [-0.7 + 0.404, 1.0], [-0.7 + 0.403, 1.0]]))
    assert inside.tolist() == [True, True, False]
    with pytest.raises(ValueError, match="off the wall"):
        truth.at(np.array([[0.6, 1.0, 0.0]]))


@pytest.mark.parametrize("kind", HAZARD_KINDS)
def test_every_hazard_changes_the_wall_at_its_place_and_nowhere_far(kind):
    wall = smooth_wall()
    before = wall.heights_m.copy(), wall.sq_sub_m.copy()
    hazard = draw_hazard(np.random.default_rng(3), kind, (0.0, 1.0))
    add_hazard(wall, hazard)
    changed = (wall.heights_m != before[0]) | (wall.sq_sub_m != before[1])
    rows, cols = np.nonzero(changed)
    assert rows.size > 0, kind
    x = wall.origin_m[0] + (cols + 0.5) * wall.resolution_m
    y = wall.origin_m[1] + (rows + 0.5) * wall.resolution_m
    assert np.hypot(x - 0.0, y - 1.0).max() <= 1.5 * math.sqrt(2) * hazard.size_m + 0.01
    assert wall.metadata["hazards"] == [hazard.as_dict()]


def test_hazard_missions_are_seeded_and_cycle_the_classes_inclinations_and_kinds():
    a, b = hazard_mission(11), hazard_mission(11)
    assert a == b
    missions = [hazard_mission(s) for s in range(20)]
    assert {m.roughness_class for m in missions} == {"C0", "C1", "C2", "C3"}
    assert {m.hazards[0].kind for m in missions} == set(HAZARD_KINDS)
    assert {m.inclination_deg for m in missions} == {0.0, 45.0, 90.0, 135.0}
    for m in missions:  # 40-70 % along the route, within 0.25 m of it
        (x0, y0), (_, y1) = m.route_m
        (hazard,) = m.hazards
        assert 0.4 <= (hazard.centre_m[1] - y0) / (y1 - y0) <= 0.7
        assert abs(hazard.centre_m[0] - x0) <= 0.25


def test_a_second_hazard_lies_further_along_of_another_kind_and_leaves_the_first_as_it_was():
    for seed in range(20):
        one, two = hazard_mission(seed), hazard_mission(seed, hazards=2)
        assert two.hazards[0] == one.hazards[0] and two.wall_seed == one.wall_seed
        (x0, y0), (_, y1) = two.route_m
        second = two.hazards[1]
        assert second.kind != one.hazards[0].kind
        assert two.kinds == f"{one.hazards[0].kind}+{second.kind}"
        assert 0.75 <= (second.centre_m[1] - y0) / (y1 - y0) <= 0.95
        assert abs(second.centre_m[0] - x0) <= 0.25
    wall = hazard_mission(3, hazards=2).wall()
    assert [h["kind"] for h in wall.metadata["hazards"]] == ["spall", "bug_holes"]
    with pytest.raises(ValueError, match="hazards must be 1 to 2"):
        hazard_mission(0, hazards=3)


def test_a_wider_wall_keeps_the_route_up_its_middle_and_the_hazards_where_they_were():
    narrow, wide = hazard_mission(5, hazards=2), hazard_mission(5, hazards=2, wall_width_m=3.0)
    assert wide.hazards == narrow.hazards and wide.route_m == narrow.route_m
    assert wide.wall_size_m == (3.0, narrow.wall_size_m[1])
    assert wide.wall_origin_m == (-1.5, narrow.wall_origin_m[1])
    config = wide.config_data({})
    assert config["map"]["size_m"] == [3.0, 4.0] and config["map"]["origin_m"] == [-1.5, -0.5]
    with pytest.raises(ValueError, match="wall_width_m must be at least 1.0"):
        hazard_mission(5, wall_width_m=0.8)


def test_on_a_flat_wall_the_drive_margin_is_the_climb_margin():
    result = evaluate(smooth_wall(), np.array([[0.0, 0.6, 1.0], [0.1, 0.8, -2.0]]),
                      RobotGeometry(), AdhesionParams())  # fmt: skip
    np.testing.assert_allclose(result.margins["drive"], result.margins["climb"], rtol=1e-12)
    assert not result.flags["stalled"].any()
