"""``/v1/missions/{id}/flights``: fly a mission on a MAVLink vehicle (uavchaos.mavlink).

``POST`` with a connection string starts flying the mission's plan (regenerated from its
seed, so it is the same plan the waypoints stream serves) in PX4 OFFBOARD / ArduPilot
GUIDED; ``GET`` reports link state, mode, armed, the vehicle's reported position and the
coverage measured from the reported positions; ``DELETE`` ends the flight with the end
action (land or RTL). A flight's link lives in this process (``app.state.flights``); its
state is written to the SQLite file at every status change and every
``PERSIST_INTERVAL_S`` while it flies, so flights stay listed after a restart (those an
earlier process left flying are reported failed, "the service stopped during the
flight"). Finished flights leave memory beyond the latest ``MAX_FINISHED_IN_MEMORY``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import queue
import secrets
import threading
import time
from collections.abc import Iterator
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import APIRouter, HTTPException, Path, Request
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from service.deps import MissionRowDep, RegistryDep, SettingsDep
from service.errors import LimitExceeded, responses
from uavchaos.errors import InvalidInputError
from uavchaos.planning.coverage import CoverageGrid

router = APIRouter(prefix="/v1/missions", tags=["flights"])
log = logging.getLogger("uavchaos.service")

MAX_FLIGHTS = 64
MAX_FINISHED_IN_MEMORY = 64
PERSIST_INTERVAL_S = 1.0
_SENTINEL = object()


Connection = Annotated[str, Field(min_length=1, max_length=300)]


class FlightCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    connection: Connection | None = Field(
        None,
        description="udpin://HOST:PORT, udpout://HOST:PORT, tcp://HOST:PORT or "
        "serial:DEV:BAUD (required for one vehicle; a fleet: the base, vehicle k on port + k)",
    )
    connections: list[Connection] | None = Field(
        None, min_length=1, max_length=64, description="a fleet: one connection per vehicle"
    )
    sysids: list[Annotated[int, Field(ge=1, le=255)]] | None = Field(
        None, max_length=64, description="a fleet: each vehicle's MAVLink system id (distinct)"
    )
    sysid_base: Annotated[int, Field(ge=1, le=255)] | None = Field(
        None, description="a fleet: vehicle k has system id sysid_base + k"
    )
    shared_link: StrictBool = Field(
        False,
        description="a fleet: one connection carries every vehicle (told apart by sysids / "
        "sysid_base), e.g. sitl_mock --shared-link",
    )
    start_tolerance_m: Annotated[float, Field(gt=0.0, le=1000.0, allow_inf_nan=False)] = Field(
        2.0, description="a fleet: how far a vehicle may stand from its planned start"
    )
    rate_hz: Annotated[float, Field(ge=2.0, le=50.0)] = 10.0
    frame: Literal["local", "global"] = "local"
    end_action: Literal["land", "rtl", "hold"] = Field(
        "land",
        description="at the plan's end: land or rtl; a fleet: land (one at a time, lowest "
        "layer first) or hold (every vehicle holds where its plan ended)",
    )
    link_timeout_s: Annotated[float, Field(gt=0.0, le=60.0)] = 3.0
    heartbeat_timeout_s: Annotated[float, Field(gt=0.0, le=120.0)] = 15.0
    velocity_feedforward: StrictBool = False
    max_accel_mps2: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False)] | None = Field(
        None, description="requested horizontal acceleration limit; default: the mission's"
    )
    max_jerk_mps3: Annotated[float, Field(gt=0.0, le=1000.0, allow_inf_nan=False)] | None = Field(
        None, description="requested jerk limit; default: the mission's"
    )
    autopilot_limits: StrictBool = Field(
        True,
        description="read MPC_ACC_HOR/MPC_XY_VEL_MAX/MPC_JERK_AUTO (PX4) or "
        "WPNAV_ACCEL/WPNAV_SPEED/PSC_JERK_XY (ArduPilot); the stricter limit is flown",
    )
    fence_margin_m: Annotated[float, Field(ge=0.0, le=1000.0, allow_inf_nan=False)] | None = Field(
        None, description="default: half the plan's edge offset; must be below it"
    )
    fence_action: Literal["hold", "rtl", "land"] = "hold"
    signing_key_hex: Annotated[str, Field(pattern="^[0-9a-fA-F]{64}$")] | None = Field(
        None,
        description="MAVLink 2 signing key (default: UAVCHAOS_MAVLINK_SIGNING_KEY_HEX)",
    )


class Position(BaseModel):
    north_m: float
    east_m: float
    down_m: float
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None


class FlightEventOut(BaseModel):
    t_s: float = Field(description="seconds since the flight started")
    kind: str
    detail: str
    vehicle: int | None = Field(None, description="a fleet flight: the vehicle")


class FenceEventOut(BaseModel):
    t_s: float = Field(description="seconds since the flight started")
    vehicle: int | None = Field(None, description="a fleet flight: the vehicle")
    kind: Literal["predicted", "breach", "setpoint_blocked"]
    north_m: float
    east_m: float
    excursion_m: float | None
    stop_north_m: float | None = None
    stop_east_m: float | None = None
    speed_mps: float | None = None


class VehicleFlightOut(BaseModel):
    """One vehicle of a fleet flight."""

    vehicle: int
    connection: str
    sysid: int | None
    start_ne: list[float]
    altitude_m: float = Field(description="its layer")
    phase: str
    autopilot: str | None
    link_up: bool
    mode: str
    armed: bool
    position: Position | None
    plan_t_s: float
    setpoints_sent: int
    setpoints_blocked: int
    outcome: str
    error: str | None
    predictive_fence: bool
    feedforward: str
    max_excursion_m: float = Field(description="largest reported excursion outside its part")
    max_area_excursion_m: float = Field(description="largest reported excursion outside the area")
    fence_events: list[FenceEventOut]
    min_separation_m: float | None = Field(
        description="its closest horizontal approach to a vehicle sharing its altitude band"
    )
    landed: bool
    relocated: bool = Field(
        False,
        description="flew to its start before landing (a vehicle below was within "
        "the separation of where its plan ended)",
    )
    limits: dict[str, Any] | None


class FlightOut(BaseModel):
    id: str
    mission_id: str
    connection: str
    status: Literal["connecting", "flying", "completed", "failed", "cancelled"]
    phase: str
    autopilot: str | None
    link_up: bool
    mode: str
    armed: bool
    position: Position | None
    plan_t_s: float = Field(description="plan time of the last sample the vehicle reached")
    coverage: float = Field(description="covered fraction measured from reported positions")
    setpoints_sent: int
    setpoints_blocked: int
    error: str | None
    events: list[FlightEventOut]
    outcome: str = Field("running", description="completed, cancelled, fence_breach_predicted...")
    fence_action: str = "hold"
    fence_margin_m: float | None = None
    predictive_fence: bool = False
    feedforward: str = Field(
        "none", description="setpoint feed-forward: none, velocity, velocity+acceleration"
    )
    max_excursion_m: float = Field(0.0, description="largest reported excursion outside")
    fence_events: list[FenceEventOut] = Field(default_factory=list)
    limits: dict[str, Any] | None = Field(
        None, description="flown limits (the stricter), with the requested and autopilot's"
    )
    vehicles: list[VehicleFlightOut] | None = Field(
        None, description="a fleet flight: each vehicle's state"
    )
    separation: dict[str, Any] | None = Field(
        None,
        description="a fleet flight: separation_m, vertical_separation_m, min_separation_m, "
        "min_horizontal_m, separation_losses, separation_events (the watch's)",
    )


class FlightList(BaseModel):
    items: list[FlightOut]


class ThreadedSamples:
    """The planner's samples, computed on a thread ahead of the flight (bounded queue), so
    the event loop and the setpoint pump do not wait on a numba block."""

    def __init__(self, planner: Any, maxsize: int = 50_000) -> None:
        self._q: queue.Queue[Any] = queue.Queue(maxsize=maxsize)
        self._stop = threading.Event()
        self._planner = planner
        threading.Thread(target=self._produce, name="flight-plan", daemon=True).start()

    def _produce(self) -> None:
        try:
            for s in self._planner.samples():
                while not self._stop.is_set():
                    try:
                        self._q.put(s, timeout=0.5)
                        break
                    except queue.Full:
                        continue
                if self._stop.is_set():
                    return
        except Exception as exc:  # noqa: BLE001 - handed to the consumer
            self._q.put(exc)
        self._q.put(_SENTINEL)

    async def ready(self, timeout_s: float = 120.0) -> None:
        """Wait (without blocking the loop) until the first sample is there."""
        end = time.monotonic() + timeout_s
        while self._q.empty() and time.monotonic() < end:
            await asyncio.sleep(0.02)

    def close(self) -> None:
        self._stop.set()

    def __iter__(self) -> Iterator[Any]:
        try:
            while True:
                item = self._q.get(timeout=60.0)
                if item is _SENTINEL:
                    return
                if isinstance(item, Exception):
                    raise item
                yield item
        finally:
            self._stop.set()


class Flight:
    """One flight: the streamer task plus live coverage from the reported positions."""

    def __init__(
        self,
        mission_id: str,
        body: FlightCreate,
        inputs: Any,
        planner: Any,
        default_signing_key_hex: str | None = None,
        store: Any = None,
        fence: Any = None,
    ) -> None:
        self.store = store

        key_hex = body.signing_key_hex or default_signing_key_hex
        self.signing_key = bytes.fromhex(key_hex) if key_hex else None
        self.id = secrets.token_hex(8)
        self.mission_id = mission_id
        self.body = body
        self.inputs = inputs
        self.planner = planner
        self.status = "connecting"
        self.error: str | None = None
        self.drone: Any = None
        self.flight: Any = None
        self.t0 = time.monotonic()
        self.grid = CoverageGrid(inputs.env, inputs.sensor)
        self._cov_index = 0
        self._cov_prev: tuple[float, float] | None = None
        self.task: asyncio.Task[None] | None = None
        self._cancelled = False
        self._samples: ThreadedSamples | None = None
        self.fence = fence
        self.limits: Any = None  # FlownLimits once read

    def origin(self) -> Any:
        # in-function: uavchaos.mavlink (pymavlink) costs ~0.3 s of service start-up
        from uavchaos.mavlink.geo import GeoOrigin

        o = self.inputs.origin
        return None if o is None else GeoOrigin(o.lat_deg, o.lon_deg, o.alt_m)

    async def run(self) -> None:
        # in-function: uavchaos.mavlink (pymavlink) costs ~0.3 s of service start-up
        from uavchaos.mavlink import Drone, FlightConfig, MavlinkError, OffboardFlight

        body = self.body
        try:
            self.drone = await Drone.connect(
                body.connection,
                heartbeat_timeout_s=body.heartbeat_timeout_s,
                signing_key=self.signing_key,
            )
            from uavchaos.mavlink import FlightEvent, flown_limits

            ap_limits = await self.drone.read_limits() if body.autopilot_limits else None
            veh = self.inputs.vehicle
            self.limits = flown_limits(
                body.max_accel_mps2 or float(veh.max_accel_mps2),
                body.max_jerk_mps3 or veh.max_jerk_mps3,
                veh.max_speed_mps,
                ap_limits,
            )
            cfg = FlightConfig(
                rate_hz=body.rate_hz,
                frame=body.frame,
                origin=self.origin(),
                end_action=body.end_action,
                geofence=self.inputs.env.contains,
                link_timeout_s=body.link_timeout_s,
                velocity_feedforward=body.velocity_feedforward,
                fence=self.fence,
                fence_action=body.fence_action,
                max_accel_mps2=self.limits.max_accel_mps2,
                max_jerk_mps3=self.limits.max_jerk_mps3,
            )
            samples = ThreadedSamples(self.planner)
            self._samples = samples
            await samples.ready()
            self.flight = OffboardFlight(self.drone, samples, cfg)
            vmax = self.limits.max_speed_mps
            if vmax is not None and vmax < float(veh.speed_mps):
                # the plan is fixed: it is flown as it is, the autopilot caps the speed
                self.flight.report.events.append(
                    FlightEvent(
                        time.monotonic(),
                        "speed_limit",
                        f"the autopilot's speed limit {vmax:g} m/s is below the mission's "
                        f"{float(veh.speed_mps):g} m/s: the vehicle will lag the plan",
                    )
                )
            if self._cancelled:
                self.flight.cancel()
            self.status = "flying"
            self.persist()
            saver = asyncio.create_task(self._persist_while_flying())
            try:
                report = await self.flight.run()
            finally:
                saver.cancel()
            if report.outcome.startswith("fence"):
                self.status = "failed"
                self.error = f"the fence ended the flight: {report.outcome} ({body.fence_action})"
            else:
                self.status = "cancelled" if report.outcome == "cancelled" else "completed"
        except asyncio.CancelledError:
            self.status = "cancelled"
            raise
        except (MavlinkError, InvalidInputError, OSError) as exc:
            self.status = "failed"
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            if self._samples is not None:
                self._samples.close()
            if self.drone is not None:
                await self.drone.close()
            self.persist()

    async def _persist_while_flying(self) -> None:
        while True:
            await asyncio.sleep(PERSIST_INTERVAL_S)
            self.persist()

    def persist(self) -> None:
        """Write the flight's current state to the database (no-op without a store)."""
        if self.store is None:
            return
        try:
            self.store.put_flight(
                self.id, self.mission_id, self.status, self.out().model_dump(mode="json")
            )
        except Exception:  # the record is a convenience: never fail the flight for it
            log.exception("flight %s: could not store its state", self.id)

    def cancel(self) -> None:
        self._cancelled = True
        if self.flight is not None:
            self.flight.cancel()
        elif self.task is not None:
            self.task.cancel()

    def coverage(self) -> float:
        """Incrementally add the newly reported positions to the coverage grid."""
        if self.flight is None:
            return 0.0
        pts = self.flight.report.reported[self._cov_index :]
        if pts:
            n = np.array([p[1] for p in pts])
            e = np.array([p[2] for p in pts])
            self.grid.add_path(n, e, self._cov_prev)
            self._cov_prev = (float(n[-1]), float(e[-1]))
            self._cov_index += len(pts)
        return float(self.grid.fraction)

    def out(self) -> FlightOut:
        return FlightOut(
            id=self.id,
            mission_id=self.mission_id,
            connection=self.body.connection or "",
            status=self.status,  # type: ignore[arg-type]
            coverage=self.coverage(),
            error=self.error,
            fence_action=self.body.fence_action,
            fence_margin_m=None if self.fence is None else self.fence.margin_m,
            limits=None if self.limits is None else self.limits.as_dict(),
            **vehicle_view(self.drone, self.flight, self.t0),
        )


