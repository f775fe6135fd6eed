"""Eq. 1 (S_A), eq. 4 (T) and the class thresholds, at their edges."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from travmap.adhesion.score import AdhesionClass, adhesion_score, classify, scale_score

D, FMIN, FMAX = 0.11, 1100.0, 1600.0


def test_force_term_dominates():
    # Centred load: only the force term. F_z = 1350 N is halfway -> 0.5.
    assert adhesion_score(1350.0, 0.0, 0.0, D, FMIN, FMAX) == pytest.approx(0.5)


def test_shift_term_dominates():
    # Plenty of force (term <= 0), load 0.055 m off-centre -> 0.5.
    assert adhesion_score(1700.0, 0.033, -0.044, D, FMIN, FMAX) == pytest.approx(0.5)


def test_max_of_both_terms():
    s = adhesion_score(1350.0, 0.0, 0.0880, D, FMIN, FMAX)  # shift 0.8 vs force 0.5
    assert s == pytest.approx(0.8)


def test_clipping_at_zero_and_one():
    assert adhesion_score(2000.0, 0.0, 0.0, D, FMIN, FMAX) == 0.0  # force term negative
    assert adhesion_score(500.0, 0.0, 0.0, D, FMIN, FMAX) == 1.0  # force term > 1
    assert adhesion_score(1700.0, 0.2, 0.0, D, FMIN, FMAX) == 1.0  # shift term > 1
    assert adhesion_score(FMIN, 0.0, 0.0, D, FMIN, FMAX) == 1.0
    assert adhesion_score(FMAX, 0.0, 0.0, D, FMIN, FMAX) == 0.0


def test_spec_nominal_vertical_wall_baseline():
    # specs/adhesion_model.md 5.12: F_z 1685 N, (0, -0.039) -> 0.36 (gravity peeling alone).
    assert adhesion_score(1685.0, 0.0, -0.039, D, FMIN, FMAX) == pytest.approx(0.3545, abs=1e-3)


def test_vectorized_and_broadcast():
    fz = np.array([[1100.0, 1350.0, 1600.0]])
    s = adhesion_score(fz, 0.0, np.zeros((2, 1)), D, FMIN, FMAX)
    assert s.shape == (2, 3)
    np.testing.assert_allclose(s[1], [1.0, 0.5, 0.0])


def test_nan_propagates():
    assert np.isnan(adhesion_score(np.nan, 0.0, 0.0))


def test_bad_thresholds():
    with pytest.raises(ValueError, match="d_max_m"):
        adhesion_score(1.0, 0.0, 0.0, d_max_m=0.0)
    with pytest.raises(ValueError, match="fz_max_n"):
        adhesion_score(1.0, 0.0, 0.0, fz_min_n=2.0, fz_max_n=1.0)


def test_scaling_T_edges():
    np.testing.assert_allclose(
        scale_score([0.0, 0.375, 0.5, 0.625, 1.0]), [0.0, 0.0, 0.5, 1.0, 1.0]
    )


def test_class_thresholds_exact():
    s = np.array([0.0, 0.25, 0.2500001, 0.99, 0.9900001, 1.0, np.nan])
    expected = [0, 0, 1, 1, 2, 2, 3]
    np.testing.assert_array_equal(classify(s), expected)
    assert classify(np.array([np.nan]))[0] == AdhesionClass.UNKNOWN


@given(st.floats(0, 5000), st.floats(-1, 1), st.floats(-1, 1))
def test_score_is_in_unit_interval_and_monotone_in_force(fz, x, y):
    s = adhesion_score(fz, x, y)
    assert 0.0 <= s <= 1.0
    assert adhesion_score(fz + 10.0, x, y) <= s + 1e-12
