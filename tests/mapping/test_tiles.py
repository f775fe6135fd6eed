"""The tiled map: the same fusion as the dense map, bit for bit, in bounded memory."""

from __future__ import annotations

import numpy as np
import pytest

from travmap.mapping.elevation import LAYER_NAMES, ElevationMap, MapParams
from travmap.mapping.tiles import TiledElevationMap

SHAPE = (90, 130)  # rows, cols at 1 cm: 6 x 9 tiles of 16 cells, only 4 held
PARAMS = MapParams(gate_sigma=3.0, interpolation_max_gap_m=0.03, cell_sigma_floor_m=1e-4)


def _frames(n=40, seed=0):
    """Synthetic frames: patches of noisy points on a wavy surface, scattered over the map."""
    rng = np.random.default_rng(seed)
    for k in range(n):
        cx, cy = rng.uniform(0.0, 1.3), rng.uniform(0.0, 0.9)
        xy = rng.uniform([cx - 0.2, cy - 0.15], [cx + 0.2, cy + 0.15], size=(3000, 2))
        z = 0.002 * np.sin(20 * xy[:, 0]) + rng.normal(0, 2e-4, len(xy))
        if k % 7 == 3:
            z[:200] += 0.05  # outliers the gate must handle the same way
        pose = np.eye(4)
        pose[:2, 3] = cx, cy
        yield np.column_stack([xy, z]), np.full(len(xy), 4e-8), pose, np.eye(6) * 1e-8, 0.1 * k


def _pair(tmp_path):
    dense = ElevationMap(0.01, SHAPE, (0.0, 0.0), PARAMS)
    tiled = TiledElevationMap(
        0.01, SHAPE, (0.0, 0.0), PARAMS, tile_cells=16, tiles_in_memory=4, tile_dir=tmp_path
    )
    return dense, tiled


def test_a_tiled_map_fuses_bit_for_bit_like_the_dense_one(tmp_path):
    dense, tiled = _pair(tmp_path / "tiles")
    for points, var, pose, cov, t in _frames():
        a = dense.fuse_points(points, var, pose, cov, t)
        b = tiled.fuse_points(points, var, pose, cov, t)
        assert (a.cells_updated, a.cells_gated, a.cells_interpolated) == (
            b.cells_updated,
            b.cells_gated,
            b.cells_interpolated,
        )
        assert tiled.tiles_held <= 4
    for name in LAYER_NAMES:
        np.testing.assert_array_equal(tiled.layer(name), dense.layer(name), name)
    assert tiled.tile_stats.evictions > 0 and tiled.tile_stats.loads > 0
    assert tiled.known_cells() == int(dense.known.sum())


def test_windows_across_tiles_and_beyond_the_map_read_unknown_outside(tmp_path):
    dense, tiled = _pair(tmp_path / "tiles")
    for points, var, pose, cov, t in _frames(10):
        dense.fuse_points(points, var, pose, cov, t)
        tiled.fuse_points(points, var, pose, cov, t)
    window = tiled.read("elevation", -5, 40, 100, 140)  # off the top-left and the right edge
    assert window.shape == (45, 40)
    assert np.all(np.isnan(window[:5])) and np.all(np.isnan(window[:, 30:]))
    np.testing.assert_array_equal(window[5:, :30], dense.elevation[:40, 100:130])
    assert np.all(tiled.read("variance", 80, 100, 0, 10)[10:] == np.inf)


def test_a_window_built_afresh_replaces_its_cells_across_tiles_and_nothing_else(tmp_path):
    dense, tiled = _pair(tmp_path / "tiles")
    frames = list(_frames(20))
    for points, var, pose, cov, t in frames:
        dense.fuse_points(points, var, pose, cov, t)
        tiled.fuse_points(points, var, pose, cov, t)
    before = tiled.layer("elevation").copy()
    scratch = tiled.blank_window(10, 50, 20, 70)  # spans several tiles
    for points, var, pose, cov, t in frames[:3]:
        scratch.fuse_points(points, var, pose, cov, t)
    assert scratch.known.any() and not np.array_equal(
        scratch.elevation, dense.elevation[10:50, 20:70], equal_nan=True
    )
    tiled.replace_window(10, 20, scratch)
    for name in ("elevation", "variance", "count"):
        np.testing.assert_array_equal(tiled.read(name, 10, 50, 20, 70), scratch.layer(name))
    after = tiled.layer("elevation")
    after[10:50, 20:70] = before[10:50, 20:70]
    np.testing.assert_array_equal(after, before)


