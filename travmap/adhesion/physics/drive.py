"""The drive over the wall's relief: how steep an edge each wheel meets ahead (step H).

A wheel pressed onto the wall by its load N_k and rolling forward meets the relief as its
centre path: z_c(s) = max_t h(t) + sqrt(r^2 - (t - s)^2) along its track, the height of a
sphere of radius r resting on the height profile h, touching it at the t that attains the max.
There the contact's normal leans back from the wall normal by theta = asin((t - s) / r) (on an
edge of height h met from the flat, acos((r - h) / r)), and a driven wheel with
friction mu there pushes the chassis forward by N_k tan(atan(mu) - theta): mu N_k on a flat
wall, nothing at theta = atan(mu), and below that it must itself be pushed over the edge. The
drive margin of step G (:func:`travmap.adhesion.physics.model._mechanics`) sums that over the
wheels against gravity and the seal's friction: a wheel facing a ledge it cannot roll over
stalls the robot (the simulated robot grinds on, and on a wall it then slides).

Frames and units: poses (x_m, y_m, yaw_rad) in the map frame M, the drive along body +x; wheel
centres in B (m); heights [row, col] = [iy, ix] with cell (iy, ix) centred at origin +
((ix + 0.5) res, (iy + 0.5) res); angles in radians.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from travmap.adhesion.physics.kernel import _bilinear

DRIVE_LOOKAHEAD_M = 0.02  # how far along its track, either way, a wheel's contact angle is taken
DRIVE_STEP_M = 0.001  # the centre path's sampling along the track


def wheel_contact_angles(
    surface_m: np.ndarray,
    origin_m: tuple[float, float],
    resolution_m: float,
    poses: np.ndarray,
    wheel_xy_m: np.ndarray,
    wheel_radius_m: float,
    lookahead_m: float = DRIVE_LOOKAHEAD_M,
) -> np.ndarray:
    """(N, 3) the steepest contact angle (rad, >= 0) each of the three wheels meets within
    ``lookahead_m`` of it along its track (behind too: a robot driving here met what lies just
    behind), driving along body +x from each pose (N, 3), against the chassis' own slope along
    the drive there (the plane through the three wheel centres): 0 on any plane, where the
    whole robot stands on the slope. Heights (ny, nx) bilinear between cell
    centres, clamped at the edges."""
    poses = np.ascontiguousarray(poses, dtype=np.float64)
    out = np.zeros((poses.shape[0], wheel_xy_m.shape[0]))
    _contact_angles(
        np.ascontiguousarray(surface_m, dtype=np.float64), float(origin_m[0]),
        float(origin_m[1]), float(resolution_m), poses,
        np.ascontiguousarray(wheel_xy_m, dtype=np.float64), float(wheel_radius_m),
        float(lookahead_m), out,
    )  # fmt: skip
    return out


@numba.njit(cache=True, nogil=True)
def _centre_path(
    h, x0, y0, res, px, py, c, s_, r, lookahead, profile, path, angle
):  # pragma: no cover
    """The sphere's centre height (``path``) and its contact angle (``angle``: from the wall
    normal toward the drive, of the line from the contact to the centre) at DRIVE_STEP_M steps
    along the track, from ``lookahead`` behind (px, py) to ``lookahead`` beyond it; ``profile``
    a work buffer of the height profile at the track's samples."""
    dt = min(res, DRIVE_STEP_M)
    m = profile.shape[0]
    t0 = -lookahead - r
    for j in range(m):
        t = t0 + j * dt
        profile[j] = _bilinear(h, x0, y0, res, px + c * t, py + s_ * t)
    for q in range(path.shape[0]):
        s = -lookahead + q * DRIVE_STEP_M
        best = -np.inf
        at = -1
        # only the samples within the sphere's reach, r either side of it (ascending, as all)
        j0 = max(int(math.floor((s - r - t0) / dt)) - 1, 0)
        j1 = min(int(math.ceil((s + r - t0) / dt)) + 1, m - 1)
        for j in range(j0, j1 + 1):
            d = t0 + j * dt - s
            if d * d <= r * r:
                v = profile[j] + math.sqrt(r * r - d * d)
                if v > best:
                    best, at = v, j
        path[q] = best
        ahead = t0 + at * dt - s
        if 0 < at < m - 1:  # the touch between samples: the vertex of a parabola through three
            z0 = _resting(profile[at - 1], t0 + (at - 1) * dt - s, r)
            z2 = _resting(profile[at + 1], t0 + (at + 1) * dt - s, r)
            curvature = z0 - 2.0 * best + z2
            if curvature < 0.0:
                ahead += dt * min(max(0.5 * (z0 - z2) / curvature, -0.5), 0.5)
        angle[q] = math.asin(max(min(ahead / r, 1.0), -1.0))


@numba.njit(cache=True, nogil=True)
def _resting(height, d, r):  # pragma: no cover - compiled
    """The sphere centre's height when it rests on a point ``d`` along the track from it."""
    return height + math.sqrt(r * r - d * d) if d * d <= r * r else -1e9


@numba.njit(cache=True, nogil=True)
def _contact_angles(h, x0, y0, res, poses, wheels, r, lookahead, out):  # pragma: no cover
    """The loop of :func:`wheel_contact_angles` (``out`` (N, 3) zeros on entry)."""
    n_s = 2 * int(round(lookahead / DRIVE_STEP_M)) + 1
    paths = np.empty((3, n_s))
    angles = np.empty((3, n_s))
    profile = np.empty(int(math.ceil((2.0 * lookahead + 2.0 * r) / min(res, DRIVE_STEP_M))) + 1)
    x1, y1 = wheels[0, 0], wheels[0, 1]
    x2, y2 = wheels[1, 0], wheels[1, 1]
    x3, y3 = wheels[2, 0], wheels[2, 1]
    det = x1 * (y2 - y3) - y1 * (x2 - x3) + (x2 * y3 - x3 * y2)
    for i in range(poses.shape[0]):
        c, s_ = math.cos(poses[i, 2]), math.sin(poses[i, 2])
        for k in range(3):
            bx, by = wheels[k, 0], wheels[k, 1]
            px = poses[i, 0] + c * bx - s_ * by
            py = poses[i, 1] + s_ * bx + c * by
            _centre_path(h, x0, y0, res, px, py, c, s_, r, lookahead, profile, paths[k], angles[k])
        for q in range(n_s):
            # the chassis' slope along the drive with the robot moved by this step: the plane
            # through the three wheel centres there
            z1, z2, z3 = paths[0, q], paths[1, q], paths[2, q]
            tilt = math.atan((z1 * (y2 - y3) - y1 * (z2 - z3) + (z2 * y3 - z3 * y2)) / det)
            for k in range(3):
                if angles[k, q] - tilt > out[i, k]:
                    out[i, k] = angles[k, q] - tilt


def drive_traction_n(wheel_loads_n: np.ndarray, contact_angles_rad: np.ndarray, mu: float):
    """(N,) what the wheels push the chassis forward with (N): sum_k N_k tan(atan(mu) - theta_k)
    over wheels with a positive load (a lifted wheel neither drives nor is pushed)."""
    loads = np.maximum(np.asarray(wheel_loads_n, dtype=float), 0.0)
    return (loads * np.tan(math.atan(mu) - np.asarray(contact_angles_rad))).sum(axis=1)
