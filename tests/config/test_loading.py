"""Config overrides from the command line (the tools' --set)."""

import pytest

from travmap.config import apply_overrides, config_from_dict
from travmap.errors import ConfigError


def test_overrides_set_dotted_keys_as_yaml_and_name_a_bad_item():
    data = apply_overrides({"map": {"resolution_m": 0.005}}, ["sim.wall.seed=12", "map.icp=false"])
    assert data == {"map": {"resolution_m": 0.005, "icp": False}, "sim": {"wall": {"seed": 12}}}
    assert config_from_dict(data).sim.wall.seed == 12
    for bad in ("map.icp", "=3", "map..icp=1", "map.resolution_m.x=1", "map.icp=[1"):
        with pytest.raises(ConfigError, match="override"):
            apply_overrides({"map": {"resolution_m": 0.005}}, [bad])
