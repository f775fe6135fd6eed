"""The adhesion models: preprocessing, the distilled SVR, conformal calibration, model files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVR

from travmap.adhesion.models import (
    AdhesionPredictor,
    FastKernelRegressor,
    PerFeaturePolynomial,
    SignedLog,
    TScaled,
    _exceedance,
    load_model,
    make_classifier,
    make_regressor,
    save_model,
)
from travmap.adhesion.score import AdhesionClass, scale_score
from travmap.errors import TravmapError


def _data(n=600, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, 3))
    noise = 0.02 + 0.1 * (X[:, 1] > 0)  # heteroscedastic: noisier where x1 > 0
    y = np.clip(0.5 + 0.35 * np.sin(2 * X[:, 0]) + noise * rng.standard_normal(n), 0, 1)
    return X, y, noise


@given(
    st.lists(st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=False), min_size=3, max_size=30)
)
def test_signed_log_keeps_order_and_sign(values):
    x = np.asarray(values)[:, None]
    z = SignedLog().fit(x).transform(x)[:, 0]
    order = np.argsort(x[:, 0], kind="stable")
    assert np.all(np.diff(z[order]) >= -1e-12)
    assert np.all(np.sign(z) == np.sign(x[:, 0]))


def test_per_feature_polynomial_has_no_cross_terms():
    X = np.array([[2.0, 3.0]])
    out = PerFeaturePolynomial(3).fit(X).transform(X)
    assert out.tolist() == [[2.0, 3.0, 4.0, 9.0, 8.0, 27.0]]


def test_fast_regressor_follows_its_svr_teacher():
    X, y, _ = _data()
    teacher = Pipeline([("scale", StandardScaler()), ("svr", SVR(C=10, gamma=0.5, epsilon=0.01))])
    fast = FastKernelRegressor(teacher, n_components=200).fit(X[:400], y[:400])
    exact = fast.teacher_.predict(X[400:])
    approx = fast.predict(X[400:])
    assert np.mean((approx - exact) ** 2) < 1e-4
    # and it is as good as the teacher on held-out data, within the 0.002 MSE
    assert np.mean((approx - y[400:]) ** 2) <= np.mean((exact - y[400:]) ** 2) + 0.002


def test_t_scaled_predicts_eq4_of_the_inner_model():
    X, y, _ = _data(200)
    inner = Pipeline([("scale", StandardScaler()), ("svr", SVR())])
    model = TScaled(inner).fit(X, y)
    np.testing.assert_allclose(model.predict(X), scale_score(model.regressor_.predict(X)))


def test_paper_models_by_name():
    assert make_regressor("tree").max_depth == 5
    assert make_classifier("tree_classifier").max_depth == 5
    with pytest.raises(ValueError, match="unknown regressor 'forest'"):
        make_regressor("forest")


def test_exceedance_closed_forms():
    levels = np.array([0.5, 0.9])
    half = np.array([[0.1, 0.3]] * 4)
    pred = np.array([0.99, 0.79, 1.2, 0.09])  # at the threshold; 0.2 below; above; 0.9 below
    p = _exceedance(pred, half, levels, 0.99)
    np.testing.assert_allclose(p[0], 0.5)
    np.testing.assert_allclose(p[1], (1 - 0.7) / 2)  # d = 0.2: halfway between the levels
    assert p[2] > 0.5
    np.testing.assert_allclose(p[3], (1 - 0.9) / 2 * (0.3 / 0.9) ** 2)  # beyond the widest


def test_conformal_intervals_cover_and_widen_where_unsure():
    X, y, noise = _data(3000, seed=1)
    model = AdhesionPredictor(
        Pipeline([("scale", StandardScaler()), ("svr", SVR(C=10, gamma=0.5, epsilon=0.01))]),
        confidence_level=0.9,
    )
    model.fit(X[:1500], y[:1500]).conformalize(X[1500:2200], y[1500:2200])
    out = model.predict_full(X[2200:])
    covered = np.mean((y[2200:] >= out.lo) & (y[2200:] <= out.hi))
    assert 0.85 <= covered <= 0.95
    width = out.hi - out.lo
    noisy = X[2200:, 1] > 0
    assert width[noisy].mean() > 1.5 * width[~noisy].mean()
    assert np.all((out.p_dropoff >= 0) & (out.p_dropoff <= 1))


def test_nan_rows_are_unknown():
    X, y, _ = _data(400)
    model = AdhesionPredictor(Pipeline([("svr", SVR())])).fit(X[:200], y[:200])
    model.conformalize(X[200:], y[200:])
    X2 = X[:3].copy()
    X2[1, 0] = np.nan
    out = model.predict_full(X2)
    assert np.isnan(out.s_a[1]) and out.classes[1] == AdhesionClass.UNKNOWN
    assert np.isfinite(out.s_a[[0, 2]]).all()


@settings(deadline=None, max_examples=20)
@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_exceedance_is_monotone_in_the_prediction(a, b):
    levels = np.array([0.5, 0.8, 0.9])
    half = np.array([[0.05, 0.1, 0.2]] * 2)
    lo, hi = sorted((a, b))
    p = _exceedance(np.array([lo, hi]), half, levels, 0.99)
    assert p[0] <= p[1] + 1e-12


def test_model_file_round_trip(tmp_path):
    X, y, _ = _data(300)
    model = AdhesionPredictor(Pipeline([("svr", SVR())])).fit(X[:200], y[:200])
    model.conformalize(X[200:], y[200:])
    path = save_model(tmp_path / "m.skops", {"deployed": model}, {"feature_names": ["a", "b", "c"]})
    bundle, meta = load_model(path)
    assert meta["feature_names"] == ["a", "b", "c"]
    np.testing.assert_array_equal(bundle["deployed"].predict_full(X).s_a, model.predict_full(X).s_a)


def test_corrupt_foreign_and_untrusted_model_files(tmp_path):
    import skops.io as sio

    bad = tmp_path / "bad.skops"
    bad.write_bytes(b"not a zip at all")
    with pytest.raises(TravmapError, match="not a travmap model file"):
        load_model(bad)
    with pytest.raises(TravmapError, match="model file not found"):
        load_model(tmp_path / "missing.skops")
    foreign = tmp_path / "foreign.skops"
    sio.dump({"some": "dict"}, foreign)
    with pytest.raises(TravmapError, match="no travmap metadata"):
        load_model(foreign)
    untrusted = tmp_path / "untrusted.skops"
    sio.dump({"metadata_json": "{}", "models": {"deployed": Foreign()}}, untrusted)
    with pytest.raises(TravmapError, match="refusing to load untrusted types: .*Foreign"):
        load_model(untrusted)


class Foreign:
    """A type no travmap model contains."""


def test_rows_beyond_the_training_envelope_are_never_vouched_for():
    X, y, _ = _data(600)
    model = AdhesionPredictor(Pipeline([("svr", SVR())]), two_sided_columns=(2,)).fit(
        X[:400], y[:400]
    )
    model.conformalize(X[400:], y[400:])
    far = np.array([[10.0, 0.0, 0.0], [0.0, -10.0, 0.0], [0.0, 0.0, -10.0], [0.1, 0.1, 0.1]])
    out = model.predict_full(far)
    # above the range: novel; below on a magnitude column: not; below on a two-sided column: novel
    assert out.novel.tolist() == [True, False, True, False]
    assert out.p_dropoff[0] == 1.0 and out.hi[0] == 1.0 and out.classes[0] == AdhesionClass.DROP_OFF


def test_a_model_says_when_a_maps_resolution_is_not_the_one_it_learnt_on():
    from travmap.adhesion.models import map_resolution_mismatch

    assert map_resolution_mismatch({"map_resolution_m": 0.005}, 0.005) is None
    assert map_resolution_mismatch({"map_resolution_m": 0.005}, 0.00502) is None  # within 1 %
    assert map_resolution_mismatch({}, 0.002) is None  # a file that does not say
    assert map_resolution_mismatch({"map_resolution_m": 0.005}, None) is None  # nor a dataset
    message = map_resolution_mismatch({"map_resolution_m": 0.005}, 0.002)
    assert message.startswith("map.resolution_m:") and "5 mm" in message and "2 mm" in message
