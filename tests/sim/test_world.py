"""The pybullet world: holding, driving, and drop-offs as physical events."""

import math

import numpy as np
import pytest
from sim_walls import CFG, smooth_wall

from travmap.config import config_from_dict
from travmap.sim.hazards import hazard_mission
from travmap.sim.world import World


def test_holds_still_on_a_vertical_wall_and_loads_match_the_model():
    with World(smooth_wall(), CFG) as world:
        world.reset(0.0, 0.6, math.pi / 2)
        world.advance(2.0)
        pose = world.planar_pose()
        assert np.hypot(pose[0], pose[1] - 0.6) < 0.005
        assert world.drop_off is None
        contacts = world.p.getContactPoints(
            world.robot, world.terrain, physicsClientId=world.client
        )
        total = sum(c[9] for c in contacts)
        assert total == pytest.approx(
            float(world.adhesion.fz[0]), rel=0.05
        )  # wheel loads sum to F_z


def test_drives_at_the_commanded_speed():
    with World(smooth_wall(), CFG) as world:
        world.reset(0.0, 0.5, math.pi / 2)
        world.command(0.05, 0.0, 0.0)
        world.advance(1.0)
        y0 = world.planar_pose()[1]
        world.advance(4.0)
        assert (world.planar_pose()[1] - y0) / 4.0 == pytest.approx(0.05, rel=0.1)


def test_a_tethered_robot_is_held_where_the_untethered_one_drops_off():
    # 3 mm of sub-grid roughness everywhere: the pump saturates and the seal cannot hold
    hopeless = smooth_wall(sq_sub=3e-3)
    tethered = CFG.model_copy(update={"sim": CFG.sim.model_copy(update={"tethered": True})})
    with World(hopeless, CFG) as free:
        free.reset(0.0, 0.6, math.pi / 2)
        free.advance(2.0)
        assert free.drop_off is not None and free.rope_holds == 0
    with World(hopeless, tethered) as roped:
        roped.reset(0.0, 0.6, math.pi / 2)
        roped.advance(2.0)
        assert roped.drop_off is None
        assert bool(roped.adhesion.drop_off[0]), "the model still says the seal cannot hold"
        assert roped.rope_holds > 0
        pose = roped.planar_pose()
        assert np.hypot(pose[0], pose[1] - 0.6) < 0.005  # held like on a sound wall
        roped.command(0.05, 0.0, 0.0)
        roped.advance(3.0)
        assert roped.drop_off is None and roped.planar_pose()[1] > 0.65  # and it still drives


def test_a_braked_robot_stays_put_on_a_rough_vertical_wall_where_its_friction_holds():
    # Mission 14's wall (realistic C2, vertical) at its start: the seal holds with ~550 N of
    # friction to spare. Bullet's contact friction drifted without its anchor: 6 mm in 10 s.
    mission = hazard_mission(14)
    config = config_from_dict(mission.config_data(CFG.model_dump(mode="json")), "mission 14")
    with World(mission.wall(), config) as world:
        x0, y0 = mission.route_m[0]
        world.reset(x0, y0, math.pi / 2)
        world.advance(1.0)
        start = world.planar_pose()
        assert float(world.adhesion.margins["slip_hold"][0]) > 300.0
        world.advance(10.0)
        assert world.drop_off is None
        assert np.hypot(*(world.planar_pose()[:2] - start[:2])) < 0.001


def test_a_turn_on_the_spot_steers_first_and_does_not_shove_the_robot_downhill():
    """From rest on a vertical wall, a turn in place needs the rear wheels steered by 60 deg:
    driven while they still steered, the wheels scrubbed and shoved the robot 6 mm downhill in
    the first 50 ms. It steers first (wheels braked), then turns at the commanded rate."""
    with World(smooth_wall(), CFG) as world:
        world.reset(0.0, 0.8, math.pi / 2)
        world.advance(0.5)
        start = world.planar_pose()
        world.command(0.0, 0.0, 0.5)
        world.advance(0.2)
        assert np.hypot(*(world.planar_pose()[:2] - start[:2])) < 0.001
        world.advance(1.0)
        turned = world.planar_pose()[2] - start[2]
        assert 0.3 < turned < 0.7  # turning, at about 0.5 rad/s once steered
        assert world.drop_off is None


def _drive_at_ledge(height_m: float) -> tuple[float, float]:
    """The simulated robot driving up a vertical wall at 5 cm/s for 8 s toward a straight
    ledge 0.3 m ahead of its centre: (progress m, the least drive margin the physics gave on
    the way, N)."""
    wall = smooth_wall()
    y = wall.origin_m[1] + (np.arange(wall.heights_m.shape[0]) + 0.5) * wall.resolution_m
    wall.heights_m[y >= 0.9, :] += height_m
    with World(wall, CFG) as world:
        world.reset(0.0, 0.6, math.pi / 2)
        world.advance(0.5)
        world.command(0.05, 0.0, 0.0)
        least = math.inf
        for _ in range(80):
            world.advance(0.1)
            least = min(least, float(world.adhesion.margins["drive"][0]))
        return world.planar_pose()[1] - 0.6, least


def test_the_physics_stalls_where_the_simulated_robot_does_and_not_where_it_drives_over():
    """A 5 mm ledge: the robot drives over it (0.4 m in 8 s) and the drive margin stays
    positive. 17 and 25 mm: the robot stops with a wheel at the ledge, short of 0.3 m, and the
    physics names the stall (drive margin below -150 N). Between (10-14 mm) the physics is the
    more careful: it gives -110 to -170 N at 10-14 mm, where the simulated robot still gets a
    10 mm ledge behind it."""
    over, margin_over = _drive_at_ledge(0.005)
    assert over > 0.35 and margin_over > 20.0
    for height_m in (0.017, 0.025):
        progress, margin = _drive_at_ledge(height_m)
        assert progress < 0.29 and margin < -150.0
