"""Online calibration: ACI intervals that follow the residuals, and a shift alarm (both MAPIE)."""

import math

import numpy as np
import pytest

from travmap.adhesion.online import OnlineCalibration, PredictedValue


def _stream(rng, n, sigma):
    p = rng.uniform(0.1, 0.6, n)
    return p, p + rng.normal(0.0, sigma, n)


def _coverage(calibration, predicted, measured):
    hits = []
    for p, y in zip(predicted, measured, strict=True):
        lo, hi = calibration.interval(np.array([p]))
        hits.append(lo[0] <= y <= hi[0])
        calibration.observe(p, y)
    return float(np.mean(hits))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_intervals_cover_at_the_level_and_widen_after_a_shift(seed):
    rng = np.random.default_rng(seed)
    c = OnlineCalibration(confidence_level=0.9, gamma=0.01, warmup_pairs=40)
    for p, y in zip(*_stream(rng, 40, 0.03), strict=True):
        assert c.interval(np.array([p])) is None  # the model's own intervals until warm
        c.observe(p, y)
    steady = _coverage(c, *_stream(rng, 300, 0.03))
    width_before = c.state().half_width
    assert 0.84 <= steady <= 0.96
    assert width_before == pytest.approx(1.645 * 0.03, rel=0.35)
    assert c.state().shift_alarm is False
    _coverage(c, *_stream(rng, 150, 0.12))  # the wall changes: residuals four times larger
    after = _coverage(c, *_stream(rng, 300, 0.12))
    assert 0.84 <= after <= 0.96
    assert c.state().half_width > 2.5 * width_before
    assert c.state().shift_alarm is True


def test_pairs_without_a_prediction_are_ignored():
    c = OnlineCalibration(warmup_pairs=10)
    c.observe(math.nan, 0.3)
    c.observe(0.3, math.inf)
    assert c.pairs == 0
    assert c.state().as_dict()["aci_half_width"] is None


def test_a_warm_up_too_short_for_the_level_is_refused():
    with pytest.raises(ValueError, match="warmup_pairs"):
        OnlineCalibration(confidence_level=0.95, warmup_pairs=10)


def test_the_identity_regressor_returns_the_predictions_it_is_given():
    X = np.array([[0.1], [0.7]])
    np.testing.assert_array_equal(PredictedValue().fit(X).predict(X), [0.1, 0.7])


def _scaled_stream(rng, n, noise):
    """Predictions with their own scale and measurements off by scale * N(0, noise)."""
    p, scale = rng.uniform(0.1, 0.6, n), rng.uniform(0.01, 0.2, n)
    return p, p + noise * scale * rng.normal(size=n), scale


@pytest.mark.parametrize("seed", [0, 1])
def test_a_normalised_score_with_a_prior_is_warm_at_once_and_scales_with_the_predictor(seed):
    rng = np.random.default_rng(seed)
    c = OnlineCalibration(normalised=True, prior=_scaled_stream(rng, 400, 1.0), warmup_pairs=30)
    assert c.pairs == 0  # the prior's pairs are not this wall's
    lo, hi = c.interval(np.array([0.5, 0.5]), np.array([0.01, 0.1]))
    q = (hi - lo) / 2 / np.array([0.01, 0.1])
    np.testing.assert_allclose(q, 1.645, rtol=0.15)  # 90 % of |N(0, 1)|, at either scale
    hits = []
    for p, y, s in zip(*_scaled_stream(rng, 300, 1.0), strict=True):
        lo, hi = c.interval(np.array([p]), s)
        hits.append(lo[0] <= y <= hi[0])
        c.observe(p, y, s)
    assert 0.84 <= np.mean(hits) <= 0.96
    # a wall where the predictor is three times too sure: its pairs replace the prior's
    for p, y, s in zip(*_scaled_stream(rng, 500, 3.0), strict=True):
        c.observe(p, y, s)
    assert c.state().half_width == pytest.approx(3 * 1.645, rel=0.2)


def test_a_prior_too_small_for_the_level_is_refused():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="prior has 5 usable pairs"):
        OnlineCalibration(normalised=True, prior=_scaled_stream(rng, 5, 1.0))


def test_a_run_of_misses_gives_the_whole_range_then_recovers():
    """Once alpha_t falls below what the scores resolve, ACI's interval is the whole range
    (MAPIE 1.6 raised there instead); hits bring it back."""
    rng = np.random.default_rng(3)
    c = OnlineCalibration(warmup_pairs=40)
    for p, y in zip(*_stream(rng, 40, 0.01), strict=True):
        c.observe(p, y)
    whole = []
    for p in rng.uniform(0.1, 0.6, 30):
        c.observe(p, p + 0.5)  # the wall changes at once
        lo, hi = c.interval(np.array([0.3]))
        whole.append((lo[0], hi[0]) == (0.0, 1.0))
    assert sum(whole) >= 10
    for p, y in zip(*_stream(rng, 400, 0.01), strict=True):
        c.observe(p, y)
    assert c.state().half_width < 0.05


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_with_a_prior_the_shift_alarm_is_one_sided_risk_monitoring(seed):
    """With a prior the alarm watches how often this wall's pairs miss the prior's interval:
    pairs like the prior's raise nothing over 200 pairs, residuals four times larger raise it
    within 100, residuals six times smaller (a wall the predictor knows better) never."""
    rng = np.random.default_rng(seed)
    prior = _stream(rng, 800, 0.03)
    alarms = {}
    for name, sigma, n in (("alike", 0.03, 200), ("larger", 0.12, 100), ("smaller", 0.005, 200)):
        c = OnlineCalibration(confidence_level=0.9, warmup_pairs=40, prior=prior)
        raised = []  # the alarm, every 10 pairs
        for k, (p, y) in enumerate(zip(*_stream(rng, n, sigma), strict=True)):
            c.observe(p, y)
            if k % 10 == 9:
                raised.append(c.state().shift_alarm)
        state = c.state()
        assert math.isnan(state.martingale) and state.as_dict()["shift_martingale"] is None
        assert 0.1 < state.miss_rate_threshold < 0.25  # the prior's ~10 % misses, bounded
        alarms[name] = (any(raised), state.shift_alarm)
    assert alarms == {"alike": (False, False), "larger": (True, True),
                      "smaller": (False, False)}  # fmt: skip
