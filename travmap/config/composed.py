"""The whole configuration: one section per concern, composed into :class:`Config`."""

from __future__ import annotations

import warnings
from typing import Any

from pydantic import BaseModel, Field, model_validator

from travmap.config.base import _Section
from travmap.config.dataset import DatasetConfig
from travmap.config.mapping import GeoreferenceConfig, LocalizationConfig, MapConfig
from travmap.config.prediction import (
    CalibrationConfig,
    FeatureConfig,
    LatentConfig,
    ModelConfig,
    TrackerConfig,
)
from travmap.config.robot import AdhesionParams, RobotGeometry
from travmap.config.ros2 import Ros2Config
from travmap.config.sensing import CameraConfig
from travmap.config.session import MissionConfig, ServerConfig, SessionConfig
from travmap.config.sim import SimConfig

# Keys that moved: (old path, new path). An old key still works, with a warning naming the new one.
MOVED_KEYS = ((("sim", "mission"), ("mission",)),)
# Keys that did nothing and were removed, with the one value they ever had an effect with: that
# value (as in the configs older logs record) is dropped with a warning; any other is refused.
REMOVED_KEYS = {
    ("session", "source"): ("sim", "a session runs the simulator; replay a log with "
                            "`travmap replay LOG.mcap`"),
    ("session", "log_path"): (None, "replay a log with `travmap replay LOG.mcap`"),
    ("session", "wall_cells_per_frame"): (1500, "the frame's feature budget is now "
                                          "session.feature_cells_per_frame (the corridor counts in it)"),
}  # fmt: skip


class Config(_Section):
    """The whole travmap configuration, one section per concern."""

    robot: RobotGeometry = RobotGeometry()
    adhesion: AdhesionParams = AdhesionParams()
    cameras: tuple[CameraConfig, ...] = Field(
        (CameraConfig(),),
        description="The robot's cameras, each with its own name, intrinsics, mount, noise model "
        "and frame rate; the first is the default camera (the one `camera` sets). A config may "
        "give `camera:` (the first camera's keys) instead of, or on top of, `cameras:`.",
    )
    map: MapConfig = MapConfig()
    localization: LocalizationConfig = LocalizationConfig()
    georeference: GeoreferenceConfig = GeoreferenceConfig()
    features: FeatureConfig = FeatureConfig()
    model: ModelConfig = ModelConfig()
    tracker: TrackerConfig = TrackerConfig()
    latent: LatentConfig = LatentConfig()
    calibration: CalibrationConfig = CalibrationConfig()
    mission: MissionConfig = MissionConfig()
    sim: SimConfig = SimConfig()
    session: SessionConfig = SessionConfig()
    server: ServerConfig = ServerConfig()
    ros2: Ros2Config = Ros2Config()
    dataset: DatasetConfig = DatasetConfig()

    @property
    def camera(self) -> CameraConfig:
        """The first camera: the default one, which maps the wall for the planner."""
        return self.cameras[0]

    @model_validator(mode="before")
    @classmethod
    def _first_camera(cls, data: Any) -> Any:
        """``camera:`` holds keys of the first camera: the whole of it when ``cameras`` is not
        given, else laid over ``cameras[0]`` (so ``--set camera.KEY=V`` works on any config)."""
        if not isinstance(data, dict) or "camera" not in data:
            return data
        first = data["camera"]
        if not isinstance(first, dict):
            raise ValueError(f"camera must be a mapping of camera keys (got {first!r})")
        data = {k: v for k, v in data.items() if k != "camera"}
        cameras = data.get("cameras")
        if cameras is None:
            data["cameras"] = [first]
            return data
        if not isinstance(cameras, list | tuple) or not cameras:
            raise ValueError("camera: its keys are laid over the first of cameras, and cameras "
                             f"has none (got {cameras!r})")  # fmt: skip
        base = cameras[0].model_dump() if isinstance(cameras[0], BaseModel) else cameras[0]
        if not isinstance(base, dict):
            raise ValueError(f"cameras.0 must be a mapping of camera keys (got {base!r})")
        data["cameras"] = [{**base, **first}, *cameras[1:]]
        return data

    @model_validator(mode="after")
    def _camera_names(self) -> Config:
        if not self.cameras:
            raise ValueError("cameras: give at least one camera")
        names = [c.name for c in self.cameras]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"cameras: each camera needs a name of its own ({', '.join(repeated)} "
                             "given more than once)")  # fmt: skip
        return self

    @model_validator(mode="before")
    @classmethod
    def _moved_keys(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        for old, new in MOVED_KEYS:
            parent = data
            for key in old[:-1]:
                parent = parent.get(key) if isinstance(parent, dict) else None
            if not isinstance(parent, dict) or old[-1] not in parent:
                continue
            old_name, new_name = ".".join(old), ".".join(new)
            if new[0] in data:
                raise ValueError(f"{old_name} moved to {new_name}: give only {new_name}")
            warnings.warn(
                f"{old_name} is now {new_name} (read as {new_name}); move it there",
                FutureWarning,  # shown to a user of the CLI by default, unlike DeprecationWarning
                stacklevel=2,
            )
            data = {**data, old[0]: {k: v for k, v in data[old[0]].items() if k != old[-1]}}
            data[new[0]] = parent[old[-1]]
        for (section, key), (harmless, hint) in REMOVED_KEYS.items():
            part = data.get(section)
            if not isinstance(part, dict) or key not in part:
                continue
            if part[key] != harmless:
                raise ValueError(f"{section}.{key} was removed: {hint}")
            warnings.warn(
                f"{section}.{key} was removed (it did nothing); delete it: {hint}",
                FutureWarning,
                stacklevel=2,
            )
            data = {**data, section: {k: v for k, v in part.items() if k != key}}
        return data
