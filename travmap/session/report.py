"""A session's outputs: the final map and grid (native and GeoTIFF), report.json and the figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from travmap import __version__
from travmap.adhesion.score import AdhesionClass
from travmap.config import config_to_yaml
from travmap.io.files import atomic_write_bytes, atomic_write_text, json_safe
from travmap.mapping.tiles import TiledElevationMap
from travmap.traversability import TraversabilityGrid

if TYPE_CHECKING:
    from travmap.session.pipeline import Session


def write_outputs(session: Session, out_dir: Path, summary: dict, truth_wall=None) -> dict:
    """Final map and grid (native + GeoTIFF), report.json and the PNG figures; returns the report."""
    from travmap.mapping.mapper import map_accuracy
    from travmap.traversability import export_grid_geotiff, save_grid

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    m = session.mapper.map
    grid = session.publisher.snapshot()
    tiled = isinstance(m, TiledElevationMap)
    if tiled:  # a large wall: its tiles and an index, and a sparse tiled GeoTIFF
        written.append(m.save(out_dir / "map_tiles"))
    else:
        written.append(m.save(out_dir / "map.npz"))
    written.append(m.export_geotiff(out_dir / "map.tif"))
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
        "measurements": session.stats.measurements,
        "predictions": session.stats.predictions,
        "cells_predicted": session.stats.cells_predicted,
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
        "model": None if session.model_path is None else str(session.model_path),
    }
    written.append(
        atomic_write_text(out_dir / "report.json", json.dumps(json_safe(report), indent=2) + "\n")
    )
    written += _figures(session, grid, out_dir)
    report["written"] = [str(p) for p in written]
    return report


def _figures(session: Session, grid: TraversabilityGrid, out_dir: Path) -> list[Path]:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []

    def save(fig, name):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        written.append(atomic_write_bytes(out_dir / name, buf.getvalue()))

    m = session.mapper.map
    extent = [
        m.origin_m[0],
        m.origin_m[0] + m.size_m[0],
        m.origin_m[1],
        m.origin_m[1] + m.size_m[1],
    ]
    xy = np.array(
        [[e["x_m"], e["y_m"]] for e in session.record.timeline if e["x_m"] is not None]
    ).reshape(-1, 2)
    fig, ax = plt.subplots(figsize=(5, 6))
    elevation, _ = m.overview("elevation")
    im = ax.imshow(elevation * 1e3, origin="lower", extent=extent, cmap="viridis")
    fig.colorbar(im, ax=ax, label="elevation (mm)")
    ax.set_title("elevation map (map frame)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    save(fig, "elevation.png")

    fig, ax = plt.subplots(figsize=(5, 6))
    im = ax.imshow(
        grid.layers["s_a"], origin="lower", extent=extent, cmap="RdYlGn_r", vmin=0, vmax=1
    )
    fig.colorbar(im, ax=ax, label="predicted S_A (white: unknown)")
    ax.plot(session.path[:, 0], session.path[:, 1], "k--", lw=1, label="planned")
    if len(xy):
        ax.plot(xy[:, 0], xy[:, 1], "b-", lw=1.5, label="driven")
    drop = grid.layers["cls"] == AdhesionClass.DROP_OFF
    if drop.any():
        r, c = np.nonzero(drop)
        ax.plot(
            grid.origin_m[0] + (c + 0.5) * grid.resolution_m,
            grid.origin_m[1] + (r + 0.5) * grid.resolution_m,
            "x",
            color="k",
            ms=3,
            label="drop-off cells",
        )
    for d in session.record.drop_offs:
        ax.plot(*d.get("pose", [np.nan, np.nan])[:2], "r*", ms=12, label="drop-off")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("adhesion score ahead of the robot")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    save(fig, "s_a_map.png")

    fig, ax = plt.subplots(figsize=(8, 3.2))
    t = np.array([e["time_s"] for e in session.record.timeline])

    def col(key):
        return np.array(
            [np.nan if e[key] is None else e[key] for e in session.record.timeline], float
        )

    if len(t):
        ax.plot(t, col("measured_s_a"), ".", ms=1.5, color="0.6", label="measured S_A")
        ax.plot(t, col("s_a"), "-", color="tab:blue", lw=1.2, label="tracked S_A")
        ax.plot(t, col("predicted_s_a"), "-", color="tab:orange", lw=1, label="map prediction")
        if any(e["true_s_a"] is not None for e in session.record.timeline):
            ax.plot(t, col("true_s_a"), "-", color="k", lw=0.6, alpha=0.6, label="true S_A")
    colors = {"slow_down": "gold", "stop": "red", "evade": "magenta", "look": "cyan"}
    for i, a in enumerate(session.record.advisories):
        if a["kind"] == "none":
            continue
        end = (
            session.record.advisories[i + 1]["time_s"]
            if i + 1 < len(session.record.advisories)
            else (t[-1] if len(t) else a["time_s"])
        )
        ax.axvspan(a["time_s"], end, color=colors.get(a["kind"], "grey"), alpha=0.2, lw=0)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("S_A")
    ax.set_title("tracked adhesion (bands: slow-down yellow, stop red, evade magenta, look cyan)")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    save(fig, "timeline.png")
    return written
