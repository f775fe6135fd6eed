"""Which grid cells a map change reaches: the whole-wall prediction's to-do list, and the alarm
check's "the map under this seal changed since its check".

Grids are [row, col] = [iy, ix]; grid cell g is centred on map cell g stride + stride // 2.
"""

from __future__ import annotations

import numpy as np


class WallBacklog:
    """Grid cells [row, col] whose seal ring reaches map cells that changed since the cell was
    last predicted: the whole-wall prediction's to-do list (the features of a cell depend only
    on the map under its ring)."""

    def __init__(self, shape: tuple[int, int], stride: int, ring_radius_map_cells: int):
        self.dirty = np.zeros(shape, dtype=bool)
        self.taken_at = np.full(
            shape, -1, dtype=np.int64
        )  # the take() that last took it (-1: none)
        self._takes = 0
        self.stride, self.reach = stride, ring_radius_map_cells

    def mark(self, window: tuple[int, int, int, int]) -> None:
        """Map cells rows [r0, r1) x cols [c0, c1) changed: every grid cell whose ring reaches
        them is to be predicted again."""
        r0, r1, c0, c1 = window
        s, reach = self.stride, self.reach
        ny, nx = self.dirty.shape
        # grid cell g is centred on map cell g s + s // 2; its ring spans +- reach map cells
        g_r0 = max((r0 - reach - s // 2 + s - 1) // s, 0)
        g_r1 = min((r1 - 1 + reach - s // 2) // s + 1, ny)
        g_c0 = max((c0 - reach - s // 2 + s - 1) // s, 0)
        g_c1 = min((c1 - 1 + reach - s // 2) // s + 1, nx)
        if g_r1 > g_r0 and g_c1 > g_c0:
            self.dirty[g_r0:g_r1, g_c0:g_c1] = True

    def take(
        self,
        near_cell: np.ndarray | None,
        budget: int | None,
        first: np.ndarray | None = None,
    ) -> np.ndarray:
        """Up to ``budget`` dirty cells (all with None); they are no longer dirty. In order: the
        dirty ones among ``first`` (N, 2) never taken before, then the others among ``first``,
        then the rest never taken, then the rest; within each group the longest waiting first
        (the least recently taken), then the nearest ``near_cell``. So a budget smaller than what
        changes every frame still reaches every cell in turn."""
        cells = np.argwhere(self.dirty)
        priority = np.zeros(self.dirty.shape, dtype=bool)
        if first is not None and len(first):
            priority[first[:, 0], first[:, 1]] = True
        if budget is not None:
            in_first = priority[cells[:, 0], cells[:, 1]]
            if len(cells) > budget:
                d2 = ((cells - near_cell) ** 2).sum(axis=1)
                last = self.taken_at[cells[:, 0], cells[:, 1]]
                group = np.where(last < 0, 0, 1) + np.where(in_first, 0, 2)
                cells = cells[np.lexsort((d2, last, group))[:budget]]
        self.dirty[cells[:, 0], cells[:, 1]] = False
        self.taken_at[cells[:, 0], cells[:, 1]] = self._takes
        self._takes += 1
        return cells
