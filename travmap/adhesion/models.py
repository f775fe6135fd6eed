"""Adhesion models: the paper's regressors and classifiers, a fast SVR, conformal calibration, files.

Inputs X are (N, F) feature rows in the order of the model's ``feature_names``
(the 13 ISO 25178-2 ring parameters in SI units, then slope_deg and
inclination_deg); targets are S_A in [0, 1] or its class (0 safe, 1 risky,
2 drop-off). Everything follows scikit-learn's estimator API: parameters in
``__init__``, learned state in attributes ending in ``_``, fit/predict.

- :func:`make_regressor` / :func:`make_classifier`: the paper's models by name
  (third-order polynomial regression, CART depth 5, SVR with grid search over
  grouped k-fold cross-validation, the decision-tree and SVC classifiers).
- :class:`FastKernelRegressor`: the SVR distilled onto a Nystroem kernel map
  and a ridge readout, 40,000 cells in a few milliseconds instead of seconds.
- :class:`AdhesionPredictor`: a regressor with split-conformal intervals from
  MAPIE (residual-normalised scores, so intervals widen where the model is
  unsure), P(drop-off) from the conformal distribution, and the three classes.
- :func:`save_model` / :func:`load_model`: skops files (never pickle) whose
  loading refuses every type outside a fixed allowlist.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin, TransformerMixin, clone
from sklearn.linear_model import LinearRegression, Ridge
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from travmap.adhesion.score import AdhesionClass, classify, scale_score
from travmap.errors import TravmapError

MODEL_FORMAT = "travmap.adhesion-model"
MODEL_VERSION = 1
REGRESSOR_NAMES = ("linear_poly3", "tree", "svr", "svr_fast")
CLASSIFIER_NAMES = ("tree_classifier", "svc")


# ----------------------------------------------------------------------------- preprocessing


class SignedLog(TransformerMixin, BaseEstimator):
    """x -> sign(x) log1p(|x| / s_j), s_j the median |x_j| of the training data.

    The ring parameters span decades (heights from 1e-5 to 1e-2 m, Sku from 1.5
    to 100); this tames their tails before scaling without losing order or sign.
    """

    def fit(self, X, y=None):
        X = np.asarray(X, dtype=float)
        scale = np.nanmedian(np.abs(X), axis=0)
        self.scale_ = np.where(scale > 1e-200, scale, 1.0)
        self.n_features_in_ = X.shape[1]
        return self

    def transform(self, X):
        check_is_fitted(self, "scale_")
        X = np.asarray(X, dtype=float)
        return np.sign(X) * np.log1p(np.abs(X) / self.scale_)


class PerFeaturePolynomial(TransformerMixin, BaseEstimator):
    """[x_j, x_j^2, ..., x_j^degree] of every feature, without cross terms (the paper's LR)."""

    def __init__(self, degree: int = 3):
        self.degree = degree

    def fit(self, X, y=None):
        if self.degree < 1:
            raise ValueError(f"degree must be >= 1, got {self.degree}")
        self.n_features_in_ = np.asarray(X).shape[1]
        return self

    def transform(self, X):
        check_is_fitted(self, "n_features_in_")
        X = np.asarray(X, dtype=float)
        return np.hstack([X**k for k in range(1, self.degree + 1)])


def _prep() -> list:
    return [("log", SignedLog()), ("scale", StandardScaler())]


# ----------------------------------------------------------------------------- the fast SVR


class FastKernelRegressor(RegressorMixin, BaseEstimator):
    """An RBF regressor distilled onto a Nystroem map: teacher -> n_components features -> ridge.

    fit(X, y) fits the teacher (a clone of ``teacher``, e.g. the grid-searched
    SVR pipeline) on (X, y), then a ridge readout on Nystroem features of the
    teacher's preprocessed inputs, trained to reproduce the teacher's
    predictions on X and on ``augment`` jittered copies of X (so it follows the
    teacher between training points too). Prediction costs one (N x
    n_components) kernel block instead of (N x support vectors) in libsvm.
    """

    def __init__(
        self,
        teacher=None,
        n_components: int = 200,
        alpha: float = 1e-5,
        augment: int = 6,
        jitter: float = 0.3,
        random_state: int = 0,
    ):
        self.teacher = teacher
        self.n_components = n_components
        self.alpha = alpha
        self.augment = augment
        self.jitter = jitter
        self.random_state = random_state

    def fit(self, X, y, groups=None):
        X = np.asarray(X, dtype=float)
        teacher = clone(self.teacher if self.teacher is not None else make_regressor("svr"))
        self.teacher_ = fit_with_groups(teacher, X, y, groups)
        return self.distill(X)

    def distill(self, X):
        """(Re)fit the Nystroem map and the ridge readout to the fitted teacher on X and jittered X."""
        from sklearn.kernel_approximation import Nystroem

        X = np.asarray(X, dtype=float)
        svr_pipe = (
            self.teacher_.best_estimator_
            if hasattr(self.teacher_, "best_estimator_")
            else self.teacher_
        )
        prep = Pipeline(svr_pipe.steps[:-1])
        svr = svr_pipe.steps[-1][1]
        gamma = float(svr._gamma if hasattr(svr, "_gamma") else svr.gamma)
        Z = prep.transform(X)
        rng = np.random.default_rng(self.random_state)
        Z_all = np.vstack(
            [Z] + [Z + rng.normal(0, self.jitter, Z.shape) for _ in range(self.augment)]
        )
        target = svr.predict(Z_all)
        n = min(self.n_components, len(Z))
        nystroem = Nystroem(
            kernel="rbf", gamma=gamma, n_components=n, random_state=self.random_state
        ).fit(Z)
        readout = Ridge(alpha=self.alpha).fit(nystroem.transform(Z_all), target)
        # Fold the Nystroem normalisation into the readout: y = K(z, centres) @ weights + b.
        self.centres_ = np.ascontiguousarray(nystroem.components_)
        self.weights_ = nystroem.normalization_.T @ readout.coef_
        self.intercept_ = float(readout.intercept_)
        self.gamma_ = gamma
        self.prep_ = prep
        self.n_features_in_ = X.shape[1]
        return self

    def predict(self, X, chunk_rows: int = 8192):
        check_is_fitted(self, "weights_")
        # float32 kernel block: twice the speed of float64, 1e-6 relative error (tested).
        Z = self.prep_.transform(np.asarray(X, dtype=float)).astype(np.float32)
        c = self.centres_.astype(np.float32)
        w = self.weights_.astype(np.float32)
        c_sq = np.einsum("ij,ij->i", c, c)
        g = np.float32(-self.gamma_)
        out = np.empty(len(Z))
        for start in range(0, len(Z), chunk_rows):
            z = Z[start : start + chunk_rows]
            d2 = z @ c.T
            d2 *= -2.0
            d2 += np.einsum("ij,ij->i", z, z)[:, None]
            d2 += c_sq[None, :]
            np.maximum(d2, 0.0, out=d2)
            d2 *= g
            np.exp(d2, out=d2)
            out[start : start + chunk_rows] = d2 @ w + self.intercept_
        return out


class TScaled(RegressorMixin, BaseEstimator):
    """The paper's eq. 4 applied to a regressor's output: predict T(S_A) = clip(4 S_A - 1.5, 0, 1).

    Compare its predictions with T(true S_A) (:func:`scale_score`).
    """

    def __init__(self, regressor=None):
        self.regressor = regressor

    def fit(self, X, y, groups=None):
        reg = clone(self.regressor if self.regressor is not None else make_regressor("svr"))
        self.regressor_ = fit_with_groups(reg, X, y, groups)
        self.n_features_in_ = np.asarray(X).shape[1]
        return self

    def predict(self, X):
        check_is_fitted(self, "regressor_")
        return scale_score(self.regressor_.predict(X))


def _accepts_groups(estimator) -> bool:
    return hasattr(estimator, "cv") or isinstance(estimator, FastKernelRegressor | TScaled)


# ----------------------------------------------------------------------------- the paper's models


SVR_GRID = {
    "svr__C": [1.0, 3.0, 10.0, 30.0],
    "svr__gamma": [0.02, 0.05, 0.1, 0.2],
    "svr__epsilon": [0.02],
}
SVC_GRID = {"svc__C": [1.0, 10.0, 100.0], "svc__gamma": [0.02, 0.05, 0.1, 0.2]}


def make_regressor(
    name: str, *, cv_folds: int = 5, n_jobs: int | None = None, random_state: int = 0
):
    """A fresh, unfitted regressor by name (see :data:`REGRESSOR_NAMES`).

    'svr' is a grid search (C bounded at 30: larger C only slowed the fits and
    overfit the normed training walls) over grouped k-fold cross-validation;
    pass ``groups`` (one id per run) to its fit so that no run is split
    between the folds. ``n_jobs`` runs the folds through joblib (a Dask
    cluster with ``joblib.parallel_backend('dask')``).
    """
    from sklearn.model_selection import GridSearchCV, GroupKFold
    from sklearn.svm import SVR
    from sklearn.tree import DecisionTreeRegressor

    if name == "linear_poly3":
        return Pipeline([*_prep(), ("poly", PerFeaturePolynomial(3)), ("lr", LinearRegression())])
    if name == "tree":
        return DecisionTreeRegressor(max_depth=5, random_state=random_state)
    if name == "svr":
        return GridSearchCV(
            Pipeline([*_prep(), ("svr", SVR(kernel="rbf", cache_size=500))]),
            SVR_GRID,
            cv=GroupKFold(n_splits=cv_folds),
            scoring="neg_mean_squared_error",
            n_jobs=n_jobs,
        )
    if name == "svr_fast":
        return FastKernelRegressor(
            make_regressor("svr", cv_folds=cv_folds, n_jobs=n_jobs), random_state=random_state
        )
    raise ValueError(f"unknown regressor {name!r}; choose from {', '.join(REGRESSOR_NAMES)}")


def make_classifier(
    name: str, *, cv_folds: int = 5, n_jobs: int | None = None, random_state: int = 0
):
    """A fresh three-class classifier by name (see :data:`CLASSIFIER_NAMES`)."""
    from sklearn.model_selection import GridSearchCV, GroupKFold
    from sklearn.svm import SVC
    from sklearn.tree import DecisionTreeClassifier

    if name == "tree_classifier":
        return DecisionTreeClassifier(max_depth=5, random_state=random_state)
    if name == "svc":
        return GridSearchCV(
            Pipeline([*_prep(), ("svc", SVC(kernel="rbf", cache_size=500))]),
            SVC_GRID,
            cv=GroupKFold(n_splits=cv_folds),
            scoring="accuracy",
            n_jobs=n_jobs,
        )
    raise ValueError(f"unknown classifier {name!r}; choose from {', '.join(CLASSIFIER_NAMES)}")


def fit_with_groups(estimator, X, y, groups):
    """Fit, passing ``groups`` (when given) to the estimators whose cross-validation uses them."""
    if groups is not None and _accepts_groups(estimator):
        return estimator.fit(X, y, groups=groups)
    return estimator.fit(X, y)


# ----------------------------------------------------------------------------- calibrated predictor


@dataclass(frozen=True)
class AdhesionPrediction:
    """Per row: S_A, the conformal interval [lo, hi], P(drop-off) and the class (int8)."""

    s_a: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    p_dropoff: np.ndarray
    classes: np.ndarray
    novel: np.ndarray  # bool: outside the training envelope (P(drop-off) set to 1)


class AdhesionPredictor(BaseEstimator):
    """A regressor of S_A with split-conformal intervals (MAPIE) and P(drop-off).

    fit(X, y) fits the regressor; conformalize(X_conf, y_conf) calibrates on
    held-out rows (never the fitting rows). Scores are residual-normalised: a
    small tree learns log |residual| from the features, so intervals are wide
    where the model has been wrong before. Intervals are computed at
    ``confidence_level`` and at a ladder of levels; P(S_A > dropoff_above) is
    read off that ladder (the conformal predictive distribution), and a row is
    DROP_OFF when that probability reaches ``dropoff_probability``.

    The model never vouches for a surface unlike any it was trained on: a row
    whose scaled features leave the training range by more than
    ``novelty_margin`` standard deviations gets P(drop-off) = 1, hi = 1 and the
    class DROP_OFF (``novel`` in the prediction), whatever the regressor says.
    """

    LEVELS = (0.2, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 0.98, 0.99)
    RESIDUAL_SPLIT = 0.4  # share of the calibration rows that train the residual model

    def __init__(
        self,
        regressor=None,
        confidence_level: float = 0.9,
        safe_max: float = 0.25,
        dropoff_above: float = 0.99,
        dropoff_probability: float = 0.05,
        novelty_margin: float = 1.0,
        two_sided_columns: tuple[int, ...] = (),
        ignored_columns: tuple[int, ...] = (),
        random_state: int = 0,
    ):
        self.regressor = regressor
        self.confidence_level = confidence_level
        self.safe_max = safe_max
        self.dropoff_above = dropoff_above
        self.dropoff_probability = dropoff_probability
        self.novelty_margin = novelty_margin
        self.two_sided_columns = two_sided_columns
        self.ignored_columns = ignored_columns
        self.random_state = random_state

    def fit(self, X, y, groups=None):
        reg = clone(self.regressor if self.regressor is not None else make_regressor("svr_fast"))
        fit_with_groups(reg, np.asarray(X, float), np.asarray(y, float), groups)
        self.regressor_ = reg
        self.n_features_in_ = np.asarray(X).shape[1]
        return self.fit_envelope(X)

    def fit_envelope(self, X):
        """Learn the training envelope (per-feature range after SignedLog + scaling)."""
        X = np.asarray(X, float)
        self.envelope_prep_ = Pipeline(_prep()).fit(X)
        Z = self.envelope_prep_.transform(X)
        self.envelope_lo_ = Z.min(axis=0)
        self.envelope_hi_ = Z.max(axis=0)
        return self

    def novel(self, X) -> np.ndarray:
        """(N,) bool: rows beyond the training envelope by more than novelty_margin.

        Magnitudes (heights, slopes, areas, volumes, Sku) count only above the envelope: a
        surface rougher or more defective than any in training is unknown ground, a smoother
        one is not a hazard the model missed. Signed features (Ssk, the inclination) count on
        both sides (``two_sided_columns``); shape statistics whose extremes mean nothing for the
        seal (Sku: one small deep pit on a smooth ring) are left out (``ignored_columns``).
        """
        check_is_fitted(self, "envelope_lo_")
        Z = self.envelope_prep_.transform(np.asarray(X, float))
        m = self.novelty_margin
        low = Z < self.envelope_lo_ - m
        two_sided = np.zeros(Z.shape[1], dtype=bool)
        two_sided[[i for i in self.two_sided_columns if i < Z.shape[1]]] = True
        out = (Z > self.envelope_hi_ + m) | (low & two_sided)
        out[:, [i for i in self.ignored_columns if i < Z.shape[1]]] = False
        return np.any(out, axis=1)

    def conformalize(self, X, y):
        from mapie.conformity_scores import ResidualNormalisedScore
        from mapie.regression import SplitConformalRegressor
        from sklearn.tree import DecisionTreeRegressor

        check_is_fitted(self, "regressor_")
        n_scores = int(len(X) * (1 - self.RESIDUAL_SPLIT)) - 1
        if 1 / (1 - self.confidence_level) >= n_scores:
            raise TravmapError(
                f"{len(X)} calibration rows cannot calibrate a {self.confidence_level:.0%} interval "
                f"(need more than {1 / (1 - self.confidence_level) / (1 - self.RESIDUAL_SPLIT):.0f})"
            )
        levels = sorted(
            {c for c in self.LEVELS if 1 / (1 - c) < n_scores} | {float(self.confidence_level)}
        )
        score = ResidualNormalisedScore(
            residual_estimator=DecisionTreeRegressor(max_depth=4, min_samples_leaf=40),
            split_size=self.RESIDUAL_SPLIT,
            random_state=self.random_state,
        )
        mapie = SplitConformalRegressor(
            self.regressor_, confidence_level=levels, conformity_score=score, prefit=True
        )
        mapie.conformalize(np.asarray(X, float), np.asarray(y, float))
        self.conformal_ = mapie
        self.levels_ = np.asarray(levels)
        return self

    def predict(self, X) -> np.ndarray:
        """Point prediction of S_A, clipped to [0, 1]."""
        check_is_fitted(self, "regressor_")
        return np.clip(self.regressor_.predict(np.asarray(X, float)), 0.0, 1.0)

    def predict_full(self, X, chunk_rows: int = 4000) -> AdhesionPrediction:
        """S_A, [lo, hi] at ``confidence_level``, P(drop-off) and classes; NaN rows give NaN / UNKNOWN."""
        check_is_fitted(self, "conformal_")
        X = np.asarray(X, float)
        n = len(X)
        out = {k: np.full(n, np.nan) for k in ("s_a", "lo", "hi", "p")}
        finite = np.flatnonzero(np.isfinite(X).all(axis=1))
        novel = np.zeros(n, dtype=bool)
        matches = np.flatnonzero(np.isclose(self.levels_, self.confidence_level))
        if len(matches) == 0:
            raise ValueError(
                f"confidence_level {self.confidence_level} was not calibrated (levels {self.levels_})"
            )
        level_index = int(matches[0])
        for start in range(0, len(finite), chunk_rows):
            rows = finite[start : start + chunk_rows]
            pred, pis = self.conformal_.predict_interval(X[rows])
            half = (pis[:, 1, :] - pis[:, 0, :]) / 2.0  # (n, levels), grows with the level
            out["s_a"][rows] = np.clip(pred, 0.0, 1.0)
            out["lo"][rows] = np.clip(pis[:, 0, level_index], 0.0, 1.0)
            out["hi"][rows] = np.clip(pis[:, 1, level_index], 0.0, 1.0)
            out["p"][rows] = _exceedance(pred, half, self.levels_, self.dropoff_above)
            novel[rows] = self.novel(X[rows])
        out["p"][novel] = 1.0
        out["hi"][novel] = 1.0
        classes = classify(out["s_a"], self.safe_max, self.dropoff_above)
        known = np.isfinite(out["p"])
        classes[known & (out["p"] >= self.dropoff_probability)] = AdhesionClass.DROP_OFF
        return AdhesionPrediction(out["s_a"], out["lo"], out["hi"], out["p"], classes, novel)


def _exceedance(pred, half, levels, threshold) -> np.ndarray:
    """P(y > threshold) from symmetric conformal intervals pred +- half[:, k] at levels[k].

    For a distance d = |threshold - pred|, the level c whose half-width is d
    leaves (1 - c) outside the interval, half of it on each side.
    """
    d = np.abs(threshold - pred)
    n_levels = len(levels)
    # Index of the first level whose half-width reaches d, per row (monotone rows).
    k = (half < d[:, None]).sum(axis=1)
    c = np.empty(len(pred))
    inside = k == 0
    beyond = k >= n_levels
    mid = ~inside & ~beyond
    c[inside] = levels[0] * d[inside] / np.maximum(half[inside, 0], 1e-12)
    # Beyond the widest interval the calibration cannot resolve the tail; it decays from
    # (1 - top level) / 2 as (half-width / d)^2, never to an exact zero.
    top = half[beyond, -1] / np.maximum(d[beyond], 1e-12)
    c[beyond] = 1.0 - (1.0 - levels[-1]) * np.minimum(top, 1.0) ** 2
    km = k[mid]
    h0, h1 = half[mid, km - 1], half[mid, km]
    frac = (d[mid] - h0) / np.maximum(h1 - h0, 1e-12)
    c[mid] = levels[km - 1] + frac * (levels[km] - levels[km - 1])
    tail = (1.0 - np.clip(c, 0.0, 1.0)) / 2.0
    return np.where(pred >= threshold, 1.0 - tail, tail)


# ----------------------------------------------------------------------------- files

_TRUSTED_PREFIXES = ("sklearn.", "numpy.", "scipy.", "mapie.", "travmap.adhesion.models.")


def save_model(path: str | Path, bundle: dict, metadata: dict) -> Path:
    """Write a model bundle ({name: fitted estimator}) and its JSON metadata with skops, atomically."""
    import io

    import skops.io as sio

    from travmap.io.files import atomic_write_bytes

    header = {"format": MODEL_FORMAT, "version": MODEL_VERSION, **metadata}
    buffer = io.BytesIO()
    payload = {"metadata_json": json.dumps(header), "models": bundle}
    buffer.write(sio.dumps(payload))
    path = Path(path)
    if not path.parent.exists():
        raise TravmapError(f"{path}: the folder {path.parent} does not exist")
    return atomic_write_bytes(path, buffer.getvalue())


def load_model(path: str | Path) -> tuple[dict, dict]:
    """Read a model file; returns (bundle, metadata).

    Refuses, with a message naming them, any types outside scikit-learn, numpy,
    scipy, MAPIE and this module; a corrupt, foreign or newer file fails clearly.
    """
    import skops.io as sio

    from travmap.io.files import read_bytes

    path = Path(path)
    raw = read_bytes(path, "model")
    try:
        untrusted = sio.get_untrusted_types(data=raw)
    except Exception as exc:  # skops raises many kinds on a damaged zip/schema
        raise TravmapError(
            f"{path}: not a travmap model file (skops could not read it: {exc})"
        ) from None
    refused = [t for t in untrusted if not t.startswith(_TRUSTED_PREFIXES)]
    if refused:
        raise TravmapError(
            f"{path}: refusing to load untrusted types: {', '.join(sorted(refused))}"
        )
    try:
        payload = sio.loads(raw, trusted=untrusted)
    except Exception as exc:
        raise TravmapError(f"{path}: the model file is damaged ({exc})") from None
    if not isinstance(payload, dict) or "metadata_json" not in payload or "models" not in payload:
        raise TravmapError(f"{path}: not a travmap model file (no travmap metadata)")
    try:
        metadata = json.loads(payload["metadata_json"])
    except (TypeError, ValueError):
        raise TravmapError(f"{path}: the model metadata is not valid JSON") from None
    if metadata.get("format") != MODEL_FORMAT:
        raise TravmapError(f"{path}: not a travmap model file (format {metadata.get('format')!r})")
    if metadata.get("version") != MODEL_VERSION:
        raise TravmapError(
            f"{path}: model format version {metadata.get('version')} is not supported "
            f"(this travmap reads version {MODEL_VERSION})"
        )
    return payload["models"], metadata


def map_resolution_mismatch(metadata: dict, resolution_m: float | None) -> str | None:
    """Why a model's inputs would be out of its domain on a map of ``resolution_m`` (m): the
    ring features (heights, slopes, volumes of the map's cells) change with the cell size, so a
    model learnt on another resolution sees features it never saw. None when they match or
    either is unknown (a model file or dataset made before it was recorded)."""
    trained = metadata.get("map_resolution_m")
    if trained is None or resolution_m is None:
        return None
    if math.isclose(float(trained), float(resolution_m), rel_tol=0.01):
        return None
    return (
        f"map.resolution_m: the model was trained on features of a {1e3 * float(trained):g} mm "
        f"map and this map is {1e3 * float(resolution_m):g} mm; its predictions are out of "
        f"its domain (train one on a dataset made with this config: travmap dataset, travmap "
        f"train)"
    )


def check_features(metadata: dict, feature_names) -> None:
    """Fail unless the model was trained on exactly these feature columns, in this order."""
    have = list(metadata.get("feature_names", []))
    if have != list(feature_names):
        raise TravmapError(
            f"the model expects the features {have}, this travmap computes {list(feature_names)}"
        )
