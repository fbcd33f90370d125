"""Deconfliction of a fleet's planned trajectories (issue 12, docs/fleet.md).

Two policies, :class:`Deconfliction`:

- ``"layers"`` (the default, no coverage lost): vehicle ``k`` cruises at
  ``altitude_m + k * vertical_separation_m`` (``altitude_m`` of vehicle 0), so any two
  vehicles at cruise are at least ``vertical_separation_m`` apart vertically. Take-off and
  landing are vertical at each vehicle's start and pass through the other layers, so every
  start must be at least ``separation_m`` horizontally from every other vehicle's part
  (and so from its start): :func:`check_layer_starts` raises otherwise.
- ``"horizontal"``: one altitude; part ``k`` loses a strip of ``separation_m`` along its
  borders with the lower-indexed parts, ``A'_k = A_k - buffer(A_0 | ... | A_{k-1},
  separation_m)`` (:func:`shrink_parts`), so any point of ``A'_k`` is at least
  ``separation_m`` from any point of ``A'_j``. Each vehicle flies inside its shrunk part
  (the piece holding its start); a start outside it raises.

Both rely on the single-vehicle planner keeping every planned position inside its own
part (take-off, transit and landing included), which it does for both vehicle models.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.ops import unary_union

from uavchaos.errors import InvalidInputError

__all__ = [
    "DEFAULT_SEPARATION_M",
    "DEFAULT_VERTICAL_SEPARATION_M",
    "POLICIES",
    "Deconfliction",
    "DeconflictionPolicy",
    "check_layer_starts",
    "layer_altitudes_m",
    "shrink_parts",
]

DeconflictionPolicy = Literal["layers", "horizontal"]
POLICIES: tuple[str, ...] = ("layers", "horizontal")
DEFAULT_SEPARATION_M = 5.0
DEFAULT_VERTICAL_SEPARATION_M = 5.0


def _positive(value: object, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidInputError(field, f"must be a number of metres, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise InvalidInputError(field, f"must be finite and > 0 m, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Deconfliction:
    """The fleet's separation policy: ``"layers"`` or ``"horizontal"`` (module docstring).

    ``separation_m``: the horizontal separation (both policies: ``layers`` needs it around
    the starts); ``vertical_separation_m``: the spacing of the altitude layers.
    """

    policy: DeconflictionPolicy = "layers"
    separation_m: float = DEFAULT_SEPARATION_M
    vertical_separation_m: float = DEFAULT_VERTICAL_SEPARATION_M

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise InvalidInputError(
                "deconfliction.policy", f"must be one of {', '.join(POLICIES)}, got {self.policy!r}"
            )
        object.__setattr__(
            self, "separation_m", _positive(self.separation_m, "deconfliction.separation_m")
        )
        object.__setattr__(
            self,
            "vertical_separation_m",
            _positive(self.vertical_separation_m, "deconfliction.vertical_separation_m"),
        )


def layer_altitudes_m(
    base_altitude_m: float, count: int, vertical_separation_m: float
) -> list[float]:
    """Cruise altitude of each of ``count`` vehicles: ``base + k * vertical_separation_m``."""
    return [float(base_altitude_m) + k * float(vertical_separation_m) for k in range(count)]


def _ne_point(start_ne: tuple[float, float]) -> Point:
    return Point(start_ne[1], start_ne[0])  # x = east_m, y = north_m


def layer_starts_ok(
    parts: Sequence[Any], starts_ne: Sequence[tuple[float, float]], separation_m: float
) -> bool:
    """Whether :func:`check_layer_starts` would pass."""
    try:
        check_layer_starts(parts, starts_ne, separation_m)
    except InvalidInputError:
        return False
    return True


def check_layer_starts(
    parts: Sequence[Any], starts_ne: Sequence[tuple[float, float]], separation_m: float
) -> None:
    """Raise ``InvalidInputError`` (``vehicles[k].start_ne``) when a start is closer than
    ``separation_m`` horizontally to another vehicle's part or start."""
    for k, start in enumerate(starts_ne):
        p = _ne_point(start)
        for j, part in enumerate(parts):
            if j == k:
                continue
            d_part_m = float(p.distance(part)) if not part.is_empty else math.inf
            d_start_m = float(p.distance(_ne_point(starts_ne[j])))
            d_m = min(d_part_m, d_start_m)
            if d_m < separation_m - 1e-9:
                raise InvalidInputError(
                    f"vehicles[{k}].start_ne",
                    f"{d_m:.3g} m from vehicle {j}'s part or start: with altitude layers "
                    f"the vertical take-off and landing need {separation_m:g} m horizontally "
                    "(move the start, or lower separation_m)",
                )


_QUAD_SEGS = 16


def _outer_radius_m(separation_m: float) -> float:
    """The buffer radius whose polygonal circle (``_QUAD_SEGS`` chords a quarter, inside
    the true circle) still holds every point closer than ``separation_m``."""
    return float(separation_m) / math.cos(math.pi / (4 * _QUAD_SEGS)) + 1e-9


def _piece_with(geom: Any, point: Point) -> Polygon | None:
    """The polygon of ``geom`` that holds ``point`` (None when none does)."""
    polys = geom.geoms if isinstance(geom, MultiPolygon) else [geom]
    for g in polys:
        if isinstance(g, Polygon) and not g.is_empty and g.covers(point):
            return g
    return None


def shrink_parts(
    parts: Sequence[Any], starts_ne: Sequence[tuple[float, float]], separation_m: float
) -> list[Polygon]:
    """The ``horizontal`` policy's parts: ``A'_k = A_k - buffer(A_0 | ... | A_{k-1},
    separation_m)``, the piece of it holding vehicle ``k``'s start. Raises
    ``InvalidInputError`` (``vehicles[k].start_ne``) when the start is in the strip."""
    out: list[Polygon] = []
    for k, (part, start) in enumerate(zip(parts, starts_ne, strict=True)):
        if k == 0:
            shrunk = part
        else:
            lower = unary_union(list(parts[:k])).buffer(_outer_radius_m(separation_m), _QUAD_SEGS)
            shrunk = part.difference(lower)
        piece = _piece_with(shrunk, _ne_point(start))
        if piece is None:
            raise InvalidInputError(
                f"vehicles[{k}].start_ne",
                f"within {separation_m:g} m of a lower-indexed vehicle's part: the "
                "horizontal policy removes that strip from this vehicle's part (move the "
                "start inward, or lower separation_m)",
            )
        out.append(piece)
    return out
