"""Crash-safe writes: the temporaries a killed writer leaves are cleared by the next write."""

from __future__ import annotations

import os
import time

import numpy as np

from travmap.io.files import STALE_TEMPORARY_S, atomic_write_text


def _leftover(folder, name: str, age_s: float):
    path = folder / name
    path.write_bytes(b"half a file")
    stamp = time.time() - age_s
    os.utime(path, (stamp, stamp))
    return path


def test_the_next_write_removes_its_stale_temporaries_and_nothing_else(tmp_path):
    stale = _leftover(tmp_path, ".report.json.k1ll3d.tmp", STALE_TEMPORARY_S + 60)
    live = _leftover(tmp_path, ".report.json.wr1t1ng.tmp", 5)  # another writer, right now
    other = _leftover(tmp_path, ".grid.npz.k1ll3d.tmp", STALE_TEMPORARY_S + 60)
    atomic_write_text(tmp_path / "report.json", "{}\n")
    assert (tmp_path / "report.json").read_text() == "{}\n"
    assert not stale.exists() and live.exists() and other.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["report.json", live.name, other.name]
    )


def test_a_target_name_with_glob_characters_matches_only_itself(tmp_path):
    mine = _leftover(tmp_path, ".run[1].json.k1ll3d.tmp", STALE_TEMPORARY_S + 60)
    not_mine = _leftover(tmp_path, ".run1.json.k1ll3d.tmp", STALE_TEMPORARY_S + 60)
    atomic_write_text(tmp_path / "run[1].json", "x")
    assert not mine.exists() and not_mine.exists()


def test_a_geotiff_write_and_a_tile_folder_clear_theirs(tmp_path):
    from travmap.io.raster import write_layers_geotiff
    from travmap.mapping.tiles import TiledElevationMap

    stale = _leftover(tmp_path, ".map.tif.k1ll3d.tmp", STALE_TEMPORARY_S + 60)
    write_layers_geotiff(
        tmp_path / "map.tif", {"elevation": np.zeros((4, 4))}, 0.01, (0.0, 0.0), None, None
    )
    assert not stale.exists() and (tmp_path / "map.tif").stat().st_size > 0
    tiles = tmp_path / "tiles"
    tiles.mkdir()
    stale_tile = _leftover(tiles, ".tile_0_0.npz.k1ll3d.tmp", STALE_TEMPORARY_S + 60)
    live_tile = _leftover(tiles, ".tile_0_1.npz.wr1t1ng.tmp", 5)
    TiledElevationMap(0.01, (64, 64), (0.0, 0.0), tile_cells=16, tile_dir=tiles)
    assert not stale_tile.exists() and live_tile.exists()
