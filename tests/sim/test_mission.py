"""Simulated missions: the runner's steps, what it emits and in which order, and its outcomes."""

import math

import pytest
from sim_walls import CFG, smooth_wall

from travmap.adhesion.advisory import NO_ADVISORY, Advisory, AdvisoryKind
from travmap.errors import TravmapError
from travmap.io import topics
from travmap.sim.defects import add_step
from travmap.sim.mission import MissionHooks, MissionRun, run_mission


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


def test_every_tick_emits_the_sensors_in_order_and_the_camera_at_its_rate():
    """The row of steps: control, then odometry, inclinometer, adhesion (measured, then true) and a
    fix at its rate, then a camera frame every camera period; the live consumer sees it all."""
    seen, frames = [], []
    hooks = MissionHooks(on_message=lambda topic, t, data: seen.append((topic, t)),
                         on_frame=frames.append)  # fmt: skip
    run = MissionRun(CFG, smooth_wall(), None, hooks)
    try:
        for _ in range(40):  # 2 s at 20 Hz
            run.tick()
    finally:
        run.close()
    first = [topic for topic, t in seen if t == seen[0][1]]
    assert first[:4] == [topics.ODOMETRY, topics.INCLINOMETER, topics.ADHESION_MEASURED,
                         topics.TRUTH_ADHESION]  # fmt: skip
    assert sum(topic == topics.ODOMETRY for topic, _ in seen) == 40
    assert sum(topic == topics.GEO_FIX for topic, _ in seen) == 2  # 1 Hz
    assert len(frames) == 40 // round(CFG.sim.adhesion_rate_hz / CFG.camera.frame_rate_hz)
    times = [t for _, t in seen]
    assert times == sorted(times)


def test_a_route_that_puts_the_seal_off_the_wall_is_refused_with_the_waypoint():
    off = CFG.model_copy(
        update={"mission": CFG.mission.model_copy(update={"waypoints_m": ((0.0, 0.5), (0.6, 1.0))})}
    )
    with pytest.raises(
        TravmapError, match=r"mission: waypoint \(0.600, 1.000\) m puts the seal off"
    ):
        run_mission(off, wall=smooth_wall())


def _stop(t_s, pose):
    return Advisory(AdvisoryKind.STOP, "the seal does not hold here")


def test_a_start_that_does_not_hold_stays_on_the_rope_while_the_advice_is_a_stop():
    """3 mm of sub-cell roughness everywhere: the seal cannot hold. Blind, the rope lets go after
    release_check_s and the robot drops off; with a STOP it is never let go, the rope catches
    what would have been drop-offs, and after hold_limit_s the mission ends blocked there."""
    config = CFG.model_copy(
        update={"mission": CFG.mission.model_copy(update={"hold_limit_s": 3.0})}
    )
    blind = run_mission(config, wall=smooth_wall(sq_sub=3e-3))
    assert blind.released_at_s == pytest.approx(config.mission.release_check_s, abs=0.06)
    assert blind.drop_off is not None and blind.drop_off["time_s"] > blind.released_at_s
    held = run_mission(config, wall=smooth_wall(sq_sub=3e-3), advise=_stop)
    assert held.released_at_s is None and held.drop_off is None
    assert held.blocked and not held.finished and held.rope_holds > 0
    assert held.sim_time_s == pytest.approx(3.0, abs=0.1) and held.covered_m < 0.01


def test_the_rope_lets_go_once_the_check_is_done_and_the_advice_allows_it():
    def stop_for_two_seconds(t_s, pose):
        return _stop(t_s, pose) if t_s < 2.0 else NO_ADVISORY

    summary = run_mission(CFG, wall=smooth_wall(), advise=stop_for_two_seconds)
    assert summary.released_at_s == pytest.approx(2.0, abs=0.06)
    assert summary.finished and summary.drop_off is None
    no_check = CFG.model_copy(
        update={"mission": CFG.mission.model_copy(update={"release_check_s": 0.0})}
    )
    assert run_mission(no_check, wall=smooth_wall()).released_at_s == 0.0
