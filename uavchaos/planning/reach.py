"""Is a plan's coverage target reachable at all? (a plan that cannot end is refused)

The planner flies in one connected part of the free region, the one nearest the start
(:func:`uavchaos.planning.freespace.build_free_space`). When obstacles (or a narrow
waist of the area) cut the free region in several parts, the cells of the other parts
can never be covered; a stop at a coverage target beyond what the start's part can see,
with no time limit, would then plan for ever. :func:`check_target_reachable` refuses that
plan up front with an :class:`~uavchaos.errors.InvalidInputError` on
``stop.target_coverage``.

The count is an upper bound of what the vehicle can cover, so that nothing that ends is
refused: thesis model, every free cell within half a cell diagonal of the part or of the
approach leg from the start; footprint model, every free cell whose centre is within the
sensing range of them; both with one more cell (or step) of margin. It is computed only
when the free region has more than one part (one shapely ``dwithin`` over the free cells'
centres); otherwise it reads the part count the planner's free space already holds
(``FreeSpace.parts``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, Point

from uavchaos.errors import InvalidInputError


def reachable_cells(planner: Any) -> int:
    """An upper bound of the free cells ``planner`` can cover (see the module doc)."""
    grid = planner.grid
    comp = planner.free_space.geometry
    start = Point(planner.env.start_ne[1], planner.env.start_ne[0])
    flown = comp
    if not comp.covers(start):  # the approach leg from the start into the part
        sx, sy = planner.free_space.start_xy
        flown = comp.union(LineString([(start.x, start.y), (sx, sy)]))
    north, east = grid.cell_centres_ne()
    free = np.asarray(grid.free, dtype=bool)
    north, east = np.asarray(north)[free], np.asarray(east)[free]
    # a margin of one cell (at least one step) for chords between samples that cut a
    # concave corner of the part and for rounding
    margin = max(grid.cell_m, float(planner.free_space.max_step_m))
    if grid.sensor.model == "thesis":
        reach = grid.cell_m * math.sqrt(0.5) + margin
    else:
        reach = grid.sensor.range_m + margin
    hit = shapely.dwithin(shapely.points(east, north), flown, reach)
    return int(np.count_nonzero(hit))


def check_target_reachable(planner: Any) -> None:
    """Raise ``InvalidInputError("stop.target_coverage", ...)`` when ``planner`` stops
    only at a coverage target (no time limit, not a patrol) that the part of the free
    region it flies in cannot reach."""
    stop = planner.stop
    if stop.patrol or stop.max_time_s is not None or stop.target_coverage is None:
        return
    parts = planner.free_space.parts
    if parts < 2:
        return
    grid = planner.grid
    need = stop.target_count(grid.free_total)
    can = reachable_cells(planner)
    if can < need:
        raise InvalidInputError(
            "stop.target_coverage",
            f"{stop.target_coverage:g} is out of reach: the free region has {parts} "
            "separate parts (obstacles or a narrow waist of the area cut it) and the "
            "start's part can cover at most "
            f"{can / grid.free_total:.3f} of the free cells; lower the target, set a time "
            "limit (max_time_s) or start in the larger part",
        )
