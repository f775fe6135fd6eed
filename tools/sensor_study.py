"""The sensor study the paper asked for: which camera and map resolution carry what adhesion needs.

Each set-up (``SETUPS``: camera resolution, baseline, mount, disparity noise, map resolution, the
near-field camera off, one pair or the seal-wide rig of three) maps the first ``--distance-m`` of the path of each study wall: the
first ``--walls`` runs of the test split of the default dataset drawn with ``--seed`` (fresh
realistic walls, classes C0-C3, inclinations 0-135 deg, as ``travmap dataset`` makes them).
Per set-up:

- the map against the true wall at the map's cells (the walls' mean): absolute RMSE and the share
  of cells within 1 / 2 sigma; as the ring features see it (each seal ring levelled,
  ``local_accuracy``): RMS, the perceived Sq over the true Sq, and within 1 / 2 shape sigma;
- what the map carries of the adhesion label, as the robot would predict it in a mission: the
  exact physics (``TrueAdhesion``) on the perceived map with one uniform sub-grid roughness
  (the latent) fitted to the S_A felt along the driven route (the true S_A standing in for the
  seal's measurements, as the latent filter uses them; :func:`fit_latent`), against the same
  physics on the true wall, at the poses ahead: every 1 cm over the 0.6 m beyond the route's
  end, on it and 0.1 m either side, whose seal ring the map covers. MSE, R^2, drop-off recall
  and precision over the poses of all walls pooled, on the poses every set-up maps (per wall;
  a set-up that maps less would otherwise be scored on other poses); ``poses`` says how many.
  Beside it, ``ceiling``: the same on a noise-free map at that resolution (the wall's block
  means), what no camera at that resolution can beat;
- the cost per frame on one core: rendering (each camera, ms), fusion (ms per frame, all
  cameras), and the ring features (ms per 100 rings at the map's resolution).

Written: the table (markdown, on stdout), ``--json`` the numbers, ``--png`` the prediction
quality (R^2 of the physics on the map) against the cost per frame (fusion + features of 100
rings). The learned model (the SVR of ``travmap train``) is not retrained per set-up here.

    python tools/sensor_study.py [--setups NAME,NAME] [--walls 6] [--seed 101]
                                 [--distance-m 0.6] [--stereo] [--workers 2] [--json F]
                                 [--png F] [--list]

``--stereo`` maps every set-up from rendered stereo pairs through SGBM instead of the depth noise
model (the far camera's disparity range widened from the default where it cannot reach the
nearest wall the camera sees: ``CameraModel.disparities_needed_px``). About 25 min for all set-ups on six
walls on 2 cores (1920x1200 and the 1 mm maps are the slow ones).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
POSE_SPACING_M = 0.01
POSE_OFFSETS_M = (-0.1, 0.0, 0.1)  # beside the route, too: the cells a detour would ask about
LOOKAHEAD_M = 0.6  # poses this far beyond the route's end: the cells ahead a prediction is for
MIN_SEAL_KNOWN = 0.9  # a pose counts when this much of its seal ring is mapped
MIN_FELT_KNOWN = 0.6  # a felt pose informs the latent with this much of its ring mapped (the
# latent config's min_known_fraction)
LATENT_TIE_MSE = 1e-6  # hypotheses whose fit differs by less than this fit equally well
LATENT_GRID_M = np.geomspace(1e-5, 3e-3, 16)  # the latent's hypotheses (the latent config's range)
# name -> (map resolution (m), overrides of the first camera, the near-field cameras beside it:
# none, the one pair or the seal-wide rig of three, travmap.config.presets)
SETUPS: dict[str, tuple[float, dict, str]] = {
    "paper 480x360 / 5 mm map": (0.005, {}, "none"),
    "1280x960 / 5 mm map": (0.005, {"width_px": 1280, "height_px": 960}, "none"),
    "1920x1200 / 5 mm map": (0.005, {"width_px": 1920, "height_px": 1200}, "none"),
    "480x360 / 2 mm map": (0.002, {}, "none"),
    "1280x960 / 2 mm map": (0.002, {"width_px": 1280, "height_px": 960}, "none"),
    "1920x1200 / 2 mm map": (0.002, {"width_px": 1920, "height_px": 1200}, "none"),
    "1280x960 / 1 mm map": (0.001, {"width_px": 1280, "height_px": 960}, "none"),
    "baseline 0.06 m / 5 mm map": (0.005, {"baseline_m": 0.06}, "none"),
    "baseline 0.24 m / 5 mm map": (0.005, {"baseline_m": 0.24}, "none"),
    "mount 0.3 m / 50 deg / 5 mm map": (
        0.005,
        {"mount_position_m": [0.0, 0.0, 0.3], "pitch_deg": 50.0},
        "none",
    ),
    "sigma_d 0.1 px / 5 mm map": (0.005, {"disparity_noise_px": 0.1}, "none"),
    "sigma_d 0.4 px / 5 mm map": (0.005, {"disparity_noise_px": 0.4}, "none"),
    "near-field + 480x360 / 2 mm map": (0.002, {}, "pair"),
    "near-field + 480x360 / 1 mm map": (0.001, {}, "pair"),
    "near-field rig + 480x360 / 2 mm map": (0.002, {}, "rig"),
}
FRESH_DATASET_SEED = 101  # the dataset seed of the study's walls: never one a model trained on


def study_walls(seed: int, count: int) -> list:
    """The first ``count`` runs of the test split of the default dataset drawn with ``seed``:
    fresh realistic walls (classes C0-C3, inclinations 0-135 deg), as ``travmap dataset`` makes
    them (:class:`travmap.learning.dataset.RunSpec`)."""
    from travmap.config import config_from_dict
    from travmap.learning.dataset import plan_runs

    config = config_from_dict({"dataset": {"seed": seed}})
    return [spec for spec in plan_runs(config) if spec.split == "test"][:count]


def setup_config(name: str, spec, seed: int, distance_m: float, stereo: bool):
    """The config of set-up ``name`` on the dataset run ``spec`` (of dataset ``seed``): that run's
    wall, inclination and direction, the first ``distance_m`` of its path, the set-up's
    camera(s) and map resolution, a render mesh as fine as the map."""
    from travmap.config import config_from_dict
    from travmap.config.presets import NEAR_FIELD_CAMERA, near_field_rig
    from travmap.learning.dataset import run_config

    resolution_m, camera, near = SETUPS[name]
    base = config_from_dict({"dataset": {"seed": seed}})
    data = run_config(base, spec).model_dump(mode="json")
    (x0, y0), (_, y1) = data["mission"]["waypoints_m"]
    y_end = y0 + math.copysign(distance_m, y1 - y0)
    data["mission"]["waypoints_m"] = [[x0, y0], [x0, y_end]]
    data["sim"]["render_resolution_m"] = min(data["sim"]["render_resolution_m"], resolution_m)
    data["sim"]["tethered"] = True  # a wall that would throw the robot off is still mapped
    if stereo:
        data["sim"].update(record_depth=False, record_stereo=True)
    data["map"]["resolution_m"] = resolution_m
    front = {"name": "front", **camera}
    if stereo:  # SGBM's disparity range must reach the nearest wall the camera sees
        from travmap.config import CameraConfig
        from travmap.sensing.camera import CameraModel

        needed = CameraModel(CameraConfig(**front)).disparities_needed_px()
        front["sgbm_num_disparities"] = max(needed, CameraConfig().sgbm_num_disparities)
    nears = {"none": [], "pair": [dict(NEAR_FIELD_CAMERA)], "rig": near_field_rig()}[near]
    data["cameras"] = [front] + nears
    data.pop("camera", None)
    data["features"]["threads"] = 1
    return config_from_dict(data, f"sensor study set-up {name!r}")


def perceived_wall(elevation_map):
    """The perceived map as a wall the physics can read: its heights (unknown cells take the
    nearest known one; poses are only asked where their seal ring is mapped), no Sq_sub yet."""
    from scipy.ndimage import distance_transform_edt

    from travmap.sim.surfaces import LinearDefects, Wall

    m = elevation_map
    heights = np.asarray(m.elevation, dtype=float)
    unknown = ~np.isfinite(heights)
    if unknown.any() and not unknown.all():
        _, (rows, cols) = distance_transform_edt(unknown, return_indices=True)
        heights = heights[rows, cols]
    return Wall(heights, m.resolution_m, tuple(m.origin_m), np.zeros_like(heights),
                np.zeros_like(heights), LinearDefects())  # fmt: skip


def block_wall(wall, factor: int):
    """The wall as a noise-free map of ``factor`` x its cells: block means, the defects carved in
    (what a camera sees at best at that resolution)."""
    from travmap.sim.fields import downsample_mean
    from travmap.sim.surfaces import LinearDefects, Wall

    heights = downsample_mean(np.asarray(wall.heights_m, float), factor)
    return Wall(heights, factor * wall.resolution_m, tuple(wall.origin_m), np.zeros_like(heights),
                np.zeros_like(heights), LinearDefects())  # fmt: skip


def with_latent(wall, sq_sub_m: float):
    """The same heights with a uniform sub-grid roughness ``sq_sub_m`` (m)."""
    import dataclasses

    return dataclasses.replace(wall, sq_sub_m=np.full(wall.heights_m.shape, sq_sub_m))


def fit_latent(config, wall, poses_felt: np.ndarray, s_a_felt: np.ndarray) -> float:
    """The uniform sub-grid roughness (m) that makes the physics on ``wall`` (a map) give the S_A
    felt at ``poses_felt``: least squares over LATENT_GRID_M. What the robot's latent filter
    estimates from its seal's measurements, with the true S_A standing in for them. Below pump
    saturation S_A does not depend on the latent; among hypotheses that fit equally well, the
    one nearest the latent filter's prior median (``latent.prior_median_m``), as its posterior
    stays at the prior where the measurements cannot tell."""
    from travmap.sim.truth import TrueAdhesion

    errors = np.array([np.mean((TrueAdhesion(with_latent(wall, sq), config).at(poses_felt).s_a
                                - s_a_felt) ** 2) for sq in LATENT_GRID_M])  # fmt: skip
    tied = np.flatnonzero(errors <= errors.min() + LATENT_TIE_MSE)
    prior = math.log(config.latent.prior_median_m)
    return float(LATENT_GRID_M[tied[np.argmin(np.abs(np.log(LATENT_GRID_M[tied]) - prior))]])


def seal_known(elevation_map, xy_m: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """(N,) the measured share of each seal ring (``ring``: the boolean mask at the map's
    resolution, odd sides) centred at (N, 2) (m) on the map."""
    m = elevation_map
    dy, dx = np.nonzero(ring)
    dy, dx = dy - ring.shape[0] // 2, dx - ring.shape[1] // 2
    rc = m.cells_of(xy_m)
    rows, cols = rc[:, :1] + dy[None, :], rc[:, 1:] + dx[None, :]
    inside = (rows >= 0) & (rows < m.shape[0]) & (cols >= 0) & (cols < m.shape[1])
    measured = m.known & ~m.interpolated
    hit = np.zeros(rows.shape, dtype=bool)
    hit[inside] = measured[rows[inside], cols[inside]]
    return hit.mean(axis=1)


def label_scores(truth: np.ndarray, drop_truth, predicted: np.ndarray, drop_pred) -> dict:
    """MSE, R^2, drop-off recall and precision of S_A ``predicted`` against ``truth``."""
    if len(truth) == 0:
        return {"n": 0}
    mse = float(np.mean((predicted - truth) ** 2))
    var = float(np.var(truth))
    tp = int(np.sum(drop_truth & drop_pred))
    return {
        "n": int(len(truth)),
        "mse": mse,
        "r2": 1.0 - mse / var if var > 0 else float("nan"),
        "dropoffs": int(drop_truth.sum()),
        "recall": tp / int(drop_truth.sum()) if drop_truth.any() else float("nan"),
        "precision": tp / int(drop_pred.sum()) if drop_pred.any() else float("nan"),
    }


def render_ms(config, wall, camera_config, stereo: bool, pose, frames: int = 4) -> float:
    """Milliseconds per rendered frame (depth + grey, + the right grey for stereo) at the body
    pose (x_m, y_m, yaw_rad), one core."""
    from travmap.frames import pose2_to_transform
    from travmap.sensing.camera import CameraModel
    from travmap.sim.camera import Open3DRenderer

    camera = CameraModel(camera_config)
    renderer = Open3DRenderer(wall, camera, config.sim.render_resolution_m)
    T = pose2_to_transform(*pose) @ camera.T_body_cam
    renderer.depth_and_grey(T)  # warm-up
    started = time.perf_counter()
    for _ in range(frames):
        renderer.depth_and_grey(T)
        if stereo:
            renderer.grey(T @ camera.T_left_right)
    return 1e3 * (time.perf_counter() - started) / frames


def features_ms_per_100(elevation_map, config, centres_rc: np.ndarray) -> float:
    """Milliseconds for the ring features of 100 centres on this map (one core)."""
    from travmap.surface.masks import kernel_from_config
    from travmap.surface.matrix import feature_columns_at

    kernel = kernel_from_config(config.features, config.robot, elevation_map.resolution_m)
    centres = np.resize(centres_rc, (100, 2))
    heights = np.asarray(elevation_map.elevation, float)
    feature_columns_at(heights, elevation_map.resolution_m, kernel, centres[:2], config.features)
    started = time.perf_counter()
    feature_columns_at(heights, elevation_map.resolution_m, kernel, centres, config.features)
    return 1e3 * (time.perf_counter() - started)


def run_one(task) -> dict:
    """One set-up on one wall: the map's accuracy, what it carries of the label, the costs."""
    name, spec, seed, distance_m, stereo = task
    warnings.simplefilter("ignore")
    from travmap import polyline
    from travmap.learning.dataset import run_wall
    from travmap.mapping.mapper import Mapper, local_accuracy, map_accuracy
    from travmap.route import mission_path
    from travmap.sim.fields import downsample_mean
    from travmap.sim.mission import run_mission
    from travmap.sim.truth import TrueAdhesion
    from travmap.surface.masks import seal_ring

    config = setup_config(name, spec, seed, distance_m, stereo)
    wall = run_wall(config, spec)
    started = time.perf_counter()
    mapper = Mapper(config)
    run_mission(config, None, wall=wall, on_frame=mapper.on_frame, on_message=mapper.handle)
    mapper.finish_refusion()
    mission_s = time.perf_counter() - started
    m = mapper.map
    factor = int(round(m.resolution_m / wall.resolution_m))
    truth = downsample_mean(wall.heights_m, factor)
    route = mission_path(config.mission)
    centres, heading = polyline.points_between(route, 0.0, polyline.length(route), POSE_SPACING_M)
    centres_rc = m.cells_of(centres)
    ring = seal_ring(config.robot, m.resolution_m)
    ahead = np.vstack([route, route[-1] + LOOKAHEAD_M * (route[-1] - route[-2])
                       / np.linalg.norm(route[-1] - route[-2])])  # fmt: skip
    along, along_heading = polyline.points_between(ahead, 0.0, polyline.length(ahead),
                                                   POSE_SPACING_M)  # fmt: skip
    normal = np.column_stack([-np.sin(along_heading), np.cos(along_heading)])
    pose_xy = np.vstack([along + d * normal for d in POSE_OFFSETS_M])
    pose_heading = np.tile(along_heading, len(POSE_OFFSETS_M))
    wall_name = (f"{spec.family} {spec.roughness_class} {spec.defect or 'no defect'} "
                 f"{spec.inclination_deg:.0f} deg")  # fmt: skip
    out = {"setup": name, "wall": wall_name, "stereo": stereo,
           "frames": dict(mapper.stats.frames_by_camera), "mission_s": mission_s}  # fmt: skip
    out.update(map_accuracy(m, truth))
    local = local_accuracy(m, truth, ring, centres_rc, config.features.min_coverage)
    out.update({f"local_{k}": v for k, v in local.items()})
    # what the map carries of the label: the physics on it, on a perfect map, on the wall
    truth_physics = TrueAdhesion(wall, config)
    drop = config.adhesion.score_dropoff_above

    def dropped(result):
        return (np.asarray(result.drop_off, bool) | (np.asarray(result.s_a) > drop)).tolist()

    felt = centres[
        truth_physics.seal_on_wall(centres) & (seal_known(m, centres, ring) >= MIN_FELT_KNOWN)
    ]
    usable = truth_physics.seal_on_wall(pose_xy) & (seal_known(m, pose_xy, ring) >= MIN_SEAL_KNOWN)
    poses = np.column_stack([pose_xy, pose_heading])[usable]
    out["s_a"] = {k: [] for k in ("pose", "wall", "map", "ceiling", "wall_drop", "map_drop",
                                  "ceiling_drop")}  # fmt: skip
    if len(poses) and len(felt) >= 5:
        felt_poses = np.column_stack([felt, np.full(len(felt), heading[0])])
        felt_s_a = truth_physics.at(felt_poses).s_a
        on_wall = truth_physics.at(poses)
        perceived, perfect = perceived_wall(m), block_wall(wall, factor)
        latents = {"map": fit_latent(config, perceived, felt_poses, felt_s_a),
                   "ceiling": fit_latent(config, perfect, felt_poses, felt_s_a)}  # fmt: skip
        on_map = TrueAdhesion(with_latent(perceived, latents["map"]), config).at(poses)
        at_best = TrueAdhesion(with_latent(perfect, latents["ceiling"]), config).at(poses)
        out["latent_m"] = latents
        out["s_a"] = {"pose": np.flatnonzero(usable).tolist(), "wall": on_wall.s_a.tolist(), "map": on_map.s_a.tolist(),
                      "ceiling": at_best.s_a.tolist(), "wall_drop": dropped(on_wall),
                      "map_drop": dropped(on_map), "ceiling_drop": dropped(at_best)}  # fmt: skip
    out["fuse_ms_per_frame"] = 1e3 * mapper.stats.fuse_time_s / max(mapper.stats.frames, 1)
    start = (float(route[0, 0]), float(route[0, 1]), float(heading[0]))
    out["render_ms"] = {c.name: render_ms(config, wall, c, stereo, start) for c in config.cameras}
    out["features_ms_per_100_rings"] = features_ms_per_100(m, config, centres_rc)
    return out


