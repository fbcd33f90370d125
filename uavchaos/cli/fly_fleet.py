"""``uavchaos fly --vehicles N | --fleet FILE``: fly a fleet mission (issue 12).

The flags of ``uavchaos fly`` give every vehicle's defaults (speed, altitude, limits,
sensor); a fleet file (the format of ``uavchaos plan --fleet``) overrides them per vehicle.
Connections: one ``--connect`` per vehicle, or one base connection whose port is vehicle
0's (vehicle k on port + k, as ``python -m sitl_mock --count N`` serves them), or with
``--shared-link`` one connection carrying every vehicle (``sitl_mock --shared-link``). System ids:
``--sysid`` per vehicle or ``--sysid-base B`` (vehicle k: B + k); without them any id is
taken, but two links answering with one id are an error. Each vehicle starts where it
stands (its reported position; a fleet file's ``start_ne`` must agree to within
``--start-tolerance``). The plan is the :class:`~uavchaos.planning.fleet.FleetPlanner`'s
with each vehicle's flown limits (the stricter of its own and its autopilot's); the
flight is :class:`~uavchaos.mavlink.fleet.FleetFlight` (per-part fences, separation
watch). See docs/fleet.md, "Flying a fleet".
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import math
import sys
from typing import Any

from uavchaos.cli import CLIError
from uavchaos.errors import InvalidInputError


def _connections(args: argparse.Namespace, n: int) -> list[str]:
    from uavchaos.mavlink import parse_connection

    conns = list(args.connect)
    for c in conns:
        parse_connection(c)
    if args.shared_link:
        if len(conns) != 1:
            raise InvalidInputError("--connect", "--shared-link takes one connection")
        return conns * n
    if len(conns) == n:
        return conns
    if len(conns) != 1:
        raise InvalidInputError(
            "--connect", f"give one per vehicle ({n}) or one base connection, got {len(conns)}"
        )
    ep = parse_connection(conns[0])
    if ep.kind == "serial" or ep.port == 0:
        raise InvalidInputError(
            "--connect", "a base connection needs a port (vehicle k on port + k); or give one each"
        )
    if ep.port + n - 1 > 65535:
        raise InvalidInputError("--connect", f"ports {ep.port}..{ep.port + n - 1} exceed 65535")
    return [f"{ep.kind}://{ep.host}:{ep.port + k}" for k in range(n)]


def _sysids(args: argparse.Namespace, n: int) -> list[int | None]:
    if args.sysid and args.sysid_base is not None:
        raise CLIError("give --sysid (one per vehicle) or --sysid-base, not both")
    if args.sysid_base is not None:
        b = args.sysid_base
        if not (1 <= b and b + n - 1 <= 255):
            raise InvalidInputError("--sysid-base", f"ids {b}..{b + n - 1} must be in 1..255")
        return [b + k for k in range(n)]
    if not args.sysid:
        return [None] * n
    if len(args.sysid) != n:
        raise InvalidInputError("--sysid", f"give one per vehicle: {len(args.sysid)} for {n}")
    seen: dict[int, int] = {}
    for k, s in enumerate(args.sysid):
        if not 1 <= s <= 255:
            raise InvalidInputError(f"--sysid vehicles[{k}].sysid", f"must be 1..255, got {s}")
        if s in seen:
            raise InvalidInputError(
                f"--sysid vehicles[{k}].sysid", f"system id {s} is also vehicles[{seen[s]}]'s"
            )
        seen[s] = k
    return list(args.sysid)


def _items(args: argparse.Namespace) -> tuple[str, list[Any]]:
    from uavchaos.cli.plan import load_json
    from uavchaos.planning.fleet import MAX_VEHICLES

    if args.vehicles is not None and args.fleet is not None:
        raise CLIError("give either --vehicles N or --fleet FILE, not both")
    if args.vehicles is not None:
        if not 1 <= args.vehicles <= MAX_VEHICLES:
            raise InvalidInputError(
                "--vehicles", f"must be 1 to {MAX_VEHICLES}, got {args.vehicles}"
            )
        return "--vehicles", [{}] * args.vehicles
    items = load_json(args.fleet, "--fleet")
    if not isinstance(items, list) or not 1 <= len(items) <= MAX_VEHICLES:
        raise InvalidInputError("--fleet vehicles", f"must be a list of 1 to {MAX_VEHICLES}")
    return "--fleet", items


def _prepare(args: argparse.Namespace) -> tuple[Any, ...]:
    """Everything checked and built before connecting: (flag, items, env, sensor, conns,
    sysids, fleet_options, base FlightConfig, signing key, PlannerConfig). Bad input is
    an error naming the flag, before anything is connected or flown."""
    from uavchaos.cli.fly import _check_limits, _environment, _vehicle, planner_config
    from uavchaos.cli.plan import fleet_planner_options
    from uavchaos.mavlink import FlightConfig, parse_origin
    from uavchaos.planning.fleet.specs import vehicle_specs
    from uavchaos.planning.types import Sensor

    if args.samples:
        raise CLIError("a fleet is planned here: give --preset or --area, not --samples")
    if args.mode != "offboard":
        raise CLIError("--mode mission is not available with a fleet (offboard only)")
    if args.end == "rtl":
        raise CLIError("--end rtl is not available with a fleet (RTL climbs through the layers)")
    if args.no_geofence:
        raise CLIError("a fleet always flies with its fences (--no-geofence refused)")
    if not (math.isfinite(args.start_tolerance) and args.start_tolerance > 0):
        raise InvalidInputError("--start-tolerance", f"must be > 0, got {args.start_tolerance}")
    if not (math.isfinite(args.link_timeout) and args.link_timeout > 0):
        raise CLIError("--link-timeout must be > 0")
    flag, items = _items(args)
    n = len(items)
    conns = _connections(args, n)
    sysids = _sysids(args, n)
    if args.shared_link and None in sysids:
        raise InvalidInputError(
            "--shared-link", "the vehicles of one link are told apart by --sysid / --sysid-base"
        )
    # the fleet options of `uavchaos plan` (strategy, goal rule, lane windows,
    # deconfliction), with the strategy's policies checked
    fleet_options = fleet_planner_options(args)
    _check_limits(args)
    # every planner flag, as for one vehicle (the product default when none is given),
    # validated before connecting
    config = planner_config(args)
    env = _environment(args)
    origin = parse_origin(args.origin, "--origin") if args.origin else None
    key = None
    if args.signing_key:
        try:
            key = bytes.fromhex(args.signing_key)
        except ValueError:
            key = b""
        if len(key) != 32:
            raise CLIError("--signing-key must be 64 hex characters (32 bytes)")
    sensor = Sensor(range_m=args.sensing_range, model="footprint")
    try:  # the file's entries, before connecting (starts: where the vehicles stand)
        vehicle_specs(items, _vehicle(args), sensor, [(0.0, 0.0)] * n)
    except InvalidInputError as exc:
        raise InvalidInputError(f"{flag} {exc.field}", exc.reason) from None
    base = FlightConfig(
        rate_hz=args.rate,
        frame=args.frame,
        origin=origin,
        end_action="none",
        link_timeout_s=args.link_timeout,
        fence_action=args.fence_action,
        max_accel_mps2=args.max_accel,
        max_jerk_mps3=args.max_jerk,
    )
    return flag, items, env, sensor, conns, sysids, fleet_options, base, key, config


def run_fleet(args: argparse.Namespace) -> int:
    from uavchaos.mavlink import MavlinkError

    prepared = _prepare(args)
    try:
        summary = asyncio.run(_fly(args, *prepared))
    except MavlinkError as exc:
        sys.stderr.write(f"uavchaos fly: flight failed: {exc}\n")
        return 1
    if args.json:
        import json

        print(json.dumps(summary))
    else:
        flat = {
            k: (len(v) if isinstance(v, list) else v)
            for k, v in summary.items()
            if not isinstance(v, dict) and k != "vehicles"
        }
        print(", ".join(f"{k}={v}" for k, v in flat.items()))
        for v in summary["vehicles"]:
            line = {k: (len(x) if isinstance(x, list) else x) for k, x in v.items()}
            line["start_ne"] = ",".join(f"{c:g}" for c in v["start_ne"])
            print("  " + ", ".join(f"{k}={x}" for k, x in line.items()))
    if summary["outcome"] != "completed":
        bad = [v for v in summary["vehicles"] if v["outcome"] != "completed" or v["error"]]
        first = bad[0] if bad else {"vehicle": "?", "outcome": summary["outcome"], "error": ""}
        why = first["error"] or first["outcome"]
        sys.stderr.write(
            f"uavchaos fly: flight failed: vehicle {first['vehicle']}: {why} "
            f"({len(bad)} of {len(summary['vehicles'])} vehicles did not complete)\n"
        )
        return 1
    return 0


def standing_specs(
    args: argparse.Namespace,
    flag: str,
    items: list[Any],
    sensor: Any,
    standing: list[tuple[float, float]],
) -> list[Any]:
    """The VehicleSpecs of the fleet standing at ``standing`` (reported positions, plan
    frame): the flags' vehicle and sensor with the file's entries; a fleet file's
    ``start_ne`` must be within ``--start-tolerance`` of where its vehicle stands."""
    from uavchaos.cli.fly import _vehicle
    from uavchaos.planning.fleet import VehicleSpec
    from uavchaos.planning.fleet.specs import vehicle_specs

    for k, item in enumerate(items):
        if isinstance(item, dict) and "start_ne" in item:
            want = tuple(float(v) for v in item["start_ne"])
            d = math.dist(want, standing[k])
            if d > args.start_tolerance:
                raise InvalidInputError(
                    f"{flag} vehicles[{k}].start_ne",
                    f"the vehicle stands at ({standing[k][0]:.1f}, {standing[k][1]:.1f}), "
                    f"{d:.1f} m from {list(want)} (> --start-tolerance "
                    f"{args.start_tolerance:g} m): move it, or drop start_ne",
                )
    try:
        specs = vehicle_specs(items, _vehicle(args), sensor, standing)
    except InvalidInputError as exc:
        raise InvalidInputError(f"{flag} {exc.field}", exc.reason) from None
    return [VehicleSpec(s.vehicle, s.sensor, standing[k]) for k, s in enumerate(specs)]


def plan_fleet(
    args: argparse.Namespace,
    flag: str,
    env: Any,
    specs: list[Any],
    config: Any,
    fleet_options: dict[str, Any],
) -> tuple[Any, Any]:
    """The FleetPlanner the fleet flies and its FleetPlan (streams, part fences,
    separation), with the fleet options of the flags (``plan.fleet_planner_options``:
    strategy, goal rule, lane windows, deconfliction). No connection: ``_fly`` calls it
    with the specs at the reported positions and the autopilots' limits; a test or a dry
    run can call it with :func:`standing_specs` alone. Bad input names the flag."""
    from uavchaos.mavlink.fleet import FleetPlan
    from uavchaos.planning.fleet import FleetPlanner
    from uavchaos.planning.types import StopCondition

    try:
        fp = FleetPlanner(
            env,
            specs,
            config,
            StopCondition(target_coverage=args.target, max_time_s=args.max_time),
            **fleet_options,
        )
        return fp, FleetPlan.from_planner(fp, fence_margin_m=args.fence_margin)
    except InvalidInputError as exc:
        field = exc.field
        if field.endswith("fence_margin_m"):
            raise InvalidInputError("--fence-margin", exc.reason) from None
        raise InvalidInputError(f"{flag} {field}", exc.reason) from None


async def _standing_positions(
    drones: list[Any], frame: str, origin: Any, timeout_s: float
) -> list[tuple[float, float]]:
    """Each vehicle's reported horizontal position in the plan frame."""
    from uavchaos.mavlink.errors import VehicleStateError
    from uavchaos.mavlink.geo import geodetic_to_ned

    async def one(k: int, d: Any) -> tuple[float, float]:
        tel = d.telemetry
        field = "lat_deg" if frame == "global" else "north_m"
        ok = await d.wait_until(lambda: math.isfinite(getattr(tel, field)), timeout_s)
        if not ok:
            raise VehicleStateError(f"vehicle {k} reports no position")
        if frame == "global":
            n, e, _ = geodetic_to_ned(origin, tel.lat_deg, tel.lon_deg, tel.alt_m)
            return (n, e)
        return (float(tel.north_m), float(tel.east_m))

    return list(await asyncio.gather(*(one(k, d) for k, d in enumerate(drones))))


