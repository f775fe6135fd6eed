"""Reproduce the paper's learning experiment (section 4) end to end, and beat it.

    python tools/reproduce_paper.py [--config configs/default.yaml] [--out runs/paper]
                                    [--data EXISTING.parquet] [--workers 2]

1. dataset: simulated runs over normed (train, train_extra) and realistic (test)
   walls, features on the perceived map, physics labels (``travmap dataset``);
2. train: the paper's LR (3rd-order polynomials), CART depth 5, SVR (grid search,
   grouped k-fold), T-scaled SVR, tree and SVC classifiers, and the deployed
   fast calibrated SVR (``travmap train``);
3. evaluate: the comparison table against the paper's numbers, Fig. 5 and 6
   (``travmap evaluate``). Everything lands in --out.

With ``--seeds 0,1,2`` the whole protocol runs once per dataset seed (the config
with ``dataset.seed`` replaced, in --out/seed-N) and a table of the test metrics
per model gives each seed's value and their mean and range (then the in-mission protocol's
figures by distance driven, when the datasets carry its columns): with
20 realistic test walls, a few very rough ones decide much of the test variance,
so one seed's figures say little on their own (about 9 min per seed here).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from travmap.cli import main as travmap_main
from travmap.learning.training import DRIVEN_BINS_M, PAPER


def run(args: list[str]) -> None:
    print("$ travmap " + " ".join(args), flush=True)
    code = travmap_main(args)
    if code != 0:
        sys.exit(code)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--config", default="configs/default.yaml")
    parser.add_argument("--out", type=Path, default=Path("runs/paper"))
    parser.add_argument("--data", type=Path, help="reuse this dataset instead of simulating one")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seeds", help="dataset seeds, comma-separated: the protocol per seed")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.seeds:
        if args.data:
            parser.error("--seeds simulates one dataset per seed; it cannot reuse --data")
        over_seeds(args, [int(v) for v in args.seeds.split(",")])
        return
    started = time.perf_counter()
    data = args.data or args.out / "dataset.parquet"
    if args.data is None:
        run(["dataset", args.config, "--out", str(data), "--workers", str(args.workers)])
    model = args.out / "model.skops"
    run(["train", args.config, "--data", str(data), "--out", str(model), "--quiet"])
    run(
        [
            "evaluate",
            str(model),
            "--data",
            str(data),
            "--config",
            args.config,
            "--figures",
            str(args.out),
        ]
    )
    print("\nthe paper (Fig. 5, 6 and text):")
    print(json.dumps(PAPER, indent=1))
    print(f"\ntotal {time.perf_counter() - started:.0f} s; outputs in {args.out}")


SEED_METRICS = ("mse", "r2", "precision", "dropoff_recall", "interval_coverage")
IN_MISSION_BANDS = tuple(DRIVEN_BINS_M)
IN_MISSION_METRICS = (
    "samples", "mse", "r2", "dropoff_recall", "dropoff_precision", "interval_coverage",
    "interval_mean_width",
)  # fmt: skip


def over_seeds(args, seeds: list[int]) -> None:
    """The protocol once per dataset seed; the test metrics per model, per seed, mean and sd."""
    import numpy as np

    from travmap.adhesion.models import load_model
    from travmap.config import config_to_yaml, load_config

    base = load_config(args.config)
    metrics, in_mission = {}, {}
    for seed in seeds:
        out = args.out / f"seed-{seed}"
        out.mkdir(parents=True, exist_ok=True)
        config = out / "config.yaml"
        seeded = base.model_copy(update={"dataset": base.dataset.model_copy(update={"seed": seed})})
        config.write_text(config_to_yaml(seeded))
        data, model = out / "dataset.parquet", out / "model.skops"
        run(["dataset", str(config), "--out", str(data), "--workers", str(args.workers), "--quiet"])
        run(["train", str(config), "--data", str(data), "--out", str(model), "--quiet"])
        meta = load_model(model)[1]
        metrics[seed] = meta["metrics"]
        in_mission[seed] = meta.get("in_mission_metrics")

    def line(label: str, key: str, values: list) -> None:
        if any(v is None for v in values):
            return
        each = " ".join(f"{v:7.3f}" for v in values)
        spread = f"{np.mean(values):6.3f} [{min(values):6.3f}, {max(values):6.3f}]"
        print(f"{label:<34} {key:<19} {each}   {spread}")

    print(f"\ntest metrics over dataset seeds {seeds}: each seed, then mean [min, max]")
    for name in metrics[seeds[0]]:
        for key in SEED_METRICS:
            line(name, key, [metrics[s][name].get("test", {}).get(key) for s in seeds])
    if all(in_mission[s] for s in seeds):
        print("\nin-mission protocol (test), by distance driven on the wall")
        for band in IN_MISSION_BANDS:
            for name in in_mission[seeds[0]]["predictors"]:
                for key in IN_MISSION_METRICS:
                    values = [in_mission[s]["bins"][band].get(name, {}).get(key) for s in seeds]
                    line(f"{band} {name}", key, values)


if __name__ == "__main__":
    main()
