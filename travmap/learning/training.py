"""Training and evaluating the adhesion models on a dataset, on the paper's protocol.

Protocol (paper section 4): the regressors and classifiers of Fig. 5 learn on
the ``train`` split (normed walls) and are tested on ``test`` (realistic walls
of settings training never saw); the T-scaled SVR of Fig. 6 learns on
``train`` + ``train_extra``. The deployed model is the fast (distilled) SVR
with conformal intervals: it learns on ``train`` + ``train_extra`` except a
fifth of their runs, which calibrate the intervals. Runs are never split
between fitting, cross-validation folds and calibration (their samples are
correlated).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from travmap import __version__
from travmap.adhesion.latent import (
    PHYSICS_SCALE_FLOOR,
    felt_blend,
    physics_calibration,
    physics_scale,
    prior_scale_floor,
)
from travmap.adhesion.models import (
    AdhesionPredictor,
    TScaled,
    fit_with_groups,
    make_classifier,
    make_regressor,
)
from travmap.adhesion.score import AdhesionClass, classify, scale_score
from travmap.errors import TravmapError
from travmap.learning.dataset import (
    IN_MISSION_COLUMNS,
    LABEL_COLUMN,
    OPTIONAL_IN_MISSION_COLUMNS,
)
from travmap.surface.matrix import FEATURE_COLUMNS, FEATURE_UNITS, table_matrix

CLASS_NAMES = ("safe", "risky", "drop_off")
PAPER = {
    "tree": {"train": {"mse": 0.015}, "test": {"mse": 0.123}},
    "svr_T": {"test": {"mse": 0.032, "r2": 0.71}},
    "tree_classifier": {"test": {"precision": 0.57}},
    "svc": {"test": {"precision": 0.40}},
}


def _split(table, names: tuple[str, ...]):
    sub = table[table["split"].isin(names)]
    sub = sub[np.isfinite(table_matrix(sub)).all(axis=1)]
    X = table_matrix(sub)
    y = sub[LABEL_COLUMN].to_numpy(float)
    groups = (sub["split"].astype(str) + "/" + sub["run"].astype(str)).to_numpy()
    return sub, X, y, groups


def _need(table, split: str) -> None:
    if not (table["split"] == split).any():
        have = ", ".join(sorted(set(table["split"]))) or "none"
        raise TravmapError(f"the dataset has no '{split}' split (it has: {have})")


_TWO_SIDED = (FEATURE_COLUMNS.index("Ssk"), FEATURE_COLUMNS.index("inclination_deg"))
LATENT_INPUTS = ("ln_sq_sub_median", "sq_sub_sigma_ln")
PHYSICS_INPUTS = ("physics_s_a", "physics_p_dropoff", "physics_s_a_sd", "physics_bias")
# The in-mission regressors: the deployed SVR's kind, on the map's features plus what the robot
# has felt (the latent posterior), and plus the physics' prediction with that posterior.
IN_MISSION_MODELS = {
    "svr+latent": LATENT_INPUTS,
    "svr+latent+physics": LATENT_INPUTS + PHYSICS_INPUTS,
}


def in_mission_matrix(rows, inputs: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The in-mission input matrix of dataset rows (FEATURE_COLUMNS then ``inputs``) and the
    rows it can be used on: those with a felt latent (at least one update) and finite inputs."""
    derived = {"ln_sq_sub_median": np.log(rows["sq_sub_median_m"].to_numpy(float))}
    columns = [derived[c] if c in derived else rows[c].to_numpy(float) for c in inputs]
    X = np.column_stack([table_matrix(rows), *columns]) if len(rows) else np.zeros((0, 0))
    usable = (rows["latent_updates"].to_numpy(float) > 0) & np.isfinite(X).all(axis=1)
    return X, usable