def vehicle_view(drone: Any, flight: Any, t0: float) -> dict[str, Any]:
    """The state of one vehicle's link and OffboardFlight (either may be None yet):
    phase, autopilot, link, mode, armed, position, progress, events, outcome, fence."""
    tel = drone.telemetry if drone is not None else None
    st = flight.status() if flight is not None else {}
    pos = None
    if st.get("north_m") is not None and tel is not None:
        lat = tel.lat_deg if math.isfinite(tel.lat_deg) else None
        lon = tel.lon_deg if math.isfinite(tel.lon_deg) else None
        alt = tel.alt_m if math.isfinite(tel.alt_m) else None
        pos = Position(
            north_m=st["north_m"],
            east_m=st["east_m"],
            down_m=st["down_m"],
            lat_deg=lat,
            lon_deg=lon,
            alt_m=alt,
        )
    rep = flight.report if flight is not None else None
    events, fence_events = [], []
    if rep is not None:
        events = [
            FlightEventOut(t_s=round(e.t_s - t0, 3), kind=e.kind, detail=e.detail)
            for e in rep.events[-30:]
        ]
        fence_events = [
            FenceEventOut(**{**e.as_dict(), "t_s": round(e.t_s - t0, 3)})
            for e in rep.fence_events[-100:]
        ]
    return {
        "phase": st.get("phase", "idle"),
        "autopilot": str(drone.flavour) if drone and drone.flavour else None,
        "link_up": bool(st.get("link_up", False)),
        "mode": tel.mode if tel is not None else "",
        "armed": bool(tel.armed) if tel is not None else False,
        "position": pos,
        "plan_t_s": float(st.get("reached_t_s", 0.0)),
        "setpoints_sent": int(st.get("setpoints_sent", 0)),
        "setpoints_blocked": int(st.get("setpoints_blocked", 0)),
        "events": events,
        "outcome": rep.outcome if rep is not None else "running",
        "predictive_fence": bool(rep.predictive_fence) if rep is not None else False,
        "feedforward": rep.feedforward if rep is not None else "none",
        "max_excursion_m": float(rep.max_excursion_m) if rep is not None else 0.0,
        "fence_events": fence_events,
    }


