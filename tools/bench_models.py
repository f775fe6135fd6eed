"""Prediction speed of the adhesion models: 40,000 cells on one core (the issue's target: <= 0.1 s).

    python tools/bench_models.py [--model data/models/default.skops] [--data data/datasets/paper.parquet]

Rows are test-set feature rows repeated to 40,000. Compares the exact grid-searched SVR
(libsvm), the distilled fast SVR alone, and the whole calibrated predictor (S_A, interval,
P(drop-off), novelty), and the test MSE of the exact and the fast SVR on the same data; with a
model and dataset of the in-mission protocol, its SVRs too (their MSE over the rows with a felt
latent, at every distance driven).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from travmap.adhesion.models import load_model  # noqa: E402
from travmap.learning.dataset import read_dataset  # noqa: E402
from travmap.surface.matrix import table_matrix  # noqa: E402


def best_of(fn, repeats=5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--model", default="data/models/default.skops")
    parser.add_argument("--data", default="data/datasets/paper.parquet")
    parser.add_argument("--cells", type=int, default=40_000)
    args = parser.parse_args()
    bundle, _ = load_model(args.model)
    table, _, _ = read_dataset(args.data)
    test = table[table["split"] == "test"]
    X_test = table_matrix(test)
    ok = np.isfinite(X_test).all(axis=1)
    X_test, y_test = X_test[ok], test["s_a"].to_numpy(float)[ok]
    X = np.resize(X_test, (args.cells, X_test.shape[1]))
    deployed = bundle["deployed"]
    fast = deployed.regressor_
    exact = fast.teacher_
    svr = exact.best_estimator_.steps[-1][1]
    rows = [
        (
            "exact SVR (libsvm)",
            best_of(lambda: exact.predict(X), 2),
            np.mean((np.clip(exact.predict(X_test), 0, 1) - y_test) ** 2),
        ),
        (
            "fast SVR (Nystroem + ridge)",
            best_of(lambda: fast.predict(X)),
            np.mean((np.clip(fast.predict(X_test), 0, 1) - y_test) ** 2),
        ),
        (
            "calibrated predictor (all outputs)",
            best_of(lambda: deployed.predict_full(X)),
            np.mean((deployed.predict_full(X_test).s_a - y_test) ** 2),
        ),
    ]
    from travmap.learning.training import IN_MISSION_MODELS, in_mission_matrix

    for name, inputs in IN_MISSION_MODELS.items():
        if name not in bundle or not set(inputs) - {"ln_sq_sub_median"} <= set(test.columns):
            continue
        Xi, usable = in_mission_matrix(test, inputs)
        Xi, yi = Xi[usable], test["s_a"].to_numpy(float)[usable]
        model = bundle[name]
        X_many = np.resize(Xi, (args.cells, Xi.shape[1]))
        rows.append(
            (
                f"{name} (all outputs)",
                best_of(lambda m=model, X=X_many: m.predict_full(X)),
                np.mean((model.predict_full(Xi).s_a - yi) ** 2),
            )
        )
    print(
        f"{args.cells} cells, {len(svr.support_)} support vectors, {len(fast.centres_)} Nystroem components"
    )
    print(f"| {'model':36s} | {'time (s)':>8s} | {'cells/s':>10s} | {'test MSE':>8s} |")
    print(f"|{'-' * 38}|{'-' * 10}|{'-' * 12}|{'-' * 10}|")
    for name, t, mse in rows:
        print(f"| {name:36s} | {t:8.3f} | {args.cells / t:10,.0f} | {mse:8.4f} |")


if __name__ == "__main__":
    main()
