"""Configuration: one pydantic model per concern, composed into one :class:`Config`.

Every field carries its unit in its name (``resolution_m``) or its description.
Unknown keys are rejected everywhere (``extra="forbid"``): a misspelt key is an
error, never silently ignored. :func:`load_config` reads YAML and reports every
problem with the file, the dotted key path and what was expected.

Frames and conventions are those of DESIGN.md section 3: the map frame M is
wall-aligned (x along the wall, y up the wall, z the wall normal toward the
robot), SI units inside the code, degrees only in fields named ``*_deg``.

The modules, by concern: ``robot`` (geometry, adhesion physics), ``sensing`` (the camera),
``mapping`` (map, localization noise, georeference), ``prediction`` (features, model,
tracker), ``session`` (mission, session, server), ``sim``, ``dataset``; ``composed`` puts
them together and ``loading`` reads, checks and writes them.
"""

from travmap.config.base import Fraction, NonNegativeFloat, PositiveFloat
from travmap.config.composed import MOVED_KEYS, Config
from travmap.config.dataset import DEFECT_KIND_NAMES, DatasetConfig, DatasetSplitConfig
from travmap.config.loading import (
    apply_overrides,
    config_from_dict,
    config_json_schema,
    config_to_yaml,
    load_config,
    missing_files,
)
from travmap.config.mapping import GeoreferenceConfig, LocalizationConfig, MapConfig
from travmap.config.prediction import (
    CalibrationConfig,
    FeatureConfig,
    LatentConfig,
    ModelConfig,
    TrackerConfig,
)
from travmap.config.robot import AdhesionParams, RobotGeometry
from travmap.config.sensing import CameraConfig
from travmap.config.session import MissionConfig, ServerConfig, SessionConfig
from travmap.config.sim import SensorNoiseConfig, SimConfig, WallConfig

__all__ = [
    "apply_overrides",
    "DEFECT_KIND_NAMES",
    "MOVED_KEYS",
    "AdhesionParams",
    "CameraConfig",
    "Config",
    "DatasetConfig",
    "DatasetSplitConfig",
    "FeatureConfig",
    "Fraction",
    "GeoreferenceConfig",
    "LocalizationConfig",
    "MapConfig",
    "MissionConfig",
    "ModelConfig",
    "NonNegativeFloat",
    "PositiveFloat",
    "RobotGeometry",
    "SensorNoiseConfig",
    "ServerConfig",
    "SessionConfig",
    "SimConfig",
    "TrackerConfig",
    "LatentConfig",
    "CalibrationConfig",
    "WallConfig",
    "config_from_dict",
    "config_json_schema",
    "config_to_yaml",
    "load_config",
    "missing_files",
]
