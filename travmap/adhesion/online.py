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
  stays raised (a stopping rule), as MAPIE defines it.

The point prediction is the map's own; the estimator handed to MAPIE is the identity on a
one-column X = [predicted S_A], so MAPIE does all the conformal arithmetic.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin


class PredictedValue(RegressorMixin, BaseEstimator):
    """The identity regressor: X is (N, 1) of predictions already made; returns them."""

    def fit(self, X, y=None):
        self.n_features_in_ = np.asarray(X).reshape(len(X), -1).shape[1]
        return self

    def predict(self, X):
        return np.asarray(X, dtype=float).reshape(len(X), -1)[:, 0]


@dataclass(frozen=True)
class CalibrationState:
    """Online calibration now: pairs seen, alpha_t of ACI, the interval half-width (NaN before
    the warm-up), the martingale and whether the shift alarm is raised."""

    pairs: int
    alpha_t: float
    half_width: float
    martingale: float
    shift_alarm: bool

    def as_dict(self) -> dict:
        return {
            "calibration_pairs": self.pairs,
            "aci_alpha_t": self.alpha_t,
            "aci_half_width": None if math.isnan(self.half_width) else self.half_width,
            "shift_martingale": self.martingale,
            "shift_alarm": self.shift_alarm,
        }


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
    ):
        if not 0 < confidence_level < 1:
            raise ValueError(f"confidence_level must lie in (0, 1), got {confidence_level}")
        needed = math.ceil(1 / (1 - confidence_level) - 1e-9)
        if warmup_pairs < needed:
            raise ValueError(
                f"warmup_pairs ({warmup_pairs}) cannot calibrate a {confidence_level:.0%} interval: "
                f"it needs at least {needed}"
            )
        self.confidence_level = float(confidence_level)
        self.gamma = float(gamma)
        self.warmup_pairs = int(warmup_pairs)
        self._pairs: list[tuple[float, float]] = []
        self._aci = None
        self._half_width = math.nan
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

    @property
    def pairs(self) -> int:
        return len(self._pairs)

    def observe(self, predicted_s_a: float, measured_s_a: float) -> None:
        """One residual: the map predicted ``predicted_s_a`` where the seal measured
        ``measured_s_a``. Non-finite values are ignored."""
        if not (math.isfinite(predicted_s_a) and math.isfinite(measured_s_a)):
            return
        self._pairs.append((float(predicted_s_a), float(measured_s_a)))
        X, y = np.array([[predicted_s_a]]), np.array([measured_s_a])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # MAPIE warns on every update() about its API
            self._monitor.update(X, y)
            if self._aci is None:
                if len(self._pairs) >= self.warmup_pairs:
                    self._fit_aci()
            else:
                self._aci.adapt_conformal_inference(
                    X, y, gamma=self.gamma, confidence_level=self.confidence_level
                )
                self._aci.update(X, y)
            if self._aci is not None:
                self._half_width = self._aci_half_width()

    def _fit_aci(self) -> None:
        from mapie.regression import TimeSeriesRegressor

        pairs = np.asarray(self._pairs)
        aci = TimeSeriesRegressor(PredictedValue().fit(pairs[:, :1]), method="aci", cv="prefit")
        aci.fit(pairs[:, :1], pairs[:, 1])
        self._aci = aci

    def _aci_half_width(self) -> float:
        _, bounds = self._aci.predict(
            np.array([[0.5]]), confidence_level=self.confidence_level, allow_infinite_bounds=True
        )
        return float((bounds[0, 1, 0] - bounds[0, 0, 0]) / 2)

    def interval(self, predicted_s_a: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """[lo, hi] of predictions (N,) clipped to [0, 1]; None before the warm-up."""
        if math.isnan(self._half_width):
            return None
        p = np.asarray(predicted_s_a, dtype=float)
        h = self._half_width if math.isfinite(self._half_width) else 1.0
        return np.clip(p - h, 0.0, 1.0), np.clip(p + h, 0.0, 1.0)

    def state(self) -> CalibrationState:
        alpha = (
            float(next(iter(self._aci.current_alpha.values())))
            if self._aci is not None and getattr(self._aci, "current_alpha", None)
            else 1.0 - self.confidence_level
        )
        return CalibrationState(
            pairs=len(self._pairs),
            alpha_t=alpha,
            half_width=self._half_width,
            martingale=float(self._monitor.current_martingale_value),
            shift_alarm=self._monitor.is_exchangeable is False,
        )
