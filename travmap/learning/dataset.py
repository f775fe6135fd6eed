"""Training datasets for the adhesion model: simulated runs, perceived features, physics labels.

A dataset is a set of simulated runs (the ``dataset`` config section). Each run
is one fresh wall (family, roughness class, defect, inclination drawn from the
run's seed) and one straight drive of the robot up or down it, with the full
perception chain of a session: rendered stereo depth with its noise, wheel
odometry, georeference fixes, the gtsam smoother and the elevation-map fusion.
Sample poses are drawn along and beside the path; when the robot is
``lookahead_m`` short of a sample, the 13 ring features (plus slope and
coverage) are computed on the map AS IT IS THEN, which is what the robot knows
ahead of time. The label is the physics S_A on the TRUE wall at the sample pose.

Runs are tethered (``dataset.tethered``, see ``sim.tethered``): the robot hangs on
a safety rope, so a wall that would throw it off is still driven, seen and
labelled (untethered, such walls end their run at the start and their hazards
never reach the dataset). A run whose robot has not advanced 1 cm for
``stall_timeout_s`` ends there.

Runs are independent and seeded from (dataset seed, split, run), so the rows do
not depend on how many workers made them. They run on Dask: a local cluster of
spawned worker processes by default, or an existing cluster by address.

The dataset module wires sim, mapping, surface and adhesion, like a session,
so it lives in ``learning/`` beside the training, not in ``sim/``.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import warnings
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from travmap import __version__
from travmap.adhesion.score import AdhesionClass, classify
from travmap.config import Config, config_from_dict, config_to_yaml
from travmap.errors import TravmapError
from travmap.surface.iso25178 import PARAMETER_NAMES
from travmap.surface.matrix import (
    FEATURE_COLUMNS,
    FEATURE_UNITS,
    SAMPLE_FEATURE_COLUMNS,
    feature_columns_at,
)

DATASET_FORMAT = "travmap.learning.dataset"
DATASET_VERSION = 1
LABEL_COLUMN = "s_a"
STALL_PROGRESS_M = 0.01  # advancing less than this along the path is not progress
METADATA_COLUMNS = (
    "split",
    "family",
    "run",
    "sample",
    "roughness_class",
    "defect",
    "wall_seed",
    "x_m",
    "y_m",
    "yaw_rad",
    "coverage",
    "class",
    "drop_off",
    "causes",
    "fz_n",
)
REQUIRED_COLUMNS = (*FEATURE_COLUMNS, LABEL_COLUMN, *METADATA_COLUMNS)
# The in-mission protocol's inputs, each taken at the feature time (the robot lookahead_m short
# of the sample) from the measurements felt up to then: the latent filter's posterior, the
# physics on the map as it was then with that posterior, and the distance driven on the wall.
IN_MISSION_COLUMNS = (
    "driven_m",
    "latent_updates",
    "sq_sub_median_m",
    "sq_sub_sigma_ln",
    "physics_s_a",
    "physics_s_a_no_drop",
    "physics_s_a_sd",
    "physics_p_dropoff",
    "physics_bias",
    "felt_s_a",
)
# in-mission columns a dataset made before them lacks (read as nothing felt)
OPTIONAL_IN_MISSION_COLUMNS = ("felt_s_a",)

GENERATOR_SETTINGS = {
    "normed": "fine-grained patches: Gaussian autocorrelation, correlation length 2-6 mm, one "
    "roughness class per wall, at most one defect kind placed in the middle third",
    "realistic": "coarser walls: self-affine spectrum (Hurst 0.8) rolled off at 8-25 mm, formwork "
    "waviness 0.3-1.5 mm over 0.5-1.5 m, two blended roughness classes, a defect mixture "
    "(bug holes, cracks, joints, spalls, steps, formwork tie holes) at the split's density",
}


@dataclass(frozen=True)
class RunSpec:
    """One simulated run of a dataset: everything that makes it differ from another."""

    split: str
    run: int
    family: str
    roughness_class: str
    defect: str | None
    defect_density: float
    inclination_deg: float
    wall_seed: int
    texture_seed: int
    upward: bool
    sample_seed: int


def plan_runs(config: Config) -> list[RunSpec]:
    """The runs of the configured dataset in the splits' order, each drawn from its own seed
    (dataset seed, split name, run index)."""
    specs = []
    for name, split in config.dataset.splits.items():
        split_seed = zlib.crc32(name.encode())  # by name: reordering the splits changes nothing
        for run in range(split.runs):
            rng = np.random.default_rng([config.dataset.seed, split_seed, run, 77])
            defect = str(rng.choice(split.defect_kinds)) if split.family == "normed" else None
            specs.append(
                RunSpec(
                    split=name,
                    run=run,
                    family=split.family,
                    roughness_class=str(rng.choice(split.roughness_classes)),
                    defect=None if defect in (None, "none") else defect,
                    defect_density=float(rng.uniform(*split.defect_density_range)),
                    inclination_deg=float(rng.choice(split.inclinations_deg)),
                    wall_seed=int(rng.integers(0, 2**31 - 1)),
                    texture_seed=int(rng.integers(0, 2**31 - 1)),
                    upward=bool(rng.random() < 0.5),
                    sample_seed=int(rng.integers(0, 2**31 - 1)),
                )
            )
    return specs


def _run_layout(config: Config) -> tuple[tuple[float, float], tuple[float, float], float]:
    """Wall origin (m), path start and end y (m) of every run; the path runs along x = 0."""
    d = config.dataset
    margin = config.robot.outer_seal_outer_radius_m + 0.1
    width, height = d.wall_size_m
    if height < d.path_length_m + 2 * margin:
        raise TravmapError(
            f"dataset.wall_size_m: the wall must be at least path_length_m + {2 * margin:.2f} m high "
            f"for the seal to stay on it (got {height} m for a {d.path_length_m} m path)"
        )
    if width < 2 * (d.lateral_range_m + margin):
        raise TravmapError(
            f"dataset.wall_size_m: the wall must be at least {2 * (d.lateral_range_m + margin):.2f} m "
            f"wide for samples {d.lateral_range_m} m beside the path (got {width} m)"
        )
    return (-width / 2, -margin), (0.0, d.path_length_m), margin


def run_config(config: Config, spec: RunSpec) -> Config:
    """The session config of one run: the base config with this run's wall, path and inclination."""
    d = config.dataset
    origin, (y0, y1), _ = _run_layout(config)
    data = config.model_dump(mode="json")
    start, end = ((0.0, y0), (0.0, y1)) if spec.upward else ((0.0, y1), (0.0, y0))
    data["georeference"]["wall_inclination_deg"] = spec.inclination_deg
    data["map"].update(size_m=list(d.wall_size_m), origin_m=list(origin))
    sim = data["sim"]
    sim["wall"].update(
        family=spec.family,
        roughness_class=spec.roughness_class,
        seed=spec.wall_seed,
        size_m=list(d.wall_size_m),
        origin_m=list(origin),
        file=None,
    )
    data["mission"].update(kind="waypoints", waypoints_m=[start, end], speed_m_s=d.speed_m_s)
    sim["texture_seed"] = spec.texture_seed
    sim["record_stereo"] = False
    sim["tethered"] = d.tethered
    return config_from_dict(data, f"dataset run {spec.split}/{spec.run}")


