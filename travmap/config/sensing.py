"""The robot's camera: pinhole intrinsics (OpenCV frame C), mount on the body, stereo noise model."""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field, field_validator, model_validator

from travmap.config.base import NonNegativeFloat, PositiveFloat, _Section

CAMERA_NAME_PATTERN = r"^[a-z][a-z0-9_]{0,31}$"
SUBPIXEL_STEPS = 16  # OpenCV's SGBM disparity: fixed point with 4 fractional bits
# median (true - measured) disparity per sixteenth of a pixel of the measured one, default
# matcher (5 px block, 3-way) on the simulator's frames: tools/calibrate_sgbm.py
SGBM_SUBPIXEL_CORRECTION_PX = (
    0.105, 0.225, 0.257, 0.251, 0.220, 0.182, 0.136, 0.092,
    0.042, -0.012, -0.058, -0.091, -0.108, -0.107, -0.069, -0.018,
)  # fmt: skip


class CameraConfig(_Section):
    """Stereo camera: pinhole intrinsics (OpenCV frame C), mount on the body, noise model.

    Camera frame C: x right, y down, z along the optical axis. The mount is given
    in the body frame B; the optical axis looks along B +x turned by ``yaw_deg``
    about B z, pitched down toward the wall by ``pitch_deg``.
    """

    name: str = Field(
        "front",
        pattern=CAMERA_NAME_PATTERN,
        description="The camera's name (lower case, digits, _): its log topics "
        "(/cameras/NAME/... for every camera but the first, which keeps /camera/...), its "
        "frame id and its counts in the report.",
    )
    width_px: int = Field(480, ge=16, description="Image width (px).")
    height_px: int = Field(360, ge=16, description="Image height (px).")
    vertical_fov_deg: float = Field(
        60.0, gt=1, lt=170, description="Vertical field of view; sets fy = (H/2)/tan(fov/2) (deg)."
    )
    fx_px: float | None = Field(None, gt=0, description="Focal length x (px); default fy_px.")
    fy_px: float | None = Field(
        None, gt=0, description="Focal length y (px); default from vertical_fov_deg."
    )
    cx_px: float | None = Field(None, description="Principal point x (px); default (W - 1)/2.")
    cy_px: float | None = Field(None, description="Principal point y (px); default (H - 1)/2.")
    baseline_m: PositiveFloat = Field(0.12, description="Stereo baseline b (m).")
    mount_position_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.50), description="Left camera centre in the body frame B (m)."
    )
    pitch_deg: float = Field(
        35.0, ge=0, le=90, description="Optical axis pitched down from the B x-y plane (deg)."
    )
    yaw_deg: float = Field(
        0.0,
        ge=-180,
        le=180,
        description="Optical axis turned about B z from B +x toward B +y before the pitch "
        "(deg): 0 looks ahead, 180 behind.",
    )
    disparity_noise_px: PositiveFloat = Field(
        0.2, description="Disparity noise sigma_d of the stereo matcher (px)."
    )
    pixel_noise_px: PositiveFloat = Field(
        0.3, description="Lateral pixel quantisation noise sigma_px (px)."
    )
    min_depth_m: PositiveFloat = Field(0.2, description="Depths below this are invalid (m).")
    max_depth_m: PositiveFloat = Field(3.0, description="Depths beyond this are invalid (m).")
    frame_rate_hz: PositiveFloat = Field(
        2.0,
        description="Camera frame rate (Hz); at 0.05 m/s, 2 Hz is a frame every 2.5 cm of travel.",
    )
    depth_quantum_m: NonNegativeFloat = Field(
        1e-4,
        description="Depth output resolution (m); 0 = unquantised. Far below the stereo noise.",
    )
    sgbm_num_disparities: int = Field(
        96, ge=16, description="SGBM disparity range (px), multiple of 16."
    )
    sgbm_block_size: int = Field(5, ge=1, description="SGBM block size (px), odd.")
    sgbm_subpixel_correction_px: tuple[float, ...] = Field(
        SGBM_SUBPIXEL_CORRECTION_PX,
        description="Added to an SGBM disparity by its fractional part in sixteenths of a pixel "
        "(16 values, for fractions 0/16 .. 15/16; empty: none): SGBM's sub-pixel interpolation "
        "locks toward whole pixels, -0.26 to +0.08 px by the fraction, -0.065 px on average "
        "(about 1 mm of depth at 0.8 m with the default camera). The default is measured on the "
        "simulator's frames with the default matcher settings (tools/calibrate_sgbm.py); "
        "calibrate it for another block size or a real camera.",
    )
    sgbm_edge_erosion_px: int = Field(
        3,
        ge=0,
        description="SGBM matches within this many pixels of an unmatched one are dropped: a "
        "matching window that straddles an edge (the wall's end, a hole SGBM cannot match) "
        "drags the near side's disparity across it. On the simulator's frames the wall's edge "
        "otherwise maps up to 10 mm off (0: keep them).",
    )
    sgbm_correlated_pixels: PositiveFloat | None = Field(
        None,
        description="Neighbouring SGBM pixels that share one matching error (the matching window "
        "and the smoothing make it spread; null: sgbm_block_size^2): a cell's points from one "
        "matched frame count as max(n / this, 1) measurements, not n. Measured on the "
        "simulator's frames after the sub-pixel correction: about 40 px for the 5 px block "
        "(tools/calibrate_sgbm.py --check); a 5 mm cell holds fewer pixels of a frame than "
        "either, so its points count as one.",
    )
    sgbm_repeating_sigma_m: NonNegativeFloat = Field(
        0.0,
        description="The part of an SGBM cell height error that repeats from frame to frame (m): "
        "the matching error follows the texture under the window, so it stays while the same "
        "patch is in view and does not average out over frames. Added in quadrature to the "
        "cell sigma floor of frames matched by SGBM. Measured at the map's resolution by "
        "tools/calibrate_sgbm.py --floor-resolution-m (the near-field pair: 0.29 mm at 2 mm).",
    )
    align_to_map: bool = Field(
        False,
        description="Align each frame to the map's measured cells it overlaps before fusing it "
        "(a height offset, a tilt and an in-plane shift by weighted least squares; "
        "map.alignment_*): the pose error that differs from frame to frame then does not blur "
        "the fine detail. For a near-field camera over a map a far camera has started.",
    )
    occlusion_bound: bool = Field(
        False,
        description="Treat what this camera's rays pass over as an upper bound: a known cell "
        "more than map.occlusion_bound_sigma sigmas above a ray that went past it to hit the "
        "wall beyond takes the ray's height and is flagged censored (a camera sees a bug hole's "
        "rim and upper side, never its bottom). For a near-field camera looking steeply at a "
        "fine map; a ray trace per point.",
    )
    cell_sigma_floor_m: NonNegativeFloat | None = Field(
        None,
        description="This camera's floor of a cell's height sigma (m; null: "
        "map.cell_sigma_floor_m): the error of a cell's mean that does not average out depends "
        "on how finely the camera samples the cell.",
    )

    @field_validator("sgbm_num_disparities")
    @classmethod
    def _multiple_of_16(cls, v: int) -> int:
        if v % 16:
            raise ValueError(f"must be a multiple of 16 (got {v})")
        return v

    @field_validator("sgbm_subpixel_correction_px")
    @classmethod
    def _sixteen(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if len(v) not in (0, SUBPIXEL_STEPS):
            raise ValueError(
                f"give {SUBPIXEL_STEPS} values (one per sixteenth of a pixel) or none, got {len(v)}"
            )
        if any(not (math.isfinite(x) and abs(x) < 1.0) for x in v):
            raise ValueError(
                f"each correction must be finite and below 1 px in size, got {list(v)}"
            )
        return v

    @field_validator("sgbm_correlated_pixels")
    @classmethod
    def _at_least_one(cls, v: float | None) -> float | None:
        if v is not None and v < 1.0:
            raise ValueError(f"must be at least 1 (one pixel shares its own error), got {v}")
        return v

    @property
    def sgbm_correlated_points(self) -> float:
        """sgbm_correlated_pixels, or the block's area when it is not given (px)."""
        if self.sgbm_correlated_pixels is not None:
            return float(self.sgbm_correlated_pixels)
        return float(self.sgbm_block_size**2)

    @field_validator("sgbm_block_size")
    @classmethod
    def _odd(cls, v: int) -> int:
        if v % 2 == 0:
            raise ValueError(f"must be odd (got {v})")
        return v

    @model_validator(mode="after")
    def _depth_range(self) -> CameraConfig:
        if self.min_depth_m >= self.max_depth_m:
            raise ValueError(
                f"min_depth_m must be below max_depth_m (got {self.min_depth_m} >= {self.max_depth_m})"
            )
        return self

    @property
    def intrinsics(self) -> np.ndarray:
        """The 3x3 pinhole matrix K (px)."""
        fy = self.fy_px or (self.height_px / 2.0) / math.tan(
            math.radians(self.vertical_fov_deg) / 2
        )
        fx = self.fx_px or fy
        cx = self.cx_px if self.cx_px is not None else (self.width_px - 1) / 2.0
        cy = self.cy_px if self.cy_px is not None else (self.height_px - 1) / 2.0
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
