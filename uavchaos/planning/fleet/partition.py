"""From the planner's world to the DARP grid and back (Partition strategy of the fleet).

:func:`partition_environment` rasterises an :class:`~uavchaos.planning.environment.Environment`
(x = east_m, y = north_m) into square cells of ``cell_m``, runs
:func:`~uavchaos.planning.fleet.darp.darp_partition` and turns every vehicle's cells back
into a shapely polygon (the union of its cells, clipped to the free area) that the
single-vehicle planner can fly: :meth:`EnvironmentPartition.vehicle_environment`.

Rasterisation: a cell is free when at least ``min_free_fraction`` of it is free (area
minus obstacles). Free cells that no start can reach (4-connected) are dropped from the
grid. The free area that no part's cells cover (slivers of cells below the fraction) is
given, piece by piece, to the part it shares the longest border with; pieces that touch
no part stay unassigned and are reported in ``unassigned_m2``. So the parts never
overlap and, up to ``unassigned_m2``, cover the free area.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from scipy import ndimage
from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import unary_union

from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import Environment
from uavchaos.planning.fleet.darp import Partition, darp_partition

_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def _polygonal(geom: Any) -> Polygon | MultiPolygon:
    """The polygonal part of ``geom`` (drops points and lines of a collection)."""
    if isinstance(geom, Polygon | MultiPolygon):
        return geom
    polys = [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon | MultiPolygon)]
    flat: list[Polygon] = []
    for g in polys:
        flat.extend(g.geoms if isinstance(g, MultiPolygon) else [g])
    if not flat:
        return Polygon()
    return flat[0] if len(flat) == 1 else MultiPolygon(flat)


@dataclass(frozen=True)
class EnvironmentPartition:
    """The parts of an environment, one per vehicle, and the grid partition behind them.

    ``parts[k]`` is vehicle ``k``'s region (local metres, x = east_m, y = north_m);
    ``single[k]`` tells whether it is one polygon; ``origin_en`` is the (east_m, north_m) of
    the grid's corner, cell ``(i, j)`` spans ``east_m in origin_e + [i, i + 1) * cell_m``
    and ``north_m in origin_n + [j, j + 1) * cell_m``.
    """

    env: Environment
    parts: tuple[Polygon | MultiPolygon, ...]
    partition: Partition
    cell_m: float
    origin_en: tuple[float, float]
    starts_ne: tuple[tuple[float, float], ...]
    start_cells: tuple[tuple[int, int], ...]
    dropped_cells: int
    unassigned_m2: float

    @property
    def single(self) -> tuple[bool, ...]:
        return tuple(isinstance(p, Polygon) and not p.is_empty for p in self.parts)

    @property
    def areas_m2(self) -> tuple[float, ...]:
        return tuple(float(p.area) for p in self.parts)

    def vehicle_environment(self, k: int) -> Environment:
        """The single-vehicle environment of vehicle ``k``: its part, the obstacles that
        touch it and its start. Raises InvalidInputError when the part is not one polygon.
        """
        part = self.parts[k]
        if not isinstance(part, Polygon) or part.is_empty:
            raise InvalidInputError(
                f"vehicles[{k}].part", "the part is not a single polygon (DARP not converged)"
            )
        obstacles = tuple(o for o in self.env.obstacles if o.intersects(part))
        return Environment(part, obstacles, self.starts_ne[k], name=f"{self.env.name}#v{k}")


def rasterise(env: Environment, cell_m: float) -> tuple[np.ndarray, tuple[float, float]]:
    """Free fraction of every cell of ``cell_m`` over the area's bounds, shape (nx, ny)."""
    minx, miny, maxx, maxy = env.area.bounds
    nx = max(1, math.ceil((maxx - minx) / cell_m - 1e-9))
    ny = max(1, math.ceil((maxy - miny) / cell_m - 1e-9))
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    x0 = minx + ii.ravel() * cell_m
    y0 = miny + jj.ravel() * cell_m
    boxes = shapely.box(x0, y0, x0 + cell_m, y0 + cell_m)
    free = env.free_geometry
    frac = shapely.area(shapely.intersection(boxes, free)) / (cell_m * cell_m)
    return frac.reshape(nx, ny), (minx, miny)


def _cells_union(mask: np.ndarray, origin_en: tuple[float, float], cell_m: float) -> Any:
    """Union of the cells of ``mask``, merged column by column into runs first."""
    boxes = []
    x_o, y_o = origin_en
    for i in range(mask.shape[0]):
        col = mask[i]
        if not col.any():
            continue
        d = np.diff(np.concatenate(([0], col.astype(np.int8), [0])))
        for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
            boxes.append(
                shapely.box(
                    x_o + i * cell_m, y_o + a * cell_m, x_o + (i + 1) * cell_m, y_o + b * cell_m
                )
            )
    return unary_union(boxes)


