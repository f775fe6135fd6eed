"""tools/physics_prior.py: the training walls' pairs go into a model file with where they came
from, as the config's predictor has them; the model's estimators stay."""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def physics_prior(load_tool):
    return load_tool("physics_prior")


def _model_and_dataset(tmp_path, tiny_dataset):
    from sklearn.linear_model import LinearRegression

    from travmap.adhesion.models import save_model
    from travmap.learning.dataset import write_dataset

    _, table, metadata = tiny_dataset
    data = write_dataset(table, metadata, tmp_path / "d.parquet")
    fitted = LinearRegression().fit(np.arange(6.0).reshape(3, 2), [0.0, 1.0, 2.0])
    model = save_model(tmp_path / "m.skops", {"deployed": fitted}, {"feature_names": ["a", "b"]})
    return table, data, model


def test_the_prior_is_the_felt_training_samples_as_the_config_predicts_them(
    physics_prior, tmp_path, tiny_dataset
):
    from travmap.adhesion.models import load_model

    table, data, model = _model_and_dataset(tmp_path, tiny_dataset)
    config = tmp_path / "c.yaml"
    config.write_text("latent:\n  felt_weight: 0.5\n")
    assert (
        physics_prior.main(["--data", str(data), "--model", str(model), "--config", str(config)])
        == 0
    )
    bundle, meta = load_model(model)
    assert meta["feature_names"] == ["a", "b"] and list(bundle) == ["deployed"]
    prior = meta["physics_calibration_prior"]
    train = table[table["split"].isin(["train", "train_extra"])]
    felt = (train["latent_updates"] > 0) & np.isfinite(train["physics_s_a"])
    assert felt.any() and prior["samples"] == int(felt.sum()) == len(prior["measured"])
    expected = np.where(
        np.isfinite(train["felt_s_a"]),
        0.5 * train["physics_s_a"] + 0.5 * train["felt_s_a"],
        train["physics_s_a"],
    )[felt]
    np.testing.assert_allclose(prior["predicted"], expected, atol=1e-5)  # stored to 5 digits
    assert prior["felt_weight"] == 0.5 and "dataset.seed" in prior["source"]


def test_a_dataset_without_in_mission_columns_is_refused_by_name(
    physics_prior, tmp_path, tiny_dataset, capsys
):
    from travmap.learning.dataset import IN_MISSION_COLUMNS, write_dataset

    _, table, metadata = tiny_dataset
    _, _, model = _model_and_dataset(tmp_path, tiny_dataset)
    old = write_dataset(
        table.drop(columns=list(IN_MISSION_COLUMNS)), metadata, tmp_path / "o.parquet"
    )
    before = model.read_bytes()
    assert physics_prior.main(["--data", str(old), "--model", str(model)]) == 2
    assert "no felt samples of in-mission columns" in capsys.readouterr().err
    assert model.read_bytes() == before  # nothing written
