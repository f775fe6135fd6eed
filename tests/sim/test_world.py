"""The pybullet world: holding, driving, and drop-offs as physical events."""

import math

import numpy as np
import pytest

from travmap.adhesion.advisory import Advisory, AdvisoryKind
from travmap.config import config_from_dict
from travmap.route import mission_path
from travmap.sim.controller import PathController
from travmap.sim.defects import add_step
from travmap.sim.mission import run_mission
from travmap.sim.surfaces import LinearDefects, Wall
from travmap.sim.world import World


def smooth_wall(size=(1.4, 2.2), origin=(-0.7, -0.2), res=0.002, sq_sub=40e-6):
    ny, nx = round(size[1] / res), round(size[0] / res)
    return Wall(
        np.zeros((ny, nx)),
        res,
        origin,
        np.full((ny, nx), sq_sub, np.float32),
        np.zeros((ny, nx), np.float32),
        LinearDefects(),
        family="normed",
        roughness_class="C0",
    )


CFG = config_from_dict(
    {
        "sim": {
            "wall": {"size_m": [1.4, 2.2], "origin_m": [-0.7, -0.2]},
            "renderer": "open3d",
            "render_resolution_m": 0.01,
        },
        "mission": {"waypoints_m": [[0.0, 0.5], [0.0, 1.55]], "speed_m_s": 0.1},
    }
)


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


def test_smooth_wall_no_drop_off_and_the_mission_finishes():
    summary = run_mission(CFG, wall=smooth_wall())
    assert summary.drop_off is None and summary.finished
    assert summary.coverage == pytest.approx(1.0, abs=0.02)


@pytest.mark.slow
def test_a_band_rated_drop_off_drops_the_robot_when_driven_blind(tmp_path):
    wall = smooth_wall()
    add_step(
        wall.heights_m, wall.resolution_m, wall.origin_m, (0.0, 1.1), math.pi / 2, -0.03
    )  # 30 mm down
    log = tmp_path / "band.mcap"
    summary = run_mission(CFG, log_path=log, wall=wall)
    assert summary.drop_off is not None, "driving blind over the band must drop the robot off"
    assert summary.drop_off["causes"], "the model's cause is recorded"
    assert 0.6 < summary.drop_off["pose"][1] < 1.6  # while the seal straddles the step at y = 1.1
    from travmap.io.mcap_log import LogReader

    events = [m.data for m in LogReader(log).messages({"/events/drop_off"})]
    assert len(events) == 1 and events[0]["symptom"] and events[0]["causes"]


def test_controller_obeys_stop_and_slow_down_advisories():
    path = np.array([[0.0, 0.0], [0.0, 1.0]])
    kind = {"now": AdvisoryKind.NONE}
    ctrl = PathController(path, 0.05, 0.02, advise=lambda t, pose: Advisory(kind["now"]))
    pose = np.array([0.0, 0.2, math.pi / 2])
    assert ctrl.command(0.0, pose, 0.05)[0] == pytest.approx(0.05)
    kind["now"] = AdvisoryKind.SLOW_DOWN
    assert ctrl.command(0.0, pose, 0.05)[0] == pytest.approx(0.02)
    kind["now"] = AdvisoryKind.STOP
    assert ctrl.command(0.0, pose, 0.05) == (0.0, 0.0, 0.0)


def test_controller_turns_on_the_spot_for_a_look():
    path = np.array([[0.0, 0.0], [0.0, 1.0]])
    look = Advisory(AdvisoryKind.LOOK, "look left", look_yaw_rad=math.pi)
    ctrl = PathController(path, 0.05, 0.02, advise=lambda t, pose: look, heading_gain=1.5)
    vx, vy, omega = ctrl.command(0.0, np.array([0.0, 0.2, math.pi / 2]), 0.05)
    assert (vx, vy) == (0.0, 0.0) and omega == pytest.approx(0.5)  # gain x 90 deg, clipped
    vx, vy, omega = ctrl.command(0.0, np.array([0.0, 0.2, math.pi - 0.1]), 0.05)
    assert (vx, vy) == (0.0, 0.0) and omega == pytest.approx(0.15)


def test_lawnmower_path():
    cfg = config_from_dict(
        {
            "mission": {
                "kind": "lawnmower",
                "region_m": [-0.4, 0.5, 0.4, 1.5],
                "lane_spacing_m": 0.4,
            }
        }
    )
    path = mission_path(cfg.mission)
    np.testing.assert_allclose(
        path, [[-0.4, 0.5], [-0.4, 1.5], [0.0, 1.5], [0.0, 0.5], [0.4, 0.5], [0.4, 1.5]]
    )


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
