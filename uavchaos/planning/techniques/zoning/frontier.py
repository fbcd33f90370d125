"""Ours, the "frontier" ranking: connected regions of uncovered free cells.

:func:`rank_regions` ranks the regions (the reference: scipy labelling, numpy ranking;
``goal="nearest"`` runs the compiled kernel of
:mod:`~uavchaos.planning.techniques.zoning.frontier_kernel` instead, same list), within a
search window around the robot (:func:`auto_window_m`) or over the whole map.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import Any, overload

import numpy as np
import shapely

from uavchaos.planning.techniques.zoning.frontier_kernel import (
    _best_cell_per_label,
    nearest_regions,
)
from uavchaos.planning.techniques.zoning.zones import Candidate

_EIGHT = np.ones((3, 3), dtype=bool)


class RankedRegions(Sequence[Candidate]):
    """The compiled ranking (rows of label, goal east, goal north, distance, score) as a
    read-only sequence of :class:`Candidate`, made one at a time (a transit usually
    takes the first)."""

    def __init__(self, rows: np.ndarray) -> None:
        self._rows = rows

    def __len__(self) -> int:
        return int(self._rows.shape[0])

    @overload
    def __getitem__(self, i: int) -> Candidate: ...
    @overload
    def __getitem__(self, i: slice) -> list[Candidate]: ...
    def __getitem__(self, i: int | slice) -> Candidate | list[Candidate]:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        lab, gx, gy, dist, score = self._rows[i].tolist()  # IndexError past the end
        return Candidate(int(lab), (gx, gy), 0.0, dist, score=score)

    def __iter__(self) -> Iterator[Candidate]:
        for i in range(len(self)):
            yield self[i]


class _Local:
    """A planner view whose grid is a window of the coverage map (see rank_regions)."""

    def __init__(self, planner: Any, unc: np.ndarray) -> None:
        self.pos = planner.pos
        self.free_space = planner.free_space
        self.grid = _LocalGrid(unc)


class _LocalGrid:
    def __init__(self, unc: np.ndarray) -> None:
        self.free = unc
        self.covered = np.zeros_like(unc)


def _ndimage() -> Any:
    # scipy.ndimage costs ~0.3 s to import: loaded on first use, not when the technique
    # registry is loaded (every PlannerConfig validation, a plain `uavchaos plan` too)
    from scipy import ndimage

    return ndimage


def label_uncovered(grid: Any) -> tuple[np.ndarray, int]:
    """Connected regions (8-neighbour) of the uncovered free cells."""
    return _ndimage().label(grid.free & ~grid.covered, structure=_EIGHT)


def _window_span(grid: Any, x: float, y: float, window_m: float) -> tuple[int, int, int, int]:
    """Cell index ranges ``[i0, i1) x [j0, j1)`` within ``window_m`` of (x, y)."""
    gx0, gy0 = grid.origin_xy
    ci, cj = int((x - gx0) / grid.cell_m), int((y - gy0) / grid.cell_m)
    w = int(math.ceil(window_m / grid.cell_m))
    nx, nyc = grid.shape
    return max(ci - w, 0), min(ci + w + 1, nx), max(cj - w, 0), min(cj + w + 1, nyc)


def rank_regions(
    planner: Any,
    min_cells: int = 4,
    size_power: float = 0.5,
    limit: int = 16,
    goal: str = "deepest",
    min_goal_m: float = 3.0,
    inside: np.ndarray | None = None,
    centres: tuple[np.ndarray, np.ndarray] | None = None,
    labels: tuple[np.ndarray, int] | None = None,
    window_m: float | None = None,
    compiled: bool = True,
) -> Sequence[Candidate]:
    """Ours ("frontier"): connected regions of uncovered free cells (8-neighbour).

    ``goal="deepest"`` aims at each region's deepest cell (largest distance to any
    covered or blocked cell); ``goal="nearest"`` at its cell nearest the robot among
    those at least ``min_goal_m`` away (so that the chaotic line has room to wander).
    Goals always lie in the free region (``inside``: flat mask of the cell centres in it;
    ``centres``: flat (east, north) of the cell centres; both cached by the caller).
    Best = smallest distance / size ** size_power; regions smaller than ``min_cells``
    only when no larger one is left. ``labels`` may pass a labelling of an earlier
    coverage map (regions only shrink): grouping and sizes are then slightly stale, but
    every goal is still an uncovered cell now. ``goal="nearest"`` without ``labels``
    runs compiled (:func:`nearest_regions`, one pass); ``compiled=False`` runs the
    reference below (scipy labelling, numpy ranking), which gives the same list.
    """
    grid = planner.grid
    x, y = float(planner.pos[0]), float(planner.pos[1])
    if centres is None:
        north, east = grid.cell_centres_ne()
        centres = (east.ravel(), north.ravel())
    ex, ny = centres
    if inside is None:
        inside = shapely.contains_xy(planner.free_space.geometry, ex, ny)
    if compiled and goal == "nearest" and labels is None:
        nx, nyc = grid.shape
        spans = [(0, nx, 0, nyc)]
        if window_m is not None:
            spans.insert(0, _window_span(grid, x, y, window_m))
        # numpy's float ** takes exact fast paths for these exponents (the kernel mimics
        # them); for any other exponent numpy may use SIMD pow, so it scores here
        fast = float(size_power) in (0.0, 0.5, 1.0, 2.0, -1.0)
        for i0, i1, j0, j1 in spans:
            rows = nearest_regions(
                grid.free, grid.covered, inside, ex, ny, x, y, i0, i1, j0, j1,
                int(min_cells), float(size_power), int(limit), float(min_goal_m), fast,
            )  # fmt: skip
            if rows.shape[0] and not fast:
                rows[:, 4] = np.maximum(rows[:, 3], 1.0) / rows[:, 4] ** float(size_power)
                rows = rows[np.argsort(rows[:, 4], kind="stable")[:limit]]
            if rows.shape[0]:
                return RankedRegions(rows)
        return []
    unc = grid.free & ~grid.covered
    if window_m is not None:  # only the cells within window_m of the robot (speed)
        i0, i1, j0, j1 = _window_span(grid, x, y, window_m)
        sl = (slice(i0, i1), slice(j0, j1))
        sub = [a.reshape(grid.shape)[sl].ravel() for a in (ex, ny, inside)]
        local = rank_regions(
            _Local(planner, unc[sl]), min_cells, size_power, limit, goal, min_goal_m,
            sub[2], (sub[0], sub[1]), compiled=False,
        )  # fmt: skip
        if local:
            return local
        labels = None  # nothing uncovered nearby: look at the whole map
    if labels is None:
        labels = _ndimage().label(unc, structure=_EIGHT)
    labels, n = labels
    if n == 0:
        return []
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    flat_l = labels.ravel()
    if goal == "deepest":
        key = -_ndimage().distance_transform_edt(unc).ravel()
        valid = (flat_l > 0) & inside & (key < 0) & unc.ravel()
    else:
        dist = np.hypot(ex - x, ny - y)
        key = np.where(dist >= min_goal_m, dist, dist + 1e6)
        valid = (flat_l > 0) & inside & unc.ravel()
    firsts = _best_cell_per_label(flat_l, np.ascontiguousarray(key, dtype=np.float64), valid, n)
    if firsts.size == 0:
        return []
    labs = flat_l[firsts]
    big = sizes[labs] >= min_cells
    if big.any():
        firsts, labs = firsts[big], labs[big]
    d = np.hypot(ex[firsts] - x, ny[firsts] - y)
    score = np.maximum(d, 1.0) / sizes[labs].astype(float) ** size_power
    top = np.argsort(score, kind="stable")[:limit]
    return [
        Candidate(
            int(labs[i]),
            (float(ex[firsts[i]]), float(ny[firsts[i]])),
            0.0,
            float(d[i]),
            score=float(score[i]),
        )
        for i in top
    ]


#: Half-width, in cells, of the region search window that ``frontier_window_m="auto"``
#: uses on maps larger than the window itself (see :func:`auto_window_m`).
AUTO_WINDOW_CELLS = 32


def auto_window_m(shape: tuple[int, int], cell_m: float) -> float | None:
    """``frontier_window_m="auto"``: the whole map (None) while it has no more cells
    than a window of ``AUTO_WINDOW_CELLS`` cells either side of the robot (65 x 65 at
    1 m cells, so every 50 m thesis preset), else that window. The ranking then costs
    the same per leg whatever the area (falling back to the whole map only when nothing
    is uncovered nearby); docs/hybrid.md has the measurement behind the choice."""
    side = 2 * AUTO_WINDOW_CELLS + 1
    if shape[0] * shape[1] <= side * side:
        return None
    return AUTO_WINDOW_CELLS * cell_m
