"""The fleet planner (issue 12): the Partition and shared-map strategies.

:class:`FleetPlanner` gives every vehicle a region by its strategy
(:data:`~uavchaos.planning.fleet.strategies.STRATEGIES`): ``partition`` splits the free
region among the vehicles with
:func:`~uavchaos.planning.fleet.partition.partition_environment` (shares = speed x swath,
normalised); ``shared`` gives each the whole free region (less the other starts' discs)
on one shared coverage map with the goal rule of :mod:`~uavchaos.planning.fleet.shared`.
It runs one single-vehicle :class:`~uavchaos.planning.planner.Planner` per vehicle
and merges their lazy block streams into one stream of :class:`FleetBlock` in time order.
A combined :class:`~uavchaos.planning.coverage.CoverageGrid` over the whole environment
is updated from every vehicle's samples; the stop condition applies to it.

Laziness: each vehicle holds at most the blocks not yet merged (one or two of
``block_steps`` samples); nothing else is kept. The merge emits every buffered sample up to
the *horizon*, the earliest "latest known time" over the vehicles still flying, so a
vehicle's samples never come out after a later sample of another vehicle.

Partition: the vehicles' own planners fly as patrols of their part (re-armed at the
fleet's target or ``rearm_coverage``), bounded by the fleet's ``max_time_s``: a vehicle
that has covered its part keeps surveilling it until the fleet stops. Shared: the planners
never stop on coverage; the fleet stops them and starts the laps on the shared map.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon

from uavchaos.errors import InvalidInputError
from uavchaos.planning.baselines import swath_m
from uavchaos.planning.coverage import CoverageGrid, time_to
from uavchaos.planning.environment import Environment
from uavchaos.planning.fleet.darp import MAX_VEHICLES
from uavchaos.planning.fleet.deconfliction import Deconfliction
from uavchaos.planning.fleet.partition import EnvironmentPartition
from uavchaos.planning.fleet.shared import GoalBoard, GoalGate, SharedMap, auto_goal_radius_m
from uavchaos.planning.fleet.strategies import STRATEGIES, Strategy
from uavchaos.planning.options import LANE_WINDOW_EXPONENT, FleetOptions, defaults, validate
from uavchaos.planning.planner import Planner, PlannerConfig, make_planner
from uavchaos.planning.types import SampleBlock, Sensor, StopCondition, Vehicle

__all__ = [
    "FleetBlock",
    "FleetPlanner",
    "VehicleSpec",
    "default_partition_cell_m",
    "lane_block_steps",
    "reachable_fraction",
    "fleet_starts_ne",
    "interior_starts_ne",
    "spread_starts_ne",
    "vehicle_seed",
    "window_exponent",
]

_DYNAMIC = ("vn_mps", "ve_mps", "an_mps2", "ae_mps2")
#: the partition grid aims at no more than about this many cells (DARP's cost, docs/fleet.md)
_PARTITION_CELLS = 2500
_STRATEGY_DEFAULTS = defaults(FleetOptions)


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle of a fleet: its platform, its sensor and its start (north_m, east_m)."""

    vehicle: Vehicle
    sensor: Sensor
    start_ne: tuple[float, float]


@dataclass(frozen=True)
class FleetBlock:
    """Samples of several vehicles in time order (ties: lower vehicle index first).

    ``vehicle`` is the vehicle index of each sample, ``coverage`` the combined fraction of
    the whole environment after it, ``part_coverage`` the fraction of that vehicle's own
    part after it. Multicopter fleets also carry the dynamics columns.
    """

    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    down_m: np.ndarray
    vehicle: np.ndarray
    coverage: np.ndarray
    part_coverage: np.ndarray
    vn_mps: np.ndarray | None = None
    ve_mps: np.ndarray | None = None
    an_mps2: np.ndarray | None = None
    ae_mps2: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def has_dynamics(self) -> bool:
        return self.vn_mps is not None

    def head(self, n: int) -> FleetBlock:
        """The first ``n`` samples."""
        return FleetBlock(
            **{
                f.name: (None if getattr(self, f.name) is None else getattr(self, f.name)[:n])
                for f in dataclasses.fields(self)
            }
        )


