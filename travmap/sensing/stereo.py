"""Stereo matching with OpenCV's StereoSGBM on rectified pairs, and the disparity noise it shows.

Rectified pairs: the right camera is ``baseline_m`` along the left camera's +x
with the same intrinsics (what the simulator renders, and what a calibrated,
rectified real pair gives). Depth z = f b / d for disparity d (px); NaN where
SGBM finds no match or the depth leaves [min_depth_m, max_depth_m].

SGBM's sub-pixel interpolation is biased toward whole pixels (pixel locking): its error is a
function of the disparity's fractional part, which the camera's
``sgbm_subpixel_correction_px`` table takes out (:func:`apply_subpixel_correction`).
"""

from __future__ import annotations

import numpy as np


class StereoMatcher:
    """SGBM with the configured disparity range and block size (:class:`CameraConfig`)."""

    def __init__(self, config):
        import cv2

        self.config = config
        block = config.sgbm_block_size
        self._sgbm = cv2.StereoSGBM_create(
            minDisparity=0,
            numDisparities=config.sgbm_num_disparities,
            blockSize=block,
            P1=8 * block * block,
            P2=32 * block * block,
            disp12MaxDiff=1,
            uniquenessRatio=10,
            speckleWindowSize=100,
            speckleRange=2,
            mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
        )

    def disparity(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Disparity (px, float32, sub-pixel, with the camera's sub-pixel correction), NaN where
        there is no match; [row, col] of the left image."""
        for name, image in (("left", left), ("right", right)):
            if image.ndim != 2 or image.dtype != np.uint8:
                raise ValueError(
                    f"{name} must be a 2-D uint8 grey image, got {image.dtype} {image.shape}"
                )
        if left.shape != right.shape:
            raise ValueError(f"left and right differ in shape: {left.shape} vs {right.shape}")
        raw = (
            self._sgbm.compute(left, right).astype(np.float32) / 16.0
        )  # OpenCV's fixed point, 4 bits
        matched = raw > 0
        if self.config.sgbm_edge_erosion_px > 0:  # a window across a match's edge fattens it
            import cv2

            size = 2 * self.config.sgbm_edge_erosion_px + 1
            kernel = np.ones((size, size), np.uint8)
            matched = cv2.erode(matched.astype(np.uint8), kernel, borderValue=1).astype(bool)
        disparity = np.where(matched, raw, np.nan)
        table = self.config.sgbm_subpixel_correction_px
        return apply_subpixel_correction(disparity, table) if len(table) else disparity

    def depth(
        self, left: np.ndarray, right: np.ndarray, K: np.ndarray, baseline_m: float
    ) -> np.ndarray:
        """Depth (m, float32) of the left image from a rectified pair."""
        disparity = self.disparity(left, right)
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = K[0, 0] * baseline_m / disparity
        valid = (depth >= self.config.min_depth_m) & (depth <= self.config.max_depth_m)
        return np.where(valid, depth, np.nan).astype(np.float32)


def apply_subpixel_correction(disparity: np.ndarray, offsets_px) -> np.ndarray:
    """``disparity`` (px, any shape, NaN = no match) plus ``offsets_px[k]`` where its fractional
    part is k / len(offsets_px) (SGBM's disparities are multiples of 1/16 px), float32."""
    offsets = np.asarray(offsets_px, dtype=np.float32)
    d = np.asarray(disparity, dtype=np.float32)
    steps = len(offsets)
    finite = np.isfinite(d)
    k = np.zeros(d.shape, dtype=np.int64)
    k[finite] = np.rint((d[finite] % 1.0) * steps).astype(np.int64) % steps
    return np.where(finite, d + offsets[k], np.nan).astype(np.float32)


def disparity_noise(
    depth_estimate: np.ndarray, depth_true: np.ndarray, K: np.ndarray, baseline_m: float
) -> dict:
    """Disparity error statistics of matched pixels against the true depth.

    Returns sigma_d (robust: 1.4826 MAD of the disparity error, px), the median
    error (px), the matched fraction and the gross-error fraction (|error| > 1 px).
    """
    f_b = K[0, 0] * baseline_m
    both = np.isfinite(depth_estimate) & np.isfinite(depth_true)
    if not both.any():
        raise ValueError("depth_estimate and depth_true share no valid pixel")
    err = f_b / depth_estimate[both] - f_b / depth_true[both]
    mad = np.median(np.abs(err - np.median(err)))
    return {
        "sigma_d_px": float(1.4826 * mad),
        "median_error_px": float(np.median(err)),
        "matched_fraction": float(both.sum() / np.isfinite(depth_true).sum()),
        "gross_error_fraction": float(np.mean(np.abs(err) > 1.0)),
    }
