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
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from travmap.cli import main as travmap_main
from travmap.training import PAPER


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
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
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


if __name__ == "__main__":
    main()
