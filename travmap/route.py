"""The route of a mission section: waypoints in the map frame M (m), for the session that plans on it
and the simulated robot that drives it."""

from __future__ import annotations

import numpy as np

from travmap import polyline
from travmap.errors import TravmapError


def mission_path(mission) -> np.ndarray:
    """Waypoints (K, 2) as (x, y) of a :class:`travmap.config.MissionConfig` (m, map frame)."""
    if mission.kind == "waypoints":
        pts = np.asarray(mission.waypoints_m, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise TravmapError("mission.waypoints_m: need at least two (x, y) waypoints")
        return pts
    x0, y0, x1, y1 = mission.region_m
    if x1 <= x0 or y1 <= y0:
        raise TravmapError(
            f"mission.region_m: need x_min < x_max and y_min < y_max, got {mission.region_m}"
        )
    lanes = np.arange(x0, x1 + 1e-9, mission.lane_spacing_m)
    points = []
    for k, x in enumerate(lanes):  # vertical lanes, alternating up and down the wall
        ys = (y0, y1) if k % 2 == 0 else (y1, y0)
        points += [(x, ys[0]), (x, ys[1])]
    return np.asarray(points)


def path_length(waypoints: np.ndarray) -> float:
    """Length of a waypoint path (m)."""
    return polyline.length(np.asarray(waypoints, dtype=float))