def run_wall(config: Config, spec: RunSpec):
    """The TRUE wall of one run (a :class:`travmap.sim.surfaces.Wall`); config: the run's config."""
    from travmap.sim.surfaces import WallSpec, generate_wall

    w = config.sim.wall
    return generate_wall(
        WallSpec(
            spec.family,
            spec.roughness_class,
            spec.wall_seed,
            tuple(w.size_m),
            tuple(w.origin_m),
            w.resolution_m,
            defect=spec.defect,
            defect_density=spec.defect_density,
        )
    )


def _in_mission_inputs(latent, elevation_map, xy: np.ndarray, yaw: np.ndarray) -> dict:
    """The in-mission inputs of samples at (x, y, yaw) from the latent as it is NOW, carried to
    each sample's distance from the robot (the latent's drift over it)."""
    from travmap.adhesion.latent import predict_with_latent

    n = len(xy)
    estimate = latent.estimate()
    out = {
        "latent_updates": np.full(n, float(estimate.updates)),
        "sq_sub_median_m": np.full(n, estimate.median_m),
        "sq_sub_sigma_ln": np.full(n, estimate.sigma_ln),
        "physics_bias": np.full(n, latent.bias),
        "felt_s_a": np.full(n, latent.felt_s_a),
    }
    poses = np.column_stack([xy, yaw])
    window = latent.window(elevation_map, poses)
    names = ("physics_s_a", "physics_s_a_no_drop", "physics_s_a_sd", "physics_p_dropoff")
    out.update({name: np.full(n, np.nan) for name in names})
    if window is None:
        return out
    prepared, known = window
    usable = known >= latent.settings.min_known_fraction
    if usable.any():
        predicted = predict_with_latent(
            latent.physics,
            prepared,
            poses[usable],
            latent.filter,
            ahead_m=latent.distance_from_robot(xy[usable]),
        )
        for name, values in zip(
            names,
            (predicted.s_a, predicted.s_a_no_drop, predicted.s_a_sd, predicted.p_dropoff),
            strict=True,
        ):
            out[name][usable] = values
    return out


