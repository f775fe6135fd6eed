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
- ``perfect map k mm, one Sq_sub``: the same perfect map with ONE sub-grid roughness for the
  whole wall (the mean of its true field), what a filter of the wall's latent that knew it
  exactly would give the physics: what it misses is the latent's own variation along the wall,
  which no measurement the robot has made can tell before its seal gets there;
- ``pose + 5 mm``: the truth at the pose shifted 5 mm sideways: how smooth the label
  is in space (a label that changed under a 5 mm shift would be unpredictable noise).

MSE and R^2 of each against the label, and its drop-off recall and precision (a variant's
S_A above ``adhesion.score_dropoff_above`` against the label's), per split. The default map
resolution is 5 mm (``map.resolution_m``). With ``--min-driven-m`` only the samples with at
least that much driving on their wall behind them count: ``--min-driven-m 1`` on a dataset of
``configs/in_mission.yaml`` is the in-mission protocol's set (``travmap evaluate``, ">= 1 m"),
whose targets no predictor on a map at that resolution can beat by more than the physics on
the perfect map does, whatever it has felt (it knows the true sub-grid roughness everywhere).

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
                                  [--min-driven-m 1] [--json]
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
from travmap.learning.training import binary_scores  # noqa: E402
from travmap.sim.fields import downsample_mean  # noqa: E402
from travmap.surface.matrix import feature_columns_at  # noqa: E402

LEARNED_MODELS = ("deployed", "svr", "svr_T", "svc")

NO_DEFECTS = types.SimpleNamespace(
    vertices=np.zeros((0, 2)),
    line_id=np.zeros(0, np.int64),
    width_m=np.zeros(0),
    depth_m=np.zeros(0),
)


def perfect_map(wall, factor: int, *, carved: bool = False, one_sq_sub: bool = False):
    """The wall as a noise-free map of ``factor`` x its cells: block means of heights and Sq_sub.

    Without ``carved`` the heights are the wall's without its linear defects (cracks
    and joints, which the physics takes as ducts and a map does not hold); with it,
    the heights a camera sees, the defects carved in. ``one_sq_sub``: every cell holds the
    mean of the wall's Sq_sub field (one latent for the wall).
    """
    heights = np.asarray(wall.heights_m, float)
    mean_heights = downsample_mean(heights if carved else heights + wall.crack_fill_m, factor)
    res = factor * wall.resolution_m
    sub = downsample_mean(np.asarray(wall.sq_sub_m, float), factor)
    if one_sq_sub:
        sub = np.full_like(sub, float(np.mean(wall.sq_sub_m)))
    return types.SimpleNamespace(
        heights_m=mean_heights,
        crack_fill_m=np.zeros_like(mean_heights),
        resolution_m=res,
        origin_m=tuple(wall.origin_m),
        size_m=(mean_heights.shape[1] * res, mean_heights.shape[0] * res),
        sq_sub_m=sub,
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
        out[f"perfect map {mm:g} mm, one Sq_sub"] = (
            TrueAdhesion(perfect_map(wall, factor, one_sq_sub=True), config).at(poses).s_a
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


def ceiling_report(split_of, label, values: dict, dropoff_above: float, keep=None) -> dict:
    """Per split: n, the label's drop-offs and, per variant, MSE, R^2, drop-off recall and
    precision against the label (a drop-off: S_A above ``dropoff_above``); ``keep`` (N,) bool:
    the samples scored (None: all). Recall or precision with nothing to count is NaN."""
    keep = np.ones(len(label), dtype=bool) if keep is None else np.asarray(keep, bool)
    report = {}
    for split in dict.fromkeys(split_of):
        pick = (split_of == split) & keep
        if not pick.any():
            continue
        y = label[pick]
        truth = y > dropoff_above
        report[split] = {"n": int(pick.sum()), "drop_offs": int(truth.sum())}
        for v, predicted in values.items():
            p = predicted[pick]
            mse = float(np.mean((p - y) ** 2))
            scores = binary_scores(truth, p > dropoff_above)  # the protocol's own drop-off scores
            report[split][v] = {
                "mse": mse,
                "r2": 1.0 - mse / float(np.var(y)) if np.ptp(y) > 0 else float("nan"),
                "dropoff_recall": scores["dropoff_recall"],
                "dropoff_precision": scores["dropoff_precision"],
            }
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
    parser.add_argument(
        "--min-driven-m",
        type=float,
        default=None,
        help="score only samples with at least this much driving behind them (m; in-mission)",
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
    values = {v: np.concatenate([r[v] for r in results]) for v in variants}
    import yaml

    config = config_from_dict(yaml.safe_load(metadata["config_yaml"]), "dataset metadata")
    rows = [r for _, r in groups]
    report = ceiling_report(
        np.concatenate([np.full(len(r), key[0]) for key, r in groups]),
        np.concatenate([r["s_a"].to_numpy(float) for r in rows]),
        values,
        config.adhesion.score_dropoff_above,
        None
        if args.min_driven_m is None
        else np.concatenate([r["driven_m"].to_numpy(float) for r in rows]) >= args.min_driven_m,
    )
    learned = {}
    if feature_cells_mm:
        learned = learned_ceiling(table, groups, results, config, feature_cells_mm)
    if args.json:
        print(json.dumps({"physics": report, "learned": learned}, indent=2))
        return
    scope = "" if args.min_driven_m is None else f", samples with >= {args.min_driven_m:g} m driven"
    print(f"Physics S_A on what a map could hold, against the label ({args.data}{scope})")
    print(f"{'split':<12}{'n':>6}{'drops':>6}  " + "".join(f"{v:>34}" for v in variants))
    for split, row in report.items():
        cells = "".join(
            f"{row[v]['mse']:>8.4f} /{row[v]['r2']:>+6.2f} /{row[v]['dropoff_recall']:>5.2f} /"
            f"{row[v]['dropoff_precision']:>5.2f}  "
            for v in variants
        )
        print(f"{split:<12}{row['n']:>6}{row['drop_offs']:>6}  {cells}")
    print("each cell: MSE / R^2 / drop-off recall / drop-off precision against the label")
    if learned:
        print_learned(learned)


if __name__ == "__main__":
    main()