def _mean(rows: list[dict], key: str) -> float:
    values = []
    for r in rows:
        v = r.get(key)
        if isinstance(v, int | float) and math.isfinite(v):
            values.append(float(v))
    return float(np.mean(values)) if values else float("nan")


def common_poses(results: list[dict]) -> dict[str, set]:
    """Per wall: the poses ahead (indices into the study's candidate poses) that every set-up
    with any pose there maps, so that set-ups are scored on the same poses (a set-up that maps
    less of the wall would otherwise be scored on other, maybe easier, poses)."""
    sets: dict[str, set] = {}
    for r in results:
        poses = set(r["s_a"]["pose"])
        if poses:
            sets[r["wall"]] = sets[r["wall"]] & poses if r["wall"] in sets else poses
    return sets


def summarise(results: list[dict]) -> list[dict]:
    """Per set-up: the walls' means of the map's figures and costs; the label's scores over the
    poses of all its walls pooled, on the poses every set-up maps (:func:`common_poses`)."""
    common = common_poses(results)
    by: dict[str, list[dict]] = {}
    for r in results:
        by.setdefault(r["setup"], []).append(r)
    table = []
    for name, rows in by.items():
        render = {}
        for r in rows:
            for cam, ms in r["render_ms"].items():
                render.setdefault(cam, []).append(ms)
        keep = [np.isin(r["s_a"]["pose"], sorted(common.get(r["wall"], ()))) for r in rows]
        pooled = {
            k: np.concatenate([np.asarray(r["s_a"][k])[kept]
                               for r, kept in zip(rows, keep, strict=True)])
            for k in rows[0]["s_a"] if k != "pose"
        }  # fmt: skip
        on_map = label_scores(pooled["wall"], pooled["wall_drop"].astype(bool), pooled["map"],
                              pooled["map_drop"].astype(bool))  # fmt: skip
        ceiling = label_scores(pooled["wall"], pooled["wall_drop"].astype(bool),
                               pooled["ceiling"], pooled["ceiling_drop"].astype(bool))  # fmt: skip
        table.append({
            "setup": name,
            "walls": len(rows),
            "rmse_mm": 1e3 * _mean(rows, "rmse_measured_m"),
            "within_1": _mean(rows, "within_1_sigma"),
            "within_2": _mean(rows, "within_2_sigma"),
            "local_rms_mm": 1e3 * _mean(rows, "local_rmse_local_m"),
            "sq_ratio": _mean(rows, "local_sq_ratio_median"),
            "local_within_1": _mean(rows, "local_within_1_sigma_local"),
            "local_within_2": _mean(rows, "local_within_2_sigma_local"),
            "map_mse": on_map.get("mse", float("nan")),
            "map_r2": on_map.get("r2", float("nan")),
            "map_recall": on_map.get("recall", float("nan")),
            "map_precision": on_map.get("precision", float("nan")),
            "ceiling_mse": ceiling.get("mse", float("nan")),
            "ceiling_r2": ceiling.get("r2", float("nan")),
            "ceiling_recall": ceiling.get("recall", float("nan")),
            "poses": on_map["n"],
            "dropoffs": on_map.get("dropoffs", 0),
            "render_ms": {cam: float(np.mean(v)) for cam, v in render.items()},
            "fuse_ms": _mean(rows, "fuse_ms_per_frame"),
            "features_ms_100": _mean(rows, "features_ms_per_100_rings"),
        })  # fmt: skip
    return table


