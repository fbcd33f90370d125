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

Decisions where the thesis is open (each one an option of :class:`ZoningOptions`, a key
of ``PlannerConfig.extra``, documented in docs/hybrid.md):

- ``visit_count`` = ``"distinct"``: "new + revisited cells in the window" is the
  number of distinct free cells the window's path passed through; ``"entries"`` counts
  every entry into a cell (a cell entered three times counts three times); ``"seen"``
  (ours) the distinct free cells the sensor saw along the path; ``"auto"`` (default):
  distinct for the thesis' coverage model, seen for a footprint sensor (docs/hybrid.md).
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

The package: :mod:`.criterion` (eq. 4.1), :mod:`.zones` (zones and candidates),
:mod:`.policies` (the ranking policies, registry :data:`POLICIES`), :mod:`.frontier`
(the region ranking, the reference, and its search window) with its compiled kernel
:mod:`.frontier_kernel`, and :mod:`.technique` (the techniques ``zoning``, ``frontier``
and ``chase`` with their option models).
"""

from uavchaos.planning.techniques.zoning.criterion import (
    VISIT_COUNTS,
    criterion_holds,
    visited_cells,
)
from uavchaos.planning.techniques.zoning.frontier import (
    AUTO_WINDOW_CELLS,
    RankedRegions,
    auto_window_m,
    label_uncovered,
    rank_regions,
)
from uavchaos.planning.techniques.zoning.frontier_kernel import nearest_regions
from uavchaos.planning.techniques.zoning.policies import POLICIES, Policy, policy, rank_zones
from uavchaos.planning.techniques.zoning.technique import (
    ChaseOptions,
    FrontierChase,
    FrontierOptions,
    FrontierZoning,
    MapZoning,
    ZoningOptions,
    transit_step_m,
)
from uavchaos.planning.techniques.zoning.zones import Candidate, Zones

__all__ = [
    "AUTO_WINDOW_CELLS",
    "POLICIES",
    "VISIT_COUNTS",
    "Candidate",
    "ChaseOptions",
    "FrontierChase",
    "FrontierOptions",
    "FrontierZoning",
    "MapZoning",
    "Policy",
    "RankedRegions",
    "ZoningOptions",
    "Zones",
    "auto_window_m",
    "criterion_holds",
    "label_uncovered",
    "nearest_regions",
    "policy",
    "rank_regions",
    "rank_zones",
    "transit_step_m",
    "visited_cells",
]