def _fit_deployed(X, y, groups, config, log, name):
    """The deployed kind of model (fast SVR + conformal intervals) on (X, y): fitted on all runs
    but a calibration share, calibrated on those; returns (model, calibration runs, n calib)."""
    model_cfg, adhesion = config.model, config.adhesion
    rng = np.random.default_rng(model_cfg.seed)
    runs = np.array(sorted(set(groups)))
    calib_runs = set(
        rng.choice(
            runs, max(int(round(model_cfg.calibration_fraction * len(runs))), 2), replace=False
        )
    )
    is_cal = np.array([g in calib_runs for g in groups])
    predictor = AdhesionPredictor(
        make_regressor("svr_fast", cv_folds=model_cfg.cv_folds, n_jobs=model_cfg.n_jobs),
        confidence_level=model_cfg.confidence_level,
        safe_max=adhesion.score_safe_max,
        dropoff_above=adhesion.score_dropoff_above,
        dropoff_probability=model_cfg.dropoff_probability,
        two_sided_columns=_TWO_SIDED,  # the in-mission inputs count above the envelope only
        ignored_columns=(FEATURE_COLUMNS.index("Sku"),),
        random_state=model_cfg.seed,
    )
    log(f"fitting {name} on {int((~is_cal).sum())} samples, calibrating on {int(is_cal.sum())}")
    predictor.fit(X[~is_cal], y[~is_cal], groups=groups[~is_cal])
    predictor.conformalize(X[is_cal], y[is_cal])
    return predictor, sorted(calib_runs), int(is_cal.sum())


def train_models(table, config, log=print) -> tuple[dict, dict]:
    """Fit every model of the protocol; returns (bundle, training info)."""
    for split in ("train", "test"):
        _need(table, split)
    model_cfg, adhesion = config.model, config.adhesion
    folds = model_cfg.cv_folds
    jobs = model_cfg.n_jobs
    _, X_tr, y_tr, g_tr = _split(table, ("train",))
    full_names = ("train", "train_extra")
    _, X_all, y_all, g_all = _split(table, full_names)
    n_groups = len(set(g_tr))
    if n_groups < folds:
        raise TravmapError(
            f"the 'train' split has {n_groups} runs, fewer than model.cv_folds = {folds}"
        )
    c_tr = classify(y_tr, adhesion.score_safe_max, adhesion.score_dropoff_above)
    bundle: dict = {}
    timings: dict[str, float] = {}

    def fit(name, estimator, X, y, groups):
        t0 = time.perf_counter()
        log(f"fitting {name} on {len(y)} samples")
        fit_with_groups(estimator, X, y, groups)
        timings[name] = round(time.perf_counter() - t0, 2)
        bundle[name] = estimator

    fit("linear_poly3", make_regressor("linear_poly3"), X_tr, y_tr, g_tr)
    fit("tree", make_regressor("tree"), X_tr, y_tr, g_tr)
    fit("svr", make_regressor("svr", cv_folds=folds, n_jobs=jobs), X_tr, y_tr, g_tr)
    fit("svr_T", TScaled(make_regressor("svr", cv_folds=folds, n_jobs=jobs)), X_all, y_all, g_all)
    fit("tree_classifier", make_classifier("tree_classifier"), X_tr, c_tr, g_tr)
    fit("svc", make_classifier("svc", cv_folds=folds, n_jobs=jobs), X_tr, c_tr, g_tr)

    t0 = time.perf_counter()
    bundle["deployed"], calib_runs, n_cal = _fit_deployed(
        X_all, y_all, g_all, config, log, "the deployed model"
    )
    timings["deployed"] = round(time.perf_counter() - t0, 2)
    in_mission_rows = {}
    if _has_in_mission(table):
        sub = table[table["split"].isin(full_names)]
        groups = (sub["split"].astype(str) + "/" + sub["run"].astype(str)).to_numpy()
        for name, inputs in IN_MISSION_MODELS.items():
            X, usable = in_mission_matrix(sub, inputs)
            in_mission_rows[name] = int(usable.sum())
            if len(set(groups[usable])) < max(folds, 4):
                log(f"not fitting {name}: too few runs with a felt latent")
                continue
            t0 = time.perf_counter()
            y = sub[LABEL_COLUMN].to_numpy(float)
            try:
                bundle[name], _, _ = _fit_deployed(
                    X[usable], y[usable], groups[usable], config, log, name
                )
            except TravmapError as exc:  # too few calibration rows with a felt latent
                log(f"not fitting {name}: {exc}")
                continue
            timings[name] = round(time.perf_counter() - t0, 2)
    info = {
        "samples": {
            "train": len(y_tr),
            "train_all": len(y_all),
            "calibration": n_cal,
            **{f"{name} (felt latent)": n for name, n in in_mission_rows.items()},
        },
        "calibration_runs": sorted(calib_runs),
        "in_mission_inputs": {
            name: [*FEATURE_COLUMNS, *inputs]
            for name, inputs in IN_MISSION_MODELS.items()
            if name in bundle
        },
        "fit_time_s": timings,
        "svr_params": {k: float(v) for k, v in bundle["svr"].best_params_.items()},
    }
    return bundle, info


