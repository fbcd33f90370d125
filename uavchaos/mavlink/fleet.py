"""Fly a fleet: N vehicles at once, each with its own plan, link and fence, and a
separation watch on their reported positions (issue 12; docs/fleet.md, "Flying a fleet").

Pure link layer (asyncio, no I/O beyond the MAVLink connections): the CLI
(``uavchaos fly --fleet``) and the service call the same API::

    drones = await connect_fleet(["udpin://:14540", "udpin://:14541"], sysids=[1, 2])
    plan = FleetPlan.from_planner(fleet_planner)  # per-vehicle streams + part fences
    flight = FleetFlight(drones, plan.streams, plan.configs(FlightConfig(rate_hz=20)),
                         separation=plan.separation, area_fence=plan.area_fence)
    report = await flight.run()  # FleetReport: per-vehicle FlightReports, separation

- **One connection per vehicle** (a :class:`~uavchaos.mavlink.vehicle.Drone` each, e.g.
  ``python -m sitl_mock --count N``'s port + k), each bound to the vehicle's system id;
  two links answering with one system id are an error (:func:`connect_fleet`). Or one
  connection carrying every vehicle (``connect_fleet(..., shared=True)``: a
  :class:`~uavchaos.mavlink.transport.SharedLink`, the Drones told apart by system id).
- **Plans**: vehicle k flies the samples of ``vehicle == k`` from the fleet planner's
  merged stream (:func:`vehicle_streams`), split lazily: each flight pulls its own
  stream, the merged one advances only when a flight's queue is empty (the flights run
  on one clock, so the queues stay short), and a finished flight's samples are dropped.
- **Fences**: each vehicle's :class:`~uavchaos.mavlink.fence.Fence` is *its own flown
  part* (the planner keeps its plan and braking envelope inside that part's free region,
  so the predictive fence is exactly as tight as for one vehicle); the part lies in the
  area and outside the obstacles, so keeping it keeps the area fence too. The area fence
  is watched as well (``max_area_excursion_m``).
- **Separation watch** (:class:`SeparationWatch`): on every reported position, each pair's
  horizontal distance and vertical gap (the other vehicle's last report extrapolated to
  now along its velocity, at most ``extrapolate_max_s``). Two vehicles are separated
  when ``horizontal >= separation_m`` or ``vertical >= vertical_separation_m -
  vertical_tolerance_m`` (the deconfliction's rule, with an altitude-hold allowance).
  A **loss** is recorded as an event. A **predicted loss**: both vehicles' straight
  braking paths (the fence's stop model, with each vehicle's flown limits) come closer
  than ``separation_m`` while their vertical braking intervals are not vertically
  separated; both vehicles then brake and hold
  (:meth:`~uavchaos.mavlink.streamer.OffboardFlight.brake_and_hold`), and their flights
  end with ``outcome="separation_loss_predicted"``. The other vehicles fly on.
- **End**: the fleet owns it (each flight runs with ``end_action="none"``): every
  vehicle switches to its Hold mode when its plan ends; ``end="land"`` then lands them
  one at a time from the lowest layer up (each waits for the one before to disarm), so
  a descending vehicle never passes through a layer still flown; a vehicle standing
  within ``separation_m`` of one lower in that order (:func:`landing_blocker`) first
  flies at its layer to its landing spot (``landing_spots_ne``, the plan's starts) when a
  straight line inside its fences leads there, and lands there; otherwise it is left in
  Hold at its layer, with an error (the fleet's outcome is then not ``completed``).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import math
import time
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np
from shapely.geometry import LineString, Point

from uavchaos.errors import InvalidInputError
from uavchaos.mavlink.errors import MavlinkError
from uavchaos.mavlink.fence import Fence
from uavchaos.mavlink.streamer import (
    FENCE_PHASES,
    FlightConfig,
    FlightReport,
    OffboardFlight,
    RestToRest,
    SampleLike,
)
from uavchaos.mavlink.transport import SharedLink
from uavchaos.mavlink.vehicle import Drone
from uavchaos.planning.dynamics import stopping_distance_m
from uavchaos.planning.types import Sample

__all__ = [
    "FleetFlight",
    "FleetPlan",
    "FleetReport",
    "SeparationConfig",
    "SeparationEvent",
    "SeparationWatch",
    "connect_fleet",
    "fly_fleet",
    "vehicle_streams",
]

_DYNAMIC = ("vn_mps", "ve_mps", "an_mps2", "ae_mps2")
FleetEnd = Literal["hold", "land"]


class _Region(NamedTuple):
    """What :meth:`Fence.from_environment` reads of an environment."""

    area: Any
    obstacles: tuple[Any, ...]


# ---------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class SeparationConfig:
    """The separation the watch enforces on reported positions (metres, seconds, m/s²).

    ``separation_m`` / ``vertical_separation_m``: the fleet's deconfliction values
    (:meth:`from_deconfliction`). ``vertical_tolerance_m``: how much below the layer
    spacing a vertical gap may be and still count as separated (altitude-hold error;
    default 0.5 m, a tenth of the default 5 m layers). ``predictive``: brake and hold on a
    predicted loss (off: record only). ``vertical_accel_mps2``: the vertical braking used
    for the predicted altitude band (3 m/s², PX4 MPC_ACC_DOWN_MAX's default).
    ``reaction_s``: added to each vehicle's braking as distance flown at its speed
    before braking starts (telemetry age, link and control latency). Default 0.2 s, the
    planner's ``Vehicle.brake_delay_s``: the plan keeps that much more room than the
    fence's stop, so braking paths with it still lie in each vehicle's part and a
    nominal plan never trips the watch (:meth:`FleetPlan.from_planner` takes the
    fleet's smallest ``brake_delay_s``).
    ``extrapolate_max_s``: the longest a report is carried forward along its velocity.
    ``stale_s``: a vehicle whose last report is older than this is not compared (its
    position is unknown: a ``stale`` event, once per silence, and ``stale_checks``).
    """

    separation_m: float = 5.0
    vertical_separation_m: float = 5.0
    vertical_tolerance_m: float = 0.5
    predictive: bool = True
    vertical_accel_mps2: float = 3.0
    reaction_s: float = 0.2
    extrapolate_max_s: float = 0.5
    stale_s: float = 1.5
    events_max: int = 1000

    def __post_init__(self) -> None:
        for name in ("separation_m", "vertical_separation_m", "vertical_accel_mps2"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
                raise InvalidInputError(f"separation.{name}", f"must be a number > 0, got {v!r}")
            if not math.isfinite(v):
                raise InvalidInputError(f"separation.{name}", f"must be finite, got {v!r}")
        for name in ("vertical_tolerance_m", "reaction_s", "extrapolate_max_s", "stale_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v < math.inf:
                raise InvalidInputError(f"separation.{name}", f"must be a number >= 0, got {v!r}")
        if self.vertical_tolerance_m >= self.vertical_separation_m:
            raise InvalidInputError(
                "separation.vertical_tolerance_m", "must be below vertical_separation_m"
            )

    @classmethod
    def from_deconfliction(cls, deconfliction: Any, **kw: Any) -> SeparationConfig:
        """The watch for a :class:`~uavchaos.planning.fleet.Deconfliction` policy."""
        return cls(
            separation_m=deconfliction.separation_m,
            vertical_separation_m=deconfliction.vertical_separation_m,
            **kw,
        )


@dataclass
class SeparationEvent:
    """``kind`` loss (the reported positions are not separated), predicted (the braking
    paths would not be: the pair was braked) or stale (vehicle j = ``vehicles[1]``
    reported nothing for ``stale_s``: not compared); ``vehicles`` (i, j); distances in metres
    (``horizontal_m`` between the positions; for predicted also between the braking
    paths); ``t_s`` time.monotonic(); ``acted``: the pair's flights were stopped."""

    t_s: float
    kind: Literal["loss", "predicted", "stale"]
    vehicles: tuple[int, int]
    horizontal_m: float
    vertical_m: float
    predicted_horizontal_m: float | None = None
    acted: bool = False

    def as_dict(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["vehicles"] = list(self.vehicles)
        return d


# ---------------------------------------------------------------------- the watch
@dataclass
class _State:
    t_s: float
    north_m: float
    east_m: float
    down_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    stop_m: float = 0.0  # horizontal braking distance at this state


class SeparationWatch:
    """Pairwise separation of N vehicles from their reported states (pure: the caller
    feeds :meth:`update`; :class:`FleetFlight` does it from the links).

    ``limits[k]`` = (max_accel_mps2, max_jerk_mps3) of vehicle k's braking model.
    :meth:`update` returns the pairs whose braking paths predict a loss (new ones only).
    """

    def __init__(
        self,
        count: int,
        config: SeparationConfig,
        limits: Sequence[tuple[float, float | None]],
    ) -> None:
        if len(limits) != count:
            raise InvalidInputError("limits", f"one per vehicle: {len(limits)} for {count}")
        self.n = count
        self.cfg = config
        self.limits = list(limits)
        self.states: list[_State | None] = [None] * count
        self.events: list[SeparationEvent] = []
        #: smallest horizontal distance of a pair that was not vertically separated
        self.min_separation_m = math.inf
        self.vehicle_min_separation_m = [math.inf] * count
        #: smallest horizontal distance of any pair, at any altitude
        self.min_horizontal_m = math.inf
        self.checks = 0
        self.stale_checks = 0
        self.losses = 0
        self._stale: set[int] = set()
        self._in_loss: set[tuple[int, int]] = set()
        self._predicted: set[tuple[int, int]] = set()
        # load the compiled braking model now (its first call, numba, takes ~1 s: inside
        # a position report's handler that would stall every link of the fleet)
        for a, j in self.limits:
            stopping_distance_m(1.0, a, j, config.reaction_s)

    def _at(self, s: _State, t_s: float) -> tuple[float, float, float]:
        dt = min(max(t_s - s.t_s, 0.0), self.cfg.extrapolate_max_s)
        return s.north_m + s.vn_mps * dt, s.east_m + s.ve_mps * dt, s.down_m + s.vd_mps * dt

    def _vertical_band(self, s: _State, d: float) -> tuple[float, float]:
        vd = s.vd_mps
        reach = vd * abs(vd) / (2.0 * self.cfg.vertical_accel_mps2) + vd * self.cfg.reaction_s
        return (min(d, d + reach), max(d, d + reach))

    def _stop_m(self, k: int, vel: tuple[float, float, float]) -> float:
        speed = math.hypot(vel[0], vel[1])
        a, j = self.limits[k]
        return stopping_distance_m(speed, a, j, self.cfg.reaction_s) if speed > 0 else 0.0

    @staticmethod
    def _brake_path(s: _State, n: float, e: float) -> Any:
        speed = math.hypot(s.vn_mps, s.ve_mps)
        dist = s.stop_m
        if dist < 1e-6 or speed == 0.0:
            return Point(e, n)
        return LineString([(e, n), (e + dist * s.ve_mps / speed, n + dist * s.vn_mps / speed)])

    def update(
        self,
        k: int,
        t_s: float,
        ned: tuple[float, float, float],
        vel: tuple[float, float, float],
        predict: Sequence[bool] | None = None,
    ) -> list[tuple[int, int, SeparationEvent]]:
        """Vehicle ``k`` reported ``ned`` / ``vel`` at ``t_s``; check it against the others.
        ``predict[j]``: whether vehicle j's prediction counts (its plan is being flown)."""
        cfg = self.cfg
        me = _State(t_s, *ned, *vel, stop_m=self._stop_m(k, vel))
        self.states[k] = me
        v_sep = cfg.vertical_separation_m - cfg.vertical_tolerance_m
        out: list[tuple[int, int, SeparationEvent]] = []
        self._stale.discard(k)
        for j, other in enumerate(self.states):
            if j == k or other is None:
                continue
            if t_s - other.t_s > cfg.stale_s:
                self.stale_checks += 1
                if j not in self._stale:
                    self._stale.add(j)
                    self._record(SeparationEvent(t_s, "stale", (k, j), math.nan, math.nan))
                continue
            self.checks += 1
            pair = (min(j, k), max(j, k))
            on, oe, od = self._at(other, t_s)
            h = math.hypot(ned[0] - on, ned[1] - oe)
            v = abs(ned[2] - od)
            self.min_horizontal_m = min(self.min_horizontal_m, h)
            if v < v_sep:
                self.min_separation_m = min(self.min_separation_m, h)
                for i in pair:
                    self.vehicle_min_separation_m[i] = min(self.vehicle_min_separation_m[i], h)
            if h < cfg.separation_m and v < v_sep:
                if pair not in self._in_loss:
                    self._in_loss.add(pair)
                    self.losses += 1
                    self._record(SeparationEvent(t_s, "loss", pair, h, v))
            else:
                self._in_loss.discard(pair)
            if not cfg.predictive or pair in self._predicted:
                continue
            if predict is not None and not (predict[k] and predict[j]):
                continue
            if h - me.stop_m - other.stop_m >= cfg.separation_m:
                continue  # the braking paths cannot come closer than this: no geometry
            lo_k, hi_k = self._vertical_band(me, ned[2])
            lo_j, hi_j = self._vertical_band(other, od)
            gap = max(lo_k - hi_j, lo_j - hi_k, 0.0)
            if gap >= v_sep:
                continue
            path_k = self._brake_path(me, ned[0], ned[1])
            path_j = self._brake_path(other, on, oe)
            hp = float(path_k.distance(path_j))
            if hp < cfg.separation_m:
                self._predicted.add(pair)
                ev = SeparationEvent(t_s, "predicted", pair, h, v, hp)
                self._record(ev)
                out.append((pair[0], pair[1], ev))
        return out

    def _record(self, ev: SeparationEvent) -> None:
        if len(self.events) < self.cfg.events_max:
            self.events.append(ev)


# ---------------------------------------------------------------------- plans
class _Demux:
    """Splits a merged fleet stream (blocks with a ``vehicle`` column) into per-vehicle
    sample iterators, lazily: a vehicle's iterator advances the merged stream only when
    its own queue is empty; :meth:`release` drops a vehicle that no longer flies."""

    def __init__(self, blocks: Iterable[Any], count: int) -> None:
        self._blocks = iter(blocks)
        self.queues: list[deque[Sample]] = [deque() for _ in range(count)]
        self.released = [False] * count
        self.exhausted = False

    def _pull(self) -> bool:
        if self.exhausted:
            return False
        block = next(self._blocks, None)
        if block is None:
            self.exhausted = True
            return False
        veh = np.asarray(block.vehicle)
        dyn = getattr(block, "vn_mps", None) is not None
        for k in np.unique(veh).tolist():
            if k < 0 or k >= len(self.queues):
                raise InvalidInputError("vehicle", f"sample of vehicle {k}: not in the fleet")
            if self.released[k]:
                continue
            m = veh == k
            cols = [np.asarray(block.t_s)[m], block.north_m[m], block.east_m[m], block.down_m[m]]
            if dyn:
                cols += [getattr(block, c)[m] for c in _DYNAMIC]
            self.queues[k].extend(
                Sample(*row) for row in zip(*(c.tolist() for c in cols), strict=True)
            )
        return True

    def stream(self, k: int) -> Iterator[Sample]:
        q = self.queues[k]
        while True:
            while not q:
                if not self._pull():
                    return
            yield q.popleft()

    def release(self, k: int) -> None:
        self.released[k] = True
        self.queues[k].clear()


def vehicle_streams(blocks: Iterable[Any], count: int) -> list[Iterator[Sample]]:
    """Per-vehicle lazy sample iterators from a merged stream of blocks with a ``vehicle``
    column (:meth:`~uavchaos.planning.fleet.FleetPlanner.blocks`)."""
    demux = _Demux(blocks, count)
    return [demux.stream(k) for k in range(count)]


@dataclass
class FleetPlan:
    """What each vehicle of a fleet flies: its sample stream, its fence (its own flown
    part), the area's fence and the separation of the plan's deconfliction."""

    streams: list[Iterator[Sample]]
    fences: list[Fence]
    area_fence: Fence
    separation: SeparationConfig
    starts_ne: list[tuple[float, float]]
    altitudes_m: list[float]
    demux: Any = None

    @classmethod
    def from_planner(
        cls,
        planner: Any,
        *,
        fence_margin_m: float | None = None,
        boundary_offset_m: float | None = None,
        obstacle_clearance_m: float | None = None,
        separation: SeparationConfig | None = None,
        blocks: Iterable[Any] | None = None,
    ) -> FleetPlan:
        """From a :class:`~uavchaos.planning.fleet.FleetPlanner` (not yet started).

        Fence k is ``planner.parts[k]`` minus the obstacles touching it, with the margin
        rule of :meth:`Fence.from_environment` for the planner's edge offsets.
        ``blocks``: the merged stream to split (default ``planner.blocks()``; e.g. a
        service's resumable copy of the same stream)."""
        cfg = planner.config
        b = cfg.boundary_offset_m if boundary_offset_m is None else boundary_offset_m
        o = cfg.obstacle_clearance_m if obstacle_clearance_m is None else obstacle_clearance_m
        env = planner.env
        fences = []
        for k, part in enumerate(planner.parts):
            obstacles = tuple(x for x in env.obstacles if x.intersects(part))
            try:
                fences.append(
                    Fence.from_environment(
                        _Region(part, obstacles),
                        fence_margin_m,
                        boundary_offset_m=b,
                        obstacle_clearance_m=o,
                    )
                )
            except InvalidInputError as exc:
                raise InvalidInputError(f"vehicles[{k}].fence_margin_m", exc.reason) from None
        area_fence = Fence(env.area, tuple(env.obstacles), 0.0)
        demux = _Demux(planner.blocks() if blocks is None else blocks, planner.size)
        return cls(
            streams=[demux.stream(k) for k in range(planner.size)],
            fences=fences,
            area_fence=area_fence,
            separation=separation
            or SeparationConfig.from_deconfliction(
                planner.deconfliction,
                reaction_s=min(v.brake_delay_s for v in planner.vehicles_flown),
            ),
            starts_ne=[tuple(s.start_ne) for s in planner.vehicles],
            altitudes_m=[v.altitude_m for v in planner.vehicles_flown],
            demux=demux,
        )

    def configs(self, base: FlightConfig) -> list[FlightConfig]:
        """``base`` per vehicle with that vehicle's fence (and per-setpoint geofence)."""
        return [
            dataclasses.replace(base, fence=f, geofence=f.contains, end_action="none")
            for f in self.fences
        ]


# ---------------------------------------------------------------------- connecting
async def connect_fleet(
    connections: Sequence[str],
    *,
    sysids: Sequence[int | None] | None = None,
    heartbeat_timeout_s: float = 10.0,
    signing_key: bytes | None = None,
    shared: bool = False,
) -> list[Drone]:
    """One :class:`Drone` per connection string, all connected at once. ``sysids[k]``
    (optional): the system id vehicle k must have (its link ignores others). Two links
    reaching vehicles with one system id raise :class:`InvalidInputError` naming
    ``vehicles[k].sysid`` (the links are closed).

    ``shared=True``: one connection (``connections`` holds it once) carries every
    vehicle, told apart by ``sysids`` (all required, distinct): a
    :class:`~uavchaos.mavlink.transport.SharedLink` with one view per Drone."""
    conns = list(connections)
    if not conns:
        raise InvalidInputError("connections", "give at least one connection")
    if shared:
        if len(conns) != 1:
            raise InvalidInputError("connections", "a shared link is one connection")
        if sysids is None or not sysids or any(s is None for s in sysids):
            raise InvalidInputError("sysids", "a shared link needs every vehicle's system id")
        conns = conns * len(sysids)
    ids = list(sysids) if sysids is not None else [None] * len(conns)
    if len(ids) != len(conns):
        raise InvalidInputError("sysids", f"one per connection: {len(ids)} for {len(conns)}")
    seen: dict[int, int] = {}
    for k, s in enumerate(ids):
        if s is None:
            continue
        if isinstance(s, bool) or not isinstance(s, int) or not 1 <= s <= 255:
            raise InvalidInputError(f"vehicles[{k}].sysid", f"must be 1..255, got {s!r}")
        if s in seen:
            raise InvalidInputError(
                f"vehicles[{k}].sysid", f"system id {s} is also vehicles[{seen[s]}]'s"
            )
        seen[s] = k
    link = SharedLink(conns[0]) if shared else None
    results = await asyncio.gather(
        *(
            Drone.connect(
                c,
                heartbeat_timeout_s=heartbeat_timeout_s,
                signing_key=signing_key,
                target_system=s,
                transport=None if link is None or s is None else link.view(s),
            )
            for c, s in zip(conns, ids, strict=True)
        ),
        return_exceptions=True,
    )
    drones = [r for r in results if isinstance(r, Drone)]
    failed = [(k, r) for k, r in enumerate(results) if not isinstance(r, Drone)]
    try:
        if failed:
            k, exc = failed[0]
            if isinstance(exc, InvalidInputError):
                raise InvalidInputError(f"vehicles[{k}].{exc.field}", exc.reason) from None
            raise exc
        check_distinct_sysids(drones)
    except BaseException:
        await asyncio.gather(*(d.close() for d in drones), return_exceptions=True)
        raise
    return drones


def check_distinct_sysids(drones: Sequence[Drone]) -> None:
    """Raise naming ``vehicles[k].sysid`` when two links reach one system id."""
    seen: dict[int, int] = {}
    for k, d in enumerate(drones):
        s = d.target_system
        if s is None:
            continue
        if s in seen:
            raise InvalidInputError(
                f"vehicles[{k}].sysid",
                f"system id {s} answers on two links (vehicles[{seen[s]}] and [{k}]): "
                "give each vehicle its own id (PX4 MAV_SYS_ID, ArduPilot SYSID_THISMAV)",
            )
        seen[s] = k


# ---------------------------------------------------------------------- flying
@dataclass
class FleetReport:
    """The fleet's flight: every vehicle's :class:`FlightReport` (``reports[k]``), its
    error (``errors[k]``, None when the flight ran to an outcome), and the watch's
    figures (``min_separation_m``: smallest horizontal distance between two vehicles
    that were not vertically separated, None if no pair ever shared an altitude band)."""

    reports: list[FlightReport] = field(default_factory=list)
    errors: list[str | None] = field(default_factory=list)
    outcome: str = "running"
    min_separation_m: float | None = None
    vehicle_min_separation_m: list[float | None] = field(default_factory=list)
    min_horizontal_m: float | None = None
    separation_events: list[SeparationEvent] = field(default_factory=list)
    separation_losses: int = 0
    max_area_excursion_m: float = 0.0
    vehicle_area_excursion_m: list[float] = field(default_factory=list)
    checks: int = 0
    landed: list[bool] = field(default_factory=list)
    #: the vehicles that flew to their landing spot before landing (one below was near)
    relocated: list[bool] = field(default_factory=list)

    @property
    def outcomes(self) -> list[str]:
        return [r.outcome for r in self.reports]

    @property
    def max_excursion_m(self) -> float:
        """Largest excursion of any vehicle outside its own fence (its part)."""
        return max((r.max_excursion_m for r in self.reports), default=0.0)

    def summary(self) -> dict[str, Any]:
        """A JSON-ready summary (the CLI's ``--json``)."""

        def r3(v: float | None) -> float | None:
            return None if v is None else round(v, 3)

        return {
            "outcome": self.outcome,
            "vehicles": len(self.reports),
            "min_separation_m": r3(self.min_separation_m),
            "min_horizontal_m": r3(self.min_horizontal_m),
            "separation_losses": self.separation_losses,
            "separation_events": [e.as_dict() for e in self.separation_events],
            "max_excursion_m": r3(self.max_excursion_m),
            "max_area_excursion_m": r3(self.max_area_excursion_m),
            "fence_events": sum(len(r.fence_events) for r in self.reports),
        }


def _finite_or_none(v: float) -> float | None:
    return v if math.isfinite(v) else None


def landing_blocker(
    here_ne: tuple[float, float] | None,
    below: Sequence[tuple[int, tuple[float, float]]],
    separation_m: float,
) -> tuple[int, float] | None:
    """Whether a vehicle at ``here_ne`` (plan frame, None: position unknown) may land
    below its layer: None if every vehicle of ``below`` (``(k, (north_m, east_m))``, the
    vehicles lower in the landing order: landed, or held at their layer) stands at least
    ``separation_m`` away horizontally, else the nearest closer one, ``(k, distance)``
    (``(-1, nan)`` when ``here_ne`` is unknown and there is a vehicle below). A vehicle
    landing where its plan ended can be right above another one with the shared
    strategy (every vehicle flies the whole region), and near its border with Partition."""
    if not below:
        return None
    if here_ne is None:
        return (-1, math.nan)
    k, d = min(((j, math.dist(here_ne, ne)) for j, ne in below), key=lambda jd: jd[1])
    return (k, d) if d < separation_m else None


class FleetFlight:
    """N :class:`OffboardFlight` at once plus the separation watch. ``await run()``."""

    def __init__(
        self,
        drones: Sequence[Drone],
        plans: Sequence[Iterable[SampleLike]],
        configs: Sequence[FlightConfig] | FlightConfig,
        *,
        separation: SeparationConfig | None = None,
        area_fence: Fence | None = None,
        end: FleetEnd = "hold",
        land_timeout_s: float = 120.0,
        demux: Any = None,
        landing_spots_ne: Sequence[tuple[float, float]] | None = None,
    ) -> None:
        self.drones = list(drones)
        n = len(self.drones)
        if n == 0:
            raise InvalidInputError("vehicles", "a fleet needs at least one vehicle")
        if len(plans) != n:
            raise InvalidInputError("plans", f"one per vehicle: {len(plans)} for {n}")
        cfgs = [configs] * n if isinstance(configs, FlightConfig) else list(configs)
        if len(cfgs) != n:
            raise InvalidInputError("configs", f"one per vehicle: {len(cfgs)} for {n}")
        if end not in ("hold", "land"):
            raise InvalidInputError("end", f"must be 'hold' or 'land', got {end!r}")
        check_distinct_sysids(self.drones)
        # the fleet ends the flights itself (hold, then landing in layer order)
        self.configs = [dataclasses.replace(c, end_action="none", wait_landed=False) for c in cfgs]
        self.flights = [
            OffboardFlight(d, p, c)
            for d, p, c in zip(self.drones, plans, self.configs, strict=True)
        ]
        self.separation = separation or SeparationConfig()
        self.area_fence = area_fence
        self.end = end
        self.land_timeout_s = land_timeout_s
        self._demux = demux
        #: where a vehicle that may not land where it is goes first (the plan's starts:
        #: the start rule keeps each clear of every other vehicle's region); None: held
        self.landing_spots_ne = None if landing_spots_ne is None else list(landing_spots_ne)
        if self.landing_spots_ne is not None and len(self.landing_spots_ne) != n:
            raise InvalidInputError(
                "landing_spots_ne", f"one per vehicle: {len(self.landing_spots_ne)} for {n}"
            )
        self.watch = SeparationWatch(
            n, self.separation, [(c.max_accel_mps2, c.max_jerk_mps3) for c in self.configs]
        )
        self.report = FleetReport(reports=[f.report for f in self.flights])
        self.report.errors = [None] * n
        self.report.vehicle_area_excursion_m = [0.0] * n
        self.report.landed = [False] * n
        self.report.relocated = [False] * n
        self._listeners: list[Any] = []

    # -------------------------------------------------------------- watching
    def _listener(self, k: int) -> Any:
        flight = self.flights[k]
        want = "GLOBAL_POSITION_INT" if self.configs[k].frame == "global" else "LOCAL_POSITION_NED"

        def on_message(msg: Any) -> None:
            if msg.get_type() != want:
                return
            pos = flight.vehicle_position()
            if pos is None:
                return
            if want == "GLOBAL_POSITION_INT":
                vel = (msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0)
            else:
                vel = (float(msg.vx), float(msg.vy), float(msg.vz))
            self._on_position(k, pos, vel)

        return on_message

    def _on_position(
        self, k: int, pos: tuple[float, float, float], vel: tuple[float, float, float]
    ) -> None:
        rep = self.report
        if self.area_fence is not None and self.flights[k].phase in FENCE_PHASES:
            exc = self.area_fence.excursion_m(pos[0], pos[1])
            if exc > rep.vehicle_area_excursion_m[k]:
                rep.vehicle_area_excursion_m[k] = exc
                rep.max_area_excursion_m = max(rep.max_area_excursion_m, exc)
        flying = [f.phase in FENCE_PHASES for f in self.flights]
        for i, j, ev in self.watch.update(k, time.monotonic(), pos, vel, flying):
            detail = (
                f"vehicles {i} and {j}: braking paths {ev.predicted_horizontal_m:.2f} m apart "
                f"(< {self.separation.separation_m:g} m), {ev.vertical_m:.2f} m vertically"
            )
            acted = [self.flights[x].brake_and_hold(detail) for x in (i, j)]
            ev.acted = any(acted)

    # -------------------------------------------------------------- run
    def status(self) -> dict[str, Any]:
        w = self.watch
        return {
            "vehicles": [f.status() for f in self.flights],
            "min_separation_m": _finite_or_none(w.min_separation_m),
            "separation_events": len(w.events),
        }

    def cancel(self) -> None:
        for f in self.flights:
            f.cancel()

    async def _fly_one(self, k: int) -> None:
        flight = self.flights[k]
        try:
            await flight.run()
        except Exception as exc:  # noqa: BLE001 - one vehicle's failure ends only its flight
            self.report.errors[k] = f"{type(exc).__name__}: {exc}"
        finally:
            if self._demux is not None:
                self._demux.release(k)
        drone = self.drones[k]
        tel = drone.telemetry
        hold = drone.profile.hold_mode
        if tel.armed and tel.in_air and tel.mode != hold:
            # the plan is over (or the fence/watch stopped it and holds already): hold
            with contextlib.suppress(MavlinkError):
                await drone.set_mode(hold)
                await drone.wait_until(lambda: tel.mode == hold, 3.0)

    async def _land_in_layer_order(self) -> None:
        def altitude_m(k: int) -> float:
            tel = self.drones[k].telemetry
            for a in (tel.relative_alt_m, -tel.down_m):
                if math.isfinite(a):
                    return a
            return 0.0

        order = sorted(range(len(self.drones)), key=altitude_m)
        below: list[tuple[int, tuple[float, float]]] = []  # earlier in the order
        for k in order:  # lowest first: nobody descends through a layer still flown
            drone = self.drones[k]
            tel = drone.telemetry
            pos = self.flights[k].vehicle_position()
            here = None if pos is None else (float(pos[0]), float(pos[1]))
            if not tel.armed:
                self.report.landed[k] = True
                if here is not None:
                    below.append((k, here))
                continue
            blocker = landing_blocker(here, below, self.separation.separation_m)
            if blocker is not None and pos is not None and await self._relocate(k, pos, below):
                pos = self.flights[k].vehicle_position()
                here = None if pos is None else (float(pos[0]), float(pos[1]))
                blocker = landing_blocker(here, below, self.separation.separation_m)
            if blocker is not None:
                # it would descend onto (or within the separation of) a vehicle below:
                # it stays in Hold at its layer, for the operator
                j, d = blocker
                why = (
                    "its position is unknown"
                    if j < 0
                    else f"{d:.1f} m from vehicle {j} below "
                    f"(< separation {self.separation.separation_m:g} m)"
                )
                self.report.errors[k] = (
                    self.report.errors[k] or f"land: not landed, held at its layer: {why}"
                )
                if here is not None:
                    below.append((k, here))
                continue
            if here is not None:
                below.append((k, here))
            try:
                await drone.land()
                self.report.landed[k] = await drone.wait_until(
                    lambda t=tel: not t.armed, self.land_timeout_s
                )
            except MavlinkError as exc:
                self.report.errors[k] = self.report.errors[k] or f"land: {exc}"

    def landing_path(
        self, k: int, pos: tuple[float, float, float],
        below: Sequence[tuple[int, tuple[float, float]]],
    ) -> list[Sample] | None:  # fmt: skip
        """The straight line at vehicle ``k``'s altitude from ``pos`` to its landing spot,
        rest to rest at its approach speed and flown acceleration, sampled at its stream
        rate; None when there is no spot, the spot is within the separation of a vehicle
        in ``below``, or the line leaves its fence, its geofence or the area's fence."""
        if self.landing_spots_ne is None:
            return None
        spot = self.landing_spots_ne[k]
        if landing_blocker(spot, below, self.separation.separation_m) is not None:
            return None
        cfg = self.configs[k]
        line = LineString([(pos[1], pos[0]), (spot[1], spot[0])])
        for fence in (cfg.fence, self.area_fence):
            if fence is not None and not fence.covers(line, shrunk=False):
                return None
        steps = max(1, math.ceil(line.length / 0.5))
        if cfg.geofence is not None and not all(
            cfg.geofence(pos[0] + (spot[0] - pos[0]) * i / steps,
                         pos[1] + (spot[1] - pos[1]) * i / steps)
            for i in range(steps + 1)
        ):  # fmt: skip
            return None
        move = RestToRest(
            (pos[0], pos[1], pos[2]), (spot[0], spot[1], pos[2]),
            cfg.approach_speed_mps, cfg.max_accel_mps2,
        )  # fmt: skip
        dt = 1.0 / cfg.rate_hz
        out = []
        t = 0.0
        while True:
            (n, e, d), (vn, ve, _), (an, ae, _) = move.state(t)
            out.append(Sample(t, n, e, d, vn, ve, an, ae))
            if (n, e) == (spot[0], spot[1]) and vn == 0.0 and ve == 0.0:
                return out
            t += dt

    async def _relocate(
        self, k: int, pos: tuple[float, float, float],
        below: Sequence[tuple[int, tuple[float, float]]],
    ) -> bool:  # fmt: skip
        """Fly vehicle ``k`` at its layer to its landing spot (:meth:`landing_path`) with
        the flight's own checks (setpoint geofence, fence on the reported state); whether
        it got there. A failure is kept in the report's errors."""
        path = self.landing_path(k, pos, below)
        if path is None:
            return False
        flight = OffboardFlight(self.drones[k], path, self.configs[k])
        try:
            report = await flight.run()
        except Exception as exc:  # noqa: BLE001 - the vehicle is then held, as without a spot
            self.report.errors[k] = self.report.errors[k] or (
                f"land: the move to its landing spot failed: {type(exc).__name__}: {exc}"
            )
            return False
        mine = self.report.reports[k]  # the move counts as the vehicle's flight
        mine.max_excursion_m = max(mine.max_excursion_m, report.max_excursion_m)
        mine.fence_events.extend(report.fence_events)
        self.report.relocated[k] = report.outcome == "completed"
        if not self.report.relocated[k]:
            self.report.errors[k] = self.report.errors[k] or (
                f"land: the move to its landing spot ended {report.outcome}"
            )
        return self.report.relocated[k]

    async def run(self) -> FleetReport:
        for k, d in enumerate(self.drones):
            cb = self._listener(k)
            d.add_listener(cb)
            self._listeners.append((d, cb))
        try:
            await asyncio.gather(*(self._fly_one(k) for k in range(len(self.flights))))
            if self.end == "land":
                await self._land_in_layer_order()
        finally:
            for d, cb in self._listeners:
                d.remove_listener(cb)
            self._finish()
        return self.report

    def _finish(self) -> None:
        rep, w = self.report, self.watch
        rep.min_separation_m = _finite_or_none(w.min_separation_m)
        rep.vehicle_min_separation_m = [_finite_or_none(v) for v in w.vehicle_min_separation_m]
        rep.min_horizontal_m = _finite_or_none(w.min_horizontal_m)
        rep.separation_events = list(w.events)
        rep.separation_losses = w.losses
        rep.checks = w.checks
        bad = [
            o if e is None else "error"
            for o, e in zip(rep.outcomes, rep.errors, strict=True)
            if o != "completed" or e is not None
        ]
        rep.outcome = bad[0] if bad else "completed"


async def fly_fleet(
    drones: Sequence[Drone],
    plan: FleetPlan,
    base: FlightConfig | None = None,
    *,
    limits: Sequence[tuple[float, float | None]] | None = None,
    end: FleetEnd = "hold",
) -> FleetReport:
    """Fly a :class:`FleetPlan` on connected drones; ``limits[k]`` (accel, jerk) the
    flown limits of vehicle k (default: ``base``'s)."""
    cfgs = plan.configs(base or FlightConfig())
    if limits is not None:
        cfgs = [
            dataclasses.replace(c, max_accel_mps2=a, max_jerk_mps3=j)
            for c, (a, j) in zip(cfgs, limits, strict=True)
        ]
    return await FleetFlight(
        drones,
        plan.streams,
        cfgs,
        separation=plan.separation,
        area_fence=plan.area_fence,
        end=end,
        demux=plan.demux,
        landing_spots_ne=plan.starts_ne,
    ).run()
