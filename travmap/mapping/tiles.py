"""A tiled elevation map for large walls: square tiles near the robot in memory, the rest on disk.

:class:`TiledElevationMap` is an :class:`~travmap.mapping.elevation.ElevationMap` whose layers
live in tiles of ``tile_cells`` x ``tile_cells`` cells (index order [row, col] = [iy, ix], tile
(ty, tx) covers rows [ty T, (ty + 1) T) and cols [tx T, (tx + 1) T)). At most
``tiles_in_memory`` tiles are held (least recently used first out); an evicted tile that changed
is written to ``tile_dir`` as an uncompressed ``.npz`` (written to a temporary name, then renamed)
and read back when a frame or a query reaches it again. A tile never touched is not stored at all:
its cells are unknown. The fusion is the dense map's, on the frame's window gathered from the tiles,
so a tiled map holds bit for bit what a dense one would (tests).

A 50 m x 20 m wall at 5 mm is 40 million cells, about 1 GB as dense layers; tiled, the memory is
``tiles_in_memory`` x 1.5 MB (256-cell tiles) whatever the size of the wall.
"""

from __future__ import annotations

import io
import tempfile
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from travmap.errors import TravmapError
from travmap.io.files import atomic_write_bytes, remove_stale_temporaries
from travmap.mapping.elevation import (
    GEOTIFF_BANDS,
    LAYER_NAMES,
    STORED_LAYERS,
    ElevationMap,
    geotiff_layers,
)

TILE_FORMAT = "travmap-elevation-tiles"
TILE_FORMAT_VERSION = 1
WHOLE_LAYER_MAX_CELLS = 16_000_000  # layer() assembles the whole map only up to this size


@dataclass
class TileStats:
    loads: int = 0  # tiles read back from disk
    evictions: int = 0  # tiles dropped from memory
    writes: int = 0  # evicted tiles written (they had changed)
    created: int = 0  # tiles made fresh (never seen before)


