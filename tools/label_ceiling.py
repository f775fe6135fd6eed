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

With ``--learned``, the same question is put to the learning protocol: the
dataset's features (the 13 ring parameters, slope, coverage) are recomputed on the
perfect maps of ``--learned-cells-mm`` (the heights a camera sees, cracks and
joints carved in; 1 mm is the true wall itself), and the models are trained and
evaluated on them exactly as ``travmap train`` does (``training.train_models``,
the dataset's own config). The perceived dataset itself is trained alike for
comparison. What a model trained on a perfect map cannot reach, no map at that
resolution can give it through these features. About two minutes per row on 2 cores.

    python tools/label_ceiling.py [--data data/datasets/paper.parquet] [--workers 2]
                                  [--cells-mm 2,3,5] [--learned] [--learned-cells-mm 1,2,5]
                                  [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import types
from concurrent.futures import ProcessPoolExecutor

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from travmap.config import config_from_dict  # noqa: E402
from travmap.frames import cells_of  # noqa: E402
from travmap.learning.dataset import RunSpec, read_dataset, run_config, run_wall  # noqa: E402
from travmap.sim.fields import downsample_mean  # noqa: E402
from travmap.surface.matrix import feature_columns_at  # noqa: E402

LEARNED_MODELS = ("deployed", "svr", "svr_T", "svc")

NO_DEFECTS = types.SimpleNamespace(
    vertices=np.zeros((0, 2)),
    line_id=np.zeros(0, np.int64),
    width_m=np.zeros(0),
    depth_m=np.zeros(0),
)


def perfect_map(wall, factor: int, *, carved: bool = False):
    """The wall as a noise-free map of ``factor`` x its cells: block means of heights and Sq_sub.

    Without ``carved`` the heights are the wall's without its linear defects (cracks
    and joints, which the physics takes as ducts and a map does not hold); with it,
    the heights a camera sees, the defects carved in.
    """
    heights = np.asarray(wall.heights_m, float)
    mean_heights = downsample_mean(heights if carved else heights + wall.crack_fill_m, factor)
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


def map_features(heights_map, poses: np.ndarray, config) -> dict[str, np.ndarray]:
    """The dataset's feature columns at ``poses`` ((N, 3) x_m, y_m, yaw_rad) on a perfect map,
    computed as ``travmap dataset`` computes them on the perceived map; inclination_deg is
    left to the caller."""
    from travmap.surface.masks import kernel_from_config

    res = heights_map.resolution_m
    return feature_columns_at(
        np.asarray(heights_map.heights_m, float),
        res,
        kernel_from_config(config.features, config.robot, res),
        cells_of(poses[:, :2], heights_map.origin_m, res),
        config.features,
    )


def run_ceiling(task) -> dict[str, np.ndarray]:
    """The S_A variants of one run's samples (see the module docstring).

    ``task``: (config YAML, run spec fields, poses (N, 3), physics cell sizes (mm),
    feature cell sizes (mm), empty for none). With feature cell sizes, the result also
    holds ``features``: {cell size mm: {column: (N,) values}} from :func:`map_features`.
    """
    import yaml

    from travmap.sim.truth import TrueAdhesion

    config_yaml, spec_fields, poses, cells_mm, feature_cells_mm = task
    base = config_from_dict(yaml.safe_load(config_yaml), "dataset metadata")
    spec = RunSpec(**{k: spec_fields[k] for k in RunSpec.__dataclass_fields__})
    config = run_config(base, spec)
    wall = run_wall(config, spec)
    factor_of_mm = 1e-3 / wall.resolution_m
    truth = TrueAdhesion(wall, config)
    heights_only = perfect_map(wall, 1)  # the same heights, without the linear-defect ducts
    out = {
        "truth": truth.at(poses).s_a,
        "heights only": TrueAdhesion(heights_only, config).at(poses).s_a,
    }
    for mm in cells_mm:
        factor = int(round(mm * factor_of_mm))
        out[f"perfect map {mm:g} mm"] = (
            TrueAdhesion(perfect_map(wall, factor), config).at(poses).s_a
        )
    sideways = np.column_stack([-np.sin(poses[:, 2]), np.cos(poses[:, 2])]) * 0.005
    out["pose + 5 mm"] = truth.at(poses + np.column_stack([sideways, np.zeros(len(poses))])).s_a
    if feature_cells_mm:
        out["features"] = {
            mm: map_features(
                perfect_map(wall, int(round(mm * factor_of_mm)), carved=True), poses, config
            )
            for mm in feature_cells_mm
        }
    return out


def learned_ceiling(table, groups, results, config, feature_cells_mm) -> dict[str, dict]:
    """Test metrics of the protocol's models trained on the dataset and on each perfect map."""
    from travmap.learning.training import evaluate_models, train_models

    variants = {"perceived map (the dataset)": table}
    for mm in feature_cells_mm:
        variant = table.copy()
        for (_, rows), result in zip(groups, results, strict=True):
            for column, values in result["features"][mm].items():
                variant.loc[rows.index, column] = values
        variants[f"perfect map {mm:g} mm"] = variant
    report = {}
    for name, variant in variants.items():
        print(f"training on the {name} ...", file=sys.stderr, flush=True)
        bundle, _ = train_models(variant, config, log=lambda msg: None)
        metrics = evaluate_models({k: bundle[k] for k in LEARNED_MODELS}, variant, config)
        report[name] = {model: metrics[model]["test"] for model in LEARNED_MODELS}
    return report


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v.strip()]


def print_learned(report: dict) -> None:
    print("\nThe protocol's models trained on each map's features, on the test split")
    header = "".join(f"{m:>30}" for m in LEARNED_MODELS)
    print(f"{'features from':<30}{header}")
    for name, row in report.items():
        cells = ""
        for model in LEARNED_MODELS:
            m = row[model]
            if "mse" in m:
                text = f"{m['mse']:.4f} / {m['r2']:+.2f}"
                if "precision" in m:
                    text += f" / {m['precision']:.2f} / {m['dropoff_recall']:.2f}"
            else:
                text = f"- / - / {m['precision']:.2f} / {m['dropoff_recall']:.2f}"
            cells += f"{text:>30}"
        print(f"{name:<30}{cells}")
    print(
        "each cell: MSE / R^2 / three-class precision / drop-off recall (svr_T: in T space, eq. 4)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--data", default="data/datasets/paper.parquet")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cells-mm", default="2,3,5", help="perfect-map cell sizes (mm)")
    parser.add_argument(
        "--learned", action="store_true", help="also train the models on perfect-map features"
    )
    parser.add_argument(
        "--learned-cells-mm", default="1,2,5", help="perfect-map cell sizes for --learned (mm)"
    )
    parser.add_argument("--json", action="store_true", help="print the tables as JSON")
    args = parser.parse_args()
    cells_mm = _floats(args.cells_mm)
    feature_cells_mm = _floats(args.learned_cells_mm) if args.learned else []
    table, metadata, _ = read_dataset(args.data)
    runs = {(r["split"], r["run"]): r for r in metadata["runs"]}
    groups = list(table.groupby(["split", "run"], sort=False))
    tasks = [
        (
            metadata["config_yaml"],
            runs[key],
            rows[["x_m", "y_m", "yaw_rad"]].to_numpy(float),
            cells_mm,
            feature_cells_mm,
        )
        for key, rows in groups
    ]
    with ProcessPoolExecutor(max(args.workers, 1)) as pool:
        results = list(pool.map(run_ceiling, tasks))
    variants = [v for v in results[0] if v != "features"]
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
    learned = {}
    if feature_cells_mm:
        import yaml

        config = config_from_dict(yaml.safe_load(metadata["config_yaml"]), "dataset metadata")
        learned = learned_ceiling(table, groups, results, config, feature_cells_mm)
    if args.json:
        print(json.dumps({"physics": report, "learned": learned}, indent=2))
        return
    print(f"Physics S_A on what a map could hold, against the label ({args.data})")
    print(f"{'split':<12}{'n':>6}  " + "".join(f"{v:>22}" for v in variants))
    for split, row in report.items():
        cells = "".join(f"{row[v]['mse']:>10.4f} / {row[v]['r2']:>+8.2f}  " for v in variants)
        print(f"{split:<12}{row['n']:>6}  {cells}")
    print("each cell: MSE / R^2 against the label")
    if learned:
        print_learned(learned)


if __name__ == "__main__":
    main()
