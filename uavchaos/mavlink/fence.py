"""The geofence the streamer enforces on the vehicle's reported state (pure, no I/O).

A :class:`Fence` is the survey area and its obstacles in the plan's local NED frame
(shapely geometry with x = ``east_m``, y = ``north_m``, as in
:class:`~uavchaos.planning.environment.Environment`). It answers two questions:

- :meth:`Fence.excursion_m`: how far a point is outside the free part (outside the area
  or inside an obstacle); 0 inside.
- :meth:`Fence.predict`: where the vehicle would stop if it braked now, and whether that
  stop - or the straight segment to it - leaves the fence region shrunk by ``margin_m``
  (the area eroded by it, the obstacles inflated by it; from inside that margin strip,
  leaving the fence itself). The stopping point is
  ``p + stopping_distance_m(|v|, a, j) * v / |v|`` (horizontal), with
  :func:`uavchaos.planning.dynamics.stopping_distance_m`, the function the multicopter
  planner keeps inside its free region, so planner and fence agree on "can stop in time".

The margin (ArduPilot's FENCE_MARGIN, 2 m by default, is the anchor) must be smaller
than the plan's own edge offsets: the planner flies to within ``boundary_offset_m``
(0.5 m) of the area edge and ``obstacle_clearance_m`` (0.5 m) of obstacles, and keeps the
stopping point there, so a 2 m margin would trip on every nominal plan. ``margin_m=None``
in :meth:`Fence.from_environment` means half the smaller of the two (0.25 m by default).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from uavchaos.errors import InvalidInputError
from uavchaos.planning.dynamics import stopping_distance_m

#: the configured reaction to a predicted or actual breach (PX4 GF_ACTION 2 Hold / 3
#: Return / 5 Land; ArduPilot FENCE_ACTION RTL / Land / Brake)
FENCE_ACTIONS: tuple[str, ...] = ("hold", "rtl", "land")
#: ArduPilot's FENCE_MARGIN default (libraries/AC_Fence): the anchor of ``margin_m``
ARDUPILOT_FENCE_MARGIN_M = 2.0


class StopPrediction(NamedTuple):
    """Where the vehicle stops if it brakes now, and whether that leaves the fence."""

    stop_north_m: float
    stop_east_m: float
    stopping_distance_m: float
    breach: bool  # the stop, or the segment to it, leaves the shrunk fence region


@dataclass(frozen=True)
class Fence:
    """Area and obstacle polygons (x = east_m, y = north_m) plus the breach margin."""

    area: Polygon
    obstacles: tuple[Polygon, ...] = ()
    margin_m: float = 0.0
    _obstacles_union: Any = field(default=None, repr=False, compare=False)
    _inner: Any = field(default=None, repr=False, compare=False)
    _free: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        m = float(self.margin_m)
        if not (math.isfinite(m) and m >= 0.0):
            raise InvalidInputError("fence_margin_m", f"must be a finite number >= 0, got {m!r}")
        if not isinstance(self.area, Polygon) or self.area.is_empty or self.area.area <= 0:
            raise InvalidInputError("fence", "the area must be a non-empty polygon")
        object.__setattr__(self, "margin_m", m)
        obs = tuple(self.obstacles)
        object.__setattr__(self, "obstacles", obs)
        union = unary_union(obs) if obs else None
        free: Any = self.area.difference(union) if union is not None else self.area
        inner: Any = self.area.buffer(-m, join_style="mitre") if m > 0 else self.area
        if union is not None:
            grown = union.buffer(m, join_style="mitre", mitre_limit=2.0) if m > 0 else union
            inner = inner.difference(grown)
        if inner.is_empty:
            raise InvalidInputError(
                "fence_margin_m", f"{m:g} m leaves no room inside the area and obstacles"
            )
        shapely.prepare(self.area)
        if union is not None:
            shapely.prepare(union)
        shapely.prepare(inner)
        shapely.prepare(free)
        object.__setattr__(self, "_free", free)
        object.__setattr__(self, "_obstacles_union", union)
        object.__setattr__(self, "_inner", inner)

    @classmethod
    def from_environment(
        cls,
        env: Any,
        margin_m: float | None = None,
        *,
        boundary_offset_m: float = 0.5,
        obstacle_clearance_m: float = 0.5,
    ) -> Fence:
        """The fence of an :class:`~uavchaos.planning.environment.Environment` for a plan
        made with these edge offsets. ``margin_m=None``: half the smaller offset (the
        obstacle clearance counts only when there are obstacles); an explicit margin must
        be smaller than it (0 is always allowed), else :class:`InvalidInputError` naming
        ``fence_margin_m``."""
        edge = float(boundary_offset_m)
        if env.obstacles:
            edge = min(edge, float(obstacle_clearance_m))
        if margin_m is None:
            margin = 0.5 * edge
        else:
            margin = float(margin_m)
            if not (math.isfinite(margin) and margin >= 0.0):
                raise InvalidInputError(
                    "fence_margin_m", f"must be a finite number >= 0, got {margin_m!r}"
                )
            if margin > 0.0 and margin >= edge:
                raise InvalidInputError(
                    "fence_margin_m",
                    f"{margin:g} m is not smaller than the plan's edge offset {edge:g} m "
                    "(boundary_offset_m / obstacle_clearance_m): the fence would trip on "
                    "the plan itself; default: half of it",
                )
        return cls(env.area, tuple(env.obstacles), margin)

    # ------------------------------------------------------------------ queries
    def contains(self, north_m: float, east_m: float) -> bool:
        """Inside the area (edge included) and outside every obstacle (the raw fence)."""
        return self.excursion_m(north_m, east_m) == 0.0

    def excursion_m(self, north_m: float, east_m: float) -> float:
        """Distance outside the free part: outside the area, or depth inside an obstacle;
        0 in the free part (edges count as inside). ``inf`` for a non-finite point."""
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            return math.inf
        out = 0.0
        if not shapely.intersects_xy(self.area, east_m, north_m):
            out = float(self.area.distance(Point(east_m, north_m)))
        union = self._obstacles_union
        if union is not None and shapely.intersects_xy(union, east_m, north_m):
            depth = float(union.boundary.distance(Point(east_m, north_m)))
            out = max(out, depth)
        return out

    def covers(self, geometry: Any, *, shrunk: bool = True) -> bool:
        """Whether a shapely geometry (x = east_m, y = north_m) lies in the fence region
        shrunk by ``margin_m`` (``shrunk=False``: in the fence itself)."""
        return bool((self._inner if shrunk else self._free).covers(geometry))

    def inside_margin(self, north_m: float, east_m: float) -> bool:
        """Inside the fence region shrunk by ``margin_m``."""
        return bool(shapely.intersects_xy(self._inner, east_m, north_m))

    def predict(
        self,
        north_m: float,
        east_m: float,
        vn_mps: float,
        ve_mps: float,
        max_accel_mps2: float,
        max_jerk_mps3: float | None = None,
    ) -> StopPrediction:
        """The straight-line stop from this horizontal state and whether it breaches.

        From inside the shrunk region, a breach is a stop (or way there) leaving it. From
        inside the margin strip itself (a plan may start on the area's edge; a tracking
        error may carry the vehicle into the strip) the margin is already used up, so
        only leaving the fence itself counts; outside the fence it is always a breach."""
        speed = math.hypot(vn_mps, ve_mps)
        if not all(math.isfinite(v) for v in (north_m, east_m, speed)):
            return StopPrediction(north_m, east_m, math.inf, True)
        dist = stopping_distance_m(speed, max_accel_mps2, max_jerk_mps3)
        region = self._inner if self.inside_margin(north_m, east_m) else self._free
        if speed == 0.0 or dist < 1e-9:  # stops where it is (to within 1 nm)
            inside = bool(shapely.intersects_xy(region, east_m, north_m))
            return StopPrediction(north_m, east_m, dist, not inside)
        sn, se = north_m + dist * vn_mps / speed, east_m + dist * ve_mps / speed
        seg = LineString([(east_m, north_m), (se, sn)])
        return StopPrediction(sn, se, dist, not bool(region.covers(seg)))