def _flights(request: Request) -> dict[str, Flight]:
    state = request.app.state
    if not hasattr(state, "flights"):
        state.flights = {}
    return state.flights


def _not_found(flight_id: str) -> HTTPException:
    return HTTPException(
        status_code=404,
        detail=[
            {"loc": ["path", "flight_id"], "msg": f"no flight {flight_id}", "type": "not_found"}
        ],
    )


FlightIdPath = Annotated[str, Path(pattern="^[0-9a-f]{16}$", description="flight id")]


@router.post(
    "/{mission_id}/flights",
    status_code=201,
    response_model=FlightOut,
    summary="Fly the mission on a MAVLink vehicle (PX4 OFFBOARD / ArduPilot GUIDED)",
    responses=responses(401, 404, 422, 429),
)
async def create_flight(
    body: FlightCreate,
    row: MissionRowDep,
    registry: RegistryDep,
    settings: SettingsDep,
    request: Request,
) -> FlightOut:
    # in-function: uavchaos.mavlink (pymavlink) costs ~0.3 s of service start-up
    from uavchaos.mavlink import parse_connection

    inputs = registry.inputs_for(row)
    if inputs.fleet is None:
        if body.connection is None:
            raise InvalidInputError("connection", "is required (the vehicle's link)")
        for name in ("connections", "sysids", "sysid_base"):
            if getattr(body, name) is not None:
                raise InvalidInputError(name, "is for fleet missions (vehicles: [...])")
        if body.shared_link:
            raise InvalidInputError("shared_link", "is for fleet missions (vehicles: [...])")
        if body.end_action == "hold":
            raise InvalidInputError("end_action", "hold is for fleet flights: land or rtl")
        parse_connection(body.connection)  # 422 on a bad string (InvalidInputError)
    if inputs.stop.endless:
        raise InvalidInputError(
            "stop",
            "an endless (patrol) mission cannot be flown; "
            "create one with a coverage target or max_time_s",
        )
    if body.frame == "global" and inputs.origin is None:
        raise InvalidInputError("frame", "frame 'global' needs a mission with an origin")
    flights = _flights(request)
    active = [f for f in flights.values() if f.status in ("connecting", "flying")]
    if len(active) >= MAX_FLIGHTS:
        raise LimitExceeded(429, "", f"{MAX_FLIGHTS} flights are active")
    from uavchaos.mavlink.fence import Fence

    store = request.app.state.store
    flight: Flight
    if inputs.fleet is not None:  # a fleet: every vehicle (service/fleet_flight.py)
        # in-function: service.fleet_flight imports this module
        from service.fleet_flight import FleetMissionFlight

        planner = await run_in_threadpool(registry.factory, inputs)
        flight = FleetMissionFlight(
            row.id, body, inputs, planner, settings.mavlink_signing_key_hex, store
        )
    else:
        # 422 naming fence_margin_m when the margin is not below the plan's edge offset
        fence = Fence.from_environment(
            inputs.env,
            body.fence_margin_m,
            boundary_offset_m=inputs.config.boundary_offset_m,
            obstacle_clearance_m=inputs.config.obstacle_clearance_m,
        )
        planner = await run_in_threadpool(registry.factory, inputs)
        flight = Flight(
            row.id, body, inputs, planner, settings.mavlink_signing_key_hex, store, fence
        )
    finished = [k for k, f in flights.items() if f.status not in ("connecting", "flying")]
    for k in finished[: max(0, len(finished) - MAX_FINISHED_IN_MEMORY + 1)]:
        del flights[k]  # their last state is in the database
    flights[flight.id] = flight
    flight.persist()
    flight.task = asyncio.create_task(flight.run())
    return flight.out()