def vehicle_seed(seed: int | None, k: int) -> int:
    """Vehicle ``k``'s planner seed from the fleet's ``seed`` (None counts as 0):
    deterministic, distinct per vehicle (numpy's SeedSequence, stable across versions)."""
    base = 0 if seed is None else int(seed)
    state = np.random.SeedSequence(entropy=base, spawn_key=(k,)).generate_state(2, np.uint32)
    return int((int(state[0]) << 31) | (int(state[1]) >> 1))  # < 2**63


def default_partition_cell_m(env: Environment, sensors: Sequence[Sensor]) -> float:
    """The partition grid's cell: the finest sensor cell, coarsened so the area's bounds
    hold at most about 2500 cells (DARP's cost grows fast with cells and vehicles)."""
    minx, miny, maxx, maxy = env.area.bounds
    finest = min(s.cell_size_m for s in sensors)
    return max(finest, math.sqrt((maxx - minx) * (maxy - miny) / _PARTITION_CELLS))


def lane_block_steps(
    block_steps: int, region_m2: float, area_m2: float, exponent: float = LANE_WINDOW_EXPONENT
) -> int:
    """The planner window (``block_steps``) of a vehicle flying a region of ``region_m2``
    of an area whose free region is ``area_m2`` (``lane_windows="scaled"``):
    ``round(block_steps * (region_m2 / area_m2) ** exponent)``, at least 1, and
    ``block_steps`` itself for the whole area (one vehicle).

    The techniques act between blocks; the zoning criterion (eq. 4.1) judges a flow over
    one block, so the window sets how long a vehicle flies the chaotic flow before the
    techniques take over. ``exponent`` 0.5 keeps the window the same multiple of the
    region's linear size (a region ``r`` times the area's linear size is crossed ``1 / r``
    times as often at the same speed); 1 keeps it the same share of the region's lap (a
    lap takes time in proportion to the area); a larger one hands a small part's flow
    over sooner still. A fleet's exponent is ``FleetOptions.lane_window_exponent``, by
    default the one its techniques declare (:func:`window_exponent`); docs/fleet.md
    ("Where the fleet's time goes") says why."""
    if area_m2 <= 0 or region_m2 >= area_m2:
        return int(block_steps)
    share = max(region_m2, 0.0) / area_m2
    # the square root as before the exponent (plans of p = 0.5 stay bit for bit the same)
    scale = math.sqrt(share) if exponent == 0.5 else share ** float(exponent)
    return max(1, round(int(block_steps) * scale))


def window_exponent(option: float | str, techniques: Sequence[str]) -> float:
    """The scaled windows' exponent of a fleet whose planner has ``techniques``: the
    option's number, or for ``"auto"`` the smallest ``fleet_window_exponent`` the
    techniques' option models declare (rays 3: its covering legs follow the flow, which
    should be short in a small part; the map-zoning family 0.5: the flow covers between
    transits, and a short window sends the vehicle from zone to zone), else
    :data:`~uavchaos.planning.options.LANE_WINDOW_EXPONENT` (0.5)."""
    if option != "auto":
        return float(option)
    declared: list[float] = []
    if techniques:
        from uavchaos.planning.techniques import option_models

        models = option_models()
        for name in techniques:
            model = models.get(name)
            value = None if model is None else model.fleet_window_exponent
            if value is not None:
                declared.append(float(value))
    return min(declared) if declared else LANE_WINDOW_EXPONENT


