"""Where the mapped wall departs most from its plane on a seal's ring."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap.surface.departure import ring_departure

RES = 0.005
N = 201  # a 1.005 m window, its middle cell centred on the origin


def _window(lump_xy=(-0.38, 0.0), height_m=0.03, radius_m=0.1, tilt=(0.0, 0.0), noise_m=0.0):
    """Heights [row = y, col = x] of a window centred on (0, 0): a plane of slopes ``tilt``, a
    dome (cos^2) of ``height_m`` (+ lump, - pit) and ``radius_m`` at ``lump_xy``, noise."""
    c = (np.arange(N) - N // 2) * RES
    x, y = np.meshgrid(c, c)
    h = tilt[0] * x + tilt[1] * y
    r = np.hypot(x - lump_xy[0], y - lump_xy[1])
    h = h + np.where(r <= radius_m, height_m * np.cos(np.pi / 2 * r / radius_m) ** 2, 0.0)
    h = h + np.random.default_rng(3).normal(0.0, noise_m, h.shape) if noise_m else h
    return h, (-(N // 2) * RES - RES / 2, -(N // 2) * RES - RES / 2)


def _find(h, origin, min_departure_m=0.005):
    return ring_departure(h, origin, RES, np.zeros(2), 0.36, 0.40, min_departure_m)


def test_a_lump_beside_the_seal_is_found_where_it_crosses_the_ring_with_its_height():
    """A 30 mm dome of 0.1 m radius centred on the ring's left (-0.38, 0): the worst ring cell
    is at its top (within the 1 mm noise), departing by ~+30 mm (the plane, fitted again without it, stays level)."""
    h, origin = _window(noise_m=0.001)
    place, departure = _find(h, origin)
    assert 0.36 - RES <= np.hypot(*place) <= 0.40 + RES
    assert np.hypot(place[0] + 0.38, place[1]) <= 0.025  # within 1 mm noise of its top
    assert departure == pytest.approx(0.03, abs=0.004)


def test_a_pit_departs_downward_and_noise_alone_or_an_unmapped_ring_says_nothing():
    h, origin = _window(lump_xy=(0.0, 0.4), height_m=-0.025, noise_m=0.001)
    place, departure = _find(h, origin)
    assert np.hypot(place[0], place[1] - 0.4) <= 0.025 and departure == pytest.approx(
        -0.025, abs=0.004
    )
    flat, origin = _window(height_m=0.0, noise_m=0.001)
    assert _find(flat, origin) is None  # 5 mm is five noise deviations: no departure
    assert _find(h, origin, min_departure_m=0.05) is None  # a smaller one does not count
    unmapped = h.copy()
    unmapped[:, : N // 2 + 10] = np.nan  # the ring's left half and more
    assert _find(unmapped, origin) is None


@settings(max_examples=15, deadline=None)
@given(
    tilt=st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)),
    angle=st.floats(0.0, 2 * np.pi),
)
def test_where_the_lump_is_found_does_not_depend_on_the_walls_tilt(tilt, angle):
    """The plane is removed first: the same lump (at any bearing on the ring) on a wall tilted
    by up to 0.2 (11 deg) either way is found at the same place with the same height."""
    lump = (0.38 * np.cos(angle), 0.38 * np.sin(angle))
    level = _find(*_window(lump_xy=lump))
    tilted = _find(*_window(lump_xy=lump, tilt=tilt))
    assert level is not None and tilted is not None
    assert np.hypot(*(level[0] - lump)) <= 1.5 * RES  # the dome's top
    assert np.hypot(*(tilted[0] - level[0])) <= 1.5 * RES
    assert tilted[1] == pytest.approx(level[1], abs=0.002)