def simulate_run(config_data: dict, spec: RunSpec) -> dict:
    """Simulate one run; the rows (a dict of equal-length columns) and a summary of the run.

    ``config_data`` is the base config as a JSON-able dict (it crosses process
    boundaries to Dask workers).
    """
    from travmap.adhesion.latent import LatentStage
    from travmap.frames import transform_to_pose2
    from travmap.io import topics
    from travmap.mapping.mapper import Mapper
    from travmap.sim.mission import run_mission
    from travmap.sim.truth import true_adhesion
    from travmap.surface.masks import kernel_from_config

    base = config_from_dict(config_data, "dataset config")
    config = run_config(base, spec)
    d = base.dataset
    wall = run_wall(config, spec)
    start, end = (np.asarray(p, float) for p in config.mission.waypoints_m)
    direction = (end - start) / np.linalg.norm(end - start)
    normal = np.array([-direction[1], direction[0]])
    rng = np.random.default_rng(spec.sample_seed)
    n = d.samples_per_run
    along = np.sort(rng.uniform(d.lookahead_m + 0.1, d.path_length_m, n))
    lateral = rng.uniform(-d.lateral_range_m, d.lateral_range_m, n)
    xy = start + along[:, None] * direction + lateral[:, None] * normal
    yaw = np.full(n, math.atan2(direction[1], direction[0]))

    mapper = Mapper(config)
    latent = LatentStage(config)
    route = np.array([start, end])
    kernel = kernel_from_config(config.features, config.robot, config.map.resolution_m)
    columns = {name: np.full(n, np.nan) for name in (*SAMPLE_FEATURE_COLUMNS, *IN_MISSION_COLUMNS)}
    columns["coverage"][:] = 0.0
    taken = np.zeros(n, dtype=bool)
    taken_at = np.full(n, np.nan)
    advanced = {"progress_m": -math.inf, "time_s": 0.0}

    def on_frame(frame) -> None:
        mapper.on_frame(frame)
        progress = float(np.dot(frame.T_map_body_true[:2, 3] - start, direction))
        if progress > advanced["progress_m"] + STALL_PROGRESS_M:
            advanced.update(progress_m=progress, time_s=frame.time_s)
        due = np.flatnonzero(~taken & (along - d.lookahead_m <= progress))
        if len(due) == 0 or not np.isfinite(mapper.map.elevation).any():
            return
        sampled = feature_columns_at(
            mapper.map.elevation,
            config.map.resolution_m,
            kernel,
            mapper.map.cells_of(xy[due]),
            config.features,
        )
        for name, values in sampled.items():
            columns[name][due] = values
        for name, values in _in_mission_inputs(latent, mapper.map, xy[due], yaw[due]).items():
            columns[name][due] = values
        columns["driven_m"][due] = max(progress, 0.0)
        taken[due] = True
        taken_at[due] = progress

    def on_message(topic: str, time_s: float, data: dict) -> None:
        mapper.handle(topic, time_s, data)
        if topic == topics.ADHESION_MEASURED:
            current = mapper.current_pose()
            if current is not None:
                latent.on_measurement(data, transform_to_pose2(current[0]), mapper.map, route)

    def stalled(time_s: float) -> bool:
        return time_s - advanced["time_s"] > d.stall_timeout_s

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = run_mission(
            config,
            on_frame=on_frame,
            on_message=on_message,
            on_tick=lambda t, frames: bool(taken.all()) or stalled(t),
            wall=wall,
        )
        physics = true_adhesion(wall, np.column_stack([xy, yaw]), config)
    keep = np.flatnonzero(taken)
    s_a = physics.s_a[keep]
    classes = classify(s_a, config.adhesion.score_safe_max, config.adhesion.score_dropoff_above)
    rows = {name: columns[name][keep] for name in (*PARAMETER_NAMES, "slope_deg")}
    rows.update(
        inclination_deg=np.full(len(keep), spec.inclination_deg),
        s_a=s_a,
        split=[spec.split] * len(keep),
        family=[spec.family] * len(keep),
        run=np.full(len(keep), spec.run),
        sample=keep,
        roughness_class=[spec.roughness_class] * len(keep),
        defect=[spec.defect or "none"] * len(keep),
        wall_seed=np.full(len(keep), spec.wall_seed),
        x_m=xy[keep, 0],
        y_m=xy[keep, 1],
        yaw_rad=yaw[keep],
        coverage=columns["coverage"][keep],
        lookahead_at_m=along[keep] - taken_at[keep],
        **{"class": [AdhesionClass(int(c)).name.lower() for c in classes]},
        drop_off=physics.drop_off[keep].astype(bool),
        causes=["+".join(physics.cause_names(int(i))) for i in keep],
        fz_n=physics.fz[keep],
        # the drive's own failure (a wheel at an edge it cannot be pushed over): no drop-off by
        # the label, but the cause a simulated robot's slide has after it grinds there
        stalled=physics.flags["stalled"][keep].astype(bool),
        drive_margin_n=physics.margins["drive"][keep],
        **{name: columns[name][keep] for name in IN_MISSION_COLUMNS},
    )
    return {
        "rows": rows,
        "summary": {
            **asdict(spec),
            "samples": int(n),
            "samples_kept": len(keep),
            "frames": summary.frames,
            "sim_time_s": round(summary.sim_time_s, 3),
            "wall_time_s": round(summary.wall_time_s, 3),
            "mission_drop_off": summary.drop_off is not None,
            "rope_holds": summary.rope_holds,
            "stalled": bool(
                not taken.all() and summary.drop_off is None and stalled(summary.sim_time_s)
            ),
        },
    }


