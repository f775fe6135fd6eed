"""areal_parameters against the closed forms of specs/iso25178.md, identities, and surfalize."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.ndimage import gaussian_filter

from travmap.surface.iso25178 import (
    PARAMETER_NAMES,
    areal_parameters,
    material_ratio_volumes,
    smc_index,
)
from travmap.surface.masks import ring

HEIGHT_KEYS = ("Sa", "Sq", "Ssk", "Sku", "Sp", "Sv", "Sz")
VOLUME_KEYS = ("Vmp", "Vmc", "Vvc", "Vvv")


def test_keys_are_exactly_the_13_plus_coverage():
    p = areal_parameters(np.random.default_rng(0).normal(size=(10, 12)), 0.1)
    assert list(p) == [*PARAMETER_NAMES, "coverage"]
    assert p["coverage"] == 1.0


class TestSineGrating:
    """3.1: z = A sin(kx), constant along y, whole periods."""

    A, N = 0.002, 100  # amplitude (m), samples per period

    def heights(self, periods=5, extra=0):
        lam = 0.5
        h = lam / self.N
        x = np.arange(self.N * periods + extra) * h
        return np.tile(self.A * np.sin(2 * np.pi * x / lam), (4, 1)), h, lam

    def test_height_parameters_discrete_exact(self):
        z, h, _ = self.heights()
        p = areal_parameters(z, h, level=None)
        A, N = self.A, self.N
        assert p["Sa"] == pytest.approx(2 * A / (N * math.tan(math.pi / N)), rel=1e-12)
        assert p["Sa"] / A == pytest.approx(0.6364103, abs=1e-7)
        assert p["Sq"] == pytest.approx(A / math.sqrt(2), rel=1e-12)
        assert p["Ssk"] == pytest.approx(0.0, abs=1e-9)
        assert p["Sku"] == pytest.approx(1.5, rel=1e-12)
        assert (p["Sp"], p["Sv"], p["Sz"]) == pytest.approx((A, A, 2 * A), rel=1e-12)

    def test_volume_parameters_near_continuum(self):
        z, h, _ = self.heights(periods=20)
        p = areal_parameters(z, h, level=None)
        A = self.A
        assert p["Vmc"] == pytest.approx(0.8310544 * A, rel=2e-3)
        assert p["Vvc"] == pytest.approx(0.9290196 * A, rel=2e-3)
        assert p["Vvv"] == pytest.approx(0.0252945 * A, rel=2e-2)
        assert p["Vmp"] == pytest.approx(0.0032575 * A, rel=2e-2)  # crest-sensitive (spec: -1 %)

    def test_case_1b_sdq_sdr_to_12_digits(self):
        # nx = 1001 (N P + 1 samples), A / lambda = 0.1: the spec's reference computation.
        lam, n = 1.0, 100
        h = lam / n
        x = np.arange(1001) * h
        z = np.tile(0.1 * lam * np.sin(2 * np.pi * x / lam), (3, 1))
        p = areal_parameters(z, h, level=None)
        assert p["Sdq"] == pytest.approx(0.444215214927, abs=1e-11)
        assert p["Sdr"] == pytest.approx(9.23549629503, abs=1e-9)
        k, A = 2 * np.pi / lam, 0.1 * lam
        b = (2 * A / h) * math.sin(k * h / 2)
        assert p["Sdq"] == pytest.approx(b / math.sqrt(2), rel=1e-12)


def test_gaussian_random_surface():
    rng = np.random.default_rng(42)
    s_px, h = 6.0, 0.1
    z = gaussian_filter(rng.standard_normal((1024, 1024)), s_px, mode="wrap")
    z /= z.std()
    p = areal_parameters(z, h, level="plane")
    assert p["Sq"] == pytest.approx(1.0, rel=1e-3)
    assert p["Sa"] == pytest.approx(0.797885, rel=0.02)
    # The spec's spreads (Ssk +-0.03, Sku +-0.06, Vmp +-3 %) are one sigma for this map
    # (about 7,000 correlation areas); the tolerances here are three sigma.
    assert p["Ssk"] == pytest.approx(0.0, abs=0.09)
    assert p["Sku"] == pytest.approx(3.0, abs=0.18)
    ell = 2 * s_px * h
    forward = math.sqrt(4 * (1 - math.exp(-(h**2) / ell**2)) / h**2)
    assert forward == pytest.approx(1.6638, abs=1e-4)
    assert p["Sdq"] == pytest.approx(forward, rel=0.02)
    assert p["Vmp"] == pytest.approx(0.0473432, rel=0.09)
    assert p["Vmc"] == pytest.approx(0.9059162, rel=0.02)
    assert p["Vvv"] == pytest.approx(0.1116381, rel=0.05)
    assert p["Vvc"] == pytest.approx(1.2172556, rel=0.02)


def test_white_noise_forward_difference_sdq_is_2_sigma_over_h():
    h = 0.005
    z = np.random.default_rng(3).normal(0.0, h, (400, 400))  # sigma = h
    p = areal_parameters(z, h, level=None)
    assert p["Sdq"] == pytest.approx(2.0, rel=0.01)  # 2 sigma / h
    assert p["Sdr"] == pytest.approx(107, rel=0.03)  # spec: triangulated white noise, sigma = h


def test_flat_plane_with_square_pit():
    n, side, d, h = 100, 40, 0.002, 0.005
    z = np.zeros((n, n))
    z[30 : 30 + side, 30 : 30 + side] = -d
    f = side**2 / n**2
    g = f * (1 - f)
    p = areal_parameters(z, h, level=None)
    assert p["Sa"] == pytest.approx(2 * g * d, rel=1e-12)
    assert p["Sq"] == pytest.approx(d * math.sqrt(g), rel=1e-12)
    assert p["Ssk"] == pytest.approx((2 * f - 1) / math.sqrt(g), rel=1e-12)
    assert p["Sku"] == pytest.approx(1 / g - 3, rel=1e-12)
    assert p["Sp"] == pytest.approx(f * d, rel=1e-12)
    assert p["Sv"] == pytest.approx((1 - f) * d, rel=1e-12)
    assert p["Sz"] == pytest.approx(d, rel=1e-12)
    assert p["Vmp"] == pytest.approx(0.0, abs=1e-18)
    assert p["Vmc"] == pytest.approx(0.0, abs=1e-18)
    assert p["Vvc"] == pytest.approx(0.0, abs=1e-18)
    assert p["Vvv"] == pytest.approx(f * d, rel=1e-12)
    # Axis-aligned pit, forward differences: sum gx^2 = sum gy^2 = 2 s d^2 / h^2 exactly.
    edge = 2 * side * d**2 / h**2
    expected = math.sqrt(edge / (n * (n - 1)) + edge / ((n - 1) * n))
    assert p["Sdq"] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("dx,dy", [(0.005, 0.005), (0.004, 0.007)])
def test_tilted_plane_on_ring_is_exact_for_any_steps(dx, dy):
    mask = ring(0.36, 0.40, dx, dy)
    ny, nx = mask.shape
    y, x = np.mgrid[0:ny, 0:nx]
    a, b = 0.12, -0.07
    z = a * x * dx + b * y * dy + 3.0
    p = areal_parameters(z, dx, dy, mask=mask, level=None)
    assert p["Sdq"] == pytest.approx(math.hypot(a, b), rel=1e-12)
    assert p["Sdr"] == pytest.approx((math.sqrt(1 + a * a + b * b) - 1) * 100, rel=1e-9)
    leveled = areal_parameters(z, dx, dy, mask=mask, level="plane")
    for key in PARAMETER_NAMES:
        assert leveled[key] == pytest.approx(0.0, abs=1e-12), key


def test_ramp_on_rectangle():
    n, h, a = 40, 0.01, 0.3
    z = np.tile(a * np.arange(n) * h, (5, 1))
    p = areal_parameters(z, h, level=None)
    assert p["Sq"] == pytest.approx(a * h * math.sqrt((n * n - 1) / 12), rel=1e-12)
    assert p["Sa"] == pytest.approx(a * h * n / 4, rel=1e-12)
    assert p["Sku"] == pytest.approx(3 - 6 * (n * n + 1) / (5 * (n * n - 1)), rel=1e-12)
    assert p["Sp"] == pytest.approx(a * h * (n - 1) / 2, rel=1e-12)
    assert p["Ssk"] == pytest.approx(0.0, abs=1e-12)


def test_cone_on_ring_has_sdq_equal_to_its_slope():
    # Forward-difference pairs are lost where the ring's edge cuts them: O(h / ring width).
    slope, errors = 0.2, []
    for res in (0.004, 0.002, 0.001):
        mask = ring(0.36, 0.40, res)
        c = mask.shape[0] // 2
        y, x = np.mgrid[-c : c + 1, -c : c + 1] * res
        p = areal_parameters(slope * np.hypot(x, y), res, mask=mask, level=None)
        errors.append(abs(p["Sdq"] / slope - 1))
    assert errors[-1] < 3e-3
    assert errors[0] > 1.6 * errors[1] > 1.6**2 * errors[2]  # first-order convergence


def test_nan_holes_inside_ring_are_excluded_not_zero_filled():
    res = 0.005
    mask = ring(0.36, 0.40, res)
    ny, nx = mask.shape
    y, x = np.mgrid[0:ny, 0:nx]
    a = 0.05
    z = a * x * res + 1.0
    z[ny // 2 + 70 : ny // 2 + 80, :] = np.nan  # a hole across the ring's top
    p = areal_parameters(z, res, mask=mask, level=None, min_coverage=0.5)
    assert 0.8 < p["coverage"] < 1.0
    assert p["Sdq"] == pytest.approx(a, rel=1e-12)  # zero-filling would create fake walls
    assert p["Sq"] == pytest.approx(np.nanstd(np.where(mask, z, np.nan)), rel=1e-12)


def test_coverage_below_threshold_gives_nan():
    z = np.random.default_rng(0).normal(size=(20, 20))
    z[:, :10] = np.nan
    p = areal_parameters(z, 0.01, min_coverage=0.8)
    assert p["coverage"] == pytest.approx(0.5)
    assert all(math.isnan(p[k]) for k in PARAMETER_NAMES)
    assert not math.isnan(areal_parameters(z, 0.01, min_coverage=0.4)["Sq"])


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"z": np.zeros(5)}, "z must be a 2-D"),
        ({"dx_m": -0.01}, "dx_m must be a positive"),
        ({"dy_m": 0.0}, "dy_m must be a positive"),
        ({"mask": np.ones((3, 3), bool)}, "mask must have the shape"),
        ({"z": np.full((6, 6), np.nan)}, "z has no finite height inside the mask"),
        ({"level": "quadratic"}, "level must be"),
        ({"mask": np.zeros((6, 6), bool)}, "mask selects no cell"),
    ],
)
def test_bad_input_names_the_argument(kwargs, match):
    args = {"z": np.random.default_rng(0).normal(size=(6, 6)), "dx_m": 0.01}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        areal_parameters(**args)


# ----------------------------------------------------------------- identities (hypothesis)

# Heights quantised to 1 um, as a map stores them: realistic magnitudes, many ties.
finite = st.integers(-10_000, 10_000).map(lambda i: i * 1e-6)
maps = arrays(np.float64, st.tuples(st.integers(4, 14), st.integers(4, 14)), elements=finite)


def _spread(z):
    return float(np.ptp(z)) > 1e-6


@settings(max_examples=60, deadline=None)
@given(maps, st.integers(0, 2**31 - 1))
def test_identities_hold_for_any_map(z, seed):
    assume(_spread(z))
    mask = np.random.default_rng(seed).random(z.shape) < 0.8
    assume(mask.sum() >= 4 and _spread(z[mask]))
    p = areal_parameters(z, 0.01, 0.02, mask=mask, level=None, min_coverage=0.0)
    zc = z[mask] - z[mask].mean()
    assert p["Sz"] == pytest.approx(p["Sp"] + p["Sv"], rel=1e-12)
    assert p["Sa"] <= p["Sq"] * (1 + 1e-12)
    assert p["Sq"] <= np.max(np.abs(zc)) * (1 + 1e-12)
    assert p["Sku"] >= p["Ssk"] ** 2 + 1 - 1e-9
    for ratio in (0.1, 0.8):
        smc, vm, vv = material_ratio_volumes(z[mask], ratio)
        assert vv - vm == pytest.approx(smc - z[mask].mean(), abs=1e-15)
    _, vm10, vv10 = material_ratio_volumes(z[mask], 0.1)
    _, vm80, vv80 = material_ratio_volumes(z[mask], 0.8)
    assert p["Vmp"] == pytest.approx(vm10, abs=1e-15)
    assert p["Vmc"] == pytest.approx(vm80 - vm10, abs=1e-15)
    assert p["Vvv"] == pytest.approx(vv80, abs=1e-15)
    assert p["Vvc"] == pytest.approx(vv10 - vv80, abs=1e-15)


@settings(max_examples=40, deadline=None)
@given(maps, st.floats(-5e-2, 5e-2), st.sampled_from([2.5, -1.0, -0.3]))
def test_invariances(z, offset, scale):
    assume(_spread(z))
    base = areal_parameters(z, 0.01, level="plane", min_coverage=0.0)
    assume(base["Sq"] > 1e-7)
    shifted = areal_parameters(z + offset, 0.01, level="plane", min_coverage=0.0)
    for key in PARAMETER_NAMES:
        assert shifted[key] == pytest.approx(base[key], rel=1e-6, abs=1e-12), key
    scaled = areal_parameters(scale * z, 0.01, level="plane", min_coverage=0.0)
    s = abs(scale)
    for key in ("Sa", "Sq", "Sz", "Sdq", *VOLUME_KEYS[:0]):
        assert scaled[key] == pytest.approx(s * base[key], rel=1e-6), key
    assert scaled["Sku"] == pytest.approx(base["Sku"], rel=1e-6)
    if scale > 0:
        assert scaled["Ssk"] == pytest.approx(base["Ssk"], rel=1e-6, abs=1e-9)
        assert (scaled["Sp"], scaled["Sv"]) == pytest.approx(
            (s * base["Sp"], s * base["Sv"]), rel=1e-6
        )
        for key in VOLUME_KEYS:
            assert scaled[key] == pytest.approx(s * base[key], rel=1e-6, abs=1e-15), key
    else:  # z -> -z swaps peaks and pits and flips the skewness
        assert scaled["Ssk"] == pytest.approx(-base["Ssk"], rel=1e-6, abs=1e-9)
        assert (scaled["Sp"], scaled["Sv"]) == pytest.approx(
            (s * base["Sv"], s * base["Sp"]), rel=1e-6
        )


@settings(max_examples=40, deadline=None)
@given(maps, st.integers(0, 2**31 - 1))
def test_rotation_and_transpose_invariance(z, seed):
    assume(_spread(z))
    mask = np.random.default_rng(seed).random(z.shape) < 0.85
    assume(mask.sum() >= 6)
    base = areal_parameters(z, 0.01, mask=mask, min_coverage=0.0)
    for zz, mm in ((np.rot90(z), np.rot90(mask)), (z.T, mask.T)):
        other = areal_parameters(zz, 0.01, mask=mm, min_coverage=0.0)
        for key in PARAMETER_NAMES:
            assert other[key] == pytest.approx(base[key], rel=1e-7, abs=1e-12, nan_ok=True), key


def test_small_slopes_sdr_is_half_sdq_squared():
    rng = np.random.default_rng(5)
    z = gaussian_filter(rng.standard_normal((256, 256)), 8.0) * 2e-3
    p = areal_parameters(z, 0.005, level="plane")
    assert p["Sdq"] < 0.05
    # Exact up to O(Sdq^2) and the O(1/n) border weighting of cells against pairs.
    n = z.shape[0]
    assert p["Sdr"] / 100 == pytest.approx(0.5 * p["Sdq"] ** 2, rel=p["Sdq"] ** 2 + 2.0 / n)


# ----------------------------------------------------------------- surfalize as the oracle

surfalize = pytest.importorskip("surfalize")


def _oracle(z, dx, dy, excluded=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = surfalize.Surface(z, dx, dy, mask=excluded)
        return s.level()


def _oracle_volumes(surface):
    """surfalize's volume parameters on a 10^5-class material-ratio curve (its default is 10^4)."""
    from surfalize.abbottfirestone import AbbottFirestoneCurve

    curve = AbbottFirestoneCurve(surface, nbins=100_000)
    return {
        "Vmp": curve.vmp(10),
        "Vmc": curve.vmc(10, 80),
        "Vvc": curve.vvc(10, 80),
        "Vvv": curve.vvv(80),
    }