def _class_scores(true_cls: np.ndarray, pred_cls: np.ndarray) -> dict:
    from sklearn.metrics import precision_recall_fscore_support

    labels = [int(c) for c in (AdhesionClass.SAFE, AdhesionClass.RISKY, AdhesionClass.DROP_OFF)]
    p, r, _, support = precision_recall_fscore_support(
        true_cls, pred_cls, labels=labels, zero_division=0
    )
    present = support > 0
    predicted = np.isin(labels, pred_cls)
    macro_mask = present | predicted
    return {
        "accuracy": float(np.mean(true_cls == pred_cls)),
        "precision": float(np.mean(p[macro_mask])) if macro_mask.any() else float("nan"),
        "per_class": {
            name: {"precision": float(p[i]), "recall": float(r[i]), "support": int(support[i])}
            for i, name in enumerate(CLASS_NAMES)
        },
        "dropoff_recall": float(r[2]) if support[2] else float("nan"),
    }


TRAINED_ON = {"svr_T": ("train", "train_extra"), "deployed": ("train", "train_extra")}
CLASSIFIERS = ("tree_classifier", "svc")


def _score(name: str, model, X: np.ndarray, y: np.ndarray, adhesion) -> dict:
    """One model's metrics on (X, y); svr_T is scored in T space against T(y)."""
    from sklearn.metrics import mean_squared_error, r2_score

    def classes(s_a):
        return classify(s_a, adhesion.score_safe_max, adhesion.score_dropoff_above)

    row: dict = {"samples": len(y)}
    if name in CLASSIFIERS:
        return {**row, **_class_scores(classes(y), model.predict(X).astype(np.int8))}
    if name == "deployed":
        t0 = time.perf_counter()
        full = model.predict_full(X)
        row["predict_s"] = time.perf_counter() - t0
        pred, pred_cls = full.s_a, full.classes
        row["interval_coverage"] = float(np.mean((y >= full.lo) & (y <= full.hi)))
        row["interval_mean_width"] = float(np.mean(full.hi - full.lo))
        row["confidence_level"] = model.confidence_level
    elif name == "svr_T":
        pred, y, pred_cls = model.predict(X), scale_score(y), None
    else:
        pred = np.clip(model.predict(X), 0.0, 1.0)
        pred_cls = classes(pred)
    row["mse"] = float(mean_squared_error(y, pred))
    row["r2"] = float(r2_score(y, pred))
    if pred_cls is not None:
        row.update(_class_scores(classes(y), pred_cls))
    return row


def evaluate_models(bundle: dict, table, config) -> dict:
    """Metrics of every model of the bundle on the splits it learned from ("train") and on "test"."""
    results: dict = {}
    present = set(table["split"])
    for name, model in bundle.items():
        if name in IN_MISSION_MODELS:  # their inputs are more than the map's: in_mission_metrics
            continue
        sets = {"train": TRAINED_ON.get(name, ("train",)), "test": ("test",)}
        for set_name, splits in sets.items():
            splits = tuple(sp for sp in splits if sp in present)
            if not splits:
                continue
            _, X, y, _ = _split(table, splits)
            results.setdefault(name, {})[set_name] = _score(name, model, X, y, config.adhesion)
    return results


DRIVEN_BINS_M = {
    "0-0.5 m": (0.0, 0.5),
    "0.5-1 m": (0.5, 1.0),
    "1-2 m": (1.0, 2.0),
    "> 2 m": (2.0, math.inf),
    ">= 1 m": (1.0, math.inf),  # the target rows
}


def binary_scores(truth: np.ndarray, flagged: np.ndarray) -> dict:
    """Drop-off recall and precision of ``flagged`` against ``truth`` (both (N,) bool; NaN
    with nothing to count) and the number of true drop-offs."""
    tp = int(np.sum(truth & flagged))
    return {
        "dropoff_recall": tp / int(truth.sum()) if truth.any() else float("nan"),
        "dropoff_precision": tp / int(flagged.sum()) if flagged.any() else float("nan"),
        "dropoffs": int(truth.sum()),
    }