# ----------------------------------------------------------------------------- the whole dataset


def generate_dataset(
    config: Config,
    workers: int | None = None,
    scheduler: str | None = None,
    on_run_done: Callable[[int, int], None] | None = None,
):
    """Simulate every run of ``config.dataset``; returns (pandas DataFrame, metadata dict).

    workers: local Dask worker processes (default ``config.dataset.workers``; 0 =
    in this process); scheduler: address of an existing Dask cluster (overrides
    workers). on_run_done(done, total) reports progress. Rows come out in run
    order whatever the worker count.
    """
    import pandas as pd

    specs = plan_runs(config)
    if not specs:
        raise TravmapError("dataset.splits: no runs configured (every split has runs: 0)")
    _run_layout(config)
    data = config.model_dump(mode="json")
    workers = config.dataset.workers if workers is None else workers
    results: list[dict | None] = [None] * len(specs)
    if scheduler is None and workers == 0:
        for i, spec in enumerate(specs):
            results[i] = simulate_run(data, spec)
            if on_run_done:
                on_run_done(i + 1, len(specs))
    else:
        results = _run_on_dask(data, specs, workers, scheduler, on_run_done)
    frames = [pd.DataFrame(r["rows"]) for r in results if r["rows"]["s_a"].size]
    table = (
        pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=REQUIRED_COLUMNS)
    )
    metadata = dataset_metadata(config, table, [r["summary"] for r in results])
    return table, metadata


