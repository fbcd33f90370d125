"""A fleet mission's flight: every vehicle at once (issue 12; docs/fleet.md, "Service").

``POST /v1/missions/{id}/flights`` on a fleet mission starts all vehicles with
:class:`uavchaos.mavlink.fleet.FleetFlight`: one MAVLink link per vehicle (``connections``,
or a base ``connection`` with vehicle k on port + k, the layout of ``python -m sitl_mock
--count N``), each bound to its system id (``sysids`` or ``sysid_base`` + k), each
fenced by its own flown part (predictive), with the separation watch on the reported
positions. The plan is the mission's (the waypoint streams' samples, regenerated from
the seed), so each vehicle must stand at its planned start (``start_tolerance_m``).

The flight's state (stored like a single flight's) has the fleet's figures
(``max_excursion_m``, every vehicle's ``fence_events`` with its index, ``separation``)
and ``vehicles[k]``: link, mode, position, outcome, excursion outside its part and the
area, fence events, closest approach, limits.
"""

from __future__ import annotations

import asyncio
import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from service.routers.flights import (
    FenceEventOut,
    Flight,
    FlightCreate,
    FlightEventOut,
    FlightOut,
    ThreadedSamples,
    VehicleFlightOut,
    vehicle_view,
)
from uavchaos.errors import InvalidInputError
from uavchaos.planning.coverage import CoverageGrid

__all__ = ["FleetMissionFlight", "fleet_links"]


def fleet_links(body: FlightCreate, count: int) -> tuple[list[str], list[int | None]]:
    """Each vehicle's connection string and system id (checked before anything
    connects: 422s naming ``connections``, ``connection``, ``sysids[k]``, ...)."""
    # in-function: uavchaos.mavlink (pymavlink) costs ~0.3 s of service start-up
    from uavchaos.mavlink import parse_connection

    if body.shared_link and body.connections is not None:
        raise InvalidInputError("connections", "a shared link is one connection: connection")
    if body.connections is not None:
        if body.connection is not None:
            raise InvalidInputError("connection", "give connection (a base) or connections")
        if len(body.connections) != count:
            raise InvalidInputError(
                "connections", f"one per vehicle: {len(body.connections)} for {count}"
            )
        for k, c in enumerate(body.connections):
            try:
                parse_connection(c)
            except InvalidInputError as exc:
                raise InvalidInputError(f"connections[{k}]", exc.reason) from None
        conns = list(body.connections)
    elif body.connection is not None:
        ep = parse_connection(body.connection)
        if count > 1 and not body.shared_link and (ep.kind == "serial" or ep.port == 0):
            raise InvalidInputError(
                "connection",
                "a fleet's base connection needs a port (vehicle k on port + k); or give "
                "connections, one per vehicle",
            )
        if ep.port + count - 1 > 65535:
            raise InvalidInputError(
                "connection", f"ports {ep.port}..{ep.port + count - 1} exceed 65535"
            )
        conns = (
            [body.connection]
            if count == 1 or body.shared_link
            else [f"{ep.kind}://{ep.host}:{ep.port + k}" for k in range(count)]
        )
    else:
        raise InvalidInputError("connections", "give connections (one per vehicle) or connection")
    if body.sysids is not None and body.sysid_base is not None:
        raise InvalidInputError("sysid_base", "give sysids or sysid_base, not both")
    sysids: list[int | None] = [None] * count
    if body.sysid_base is not None:
        if body.sysid_base + count - 1 > 255:
            raise InvalidInputError(
                "sysid_base", f"ids {body.sysid_base}..{body.sysid_base + count - 1} pass 255"
            )
        sysids = [body.sysid_base + k for k in range(count)]
    elif body.sysids is not None:
        if len(body.sysids) != count:
            raise InvalidInputError("sysids", f"one per vehicle: {len(body.sysids)} for {count}")
        seen: dict[int, int] = {}
        for k, s in enumerate(body.sysids):
            if s in seen:
                raise InvalidInputError(
                    f"sysids[{k}]", f"system id {s} is also vehicle {seen[s]}'s (sysids[{seen[s]}])"
                )
            seen[s] = k
        sysids = list(body.sysids)
    if body.shared_link and None in sysids:
        raise InvalidInputError(
            "sysids", "the vehicles of a shared link are told apart by sysids or sysid_base"
        )
    return conns, sysids


