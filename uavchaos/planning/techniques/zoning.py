"""Technique 2, map zoning with the chaotic transit line (thesis Sec. 4.2 and 5.2.2).

After every block (the window ``[t - dt, t]``) the planner evaluates eq. 4.1::

    new cells in the window                           unvisited cells before the window
    ------------------------------------------  >=  c * ---------------------------------
    new + revisited cells visited in the window          all cells

While it holds, the current trajectory still finds new cells and the flow goes on. When
it fails, the map is split into ``zones`` (4 x 4 by default), the zones are ranked (see
*policies*), and the robot flies a chaotic transit line (a discrete map, eq. 2.4 +
eq. 4.2, :mod:`uavchaos.planning.techniques.transit`) to the best zone's goal point;
then the flow resumes from there (the flow state and the mirror matrix carry on).
With obstacles the line follows the procedure of Sec. 5.2.2: push out, rebuild, count
hits, give the zone up after ``th`` hits and take the next; when every zone failed,
raise ``th`` by ``extra["hit_threshold_step"]`` and start the list again (at most
``extra["hit_rounds"]`` rounds; then the flow simply resumes where the robot is).

Decisions where the thesis is open (each one a parameter in ``PlannerConfig.extra``,
documented in docs/hybrid.md):

- ``visit_count`` = ``"distinct"`` (default): "new + revisited cells in the window" is the
  number of distinct free cells the window's path passed through; ``"entries"`` counts
  every entry into a cell (a cell entered three times counts three times).
- Cells are free cells only (the coverage denominator, see coverage.py).
- ``zone_policy``: ``"auto"`` (default; the thesis: ``"density"`` without obstacles,
  ``"distance"`` with obstacles), ``"density"`` (least covered zone first, ties by
  distance), ``"distance"`` (nearest zone first, ties by density), and ours:
  ``"free-centroid"`` (for obstacles: rank by density, but aim at the uncovered free
  cell nearest the centroid of the zone's uncovered cells, and try zones whose goal is
  in straight sight first) and ``"frontier"`` (aim at the deepest cell of the nearest
  large connected region of uncovered cells; score = distance / size ** 0.5).
- A zone whose midpoint is not in the free region (inside an obstacle, its clearance or
  outside the area) is never a destination: the thesis policies leave it out of the list
  (the thesis would only find out after ``th`` hits); ours aim at free cells anyway.
- The zone the robot is in is left out (``zone_skip_current``, default True), and so are
  zones already covered to ``zone_full_density`` (default 1.0 = only fully covered ones).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Generator, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, overload

import numpy as np
import shapely
from numba import njit
from scipy import ndimage

from uavchaos.errors import InvalidInputError
from uavchaos.planning.freespace import segment_is_free
from uavchaos.planning.techniques import register
from uavchaos.planning.techniques._options import opt_bool, opt_choice, opt_float, opt_int
from uavchaos.planning.techniques.transit import MapWalker, fly, make_walker, plan_transit
from uavchaos.planning.types import SampleBlock

POLICIES = ("auto", "density", "distance", "free-centroid", "frontier")
VISIT_COUNTS = ("distinct", "entries")


# ---------------------------------------------------------------------------- eq. 4.1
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
    """Free cells the block's samples passed through: distinct ones, or every entry."""
    if len(block) == 0:
        return 0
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


# ------------------------------------------------------------------------------ zones
@dataclass
class Candidate:
    """A possible destination: a zone (or region) with its goal point and ranking keys."""

    zone: int
    goal_xy: tuple[float, float]  # x = east_m, y = north_m; always in the free region
    density: float
    distance_m: float
    visible: bool = False
    score: float = 0.0