def _run_on_dask(data, specs, workers, scheduler, on_run_done) -> list[dict]:
    from dask.distributed import as_completed

    from travmap.cluster import dask_client

    with dask_client(scheduler, workers) as client:
        futures = client.map(simulate_run, [data] * len(specs), specs, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[dict | None] = [None] * len(specs)
        for done, future in enumerate(as_completed(futures), start=1):
            results[index[future.key]] = future.result()
            if on_run_done:
                on_run_done(done, len(specs))
        return results


def class_counts(table) -> dict[str, dict[str, int]]:
    """Per split, the number of safe / risky / drop_off samples."""
    counts: dict[str, dict[str, int]] = {}
    for split in dict.fromkeys(table["split"]):
        sub = table[table["split"] == split]
        counts[split] = {
            name: int((sub["class"] == name).sum()) for name in ("safe", "risky", "drop_off")
        }
    return counts


def dataset_metadata(config: Config, table, runs: list[dict]) -> dict:
    """What a dataset file records about itself (JSON-able)."""
    splits = {}
    for name, split in config.dataset.splits.items():
        splits[name] = {
            **split.model_dump(mode="json"),
            "generator_settings": GENERATOR_SETTINGS[split.family],
        }
    return {
        "format": DATASET_FORMAT,
        "version": DATASET_VERSION,
        "travmap_version": __version__,
        "feature_columns": list(FEATURE_COLUMNS),
        "feature_units": {k: FEATURE_UNITS[k] for k in FEATURE_COLUMNS},
        "label_column": LABEL_COLUMN,
        "splits": splits,
        "class_counts": class_counts(table) if len(table) else {},
        "runs": runs,
        "config_yaml": config_to_yaml(config),
    }


# ----------------------------------------------------------------------------- files


def write_dataset(table, metadata: dict, path: str | Path) -> Path:
    """Write the dataset as Parquet (pyarrow) with its metadata in the schema, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from travmap.io.files import atomic_write_bytes

    path = Path(path)
    if not path.parent.exists():
        raise TravmapError(f"{path}: the folder {path.parent} does not exist")
    arrow = pa.Table.from_pandas(table, preserve_index=False)
    arrow = arrow.replace_schema_metadata(
        {**(arrow.schema.metadata or {}), b"travmap": json.dumps(metadata).encode()}
    )
    buffer = io.BytesIO()
    pq.write_table(arrow, buffer, compression="zstd")
    return atomic_write_bytes(path, buffer.getvalue())


def read_dataset(path: str | Path, required: tuple[str, ...] = REQUIRED_COLUMNS):
    """Read a dataset file; returns (pandas DataFrame, metadata dict, sha256 of the file).

    Fails with a clear message when the file is missing, is not Parquet, or
    lacks any of the ``required`` columns (all missing ones are named).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from travmap.io.files import read_bytes

    path = Path(path)
    raw = read_bytes(path, "dataset")
    try:
        arrow = pq.read_table(pa.BufferReader(raw))
    except (pa.ArrowException, OSError) as exc:
        raise TravmapError(f"{path}: not a Parquet dataset ({exc})") from None
    missing = [c for c in required if c not in arrow.column_names]
    if missing:
        raise TravmapError(f"{path}: the dataset lacks the columns {', '.join(missing)}")
    meta_raw = (arrow.schema.metadata or {}).get(b"travmap")
    try:
        metadata = json.loads(meta_raw) if meta_raw else {}
    except ValueError:
        metadata = {}
    return arrow.to_pandas(), metadata, hashlib.sha256(raw).hexdigest()
