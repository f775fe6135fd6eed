"""travmap: traversability mapping for negative-pressure wall-climbing robots.

The public API, re-exported from the stage packages:

- configuration: :func:`load_config`, :class:`Config` (one pydantic section per concern);
- frames: :class:`Georeference` (map frame <-> CRS <-> WGS84);
- adhesion score: :func:`adhesion_score` (paper eq. 1), :func:`scale_score` (eq. 4),
  :func:`classify`, :class:`AdhesionClass`;
- surface texture: :func:`areal_parameters` (one region), :func:`feature_grid` (many
  centres), the masks in :mod:`travmap.surface.masks`;
- ground truth: :func:`generate_wall`, :class:`WallSpec`, :class:`Wall`, and the physics
  :func:`evaluate_adhesion` (alias of :func:`travmap.adhesion.physics.evaluate`);
- mapping: :class:`Mapper` (smoother + map), :class:`ElevationMap`;
- planners: :class:`TraversabilityGrid` (point, footprint, path and region queries).

Imports are lazy, so ``import travmap`` stays quick.
"""

from __future__ import annotations

__version__ = "0.1.0"

_EXPORTS = {
    "Config": "travmap.config",
    "load_config": "travmap.config",
    "Georeference": "travmap.frames",
    "adhesion_score": "travmap.adhesion.score",
    "scale_score": "travmap.adhesion.score",
    "classify": "travmap.adhesion.score",
    "AdhesionClass": "travmap.adhesion.score",
    "areal_parameters": "travmap.surface.iso25178",
    "feature_grid": "travmap.surface.features",
    "FeatureGrid": "travmap.surface.features",
    "generate_wall": "travmap.sim.surfaces",
    "WallSpec": "travmap.sim.surfaces",
    "Wall": "travmap.sim.surfaces",
    "evaluate_adhesion": ("travmap.adhesion.physics", "evaluate"),
    "TravmapError": "travmap.errors",
    "ElevationMap": "travmap.mapping.elevation",
    "Mapper": "travmap.mapping.mapper",
    "TraversabilityGrid": "travmap.traversability",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    target = _EXPORTS.get(name)
    if target is None:
        raise AttributeError(f"module 'travmap' has no attribute {name!r}")
    import importlib

    module, attr = target if isinstance(target, tuple) else (target, name)
    return getattr(importlib.import_module(module), attr)
