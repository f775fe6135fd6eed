"""The ground-truth survey of a configured mission: what the adhesion system will do along the path.

For the configured wall (generated, or loaded from a file) and the mission's
waypoints, it evaluates the physics model at every pose along the path (the
TRUE S_A, drop-offs and their causes) and the 13 ring features on the true
surface at the map resolution. It is the reference a mapping run is judged
against, and until the live session pipeline exists it is what ``travmap run``
does. It knows config, sim, adhesion and surface, like a session does.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from travmap import __version__, polyline
from travmap.adhesion.physics import AdhesionResult, seal_margin_m
from travmap.adhesion.score import AdhesionClass, classify
from travmap.config import Config, config_to_yaml
from travmap.errors import TravmapError
from travmap.frames import cells_of
from travmap.io.files import atomic_write_bytes, atomic_write_text, make_output_dir
from travmap.route import mission_path
from travmap.sim.fields import downsample_mean
from travmap.sim.surfaces import Wall, wall_from_config
from travmap.sim.truth import TrueAdhesion
from travmap.surface.iso25178 import PARAMETER_NAMES
from travmap.surface.masks import kernel_from_config
from travmap.surface.matrix import feature_columns_at


def path_poses(waypoints_m, spacing_m: float) -> np.ndarray:
    """Poses (x, y, yaw) every ``spacing_m`` along a polyline; yaw = the segment heading (rad)."""
    pts = np.asarray(waypoints_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
        raise TravmapError("mission: need at least two (x, y) waypoints")
    if polyline.length(pts) == 0:
        raise TravmapError("mission: the waypoints are all the same point")
    points, yaw = polyline.densify(pts, spacing_m)
    return np.column_stack([points, yaw])


@dataclass
class SurveyResult:
    wall: Wall
    poses: np.ndarray
    physics: AdhesionResult
    features: np.ndarray
    feature_names: tuple[str, ...]
    coverage: np.ndarray
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def classes(self) -> np.ndarray:
        return classify(self.physics.s_a)


def run_survey(config: Config, wall: Wall | None = None, spacing_m: float = 0.02) -> SurveyResult:
    """Physics and true-surface features at poses every ``spacing_m`` along the mission path."""
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    wall = wall if wall is not None else wall_from_config(config.sim.wall)
    timings["wall"] = time.perf_counter() - t0
    poses = path_poses(mission_path(config.mission), spacing_m)
    t0 = time.perf_counter()
    truth = TrueAdhesion(wall, config)
    inside = truth.seal_on_wall(poses[:, :2])
    if not inside.all():
        x, y = poses[np.argmax(~inside), :2]
        margin = seal_margin_m(config.robot.outer_seal_outer_radius_m, wall.resolution_m)
        raise TravmapError(
            f"mission: the path leaves the wall (the seal at ({x:.3f}, {y:.3f}) m needs "
            f"{margin:.3f} m inside the wall of size {wall.size_m} at {wall.origin_m})"
        )
    physics = truth.at(poses)
    timings["physics"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    factor = max(int(round(config.map.resolution_m / wall.resolution_m)), 1)
    coarse = downsample_mean(wall.heights_m, factor)
    res = wall.resolution_m * factor
    kernel = kernel_from_config(config.features, config.robot, res)
    columns = feature_columns_at(
        coarse, res, kernel, cells_of(poses[:, :2], wall.origin_m, res), config.features
    )
    timings["features"] = time.perf_counter() - t0
    values = np.column_stack([columns[name] for name in PARAMETER_NAMES])
    return SurveyResult(wall, poses, physics, values, PARAMETER_NAMES, columns["coverage"], timings)


def write_survey(result: SurveyResult, config: Config, out_dir: Path) -> list[Path]:
    """Write survey.json, config.yaml, path.csv and ground_truth.png into out_dir (atomically).

    The wall itself is not written: the config's family, class and seed reproduce it
    (``Wall.save`` writes one when wanted).
    """
    wall = result.wall
    make_output_dir(out_dir)
    phys = result.physics
    classes = result.classes
    counts = {c.name.lower(): int((classes == c).sum()) for c in AdhesionClass}
    causes: dict[str, int] = {}
    for i in np.flatnonzero(phys.drop_off):
        for name in phys.cause_names(int(i)):
            causes[name] = causes.get(name, 0) + 1
    first_drop = int(np.argmax(phys.drop_off)) if phys.drop_off.any() else None
    report = {
        "travmap_version": __version__,
        "kind": "ground-truth survey (the live mapping session is not built yet)",
        "wall": {
            "family": wall.family,
            "roughness_class": wall.roughness_class,
            "seed": wall.seed,
            "size_m": list(wall.size_m),
            "resolution_m": wall.resolution_m,
        },
        "poses": len(result.poses),
        "path_length_m": float(np.sum(np.hypot(*np.diff(result.poses[:, :2], axis=0).T))),
        "s_a": {
            "min": float(phys.s_a.min()),
            "median": float(np.median(phys.s_a)),
            "max": float(phys.s_a.max()),
        },
        "classes": counts,
        "drop_offs": int(phys.drop_off.sum()),
        "drop_off_causes": causes,
        "first_drop_off_m": None if first_drop is None else result.poses[first_drop, :2].tolist(),
        "timings_s": result.timings_s,
    }
    written = [
        atomic_write_text(out_dir / "survey.json", json.dumps(report, indent=2) + "\n"),
        atomic_write_text(out_dir / "config.yaml", config_to_yaml(config)),
    ]
    rows = [
        [
            "x_m",
            "y_m",
            "yaw_rad",
            "s_a",
            "class",
            "drop_off",
            "causes",
            "coverage",
            *result.feature_names,
        ]
    ]
    for i, pose in enumerate(result.poses):
        rows.append(
            [
                f"{pose[0]:.4f}",
                f"{pose[1]:.4f}",
                f"{pose[2]:.4f}",
                f"{phys.s_a[i]:.4f}",
                AdhesionClass(int(classes[i])).name.lower(),
                int(phys.drop_off[i]),
                "+".join(phys.cause_names(i)),
                f"{result.coverage[i]:.3f}",
                *(f"{v:.6g}" for v in result.features[i]),
            ]
        )
    from io import StringIO

    buffer = StringIO()
    csv.writer(buffer).writerows(rows)
    written.append(atomic_write_text(out_dir / "path.csv", buffer.getvalue()))
    written.append(_figure(result, wall, out_dir / "ground_truth.png"))
    return written


def _figure(result: SurveyResult, wall: Wall, path: Path) -> Path:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x0, y0 = wall.origin_m
    w, h = wall.size_m
    fig, (ax, ax2) = plt.subplots(
        1, 2, figsize=(12, 5.5), gridspec_kw={"width_ratios": [1, 1.3]}, constrained_layout=True
    )
    step = max(wall.shape[0] // 800, 1)
    im = ax.imshow(
        wall.heights_m[::step, ::step] * 1e3,
        origin="lower",
        extent=(x0, x0 + w, y0, y0 + h),
        cmap="gray",
    )
    fig.colorbar(im, ax=ax, label="true height (mm)")
    sc = ax.scatter(
        result.poses[:, 0],
        result.poses[:, 1],
        c=result.physics.s_a,
        cmap="RdYlGn_r",
        vmin=0,
        vmax=1,
        s=8,
    )
    drop = result.physics.drop_off
    if drop.any():
        ax.scatter(
            result.poses[drop, 0],
            result.poses[drop, 1],
            marker="x",
            color="black",
            s=25,
            label="drop-off",
        )
        ax.legend(loc="upper right")
    fig.colorbar(sc, ax=ax, label="true S_A")
    ax.set_xlabel("x along the wall (m)")
    ax.set_ylabel("y up the wall (m)")
    ax.set_title(f"{wall.family} wall {wall.roughness_class}, seed {wall.seed}: path and true S_A")
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(result.poses[:, :2], axis=0).T))])
    ax2.plot(along, result.physics.s_a, "k-", label="true S_A")
    ax2.axhline(0.25, color="green", ls=":", label="safe / risky")
    ax2.axhline(0.99, color="red", ls=":", label="risky / drop-off")
    if drop.any():
        ax2.plot(along[drop], result.physics.s_a[drop], "rx", label="drop-off")
    ax2.set_xlabel("distance along the path (m)")
    ax2.set_ylabel("S_A")
    ax2.set_ylim(-0.02, 1.05)
    ax2.legend(loc="upper left", fontsize=8)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    return atomic_write_bytes(path, buffer.getvalue())
