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

# How far to either side of the chassis axis (m) the seal-wide rig's outer pairs sit: one pair
# sees a band about 0.26 m wide, so three side by side span the seal's 0.8 m.
NEAR_FIELD_RIG_SPACING_M = 0.26


def near_field_rig(
    spacing_m: float = NEAR_FIELD_RIG_SPACING_M, frame_rate_hz: float = 2.0
) -> list[dict]:
    """Three near-field pairs side by side on the chassis front (``near_left``, ``near``,
    ``near_right``, ``spacing_m`` apart along the body's y axis), so that the band they see
    together spans the seal's width: every part of the seal ring of a pose ahead is then seen by
    a near camera before the seal gets there, not only its front and back arcs. Each pair is
    :data:`NEAR_FIELD_CAMERA` at ``frame_rate_hz`` (2 Hz: a point of the band stays in view
    for about 5 s at 0.05 m/s, about 10 frames)."""
    x_m, _, z_m = NEAR_FIELD_CAMERA["mount_position_m"]
    return [
        dict(NEAR_FIELD_CAMERA, name=name, mount_position_m=[x_m, y_m, z_m],
             frame_rate_hz=frame_rate_hz)
        for name, y_m in (("near_left", spacing_m), ("near", 0.0), ("near_right", -spacing_m))
    ]  # fmt: skip