def _has_in_mission(table) -> bool:
    """Whether the table has the in-mission columns (made since they exist)."""
    return set(IN_MISSION_COLUMNS) - set(OPTIONAL_IN_MISSION_COLUMNS) <= set(table.columns)


def physics_predicted(rows, config) -> np.ndarray:
    """(N,) the physics + latent predictor's S_A of dataset rows as a session has it: the
    physics' with ``latent.felt_weight`` of the wall's felt S_A (:func:`~travmap.adhesion.
    latent.felt_blend`; rows of a dataset without ``felt_s_a``: the physics alone)."""
    physics = rows["physics_s_a"].to_numpy(float)
    if "felt_s_a" not in rows.columns:
        return physics
    return felt_blend(physics, rows["felt_s_a"].to_numpy(float), config.latent.felt_weight)


def _felt(rows) -> np.ndarray:
    """(N,) the dataset rows whose physics + latent prediction was made after the seal had felt
    the wall (a latent update) and has a value."""
    return (rows["latent_updates"].to_numpy(float) > 0) & np.isfinite(
        rows["physics_s_a"].to_numpy(float)
    )


def physics_calibration_prior(table, config, splits=("train", "train_extra")) -> dict | None:
    """The physics + latent predictor's (predicted, measured, scale) on the felt samples of the
    training walls, the prior its online intervals start from on a new wall (JSON-able lists;
    predicted as :func:`physics_predicted` with ``config``); None when the table has no
    in-mission columns or no such sample (whether there are enough for the confidence level
    is the calibration's to say: :func:`physics_calibration`)."""
    if not {"physics_s_a", "physics_s_a_sd", "latent_updates"} <= set(table.columns):
        return None
    rows = table[table["split"].isin(splits)]
    predicted = physics_predicted(rows, config)
    felt = _felt(rows)
    if not felt.any():
        return None
    return {
        "scale_floor": PHYSICS_SCALE_FLOOR,
        "predicted": predicted[felt].round(5).tolist(),
        "measured": rows[LABEL_COLUMN].to_numpy(float)[felt].round(5).tolist(),
        "scale": physics_scale(rows["physics_s_a_sd"].to_numpy(float))[felt].round(5).tolist(),
    }


def physics_online_intervals(rows, prior: dict | None, config):
    """The physics + latent predictor's online intervals (lo, hi) (N,) of dataset rows, as the
    robot would have them at each sample's feature time: per run, in the order the samples
    were passed, the session's calibration of it (:func:`~travmap.adhesion.latent.
    physics_calibration`: MAPIE's ACI normalised by the physics' own scale, the ``calibration``
    section) starts from ``prior`` (other walls) and takes each earlier sample of
    the run once the robot has driven past it (its label standing in for what the seal measured
    there). Nothing measured after a sample's feature time reaches its interval. NaN where the
    latent was not felt yet, or with no prior before the warm-up."""
    n = len(rows)
    lo, hi = np.full(n, np.nan), np.full(n, np.nan)
    if not config.calibration.enabled:
        return lo, hi
    predicted = physics_predicted(rows, config)
    felt = _felt(rows)
    measured = rows[LABEL_COLUMN].to_numpy(float)
    scale = physics_scale(rows["physics_s_a_sd"].to_numpy(float), prior_scale_floor(prior))
    driven = rows["driven_m"].to_numpy(float)
    # where the sample lies along the path; an upper bound before the robot's start (driven 0),
    # so a pair never becomes known before it was passed
    along = driven + rows["lookahead_at_m"].to_numpy(float)
    runs = (rows["split"].astype(str) + "/" + rows["run"].astype(str)).to_numpy()
    for run in np.unique(runs):
        index = np.flatnonzero(runs == run)
        index = index[np.argsort(along[index], kind="stable")]
        online = physics_calibration(config, prior)
        pairs = index[felt[index]]
        taken = 0
        for j in index[np.argsort(driven[index], kind="stable")]:
            while taken < len(pairs) and along[pairs[taken]] <= driven[j]:
                i = pairs[taken]
                online.observe(predicted[i], measured[i], scale[i])
                taken += 1
            if felt[j]:
                interval = online.interval(predicted[j : j + 1], scale[j : j + 1])
                if interval is not None:
                    lo[j], hi[j] = interval[0][0], interval[1][0]
    return lo, hi


