"""Polyline helpers: arc length, sampling, projection."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from travmap import polyline

L_PATH = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])


def test_progress_points_and_after():
    assert polyline.length(L_PATH) == pytest.approx(2.0)
    assert polyline.progress(L_PATH, np.array([0.5, 0.2])) == pytest.approx(0.5)
    assert polyline.progress(L_PATH, np.array([1.3, 0.5])) == pytest.approx(1.5)
    pts, heading = polyline.points_between(L_PATH, 0.5, 1.5, 0.5)
    np.testing.assert_allclose(pts, [[0.5, 0.0], [1.0, 0.0], [1.0, 0.5]])
    np.testing.assert_allclose(heading, [0.0, np.pi / 2, np.pi / 2])
    np.testing.assert_allclose(polyline.after(L_PATH, 0.5), [[1.0, 0.0], [1.0, 1.0]])
    np.testing.assert_allclose(polyline.points_at(L_PATH, [-1.0, 9.0])[0], [[0, 0], [1, 1]])


def test_progress_and_offset_of_many_points_are_each_points_own():
    points = np.array([[0.5, 0.2], [1.3, 0.5], [-1.0, 0.0], [2.0, 3.0]])
    s, offset = polyline.progress_and_offset(L_PATH, points)
    np.testing.assert_allclose(s, [0.5, 1.5, 0.0, 2.0])
    np.testing.assert_allclose(offset, [0.2, 0.3, 1.0, np.hypot(1.0, 2.0)])
    assert s.shape == offset.shape == (4,)
    for point, along in zip(points, s, strict=True):
        assert polyline.progress(L_PATH, point) == along


def test_splice_rejoins_the_path_beyond_the_detours_last_point():
    spliced = polyline.splice(L_PATH, np.array([0.2, 0.0]), np.array([[0.5, -0.3], [1.0, 0.4]]))
    np.testing.assert_allclose(spliced, [[0.2, 0.0], [0.5, -0.3], [1.0, 0.4], [1.0, 1.0]])
    # rejoining before a vertex keeps it; rejoining past the end leaves nothing after
    spliced = polyline.splice(L_PATH, np.array([0.0, 0.0]), np.array([[0.5, 0.3], [0.8, 0.0]]))
    np.testing.assert_allclose(spliced[-2:], [[1.0, 0.0], [1.0, 1.0]])
    spliced = polyline.splice(L_PATH, np.array([0.0, 0.0]), np.array([[1.2, 1.2]]))
    np.testing.assert_allclose(spliced, [[0.0, 0.0], [1.2, 1.2]])


def test_densify_keeps_every_vertex_with_its_outgoing_heading():
    pts, heading = polyline.densify(L_PATH, 0.4)
    for vertex in L_PATH:
        assert np.any(np.all(np.isclose(pts, vertex), axis=1))
    assert heading[0] == 0.0 and heading[-1] == pytest.approx(np.pi / 2)
    at_corner = np.flatnonzero(np.all(np.isclose(pts, [1.0, 0.0]), axis=1))[0]
    assert heading[at_corner] == pytest.approx(np.pi / 2)


@settings(max_examples=40)
@given(
    st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=6),
    st.floats(0.05, 1.0),
)
def test_densify_steps_are_short_and_the_length_is_kept(vertices, step):
    path = np.asarray(vertices)
    pts, _ = polyline.densify(path, step)
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    assert np.all(gaps <= step + 1e-9)
    assert gaps.sum() == pytest.approx(polyline.length(path), abs=1e-9)