class Zones:
    """``n_north x n_east`` rectangular zones over the area's bounding box, with the
    free cells of the coverage grid assigned by their centres."""

    def __init__(self, planner: Any, zones: tuple[int, int]) -> None:
        grid = planner.grid
        self.n_north, self.n_east = zones
        minx, miny, maxx, maxy = planner.env.area.bounds
        self.bounds = (minx, miny, maxx, maxy)
        north, east = grid.cell_centres_ne()
        zi = np.clip(((east - minx) / (maxx - minx) * self.n_east).astype(int), 0, self.n_east - 1)
        zj = np.clip(
            ((north - miny) / (maxy - miny) * self.n_north).astype(int), 0, self.n_north - 1
        )
        self.cell_zone = (zj * self.n_east + zi).ravel()
        self.n = self.n_north * self.n_east
        free = grid.free.ravel()
        self.free_per_zone = np.bincount(self.cell_zone[free], minlength=self.n)
        self.cell_x = east.ravel()
        self.cell_y = north.ravel()
        w = (maxx - minx) / self.n_east
        h = (maxy - miny) / self.n_north
        k = np.arange(self.n)
        self.mid_x = minx + (k % self.n_east + 0.5) * w
        self.mid_y = miny + (k // self.n_east + 0.5) * h
        fs = planner.free_space
        self.mid_free = shapely.contains_xy(fs.geometry, self.mid_x, self.mid_y)

    def zone_of(self, x: float, y: float) -> int:
        minx, miny, maxx, maxy = self.bounds
        zi = min(max(int((x - minx) / (maxx - minx) * self.n_east), 0), self.n_east - 1)
        zj = min(max(int((y - miny) / (maxy - miny) * self.n_north), 0), self.n_north - 1)
        return zj * self.n_east + zi

    def densities(self, grid: Any) -> np.ndarray:
        cov = grid.covered.ravel() & grid.free.ravel()
        covered = np.bincount(self.cell_zone[cov], minlength=self.n)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.free_per_zone > 0, covered / self.free_per_zone, np.inf)


def rank_zones(
    planner: Any,
    zones: Zones,
    policy: str,
    skip_current: bool = True,
    full_density: float = 1.0,
    frontier: dict[str, Any] | None = None,
) -> Sequence[Candidate]:
    """The priority list ``l_zone`` (best first) for the robot's current position."""
    if policy == "auto":
        policy = "distance" if planner.env.obstacles else "density"
    if policy == "frontier":
        opts = dict(frontier or {})
        relabel = int(opts.pop("relabel", 1))
        cache = opts.pop("label_cache", None)
        if cache is not None and relabel > 1 and opts.get("window_m") is None:
            if cache.get("age", relabel) >= relabel:
                cache["labels"] = label_uncovered(planner.grid)
                cache["age"] = 0
            cache["age"] += 1
            opts["labels"] = cache["labels"]
        return rank_regions(planner, **opts)
    x, y = float(planner.pos[0]), float(planner.pos[1])
    dens = zones.densities(planner.grid)
    current = zones.zone_of(x, y)
    out: list[Candidate] = []
    grid = planner.grid
    uncovered = (grid.free & ~grid.covered).ravel()
    fs = planner.free_space
    for z in range(zones.n):
        if zones.free_per_zone[z] == 0 or dens[z] >= full_density:
            continue
        if skip_current and z == current:
            continue
        if policy == "free-centroid":
            cells = np.flatnonzero(uncovered & (zones.cell_zone == z))
            if cells.size == 0:
                continue
            cx, cy = zones.cell_x[cells], zones.cell_y[cells]
            ok = shapely.contains_xy(fs.geometry, cx, cy)
            if not ok.any():
                continue
            cx, cy = cx[ok], cy[ok]
            d2 = (cx - cx.mean()) ** 2 + (cy - cy.mean()) ** 2
            q = int(np.argmin(d2))
            goal = (float(cx[q]), float(cy[q]))
        else:
            if not zones.mid_free[z]:
                continue  # a midpoint in an obstacle is never a destination
            goal = (float(zones.mid_x[z]), float(zones.mid_y[z]))
        dist = math.hypot(goal[0] - x, goal[1] - y)
        out.append(Candidate(z, goal, float(dens[z]), dist))
    if policy == "density":
        out.sort(key=lambda c: (round(c.density, 9), c.distance_m))
    elif policy == "distance":
        out.sort(key=lambda c: (c.distance_m, c.density))
    elif policy == "free-centroid":
        for c in out:
            c.visible = segment_is_free(fs, x, y, *c.goal_xy)
        out.sort(key=lambda c: (not c.visible, round(c.density, 9), c.distance_m))
    else:
        raise InvalidInputError("planner.extra.zone_policy", f"unknown policy {policy!r}")
    return out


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


