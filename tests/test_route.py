"""Routes of a mission section."""

import numpy as np
import pytest

from travmap.config import config_from_dict
from travmap.errors import TravmapError
from travmap.route import mission_path, path_length


def test_lawnmower_path():
    cfg = config_from_dict(
        {
            "mission": {
                "kind": "lawnmower",
                "region_m": [-0.4, 0.5, 0.4, 1.5],
                "lane_spacing_m": 0.4,
            }
        }
    )
    path = mission_path(cfg.mission)
    np.testing.assert_allclose(
        path, [[-0.4, 0.5], [-0.4, 1.5], [0.0, 1.5], [0.0, 0.5], [0.4, 0.5], [0.4, 1.5]]
    )


def test_route_errors_name_the_mission_key():
    with pytest.raises(TravmapError, match="mission.waypoints_m: need at least two"):
        mission_path(config_from_dict({"mission": {"waypoints_m": [[0.0, 0.0]]}}).mission)
    lawn = {"mission": {"kind": "lawnmower", "region_m": [0.5, 0.5, 0.4, 1.5]}}
    with pytest.raises(TravmapError, match="mission.region_m: need x_min < x_max"):
        mission_path(config_from_dict(lawn).mission)
    assert path_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])) == pytest.approx(6.0)
