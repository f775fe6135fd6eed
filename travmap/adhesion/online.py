"""Calibration that follows the wall: intervals adapted online from the residuals the robot
measures, and an alarm when those residuals stop looking like the ones before.

The map predicts S_A for a cell before the robot gets there; when its seal is over that cell,
the robot measures S_A. Each (predicted, measured) pair is a residual the model had not seen.

- Intervals: MAPIE's adaptive conformal inference (``TimeSeriesRegressor(method="aci")``,
  Gibbs and Candes 2021) on those pairs: after ``warmup_pairs`` pairs it is fitted on them;
  every further pair adapts alpha_t (``adapt_conformal_inference``: wider after a miss,
  narrower after a hit, step ``gamma``) and replaces the oldest conformity score (``update``).
  The interval of a prediction p is then p -/+ the ACI half-width.
- Shift alarm: MAPIE's ``OnlineMartingaleTest`` (a jumper test martingale on conformal
  p-values of the same scores); it rejects exchangeability at ``alarm_level`` once the
  residuals drift (a wall unlike the training walls, or one that changes), and the alarm
  stays raised (a stopping rule), as MAPIE defines it. With a ``prior`` the alarm is MAPIE's
  ``RiskMonitoring`` instead: one-sided, it is raised when this wall's latest
  ``alarm_window_pairs`` pairs miss the prior's interval (its score quantile at the level)
  more often than the prior's did, beyond chance at ``alarm_level`` (a harmful shift;
  residuals smaller than the prior's are none), and clears when they no longer do.

The point prediction is the map's own; the estimator handed to MAPIE is the identity on a
one-column X = [predicted S_A], so MAPIE does all the conformal arithmetic.

Two options for a predictor that says how sure it is and was tried on other walls first:

- ``normalised``: the conformity score is the residual over the predictor's own scale (MAPIE's
  ``ResidualNormalisedScore`` with that scale as a prefit residual estimator, X = [predicted,
  scale]), so the interval is p -/+ q_t * scale: narrow where the predictor is sure, wide where
  it is not.
- ``prior``: (predicted, measured[, scale]) pairs from other walls that ACI is fitted on at once
  (warm from the first metre); each pair of this wall adapts alpha_t and replaces the oldest
  conformity score, so after as many pairs as the prior held the scores are this wall's alone.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin


class PredictedValue(RegressorMixin, BaseEstimator):
    """The identity regressor: X is (N, C) of values already computed; returns column
    ``column`` (the predictions, or the predictor's scale for a normalised score)."""

    def __init__(self, column: int = 0):
        self.column = column

    def fit(self, X, y=None):
        self.n_features_in_ = np.asarray(X).reshape(len(X), -1).shape[1]
        return self

    def predict(self, X):
        return np.asarray(X, dtype=float).reshape(len(X), -1)[:, self.column]


@functools.cache
def _unbounded_aci():
    """The ACI class (built on first use: MAPIE takes seconds to import)."""
    from mapie.regression import TimeSeriesRegressor

    class UnboundedACI(TimeSeriesRegressor):
        """MAPIE's TimeSeriesRegressor with ``allow_infinite_bounds`` honoured where a symmetric
        score's quantile level passes 1 (alpha_t below 1 / (n + 1) after a run of misses):
        MAPIE 1.6 raises there, also inside its own ``adapt_conformal_inference``, which asks
        for infinite bounds. The interval is then the whole line, as ACI defines it."""

        def predict(self, X, *args, allow_infinite_bounds: bool = False, **kwargs):
            try:
                return super().predict(
                    X, *args, allow_infinite_bounds=allow_infinite_bounds, **kwargs
                )
            except ValueError as exc:
                if (
                    not allow_infinite_bounds
                    or "confidence_level" not in kwargs
                    or "too low to reach" not in str(exc)
                ):
                    raise
            point = super().predict(X)
            levels = np.atleast_1d(kwargs["confidence_level"])
            bounds = np.empty((len(point), 2, len(levels)))
            bounds[:, 0, :], bounds[:, 1, :] = -np.inf, np.inf
            return point, bounds

    return UnboundedACI


def pairs_needed(confidence_level: float) -> int:
    """The fewest (predicted, measured) pairs a split-conformal interval at
    ``confidence_level`` can be calibrated on: 1 / (1 - level)."""
    if not 0 < confidence_level < 1:
        raise ValueError(f"confidence_level must lie in (0, 1), got {confidence_level}")
    return math.ceil(1 / (1 - confidence_level) - 1e-9)


def prior_arrays(prior: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(predicted, measured, scale) (N,) of a prior of (predicted, measured[, scale]) pairs
    (scale 1 when it has none)."""
    predicted, measured = (np.asarray(v, dtype=float).ravel() for v in prior[:2])
    scale = np.asarray(prior[2], float).ravel() if len(prior) > 2 else np.ones_like(predicted)
    return predicted, measured, scale


def usable_prior_pairs(prior: tuple) -> np.ndarray:
    """(N,) the pairs of a prior a calibration can use: finite, with a scale > 0."""
    return _usable(*prior_arrays(prior))


def _usable(predicted: np.ndarray, measured: np.ndarray, scale: np.ndarray) -> np.ndarray:
    return np.isfinite(predicted) & np.isfinite(measured) & np.isfinite(scale) & (scale > 0)


@dataclass(frozen=True)
class CalibrationState:
    """Online calibration now: pairs seen, alpha_t of ACI, the interval half-width (NaN before
    the warm-up), the martingale and whether the shift alarm is raised."""

    pairs: int
    alpha_t: float
    half_width: float
    martingale: float  # NaN with a prior (the alarm is then RiskMonitoring's)
    shift_alarm: bool
    # with a prior: the lower confidence bound of this wall's miss rate of the prior's interval
    # and the threshold it raises the alarm above (NaN without a prior, or before a pair)
    miss_rate_lower_bound: float = math.nan
    miss_rate_threshold: float = math.nan

    def as_dict(self) -> dict:
        def value(v: float):
            return None if math.isnan(v) else v

        out = {
            "calibration_pairs": self.pairs,
            "aci_alpha_t": self.alpha_t,
            "aci_half_width": value(self.half_width),
            "shift_martingale": value(self.martingale),
            "shift_alarm": self.shift_alarm,
        }
        if not math.isnan(self.miss_rate_threshold):  # the alarm watches a prior's interval
            out["miss_rate_lower_bound"] = value(self.miss_rate_lower_bound)
            out["miss_rate_threshold"] = self.miss_rate_threshold
        return out


class OnlineCalibration:
    """ACI intervals and a martingale shift alarm over (predicted, measured) S_A pairs."""

    def __init__(
        self,
        confidence_level: float = 0.9,
        gamma: float = 0.01,
        warmup_pairs: int = 40,
        alarm_level: float = 0.01,
        alarm_burn_in: int = 40,
        random_state: int = 0,
        normalised: bool = False,
        prior: tuple | None = None,
        alarm_window_pairs: int = 100,
    ):
        needed = pairs_needed(confidence_level)
        if warmup_pairs < needed:
            raise ValueError(
                f"warmup_pairs ({warmup_pairs}) cannot calibrate a {confidence_level:.0%} interval: "
                f"it needs at least {needed}"
            )
        self.confidence_level = float(confidence_level)
        self.gamma = float(gamma)
        self.warmup_pairs = int(warmup_pairs)
        self.normalised = bool(normalised)
        self.alarm_level = float(alarm_level)
        self.alarm_window_pairs = int(alarm_window_pairs)
        self._hits: list[int] = []  # with a prior: this wall's latest pairs, inside its interval
        self._pairs = 0
        # with a prior: the shift alarm is MAPIE's RiskMonitoring of how often this wall's
        # scores exceed the prior's quantile (``_reference_quantile``) at the level
        self._risk = None
        self._reference_quantile = math.nan
        self._watched_at = 0  # the pair count self._risk was computed at
        # the warm-up's pairs, until ACI is fitted on them; ACI's X: [predicted] or
        # [predicted, scale]
        self._warmup_rows: list[list[float]] = []
        self._warmup_measured: list[float] = []
        self._aci = None
        self._half_width = math.nan
        self._monitor = None  # without a prior: MAPIE's martingale test
        if prior is not None:
            self._fit_prior(prior, needed)
        else:
            from mapie.exchangeability_testing.martingales import OnlineMartingaleTest
            from mapie.regression import SplitConformalRegressor

            self._monitor = OnlineMartingaleTest(
                SplitConformalRegressor(PredictedValue().fit(np.zeros((1, 1))), prefit=True),
                task="regression",
                test_level=alarm_level,
                warn=False,
                burn_in=alarm_burn_in,
                random_state=random_state,
            )

    def _fit_prior(self, prior: tuple, needed: int) -> None:
        predicted, measured, scale = prior_arrays(prior)
        ok = _usable(predicted, measured, scale)
        if ok.sum() < needed:
            raise ValueError(
                f"the prior has {int(ok.sum())} usable pairs; a {self.confidence_level:.0%} "
                f"interval needs at least {needed}"
            )
        X = self._x(predicted[ok], scale[ok])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._aci = self._make_aci(X)
            self._aci.fit(X, measured[ok])
            self._half_width = self._aci_half_width()
        self._risk_monitor(self._scores(predicted[ok], measured[ok], scale[ok]))

    def _scores(self, predicted, measured, scale) -> np.ndarray:
        """The conformity scores of pairs: |measured - predicted|, over ``scale`` when
        ``normalised``."""
        residual = np.abs(np.asarray(measured, float) - np.asarray(predicted, float))
        return residual / np.asarray(scale, float) if self.normalised else residual

    def _risk_monitor(self, prior_scores: np.ndarray) -> None:
        """The one-sided shift alarm of a calibration with a prior: ACI's quantile of the prior's
        scores at the level (its half-width once fitted on them) sets the reference interval,
        and the prior's scores its miss rate (about 1 - level);
        RiskMonitoring then bounds this wall's miss rate from below as its pairs come and raises
        the alarm once that bound passes the reference's upper bound (a harmful shift,
        Podkopaev and Ramdas 2022). Residuals smaller than the prior's raise nothing."""
        from mapie.exchangeability_testing import RiskMonitoring

        # the prior's interval before any adaptation: ACI's own quantile of its scores
        self._reference_quantile = self._half_width
        hits = (prior_scores <= self._reference_quantile).astype(int)
        self._risk = RiskMonitoring("accuracy", test_level=self.alarm_level, warn=False)
        self._risk.compute_threshold(np.ones(len(hits), dtype=int), hits)

    def _watched(self):
        """RiskMonitoring over the latest ``alarm_window_pairs`` pairs of this wall, computed
        when asked (:meth:`state`) and kept until the next pair. MAPIE recomputes its bound over
        the whole online history at every update; over a window the cost per pair stays
        bounded on a long mission, and the alarm describes the wall the robot is on now (it
        clears when the misses do)."""
        from mapie.exchangeability_testing import RiskMonitoring

        if self._watched_at != self._pairs:
            monitor = RiskMonitoring(
                "accuracy", test_level=self.alarm_level, threshold=self._risk.threshold, warn=False
            )
            if self._hits:
                monitor.update(np.ones(len(self._hits), dtype=int), np.array(self._hits))
            self._risk, self._watched_at = monitor, self._pairs
        return self._risk

    def _x(self, predicted, scale) -> np.ndarray:
        predicted = np.atleast_1d(np.asarray(predicted, dtype=float))
        if not self.normalised:
            return predicted[:, None]
        scale = np.broadcast_to(np.asarray(scale, dtype=float), predicted.shape)
        return np.column_stack([predicted, scale])

    def _make_aci(self, X: np.ndarray):
        from mapie.conformity_scores import ResidualNormalisedScore

        score = (
            ResidualNormalisedScore(
                residual_estimator=PredictedValue(column=1).fit(X), prefit=True, split_size=None
            )
            if self.normalised
            else None
        )
        return _unbounded_aci()(
            PredictedValue().fit(X), method="aci", cv="prefit", conformity_score=score
        )

    @property
    def pairs(self) -> int:
        """Pairs of this wall observed (the prior's not counted)."""
        return self._pairs

    def observe(self, predicted_s_a: float, measured_s_a: float, scale: float = 1.0) -> None:
        """One residual: the map predicted ``predicted_s_a`` (with its own ``scale``, used when
        ``normalised``) where the seal measured ``measured_s_a``. Non-finite values and a scale
        <= 0 are ignored."""
        if not (math.isfinite(predicted_s_a) and math.isfinite(measured_s_a)):
            return
        if self.normalised and not (math.isfinite(scale) and scale > 0):
            return
        X, y = self._x(predicted_s_a, scale), np.array([measured_s_a])
        self._pairs += 1
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # MAPIE warns on every update() about its API
            if self._risk is not None:
                hit = self._scores(predicted_s_a, measured_s_a, scale) <= self._reference_quantile
                self._hits = [*self._hits[-(self.alarm_window_pairs - 1) :], int(hit)]
            else:
                self._monitor.update(X[:, :1], y)
            if self._aci is None:
                self._warmup_rows.append(list(X[0]))
                self._warmup_measured.append(float(measured_s_a))
                if self._pairs >= self.warmup_pairs:
                    self._fit_aci()
            else:
                self._aci.adapt_conformal_inference(
                    X, y, gamma=self.gamma, confidence_level=self.confidence_level
                )
                self._aci.update(X, y)
            if self._aci is not None:
                self._half_width = self._aci_half_width()

    def _fit_aci(self) -> None:
        X, y = np.asarray(self._warmup_rows), np.asarray(self._warmup_measured)
        self._aci = self._make_aci(X)
        self._aci.fit(X, y)
        self._warmup_rows, self._warmup_measured = [], []  # ACI holds its scores from here

    def _aci_half_width(self) -> float:
        """The half-width at a scale of 1 (for a normalised score: the quantile q_t); infinite
        once alpha_t is below what the scores can resolve (ACI's answer to a run of misses)."""
        _, bounds = self._aci.predict(
            self._x(0.5, 1.0), confidence_level=self.confidence_level, allow_infinite_bounds=True
        )
        return float((bounds[0, 1, 0] - bounds[0, 0, 0]) / 2)

    def interval(
        self, predicted_s_a: np.ndarray, scale: np.ndarray | float = 1.0
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """[lo, hi] of predictions (N,) clipped to [0, 1] (``scale`` (N,) or scalar: the
        predictor's own, when ``normalised``); None before the warm-up."""
        if math.isnan(self._half_width):
            return None
        p = np.asarray(predicted_s_a, dtype=float)
        h = self._half_width if math.isfinite(self._half_width) else math.inf
        if self.normalised:
            h = h * np.asarray(scale, dtype=float)
        h = np.minimum(h, 1.0)
        return np.clip(p - h, 0.0, 1.0), np.clip(p + h, 0.0, 1.0)

    def state(self) -> CalibrationState:
        alpha = (
            float(next(iter(self._aci.current_alpha.values())))
            if self._aci is not None and getattr(self._aci, "current_alpha", None)
            else 1.0 - self.confidence_level
        )
        if self._risk is not None:
            risk = self._watched()
            bound = risk.online_risk_lower_bound_latest
            watched = {
                "martingale": math.nan,
                "shift_alarm": bound is not None and risk.harmful_shift_detected,
                "miss_rate_lower_bound": math.nan if bound is None else float(bound),
                "miss_rate_threshold": float(risk.threshold),
            }
        else:
            watched = {
                "martingale": float(self._monitor.current_martingale_value),
                "shift_alarm": self._monitor.is_exchangeable is False,
            }
        return CalibrationState(
            pairs=self._pairs, alpha_t=alpha, half_width=self._half_width, **watched
        )


def online_calibration(
    config, normalised: bool = False, prior: tuple | None = None
) -> OnlineCalibration | None:
    """The online calibration of the ``calibration`` section at ``model.confidence_level``
    (``normalised`` and ``prior``: see :class:`OnlineCalibration`); None when it is off."""
    c = config.calibration
    if not c.enabled:
        return None
    return OnlineCalibration(
        confidence_level=config.model.confidence_level,
        gamma=c.gamma,
        warmup_pairs=c.warmup_pairs,
        alarm_level=c.alarm_level,
        alarm_burn_in=c.alarm_burn_in,
        alarm_window_pairs=c.alarm_window_pairs,
        normalised=normalised,
        prior=prior,
    )