def test_untouched_tiles_are_never_stored_and_save_writes_an_index(tmp_path):
    import json

    tiled = TiledElevationMap(
        0.01, (1000, 1000), (0.0, 0.0), PARAMS, tile_cells=64, tiles_in_memory=4
    )
    points, var, pose, cov, t = next(_frames(1))
    tiled.fuse_points(points, var, pose, cov, t)
    assert 1 <= tiled.tiles_stored <= 4  # a 40 cm x 30 cm patch on a 10 m x 10 m map
    out = tiled.save(tmp_path / "map_tiles")
    index = json.loads((out / "index.json").read_text())
    assert index["format"] == "travmap-elevation-tiles" and index["tile_cells"] == 64
    assert len(index["tiles"]) == len(list(out.glob("tile_*.npz"))) == tiled.tiles_stored


def test_a_large_tiled_map_refuses_to_assemble_a_whole_layer():
    from travmap.errors import TravmapError

    big = TiledElevationMap(0.005, (4000, 10000), (0.0, 0.0), tile_cells=256, tiles_in_memory=4)
    with pytest.raises(TravmapError, match="does not fit in memory; use read"):
        big.layer("elevation")
    assert big.read("elevation", 0, 10, 0, 10).shape == (10, 10)
    picture, step = big.overview("elevation")
    assert step == 4 and picture.shape == (1000, 2500) and np.isnan(picture).all()


def test_bad_tile_settings_are_refused():
    with pytest.raises(ValueError, match="tile_cells"):
        TiledElevationMap(0.01, SHAPE, (0.0, 0.0), tile_cells=4)
    with pytest.raises(ValueError, match="tiles_in_memory"):
        TiledElevationMap(0.01, SHAPE, (0.0, 0.0), tiles_in_memory=2)


def _georeferenced(tmp_path, shape, tile_cells=16):
    """A dense and a tiled map of a vertical south-facing wall, the same frames fused into both."""
    T_geo_map = np.array(
        [
            [1.0, 0.0, 0.0, 410000.0],
            [0.0, 0.0, -1.0, 5478000.0],
            [0.0, 1.0, 0.0, 240.0],
            [0, 0, 0, 1],
        ]
    )
    geo = {"crs": "EPSG:32632", "T_geo_map": T_geo_map}
    dense = ElevationMap(0.01, shape, (0.0, 0.0), PARAMS, **geo)
    tiled = TiledElevationMap(
        0.01,
        shape,
        (0.0, 0.0),
        PARAMS,
        **geo,
        tile_cells=tile_cells,
        tiles_in_memory=4,
        tile_dir=tmp_path / "tiles",
    )
    return dense, tiled


def test_a_tiled_map_exports_the_dense_maps_geotiff_block_by_block(tmp_path):
    import rasterio

    dense, tiled = _georeferenced(tmp_path, SHAPE)
    for points, var, pose, cov, t in _frames(15):
        dense.fuse_points(points, var, pose, cov, t)
        tiled.fuse_points(points, var, pose, cov, t)
    with (
        rasterio.open(dense.export_geotiff(tmp_path / "dense.tif")) as a,
        rasterio.open(tiled.export_geotiff(tmp_path / "tiled.tif")) as b,
    ):
        assert b.descriptions == a.descriptions and b.shape == a.shape == SHAPE
        assert b.block_shapes[0] == (16, 16) and b.crs == a.crs
        np.testing.assert_array_equal(b.read(), a.read())  # NaN where unknown in both
        assert b.transform == a.transform
        assert b.tags() == a.tags()
    assert np.isfinite(dense.elevation).sum() > 1000  # the frames did map something
    import laspy

    la = laspy.read(dense.export_las(tmp_path / "dense.las"))
    lb = laspy.read(tiled.export_las(tmp_path / "tiled.las"))
    key = lambda las: np.lexsort((np.asarray(las.X), np.asarray(las.Y)))  # noqa: E731
    for dim in ("X", "Y", "Z", "sigma_m", "count"):
        np.testing.assert_array_equal(np.asarray(la[dim])[key(la)], np.asarray(lb[dim])[key(lb)])


def test_a_tiled_maps_geotiff_stores_only_the_mapped_blocks(tmp_path):
    import rasterio

    _, tiled = _georeferenced(tmp_path, (1000, 1000), tile_cells=64)
    points, var, pose, cov, t = next(_frames(1))  # a 40 cm x 30 cm patch on a 10 m x 10 m wall
    tiled.fuse_points(points, var, pose, cov, t)
    with rasterio.open(tiled.export_geotiff(tmp_path / "map.tif")) as src:
        stored = [
            (row, col)
            for row in range(16)
            for col in range(16)
            if src.get_tag_item(f"BLOCK_OFFSET_{col}_{row}", "TIFF", bidx=1) is not None
        ]
        assert 1 <= len(stored) <= 12  # of 256 blocks
        far = src.read(1, window=((0, 64), (900, 964)))
        assert np.isnan(far).all()  # a block never stored reads as unknown
        mapped = src.read(1)
    assert np.isfinite(mapped).sum() == tiled.known_cells()
