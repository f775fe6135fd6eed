"""How much of the adhesion label any height map at a given resolution can carry.

For every sample of a dataset (``travmap dataset``), the run's TRUE wall is
regenerated from the dataset's metadata and the physics S_A is evaluated at the
sample pose on versions of that wall a map could at best hold:

- ``truth``: the wall itself (1 mm), all defects: reproduces the label;
- ``heights only``: the same heights without the linear-defect ducts (cracks and
  joints as vectors, which a height map does not hold);
- ``perfect map k mm``: the heights block-averaged to k mm cells, noise-free, with
  the TRUE sub-grid roughness Sq_sub averaged alike. This is a perfect elevation map
  at that resolution (no stereo noise, no pose error) read by the exact physics
  that made the labels. What it misses is decided below the cell size: a learned
  model can only guess it from what the resolved texture says, statistically,
  about the finer one (and normed and realistic walls say it differently);
- ``pose + 5 mm``: the truth at the pose shifted 5 mm sideways: how smooth the label
  is in space (a label that changed under a 5 mm shift would be unpredictable noise).

MSE and R^2 of each against the label, per split. The default map resolution is
5 mm (``map.resolution_m``).

    python tools/label_ceiling.py [--data data/datasets/paper.parquet] [--workers 2]
                                  [--cells-mm 2,3,5] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import types
from concurrent.futures import ProcessPoolExecutor

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from travmap.config import config_from_dict  # noqa: E402
from travmap.dataset import RunSpec, read_dataset, run_config, run_wall  # noqa: E402
from travmap.sim.surfaces import downsample_mean  # noqa: E402

NO_DEFECTS = types.SimpleNamespace(
    vertices=np.zeros((0, 2)),
    line_id=np.zeros(0, np.int64),
    width_m=np.zeros(0),
    depth_m=np.zeros(0),
)


def perfect_map(wall, factor: int):
    """The wall as a noise-free map of ``factor`` x its cells: block means of heights and Sq_sub."""
    mean_heights = downsample_mean(np.asarray(wall.heights_m, float) + wall.crack_fill_m, factor)
    res = factor * wall.resolution_m
    return types.SimpleNamespace(
        heights_m=mean_heights,
        crack_fill_m=np.zeros_like(mean_heights),
        resolution_m=res,
        origin_m=tuple(wall.origin_m),
        size_m=(mean_heights.shape[1] * res, mean_heights.shape[0] * res),
        sq_sub_m=downsample_mean(np.asarray(wall.sq_sub_m, float), factor),
        defects=NO_DEFECTS,
    )


def run_ceiling(task) -> dict[str, np.ndarray]:
    """The S_A variants of one run's samples (see the module docstring)."""
    import yaml

    from travmap.adhesion.physics import evaluate, prepare_wall
    from travmap.frames import Georeference

    config_yaml, spec_fields, poses, cells_mm = task
    base = config_from_dict(yaml.safe_load(config_yaml), "dataset metadata")
    spec = RunSpec(**{k: spec_fields[k] for k in RunSpec.__dataclass_fields__})
    config = run_config(base, spec)
    wall = run_wall(config, spec)
    factor_of_mm = 1e-3 / wall.resolution_m
    geo = Georeference.from_config(config.georeference)
    args = (
        config.robot,
        config.adhesion,
        geo.inclination_rad,
        tuple(geo.downhill_direction_map),
    )
    prepared = prepare_wall(wall, config.adhesion)
    heights_only = perfect_map(wall, 1)  # the same heights, without the linear-defect ducts
    out = {
        "truth": evaluate(prepared, poses, *args).s_a,
        "heights only": evaluate(heights_only, poses, *args).s_a,
    }
    for mm in cells_mm:
        factor = int(round(mm * factor_of_mm))
        out[f"perfect map {mm:g} mm"] = evaluate(perfect_map(wall, factor), poses, *args).s_a
    sideways = np.column_stack([-np.sin(poses[:, 2]), np.cos(poses[:, 2])]) * 0.005
    out["pose + 5 mm"] = evaluate(
        prepared, poses + np.column_stack([sideways, np.zeros(len(poses))]), *args
    ).s_a
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--data", default="data/datasets/paper.parquet")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cells-mm", default="2,3,5", help="perfect-map cell sizes (mm)")
    parser.add_argument("--json", action="store_true", help="print the table as JSON")
    args = parser.parse_args()
    cells_mm = [float(v) for v in args.cells_mm.split(",")]
    table, metadata, _ = read_dataset(args.data)
    runs = {(r["split"], r["run"]): r for r in metadata["runs"]}
    groups = list(table.groupby(["split", "run"], sort=False))
    tasks = [
        (
            metadata["config_yaml"],
            runs[key],
            rows[["x_m", "y_m", "yaw_rad"]].to_numpy(float),
            cells_mm,
        )
        for key, rows in groups
    ]
    with ProcessPoolExecutor(max(args.workers, 1)) as pool:
        results = list(pool.map(run_ceiling, tasks))
    variants = list(results[0])
    split_of = np.concatenate([np.full(len(rows), key[0]) for key, rows in groups])
    label = np.concatenate([rows["s_a"].to_numpy(float) for _, rows in groups])
    values = {v: np.concatenate([r[v] for r in results]) for v in variants}
    report = {}
    for split in dict.fromkeys(split_of):
        pick = split_of == split
        y = label[pick]
        report[split] = {"n": int(pick.sum())}
        for v in variants:
            mse = float(np.mean((values[v][pick] - y) ** 2))
            report[split][v] = {"mse": mse, "r2": 1.0 - mse / float(np.var(y))}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"Physics S_A on what a map could hold, against the label ({args.data})")
    print(f"{'split':<12}{'n':>6}  " + "".join(f"{v:>22}" for v in variants))
    for split, row in report.items():
        cells = "".join(f"{row[v]['mse']:>10.4f} / {row[v]['r2']:>+8.2f}  " for v in variants)
        print(f"{split:<12}{row['n']:>6}  {cells}")
    print("each cell: MSE / R^2 against the label")


if __name__ == "__main__":
    main()