def print_table(table: list[dict]) -> None:
    def f(v, digits=2):
        return "-" if not (isinstance(v, float) and math.isfinite(v)) else f"{v:.{digits}f}"

    print("| set-up | RMSE mm | within 1 / 2 sigma | ring: RMS mm / Sq ratio / within 1 / 2 "
          "| physics on map: MSE / R^2 / drop-off recall / precision (poses, drop-offs) "
          "| ceiling: MSE / R^2 / recall | render ms per camera | fuse ms / frame | features ms / 100 rings |")  # fmt: skip
    print("|" + "---|" * 9)
    for t in table:
        render = ", ".join(f"{cam} {ms:.0f}" for cam, ms in t["render_ms"].items())
        print(
            f"| {t['setup']} | {f(t['rmse_mm'])} | {f(t['within_1'])} / {f(t['within_2'])} | "
            f"{f(t['local_rms_mm'])} / {f(t['sq_ratio'])} / {f(t['local_within_1'])} / "
            f"{f(t['local_within_2'])} | {f(t['map_mse'], 3)} / {f(t['map_r2'])} / "
            f"{f(t['map_recall'])} / {f(t['map_precision'])} ({t['poses']}, {t['dropoffs']}) | "
            f"{f(t['ceiling_mse'], 3)} / {f(t['ceiling_r2'])} / {f(t['ceiling_recall'])} | {render} | {f(t['fuse_ms'], 1)} | "
            f"{f(t['features_ms_100'], 0)} |"
        )


