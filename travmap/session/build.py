"""The session's parts, each built from its own config section by a small factory, so a test (or
another front end) can build a session from parts of its own."""

from __future__ import annotations

import functools
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from travmap.adhesion.latent import LatentStage
from travmap.adhesion.online import OnlineCalibration, online_calibration
from travmap.adhesion.physics import dropoff_score_limit
from travmap.adhesion.score import slide_margin_lower_bound_n
from travmap.adhesion.tracker import AdhesionTracker
from travmap.config.prediction import resolve_model_path
from travmap.errors import TravmapError
from travmap.frames import Georeference
from travmap.mapping.mapper import Mapper
from travmap.session.advice import AdvicePolicy
from travmap.surface.masks import kernel_from_config
from travmap.surface.matrix import FEATURE_COLUMNS
from travmap.traversability import GridPublisher


def advice_dropoff_above(config) -> float:
    """The S_A above which a pose is a drop-off to this config's session advice (besides the
    physics' own flag): ``adhesion.score_dropoff_above``, or inf where gravity alone holds the
    robot at the georeference's wall inclination
    (:func:`travmap.adhesion.physics.dropoff_score_limit`)."""
    inclination_rad = Georeference.from_config(config.georeference).inclination_rad
    return dropoff_score_limit(config.adhesion, inclination_rad)


def load_predictor(config):
    """The deployed predictor of ``config.model.path``, checked against this travmap's features and
    set to the configured confidence level and thresholds; returns (predictor, metadata, path)."""
    from travmap.adhesion.models import check_features, load_model, map_resolution_mismatch

    path = resolve_model_path(Path(config.model.path))
    bundle, meta = load_model(path)
    check_features(meta, FEATURE_COLUMNS)
    mismatch = map_resolution_mismatch(meta, config.map.resolution_m)
    if mismatch is not None:
        warnings.warn(f"{path}: {mismatch}", stacklevel=2)
    if "deployed" not in bundle:
        raise TravmapError(f"{path}: the model file has no deployed predictor")
    predictor = bundle["deployed"]
    level = config.model.confidence_level
    if not np.isclose(predictor.levels_, level).any():
        levels = ", ".join(f"{c:g}" for c in predictor.levels_)
        raise TravmapError(
            f"model.confidence_level: {level:g} is not calibrated in {path} (it has {levels})"
        )
    _configure(predictor, config)
    return predictor, meta, path


def _configure(predictor, config) -> None:
    predictor.set_params(
        confidence_level=config.model.confidence_level,
        dropoff_probability=config.model.dropoff_probability,
        safe_max=config.adhesion.score_safe_max,
        dropoff_above=config.adhesion.score_dropoff_above,
    )


def load_latent_predictor(config, path: Path | None):
    """The model file's in-mission SVR on the map's features and the felt latent
    (``svr+latent``, made by ``travmap train`` on a dataset with in-mission columns), configured
    like the deployed one; None when the file has none, or with ``latent`` off."""
    from travmap.adhesion.models import load_model

    if path is None or not config.latent.enabled:
        return None
    bundle, _ = load_model(path)
    predictor = bundle.get("svr+latent")
    if predictor is None or not np.isclose(predictor.levels_, config.model.confidence_level).any():
        return None
    _configure(predictor, config)
    return predictor


@dataclass
class SessionParts:
    """What a session is made of: the mapper, the deployed predictor (and where it came from), the
    ring mask of the features, the tracker, the advisory policy and the grid's publisher."""

    mapper: Mapper
    predictor: object
    kernel: np.ndarray
    tracker: AdhesionTracker
    advice: AdvicePolicy
    publisher: GridPublisher
    model_meta: dict
    model_path: Path | None
    latent: LatentStage | None = None
    calibration: OnlineCalibration | None = None
    latent_predictor: object | None = None  # the in-mission SVR (map features + felt latent)


def build_parts(config, predictor=None) -> SessionParts:
    """Every part from its section: ``map``/``camera``/``localization``/``georeference`` (the
    mapper), ``model`` (the predictor, unless one is handed in), ``features`` + ``robot`` (the
    ring mask), ``tracker`` + ``adhesion`` (the tracker), ``tracker`` + ``session`` (the advice),
    ``latent`` + ``robot`` + ``adhesion`` (the latent roughness stage), ``calibration`` (the
    online intervals and shift alarm)."""
    mapper = Mapper(config)
    if predictor is None:
        predictor, meta, path = load_predictor(config)
    else:
        meta, path = {}, None
    m = mapper.map
    origin = np.asarray(m.origin_m, dtype=float)
    dropoff_above = advice_dropoff_above(config)
    return SessionParts(
        mapper=mapper,
        predictor=predictor,
        kernel=kernel_from_config(config.features, config.robot, config.map.resolution_m),
        tracker=AdhesionTracker(config.tracker, config.adhesion.score_safe_max, dropoff_above),
        advice=AdvicePolicy(
            config.tracker,
            config.session.corridor_width_m,
            config.robot.outer_seal_outer_radius_m,
            (origin, origin + np.asarray(m.size_m, dtype=float)),
            slide_margin_n=functools.partial(
                slide_margin_lower_bound_n,
                params=config.adhesion,
                mass_kg=config.robot.mass_kg,
                inclination_rad=Georeference.from_config(config.georeference).inclination_rad,
            ),
            goal_tolerance_m=config.mission.goal_tolerance_m,
            retreat_on_s_a=math.isfinite(dropoff_above),
        ),
        publisher=GridPublisher(),
        model_meta=meta,
        model_path=path,
        latent=LatentStage(
            config,
            config.features.threads or cpu_cores(),
            physics_prior=meta.get("physics_calibration_prior"),
        )
        if config.latent.enabled
        else None,
        calibration=online_calibration(config),
        latent_predictor=load_latent_predictor(config, path),
    )


def cpu_cores() -> int:
    """CPU cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1