def in_mission_metrics(
    bundle: dict, table, config, split: str = "test", physics_prior: dict | None = None
) -> dict | None:
    """The in-mission protocol on ``split``: each sample predicted when the robot was
    ``lookahead_m`` short of it, from the map then AND what the robot had felt by then, by the
    distance already driven on the wall (:data:`DRIVEN_BINS_M`). None when the dataset has no
    in-mission columns (made before them).

    Predictors: the deployed model on the map alone; the physics on the perceived map with the
    latent posterior (S_A mean over the posterior with ``latent.felt_weight`` of the felt S_A,
    as :func:`physics_predicted`, and beside it without the felt S_A when that weight is not 0;
    drop-off flagged at P >= 0.5), and the physics alone
    corrected by the physics' S_A bias measured under the seal on this wall so far; the in-mission
    SVRs of :data:`IN_MISSION_MODELS` where the latent has been felt; and "in-mission", the
    richest of those available per sample (the deployed model before anything is felt).
    The physics' intervals are online (:func:`physics_online_intervals`) from
    ``physics_prior`` (the training walls', :func:`physics_calibration_prior`).
    """
    from sklearn.metrics import mean_squared_error, r2_score

    if not _has_in_mission(table) or "deployed" not in bundle:
        return None
    rows = table[table["split"] == split]
    if rows.empty:
        return None
    a = config.adhesion
    y = rows[LABEL_COLUMN].to_numpy(float)
    n = len(y)
    truth_drop = classify(y, a.score_safe_max, a.score_dropoff_above) == AdhesionClass.DROP_OFF

    def model_columns(model, X, valid):
        s_a, lo, hi = (np.full(n, np.nan) for _ in range(3))
        flagged = np.zeros(n, dtype=bool)
        if valid.any():
            full = model.predict_full(X[valid])
            s_a[valid], lo[valid], hi[valid] = full.s_a, full.lo, full.hi
            flagged[valid] = full.classes == AdhesionClass.DROP_OFF
        return {"s_a": s_a, "lo": lo, "hi": hi, "flagged": flagged, "valid": valid}

    X_map = table_matrix(rows)
    predictions = {
        "deployed (map only)": model_columns(
            bundle["deployed"], X_map, np.isfinite(X_map).all(axis=1)
        )
    }
    physics = physics_predicted(rows, config)
    felt = _felt(rows)
    p_physics = rows["physics_p_dropoff"].to_numpy(float)
    physics_lo, physics_hi = physics_online_intervals(rows, physics_prior, config)
    predictions["physics + latent"] = {
        "s_a": physics,
        "lo": physics_lo,
        "hi": physics_hi,
        "flagged": p_physics >= 0.5,
        "valid": felt,
    }
    raw = rows["physics_s_a"].to_numpy(float)
    if not np.array_equal(raw, physics, equal_nan=True):
        predictions["physics + latent, no felt S_A"] = {
            "s_a": raw,
            "flagged": p_physics >= 0.5,
            "valid": felt,
        }
    corrected = np.clip(raw + rows["physics_bias"].to_numpy(float), 0.0, 1.0)
    predictions["physics + latent + bias"] = {
        "s_a": corrected,
        "flagged": (p_physics >= 0.5) | (corrected > a.score_dropoff_above),
        "valid": felt,
    }
    richest = dict(predictions["deployed (map only)"])
    for name, inputs in IN_MISSION_MODELS.items():
        if name not in bundle:
            continue
        X, usable = in_mission_matrix(rows, inputs)
        predictions[name] = model_columns(bundle[name], X, usable)
        for key in ("s_a", "lo", "hi", "flagged"):
            richest[key] = np.where(usable, predictions[name][key], richest[key])
    predictions["in-mission"] = richest
    driven = rows["driven_m"].to_numpy(float)
    out: dict = {"split": split, "samples": n, "predictors": list(predictions), "bins": {}}
    for label, (lo, hi) in DRIVEN_BINS_M.items():
        in_bin = (driven >= lo) & (driven < hi)
        entry = {}
        for name, p in predictions.items():
            m = in_bin & p["valid"] & np.isfinite(p["s_a"])
            row = {"samples": int(m.sum())}
            if m.sum() >= 2:
                row.update(
                    mse=float(mean_squared_error(y[m], p["s_a"][m])),
                    r2=float(r2_score(y[m], p["s_a"][m])) if np.ptp(y[m]) > 0 else float("nan"),
                    **binary_scores(truth_drop[m], p["flagged"][m]),
                )
                bounded = m & np.isfinite(p["lo"]) if "lo" in p else np.zeros(n, dtype=bool)
                if bounded.any():
                    row["interval_coverage"] = float(
                        np.mean((y[bounded] >= p["lo"][bounded]) & (y[bounded] <= p["hi"][bounded]))
                    )
                    row["interval_mean_width"] = float(np.mean(p["hi"][bounded] - p["lo"][bounded]))
            entry[name] = row
        out["bins"][label] = entry
    return out