@dataclass
class TiledElevationMap(ElevationMap):
    """See the module docstring; ``tile_dir`` None makes a temporary folder (removed with the map)."""

    tile_cells: int = 256
    tiles_in_memory: int = 64
    tile_dir: Path | None = None
    tile_stats: TileStats = field(default_factory=TileStats)

    def _allocate(self) -> None:
        if self.tile_cells < 8:
            raise ValueError(f"tile_cells must be >= 8, got {self.tile_cells}")
        if self.tiles_in_memory < 4:
            raise ValueError(f"tiles_in_memory must be >= 4, got {self.tiles_in_memory}")
        if self.tile_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="travmap-tiles-")
            self.tile_dir = Path(self._tmp.name)
        else:
            self.tile_dir = Path(self.tile_dir)
            try:
                self.tile_dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise TravmapError(
                    f"{self.tile_dir}: cannot create the tile folder ({exc.strerror or exc})"
                ) from None
            remove_stale_temporaries(self.tile_dir, ".tile_*.tmp")  # left by a killed run
        self._tiles: OrderedDict[tuple[int, int], dict[str, np.ndarray]] = OrderedDict()
        self._dirty: set[tuple[int, int]] = set()
        self._on_disk: set[tuple[int, int]] = {
            key for key in (_key_of(p.name) for p in self.tile_dir.glob("tile_*.npz")) if key
        }

    @classmethod
    def from_config(cls, config) -> TiledElevationMap:
        m = config.map
        return super().from_config(
            config, tile_cells=m.tile_cells, tiles_in_memory=m.tiles_in_memory, tile_dir=m.tile_dir
        )

    # ------------------------------------------------------------------ tiles

    @property
    def tiles_held(self) -> int:
        return len(self._tiles)

    @property
    def tiles_stored(self) -> int:
        """Tiles that exist (in memory or on disk): the touched part of the wall."""
        return len(self._on_disk | set(self._tiles))

    def _path(self, key: tuple[int, int]) -> Path:
        return self.tile_dir / f"tile_{key[0]}_{key[1]}.npz"

    def _tile(self, key: tuple[int, int], create: bool) -> dict[str, np.ndarray] | None:
        tile = self._tiles.get(key)
        if tile is not None:
            self._tiles.move_to_end(key)
            return tile
        if key in self._on_disk:
            path = self._path(key)
            try:
                with np.load(path, allow_pickle=False) as data:
                    tile = {name: data[name].copy() for name in STORED_LAYERS}
            except (OSError, ValueError, KeyError) as exc:
                raise TravmapError(f"{path}: cannot read the map tile ({exc})") from None
            self.tile_stats.loads += 1
        elif create:
            n = self.tile_cells
            tile = {
                name: np.full((n, n), fill, dtype=dtype)
                for name, (dtype, fill) in STORED_LAYERS.items()
            }
            self.tile_stats.created += 1
        else:
            return None
        self._tiles[key] = tile
        self._evict()
        return tile

    def _evict(self) -> None:
        while len(self._tiles) > self.tiles_in_memory:
            key, tile = self._tiles.popitem(last=False)
            if key in self._dirty:
                self._write(key, tile)
                self._dirty.discard(key)
            self.tile_stats.evictions += 1

    def _write(self, key: tuple[int, int], tile: dict[str, np.ndarray]) -> None:
        buffer = io.BytesIO()
        np.savez(buffer, **tile)
        atomic_write_bytes(self._path(key), buffer.getvalue())  # fsync'ed, then renamed
        self._on_disk.add(key)
        self.tile_stats.writes += 1

    def flush(self) -> None:
        """Write every changed tile in memory to ``tile_dir`` (they stay in memory)."""
        for key in sorted(self._dirty):
            self._write(key, self._tiles[key])
        self._dirty.clear()

    def _spans(self, r0: int, r1: int, c0: int, c1: int):
        """(key, tile slice, window slice) of every tile the window [r0, r1) x [c0, c1) touches."""
        n = self.tile_cells
        for ty in range(r0 // n, (r1 - 1) // n + 1):
            a0, a1 = max(r0, ty * n), min(r1, (ty + 1) * n)
            for tx in range(c0 // n, (c1 - 1) // n + 1):
                b0, b1 = max(c0, tx * n), min(c1, (tx + 1) * n)
                yield (
                    (ty, tx),
                    (slice(a0 - ty * n, a1 - ty * n), slice(b0 - tx * n, b1 - tx * n)),
                    (slice(a0 - r0, a1 - r0), slice(b0 - c0, b1 - c0)),
                )

    # ------------------------------------------------------------------ windows

    def window(self, r0: int, r1: int, c0: int, c1: int) -> dict[str, np.ndarray]:
        """Copies of every stored layer over the window (write them back with store_window)."""
        out = {
            name: np.full((r1 - r0, c1 - c0), fill, dtype=dtype)
            for name, (dtype, fill) in STORED_LAYERS.items()
        }
        for key, in_tile, in_window in self._spans(r0, r1, c0, c1):
            tile = self._tile(key, create=False)
            if tile is None:
                continue
            for name in STORED_LAYERS:
                out[name][in_window] = tile[name][in_tile]
        return out

    def store_window(self, r0: int, c0: int, layers: dict[str, np.ndarray]) -> None:
        rows, cols = layers["elevation"].shape
        for key, in_tile, in_window in self._spans(r0, r0 + rows, c0, c0 + cols):
            unknown = not np.any(layers["count"][in_window]) and not np.any(
                np.isfinite(layers["elevation"][in_window])
            )
            tile = self._tile(key, create=not unknown)
            if tile is None:
                continue  # nothing known there and no tile yet: keep it that way
            for name in STORED_LAYERS:
                tile[name][in_tile] = layers[name][in_window]
            self._dirty.add(key)

    def __repr__(self) -> str:
        return (
            f"TiledElevationMap(resolution_m={self.resolution_m}, shape={self.shape}, "
            f"tiles={self.tiles_held} held / {self.tiles_stored} stored, tile_dir={self.tile_dir})"
        )

    # ------------------------------------------------------------------ whole-map views

    def layer(self, name: str) -> np.ndarray:
        """The whole layer as one array: for small maps and tests (a large wall does not fit)."""
        if name not in LAYER_NAMES:
            raise KeyError(f"no layer {name!r}; layers: {', '.join(LAYER_NAMES)}")
        if self.shape[0] * self.shape[1] > WHOLE_LAYER_MAX_CELLS:
            raise TravmapError(
                f"the whole {name} layer of a {self.shape[0]} x {self.shape[1]}-cell tiled map "
                "does not fit in memory; use read() for a window or overview() for a picture"
            )
        return self.read(name, 0, self.shape[0], 0, self.shape[1])

    def __getattr__(self, name: str):
        if name in LAYER_NAMES:  # m.elevation etc. as on the dense map (assembled; small maps only)
            return self.layer(name)
        raise AttributeError(name)

    @property
    def known(self) -> np.ndarray:
        return np.isfinite(self.layer("elevation"))

    def known_cells(self) -> int:
        """Cells with a finite elevation, counted tile by tile (bounded memory)."""
        total = 0
        for key in sorted(self._on_disk | set(self._tiles)):
            tile = self._tile(key, create=False)
            total += int(np.isfinite(tile["elevation"]).sum())
        return total

    def save(self, path: str | Path) -> Path:
        """The map as its tile folder: every tile flushed to ``path`` plus ``index.json``."""
        import json
        import shutil

        path = Path(path)
        self.flush()
        path.mkdir(parents=True, exist_ok=True)
        if path.resolve() != self.tile_dir.resolve():
            for key in sorted(self._on_disk):
                shutil.copyfile(self._path(key), path / self._path(key).name)
        from travmap.io.files import atomic_write_text

        index = {
            "format": TILE_FORMAT,
            "version": TILE_FORMAT_VERSION,
            **self.metadata(),
            "tile_cells": self.tile_cells,
            "tiles": sorted(list(k) for k in self._on_disk),
        }
        atomic_write_text(path / "index.json", json.dumps(index) + "\n")
        return path

    def export_geotiff(self, path: str | Path) -> Path:
        """The dense map's GeoTIFF (same bands, georeference and tags), written block by block.

        The raster is tiled in blocks of ``tile_cells`` (rounded to a multiple of 16)
        and sparse: a block with nothing known is not stored and reads as nodata, so
        the file and the memory stay in proportion to the mapped part of the wall.
        """
        from travmap.io.raster import write_windowed_geotiff

        block = max(16, int(round(self.tile_cells / 16)) * 16)
        return write_windowed_geotiff(
            path,
            list(GEOTIFF_BANDS),
            self.shape,
            self._geotiff_blocks(block),
            self.resolution_m,
            self.origin_m,
            self.crs,
            self.T_geo_map,
            block_cells=block,
        )

    def export_las(self, path: str | Path) -> Path:
        """The known cells as a LAS/LAZ point cloud in the configured CRS, read tile by tile."""
        from travmap.io.pointcloud import write_map_las

        return write_map_las(
            path,
            self._known_windows(self.tile_cells),
            self.resolution_m,
            self.origin_m,
            self.crs,
            self.T_geo_map,
        )

    def _known_windows(self, block: int):
        """(row0, col0, layers) of every block of ``block`` cells holding a known cell."""
        ny, nx = self.shape
        for r0 in range(0, ny, block):
            for c0 in range(0, nx, block):
                window = self.window(r0, min(r0 + block, ny), c0, min(c0 + block, nx))
                if np.isfinite(window["elevation"]).any():
                    yield r0, c0, window

    def _geotiff_blocks(self, block: int):
        """(row0, col0, bands) of every raster block holding a known cell, in raster order.

        Raster row 0 is the map's top row, so raster block row k covers map rows
        [ny - (k + 1) block, ny - k block) (clipped at 0).
        """
        ny, nx = self.shape
        for top in range(ny, 0, -block):
            r0 = max(top - block, 0)
            for c0 in range(0, nx, block):
                c1 = min(c0 + block, nx)
                window = self.window(r0, top, c0, c1)
                if np.isfinite(window["elevation"]).any():
                    yield r0, c0, geotiff_layers({name: window[name] for name in LAYER_NAMES})


def _key_of(name: str) -> tuple[int, int] | None:
    parts = name.removesuffix(".npz").split("_")
    if len(parts) == 3 and parts[0] == "tile" and all(p.lstrip("-").isdigit() for p in parts[1:]):
        return int(parts[1]), int(parts[2])
    return None


def map_from_config(config) -> ElevationMap:
    """The map ``config.map`` asks for: dense, or tiled when ``tile_cells`` > 0."""
    if config.map.tile_cells:
        return TiledElevationMap.from_config(config)
    return ElevationMap.from_config(config)
