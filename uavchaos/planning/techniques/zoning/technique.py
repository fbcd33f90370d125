"""The map-zoning techniques: ``zoning`` (thesis Sec. 4.2), ``frontier`` and ``chase``
(ours), each with its option model (the keys it reads from ``PlannerConfig.extra``)."""

from __future__ import annotations

import copy
from collections.abc import Generator, Iterator
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
import shapely
from pydantic import Field

from uavchaos.planning.options import (
    Bool,
    Choice,
    Float,
    Int,
    TechniqueOptions,
    option,
    with_defaults,
)
from uavchaos.planning.techniques import register
from uavchaos.planning.techniques.contract import PlannerView
from uavchaos.planning.techniques.transit import MapWalker, fly, make_walker, plan_transit
from uavchaos.planning.techniques.zoning.criterion import (
    VISIT_COUNTS,
    criterion_holds,
    visited_cells,
)
from uavchaos.planning.techniques.zoning.frontier import auto_window_m
from uavchaos.planning.techniques.zoning.policies import POLICIES, rank_zones
from uavchaos.planning.techniques.zoning.zones import Zones
from uavchaos.planning.types import SampleBlock


class ZoningOptions(TechniqueOptions):
    """Options of ``zoning`` (and, with other defaults, ``frontier`` and ``chase``)."""

    #: a fleet's scaled windows: the square root. After each transit (or chain) the flow
    #: covers again, and a short window makes eq. 4.1 send the vehicle from zone to zone
    #: without covering (docs/fleet.md, "the window exponent")
    fleet_window_exponent: ClassVar[float | None] = 0.5

    hit_threshold_step: Int = option(
        10, ge=0, le=100_000, doc="th grows by this when every zone failed (Sec. 5.2.2)"
    )
    hit_rounds: Int = option(3, ge=1, le=100, doc="rounds over the zone list, then resume")
    zone_policy: Choice(*POLICIES) = option("auto", doc="zone ranking policy")
    visit_count: Choice(*VISIT_COUNTS) = option(
        "auto",
        doc="eq. 4.1 denominator: distinct cells the path passed through, every entry into "
        "a cell, or (seen) the distinct cells the sensor saw along the path; auto: "
        "distinct for the thesis coverage model, seen for a footprint (wider than a "
        "cell, it sees more cells than the path enters)",
    )
    zone_skip_current: Bool = option(True, doc="never choose the zone the robot is in")
    zone_full_density: Float = option(
        1.0, gt=0, le=1, doc="zones covered to this fraction are left out"
    )
    transit_sign: Choice("toward", 1, -1) = option(
        "toward", doc="sign of the transit line's pi/2 term: toward the goal, +1 or -1"
    )
    transit_step_m: Literal["auto"] | Annotated[Float, Field(gt=0, le=1e4)] = option(
        "auto", unit="m",
        accepts='"auto" or a number of metres in (0, 10000]',
        doc="step of the transit line: auto (v dt; a multicopter max(v dt, v^2/a)) or metres",
    )  # fmt: skip
    frontier_chain: Int = option(1, ge=1, le=100_000, doc="transit legs chained per leave")
    frontier_goal: Choice("deepest", "nearest") = option(
        "deepest", doc="aim at a region's deepest cell or its cell nearest the robot"
    )
    frontier_min_m: Float = option(
        3.0, ge=0, le=1e5, unit="m", doc="nearest goal: at least this far from the robot"
    )
    frontier_size_power: Float = option(
        0.5, ge=-10, le=10, doc="region score = distance / size ** this"
    )
    frontier_min_cells: Int = option(
        4, ge=1, le=10**9, unit="cells", doc="smaller regions only when no larger is left"
    )
    frontier_relabel: Int = option(
        1, ge=1, le=10**6, doc="reuse the region labelling for this many legs"
    )
    frontier_window_m: Literal["auto", "none"] | None | Annotated[Float, Field(gt=0)] = option(
        "auto", unit="m",
        accepts='"auto", "none" (or null) or a number of metres > 0',
        doc="region search window: auto (AUTO_WINDOW_CELLS on large maps), none (whole "
        "map) or a half-width in metres",
    )  # fmt: skip


#: ``frontier``: the options of zoning, ranked by regions by default
FrontierOptions = with_defaults(ZoningOptions, "FrontierOptions", __name__, zone_policy="frontier")
#: ``chase``: a frontier chain of 30 legs to the nearest uncovered cell at least 2 m away
ChaseOptions = with_defaults(
    FrontierOptions, "ChaseOptions", __name__,
    frontier_chain=30, frontier_goal="nearest", frontier_min_m=2.0,
)  # fmt: skip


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