def label_uncovered(grid: Any) -> tuple[np.ndarray, int]:
    """Connected regions (8-neighbour) of the uncovered free cells."""
    return ndimage.label(grid.free & ~grid.covered, structure=_EIGHT)


@njit(cache=True)
def _best_cell_per_label(flat_l, key, valid, n_labels):
    """For each label (ascending) with a valid cell, the valid cell of smallest ``key``
    (ties: the smallest cell index), in one pass; what a stable lexsort by (label, key)
    followed by taking each label's first cell gives, without the sort."""
    best = np.full(n_labels + 1, -1, dtype=np.int64)
    for c in range(flat_l.shape[0]):
        if valid[c]:
            lab = flat_l[c]
            b = best[lab]
            if b < 0 or key[c] < key[b]:
                best[lab] = c
    count = 0
    for lab in range(n_labels + 1):
        if best[lab] >= 0:
            count += 1
    out = np.empty(count, dtype=np.int64)
    i = 0
    for lab in range(n_labels + 1):
        if best[lab] >= 0:
            out[i] = best[lab]
            i += 1
    return out


@njit(cache=True)
def _pow_like_numpy(x, p):
    """``x ** p`` as numpy computes it for a float array and a scalar exponent (numpy
    takes a fast path for these exponents), so the compiled ranking is bit-identical."""
    if p == 0.0:
        return 1.0
    if p == 0.5:
        return math.sqrt(x)
    if p == 1.0:
        return x
    if p == 2.0:
        return x * x
    if p == -1.0:
        return 1.0 / x
    return x**p


@njit(cache=True, inline="always")
def _surely_farther(d2, best_d, far):
    """True when a cell at squared distance ``d2`` certainly has a larger key than the
    region's best so far (distance ``best_d``; ``far``: best_d >= min_goal_m), so its
    exact ``hypot`` need not be computed. The 1e-12 margins dominate every rounding
    (hypot and the squares are within a few 1e-16), so the choice is unchanged."""
    if far:
        return d2 > best_d * best_d * (1.0 + 1e-12)
    return False


