"""Coverage: the objective every planner is measured by (kept apart from the planners).

A square grid of ``cell_m`` cells covers the area's bounding box. *Free cells* are the
cells whose centre lies in the area and outside every obstacle; they are the denominator
of the coverage rate (decision: obstacle cells never count, see docs/planning.md).

Two models (``Sensor.model``):

* ``thesis``: cell = sensing range; a cell is covered once the path passes through it.
  The path is the polyline through consecutive samples and every cell a segment crosses
  counts (Amanatides & Woo, "A fast voxel traversal algorithm", Eurographics 1987), not
  only the cells holding samples.
* ``footprint``: a cell is covered once its centre comes within ``range_m`` of the path
  (distance from the cell centre to each segment), a downward-looking sensor's disc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from numba import njit

from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import Environment
from uavchaos.planning.types import Sensor

#: Largest grid a planner accepts (cells); larger grids need a coarser cell.
MAX_CELLS = 16_000_000

MODEL_THESIS = 0
MODEL_FOOTPRINT = 1


@njit(cache=True)
def _mark(covered, free, i, j, nx, ny):
    if 0 <= i < nx and 0 <= j < ny and free[i, j] and not covered[i, j]:
        covered[i, j] = True
        return 1
    return 0


@njit(cache=True)
def mark_segment(x0, y0, x1, y1, covered, free, meta):
    """Mark the cells a segment covers; returns how many free cells were newly covered.

    ``meta`` = (gx0, gy0, cell, nx, ny, model, radius). Grid index i runs along x (east),
    j along y (north).
    """
    gx0 = meta[0]
    gy0 = meta[1]
    cell = meta[2]
    nx = int(meta[3])
    ny = int(meta[4])
    model = int(meta[5])
    new = 0
    if model == MODEL_THESIS:
        fx0 = (x0 - gx0) / cell
        fy0 = (y0 - gy0) / cell
        fx1 = (x1 - gx0) / cell
        fy1 = (y1 - gy0) / cell
        i = int(math.floor(fx0))
        j = int(math.floor(fy0))
        i_end = int(math.floor(fx1))
        j_end = int(math.floor(fy1))
        new += _mark(covered, free, i, j, nx, ny)
        if i == i_end and j == j_end:
            # a step within one cell (most planner steps: 0.1 m in cells of >= 1 m): the
            # traversal below would visit no further cell
            return new
        dx = fx1 - fx0
        dy = fy1 - fy0
        step_i = 1 if dx > 0 else -1
        step_j = 1 if dy > 0 else -1
        t_dx = abs(1.0 / dx) if dx != 0.0 else np.inf
        t_dy = abs(1.0 / dy) if dy != 0.0 else np.inf
        if dx > 0:
            t_mx = (math.floor(fx0) + 1.0 - fx0) * t_dx
        elif dx < 0:
            t_mx = (fx0 - math.floor(fx0)) * t_dx
        else:
            t_mx = np.inf
        if dy > 0:
            t_my = (math.floor(fy0) + 1.0 - fy0) * t_dy
        elif dy < 0:
            t_my = (fy0 - math.floor(fy0)) * t_dy
        else:
            t_my = np.inf
        guard = abs(i_end - i) + abs(j_end - j) + 2
        while (i != i_end or j != j_end) and guard > 0:
            guard -= 1
            if t_mx < t_my:
                if t_mx > 1.0:
                    break
                i += step_i
                t_mx += t_dx
            else:
                if t_my > 1.0:
                    break
                j += step_j
                t_my += t_dy
            new += _mark(covered, free, i, j, nx, ny)
        return new
    r = meta[6]
    r2 = r * r
    i0 = max(int(math.floor((min(x0, x1) - r - gx0) / cell)), 0)
    i1 = min(int(math.floor((max(x0, x1) + r - gx0) / cell)), nx - 1)
    j0 = max(int(math.floor((min(y0, y1) - r - gy0) / cell)), 0)
    j1 = min(int(math.floor((max(y0, y1) + r - gy0) / cell)), ny - 1)
    sx = x1 - x0
    sy = y1 - y0
    L2 = sx * sx + sy * sy
    for i in range(i0, i1 + 1):
        cx = gx0 + (i + 0.5) * cell
        for j in range(j0, j1 + 1):
            if covered[i, j] or not free[i, j]:
                continue
            cy = gy0 + (j + 0.5) * cell
            if L2 > 0.0:
                u = ((cx - x0) * sx + (cy - y0) * sy) / L2
                u = min(max(u, 0.0), 1.0)
            else:
                u = 0.0
            ddx = x0 + u * sx - cx
            ddy = y0 + u * sy - cy
            if ddx * ddx + ddy * ddy <= r2:
                covered[i, j] = True
                new += 1
    return new


@njit(cache=True)
def mark_path(xs, ys, covered, free, meta, counter, out_cov, free_total, x_prev, y_prev, has_prev):
    """Mark a polyline; ``out_cov[k]`` = coverage fraction after point k.

    The polyline starts at (x_prev, y_prev) when ``has_prev`` (the previous block's last
    sample), otherwise at the first point. ``counter[0]`` holds the covered-cell count.
    """
    px = x_prev
    py = y_prev
    for k in range(xs.shape[0]):
        if k == 0 and not has_prev:
            counter[0] += mark_segment(xs[0], ys[0], xs[0], ys[0], covered, free, meta)
        else:
            counter[0] += mark_segment(px, py, xs[k], ys[k], covered, free, meta)
        px = xs[k]
        py = ys[k]
        out_cov[k] = counter[0] / free_total


@dataclass
class CoverageGrid:
    """A coverage map over an environment for one sensor model (mutable state)."""

    env: Environment
    sensor: Sensor
    free: np.ndarray = field(init=False)  # (nx, ny) bool, index [i_east, j_north]
    covered: np.ndarray = field(init=False)
    meta: np.ndarray = field(init=False)
    counter: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        cell = self.sensor.cell_size_m
        minx, miny, maxx, maxy = self.env.area.bounds
        nx = max(int(math.ceil((maxx - minx) / cell - 1e-9)), 1)
        ny = max(int(math.ceil((maxy - miny) / cell - 1e-9)), 1)
        if nx * ny > MAX_CELLS:
            raise InvalidInputError(
                "sensor",
                f"coverage grid of {nx}x{ny} cells exceeds {MAX_CELLS}; use a larger cell",
            )
        cx = minx + (np.arange(nx) + 0.5) * cell
        cy = miny + (np.arange(ny) + 0.5) * cell
        X, Y = np.meshgrid(cx, cy, indexing="ij")
        self.free = np.ascontiguousarray(shapely.contains_xy(self.env.free_geometry, X, Y))
        if not self.free.any():
            raise InvalidInputError("obstacles", "no free grid cell is left for coverage")
        self.covered = np.zeros_like(self.free)
        self._free_total = int(self.free.sum())
        model = MODEL_THESIS if self.sensor.model == "thesis" else MODEL_FOOTPRINT
        self.meta = np.array(
            [minx, miny, cell, nx, ny, model, self.sensor.range_m], dtype=np.float64
        )
        self.counter = np.zeros(1, dtype=np.int64)

    # -- geometry of the grid --------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape  # type: ignore[return-value]

    @property
    def cell_m(self) -> float:
        return float(self.meta[2])

    @property
    def origin_xy(self) -> tuple[float, float]:
        return (float(self.meta[0]), float(self.meta[1]))

    @property
    def free_total(self) -> int:
        return self._free_total

    @property
    def covered_count(self) -> int:
        return int(self.counter[0])

    @property
    def fraction(self) -> float:
        return self.covered_count / self.free_total

    def cell_centres_ne(self) -> tuple[np.ndarray, np.ndarray]:
        """(north_m, east_m) of every cell centre, arrays shaped like the grid."""
        nx, ny = self.shape
        cx = self.meta[0] + (np.arange(nx) + 0.5) * self.cell_m
        cy = self.meta[1] + (np.arange(ny) + 0.5) * self.cell_m
        X, Y = np.meshgrid(cx, cy, indexing="ij")
        return Y, X

    # -- updates ---------------------------------------------------------------------
    def reset(self) -> None:
        """Forget every covered cell (a new patrol lap)."""
        self.covered[:] = False
        self.counter[0] = 0

    def add_path(
        self,
        north_m: np.ndarray,
        east_m: np.ndarray,
        prev_ne: tuple[float, float] | None = None,
    ) -> np.ndarray:
        """Mark a polyline (continuing from ``prev_ne`` when given); returns coverage
        fraction after each point."""
        xs = np.ascontiguousarray(east_m, dtype=np.float64)
        ys = np.ascontiguousarray(north_m, dtype=np.float64)
        out = np.empty(xs.shape[0])
        has_prev = prev_ne is not None
        px, py = (prev_ne[1], prev_ne[0]) if prev_ne is not None else (0.0, 0.0)
        mark_path(
            xs,
            ys,
            self.covered,
            self.free,
            self.meta,
            self.counter,
            out,
            float(self.free_total),
            px,
            py,
            has_prev,
        )
        return out


def coverage_curve(
    env: Environment, sensor: Sensor, north_m: np.ndarray, east_m: np.ndarray
) -> np.ndarray:
    """Coverage fraction after each sample of a path flown from scratch."""
    grid = CoverageGrid(env, sensor)
    return grid.add_path(np.asarray(north_m), np.asarray(east_m))


def time_to(t_s: np.ndarray, coverage: np.ndarray, target: float) -> float | None:
    """First time the coverage curve reaches ``target`` (None when it never does)."""
    idx = np.flatnonzero(np.asarray(coverage) >= target - 1e-12)
    return float(np.asarray(t_s)[idx[0]]) if idx.size else None


def path_length_m(north_m: np.ndarray, east_m: np.ndarray) -> float:
    return float(np.hypot(np.diff(north_m), np.diff(east_m)).sum())