class FleetMissionFlight(Flight):
    """A fleet flight: the :class:`Flight` interface (``run``, ``cancel``, ``persist``,
    ``out``) over a :class:`~uavchaos.mavlink.fleet.FleetFlight`."""

    def __init__(
        self,
        mission_id: str,
        body: FlightCreate,
        inputs: Any,
        planner: Any,
        default_signing_key_hex: str | None = None,
        store: Any = None,
    ) -> None:
        super().__init__(mission_id, body, inputs, planner, default_signing_key_hex, store)
        # in-function: uavchaos.mavlink (pymavlink) costs ~0.3 s of service start-up
        from uavchaos.mavlink.fleet import FleetPlan

        self.fp = planner.fp  # the FleetPlanner of the mission (not started)
        self.count = self.fp.size
        self.connections, self.sysids = fleet_links(body, self.count)
        if body.end_action == "rtl":
            raise InvalidInputError(
                "end_action",
                "rtl is not available with a fleet (RTL climbs through the other vehicles' "
                "layers); land lands them one at a time, lowest layer first",
            )
        # the merged stream computed on a thread (a bounded queue of blocks): the demux
        # splitting it never runs a numba block on the event loop
        self._threaded = ThreadedSamples(SimpleNamespace(samples=planner.blocks), maxsize=64)
        try:  # 422 naming fence_margin_m when it is not below the plan's edge offset
            self.plan = FleetPlan.from_planner(
                self.fp, fence_margin_m=body.fence_margin_m, blocks=iter(self._threaded)
            )
        except InvalidInputError as exc:
            self._threaded.close()
            if exc.field.endswith("fence_margin_m"):
                raise InvalidInputError("fence_margin_m", exc.reason) from None
            raise
        self.fence = self.plan.fences[0]
        self.fleet: Any = None
        self.drones: list[Any] = []
        self.vehicle_limits: list[Any] = [None] * self.count
        self._cov_prev: list[tuple[float, float] | None] = [None] * self.count
        self._cov_seen = [0] * self.count
        self.grid = CoverageGrid(inputs.env, inputs.sensor)

    async def run(self) -> None:
        # in-function: uavchaos.mavlink (pymavlink) costs ~0.3 s of service start-up
        import dataclasses

        from uavchaos.mavlink import FlightConfig, MavlinkError, flown_limits
        from uavchaos.mavlink.fleet import FleetFlight, connect_fleet

        body = self.body
        try:
            self.drones = await connect_fleet(
                self.connections,
                shared=body.shared_link,
                sysids=self.sysids,
                heartbeat_timeout_s=body.heartbeat_timeout_s,
                signing_key=self.signing_key,
            )
            self.drone = self.drones[0]
            await self._check_starts()
            ap = (
                list(await asyncio.gather(*(d.read_limits() for d in self.drones)))
                if body.autopilot_limits
                else [None] * self.count
            )
            base = FlightConfig(
                rate_hz=body.rate_hz,
                frame=body.frame,
                origin=self.origin(),
                link_timeout_s=body.link_timeout_s,
                velocity_feedforward=body.velocity_feedforward,
                fence_action=body.fence_action,
            )
            cfgs = []
            for k, cfg in enumerate(self.plan.configs(base)):
                veh = self.fp.vehicles_flown[k]
                lim = flown_limits(
                    body.max_accel_mps2 or float(veh.max_accel_mps2),
                    body.max_jerk_mps3 or veh.max_jerk_mps3,
                    veh.max_speed_mps,
                    ap[k],
                )
                self.vehicle_limits[k] = lim
                cfgs.append(
                    dataclasses.replace(
                        cfg, max_accel_mps2=lim.max_accel_mps2, max_jerk_mps3=lim.max_jerk_mps3
                    )
                )
            self.limits = self.vehicle_limits[0]
            self.fleet = FleetFlight(
                self.drones,
                self.plan.streams,
                cfgs,
                separation=self.plan.separation,
                area_fence=self.plan.area_fence,
                end="land" if body.end_action == "land" else "hold",
                demux=self.plan.demux,
                landing_spots_ne=self.plan.starts_ne,
            )
            if self._cancelled:
                self.fleet.cancel()
            self.status = "flying"
            self.persist()
            saver = asyncio.create_task(self._persist_while_flying())
            try:
                report = await self.fleet.run()
            finally:
                saver.cancel()
            if report.outcome == "completed":
                self.status = "completed"
            elif report.outcome == "cancelled":
                self.status = "cancelled"
            else:
                self.status = "failed"
                bad = [
                    k
                    for k, (o, e) in enumerate(zip(report.outcomes, report.errors, strict=True))
                    if o != "completed" or e is not None
                ]
                k = bad[0] if bad else 0
                self.error = f"vehicle {k}: {report.errors[k] or report.outcomes[k]}"
        except asyncio.CancelledError:
            self.status = "cancelled"
            raise
        except (MavlinkError, InvalidInputError, OSError) as exc:
            self.status = "failed"
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self._threaded.close()
            await asyncio.gather(*(d.close() for d in self.drones), return_exceptions=True)
            self.persist()

    async def _check_starts(self) -> None:
        """Each vehicle stands at its planned start (within ``start_tolerance_m``): the
        plan's vertical take-off there is what the deconfliction assumes."""
        from uavchaos.mavlink.errors import VehicleStateError
        from uavchaos.mavlink.geo import geodetic_to_ned

        tol = self.body.start_tolerance_m

        async def one(k: int, d: Any) -> None:
            tel = d.telemetry
            field = "lat_deg" if self.body.frame == "global" else "north_m"
            timeout = self.body.heartbeat_timeout_s
            if not await d.wait_until(lambda: math.isfinite(getattr(tel, field)), timeout):
                raise VehicleStateError(f"vehicle {k} reports no position")
            if self.body.frame == "global":
                n, e, _ = geodetic_to_ned(self.origin(), tel.lat_deg, tel.lon_deg, tel.alt_m)
            else:
                n, e = float(tel.north_m), float(tel.east_m)
            want = self.fp.vehicles[k].start_ne
            dist = math.dist(want, (n, e))
            if dist > tol:
                raise InvalidInputError(
                    f"vehicles[{k}].start",
                    f"vehicle {k} stands at ({n:.1f}, {e:.1f}), {dist:.1f} m from its planned "
                    f"start {list(want)} (> start_tolerance_m {tol:g}): move it there, or "
                    "create the mission with the starts where the vehicles stand",
                )

        await asyncio.gather(*(one(k, d) for k, d in enumerate(self.drones)))

    def cancel(self) -> None:
        self._cancelled = True
        if self.fleet is not None:
            self.fleet.cancel()
        elif self.task is not None:
            self.task.cancel()

    def coverage(self) -> float:
        """The combined coverage of every vehicle's reported positions (mission grid)."""
        if self.fleet is None:
            return 0.0
        for k, f in enumerate(self.fleet.flights):
            pts = f.report.reported[self._cov_seen[k] :]
            if pts:
                n = np.array([p[1] for p in pts])
                e = np.array([p[2] for p in pts])
                self.grid.add_path(n, e, self._cov_prev[k])
                self._cov_prev[k] = (float(n[-1]), float(e[-1]))
                self._cov_seen[k] += len(pts)
        return float(self.grid.fraction)

    def out(self) -> FlightOut:
        t0 = self.t0
        fleet = self.fleet
        vehicles: list[VehicleFlightOut] = []
        fence_events: list[FenceEventOut] = []
        events: list[FlightEventOut] = []
        watch = None if fleet is None else fleet.watch
        rep = None if fleet is None else fleet.report
        for k in range(self.count):
            drone = self.drones[k] if k < len(self.drones) else None
            flight = None if fleet is None else fleet.flights[k]
            view = vehicle_view(drone, flight, t0)
            for ev in view["fence_events"]:
                fence_events.append(ev.model_copy(update={"vehicle": k}))
            events += [ev.model_copy(update={"vehicle": k}) for ev in view["events"]]
            vmin = None
            if watch is not None and math.isfinite(watch.vehicle_min_separation_m[k]):
                vmin = float(watch.vehicle_min_separation_m[k])
            lim = self.vehicle_limits[k]
            vehicles.append(
                VehicleFlightOut(
                    vehicle=k,
                    connection=self.connections[0 if self.body.shared_link else k],
                    sysid=self.sysids[k]
                    if drone is None or drone.target_system is None
                    else int(drone.target_system),
                    start_ne=list(self.fp.vehicles[k].start_ne),
                    altitude_m=float(self.fp.vehicles_flown[k].altitude_m),
                    error=None if rep is None else rep.errors[k],
                    max_area_excursion_m=0.0 if rep is None else rep.vehicle_area_excursion_m[k],
                    min_separation_m=vmin,
                    landed=False if rep is None else bool(rep.landed[k]),
                    relocated=False if rep is None else bool(rep.relocated[k]),
                    limits=None if lim is None else lim.as_dict(),
                    **{key: v for key, v in view.items() if key != "events"},
                )
            )
        outcome = "running" if rep is None or rep.outcome == "running" else rep.outcome
        if fleet is not None and self.status in ("completed", "failed", "cancelled"):
            outcome = rep.outcome if rep.outcome != "running" else self.status
        separation: dict[str, Any] = {
            "separation_m": self.plan.separation.separation_m,
            "vertical_separation_m": self.plan.separation.vertical_separation_m,
            "min_separation_m": None,
            "min_horizontal_m": None,
            "separation_losses": 0,
            "separation_events": [],
        }
        if watch is not None:
            separation.update(
                min_separation_m=(
                    float(watch.min_separation_m) if math.isfinite(watch.min_separation_m) else None
                ),
                min_horizontal_m=(
                    float(watch.min_horizontal_m) if math.isfinite(watch.min_horizontal_m) else None
                ),
                separation_losses=int(watch.losses),
                separation_events=[
                    {**e.as_dict(), "t_s": round(e.t_s - t0, 3)} for e in list(watch.events)[-100:]
                ],
            )
        first = vehicles[0]
        return FlightOut(
            id=self.id,
            mission_id=self.mission_id,
            connection=self.connections[0],
            status=self.status,  # type: ignore[arg-type]
            phase=first.phase,
            autopilot=first.autopilot,
            link_up=all(v.link_up for v in vehicles),
            mode=first.mode,
            armed=any(v.armed for v in vehicles),
            position=first.position,
            plan_t_s=min(v.plan_t_s for v in vehicles),
            coverage=self.coverage(),
            setpoints_sent=sum(v.setpoints_sent for v in vehicles),
            setpoints_blocked=sum(v.setpoints_blocked for v in vehicles),
            error=self.error,
            events=sorted(events, key=lambda e: e.t_s)[-30:],
            outcome=outcome,
            fence_action=self.body.fence_action,
            fence_margin_m=self.fence.margin_m,
            predictive_fence=all(v.predictive_fence for v in vehicles),
            feedforward=first.feedforward,
            max_excursion_m=max(v.max_excursion_m for v in vehicles),
            fence_events=fence_events[-100:],
            limits=first.limits,
            vehicles=vehicles,
            separation=separation,
        )