def latest_flight(request: Request, mission_id: str) -> FlightOut | None:
    """The mission's most recently created flight (live state when this process flies
    it, else the stored one); None when it has none."""
    stored = request.app.state.store.flights(mission_id)  # oldest first, live ones too
    live = _flights(request)
    if stored:
        flight = live.get(stored[-1].get("id", ""))
        if flight is not None:
            return flight.out()
        try:
            return FlightOut.model_validate(stored[-1])
        except ValueError:
            return None
    mine = [f for f in live.values() if f.mission_id == mission_id]
    return mine[-1].out() if mine else None


def _stored_one(request: Request, mission_id: str, flight_id: str) -> FlightOut | None:
    return next((f for f in _stored(request, mission_id) if f.id == flight_id), None)


def _stored(request: Request, mission_id: str) -> list[FlightOut]:
    """The mission's flights known only to the database (earlier processes, evicted)."""
    live = _flights(request)
    out = []
    for state in request.app.state.store.flights(mission_id):
        if state.get("id") not in live:
            try:
                out.append(FlightOut.model_validate(state))
            except ValueError:  # a record written by an incompatible version
                continue
    return out


@router.get(
    "/{mission_id}/flights",
    response_model=FlightList,
    summary="Flights of a mission",
    responses=responses(401, 404),
)
async def list_flights(row: MissionRowDep, request: Request) -> FlightList:
    live = [f.out() for f in _flights(request).values() if f.mission_id == row.id]
    return FlightList(items=_stored(request, row.id) + live)


@router.get(
    "/{mission_id}/flights/{flight_id}",
    response_model=FlightOut,
    summary="Link state, mode, armed, reported position and coverage of a flight",
    responses=responses(401, 404),
)
async def get_flight(row: MissionRowDep, flight_id: FlightIdPath, request: Request) -> FlightOut:
    flight = _flights(request).get(flight_id)
    if flight is None and (stored := _stored_one(request, row.id, flight_id)) is not None:
        return stored
    if flight is None or flight.mission_id != row.id:
        raise _not_found(flight_id)
    return flight.out()


@router.delete(
    "/{mission_id}/flights/{flight_id}",
    response_model=FlightOut,
    status_code=202,
    summary="End the flight (the vehicle lands or returns, as configured)",
    responses=responses(401, 404),
)
async def end_flight(row: MissionRowDep, flight_id: FlightIdPath, request: Request) -> FlightOut:
    flight = _flights(request).get(flight_id)
    if flight is None and (stored := _stored_one(request, row.id, flight_id)) is not None:
        return stored  # already over (an earlier process, or finished)
    if flight is None or flight.mission_id != row.id:
        raise _not_found(flight_id)
    flight.cancel()
    with contextlib.suppress(Exception):
        await asyncio.sleep(0)
    return flight.out()