def spread_starts_ne(
    env: Environment, count: int, margin_m: float, min_spacing_m: float | None = None
) -> list[tuple[float, float]]:
    """Starts for ``count`` identical vehicles: vehicle 0 at ``env.start_ne``; the others
    evenly spaced by arc length along the free region's outer boundary inset by
    ``margin_m``, from the point of that ring nearest the start. Every start is free.

    When that ring would put neighbours closer than ``min_spacing_m`` (many vehicles on a
    small area), the starts are spread over the inset free region instead
    (:func:`interior_starts_ne`): on a crowded ring the parts between the starts become
    thin wedges, too narrow for the start rule (every start ``separation_m`` from the
    other parts) and hard for DARP to keep connected."""
    if not 1 <= count <= MAX_VEHICLES:
        raise InvalidInputError("vehicles", f"must be 1 to {MAX_VEHICLES}, got {count}")
    starts = [env.start_ne]
    if count == 1:
        return starts
    inset = env.free_geometry.buffer(-float(margin_m))
    polys = [g for g in getattr(inset, "geoms", [inset]) if isinstance(g, Polygon)]
    polys = [p for p in polys if not p.is_empty]
    if not polys:
        raise InvalidInputError(
            "vehicles", f"the free region has no room {margin_m:g} m from its boundary"
        )
    ring = LineString(max(polys, key=lambda p: p.area).exterior.coords)
    s0 = ring.project(Point(env.start_ne[1], env.start_ne[0]))
    for k in range(1, count):
        p = ring.interpolate((s0 + k * ring.length / count) % ring.length)
        starts.append((float(p.y), float(p.x)))
    if min_spacing_m is not None:
        pts = np.asarray(starts)
        gaps = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(gaps, np.inf)
        if float(gaps.min()) < min_spacing_m:  # (a ring winding round obstacles, too)
            return interior_starts_ne(env, count, shapely.union_all(polys), margin_m)
    return starts


def interior_starts_ne(
    env: Environment, count: int, region: Any, step_m: float
) -> list[tuple[float, float]]:
    """``count`` starts spread over ``region`` (the inset free region): vehicle 0 at
    ``env.start_ne``; the others by farthest-point sampling (Gonzalez, "Clustering to
    minimize the maximum intercluster distance", Theor. Comput. Sci. 38, 1985: each next
    start the candidate farthest from those chosen, which keeps the closest two starts
    at least half as far apart as the best layout could), over candidates on a grid of
    ``step_m`` inside ``region`` (deterministic)."""
    minx, miny, maxx, maxy = region.bounds
    step = max(float(step_m), 1e-3)
    xs = np.arange(minx + step / 2, maxx, step)
    ys = np.arange(miny + step / 2, maxy, step)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    gx, gy = gx.ravel(), gy.ravel()
    inside = shapely.contains_xy(region, gx, gy)
    gx, gy = gx[inside], gy[inside]
    if gx.size < count - 1:
        raise InvalidInputError(
            "vehicles", f"the free region has no room for {count} starts {step:g} m apart"
        )
    north0, east0 = env.start_ne
    nearest = np.hypot(gx - east0, gy - north0)
    starts = [env.start_ne]
    for _ in range(1, count):
        i = int(np.argmax(nearest))
        starts.append((float(gy[i]), float(gx[i])))
        nearest = np.minimum(nearest, np.hypot(gx - gx[i], gy - gy[i]))
    return starts


def fleet_starts_ne(
    env: Environment, count: int, config: PlannerConfig, sensors: Sequence[Sensor],
    separation_m: float,
) -> list[tuple[float, float]]:  # fmt: skip
    """The starts ``plan --vehicles`` / a mission's unplaced vehicles get: the spread ring
    inset by the boundary offset or 1.5 partition cells (so a start's cell is free), or
    the interior spread when the ring would put neighbours closer than
    ``3 (separation_m + partition cell)`` (:func:`spread_starts_ne`)."""
    cell_m = default_partition_cell_m(env, list(sensors))
    margin_m = max(config.boundary_offset_m, 1.5 * cell_m)
    return spread_starts_ne(env, count, margin_m, 3.0 * (float(separation_m) + cell_m))


def reachable_fraction(grid: CoverageGrid, parts: Sequence[Polygon]) -> float:
    """The largest fraction of ``grid``'s free cells that paths inside ``parts`` can cover:
    thesis model, the cells that touch a part; footprint, the cells whose centre is within
    the sensor's range of a part."""
    flown = shapely.union_all(list(parts))
    north, east = grid.cell_centres_ne()
    north, east = north[grid.free], east[grid.free]
    if grid.sensor.model == "thesis":
        half = grid.cell_m / 2
        cells = shapely.box(east - half, north - half, east + half, north + half)
        hit = shapely.intersects(cells, flown)
    else:
        hit = shapely.dwithin(shapely.points(east, north), flown, grid.sensor.range_m)
    return float(np.count_nonzero(hit)) / grid.free_total


