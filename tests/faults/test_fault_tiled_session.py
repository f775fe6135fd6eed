"""Large walls: a session on a tiled map (tiles on disk) gives the grid and map a dense map gives."""

from __future__ import annotations

import json

import numpy as np
import rasterio

from travmap.config import config_from_dict
from travmap.session import write_outputs


def test_a_session_on_a_tiled_map_gives_the_same_grid(
    recorded, clean_replay, replay_with, mission_dict, tmp_path
):
    config = config_from_dict(
        {
            **mission_dict,
            "map": {
                **mission_dict["map"],
                "tile_cells": 64,
                "tiles_in_memory": 8,
                "tile_dir": str(tmp_path / "tiles"),
            },
        }
    )
    tiled = replay_with(config=config)
    assert tiled.mapper.map.tile_stats.evictions > 0  # 20 tiles on the wall, 8 held
    for name in ("s_a", "s_a_lo", "s_a_hi", "p_dropoff"):
        np.testing.assert_array_equal(
            tiled.layers.arrays[name], clean_replay.layers.arrays[name], name
        )
    report = write_outputs(tiled, tmp_path / "out", {"source": "log"})
    index = json.loads((tmp_path / "out" / "map_tiles" / "index.json").read_text())
    assert len(index["tiles"]) == tiled.mapper.map.tiles_stored
    assert report["map"]["known_cells"] == clean_replay.mapper.map.known_cells()
    assert (tmp_path / "out" / "grid.tif").stat().st_size > 0
    with rasterio.open(tmp_path / "out" / "map.tif") as src:
        elevation = np.flipud(src.read(1))  # raster row 0 is the map's top row
    np.testing.assert_array_equal(elevation, clean_replay.mapper.map.elevation.astype(np.float32))