async def _progress(flight: Any, quiet: bool) -> None:
    if quiet:
        return
    while True:
        s = flight.status()
        phases = " ".join(f"{k}:{v['phase']}" for k, v in enumerate(s["vehicles"]))
        sep = s["min_separation_m"]
        sys.stderr.write(f"\r{phases}  min separation {'-' if sep is None else f'{sep:.1f} m'}   ")
        sys.stderr.flush()
        await asyncio.sleep(1.0)


async def _fly(
    args: argparse.Namespace,
    flag: str,
    items: list[Any],
    env: Any,
    sensor: Any,
    conns: list[str],
    sysids: list[int | None],
    fleet_options: dict[str, Any],
    base: Any,
    key: bytes | None,
    config: Any,
) -> dict[str, Any]:
    from uavchaos.mavlink import flown_limits
    from uavchaos.mavlink.fleet import FleetFlight, connect_fleet
    from uavchaos.planning.fleet import VehicleSpec
    from uavchaos.runtime import freeze_long_lived_objects

    try:
        drones = await connect_fleet(
            conns[:1] if args.shared_link else conns,
            sysids=sysids,
            heartbeat_timeout_s=args.heartbeat_timeout,
            signing_key=key,
            shared=args.shared_link,
        )
    except InvalidInputError as exc:
        raise InvalidInputError(f"--connect {exc.field}", exc.reason) from None
    try:
        standing = await _standing_positions(
            drones, args.frame, base.origin, args.heartbeat_timeout
        )
        specs = standing_specs(args, flag, items, sensor, standing)
        ap_limits = (
            [None] * len(drones)
            if args.no_autopilot_limits
            else list(await asyncio.gather(*(d.read_limits() for d in drones)))
        )
        flown = []
        for k, (s, ap) in enumerate(zip(specs, ap_limits, strict=True)):
            v = s.vehicle
            lim = flown_limits(v.max_accel_mps2, v.max_jerk_mps3, v.max_speed_mps, ap)
            flown.append(lim)
            speed = (
                v.speed_mps if lim.max_speed_mps is None else min(v.speed_mps, lim.max_speed_mps)
            )
            try:
                vehicle = dataclasses.replace(
                    v,
                    speed_mps=speed,
                    max_accel_mps2=lim.max_accel_mps2,
                    max_jerk_mps3=lim.max_jerk_mps3,
                    max_speed_mps=lim.max_speed_mps,
                )
            except InvalidInputError as exc:
                raise InvalidInputError(
                    f"{flag} vehicles[{k}].{exc.field.removeprefix('vehicle.')}",
                    f"{exc.reason} (with the autopilot's limits)",
                ) from None
            specs[k] = VehicleSpec(vehicle, s.sensor, s.start_ne)
        # DARP and the planners' set-up off the event loop: the links stay served
        fp, fplan = await asyncio.to_thread(
            plan_fleet, args, flag, env, specs, config, fleet_options
        )
        cfgs = [
            dataclasses.replace(
                c, max_accel_mps2=lim.max_accel_mps2, max_jerk_mps3=lim.max_jerk_mps3
            )
            for c, lim in zip(fplan.configs(base), flown, strict=True)
        ]
        freeze_long_lived_objects()
        flight = FleetFlight(
            drones,
            fplan.streams,
            cfgs,
            separation=fplan.separation,
            area_fence=fplan.area_fence,
            end="land" if args.end == "land" else "hold",
            demux=fplan.demux,
            landing_spots_ne=fplan.starts_ne,
        )
        prog = asyncio.create_task(_progress(flight, args.quiet))
        try:
            rep = await flight.run()
        finally:
            prog.cancel()
            if not args.quiet:
                sys.stderr.write("\n")
    finally:
        await asyncio.gather(*(d.close() for d in drones), return_exceptions=True)

    def r3(v: float | None) -> float | None:
        return None if v is None else round(v, 3)

    out = rep.summary()
    out["strategy"] = fp.strategy.name
    out["lane_windows"] = fp.lane_windows
    out["lane_window_exponent"] = fp.lane_window_exponent
    out["deconfliction"] = {
        "policy": fp.deconfliction.policy,
        "separation_m": fp.deconfliction.separation_m,
        "vertical_separation_m": fp.deconfliction.vertical_separation_m,
    }
    t0 = min((r.send_times_s[0] for r in rep.reports if r.send_times_s), default=0.0)
    for ev in out["separation_events"]:
        ev["t_s"] = round(ev["t_s"] - t0, 3)
    out["vehicles"] = [
        {
            "vehicle": k,
            "sysid": drones[k].target_system,
            "connection": conns[k],
            "autopilot": str(drones[k].flavour),
            "outcome": r.outcome,
            "error": rep.errors[k],
            "start_ne": [round(c, 3) for c in specs[k].start_ne],
            "altitude_m": fp.vehicles_flown[k].altitude_m,
            "speed_mps": fp.vehicles_flown[k].speed_mps,
            "block_steps": fp.planners[k].config.block_steps,
            "max_accel_mps2": flown[k].max_accel_mps2,
            "max_jerk_mps3": flown[k].max_jerk_mps3,
            "limits_from": "request" if ap_limits[k] is None else "request+autopilot",
            "plan_t_s": round(r.reached_t_s, 2),
            "setpoints_sent": r.setpoints_sent,
            "max_excursion_m": round(r.max_excursion_m, 3),
            "max_area_excursion_m": round(rep.vehicle_area_excursion_m[k], 3),
            "min_separation_m": r3(rep.vehicle_min_separation_m[k]),
            "fence_events": [{**e.as_dict(), "t_s": round(e.t_s - t0, 3)} for e in r.fence_events],
            "landed": rep.landed[k],
            "relocated": rep.relocated[k],
        }
        for k, r in enumerate(rep.reports)
    ]
    return out
