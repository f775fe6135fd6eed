"""GeoTIFF export of map layers with rasterio (GDAL reads them).

Rasters are written north-up in their own row order: GeoTIFF row 0 is the map's
TOP row (largest y), so the image reads the way the wall looks. The map frame
is georeferenced by T_geo_map: a horizontal map frame (a floor, a ceiling)
gets an exact affine geotransform; any other gets ground control points with
heights at a grid of cell centres (GDAL's GCP model), since a wall has no
map-view footprint. The tags carry T_geo_map, the resolution and the origin.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from travmap.errors import TravmapError
from travmap.io.files import temporary_beside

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
    import os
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
    gcps = _georeference(profile, shape, resolution_m, origin_m, crs, T_geo_map)
    try:
        fd, tmp = temporary_beside(path)
    except OSError as exc:
        raise TravmapError(f"{path}: cannot write GeoTIFF ({exc.strerror or exc})") from None
    os.close(fd)
    try:
        with rasterio.Env(GDAL_CACHEMAX=GDAL_CACHE_MB):
            with warnings.catch_warnings():
                if "transform" not in profile:  # GCPs are set right after opening, or none
                    warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
                dst = rasterio.open(tmp, "w", **profile)
            with dst:
                _write_windows(dst, names, ny, windows)
                if gcps is not None:
                    dst.gcps = (gcps, profile.get("crs"))
                dst.update_tags(
                    travmap_layers=",".join(names),
                    resolution_m=str(resolution_m),
                    origin_m=json.dumps(list(origin_m)),
                    T_geo_map=json.dumps(
                        None if T_geo_map is None else np.asarray(T_geo_map).tolist()
                    ),
                    row_order="row 0 is the map's top row (largest y)",
                )
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a GeoTIFF is for others to read
        os.replace(tmp, path)
    except (OSError, rasterio.errors.RasterioError) as exc:
        Path(tmp).unlink(missing_ok=True)
        raise TravmapError(f"{path}: cannot write GeoTIFF ({exc})") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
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


def _georeference(profile: dict, shape, resolution_m, origin_m, crs, T_geo_map):
    """Put the affine transform and CRS into ``profile``; the GCPs for a non-horizontal map."""
    from rasterio.control import GroundControlPoint
    from rasterio.transform import Affine

    if T_geo_map is None:
        return None
    ny, nx = shape
    R = T_geo_map[:3, :3]
    horizontal = abs(abs(R[2, 2]) - 1.0) < 1e-9
    if crs is not None:
        profile["crs"] = crs
    # Pixel (col, row) of the north-up raster -> map (x, y): x = x0 + (col + 0.5) res,
    # y = y0 + (ny - row - 0.5) res; pixel corner convention for the affine.
    x0, y0 = origin_m
    if horizontal:
        top_left = T_geo_map @ np.array([x0, y0 + ny * resolution_m, 0.0, 1.0])
        ex = R[:2, 0] * resolution_m
        ey = -R[:2, 1] * resolution_m
        profile["transform"] = Affine(ex[0], ey[0], top_left[0], ex[1], ey[1], top_left[1])
        return None
    gcps = []
    for row in np.linspace(0, ny - 1, 5):
        for col in np.linspace(0, nx - 1, 5):
            p = T_geo_map @ np.array(
                [x0 + (col + 0.5) * resolution_m, y0 + (ny - row - 0.5) * resolution_m, 0.0, 1.0]
            )
            gcps.append(GroundControlPoint(row=row + 0.5, col=col + 0.5, x=p[0], y=p[1], z=p[2]))
    return gcps