def _start_discs(
    keep: np.ndarray, origin_en: tuple[float, float], cell_m: float,
    starts_ne: Sequence[tuple[float, float]], radius_m: float,
) -> list[np.ndarray]:  # fmt: skip
    """Per start, the cells of ``keep`` closer than ``radius_m`` to it (cell squares)."""
    nx, ny = keep.shape
    cx = origin_en[0] + (np.arange(nx) + 0.5) * cell_m
    cy = origin_en[1] + (np.arange(ny) + 0.5) * cell_m
    gx, gy = np.meshgrid(cx, cy, indexing="ij")
    half = cell_m / 2
    masks = []
    taken = np.full(keep.shape, -1, dtype=np.int64)
    for k, (north, east) in enumerate(starts_ne):
        dx = np.maximum(np.abs(gx - east) - half, 0.0)
        dy = np.maximum(np.abs(gy - north) - half, 0.0)
        mask = keep & (np.hypot(dx, dy) < radius_m)
        clash = mask & (taken >= 0)
        if clash.any():
            j = int(taken[clash][0])
            d = math.dist(starts_ne[k], starts_ne[j])
            raise InvalidInputError(
                f"vehicles[{k}].start_ne",
                f"{d:.3g} m from vehicle {j}'s start: with altitude layers the vertical "
                f"take-off and landing need {radius_m:g} m around each start, clear of the "
                "other parts (move the start, use fewer vehicles, or lower separation_m)",
            )
        taken[mask] = k
        masks.append(mask)
    return masks


def partition_environment(
    env: Environment,
    starts_ne: Sequence[tuple[float, float]],
    shares: Sequence[float],
    cell_m: float,
    *,
    min_free_fraction: float = 0.5,
    start_discs_m: float | None = None,
    **darp_options: Any,
) -> EnvironmentPartition:
    """Split ``env``'s free area among vehicles starting at ``starts_ne`` (north_m, east_m).

    ``shares`` are the vehicles' fractions of the area (speed x swath, normalised to sum
    1); ``cell_m`` the grid's cell side in metres; ``darp_options`` go to
    :func:`darp_partition` (``max_iter``, ``tolerance``, ``seed``, ...).
    ``start_discs_m``: every free cell closer than this to a start is fixed to that
    vehicle (DARP's ``fixed``), so no other part comes that close to it; two starts whose
    discs share a cell raise (field ``vehicles[k].start_ne``).
    """
    if not (isinstance(cell_m, int | float) and math.isfinite(cell_m) and cell_m > 0):
        raise InvalidInputError("cell_m", f"must be a finite number > 0, got {cell_m!r}")
    if not (0.0 < min_free_fraction <= 1.0):
        raise InvalidInputError("min_free_fraction", f"must be in (0, 1], got {min_free_fraction}")
    frac, origin = rasterise(env, float(cell_m))
    free = frac >= min_free_fraction - 1e-9
    if free.size > 1_000_000:
        raise InvalidInputError("cell_m", f"{free.size} cells: use a larger cell_m")
    nx, ny = free.shape
    cells: list[tuple[int, int]] = []
    starts: list[tuple[float, float]] = []
    for k, s in enumerate(starts_ne):
        field_name = f"vehicles[{k}].start"
        try:
            north, east = float(s[0]), float(s[1])
        except (TypeError, ValueError, IndexError):
            raise InvalidInputError(field_name, "must be two numbers (north_m, east_m)") from None
        if not env.contains(north, east):
            raise InvalidInputError(
                field_name,
                f"(north_m={north:g}, east_m={east:g}) is outside the area or in an obstacle",
            )
        i = min(nx - 1, int((east - origin[0]) // cell_m))
        j = min(ny - 1, int((north - origin[1]) // cell_m))
        if not free[i, j]:
            raise InvalidInputError(
                field_name,
                f"its cell ({i}, {j}) is less than {min_free_fraction:g} free at cell_m={cell_m:g};"
                " move the start away from the obstacle or use a smaller cell_m",
            )
        cells.append((i, j))
        starts.append((north, east))
    comp, _ = ndimage.label(free, structure=_FOUR)
    keep = np.isin(comp, [comp[c] for c in cells])
    dropped = int(free.sum() - keep.sum())
    if start_discs_m is not None:
        darp_options["fixed"] = _start_discs(keep, origin, float(cell_m), starts, start_discs_m)
    part = darp_partition(keep, cells, shares, **darp_options)

    free_geom = env.free_geometry
    parts: list[Any] = [
        _polygonal(_cells_union(part.labels == k, origin, float(cell_m)).intersection(free_geom))
        for k in range(len(cells))
    ]
    rest = _polygonal(free_geom.difference(unary_union(parts)))
    unassigned = 0.0
    pieces = list(rest.geoms) if isinstance(rest, MultiPolygon) else [rest]
    for piece in pieces:
        if piece.is_empty or piece.area <= 1e-9:
            continue
        shared = [float(piece.boundary.intersection(p).length) for p in parts]
        best = int(np.argmax(shared))
        if shared[best] <= 1e-9:
            unassigned += float(piece.area)
            continue
        parts[best] = _polygonal(unary_union([parts[best], piece]))
    return EnvironmentPartition(
        env=env,
        parts=tuple(parts),
        partition=part,
        cell_m=float(cell_m),
        origin_en=origin,
        starts_ne=tuple(starts),
        start_cells=tuple(cells),
        dropped_cells=dropped,
        unassigned_m2=unassigned,
    )