def in_mission_table(result: dict) -> list[list[str]]:
    """Rows: driven bin, predictor, n, MSE, R2, drop-offs, drop-off recall and precision,
    interval coverage and mean width."""

    def f(v, digits=3):
        return "-" if v is None or not np.isfinite(v) else f"{v:.{digits}f}"

    rows = []
    for label, entry in result["bins"].items():
        for name in result["predictors"]:
            m = entry.get(name, {})
            rows.append([
                label, name, str(m.get("samples", 0)), f(m.get("mse"), 4), f(m.get("r2")),
                str(m.get("dropoffs", "-")), f(m.get("dropoff_recall")),
                f(m.get("dropoff_precision")), f(m.get("interval_coverage")),
                f(m.get("interval_mean_width")),
            ])  # fmt: skip
    return rows


IN_MISSION_HEADER = [
    "driven", "predictor", "n", "MSE", "R2", "drop-offs", "recall", "precision", "coverage",
    "width",
]  # fmt: skip


def dataset_map_resolution_m(dataset_meta: dict) -> float | None:
    """The map resolution (m) the dataset's features were computed on, from the config it
    recorded (``travmap dataset`` writes it); None when it recorded none: unknown, not guessed."""
    import yaml

    try:
        recorded = yaml.safe_load(dataset_meta.get("config_yaml") or "") or {}
        return float(recorded["map"]["resolution_m"])
    except (KeyError, TypeError, ValueError, yaml.YAMLError):
        return None


def model_metadata(
    config,
    dataset_meta: dict,
    data_hash: str,
    info: dict,
    metrics: dict,
    in_mission=None,
    physics_prior: dict | None = None,
) -> dict:
    return {
        "travmap_version": __version__,
        "feature_names": list(FEATURE_COLUMNS),
        "feature_units": {k: FEATURE_UNITS[k] for k in FEATURE_COLUMNS},
        # the ring features depend on the map's cell size: a model knows which it learnt on
        "map_resolution_m": dataset_map_resolution_m(dataset_meta),
        "target": "S_A (paper eq. 1), in [0, 1]",
        "data_sha256": data_hash,
        "dataset_class_counts": dataset_meta.get("class_counts", {}),
        "config": {
            "model": config.model.model_dump(mode="json"),
            "features": config.features.model_dump(mode="json"),
            "robot": config.robot.model_dump(mode="json"),
            "thresholds": {
                "score_safe_max": config.adhesion.score_safe_max,
                "score_dropoff_above": config.adhesion.score_dropoff_above,
            },
        },
        "training": info,
        "metrics": metrics,
        "in_mission_metrics": in_mission,
        # the training walls' residuals of the physics + latent predictor: where its online
        # intervals start on a new wall (physics_online_intervals)
        "physics_calibration_prior": physics_prior,
    }


# ----------------------------------------------------------------------------- reporting

TABLE_MODELS = ("linear_poly3", "tree", "svr", "svr_T", "tree_classifier", "svc", "deployed")


def metrics_table(metrics: dict) -> list[list[str]]:
    """Rows of the comparison table: model, set, n, MSE, R2, accuracy, precision, recalls, coverage, width."""

    def f(v, digits=3):
        return (
            "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v:.{digits}f}"
        )

    rows = []
    for name in TABLE_MODELS:
        for set_name in ("train", "test"):
            m = metrics.get(name, {}).get(set_name)
            if m is None:
                continue
            pc = m.get("per_class", {})
            rows.append(
                [
                    name,
                    set_name,
                    str(m["samples"]),
                    f(m.get("mse"), 4),
                    f(m.get("r2")),
                    f(m.get("accuracy")),
                    f(m.get("precision")),
                    f(pc.get("safe", {}).get("recall")),
                    f(pc.get("risky", {}).get("recall")),
                    f(m.get("dropoff_recall")),
                    f(m.get("interval_coverage")),
                    f(m.get("interval_mean_width")),
                ]
            )
    return rows


