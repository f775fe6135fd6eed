"""ROS 2 recordings: the topics and frames `travmap replay --source ros2` reads and
`travmap export ros2` writes (defaults: a RealSense camera's ``ros2 bag record -s mcap``)."""

from __future__ import annotations

from pydantic import Field

from travmap.config.base import PositiveFloat, _Section


class Ros2Config(_Section):
    """Topic names and frames of a ROS 2 bag (MCAP). Depth images (16UC1 mm or 32FC1 m) with
    their CameraInfo, or a rectified stereo pair through SGBM; wheel odometry; gravity from an
    IMU; optional fixes and adhesion measurements. The camera's mount on the body is read from
    /tf_static (``body_frame`` -> the image's frame) when the bag has it, else it is the
    ``camera`` section's mount."""

    depth_topic: str = Field(
        "/camera/camera/depth/image_rect_raw", description="sensor_msgs/Image depth (16UC1, 32FC1)."
    )
    depth_info_topic: str = Field(
        "/camera/camera/depth/camera_info", description="sensor_msgs/CameraInfo of the depth."
    )
    left_topic: str = Field(
        "/camera/camera/infra1/image_rect_raw",
        description="Left image of a rectified pair (mono8, rgb8, bgr8); used without depth.",
    )
    left_info_topic: str = Field(
        "/camera/camera/infra1/camera_info", description="CameraInfo of the left image."
    )
    right_topic: str = Field(
        "/camera/camera/infra2/image_rect_raw", description="Right image of the rectified pair."
    )
    right_info_topic: str = Field(
        "/camera/camera/infra2/camera_info",
        description="CameraInfo of the right image; its P[0, 3] = -fx * baseline.",
    )
    odometry_topic: str = Field("/odom", description="nav_msgs/Odometry of the wheels.")
    odometry_frame: str = Field(
        "odom", description="The frame the odometry must be in (its header.frame_id)."
    )
    body_frame: str = Field(
        "base_link", description="The robot's body frame B (odometry child, mount parent)."
    )
    imu_topic: str = Field(
        "/camera/camera/imu", description="sensor_msgs/Imu: gravity from its linear acceleration."
    )
    fix_topic: str = Field(
        "/fix", description="sensor_msgs/NavSatFix of the prism (optional; WGS84 -> the CRS)."
    )
    adhesion_topic: str = Field(
        "/adhesion/measured",
        description="travmap_msgs/AdhesionMeasurement of the robot's adhesion sensors (optional).",
    )
    depth_scale_m: PositiveFloat = Field(
        0.001, description="Metres per count of a 16UC1 depth image (RealSense: 1 mm)."
    )
    depth_encoding: str = Field(
        "32FC1",
        pattern="^(32FC1|16UC1)$",
        description="Encoding `travmap export ros2` writes depth in: 32FC1 (m, exact) or 16UC1 (mm).",
    )
