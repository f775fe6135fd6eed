"""A session's outputs: the final map and grid (native and GeoTIFF), report.json and the figures."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from travmap import __version__
from travmap.adhesion.score import AdhesionClass
from travmap.config import config_to_yaml
from travmap.io.files import atomic_write_text, json_safe
from travmap.mapping.tiles import TiledElevationMap
from travmap.session.figures import write_figures

if TYPE_CHECKING:
    from travmap.session.pipeline import Session


def _latent_summary(session, truth_wall) -> dict | None:
    """The latent roughness the seal felt (and, in simulation, the wall's true Sq_sub range)."""
    stage = session.latent
    if stage is None:
        return None
    out = {**stage.estimate().as_dict(), "updates_skipped_unknown_map": stage.skipped_unknown}
    felt = stage.felt_s_a  # the S_A the seal measured on this wall, with the bias' forgetting
    out["felt_s_a"] = felt if math.isfinite(felt) else None
    out["physics_bias"] = stage.bias
    # the online intervals of the physics' prediction ahead (its own residuals, MAPIE's ACI)
    out["physics_calibration"] = (
        None if stage.calibration is None else stage.calibration.state().as_dict()
    )
    if truth_wall is not None:
        sub = truth_wall.sq_sub_m
        out["true_sq_sub_range_m"] = [float(sub.min()), float(sub.max())]
    return out


def write_outputs(session: Session, out_dir: Path, summary: dict, truth_wall=None) -> dict:
    """Final map and grid (native + GeoTIFF), report.json and the PNG figures; returns the report."""
    from travmap.mapping.mapper import map_accuracy
    from travmap.traversability import export_grid_geotiff, save_grid

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    m = session.mapper.map
    grid = session.finish_prediction(session.publisher.snapshot().time_s)
    tiled = isinstance(m, TiledElevationMap)
    if tiled:  # a large wall: its tiles and an index, and a sparse tiled GeoTIFF
        written.append(m.save(out_dir / "map_tiles"))
    else:
        written.append(m.save(out_dir / "map.npz"))
    written.append(m.export_geotiff(out_dir / "map.tif"))
    written.append(m.export_las(out_dir / "map.laz"))
    written.append(save_grid(grid, out_dir / "grid.npz"))
    written.append(export_grid_geotiff(grid, out_dir / "grid.tif"))
    written.append(atomic_write_text(out_dir / "config.yaml", config_to_yaml(session.config)))
    accuracy = None
    if truth_wall is not None and not tiled:
        from travmap.sim.fields import downsample_mean

        factor = max(int(round(m.resolution_m / truth_wall.resolution_m)), 1)
        truth = downsample_mean(truth_wall.heights_m, factor)
        if truth.shape == m.elevation.shape:
            accuracy = map_accuracy(m, truth)
    along = session.record.along_path.summary()
    counts = {c.name.lower(): int((grid.layers["cls"] == c).sum()) for c in AdhesionClass}
    report = {
        "travmap_version": __version__,
        "source": summary.get("source"),
        "mission": summary,
        "frames": session.stats.frames,
        "cameras": {
            name: {
                "frames_fused": session.mapper.stats.frames_by_camera.get(name, 0),
                "frames_left_out": session.mapper.stats.ignored_by_camera.get(name, 0),
                "frames_aligned": session.mapper.stats.aligned_by_camera.get(name, 0),
                "alignments_rejected": session.mapper.stats.alignment_rejected_by_camera.get(
                    name, 0
                ),
            }
            for name in session.mapper.cameras
        },
        "measurements": session.stats.measurements,
        "predictions": session.stats.predictions,
        "cells_predicted": session.stats.cells_predicted,
        "cells_featured": session.stats.cells_featured,
        "timings_s": {k: round(v, 3) for k, v in session.stats.timings_s.items()},
        "map": {
            "known_cells": m.known_cells(),
            "accuracy_vs_truth": accuracy,
            "smoother": {
                k: v
                for k, v in vars(session.mapper.smoother.stats).items()
                if isinstance(v, int | float)
            },
            "refusions": session.mapper.stats.refusions,
            "frames_refused": session.mapper.stats.frames_refused,
            "frames_dropped_from_refusion": session.mapper.stats.frames_dropped_from_refusion,
        },
        "inputs_left_out": {
            "frames_by_reason": dict(session.mapper.stats.ignored_reasons),
            "messages_by_reason": dict(session.mapper.stats.rejected_messages),
            "odometry_jumps": session.mapper.stats.odometry_jumps,
            "fixes_rejected": session.mapper.smoother.stats.fixes_rejected,
            "map_warnings": dict(m.warnings),
        },
        "grid": {"version": grid.version, "classes": counts},
        "predicted_vs_actual": along,
        "advisories": session.record.advisories,
        "advisory_counts": dict(session.record.advisory_counts),
        "drop_offs": session.record.drop_offs,
        # where the seal felt what the map did not show (a retreat began; on the seal's ring
        # where the map departs from its plane, else at its leading edge,
        # tracker.felt_hazard_on_seal): (x, y) m, map frame, and the radius round each that is
        # drop-off
        "felt_hazards_m": [[float(v) for v in p] for p in session.advice.felt_hazards],
        "felt_hazard_radii_m": [float(r) for r in session.advice.felt_radii_m],
        "latent": _latent_summary(session, truth_wall),
        # the physics' second opinion on the map model's alarms near the robot
        "alarm_checks": None if session.alarm_check is None else session.alarm_check.as_dict(),
        "calibration": None
        if session.calibration is None
        else session.calibration.state().as_dict(),
        "model": None if session.model_path is None else str(session.model_path),
    }
    written.append(
        atomic_write_text(out_dir / "report.json", json.dumps(json_safe(report), indent=2) + "\n")
    )
    written += write_figures(session, grid, out_dir)
    report["written"] = [str(p) for p in written]
    return report
