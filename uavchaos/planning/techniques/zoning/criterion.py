"""Eq. 4.1, the map-zoning criterion, and the window's visited-cell count."""

from __future__ import annotations

from typing import Any

import numpy as np

from uavchaos.planning.coverage import MODEL_THESIS, mark_path
from uavchaos.planning.types import SampleBlock

#: How "new + revisited cells visited in the window" is counted (option ``visit_count``).
#: ``auto``: ``distinct`` for the thesis' coverage model (a cell is covered when the path
#: enters it, so the cells passed through are the cells seen), ``seen`` for a footprint.
VISIT_COUNTS = ("auto", "distinct", "entries", "seen")


def criterion_holds(
    new_cells: int, visited_cells: int, unvisited_before: int, total_cells: int, c: float
) -> bool:
    """Eq. 4.1: True while the current trajectory is still worth following.

    LHS = new / (new + revisited) cells of the window (0 when the window visited nothing);
    RHS = c * unvisited cells before the window / all cells.
    """
    if total_cells <= 0:
        raise ValueError("total_cells must be positive")
    lhs = new_cells / visited_cells if visited_cells > 0 else 0.0
    rhs = c * unvisited_before / total_cells
    return lhs >= rhs


def visited_cells(grid: Any, block: SampleBlock, mode: str = "distinct") -> int:
    """Free cells the block's samples passed through: distinct ones, or every entry; or
    (``seen``) the distinct free cells the sensor saw along the block's path, by the
    grid's own coverage model (for a footprint sensor wider than a cell the path passes
    through fewer cells than it sees, so eq. 4.1's new / (new + revisited) could exceed
    1 and the criterion would hardly ever send the vehicle on)."""
    if len(block) == 0:
        return 0
    if mode == "auto":
        mode = "distinct" if int(grid.meta[5]) == MODEL_THESIS else "seen"
    if mode == "seen":
        seen = np.zeros_like(grid.covered)
        xs = np.ascontiguousarray(block.east_m, dtype=np.float64)
        ys = np.ascontiguousarray(block.north_m, dtype=np.float64)
        counter = np.zeros(1, dtype=np.int64)
        out = np.empty(xs.shape[0])
        mark_path(xs, ys, seen, grid.free, grid.meta, counter, out, 1.0, 0.0, 0.0, False)
        return int(counter[0])
    gx0, gy0 = grid.origin_xy
    cell = grid.cell_m
    nx, ny = grid.shape
    i = np.clip(np.floor((block.east_m - gx0) / cell).astype(np.int64), 0, nx - 1)
    j = np.clip(np.floor((block.north_m - gy0) / cell).astype(np.int64), 0, ny - 1)
    ids = i * ny + j
    ids = ids[grid.free.ravel()[ids]]
    if ids.size == 0:
        return 0
    if mode == "entries":
        return int(1 + np.count_nonzero(np.diff(ids)))
    return int(np.unique(ids).size)
