"""A camera frame as every source delivers it (the live simulator or a recorded log)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Frame:
    """One stereo camera frame.

    time_s: since the mission start; depth_m: (H, W) float32 depth along the
    optical axis (m), NaN invalid, or None when only images were recorded;
    left/right: (H, W) uint8 grey images or None; K: 3x3 intrinsics (px) of the
    left camera, OpenCV frame (x right, y down, z forward); baseline_m: stereo
    baseline; T_body_cam: the mount (4x4); T_map_body_true: the true pose when
    the source knows it (simulation), else None; camera: the name of the camera
    that took it (None: the config's first camera).
    """

    time_s: float
    depth_m: np.ndarray | None
    left: np.ndarray | None
    right: np.ndarray | None
    K: np.ndarray
    baseline_m: float
    T_body_cam: np.ndarray
    T_map_body_true: np.ndarray | None = None
    camera: str | None = None
