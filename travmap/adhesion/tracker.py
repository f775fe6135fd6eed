"""The live adhesion state: a Kalman filter on S_A and a discrete Bayes filter on the classes.

State: S_A under the robot's seal, in [0, 1]. Each step (time t, s):

1. predict: random walk, variance grows by ``process_noise_per_s * dt``;
2. prior: the map's prediction for the region now under the seal, S_A_map with
   sigma_map from its conformal interval, fused as a pseudo-measurement (the
   map knows the surface before the seal does);
3. update: the on-board measurement (pressures and load cells -> S_A, eq. 1)
   with ``measurement_noise``.

Why a linear Kalman filter (filterpy ``KalmanFilter``) and not a UKF: both the
motion model (random walk) and the measurement (S_A measured directly) are
linear, so a UKF's sigma points would reproduce the Kalman filter exactly; the
only non-linearity is the clip to [0, 1], which we apply to the estimate after
each update (a truncated Gaussian's mode). The class filter
(filterpy.discrete_bayes) carries P(safe, risky, drop-off) with a sticky
transition and a likelihood from the same measurement.

Advisories look at the grid AHEAD along the planned path (``lookahead_m``):
STOP when the largest P(drop-off) there exceeds ``stop_p_dropoff`` (the
mission then evades: it skips the rest of that path segment), SLOW_DOWN when
the predicted S_A ahead, or the tracked S_A under the seal, exceeds
``slow_down_s_a``, or when the path ahead is not known (unknown is never safe).
STOP when the tracked state under the seal is drop-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.discrete_bayes import normalize
from filterpy.discrete_bayes import predict as bayes_predict
from filterpy.discrete_bayes import update as bayes_update
from filterpy.kalman import KalmanFilter
from scipy.special import ndtr

from travmap.adhesion.advisory import AdvisoryKind
from travmap.adhesion.latent import LatentEstimate
from travmap.adhesion.online import CalibrationState


@dataclass(frozen=True)
class TrackerState:
    """The tracked state at one time: S_A estimate and sigma, class probabilities, advisory."""

    time_s: float
    s_a: float
    sigma: float
    p_classes: tuple[float, float, float]
    measured_s_a: float | None
    prior_s_a: float | None
    advisory: AdvisoryKind
    reason: str
    latent: LatentEstimate | None = None  # the wall's Sq_sub as the seal has felt it
    calibration: CalibrationState | None = None  # online intervals and the shift alarm

    def as_dict(self) -> dict:
        return {
            **(self.latent.as_dict() if self.latent is not None else {}),
            **(self.calibration.as_dict() if self.calibration is not None else {}),
            "time_s": self.time_s,
            "s_a": self.s_a,
            "sigma": self.sigma,
            "p_safe": self.p_classes[0],
            "p_risky": self.p_classes[1],
            "p_dropoff": self.p_classes[2],
            "measured_s_a": self.measured_s_a,
            "prior_s_a": self.prior_s_a,
            "advisory": self.advisory,
            "reason": self.reason,
        }


class AdhesionTracker:
    """Filters S_A under the seal and issues advisories from the grid ahead.

    ``tracker``: :class:`travmap.config.TrackerConfig`; ``safe_max`` and
    ``dropoff_above``: the class thresholds of S_A (``dropoff_above`` inf: no S_A is a
    drop-off, where gravity alone holds the robot).
    """

    def __init__(self, tracker, safe_max: float = 0.25, dropoff_above: float = 0.99):
        self.config = tracker
        self.safe_max = safe_max
        self.dropoff_above = dropoff_above
        kf = KalmanFilter(dim_x=1, dim_z=1)
        kf.x = np.array([[0.5]])
        kf.P = np.array([[0.25]])  # know nothing: sigma 0.5 over [0, 1]
        kf.F = np.array([[1.0]])
        kf.H = np.array([[1.0]])
        kf.R = np.array([[tracker.measurement_noise**2]])
        self.kf = kf
        self.belief = np.array([1 / 3, 1 / 3, 1 / 3])
        self.time_s: float | None = None
        self.last_measured: float | None = None
        self.last_prior: float | None = None
        self.advisory = AdvisoryKind.NONE
        self.reason = ""
        self.latent: LatentEstimate | None = None
        self.calibration: CalibrationState | None = None
        self.shift_caution = False
        self.physics_shift_caution = False

    # --------------------------------------------------------------- filter

    def set_calibration(self, state: CalibrationState, caution: bool) -> None:
        """The online calibration's state; ``caution``: slow down while its shift alarm is up."""
        self.calibration = state
        self.shift_caution = caution and state.shift_alarm

    def set_physics_shift_alarm(self, alarm: bool, caution: bool) -> None:
        """The physics' own calibration (the latent stage's): ``caution``: slow down while its
        shift alarm (``alarm``) is up, as for the map model's."""
        self.physics_shift_caution = caution and alarm

    def set_latent(self, estimate: LatentEstimate) -> None:
        """The latest estimate of the wall's latent roughness (part of the tracked state)."""
        self.latent = estimate

    def predict(self, time_s: float) -> None:
        dt = 0.0 if self.time_s is None else max(time_s - self.time_s, 0.0)
        self.time_s = time_s
        self.kf.Q = np.array([[self.config.process_noise_per_s * dt]])
        self.kf.predict()
        self.belief = bayes_predict(self.belief, 0, self._transition(dt))

    def _transition(self, dt: float) -> np.ndarray:
        stay = math.exp(-dt / 2.0)  # classes persist over about two seconds
        leave = (1.0 - stay) / 2.0
        return np.array([leave, stay, leave])

    def apply_prior(self, s_a_map: float, sigma_map: float) -> None:
        """The map's prediction for the region under the seal (NaN: unknown, ignored)."""
        if not (math.isfinite(s_a_map) and math.isfinite(sigma_map)):
            return
        self.last_prior = float(s_a_map)
        self.kf.update(np.array([[s_a_map]]), R=np.array([[max(sigma_map, 1e-3) ** 2]]))
        self._clip()

    def apply_measurement(self, s_a_measured: float) -> None:
        """The on-board S_A (eq. 1 from pressures and load cells)."""
        if not math.isfinite(s_a_measured):
            return
        self.last_measured = float(s_a_measured)
        self.kf.update(np.array([[s_a_measured]]))
        self._clip()
        self.belief = bayes_update(self._likelihood(s_a_measured), self.belief)

    def _likelihood(self, z: float) -> np.ndarray:
        """P(z | class): the measurement noise around each class's S_A range."""
        sigma = self.config.measurement_noise
        lo = np.array([-np.inf, self.safe_max, self.dropoff_above])
        hi = np.array([self.safe_max, self.dropoff_above, np.inf])
        # the standard normal's cdf (ndtr, what scipy.stats.norm.cdf evaluates), per class range
        lik = ndtr((hi - z) / sigma) - ndtr((lo - z) / sigma)
        return normalize(np.maximum(lik, 1e-9))

    def _clip(self) -> None:
        self.kf.x[0, 0] = float(np.clip(self.kf.x[0, 0], 0.0, 1.0))

    # --------------------------------------------------------------- advisories

    def advise(
        self, p_dropoff_ahead: float, s_a_ahead: float, known_ahead: bool
    ) -> tuple[AdvisoryKind, str]:
        """Pick the advisory from the grid ahead (largest P(drop-off) and S_A along the lookahead,
        whether all of it is mapped) and the tracked state; returns (kind, reason)."""
        c = self.config
        s_here = float(self.kf.x[0, 0])
        # What the seal feels comes first: with the robot in the drop-off state, driving anywhere
        # (a detour included) loads the seal more than holding still does.
        if self.belief[2] > c.stop_p_dropoff and s_here > self.dropoff_above:
            kind, reason = (
                AdvisoryKind.STOP,
                f"drop-off state under the seal (P {self.belief[2]:.2f})",
            )
        elif math.isfinite(p_dropoff_ahead) and p_dropoff_ahead > c.stop_p_dropoff:
            kind, reason = (
                AdvisoryKind.EVADE,
                f"P(drop-off) ahead {p_dropoff_ahead:.2f} > {c.stop_p_dropoff}",
            )
        elif not known_ahead:
            kind, reason = AdvisoryKind.SLOW_DOWN, "the path ahead is not mapped yet"
        elif self.shift_caution or self.physics_shift_caution:
            whose = "map's" if self.shift_caution else "physics'"
            kind, reason = (
                AdvisoryKind.SLOW_DOWN,
                f"the {whose} predictions have drifted from what the seal measures (shift alarm)",
            )
        elif math.isfinite(s_a_ahead) and s_a_ahead > c.slow_down_s_a:
            kind, reason = (
                AdvisoryKind.SLOW_DOWN,
                f"predicted S_A ahead {s_a_ahead:.2f} > {c.slow_down_s_a}",
            )
        elif s_here > c.slow_down_s_a and self.belief[1] + self.belief[2] > c.slow_down_p_risky:
            kind, reason = AdvisoryKind.SLOW_DOWN, f"tracked S_A {s_here:.2f} under the seal"
        else:
            kind, reason = AdvisoryKind.NONE, ""
        self.advisory, self.reason = kind, reason
        return kind, reason

    def state(self) -> TrackerState:
        return TrackerState(
            time_s=float(self.time_s or 0.0),
            s_a=float(self.kf.x[0, 0]),
            sigma=float(math.sqrt(self.kf.P[0, 0])),
            p_classes=tuple(float(p) for p in self.belief),
            measured_s_a=self.last_measured,
            prior_s_a=self.last_prior,
            advisory=self.advisory,
            reason=self.reason,
            latent=self.latent,
            calibration=self.calibration,
        )
