"""The elevation map in 3-D in the configured CRS, as a LAS/LAZ point cloud (laspy).

One point per known map cell: the cell centre (x, y) at its fused elevation z in
the map frame M, taken through T_geo_map to (easting, northing, height) of the
configured CRS. The CRS is stored as a WKT VLR (point format 6, LAS 1.4), so
PDAL, CloudCompare, QGIS and laspy read it. Extra dimensions: ``sigma_m`` (the
cell's height standard deviation, m), ``count`` (points fused), ``interpolated``
(1 where the height was filled in, not measured). Coordinates are stored with a
0.1 mm scale. A ``.laz`` name writes a compressed file (lazrs).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from travmap.io.files import atomic_output

COORDINATE_SCALE_M = 1e-4
EXTRA_DIMENSIONS = (("sigma_m", np.float32), ("count", np.float32), ("interpolated", np.uint8))


def cell_points_map(
    layers: dict[str, np.ndarray], row0: int, col0: int, resolution_m: float, origin_m
) -> dict[str, np.ndarray]:
    """The known cells of a window of map layers as map-frame points.

    layers: {name: (rows, cols)} with ``elevation``, ``variance``, ``count``,
    ``interpolated`` [row = y, col = x] of map cells starting at (row0, col0).
    Returns {"xyz_m": (N, 3) in M, "sigma_m", "count", "interpolated": (N,)}.
    """
    rows, cols = np.nonzero(np.isfinite(layers["elevation"]))
    x = origin_m[0] + (col0 + cols + 0.5) * resolution_m
    y = origin_m[1] + (row0 + rows + 0.5) * resolution_m
    z = layers["elevation"][rows, cols]
    variance = layers["variance"][rows, cols]
    return {
        "xyz_m": np.stack([x, y, z], axis=1),
        "sigma_m": np.sqrt(np.where(np.isfinite(variance), variance, np.nan)),
        "count": layers["count"][rows, cols].astype(np.float32),
        "interpolated": layers["interpolated"][rows, cols].astype(np.uint8),
    }


def write_map_las(
    path: str | Path,
    windows: Iterable[tuple[int, int, dict[str, np.ndarray]]],
    resolution_m: float,
    origin_m: tuple[float, float],
    crs: str | None,
    T_geo_map: np.ndarray | None,
) -> Path:
    """Write the known cells of a map, window by window, as a LAS/LAZ file; atomic write.

    windows: (row0, col0, layers) as for :func:`cell_points_map`. Without
    T_geo_map the points stay in the map frame M and the file has no CRS.
    """
    import laspy
    from pyproj import CRS

    path = Path(path)
    parts = [cell_points_map(layers, r0, c0, resolution_m, origin_m) for r0, c0, layers in windows]
    if not parts:
        parts = [cell_points_map(_EMPTY, 0, 0, resolution_m, origin_m)]
    xyz = np.concatenate([p["xyz_m"] for p in parts])
    if T_geo_map is not None:
        T = np.asarray(T_geo_map, dtype=float)
        xyz = xyz @ T[:3, :3].T + T[:3, 3]
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.add_extra_dims([laspy.ExtraBytesParams(name=n, type=t) for n, t in EXTRA_DIMENSIONS])
    header.scales = np.full(3, COORDINATE_SCALE_M)
    header.offsets = np.floor(xyz.min(axis=0)) if len(xyz) else np.zeros(3)
    if T_geo_map is not None and crs is not None:
        header.add_crs(CRS.from_user_input(crs))
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    for name, _ in EXTRA_DIMENSIONS:
        setattr(las, name, np.concatenate([p[name] for p in parts]))
    with atomic_output(path, "point cloud", (laspy.errors.LaspyException,)) as tmp:
        with open(tmp, "wb") as fh:  # a file object: a name ending in .tmp is never compressed
            las.write(fh, do_compress=path.suffix.lower() == ".laz")
    return path


_EMPTY = {
    name: np.zeros((0, 0), dtype=float)
    for name in ("elevation", "variance", "count", "interpolated")
}