class _Lane:
    """One vehicle's planner, its unmerged samples and its part's coverage grid."""

    def __init__(self, k: int, planner: Planner, part_grid: CoverageGrid) -> None:
        self.k = k
        self.planner = planner
        self.blocks = planner.blocks()
        self.part_grid = part_grid
        self.pending: list[SampleBlock] = []
        self.finished = False
        self.samples = 0
        self.last_ne: tuple[float, float] | None = None
        self.times_to_target: dict[float, float] = {}

    @property
    def known_until_s(self) -> float:
        return math.inf if self.finished else float(self.pending[-1].t_s[-1])

    def fill(self) -> None:
        """Pull blocks until one with samples is buffered (or the planner ends)."""
        while not self.finished and not self.pending:
            block = next(self.blocks, None)
            if block is None:
                self.finished = True
            elif len(block):
                self.pending.append(block)

    def take(self, horizon_s: float) -> list[SampleBlock]:
        """The buffered samples with t_s <= horizon_s (removed from the buffer)."""
        out: list[SampleBlock] = []
        while self.pending:
            block = self.pending[0]
            n = int(np.searchsorted(block.t_s, horizon_s, side="right"))
            if n == len(block):
                out.append(self.pending.pop(0))
                continue
            if n:
                out.append(_slice(block, 0, n))
                self.pending[0] = _slice(block, n, len(block))
            break
        return out


def _slice(block: SampleBlock, a: int, b: int) -> SampleBlock:
    cols = {
        f.name: getattr(block, f.name)[a:b]
        for f in dataclasses.fields(block)
        if isinstance(getattr(block, f.name), np.ndarray)
    }
    return dataclasses.replace(block, **cols)


