"""GeoTIFF layers with rasterio: bands by name, north-up rows, nodata, and the georeference."""

import json

import numpy as np
import pytest
import rasterio

from travmap.frames import wall_transform
from travmap.io.raster import write_layers_geotiff


def _layers():
    elevation = np.arange(12.0).reshape(3, 4)  # [row = y, col = x], row 0 at the bottom
    elevation[0, 0] = np.nan
    return {"elevation": elevation, "std": np.full((3, 4), 0.001)}


def test_bands_are_named_north_up_with_nan_nodata_and_tags(tmp_path):
    T = wall_transform((410000.0, 5478000.0, 240.0), np.pi, np.pi / 2)  # a vertical wall
    path = write_layers_geotiff(tmp_path / "m.tif", _layers(), 0.005, (-1.0, -0.5), "EPSG:32632", T)
    with rasterio.open(path) as src:
        assert src.descriptions == ("elevation", "std") and src.count == 2
        top_row = src.read(1)[0]  # the map's TOP row (largest y) comes first
        np.testing.assert_array_equal(top_row, [8.0, 9.0, 10.0, 11.0])
        assert np.isnan(src.read(1)[2, 0])  # map cell (0, 0), bottom left
        np.testing.assert_allclose(json.loads(src.tags()["T_geo_map"]), T)
        gcps, crs = src.gcps
        assert crs.to_epsg() == 32632 and len(gcps) == 25
        corner = min(gcps, key=lambda g: (g.row, g.col))  # the top-left cell's centre
        expected = T @ np.array([-1.0 + 0.0025, -0.5 + 3 * 0.005 - 0.0025, 0.0, 1.0])
        assert (corner.x, corner.y, corner.z) == pytest.approx(tuple(expected[:3]), abs=1e-6)


def test_a_floor_gets_an_exact_affine_geotransform(tmp_path):
    T = wall_transform((410000.0, 5478000.0, 240.0), 0.0, 0.0)  # a floor: the map plane is level
    path = write_layers_geotiff(tmp_path / "f.tif", _layers(), 0.005, (-1.0, -0.5), "EPSG:32632", T)
    with rasterio.open(path) as src:
        x, y = src.xy(0, 0)  # centre of pixel (row 0, col 0): map (-0.9975, -0.4875)
        expected = T @ np.array([-1.0 + 0.0025, -0.5 + 3 * 0.005 - 0.0025, 0.0, 1.0])
        assert (x, y) == pytest.approx(tuple(expected[:2]), abs=1e-6)
        assert src.crs.to_epsg() == 32632
