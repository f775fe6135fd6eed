"""Region kernels: the pixel-centre rule, inclusive radii, orientation in [row, col]."""

import math

import numpy as np
import pytest

from travmap.config import FeatureConfig, RobotGeometry
from travmap.surface.masks import disc, kernel_from_config, pie, rectangle, ring, seal_ring, spokes


def test_ring_is_odd_centred_and_has_the_annulus_area():
    k = seal_ring(RobotGeometry(), 0.005)
    assert k.shape == (161, 161)
    assert k.sum() == 3844  # pixel centres in 0.36 <= r <= 0.40 m at 5 mm
    assert k.sum() * 0.005**2 == pytest.approx(math.pi * (0.40**2 - 0.36**2), rel=0.01)
    assert not k[80, 80]
    np.testing.assert_array_equal(k, k[::-1, :])
    np.testing.assert_array_equal(k, k[:, ::-1])
    np.testing.assert_array_equal(k, k.T)


def test_ring_is_inclusive_at_both_radii():
    k = ring(1.0, 2.0, 1.0)
    assert k.shape == (5, 5)
    c = 2
    assert k[c, c + 1] and k[c, c + 2] and k[c + 2, c] and k[c - 1, c]  # r = 1 and r = 2 exactly
    assert not k[c, c] and not k[c + 2, c + 2]  # r = 0 and r = 2.83
    assert k[c + 1, c + 1]  # r = 1.41


def test_non_square_cells():
    k = ring(0.36, 0.40, 0.004, 0.008)
    assert k.shape == (101, 201)  # rows = y with dy = 8 mm, cols = x with dx = 4 mm


def test_disc_and_rectangle():
    assert disc(0.02, 0.01).sum() == 13
    r = rectangle(0.05, 0.03, 0.01)
    assert r.shape == (3, 5) and r.all()  # 5 columns along x (the heading), 3 rows along y
    turned = rectangle(0.05, 0.03, 0.01, yaw_rad=math.pi / 2)
    assert turned.shape == (5, 3) and turned.all()


def test_pie_sector_orientation_follows_row_is_plus_y():
    k = pie(0.17, 0.36, 0.01, 6, [0])  # sector 0 centred on +y (90 deg)
    c = k.shape[0] // 2
    assert k[c + 25, c]  # 0.25 m up (+y is increasing row)
    assert not k[c - 25, c]
    assert not k[c, c + 25]
    yawed = pie(0.17, 0.36, 0.01, 6, [0], yaw_rad=-math.pi / 2)  # now centred on +x
    assert yawed[c, c + 25] and not yawed[c + 25, c]
    full = pie(0.17, 0.36, 0.01, 6, range(6))
    np.testing.assert_array_equal(full, ring(0.17, 0.36, 0.01))
    # The six sectors partition the annulus.
    parts = sum(pie(0.17, 0.36, 0.01, 6, [s]).astype(int) for s in range(6))
    assert parts.max() == 1


def test_spokes_lie_between_chambers():
    k = spokes(0.17, 0.36, 0.005, 6, 0.02)
    c = k.shape[0] // 2
    a = math.radians(120.0)  # first spoke between chambers at 90 and 150 deg
    r = 0.25 / 0.005
    assert k[c + round(r * math.sin(a)), c + round(r * math.cos(a))]
    assert not k[c + round(r), c]  # the middle of chamber 0
    assert k.sum() == pytest.approx(6 * 0.02 * 0.19 / 0.005**2, rel=0.15)


def test_kernel_from_config_uses_robot_geometry():
    geo = RobotGeometry(outer_seal_inner_radius_m=0.30, outer_seal_outer_radius_m=0.35)
    k = kernel_from_config(FeatureConfig(), geo, 0.005)
    np.testing.assert_array_equal(k, ring(0.30, 0.35, 0.005))
    for kind in ("disc", "rectangle", "pie", "spokes"):
        assert kernel_from_config(FeatureConfig(mask_kind=kind), geo, 0.01).any()


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: ring(0.4, 0.36, 0.005), "outer_radius_m must exceed"),
        (lambda: ring(0.3, 0.4, -0.005), "resolution_m must be positive"),
        (lambda: ring(-0.1, 0.4, 0.005), "inner_radius_m"),
        (lambda: pie(0.1, 0.3, 0.01, 6, [6]), "sectors"),
        (lambda: rectangle(0.0, 1.0, 0.01), "width_m and height_m"),
        (lambda: spokes(0.1, 0.3, 0.01, 6, 0.0), "width_m"),
    ],
)
def test_bad_arguments(call, match):
    with pytest.raises(ValueError, match=match):
        call()
