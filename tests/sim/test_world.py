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
