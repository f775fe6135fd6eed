"""Write the physics' calibration prior into a model file, from an in-mission dataset.

A session's physics + latent predictor gets online intervals (MAPIE's ACI, normalised by the
physics' own spread) and a shift alarm; both start on a new wall from the (predicted, measured,
scale) pairs of training walls that the model file carries (``physics_calibration_prior`` in its
metadata, :func:`travmap.learning.training.physics_calibration_prior`). ``travmap train`` writes
them when its dataset has in-mission columns; the shipped model is trained on the paper's
dataset, which has none, so its prior comes from the training splits of an in-mission dataset:

    travmap dataset configs/in_mission.yaml --out in_mission.parquet   # or its train splits
    python tools/physics_prior.py --data in_mission.parquet --model data/models/default.skops

The pairs are the predictor as the config has it (``latent.felt_weight`` of the felt S_A;
``--config``, default: the default config); the prior records where they came from (the
dataset's file hash, its seed and splits, the felt weight). The model's estimators are kept as
they are.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from travmap.adhesion.models import load_model, save_model
from travmap.config import load_config
from travmap.errors import TravmapError
from travmap.learning.dataset import read_dataset
from travmap.learning.training import physics_calibration_prior

SPLITS = ("train", "train_extra")


def prior_with_provenance(table, dataset_meta: dict, data_hash: str, config) -> dict:
    """The prior of ``table``'s training splits with where it came from, or TravmapError."""
    prior = physics_calibration_prior(table, config, SPLITS)
    if prior is None:
        raise TravmapError(
            "the dataset has no felt samples of in-mission columns in its splits "
            f"{', '.join(SPLITS)} (make it with travmap dataset from a config such as "
            "configs/in_mission.yaml)"
        )
    import yaml

    recorded = yaml.safe_load(dataset_meta.get("config_yaml") or "") or {}
    dataset = recorded.get("dataset", {})
    runs = sum(
        int(split.get("runs", 0))
        for name, split in (dataset.get("splits") or {}).items()
        if name in SPLITS
    )
    source = (
        f"travmap dataset on the {' and '.join(SPLITS)} splits (dataset.seed "
        f"{dataset.get('seed')}, {runs} runs of {dataset.get('path_length_m')} m); the physics + "
        f"latent predictor's felt samples, with latent.felt_weight {config.latent.felt_weight:g}"
    )
    return {
        "source": source,
        "data_sha256": data_hash,
        "samples": len(prior["predicted"]),
        "felt_weight": config.latent.felt_weight,
        **prior,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--data", required=True, type=Path, help="an in-mission dataset (Parquet)")
    parser.add_argument("--model", required=True, type=Path, help="the model file to update")
    parser.add_argument("--config", type=Path, default=None, help="YAML config (latent section)")
    args = parser.parse_args(argv)
    try:
        config = load_config(args.config)
        table, dataset_meta, data_hash = read_dataset(args.data)
        bundle, metadata = load_model(args.model)
        prior = prior_with_provenance(table, dataset_meta, data_hash, config)
        metadata = {k: v for k, v in metadata.items() if k not in ("format", "version")}
        metadata["physics_calibration_prior"] = prior
        save_model(args.model, bundle, metadata)
    except TravmapError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {args.model}: physics_calibration_prior of {prior['samples']} pairs ({prior['source']})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