@njit(cache=True)
def nearest_regions(
    free, covered, inside, ex, ny, x, y, i0, i1, j0, j1, min_cells, size_power, limit,
    min_goal_m, ranked=True,
):  # fmt: skip
    """The ``goal="nearest"`` ranking of :func:`rank_regions` in one compiled pass over
    the cells ``[i0, i1) x [j0, j1)`` of the grid (the window, or the whole map).

    ``free``/``covered``: the grid's (nx, ny) masks; ``inside``, ``ex``, ``ny``: flat
    per-cell arrays (in the free region, east and north of the centre). Connected regions
    of uncovered free cells (8-neighbour) are numbered in raster order of their first
    cell, as ``scipy.ndimage.label`` numbers them; each region's goal is its valid cell
    nearest the robot among those at least ``min_goal_m`` away (else the nearest), ties
    by raster order; regions are ranked by ``max(d, 1) / size ** size_power`` (stable),
    regions under ``min_cells`` only when no larger one has a goal. Returns the top
    ``limit`` as a (k, 5) array of rows (label, goal east, goal north, distance, score);
    ``ranked=False``: every region in label order, with its size in place of the score
    (so that the caller can score with numpy's own ``**``, see :func:`rank_regions`).
    """
    nyg = free.shape[1]
    ff = free.ravel()
    cf = covered.ravel()
    wi = i1 - i0
    wj = j1 - j0
    W = wj + 2  # the window with a border of blocked cells, flat: no bounds checks
    todo = np.zeros((wi + 2) * W, dtype=np.uint8)  # 1 = uncovered free, not yet labelled
    for a in range(wi):
        row = (i0 + a) * nyg + j0
        base = (a + 1) * W + 1
        for b in range(wj):
            if ff[row + b] and not cf[row + b]:
                todo[base + b] = 1
    nbr = np.array([-W - 1, -W, -W + 1, -1, 1, W - 1, W, W + 1])
    nbr_g = np.array([-nyg - 1, -nyg, -nyg + 1, -1, 1, nyg - 1, nyg, nyg + 1])
    stack = np.empty(max(wi * wj, 1), dtype=np.int64)  # padded window index
    stack_g = np.empty(max(wi * wj, 1), dtype=np.int64)  # the same cell in the grid
    sizes = np.empty(wi * wj + 1, dtype=np.int64)
    best_g = np.empty(wi * wj + 1, dtype=np.int64)  # grid index of the goal, or -1
    n = 0
    for a in range(wi):
        for b in range(wj):
            w = (a + 1) * W + b + 1  # raster order, as scipy numbers the regions
            if todo[w] == 0:
                continue
            n += 1
            size = 0
            bc = -1  # best cell (padded index), its grid index and key
            bg = -1
            bk = 0.0
            bd = 0.0
            far = False
            todo[w] = 0
            stack[0] = w
            stack_g[0] = (i0 + a) * nyg + j0 + b
            top = 1
            while top > 0:
                top -= 1
                c = stack[top]
                g = stack_g[top]
                size += 1
                if inside[g]:
                    dx = ex[g] - x
                    dy = ny[g] - y
                    if bc < 0 or not _surely_farther(dx * dx + dy * dy, bd, far):
                        d = math.hypot(dx, dy)
                        key = d if d >= min_goal_m else d + 1e6
                        if bc < 0 or key < bk or (key == bk and c < bc):
                            bc = c
                            bg = g
                            bk = key
                            bd = d
                            far = d >= min_goal_m
                for k in range(8):
                    q = c + nbr[k]
                    if todo[q]:
                        todo[q] = 0
                        stack[top] = q
                        stack_g[top] = g + nbr_g[k]
                        top += 1
            sizes[n] = size
            best_g[n] = bg
    any_big = False
    for lab in range(1, n + 1):
        if best_g[lab] >= 0 and sizes[lab] >= min_cells:
            any_big = True
            break
    labs = np.empty(n, dtype=np.int64)
    k = 0
    for lab in range(1, n + 1):
        if best_g[lab] >= 0 and (not any_big or sizes[lab] >= min_cells):
            labs[k] = lab
            k += 1
    rows = np.empty((k, 5))
    for r in range(k):
        g = best_g[labs[r]]
        d = math.hypot(ex[g] - x, ny[g] - y)
        rows[r, 0] = labs[r]
        rows[r, 1] = ex[g]
        rows[r, 2] = ny[g]
        rows[r, 3] = d
        if ranked:
            rows[r, 4] = max(d, 1.0) / _pow_like_numpy(float(sizes[labs[r]]), size_power)
        else:
            rows[r, 4] = sizes[labs[r]]
    if not ranked:
        return rows
    order = np.argsort(rows[:, 4], kind="mergesort")[:limit]
    return rows[order]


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
        labels = ndimage.label(unc, structure=_EIGHT)
    labels, n = labels
    if n == 0:
        return []
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    flat_l = labels.ravel()
    if goal == "deepest":
        key = -ndimage.distance_transform_edt(unc).ravel()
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


# ------------------------------------------------------------------------- technique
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


def _step_option(extra: Any) -> str | float:
    """``extra["transit_step_m"]``: "auto" (default) or a step length in metres > 0."""
    value = extra.get("transit_step_m", "auto")
    if value == "auto":
        return "auto"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidInputError(
            "planner.extra.transit_step_m", 'must be "auto" or a number of metres > 0'
        )
    return opt_float(extra, "transit_step_m", 1.0, 0.0, 1e4, lo_open=True)


def transit_step_m(option: str | float, vehicle: Any, dt_s: float) -> float | None:
    """The chaotic transit line's step: None for the thesis' ``v * dt`` (eq. 2.4). With
    "auto" a multicopter steps ``max(v dt, v^2 / a)``: every map iterate turns the line by
    up to 180 degrees, so steps of the vehicle's turn radius let it fly the line at speed
    instead of braking at every metre (docs/flight.md); the unicycle keeps the thesis."""
    v = float(vehicle.speed_mps)
    if option == "auto":
        if not getattr(vehicle, "dynamic", False):
            return None
        step = max(v * dt_s, v * v / float(vehicle.max_accel_mps2))
        return None if step <= v * dt_s else step
    return float(option)


