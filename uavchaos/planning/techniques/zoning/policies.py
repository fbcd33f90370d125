"""Zone ranking policies: the priority list ``l_zone`` of a transit (best first).

:data:`POLICIES` is the registry (name -> ranking function); the option ``zone_policy``
accepts exactly its names, and the safety tests iterate over it, so a policy registered
here is an option and is tested. The thesis' policies are ``density`` and ``distance``
(``auto`` picks one); ``free-centroid`` and ``frontier`` are ours (docs/hybrid.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import shapely

from uavchaos.errors import InvalidInputError
from uavchaos.planning.freespace import segment_is_free
from uavchaos.planning.techniques.contract import PlannerView
from uavchaos.planning.techniques.zoning.frontier import label_uncovered, rank_regions
from uavchaos.planning.techniques.zoning.zones import Candidate, Zones

#: ``(planner, zones, skip_current, full_density, frontier options) -> ranked list``
Policy = Callable[[PlannerView, Zones, bool, float, "dict[str, Any] | None"], Sequence[Candidate]]

POLICIES: dict[str, Policy] = {}


def policy(name: str) -> Callable[[Policy], Policy]:
    """Register a ranking policy under ``name``."""

    def deco(fn: Policy) -> Policy:
        POLICIES[name] = fn
        return fn

    return deco


def rank_zones(
    planner: PlannerView,
    zones: Zones,
    policy: str,
    skip_current: bool = True,
    full_density: float = 1.0,
    frontier: dict[str, Any] | None = None,
) -> Sequence[Candidate]:
    """The priority list ``l_zone`` (best first) for the robot's current position."""
    try:
        rank = POLICIES[policy]
    except KeyError:
        raise InvalidInputError("planner.extra.zone_policy", f"unknown policy {policy!r}") from None
    return rank(planner, zones, skip_current, full_density, frontier)


@policy("auto")
def _auto(planner: PlannerView, zones: Zones, skip: bool, full: float,
          frontier: dict[str, Any] | None) -> Sequence[Candidate]:  # fmt: skip
    """The thesis: ``density`` without obstacles, ``distance`` with obstacles."""
    name = "distance" if planner.env.obstacles else "density"
    return POLICIES[name](planner, zones, skip, full, frontier)


def _candidates(
    planner: PlannerView, zones: Zones, skip_current: bool, full_density: float, centroid: bool
) -> list[Candidate]:
    """Every zone that may be a destination, with its goal: the zone's midpoint (never a
    midpoint outside the free region) or, with ``centroid``, its uncovered free cell
    nearest the centroid of its uncovered cells."""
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
        if centroid:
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
    return out


@policy("density")
def _density(planner: PlannerView, zones: Zones, skip: bool, full: float,
             frontier: dict[str, Any] | None) -> Sequence[Candidate]:  # fmt: skip
    """The least covered zone first, ties by distance."""
    out = _candidates(planner, zones, skip, full, centroid=False)
    out.sort(key=lambda c: (round(c.density, 9), c.distance_m))
    return out


@policy("distance")
def _distance(planner: PlannerView, zones: Zones, skip: bool, full: float,
              frontier: dict[str, Any] | None) -> Sequence[Candidate]:  # fmt: skip
    """The nearest zone first, ties by density."""
    out = _candidates(planner, zones, skip, full, centroid=False)
    out.sort(key=lambda c: (c.distance_m, c.density))
    return out


@policy("free-centroid")
def _free_centroid(planner: PlannerView, zones: Zones, skip: bool, full: float,
                   frontier: dict[str, Any] | None) -> Sequence[Candidate]:  # fmt: skip
    """Ours: by density, aiming at a free cell near the zone's uncovered centroid; zones
    whose goal is in straight sight first."""
    out = _candidates(planner, zones, skip, full, centroid=True)
    x, y = float(planner.pos[0]), float(planner.pos[1])
    for c in out:
        c.visible = segment_is_free(planner.free_space, x, y, *c.goal_xy)
    out.sort(key=lambda c: (not c.visible, round(c.density, 9), c.distance_m))
    return out


@policy("frontier")
def _frontier(planner: PlannerView, zones: Zones, skip: bool, full: float,
              frontier: dict[str, Any] | None) -> Sequence[Candidate]:  # fmt: skip
    """Ours: regions of uncovered cells (:func:`rank_regions`), not zones; with
    ``relabel`` > 1 the labelling is reused for that many legs (``label_cache``)."""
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
