"""The ground-truth survey (`travmap survey`): physics and true-surface features along a mission."""

import json

import numpy as np
import pytest

from travmap.cli import main
from travmap.config import config_from_dict
from travmap.errors import TravmapError
from travmap.survey import path_poses, run_survey, write_survey

SMALL = {
    "sim": {
        "wall": {
            "family": "normed",
            "roughness_class": "C1",
            "seed": 2,
            "size_m": [1.0, 1.4],
            "origin_m": [-0.5, -0.2],
            "resolution_m": 0.002,
        },
    },
    "mission": {"waypoints_m": [[0.0, 0.25], [0.0, 0.75]]},
    "map": {"resolution_m": 0.01},
}


def test_path_poses_follow_the_waypoints():
    poses = path_poses([[0, 0], [1, 0], [1, 1]], 0.25)
    assert len(poses) == 9
    np.testing.assert_allclose(poses[:4, 2], 0.0)
    np.testing.assert_allclose(poses[4:8, 2], np.pi / 2)
    np.testing.assert_allclose(poses[-1], [1, 1, np.pi / 2])


def test_survey_on_a_small_wall(tmp_path):
    cfg = config_from_dict(SMALL)
    result = run_survey(cfg, spacing_m=0.05)
    assert len(result.poses) == 11
    assert result.features.shape == (11, 13)
    assert np.all((result.physics.s_a >= 0) & (result.physics.s_a <= 1))
    # Vertical wall, robot heading up: the peeling moment puts the load behind the centre.
    assert np.all(result.physics.x_f < 0)
    written = write_survey(result, cfg, tmp_path)
    report = json.loads((tmp_path / "survey.json").read_text())
    assert report["poses"] == 11 and sum(report["classes"].values()) == 11
    assert {p.name for p in written} == {
        "survey.json",
        "config.yaml",
        "path.csv",
        "ground_truth.png",
    }
    assert (tmp_path / "path.csv").read_text().count("\n") == 12


def test_a_path_off_the_wall_is_named():
    cfg = config_from_dict({**SMALL, "mission": {"waypoints_m": [[0.0, 0.3], [2.0, 0.3]]}})
    with pytest.raises(TravmapError, match="mission: the path leaves the wall"):
        run_survey(cfg)


def test_survey_command_writes_outputs(tmp_path, capsys):
    cfg = {**SMALL, "session": {"output_dir": str(tmp_path), "run_name": "t"}}
    path = tmp_path / "c.yaml"
    import yaml

    path.write_text(yaml.safe_dump(cfg))
    assert main(["survey", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["poses"] > 10
    assert (tmp_path / "t-survey" / "ground_truth.png").stat().st_size > 1000


def test_survey_command_with_a_missing_wall_file_fails_clearly(tmp_path, capsys):
    import yaml

    cfg = {"sim": {"wall": {"file": str(tmp_path / "nowall.npz")}}}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["survey", str(path)]) == 2
    assert "nowall.npz: wall file not found" in capsys.readouterr().err
    assert main(["run", str(path), "--quiet"]) == 2
    assert "nowall.npz: wall file not found" in capsys.readouterr().err
