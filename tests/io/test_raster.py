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
        assert json.loads(src.tags()["origin_m"]) == [-1.0, -0.5]


def test_a_wall_raster_lies_in_its_plane_with_an_affine_transform_and_an_engineering_crs(tmp_path):
    from pyproj import CRS

    T = wall_transform((410000.0, 5478000.0, 240.0), np.pi, np.pi / 2)  # a vertical wall
    path = write_layers_geotiff(tmp_path / "m.tif", _layers(), 0.005, (-1.0, -0.5), "EPSG:32632", T)
    with rasterio.open(path) as src:  # GDAL reads the transform and the CRS
        assert not src.transform.is_identity and src.crs is not None
        assert src.crs.to_epsg() is None and "travmap wall frame M" in src.crs.to_wkt()
        # centre of pixel (row 0, col 0) = the map's top-left cell centre, in the map frame
        assert src.xy(0, 0) == pytest.approx((-1.0 + 0.0025, -0.5 + 3 * 0.005 - 0.0025))
        assert src.xy(2, 3) == pytest.approx((-1.0 + 3.5 * 0.005, -0.5 + 0.0025))
        tags = src.tags()
    assert tags["crs"] == "EPSG:32632"
    full = CRS.from_wkt(tags["crs_wkt2"])  # the full definition, with T_geo_map in its anchor
    assert full.type_name == "Engineering CRS" and [a.unit_name for a in full.axis_info] == [
        "metre",
        "metre",
    ]
    assert json.dumps(np.round(T, 9).tolist()) in tags["crs_wkt2"]


def test_a_floor_gets_an_exact_affine_geotransform(tmp_path):
    T = wall_transform((410000.0, 5478000.0, 240.0), 0.0, 0.0)  # a floor: the map plane is level
    path = write_layers_geotiff(tmp_path / "f.tif", _layers(), 0.005, (-1.0, -0.5), "EPSG:32632", T)
    with rasterio.open(path) as src:
        x, y = src.xy(0, 0)  # centre of pixel (row 0, col 0): map (-0.9975, -0.4875)
        expected = T @ np.array([-1.0 + 0.0025, -0.5 + 3 * 0.005 - 0.0025, 0.0, 1.0])
        assert (x, y) == pytest.approx(tuple(expected[:2]), abs=1e-6)
        assert src.crs.to_epsg() == 32632