def _window_option(extra: Any) -> str | float | None:
    """``extra["frontier_window_m"]``: "auto" (default), None / "none" (whole map) or a
    positive number of metres."""
    value = extra.get("frontier_window_m", "auto")
    if value is None or value == "none":
        return None
    if value == "auto":
        return "auto"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidInputError(
            "planner.extra.frontier_window_m", 'must be "auto", "none" or a number of metres > 0'
        )
    return opt_float(extra, "frontier_window_m", math.inf, 0.0, math.inf, lo_open=True)


class MapZoning:
    """Eq. 4.1 after every block; chaotic transit to the best zone when it fails."""

    name = "zoning"
    default_policy = "auto"

    def __init__(self, config: Any) -> None:
        ex = config.extra
        self.c = float(config.c)
        self.zones_shape = tuple(config.zones)
        self.th0 = int(config.hit_threshold)
        self.th_step = opt_int(ex, "hit_threshold_step", 10, 0, 100_000)
        self.rounds = opt_int(ex, "hit_rounds", 3, 1, 100)
        self.policy = opt_choice(ex, "zone_policy", self.default_policy, POLICIES)
        self.visit_count = opt_choice(ex, "visit_count", "distinct", VISIT_COUNTS)
        self.skip_current = opt_bool(ex, "zone_skip_current", True)
        self.full_density = opt_float(ex, "zone_full_density", 1.0, 0.0, 1.0, lo_open=True)
        self.transit_sign = opt_choice(ex, "transit_sign", "toward", ("toward", 1, -1))
        self.map_name = config.transit or "logistic"
        self.transit_step = _step_option(ex)
        self.seed = config.seed
        self.chain = opt_int(ex, "frontier_chain", 1, 1, 100_000)
        self.frontier = {
            "goal": opt_choice(ex, "frontier_goal", "deepest", ("deepest", "nearest")),
            "min_goal_m": opt_float(ex, "frontier_min_m", 3.0, 0.0, 1e5),
            "size_power": opt_float(ex, "frontier_size_power", 0.5, -10.0, 10.0),
            "min_cells": opt_int(ex, "frontier_min_cells", 4, 1, 10**9),
            "relabel": opt_int(ex, "frontier_relabel", 1, 1, 10**6),
            "window_m": _window_option(ex),
            "label_cache": {},
        }
        self._zones: Zones | None = None
        self._walker: MapWalker | None = None
        self._count_before: int | None = None
        self.transits = 0
        self.dropped_zones = 0
        self.goals: list[tuple[float, float]] = []

    def on_start(self, planner: Any) -> None:
        self._count_before = planner.grid.covered_count
        self._build_static(planner)
        if self.frontier["window_m"] == "auto":
            self.frontier["window_m"] = auto_window_m(planner.grid.shape, planner.grid.cell_m)
        v, dt = planner.vehicle.speed_mps, planner.config.dt_s
        step = transit_step_m(self.transit_step, planner.vehicle, dt)
        self._walker = make_walker(
            self.map_name, self.seed, v, dt, self.transit_sign, None if step is None else step
        )
        #: a line of coarse steps is split into steps of v * dt when flown
        self._fly_step = None if step is None else v * dt

    # The zones and the per-cell centres / free-region mask depend only on the planner's
    # fixed geometry: a planner checkpoint (deepcopy) shares them, a pickled one leaves
    # them out and rebuilds them on its first block (they are grid-sized arrays, tens of
    # MB on a large area, which every checkpoint would otherwise copy).
    _STATIC_FRONTIER = ("centres", "inside")

    def _build_static(self, planner: Any) -> None:
        self._zones = Zones(planner, self.zones_shape)
        north, east = planner.grid.cell_centres_ne()
        centres = (east.ravel(), north.ravel())
        self.frontier["centres"] = centres
        self.frontier["inside"] = shapely.contains_xy(planner.free_space.geometry, *centres)

    def __deepcopy__(self, memo: dict[int, Any]) -> MapZoning:
        new = self.__class__.__new__(self.__class__)
        memo[id(self)] = new
        for k, v in self.__dict__.items():
            if k == "_zones":
                new.__dict__[k] = v
            elif k == "frontier":
                new.__dict__[k] = {
                    fk: fv if fk in self._STATIC_FRONTIER else copy.deepcopy(fv, memo)
                    for fk, fv in v.items()
                }
            else:
                new.__dict__[k] = copy.deepcopy(v, memo)
        return new

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_zones"] = None
        state["frontier"] = {
            k: v for k, v in self.frontier.items() if k not in self._STATIC_FRONTIER
        }
        return state

    def wants_transit(self, planner: Any, block: SampleBlock) -> bool:
        grid = planner.grid
        count = grid.covered_count
        before = self._count_before if self._count_before is not None else count
        total = grid.free_total
        visited = visited_cells(grid, block, self.visit_count)
        return not criterion_holds(count - before, visited, total - before, total, self.c)

    def after_block(self, planner: Any, block: SampleBlock) -> Iterator[SampleBlock]:
        if self._walker is None:  # never started (a planner without on_start calls)
            self.on_start(planner)
        elif self._zones is None:  # unpickled: rebuild the static parts
            self._build_static(planner)
        if block.phase == "flow" and self.wants_transit(planner, block):
            for _ in range(self.chain):
                reached = yield from self.transit(planner)
                if not reached or planner._stopped():
                    break
        self._count_before = planner.grid.covered_count

    def transit(self, planner: Any) -> Generator[SampleBlock, None, bool]:
        """Fly to the best zone that can be reached (Sec. 5.2.2 hit procedure); returns
        whether a zone was reached."""
        assert self._zones is not None and self._walker is not None
        th = self.th0
        for _ in range(self.rounds):
            ranked = rank_zones(
                planner,
                self._zones,
                self.policy,
                self.skip_current,
                self.full_density,
                self.frontier,
            )
            if not ranked:
                return False
            for cand in ranked:
                start = (float(planner.pos[0]), float(planner.pos[1]))
                leg = plan_transit(planner.free_space, self._walker, start, cand.goal_xy, th)
                yield from fly(planner, leg.xs, leg.ys, max_step_m=self._fly_step)
                if planner._stopped():
                    return leg.reached
                if leg.reached:
                    self.transits += 1
                    self.goals.append(cand.goal_xy)
                    for tech in planner.techniques:
                        hook = getattr(tech, "after_transit", None)
                        if hook is not None:
                            hook(planner)
                    return True
                self.dropped_zones += 1
            th += self.th_step
        return False