TABLE_HEADER = [
    "model",
    "set",
    "n",
    "MSE",
    "R2",
    "accuracy",
    "precision",
    "recall safe",
    "recall risky",
    "recall drop-off",
    "coverage",
    "width",
]


def _figure_splits(name: str, set_name: str, present: set) -> tuple[str, ...]:
    """The dataset splits a figure panel shows: the same as the metrics table's row."""
    splits = TRAINED_ON.get(name, ("train",)) if set_name == "train" else ("test",)
    return tuple(sp for sp in splits if sp in present)


def write_figures(bundle: dict, table, config, out_dir: Path) -> list[Path]:
    """Fig. 5 (predicted dots over the sorted true curve, per regressor, train and test) and Fig. 6.

    Each panel shows the samples of its row of the metrics table (the deployed model's "train"
    includes the calibration split it learned from), so n and MSE in a title equal the table's.
    The class thresholds of S_A are drawn as dotted lines.
    """
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from travmap.io.files import atomic_write_bytes

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    models = [m for m in ("linear_poly3", "tree", "svr", "deployed") if m in bundle]
    present = set(table["split"])
    sets = [s for s in ("train", "test") if (table["split"] == s).any()]
    fig, axes = plt.subplots(
        len(models), len(sets), figsize=(5 * len(sets), 2.4 * len(models)), squeeze=False
    )
    adhesion = config.adhesion
    for i, name in enumerate(models):
        for j, set_name in enumerate(sets):
            _, X, y, _ = _split(table, _figure_splits(name, set_name, present))
            ax = axes[i, j]
            order = np.argsort(y, kind="stable")
            if name == "deployed":
                full = bundle[name].predict_full(X)
                pred = full.s_a
                ax.fill_between(
                    np.arange(len(y)),
                    full.lo[order],
                    full.hi[order],
                    color="tab:blue",
                    alpha=0.15,
                    lw=0,
                    label="90 % interval",
                )
            else:
                pred = np.clip(bundle[name].predict(X), 0, 1)
            mse = float(np.mean((pred - y) ** 2))
            ax.plot(np.arange(len(y)), y[order], color="0.5", lw=2, label="true S_A")
            ax.plot(np.arange(len(y)), pred[order], ".", ms=2, color="tab:blue", label="predicted")
            for level, label in (
                (adhesion.score_safe_max, "safe | risky"),
                (adhesion.score_dropoff_above, "risky | drop-off"),
            ):
                ax.axhline(level, color="tab:red", lw=0.7, ls=":", label=label)
            ax.set_title(f"{name}, {set_name} (n={len(y)}, MSE {mse:.4f})", fontsize=9)
            ax.set_ylim(-0.05, 1.05)
            if j == 0:
                ax.set_ylabel("S_A")
            if i == 0 and j == 0 or name == "deployed" and j == 0:
                ax.legend(fontsize=6, loc="upper left", ncols=2, framealpha=0.85)
    axes[-1, 0].set_xlabel("samples, sorted by true S_A")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    written.append(atomic_write_bytes(out_dir / "fig5_regressors.png", buf.getvalue()))
    if "svr_T" in bundle and "test" in sets:
        _, X, y, _ = _split(table, ("test",))
        t_true = scale_score(y)
        pred = bundle["svr_T"].predict(X)
        order = np.argsort(t_true, kind="stable")
        fig, ax = plt.subplots(figsize=(7, 3))
        ax.plot(t_true[order], color="0.5", lw=2, label="T(true S_A)")
        ax.plot(pred[order], ".", ms=2, color="tab:red", label="T(predicted)")
        ax.set_title(
            f"T-scaled SVR, test (n={len(y)}, MSE {np.mean((pred - t_true) ** 2):.4f})", fontsize=9
        )
        ax.set_xlabel("samples, sorted")
        ax.legend(fontsize=8)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        written.append(atomic_write_bytes(out_dir / "fig6_svr_scaled.png", buf.getvalue()))
    return written
