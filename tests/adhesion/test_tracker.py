"""The adhesion tracker: Kalman filter on S_A, class filter, advisories."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.adhesion.tracker import AdhesionTracker
from travmap.config import TrackerConfig


def _tracker(**kw):
    return AdhesionTracker(TrackerConfig(**kw))


def test_converges_to_a_steady_measurement_with_the_kalman_variance():
    tr = _tracker(process_noise_per_s=0.0, measurement_noise=0.05)
    rng = np.random.default_rng(0)
    for k in range(400):
        tr.predict(k * 0.05)
        tr.apply_measurement(0.3 + 0.05 * rng.standard_normal())
    s = tr.state()
    assert abs(s.s_a - 0.3) < 0.02
    # static state, n measurements: posterior variance = 1 / (1/P0 + n/R)
    np.testing.assert_allclose(s.sigma**2, 1 / (1 / 0.25 + 400 / 0.05**2), rtol=1e-6)
    assert s.p_classes[1] > 0.9  # risky


def test_the_map_prior_moves_the_estimate_before_any_measurement():
    tr = _tracker()
    tr.predict(0.0)
    tr.apply_prior(0.9, 0.05)
    assert tr.state().s_a > 0.85
    tr.apply_prior(float("nan"), 0.05)  # an unknown cell changes nothing
    assert tr.state().s_a > 0.85


@settings(max_examples=30)
@given(st.lists(st.floats(-5, 5), min_size=1, max_size=20))
def test_estimate_stays_in_the_unit_interval(measurements):
    tr = _tracker()
    for k, z in enumerate(measurements):
        tr.predict(0.1 * k)
        tr.apply_measurement(z)
        assert 0.0 <= tr.state().s_a <= 1.0
        assert abs(sum(tr.state().p_classes) - 1) < 1e-9


def test_advisories():
    tr = _tracker(stop_p_dropoff=0.05, slow_down_s_a=0.6)
    tr.predict(0.0)
    tr.apply_measurement(0.3)
    assert tr.advise(0.01, 0.4, True)[0] == "none"
    assert tr.advise(0.2, 0.4, True)[0] == "evade"
    assert tr.advise(0.01, 0.7, True)[0] == "slow_down"
    assert tr.advise(float("nan"), float("nan"), False)[0] == "slow_down"  # unknown is never safe
    for k in range(1, 40):
        tr.predict(0.05 * k)
        tr.apply_measurement(1.0)
    assert tr.advise(0.0, 0.4, True)[0] == "stop"
    # the seal's drop-off state outranks a hazard ahead: no detour is driven from it
    kind, reason = tr.advise(0.9, 0.4, True)
    assert kind == "stop" and "under the seal" in reason
    assert tr.advise(float("nan"), float("nan"), False)[0] == "stop"


def test_the_physics_shift_alarm_slows_the_robot_down_when_the_config_asks_for_it():
    tr = _tracker(stop_p_dropoff=0.05, slow_down_s_a=0.6)
    tr.predict(0.0)
    tr.apply_measurement(0.3)
    tr.set_physics_shift_alarm(True, caution=False)  # calibration.shift_alarm_slows_down off
    assert tr.advise(0.01, 0.4, True)[0] == "none"
    tr.set_physics_shift_alarm(True, caution=True)
    kind, reason = tr.advise(0.01, 0.4, True)
    assert kind == "slow_down" and "physics" in reason and "shift alarm" in reason
    assert tr.advise(0.2, 0.4, True)[0] == "evade"  # a hazard ahead still comes first
    tr.set_physics_shift_alarm(False, caution=True)  # the alarm clears: so does the caution
    assert tr.advise(0.01, 0.4, True)[0] == "none"