@register("zoning")
def _make(config: Any) -> MapZoning:
    return MapZoning(config)


class FrontierZoning(MapZoning):
    """Ours: map zoning whose transit aims at the nearest large uncovered region."""

    name = "frontier"
    default_policy = "frontier"


@register("frontier")
def _make_frontier(config: Any) -> FrontierZoning:
    return FrontierZoning(config)


class FrontierChase(MapZoning):
    """Ours: the frontier transit chained ``frontier_chain`` times (default 30) towards
    the nearest uncovered cell at least ``frontier_min_m`` (2 m) away, so that late in
    the mission the chaotic map lines do most of the covering."""

    name = "chase"
    default_policy = "frontier"

    def __init__(self, config: Any) -> None:
        ex = dict(config.extra)
        ex.setdefault("frontier_chain", 30)
        ex.setdefault("frontier_goal", "nearest")
        ex.setdefault("frontier_min_m", 2.0)
        super().__init__(_WithExtra(config, ex))


class _WithExtra:
    """A read-only view of a PlannerConfig with other ``extra`` options."""

    def __init__(self, config: Any, extra: dict[str, Any]) -> None:
        self._config = config
        self.extra = extra

    def __getattr__(self, name: str) -> Any:
        return getattr(self._config, name)


@register("chase")
def _make_chase(config: Any) -> FrontierChase:
    return FrontierChase(config)
