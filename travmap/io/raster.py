"""GeoTIFF export of map layers with rasterio (GDAL reads them).

Rasters are written in their own row order: GeoTIFF row 0 is the map's TOP row
(largest y), so the image reads the way the wall looks. Every raster has an
affine geotransform and a CRS, so GDAL and QGIS place it:

- a horizontal map frame (a floor, a ceiling) is a map-view raster in the
  configured CRS (easting, northing);
- any other map frame (a wall) has no map-view footprint: the raster lies in
  the wall plane, in the local engineering CRS :func:`wall_plane_crs_wkt`
  (x along the wall, y up the wall, metres; the map frame M itself). Its
  placement in the configured CRS is T_geo_map, carried in the tags and in the
  CRS's remark; the 3-D export of the map in the configured CRS is the LAS file
  (:mod:`travmap.io.pointcloud`).

The tags carry T_geo_map, the configured CRS, the full WKT2 of the raster's
CRS, the resolution and the origin.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from travmap.io.files import atomic_output

GDAL_CACHE_MB = 64  # GDAL's block cache while writing: the memory a windowed write may hold


def write_layers_geotiff(
    path: str | Path,
    layers: dict[str, np.ndarray],
    resolution_m: float,
    origin_m: tuple[float, float],
    crs: str | None,
    T_geo_map: np.ndarray | None,
) -> Path:
    """One float32 band per layer (band description = layer name), NaN nodata; atomic write.

    layers: {name: (ny, nx) array in map row order [row = y, col = x]}.
    """
    names = list(layers)
    shape = layers[names[0]].shape
    return write_windowed_geotiff(
        path, names, shape, [(0, 0, layers)], resolution_m, origin_m, crs, T_geo_map
    )


def write_windowed_geotiff(
    path: str | Path,
    names: list[str],
    shape: tuple[int, int],
    windows: Iterable[tuple[int, int, dict[str, np.ndarray]]],
    resolution_m: float,
    origin_m: tuple[float, float],
    crs: str | None,
    T_geo_map: np.ndarray | None,
    *,
    block_cells: int | None = None,
) -> Path:
    """A GeoTIFF of a map of ``shape`` (ny, nx) cells written window by window; atomic write.

    windows: (row0, col0, {name: (rows, cols) array}) in map row order, consumed
    one at a time, so a map larger than memory can be written. With
    ``block_cells`` (a multiple of 16) the raster is tiled in blocks of that size
    and sparse: blocks no window writes are not stored and read as nodata (NaN).
    """
    import warnings

    import rasterio

    path = Path(path)
    ny, nx = shape
    profile = {
        "driver": "GTiff",
        "height": ny,
        "width": nx,
        "count": len(names),
        "dtype": "float32",
        "nodata": float("nan"),
        "compress": "deflate",
    }
    if block_cells is not None:
        if block_cells < 16 or block_cells % 16:
            raise ValueError(f"block_cells must be a positive multiple of 16, got {block_cells}")
        profile.update(
            tiled=True,
            blockxsize=block_cells,
            blockysize=block_cells,
            sparse_ok=True,
            bigtiff="IF_SAFER",
        )
    crs_wkt2 = _georeference(profile, shape, resolution_m, origin_m, crs, T_geo_map)
    with atomic_output(path, "GeoTIFF", (rasterio.errors.RasterioError,)) as tmp:
        with rasterio.Env(GDAL_CACHEMAX=GDAL_CACHE_MB):
            with warnings.catch_warnings():
                if "transform" not in profile:  # no T_geo_map: a raster in pixel coordinates
                    warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
                dst = rasterio.open(tmp, "w", **profile)
            with dst:
                _write_windows(dst, names, ny, windows)
                dst.update_tags(
                    crs=str(crs),
                    crs_wkt2=crs_wkt2 or "",
                    travmap_layers=",".join(names),
                    resolution_m=str(resolution_m),
                    origin_m=json.dumps(list(origin_m)),
                    T_geo_map=json.dumps(
                        None if T_geo_map is None else np.asarray(T_geo_map).tolist()
                    ),
                    row_order="row 0 is the map's top row (largest y)",
                )
    return path


def _write_windows(dst, names: list[str], ny: int, windows) -> None:
    from rasterio.windows import Window

    for band, name in enumerate(names, start=1):
        dst.set_band_description(band, name)
    for row0, col0, layers in windows:
        rows, cols = layers[names[0]].shape
        # raster row 0 is the map's top row: map rows [row0, row0 + rows) flip
        window = Window(col0, ny - row0 - rows, cols, rows)
        for band, name in enumerate(names, start=1):
            dst.write(np.flipud(layers[name]).astype(np.float32), band, window=window)


def wall_plane_crs_wkt(crs: str | None, T_geo_map: np.ndarray) -> str:
    """WKT2 of the local engineering CRS of a wall map: the map frame M's plane.

    Axis 1 is M x (along the wall), axis 2 is M y (up the wall), in metres; a
    point (x, y) of the raster is the point (x, y, 0) of M, which lies at
    T_geo_map @ (x, y, 0, 1) in ``crs``. The datum's anchor and the remark say
    so, with the matrix, so the definition travels with the file.
    """
    rows = json.dumps(np.round(np.asarray(T_geo_map, dtype=float), 9).tolist())
    anchor = f"(E, N, H) in {crs} = T_geo_map @ (x, y, 0, 1), T_geo_map = {rows}"
    return (
        'ENGCRS["travmap wall frame M",'
        f'EDATUM["travmap wall plane",ANCHOR["{anchor}"]],'
        "CS[Cartesian,2],"
        'AXIS["along the wall (x)",east,ORDER[1],LENGTHUNIT["metre",1]],'
        'AXIS["up the wall (y)",north,ORDER[2],LENGTHUNIT["metre",1]],'
        'REMARK["travmap map frame M of a non-horizontal wall; its pose in the configured '
        'CRS is T_geo_map (GeoTIFF tag T_geo_map); the map in 3-D is the LAS export"]]'
    )


def _georeference(profile: dict, shape, resolution_m, origin_m, crs, T_geo_map) -> str | None:
    """Put the affine transform and CRS into ``profile``; returns the CRS's WKT2 (None: none).

    Pixel (col, row) of the raster -> map (x, y): x = x0 + (col + 0.5) res,
    y = y0 + (ny - row - 0.5) res; the affine uses GDAL's pixel-corner convention.
    """
    from rasterio.crs import CRS
    from rasterio.transform import Affine

    if T_geo_map is None:
        return None
    ny, nx = shape
    R = T_geo_map[:3, :3]
    x0, y0 = origin_m
    if abs(abs(R[2, 2]) - 1.0) < 1e-9 and crs is not None:  # floor or ceiling: map view
        top_left = T_geo_map @ np.array([x0, y0 + ny * resolution_m, 0.0, 1.0])
        ex = R[:2, 0] * resolution_m
        ey = -R[:2, 1] * resolution_m
        profile["crs"] = crs
        profile["transform"] = Affine(ex[0], ey[0], top_left[0], ex[1], ey[1], top_left[1])
        return CRS.from_user_input(crs).to_wkt(version="WKT2_2019")
    wkt = wall_plane_crs_wkt(crs, T_geo_map)
    profile["crs"] = CRS.from_wkt(wkt)
    profile["transform"] = Affine(resolution_m, 0.0, x0, 0.0, -resolution_m, y0 + ny * resolution_m)
    return wkt
