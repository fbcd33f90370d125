"""The fleet strategies' registry (issue 12): how the vehicles share the area.

:data:`STRATEGIES` maps a strategy's name (``FleetOptions.strategy``, ``plan
--strategy``) to a :class:`Strategy`: the deconfliction policies it can guarantee and a
``layout`` function giving each vehicle the region it flies, its planner environment,
its vehicle as flown (altitude layer) and whether the vehicles share one coverage map.
The fleet planner does the rest (planners, merge, combined coverage) the same way for
every strategy, and the property tests iterate over this registry: a strategy registered
here is covered by them.

- ``partition``: DARP parts, one per vehicle (docs/fleet.md "The fleet planner");
  deconfliction ``layers`` or ``horizontal``.
- ``shared``: every vehicle flies the whole free region, minus a disc of
  ``separation_m`` around every other vehicle's start (so that take-off and landing, which
  cross the other layers, are always clear); one shared coverage map and the goal rule
  of :mod:`uavchaos.planning.fleet.shared`. Deconfliction ``layers`` only: two chaotic
  paths over one region come arbitrarily close, so ``horizontal`` has no guarantee to
  give and is refused (``deconfliction.policy``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import Environment
from uavchaos.planning.fleet.deconfliction import (
    _QUAD_SEGS,
    check_layer_starts,
    layer_altitudes_m,
    layer_starts_ok,
    shrink_parts,
)
from uavchaos.planning.fleet.deconfliction import _outer_radius_m as outer_radius_m
from uavchaos.planning.fleet.partition import EnvironmentPartition, partition_environment
from uavchaos.planning.options import FLEET_STRATEGIES
from uavchaos.planning.types import Vehicle

__all__ = ["STRATEGIES", "Layout", "Strategy", "strategy"]


@dataclass(frozen=True)
class Layout:
    """What a strategy gives each vehicle ``k``."""

    #: the region vehicle k flies (every planned position is in it)
    parts: tuple[Any, ...]
    #: vehicle k's single-vehicle planner environment (its region, obstacles, start)
    envs: tuple[Environment, ...]
    #: vehicle k as flown (``layers``: its layer's altitude)
    vehicles_flown: tuple[Vehicle, ...]
    #: the DARP partition (``partition`` only)
    partition: EnvironmentPartition | None = None
    #: the vehicles read one coverage map and the goal rule (``shared``)
    shared_map: bool = False


@dataclass(frozen=True)
class Strategy:
    name: str
    #: the deconfliction policies this strategy can guarantee (others are refused)
    policies: tuple[str, ...]
    #: ``(fleet, darp_options) -> Layout``; ``fleet`` has ``env``, ``vehicles``,
    #: ``config``, ``shares``, ``partition_cell_m`` and ``deconfliction`` set
    layout: Callable[[Any, Mapping[str, Any]], Layout]


STRATEGIES: dict[str, Strategy] = {}


def strategy(name: str, policies: Sequence[str]) -> Callable[[Callable], Callable]:
    """Register a layout function as the strategy ``name`` (a name of
    ``options.FLEET_STRATEGIES``, the one declaration of the option)."""
    if name not in FLEET_STRATEGIES:
        raise ValueError(f"strategy {name!r} is not declared in options.FLEET_STRATEGIES")

    def deco(fn: Callable[[Any, Mapping[str, Any]], Layout]) -> Callable:
        STRATEGIES[name] = Strategy(name, tuple(policies), fn)
        return fn

    return deco


def _layered(fleet: Any) -> tuple[Vehicle, ...]:
    """Each vehicle at its layer, ``vehicles[0].altitude_m + k * vertical_separation_m``."""
    specs = fleet.vehicles
    alts_m = layer_altitudes_m(
        specs[0].vehicle.altitude_m, len(specs), fleet.deconfliction.vertical_separation_m
    )
    out: list[Vehicle] = []
    for k, (s, a) in enumerate(zip(specs, alts_m, strict=True)):
        try:
            out.append(dataclasses.replace(s.vehicle, altitude_m=a))
        except InvalidInputError as exc:
            raise InvalidInputError(
                f"vehicles[{k}].altitude_m",
                f"its layer, {a:g} m (vehicles[0].altitude_m + {k} x "
                f"vertical_separation_m): {exc.reason}",
            ) from None
    return tuple(out)


def _lane_env(env: Environment, region: Any, obstacles: Sequence[Polygon], start, k: int):
    try:
        return Environment(region, tuple(obstacles), start, name=f"{env.name}#v{k}")
    except InvalidInputError as exc:
        raise InvalidInputError(f"vehicles[{k}].start_ne", exc.reason) from None


@strategy("partition", ("layers", "horizontal"))
def _partition(fleet: Any, darp_options: Mapping[str, Any]) -> Layout:
    env, specs, dc = fleet.env, fleet.vehicles, fleet.deconfliction
    options = dict(darp_options)
    options.setdefault("seed", fleet.config.seed)
    options.setdefault("repair", True)
    starts_ne = [s.start_ne for s in specs]
    partition = partition_environment(
        env, starts_ne, fleet.shares, fleet.partition_cell_m, **options
    )
    if dc.policy == "layers" and not layer_starts_ok(partition.parts, starts_ne, dc.separation_m):
        # a part came within the separation of another vehicle's start: DARP again, with a
        # disc of that radius around every start fixed to its vehicle (docs/fleet.md);
        # starts too close for the discs get the rule's own error (below)
        try:
            partition = partition_environment(
                env, starts_ne, fleet.shares, fleet.partition_cell_m,
                start_discs_m=dc.separation_m, **options,
            )  # fmt: skip
        except InvalidInputError:
            check_layer_starts(partition.parts, starts_ne, dc.separation_m)
            raise
    raw_parts = partition.parts
    for k in range(len(specs)):
        partition.vehicle_environment(k)  # a single polygon, or raise
    if dc.policy == "layers":
        check_layer_starts(raw_parts, starts_ne, dc.separation_m)
        flown = _layered(fleet)
        parts = tuple(raw_parts)
    else:
        flown = tuple(s.vehicle for s in specs)
        parts = tuple(shrink_parts(raw_parts, starts_ne, dc.separation_m))
    envs = []
    for k, s in enumerate(specs):
        obstacles = [o for o in env.obstacles if o.intersects(parts[k])]
        envs.append(_lane_env(env, parts[k], obstacles, s.start_ne, k))
    return Layout(parts, tuple(envs), flown, partition=partition)


def start_disc(start_ne: tuple[float, float], separation_m: float) -> Polygon:
    """The polygon holding every point closer than ``separation_m`` to the start."""
    return Point(start_ne[1], start_ne[0]).buffer(outer_radius_m(separation_m), _QUAD_SEGS)


@strategy("shared", ("layers",))
def _shared(fleet: Any, darp_options: Mapping[str, Any]) -> Layout:
    env, specs, dc = fleet.env, fleet.vehicles, fleet.deconfliction
    if darp_options:
        name = sorted(darp_options)[0]
        raise InvalidInputError(
            name, "is a DARP option; the shared strategy has no partition (strategy=partition)"
        )
    starts_ne = [s.start_ne for s in specs]
    for k, a in enumerate(starts_ne):
        for j in range(k):
            d_m = float(Point(a[1], a[0]).distance(Point(starts_ne[j][1], starts_ne[j][0])))
            if d_m < dc.separation_m:
                raise InvalidInputError(
                    f"vehicles[{k}].start_ne",
                    f"{d_m:.3g} m from vehicle {j}'s start: the shared strategy keeps every "
                    f"other vehicle {dc.separation_m:g} m from a start (vertical take-off and "
                    "landing through the layers), so the starts need that much between them",
                )
    discs = [start_disc(s, dc.separation_m) for s in starts_ne]
    envs: list[Environment] = []
    parts: list[Any] = []
    for k, s in enumerate(specs):
        # the discs are cut out of the area, not added as obstacles: the techniques read
        # env.obstacles (zoning's "auto" policy), which stay the environment's own
        others = unary_union([d for j, d in enumerate(discs) if j != k])
        region = env.area.difference(others) if not others.is_empty else env.area
        start = Point(s.start_ne[1], s.start_ne[0])
        pieces = [g for g in getattr(region, "geoms", [region]) if isinstance(g, Polygon)]
        # a disc may cut a sliver off a corner: the vehicle flies the piece of its start
        region = next((g for g in pieces if g.covers(start)), None)
        if region is None:
            raise InvalidInputError(
                f"vehicles[{k}].start_ne", "inside another vehicle's start disc (separation_m)"
            )
        lane = _lane_env(env, region, env.obstacles, s.start_ne, k)
        envs.append(lane)
        parts.append(lane.free_geometry)
    return Layout(tuple(parts), tuple(envs), _layered(fleet), shared_map=True)