def plot(table: list[dict], path: Path) -> None:
    """R^2 of the physics on the map against the cost per frame (fusion + 100 rings' features)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 6))
    labels: dict[tuple[float, float], list[str]] = {}  # set-ups on one point share a label
    for t in table:
        cost = t["fuse_ms"] + t["features_ms_100"]
        if not (math.isfinite(cost) and math.isfinite(t["map_r2"])):
            continue
        ax.scatter(cost, t["map_r2"], color="tab:blue")
        ax.scatter(cost, t["ceiling_r2"], color="tab:gray", marker="_", s=200)
        labels.setdefault((round(cost, 0), round(t["map_r2"], 2)), []).append(t["setup"])
    for (cost, r2), names in labels.items():
        ax.annotate(" = ".join(names), (cost, r2), fontsize=7, xytext=(4, 2),
                    textcoords="offset points")  # fmt: skip
    ax.set_xscale("log")
    ax.set_xlabel("cost per frame on one core: fusion + features of 100 rings (ms)")
    ax.set_ylabel("R^2 of S_A: the physics on the map against the physics on the wall")
    ax.set_title("Sensor study (dots: the perceived map; dashes: a perfect map at its resolution)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--setups", default=None, help="comma-separated set-up names (--list)")
    parser.add_argument("--walls", type=int, default=6, help="fresh test walls (1-20)")
    parser.add_argument("--seed", type=int, default=FRESH_DATASET_SEED, help="their dataset seed")
    parser.add_argument("--distance-m", type=float, default=0.6, help="route length (m)")
    parser.add_argument("--stereo", action="store_true", help="SGBM on rendered pairs")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--png", type=Path, default=None)
    parser.add_argument("--list", action="store_true", help="list the set-ups and exit")
    args = parser.parse_args()
    if args.list:
        for name in SETUPS:
            print(name)
        return 0
    names = list(SETUPS) if args.setups is None else [s.strip() for s in args.setups.split(",")]
    unknown = [n for n in names if n not in SETUPS]
    if unknown:
        print(f"--setups: unknown {unknown} (known: {', '.join(SETUPS)})", file=sys.stderr)
        return 2
    if not 1 <= args.walls <= 20:
        print(f"--walls must be 1-20, got {args.walls}", file=sys.stderr)
        return 2
    if not 0.1 <= args.distance_m <= 2.0:
        print(f"--distance-m must be 0.1-2.0 m, got {args.distance_m}", file=sys.stderr)
        return 2
    walls = study_walls(args.seed, args.walls)
    tasks = [(n, w, args.seed, args.distance_m, args.stereo) for n in names for w in walls]
    with ProcessPoolExecutor(max(args.workers, 1)) as pool:
        results = list(pool.map(run_one, tasks))
    table = summarise(results)
    print_table(table)
    if args.json:
        args.json.write_text(json.dumps({"runs": results, "setups": table}, indent=2))
    if args.png:
        plot(table, args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
