"""Polylines in the map frame: arc length, sampling, projection. Numpy only (every stage may use it).

A polyline is a (K, 2) array of (x, y) vertices (m); arc length s runs from 0 at
the first vertex; headings are atan2(dy, dx) of the segment (rad).
"""

from __future__ import annotations

import math

import numpy as np


def check(path, name: str = "path") -> np.ndarray:
    """The polyline as a float (K, 2) array with K >= 1, or ValueError naming ``name``."""
    pts = np.asarray(path, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 1:
        raise ValueError(f"{name} must have shape (K, 2) with K >= 1, got {pts.shape}")
    return pts


def cumulative_length(path: np.ndarray) -> np.ndarray:
    """(K,) arc length at each vertex (m)."""
    seg = np.diff(path, axis=0)
    return np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])


def length(path: np.ndarray) -> float:
    """Total length (m)."""
    return float(cumulative_length(path)[-1])


def densify(path: np.ndarray, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Every vertex plus points at most ``step_m`` apart on each segment: (points (N, 2), headings (N,)).

    A point's heading is that of the segment it starts (the last point: the last segment's).
    Zero-length segments are skipped.
    """
    points, headings = [], []
    for a, b in zip(path[:-1], path[1:], strict=True):
        seg_len = float(np.hypot(*(b - a)))
        if seg_len == 0:
            continue
        n = max(int(math.ceil(seg_len / step_m)), 1)
        t = np.arange(n) / n
        points.append(a + t[:, None] * (b - a))
        headings.append(np.full(n, math.atan2(b[1] - a[1], b[0] - a[0])))
    last_heading = headings[-1][-1] if headings else 0.0
    points.append(path[-1:])
    headings.append(np.array([last_heading]))
    return np.vstack(points), np.concatenate(headings)


def points_at(path: np.ndarray, s_m) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 2) at arc lengths ``s_m`` (clipped to the path) and the headings there (N,)."""
    if len(path) < 2:
        s = np.atleast_1d(np.asarray(s_m, dtype=float))
        return np.repeat(path[:1], len(s), axis=0), np.zeros(len(s))
    seg = np.diff(path, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    s = np.clip(np.atleast_1d(np.asarray(s_m, dtype=float)), 0.0, cum[-1])
    i = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    t = (s - cum[i]) / np.maximum(seg_len[i], 1e-12)
    return path[i] + t[:, None] * seg[i], np.arctan2(seg[i, 1], seg[i, 0])


def points_between(path: np.ndarray, s0_m: float, s1_m: float, step_m: float):
    """:func:`points_at` every ``step_m`` from arc length s0 to s1 (at least one point)."""
    total = length(path)
    s = np.arange(max(s0_m, 0.0), min(s1_m, total) + 1e-9, step_m)
    if len(s) == 0:
        s = np.array([min(max(s0_m, 0.0), total)])
    return points_at(path, s)


def project(path: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points xy (..., 2), per segment (K-1,): the arc length of the segment's point nearest
    to each point, and the distance to it (m); both (..., K-1)."""
    xy = np.asarray(xy, dtype=float)[..., None, :]
    a, b = path[:-1], path[1:]
    seg = b - a
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    t = np.clip(np.sum((xy - a) * seg, axis=-1) / np.maximum(seg_len**2, 1e-12), 0.0, 1.0)
    nearest = a + t[..., None] * seg
    distance = np.hypot(*np.moveaxis(nearest - xy, -1, 0))
    return cumulative_length(path)[:-1] + t * seg_len, distance


def progress_and_offset(path: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points xy (..., 2): the arc length of the path's point nearest to each (m) and the
    distance to it (m); both (...,)."""
    s, distance = project(path, xy)
    nearest = np.argmin(distance, axis=-1)[..., None]
    return np.take_along_axis(s, nearest, -1)[..., 0], np.take_along_axis(distance, nearest, -1)[
        ..., 0
    ]


def progress(path: np.ndarray, xy: np.ndarray) -> float:
    """Arc length (m) of the point of ``path`` nearest to ``xy`` (2,)."""
    return float(progress_and_offset(path, xy)[0])


def after(path: np.ndarray, s_m: float) -> np.ndarray:
    """The vertices of ``path`` beyond arc length ``s_m``."""
    return path[cumulative_length(path) > s_m + 1e-6]


def splice(path: np.ndarray, start: np.ndarray, detour: np.ndarray) -> np.ndarray:
    """The path from ``start`` (2,) through the ``detour`` points (N, 2) that rejoin ``path`` at
    their last one, then on along ``path`` beyond the point where they rejoin it (its nearest
    point to the last detour point): the rest of a path a detour replaces, whatever earlier
    detour ``path`` itself holds. (M, 2) vertices."""
    detour = check(detour, "detour")
    resume_m = progress(path, detour[-1]) if len(path) >= 2 else 0.0
    return np.vstack([np.asarray(start, dtype=float)[None, :2], detour, after(path, resume_m)])
