"""The log's topics and their message shapes, once: producers (the simulator, the session) and
consumers (the mapper, the sources, the session) all import them from here.

JSON topics carry plain dicts (the same dict a live consumer gets and a replay reads back);
``SCHEMAS`` names each one's schema in the MCAP log. Times are seconds of simulated or recorded
time; positions in the map frame M unless a name says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

# --- inputs (what a robot records)
# T_base_link_camera (the mount) and T_geo_map (frame "geo": the configured CRS, E N H),
# foxglove.FrameTransform
TF_STATIC = "/tf_static"
CAMERA_FRAME, BODY_FRAME, MAP_FRAME, GEO_FRAME = "camera", "base_link", "map", "geo"
ODOMETRY = "/odometry"  # {"time_s", "x_m", "y_m", "yaw_rad"}: wheel odometry, odometry frame
INCLINOMETER = "/inclinometer"  # {"gravity_body": [x, y, z]}: gravity direction in B
GEO_FIX = "/georeference/fix"  # {"position_geo_m": [e, n, u], "sigma_m", "crs"}: the prism
ADHESION_MEASURED = "/adhesion/measured"  # what the robot's adhesion sensors say (s_a, ...)
CAMERA_CALIBRATION = "/camera/calibration"  # foxglove.CameraCalibration of the left camera
# the right camera of the pair: P[0, 3] = -fx * baseline (ROS convention), in the left's frame
CAMERA_RIGHT_CALIBRATION = "/camera/right/calibration"
CAMERA_DEPTH = "/camera/depth"  # foxglove.RawImage, 32FC1 metres
CAMERA_LEFT = "/camera/left"  # foxglove.RawImage, mono8
CAMERA_RIGHT = "/camera/right"  # foxglove.RawImage, mono8
# --- simulator ground truth and events
TRUTH_POSE = "/truth/pose"  # foxglove.PoseInFrame
TRUTH_ADHESION = "/truth/adhesion"  # the physics at the robot's pose, see adhesion_truth_message
DROP_OFF = "/events/drop_off"  # {"symptom", "causes", "pose", ...}: sim.world.DropOffEvent
# --- travmap's own outputs (a session ignores these when it replays a log that has them)
OWN_PREFIX = "/travmap/"
TF = "/tf"  # T_map_base_link of the smoothed pose (what the map is fused with), FrameTransform
POSE = "/travmap/pose"  # the smoothed body pose, foxglove.PoseInFrame
POSE_COVARIANCE = "/travmap/pose_covariance"  # its 6x6 covariance (messages.PoseCovariance)
TRAJECTORY = "/travmap/trajectory"  # the smoothed trajectory, foxglove.PosesInFrame
TRACKER = "/travmap/tracker"
PREDICTION = "/travmap/prediction"
ADVISORY = "/travmap/advisory"  # the one advisory channel: what the session told the robot
GRID = "/travmap/grid"
ELEVATION = "/travmap/elevation"

# Every camera but the first has its own namespace: /cameras/NAME/{depth,left,right,calibration,
# right/calibration}, frame id camera_NAME (the first keeps /camera/... and frame "camera").
CAMERAS_PREFIX = "/cameras/"

# Topics that make up a camera frame (images, calibration, mount, true pose), not JSON messages.
FRAME_TOPICS = frozenset(
    {
        CAMERA_DEPTH,
        CAMERA_LEFT,
        CAMERA_RIGHT,
        CAMERA_CALIBRATION,
        CAMERA_RIGHT_CALIBRATION,
        TF_STATIC,
        TRUTH_POSE,
    }
)


@dataclass(frozen=True)
class CameraTopics:
    """The log topics and TF frame id of one camera (see CAMERAS_PREFIX)."""

    depth: str
    left: str
    right: str
    calibration: str
    right_calibration: str
    frame_id: str


FIRST_CAMERA_TOPICS = CameraTopics(
    CAMERA_DEPTH, CAMERA_LEFT, CAMERA_RIGHT, CAMERA_CALIBRATION, CAMERA_RIGHT_CALIBRATION,
    CAMERA_FRAME,
)  # fmt: skip


def camera_topics(name: str, first: bool) -> CameraTopics:
    """The topics of camera ``name``; ``first``: it is the config's first camera."""
    if first:
        return FIRST_CAMERA_TOPICS
    base = f"{CAMERAS_PREFIX}{name}"
    return CameraTopics(
        f"{base}/depth", f"{base}/left", f"{base}/right", f"{base}/calibration",
        f"{base}/right/calibration", f"{CAMERA_FRAME}_{name}",
    )  # fmt: skip


def camera_of_topic(topic: str) -> tuple[str | None, str] | None:
    """(camera name, None for the first camera; the part: depth, left, right, calibration or
    right/calibration) of a camera topic, None for any other topic."""
    if topic.startswith(CAMERAS_PREFIX):
        name, _, part = topic[len(CAMERAS_PREFIX) :].partition("/")
        return (name, part) if name and part else None
    for part in ("depth", "left", "right", "calibration", "right/calibration"):
        if topic == f"/camera/{part}":
            return None, part
    return None


def camera_of_frame_id(frame_id: str) -> tuple[bool, str | None]:
    """(whether ``frame_id`` is a camera's, its name: None for the first camera)."""
    if frame_id == CAMERA_FRAME:
        return True, None
    if frame_id.startswith(CAMERA_FRAME + "_"):
        return True, frame_id[len(CAMERA_FRAME) + 1 :]
    return False, None


SCHEMAS = {
    ODOMETRY: "travmap.Odometry",
    INCLINOMETER: "travmap.Inclinometer",
    GEO_FIX: "travmap.GeoFix",
    ADHESION_MEASURED: "travmap.AdhesionMeasurement",
    TRUTH_ADHESION: "travmap.AdhesionTruth",
    DROP_OFF: "travmap.DropOff",
    ADVISORY: "travmap.Advisory",
    TRACKER: "travmap.TrackerState",
    PREDICTION: "travmap.PredictionStatus",
    POSE_COVARIANCE: "travmap.PoseCovariance",
}


def adhesion_truth_message(result, i: int = 0) -> dict:
    """The TRUTH_ADHESION message of pose ``i`` of a physics result (adhesion.physics.AdhesionResult)."""
    return {
        "s_a": float(result.s_a[i]),
        "fz_n": float(result.fz[i]),
        "x_f_m": float(result.x_f[i]),
        "y_f_m": float(result.y_f[i]),
        "drop_off": bool(result.drop_off[i]),
        "causes": result.cause_names(i),
        "u_chamber_pa": result.u_chamber[i].tolist(),
        "flags": {k: bool(v[i]) for k, v in result.flags.items()},
    }