def _volume_tolerances(heights):
    """Two ranks' worth of Smc, per volume parameter.

    surfalize interpolates Smc linearly at material ratios i / (n - 1); travmap
    uses the exact step function (the ceil(mr n)-th largest height). The two
    pick c about one rank apart, and dVm/dc = -mr, dVv/dc = 1 - mr: on a
    3,800-sample ring that is 0.7 % of Vmp, more than the classes' 2e-3.
    """
    d = -np.sort(-np.asarray(heights).ravel())

    def spread(ratio):
        k = smc_index(ratio, d.size)
        return d[max(k - 2, 0)] - d[min(k + 2, d.size - 1)]

    s10, s80 = spread(0.1), spread(0.8)
    return {
        "Vmp": 0.1 * s10,
        "Vmc": 0.8 * s80 + 0.1 * s10,
        "Vvc": 0.9 * s10 + 0.2 * s80,
        "Vvv": 0.2 * s80,
    }


@pytest.mark.parametrize("dx,dy", [(0.005, 0.005), (0.004, 0.006)])
def test_surfalize_on_unmasked_rectangles(dx, dy):
    rng = np.random.default_rng(11)
    z = gaussian_filter(rng.standard_normal((90, 120)), 2.0) * 1e-3 + 1e-3 * np.linspace(0, 1, 120)
    ours = areal_parameters(z, dx, dy, level="plane")
    s = _oracle(z, dx, dy)
    for key in (*HEIGHT_KEYS, "Sdq", "Sdr"):
        assert ours[key] == pytest.approx(getattr(s, key)(), rel=1e-9), key
    oracle, tol = _oracle_volumes(s), _volume_tolerances(s.data)
    for key in VOLUME_KEYS:
        assert abs(ours[key] - oracle[key]) <= max(tol[key], 2e-3 * oracle[key]), key


def test_surfalize_on_ring_masks():
    rng = np.random.default_rng(12)
    res = 0.005
    mask = ring(0.36, 0.40, res)
    z = gaussian_filter(rng.standard_normal(mask.shape), 1.5) * 1e-3
    z[mask.shape[0] // 2 + 75 :, 70:90] = np.nan  # a hole in the ring
    ours = areal_parameters(z, res, mask=mask, level="plane", min_coverage=0.5)
    valid = mask & np.isfinite(z)
    s = _oracle(np.where(valid, z, 0.0), res, res, excluded=~valid)
    for key in HEIGHT_KEYS:
        assert ours[key] == pytest.approx(getattr(s, key)(), rel=1e-9), key
    oracle, tol = _oracle_volumes(s), _volume_tolerances(s.data[valid])
    for key in VOLUME_KEYS:
        assert abs(ours[key] - oracle[key]) <= max(tol[key], 2e-3 * oracle[key]), key