class FleetPlanner:
    """N vehicles, one region each (by ``strategy``), one merged lazy stream.

    ``vehicles``: 1 to 64 :class:`VehicleSpec`; every vehicle may differ in speed, sensor
    and start, but all share one vehicle ``model``. ``config`` is every vehicle's planner
    configuration; vehicle ``k`` flies ``seed = vehicle_seed(config.seed, k)``.
    ``coverage_sensor`` is the combined grid's sensor (default: vehicle 0's).
    ``partition_cell_m`` the partition grid's cell (default
    :func:`default_partition_cell_m`); ``darp_options`` go to DARP (``seed`` defaults to
    the config's seed). Input errors name ``vehicles[k].<field>``.

    ``deconfliction`` (default ``Deconfliction()``: altitude layers 5 m apart, starts 5 m
    from the other parts): vehicle ``k`` flies ``vehicles_flown[k]`` (its layer's
    altitude) inside ``parts[k]`` (its part, shrunk by the ``horizontal`` policy); see
    :mod:`~uavchaos.planning.fleet.deconfliction`.

    ``strategy`` (``FleetOptions``: ``"partition"``, the default, or ``"shared"``) and
    ``goal_radius_m`` (shared: the goal rule's radius, ``"auto"`` = half a zone side),
    ``goal_rule`` (shared: ``"heading+sooner"`` or ``"heading"``, see
    :mod:`~uavchaos.planning.fleet.shared`);
    ``lane_windows``: ``"scaled"`` (default) gives a vehicle flying a part a planner
    window (``block_steps``) scaled to the part's size, :func:`lane_block_steps` with
    ``lane_window_exponent``;
    ``"fixed"`` keeps the config's for every vehicle (the shared strategy's vehicles fly
    the whole region and keep it either way).
    errors name ``fleet.<option>``; a deconfliction policy the strategy cannot guarantee
    (``horizontal`` with ``shared``) raises naming ``deconfliction.policy``.
    """

    def __init__(
        self,
        env: Environment,
        vehicles: Sequence[VehicleSpec],
        config: PlannerConfig | None = None,
        stop: StopCondition | None = None,
        *,
        coverage_sensor: Sensor | None = None,
        partition_cell_m: float | None = None,
        deconfliction: Deconfliction | None = None,
        strategy: str = _STRATEGY_DEFAULTS["strategy"],
        goal_radius_m: float | str = _STRATEGY_DEFAULTS["goal_radius_m"],
        goal_rule: str = _STRATEGY_DEFAULTS["goal_rule"],
        lane_windows: str = _STRATEGY_DEFAULTS["lane_windows"],
        lane_window_exponent: float | str = _STRATEGY_DEFAULTS["lane_window_exponent"],
        **darp_options: object,
    ) -> None:
        specs = list(vehicles)
        if not 1 <= len(specs) <= MAX_VEHICLES:
            raise InvalidInputError("vehicles", f"must be 1 to {MAX_VEHICLES}, got {len(specs)}")
        for k, s in enumerate(specs):
            if not isinstance(s, VehicleSpec):
                raise InvalidInputError(f"vehicles[{k}]", "must be a VehicleSpec")
            if not isinstance(s.vehicle, Vehicle):
                raise InvalidInputError(f"vehicles[{k}].vehicle", "must be a Vehicle")
            if not isinstance(s.sensor, Sensor):
                raise InvalidInputError(f"vehicles[{k}].sensor", "must be a Sensor")
            if s.vehicle.model != specs[0].vehicle.model:
                raise InvalidInputError(
                    f"vehicles[{k}].model",
                    f"{s.vehicle.model!r}: every vehicle of a fleet has vehicles[0]'s model "
                    f"({specs[0].vehicle.model!r})",
                )
        self.env = env
        self.vehicles = tuple(specs)
        self.config = config or PlannerConfig()
        self.stop = stop or StopCondition()
        self.dynamic = specs[0].vehicle.dynamic
        rates = [s.vehicle.speed_mps * swath_m(s.sensor) for s in specs]
        self.shares = tuple(r / sum(rates) for r in rates)
        self.partition_cell_m = (
            default_partition_cell_m(env, [s.sensor for s in specs])
            if partition_cell_m is None
            else partition_cell_m
        )
        self.deconfliction = deconfliction or Deconfliction()
        if not isinstance(self.deconfliction, Deconfliction):
            raise InvalidInputError("deconfliction", "must be a Deconfliction")
        dc = self.deconfliction
        opts = validate(
            FleetOptions,
            {
                "strategy": strategy,
                "goal_radius_m": goal_radius_m,
                "goal_rule": goal_rule,
                "lane_windows": lane_windows,
                "lane_window_exponent": lane_window_exponent,
            },
        )
        #: the strategy (``STRATEGIES[name]``): ``partition`` or ``shared``
        self.strategy: Strategy = STRATEGIES[opts.strategy]
        if dc.policy not in self.strategy.policies:
            raise InvalidInputError(
                "deconfliction.policy",
                f"{dc.policy!r} is not available with the {self.strategy.name} strategy "
                f"(it guarantees {', '.join(self.strategy.policies)}): vehicles sharing one "
                "region have no horizontal separation at every instant; use layers, or "
                "strategy=partition",
            )
        layout = self.strategy.layout(self, darp_options)
        #: the DARP partition (None with the shared strategy)
        self.partition: EnvironmentPartition | None = layout.partition
        #: the region each vehicle flies (partition: its part, shrunk by ``horizontal``;
        #: shared: the free region less the discs around the other vehicles' starts)
        self.parts: tuple[Any, ...] = layout.parts
        #: each vehicle as flown (``layers``: its layer's altitude)
        self.vehicles_flown: tuple[Vehicle, ...] = layout.vehicles_flown
        self.shared_map = layout.shared_map
        self.grid = CoverageGrid(env, coverage_sensor or specs[0].sensor)
        if self.shared_map:
            # the fleet alone stops the vehicles and starts the laps on the shared map
            lane_stop = StopCondition(
                target_coverage=None, max_time_s=self.stop.max_time_s, targets=self.stop.targets
            )
        else:
            lane_stop = StopCondition(
                max_time_s=self.stop.max_time_s,
                patrol=True,
                rearm_coverage=(
                    self.stop.rearm_coverage
                    if self.stop.patrol or self.stop.target_coverage is None
                    else self.stop.target_coverage
                ),
                targets=self.stop.targets,
            )
        #: upper bound of the combined coverage the flown parts allow (1 up to cells the
        #: partition leaves out; below 1 with the ``horizontal`` policy's strips)
        self.reachable_coverage = reachable_fraction(self.grid, self.parts)
        tc = self.stop.target_coverage
        if (
            dc.policy == "horizontal"
            and not self.stop.patrol
            and tc is not None
            and self.stop.max_time_s is None
            and tc > self.reachable_coverage + 1e-12
        ):
            raise InvalidInputError(
                "stop.target_coverage",
                f"{tc:g} is out of reach: the horizontal policy's {dc.separation_m:g} m strips "
                f"leave at most {self.reachable_coverage:.3f} of the area coverable (lower "
                "the target or separation, set max_time_s, or use layers)",
            )
        self.lanes: list[_Lane] = []
        #: ``"scaled"`` (default): a vehicle flying a part has its planner window scaled to
        #: the part (:func:`lane_block_steps`); ``"fixed"``: every vehicle has the config's
        self.lane_windows = lane_windows = opts.lane_windows
        #: the exponent of the scaled windows (:func:`lane_block_steps`): the option's, or
        #: for auto the one the planner's techniques declare (:func:`window_exponent`)
        self.lane_window_exponent = window_exponent(
            opts.lane_window_exponent, self.config.techniques
        )
        area_m2 = float(env.free_geometry.area)
        for k, s in enumerate(specs):
            part_env = layout.envs[k]
            steps = self.config.block_steps
            if lane_windows == "scaled" and not self.shared_map:
                steps = lane_block_steps(
                    steps, float(part_env.free_geometry.area), area_m2, self.lane_window_exponent
                )
            cfg = dataclasses.replace(
                self.config, seed=vehicle_seed(self.config.seed, k), block_steps=steps
            )
            planner = make_planner(part_env, self.vehicles_flown[k], s.sensor, cfg, lane_stop)
            self.lanes.append(_Lane(k, planner, CoverageGrid(part_env, s.sensor)))
        #: shared strategy: the goal board and each vehicle's view of the combined map
        self.goal_board: GoalBoard | None = None
        self._maps: list[SharedMap] = []
        if self.shared_map:
            radius_m = (
                auto_goal_radius_m(env, self.config.zones)
                if opts.goal_radius_m == "auto"
                else float(opts.goal_radius_m)
            )
            self.goal_board = GoalBoard(
                self.planners, radius_m, sooner=opts.goal_rule == "heading+sooner"
            )
            for lane in self.lanes:
                lane.planner.goal_gate = GoalGate(self.goal_board, lane.k)
                self._maps.append(SharedMap(self.grid, lane.planner))
        self.times_to_target: dict[float, float] = {}
        self.lap = 0
        self.lap_times_s: list[float] = []
        self.t_s = 0.0
        self.samples_emitted = 0
        self._started = False
        self._done = False

    # -- state -----------------------------------------------------------------------
    @property
    def size(self) -> int:
        return len(self.lanes)

    @property
    def coverage_fraction(self) -> float:
        """Combined coverage of the whole environment (current lap)."""
        return self.grid.fraction

    @property
    def part_coverage(self) -> tuple[float, ...]:
        """Each vehicle's coverage of its own part (current lap)."""
        return tuple(lane.part_grid.fraction for lane in self.lanes)

    @property
    def vehicle_times_to_target(self) -> tuple[dict[float, float], ...]:
        """Each vehicle's first times to the targets on its own part (first lap)."""
        return tuple(dict(lane.times_to_target) for lane in self.lanes)

    @property
    def vehicle_samples(self) -> tuple[int, ...]:
        return tuple(lane.samples for lane in self.lanes)

    @property
    def planners(self) -> tuple[Planner, ...]:
        return tuple(lane.planner for lane in self.lanes)

    @property
    def done(self) -> bool:
        return self._done

    def _target_count(self) -> int:
        return self.stop.target_count(self.grid.free_total)

    def _targets(self) -> tuple[float, ...]:
        tc = self.stop.target_coverage
        return self.stop.targets + ((tc,) if tc else ())

    # -- generation ------------------------------------------------------------------
    def blocks(self) -> Iterator[FleetBlock]:
        """Lazily yield the merged samples until the stop condition holds on the combined
        coverage (target or ``max_time_s``; a patrol without a time limit never ends)."""
        if self._started:
            raise RuntimeError("a FleetPlanner generates once; make a new one to replan")
        self._started = True
        t_max = math.inf if self.stop.max_time_s is None else float(self.stop.max_time_s)
        target_count = self._target_count()
        while True:
            for lane in self.lanes:
                lane.fill()
            horizon = min(lane.known_until_s for lane in self.lanes)
            parts = [(lane, b) for lane in self.lanes for b in lane.take(horizon)]
            if not parts:
                break
            block, stop_here = self._merge(parts, t_max, target_count)
            if len(block):
                self.samples_emitted += len(block)
                self.t_s = float(block.t_s[-1])
                yield block
            if stop_here or all(lane.finished and not lane.pending for lane in self.lanes):
                break
        self._done = True

    def _merge(
        self, parts: list[tuple[_Lane, SampleBlock]], t_max: float, target_count: int
    ) -> tuple[FleetBlock, bool]:
        """Combine the taken blocks into one time-ordered FleetBlock, update the grids and
        cut it where the stop condition first holds."""
        t = np.concatenate([b.t_s for _, b in parts])
        veh = np.concatenate([np.full(len(b), lane.k, np.int64) for lane, b in parts])
        order = np.lexsort((veh, t))
        gained = np.empty(len(t))
        part_cov = np.empty(len(t))
        pos = 0
        grid = self.grid
        for lane, b in parts:
            n = len(b)
            before = grid.covered_count
            cov = grid.add_path(b.north_m, b.east_m, prev_ne=lane.last_ne)
            counts = np.rint(cov * grid.free_total)
            gained[pos : pos + n] = np.diff(np.concatenate(([before], counts)))
            part_cov[pos : pos + n] = lane.part_grid.add_path(
                b.north_m, b.east_m, prev_ne=lane.last_ne
            )
            lane.last_ne = (float(b.north_m[-1]), float(b.east_m[-1]))
            pos += n
        start_count = grid.covered_count - int(gained.sum())
        counts_sorted = start_count + np.cumsum(gained[order])
        cov_sorted = counts_sorted / grid.free_total
        t_sorted = t[order]
        n_keep = len(t_sorted)
        stop_here = False
        over = np.flatnonzero(t_sorted > t_max + 1e-9)
        if over.size:
            n_keep, stop_here = int(over[0]), True
        if not self.stop.patrol:
            hit = np.flatnonzero(counts_sorted[:n_keep] >= target_count)
            if hit.size:
                n_keep, stop_here = int(hit[0]) + 1, True
        if self.lap == 0:
            for target in self._targets():
                if target not in self.times_to_target:
                    tt = time_to(t_sorted[:n_keep], cov_sorted[:n_keep], target)
                    if tt is not None:
                        self.times_to_target[target] = tt
        cols: dict[str, np.ndarray | None] = {}
        for name in ("north_m", "east_m", "down_m", *(_DYNAMIC if self.dynamic else ())):
            cols[name] = np.concatenate([getattr(b, name) for _, b in parts])[order][:n_keep]
        kept = order[:n_keep]
        for lane in self.lanes:
            mine = kept[veh[kept] == lane.k]
            lane.samples += len(mine)
            if self.lap == 0 and len(mine):
                tk, ck = t[mine], part_cov[mine]
                for target in self._targets():
                    if target not in lane.times_to_target:
                        tt = time_to(tk, ck, target)
                        if tt is not None:
                            lane.times_to_target[target] = tt
        block = FleetBlock(
            t_s=t_sorted[:n_keep],
            vehicle=veh[kept],
            coverage=cov_sorted[:n_keep],
            part_coverage=part_cov[kept],
            **cols,  # type: ignore[arg-type]
        )
        if self.stop.patrol and grid.covered_count >= target_count:
            # a new lap (whole block counted in the old one: laps change at block ends)
            self.lap_times_s.append(float(t_sorted[n_keep - 1]) if n_keep else self.t_s)
            self.lap += 1
            grid.reset()
            for lane in self.lanes:
                lane.part_grid.reset()
            for shared in self._maps:
                shared.reset()
        for shared in self._maps:  # shared strategy: every planner reads the fleet's map
            shared.sync()
        return block, stop_here
