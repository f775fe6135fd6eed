"""Named camera set-ups that the benchmarks and the sensor study share (plain mappings of
``cameras[]`` keys, as a config file would give them)."""

from __future__ import annotations

# A close-range stereo pair of the RealSense D405 kind (18 mm baseline, best range 7-50 cm) on
# the chassis front, looking steeply at the wall just ahead of the seal's leading edge (#19).
NEAR_FIELD_CAMERA: dict = {
    "name": "near",
    "width_px": 640,
    "height_px": 480,
    "vertical_fov_deg": 58.0,
    "baseline_m": 0.018,
    "mount_position_m": [0.45, 0.0, 0.15],
    "pitch_deg": 60.0,
    "min_depth_m": 0.07,
    "max_depth_m": 0.5,
    "frame_rate_hz": 4.0,
    "disparity_noise_px": 0.1,
    "align_to_map": True,
    "occlusion_bound": True,
    "cell_sigma_floor_m": 0.00025,
    # its SGBM path, measured by tools/calibrate_sgbm.py --camera near --floor-resolution-m 0.002
    # (5 px block): the sub-pixel locking of this pair, the matching error's correlation area and
    # the part of a 2 mm cell's error that repeats from frame to frame
    "sgbm_subpixel_correction_px": [
        0.129,
        0.247,
        0.291,
        0.272,
        0.234,
        0.192,
        0.147,
        0.1,
        0.052,
        -0.004,
        -0.056,
        -0.101,
        -0.118,
        -0.062,
        -0.014,
        0.025,
    ],
    "sgbm_correlated_pixels": 133.0,
    "sgbm_repeating_sigma_m": 0.00029,
}
