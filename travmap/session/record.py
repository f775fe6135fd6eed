"""What a session accumulates for its report: the tracker timeline, the advisories, the drop-offs and
the predicted-against-actual S_A along the driven path; and the log channels it writes.

Memory stays bounded on a long session (the log holds everything): the timeline is thinned past
TIMELINE_MAX_ENTRIES, the advisory list keeps the latest ADVISORIES_KEPT changes (all counted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from travmap.io import topics
from travmap.io.files import json_safe

TIMELINE_MAX_ENTRIES = 20_000
SNAPSHOT_MAX_CELLS = 1_000_000  # map snapshots in the log are decimated beyond this
ADVISORIES_KEPT = 2_000


class AlongPathError:
    """Predicted (the map's prior under the seal) against actual S_A, accumulated per measurement."""

    def __init__(self):
        self.measured = self.samples = 0
        self.sum = self.sum_sq = self.sum_abs = 0.0

    def add(self, predicted: float | None, actual: float | None) -> None:
        if actual is None or not math.isfinite(actual):
            return
        self.measured += 1
        if predicted is None or not math.isfinite(predicted):
            return
        e = predicted - actual
        self.samples += 1
        self.sum, self.sum_sq, self.sum_abs = (
            self.sum + e,
            self.sum_sq + e * e,
            self.sum_abs + abs(e),
        )

    def summary(self) -> dict:
        if not self.samples:
            return {"samples": 0}
        n = self.samples
        return {
            "samples": n,
            "share_of_path_predicted": n / max(self.measured, 1),
            "mse": self.sum_sq / n,
            "mae": self.sum_abs / n,
            "bias": self.sum / n,
        }


@dataclass
class SessionRecord:
    """The session's history for the report and figures."""

    timeline: list[dict] = field(default_factory=list)
    advisories: list[dict] = field(default_factory=list)
    advisory_counts: dict[str, int] = field(default_factory=dict)
    drop_offs: list[dict] = field(default_factory=list)
    along_path: AlongPathError = field(default_factory=AlongPathError)

    def add_timeline(self, entry: dict) -> None:
        self.timeline.append(entry)
        if len(self.timeline) > TIMELINE_MAX_ENTRIES:
            half = (
                len(self.timeline) // 2
            )  # every other one of the older half: the whole run, coarser
            self.timeline[:half] = self.timeline[:half:2]

    def add_advisory(self, entry: dict) -> None:
        self.advisories.append(entry)
        kind = entry["kind"]
        self.advisory_counts[kind] = self.advisory_counts.get(kind, 0) + 1
        if len(self.advisories) > ADVISORIES_KEPT:
            del self.advisories[: len(self.advisories) - ADVISORIES_KEPT]


class SessionChannels:
    """The session's own log channels (under topics.OWN_PREFIX); a no-op without a writer."""

    def __init__(self, snapshot_every_s: float):
        self.writer = None
        self.snapshot_every_s = snapshot_every_s
        self._last_snapshot_s = -math.inf

    def attach(self, writer) -> None:
        self.writer = writer

    def json(self, topic: str, time_s: float, data: dict) -> None:
        if self.writer is not None:
            self.writer.write_json(
                topic, int(round(time_s * 1e9)), json_safe(data), topics.SCHEMAS[topic]
            )

    def pose(self, time_s: float, T_map_body: np.ndarray, covariance_gtsam: np.ndarray) -> None:
        """The smoothed pose the frame was fused at: /tf, /travmap/pose and its covariance.

        covariance_gtsam: 6x6 over (rotation, translation) in the body frame B (gtsam's
        Pose3 order); logged over (x, y, z, roll, pitch, yaw) in M (ROS's order).
        """
        if self.writer is None:
            return
        t_ns = int(round(time_s * 1e9))
        self.writer.write_transform(
            topics.TF, t_ns, T_map_body, topics.MAP_FRAME, topics.BODY_FRAME
        )
        self.writer.write_pose(topics.POSE, t_ns, T_map_body, topics.MAP_FRAME)
        R = T_map_body[:3, :3]
        to_map = np.zeros((6, 6))
        to_map[:3, 3:] = R  # translation (gtsam rows 3-5) first, in M
        to_map[3:, :3] = R
        covariance = to_map @ covariance_gtsam @ to_map.T
        self.json(topics.POSE_COVARIANCE, time_s, {"covariance": covariance.ravel().tolist()})

    def snapshot(self, time_s: float, grid, elevation_map, trajectory=None) -> None:
        """The grid's version every frame; the grid, the map (decimated) and ``trajectory()`` (a
        callable giving the (N, 3) smoothed poses, called only then) every snapshot_every_s."""
        if self.writer is None:
            return
        t_ns = int(round(time_s * 1e9))
        self.json(
            topics.PREDICTION,
            time_s,
            {"grid_version": grid.version, "cells_known": int(grid.layers["known"].sum())},
        )
        if time_s - self._last_snapshot_s < self.snapshot_every_s:
            return
        self._last_snapshot_s = time_s
        poses = trajectory() if trajectory is not None else None  # only when a snapshot is due
        if poses is not None and len(poses):
            self.writer.write_trajectory(topics.TRAJECTORY, t_ns, poses, topics.MAP_FRAME)
        self.writer.write_grid(
            topics.GRID,
            t_ns,
            {k: grid.layers[k] for k in ("s_a", "s_a_lo", "s_a_hi", "p_dropoff")},
            grid.resolution_m,
            grid.origin_m,
        )
        m = elevation_map
        elevation, step = m.overview("elevation", SNAPSHOT_MAX_CELLS)
        variance, _ = m.overview("variance", SNAPSHOT_MAX_CELLS)
        self.writer.write_grid(
            topics.ELEVATION,
            t_ns,
            {"elevation": elevation, "sigma": np.sqrt(variance)},
            m.resolution_m * step,
            m.origin_m,
        )