class MapZoning:
    """Eq. 4.1 after every block; chaotic transit to the best zone when it fails."""

    name = "zoning"
    #: the option model (the keys of ``PlannerConfig.extra`` this technique reads)
    options_model: type[ZoningOptions] = ZoningOptions

    def __init__(self, config: Any) -> None:
        o = self.options_model.from_extra(config.extra)
        self.c = float(config.c)
        self.zones_shape = tuple(config.zones)
        self.th0 = int(config.hit_threshold)
        self.th_step = o.hit_threshold_step
        self.rounds = o.hit_rounds
        self.policy = o.zone_policy
        self.visit_count = o.visit_count
        self.skip_current = o.zone_skip_current
        self.full_density = o.zone_full_density
        self.transit_sign = o.transit_sign
        self.map_name = config.transit or "logistic"
        self.transit_step = o.transit_step_m
        self.seed = config.seed
        self.chain = o.frontier_chain
        window = o.frontier_window_m
        self.frontier = {
            "goal": o.frontier_goal,
            "min_goal_m": o.frontier_min_m,
            "size_power": o.frontier_size_power,
            "min_cells": o.frontier_min_cells,
            "relabel": o.frontier_relabel,
            "window_m": None if window is None or window == "none" else window,
            "label_cache": {},
        }
        self._zones: Zones | None = None
        self._walker: MapWalker | None = None
        self._count_before: int | None = None
        self._external_before = 0  # planner.external_cells then (a fleet's shared map)
        self.transits = 0
        self.dropped_zones = 0
        self.goals: list[tuple[float, float]] = []

    def on_start(self, planner: PlannerView) -> None:
        self._count_before = planner.grid.covered_count
        self._external_before = planner.external_cells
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

    def _build_static(self, planner: PlannerView) -> None:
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

    def wants_transit(self, planner: PlannerView, block: SampleBlock) -> bool:
        grid = planner.grid
        count = grid.covered_count
        before = self._count_before if self._count_before is not None else count
        total = grid.free_total
        visited = visited_cells(grid, block, self.visit_count)
        # the window's new cells are this vehicle's: a fleet's shared map may have added
        # others' cells to the grid meanwhile (external_cells; always 0 for one vehicle)
        new = count - before - (planner.external_cells - self._external_before)
        return not criterion_holds(new, visited, total - before, total, self.c)

    def after_block(self, planner: PlannerView, block: SampleBlock) -> Iterator[SampleBlock]:
        if self._walker is None:  # never started (a planner without on_start calls)
            self.on_start(planner)
        elif self._zones is None:  # unpickled: rebuild the static parts
            self._build_static(planner)
        if block.phase == "flow" and self.wants_transit(planner, block):
            for _ in range(self.chain):
                reached = yield from self.transit(planner)
                if not reached or planner.stopped():
                    break
        self._count_before = planner.grid.covered_count
        self._external_before = planner.external_cells

    def transit(self, planner: PlannerView) -> Generator[SampleBlock, None, bool]:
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
            gate = planner.goal_gate  # a fleet's goal rule (None: one vehicle)
            if gate is not None:
                ranked = gate.order(planner, ranked)
            if not ranked:
                return False
            for cand in ranked:
                start = (float(planner.pos[0]), float(planner.pos[1]))
                leg = plan_transit(planner.free_space, self._walker, start, cand.goal_xy, th)
                if gate is not None:
                    gate.heading(
                        planner,
                        cand.goal_xy if leg.reached else None,
                        leg_eta_s(planner, start, leg),
                    )
                yield from fly(planner, leg.xs, leg.ys, max_step_m=self._fly_step)
                if planner.stopped():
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


def leg_eta_s(planner: PlannerView, start_xy: tuple[float, float], leg: Any) -> float:
    """When the vehicle ends a transit leg flown from ``start_xy`` (path length / speed)."""
    xs = np.concatenate(([start_xy[0]], leg.xs))
    ys = np.concatenate(([start_xy[1]], leg.ys))
    length_m = float(np.hypot(np.diff(xs), np.diff(ys)).sum())
    return planner.t_s + length_m / float(planner.vehicle.speed_mps)


@register("zoning", ZoningOptions)
def _make(config: Any) -> MapZoning:
    return MapZoning(config)


class FrontierZoning(MapZoning):
    """Ours: map zoning whose transit aims at the nearest large uncovered region."""

    name = "frontier"
    options_model = FrontierOptions


@register("frontier", FrontierOptions)
def _make_frontier(config: Any) -> FrontierZoning:
    return FrontierZoning(config)


class FrontierChase(MapZoning):
    """Ours: the frontier transit chained ``frontier_chain`` times (default 30) towards
    the nearest uncovered cell at least ``frontier_min_m`` (2 m) away, so that late in
    the mission the chaotic map lines do most of the covering."""

    name = "chase"
    options_model = ChaseOptions


@register("chase", ChaseOptions)
def _make_chase(config: Any) -> FrontierChase:
    return FrontierChase(config)
