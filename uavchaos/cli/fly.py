"""``uavchaos fly``: fly a plan on a PX4 / ArduPilot vehicle (or ``python -m sitl_mock``).

Examples::

    python -m sitl_mock --flavour px4 --port 14580 --remote 127.0.0.1:14540 &
    uavchaos fly --connect udpin://127.0.0.1:14540 --preset 50m-0obs --speed 5 \\
        --altitude 10 --max-time 120
    uavchaos plan --preset 50m-0obs --max-time 60 --out out/plan.ndjson
    uavchaos fly --connect udpout://127.0.0.1:14580 --samples out/plan.ndjson --rate 20
    uavchaos fly --connect tcp://127.0.0.1:5760 --preset 50m-0obs --mode mission \\
        --origin 47.3977,8.5456,488

Planner: with no planner flag but ``--seed``, ``fly`` plans with the product default
``--unpredictability high`` (declared in uavchaos/planning/options.py,
docs/unpredictability.md "The shipped default"); any planner flag (``--system``,
``--techniques``, ``--c`` ...) plans exactly the flags, and ``--unpredictability none``
is the thesis' standard Arnold.

Vehicle model: ``--model multicopter`` (default) plans with the acceleration and jerk
limits, read after connecting from the autopilot (PX4 MPC_ACC_HOR, MPC_XY_VEL_MAX,
MPC_JERK_AUTO; ArduPilot WPNAV_ACCEL, WPNAV_SPEED, PSC_JERK_XY) and capped by
``--max-accel`` / ``--max-jerk`` / ``--speed`` (the stricter wins; ``--no-autopilot-limits``
skips the read). The area is also a predictive fence (``--fence-margin``,
``--fence-action``): see docs/mavlink.md.

A fleet (issue 12, docs/fleet.md "Flying a fleet"): ``--vehicles N`` or ``--fleet
fleet.json`` (the format of ``uavchaos plan --fleet``) with the fleet options of ``uavchaos
plan`` (``--strategy partition|shared``, ``--goal-radius-m``, ``--goal-rule``,
``--lane-windows``, ``--deconfliction``, ...) and one ``--connect`` per vehicle,
or one ``--connect`` whose port is the base (vehicle k on port + k, as ``python -m
sitl_mock --count N`` serves them); ``--sysid`` (repeatable) or ``--sysid-base B``
name the system ids; each vehicle starts where it stands::

    python -m sitl_mock --count 4 --port 14580 --remote 127.0.0.1:14540 \\
        --start 4,4 --start 46,4 --start 46,46 --start 4,46
    uavchaos fly --vehicles 4 --connect udpin://127.0.0.1:14540 --sysid-base 1 \\
        --preset 50m-1obs --speed 6 --altitude 5 --max-time 60

(``--shared-link``: one ``--connect`` carries every vehicle, told apart by system id.)

Exit codes: 0 flown, 1 the flight failed (mode taken over, link lost, command refused,
the fence ended it: one line on stderr), 2 bad input.
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import json
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from uavchaos.cli import CLIError
from uavchaos.errors import InvalidInputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fly",
        help="fly a plan over MAVLink (PX4 OFFBOARD / ArduPilot GUIDED, or AUTO mission)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--connect",
        required=True,
        action="append",
        help="udpin://HOST:PORT, udpout://HOST:PORT, tcp://HOST:PORT, serial:DEV:BAUD; a "
        "fleet: one per vehicle, or one whose port is the base (vehicle k: port + k)",
    )
    fleet = p.add_argument_group("fleet (docs/fleet.md, Flying a fleet)")
    fleet.add_argument(
        "--vehicles", type=int, metavar="N", help="N identical vehicles from the flags"
    )
    fleet.add_argument(
        "--fleet",
        type=Path,
        metavar="FLEET.json",
        help="JSON list of vehicles, as for `uavchaos plan --fleet`",
    )
    fleet.add_argument(
        "--sysid",
        type=int,
        action="append",
        metavar="ID",
        help="system id of vehicle k (repeatable, in vehicle order)",
    )
    fleet.add_argument("--sysid-base", type=int, metavar="B", help="vehicle k has system id B + k")
    fleet.add_argument(
        "--shared-link",
        action="store_true",
        help="one --connect carries every vehicle, told apart by --sysid / --sysid-base",
    )
    from uavchaos.cli.plan import add_fleet_flags

    add_fleet_flags(fleet)  # --strategy ... --vertical-separation, as for `uavchaos plan`
    fleet.add_argument(
        "--start-tolerance",
        type=float,
        default=2.0,
        metavar="M",
        help="a fleet file's start_ne must be this close to where the vehicle stands",
    )
    src = p.add_argument_group("plan (one of --samples, --preset, --area)")
    src.add_argument("--samples", type=Path, help="samples file from `uavchaos plan --out`")
    src.add_argument("--preset", help="thesis layout, e.g. 50m-0obs")
    src.add_argument("--area", type=Path, help="GeoJSON area (also the geofence)")
    src.add_argument("--obstacles", type=Path, help="GeoJSON obstacles (with --area)")
    src.add_argument(
        "--system",
        default=None,
        help="the chaotic system (default arnold; naming it, or any planner flag but --seed, "
        "plans exactly what the flags say, without the product's --unpredictability default)",
    )
    src.add_argument("--seed", type=int, default=None)
    _add_planner_flags(p)
    src.add_argument("--speed", type=float, default=5.0, help="speed_mps (default 5)")
    src.add_argument("--altitude", type=float, default=10.0, help="altitude_m (default 10)")
    src.add_argument("--sensing-range", type=float, default=2.0, help="range_m (default 2)")
    src.add_argument("--target", type=float, default=0.9, help="coverage target")
    src.add_argument("--max-time", type=float, default=None, help="plan time limit t_s")
    src.add_argument(
        "--model",
        choices=("unicycle", "multicopter"),
        default="multicopter",
        help="vehicle model of the plan (default multicopter: speed, acceleration, jerk)",
    )
    src.add_argument(
        "--max-accel", type=float, default=3.0, help="max_accel_mps2 (default 3, PX4 MPC_ACC_HOR)"
    )
    src.add_argument(
        "--max-jerk", type=float, default=4.0, help="max_jerk_mps3 (default 4, MPC_JERK_AUTO)"
    )
    fl = p.add_argument_group("flight")
    fl.add_argument(
        "--mode",
        choices=("offboard", "mission"),
        default="offboard",
        help="stream setpoints (default) or upload a decimated AUTO mission",
    )
    fl.add_argument("--rate", type=float, default=10.0, help="setpoint rate Hz (2-50)")
    fl.add_argument("--frame", choices=("local", "global"), default="local")
    fl.add_argument("--origin", help="plan origin LAT,LON,ALT_M (global frame, mission mode)")
    fl.add_argument("--end", choices=("land", "rtl", "none"), default="land")
    fl.add_argument(
        "--no-geofence", action="store_true", help="no fence: setpoints and positions unchecked"
    )
    fl.add_argument(
        "--fence-margin",
        type=float,
        default=None,
        help="fence_margin_m: the predicted stop must stay this far inside (default: half "
        "the plan's 0.5 m edge offset; must be below it)",
    )
    fl.add_argument(
        "--fence-action",
        choices=("hold", "rtl", "land"),
        default="hold",
        help="after braking for a predicted or actual breach (default hold)",
    )
    fl.add_argument(
        "--no-autopilot-limits",
        action="store_true",
        help="do not read the acceleration/speed/jerk limits from the autopilot",
    )
    fl.add_argument("--link-timeout", type=float, default=3.0, help="seconds without heartbeat")
    fl.add_argument("--heartbeat-timeout", type=float, default=10.0)
    fl.add_argument("--signing-key", help="64 hex chars: MAVLink 2 signing (refuse unsigned)")
    fl.add_argument(
        "--realtime",
        action="store_true",
        help="run with SCHED_RR priority 10 (steadier setpoint timing on a busy computer)",
    )
    fl.add_argument("--json", action="store_true", help="print the summary as JSON")
    fl.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def _read_samples(path: Path) -> Iterator[Any]:
    from uavchaos.planning.types import Sample

    suffix = path.suffix.lower()
    if suffix not in (".ndjson", ".csv", ".jsonl"):
        raise InvalidInputError("--samples", f"must be .ndjson or .csv, got {path.name!r}")
    try:
        fh = path.open(newline="")
    except OSError as exc:
        raise InvalidInputError("--samples", f"cannot read {path}: {exc.strerror}") from None

    def rows() -> Iterator[Any]:
        try:
            yield from records()
        except UnicodeDecodeError:
            raise InvalidInputError("--samples", f"{path} is not UTF-8 text") from None
        except csv.Error as exc:
            raise InvalidInputError("--samples", f"{path}: {exc}") from None

    def records() -> Iterator[Any]:
        with fh:
            if suffix == ".csv":
                for i, row in enumerate(csv.DictReader(fh)):
                    yield i, row
            else:
                for i, line in enumerate(fh):
                    if line.strip():
                        try:
                            yield i, json.loads(line)
                        except json.JSONDecodeError as exc:
                            raise InvalidInputError(
                                "--samples", f"line {i + 1}: {exc.msg}"
                            ) from None

    dyn_cols = ("vn_mps", "ve_mps", "an_mps2", "ae_mps2")

    def gen() -> Iterator[Any]:
        for i, row in rows():
            try:
                base = (
                    float(row["t_s"]),
                    float(row["north_m"]),
                    float(row["east_m"]),
                    float(row["down_m"]),
                )
                dyn = [row.get(k) for k in dyn_cols]
                given = all(v not in (None, "") for v in dyn)  # a multicopter plan's columns
                values = base + (tuple(float(v) for v in dyn) if given else ())  # type: ignore[arg-type]
            except (KeyError, TypeError, ValueError):
                raise InvalidInputError(
                    "--samples", f"record {i + 1} needs t_s, north_m, east_m, down_m"
                ) from None
            if not all(map(math.isfinite, values)):
                raise InvalidInputError("--samples", f"record {i + 1}: values must be finite")
            yield Sample(*values)

    return gen()


def _environment(args: argparse.Namespace) -> Any:
    """The plan's environment (None for --samples)."""
    given = [x for x in (args.samples, args.preset, args.area) if x]
    if len(given) != 1:
        raise CLIError("give exactly one of --samples, --preset, --area")
    if args.samples:
        return None
    from uavchaos.planning.environment import Environment, get_preset

    if args.target is None and args.max_time is None:
        raise CLIError("an endless plan needs --max-time or --target")
    if args.preset:
        return get_preset(args.preset)
    from uavchaos.cli.plan import load_json as load

    obs = load(args.obstacles, "--obstacles") if args.obstacles else None
    return Environment.from_geojson(load(args.area, "--area"), obs, None, name=args.area.stem)


def _vehicle(args: argparse.Namespace, limits: Any = None) -> Any:
    """The plan's Vehicle: the request's limits, or the flown (stricter) ``limits``.

    This is where the multicopter planner gets its limits: ``make_planner(env,
    _vehicle(args, flown), ...)`` re-times the plan for them."""
    from uavchaos.planning.types import Vehicle

    speed = float(args.speed)
    accel, jerk, vmax = float(args.max_accel), float(args.max_jerk), None
    if limits is not None:
        accel, jerk, vmax = limits.max_accel_mps2, limits.max_jerk_mps3, limits.max_speed_mps
        if vmax is not None:
            speed = min(speed, vmax)
    return Vehicle(
        speed_mps=speed,
        altitude_m=args.altitude,
        model=args.model,
        max_accel_mps2=accel,
        max_jerk_mps3=jerk,
        max_speed_mps=vmax,
    )


def _add_planner_flags(p: argparse.ArgumentParser) -> None:
    """The planner's options other than --system/--seed, derived from their declaration
    (uavchaos/planning/options.py) exactly as `uavchaos plan` derives them."""
    from uavchaos.cli.plan import _add_flag
    from uavchaos.planning.options import PlannerOptions, product_defaults

    group = p.add_argument_group("planner (as uavchaos plan; technique options: --extra)")
    product = product_defaults(PlannerOptions)
    for name in PlannerOptions.model_fields:
        if name not in ("system", "seed"):
            _add_flag(group, PlannerOptions, name)
            if name in product:  # the help names the product default fly plans with
                action = group._group_actions[-1]
                action.help = (action.help or "").rsplit(" (default ", 1)[0] + (
                    f" (default {product[name]} when no other planner flag but --seed is "
                    "given, else none)"
                )


def planner_config(args: argparse.Namespace) -> Any:
    """The PlannerConfig of the flags; a bad value names the flag.

    Flags that name no planner option (``--seed`` aside) plan with the declaration's
    product default (``options.product_defaults``: ``--unpredictability high``,
    docs/unpredictability.md), as a mission does; flags that name some plan exactly them,
    with the library's defaults for the rest (no level unless ``--unpredictability``)."""
    from uavchaos.cli.plan import _flag_error, option_values
    from uavchaos.planning.options import PlannerOptions, product_defaults
    from uavchaos.planning.planner import PlannerConfig

    values = option_values(args, PlannerOptions)
    values.pop("system", None)
    values.pop("seed", None)
    if not values and args.system is None:
        values = dict(product_defaults(PlannerOptions))
    try:
        return PlannerConfig(system=args.system or "arnold", seed=args.seed, **values)
    except InvalidInputError as exc:
        raise _flag_error(exc) from None


def _samples(args: argparse.Namespace, env: Any, vehicle: Any) -> Iterator[Any]:
    from uavchaos.planning.planner import make_planner
    from uavchaos.planning.types import Sensor, StopCondition

    planner = make_planner(
        env,
        vehicle,
        Sensor(range_m=args.sensing_range, model="footprint"),
        planner_config(args),
        StopCondition(target_coverage=args.target, max_time_s=args.max_time),
    )
    return planner.samples()


def _check_limits(args: argparse.Namespace) -> None:
    for flag, v in (
        ("--max-accel", args.max_accel),
        ("--max-jerk", args.max_jerk),
        ("--speed", args.speed),
    ):
        if not (math.isfinite(v) and v > 0):
            raise InvalidInputError(flag, f"must be a finite number > 0, got {v!r}")
    if args.fence_margin is not None and not (
        math.isfinite(args.fence_margin) and args.fence_margin >= 0
    ):
        raise InvalidInputError("--fence-margin", f"must be >= 0, got {args.fence_margin!r}")
    _vehicle(args)  # the rest of the vehicle's checks, before connecting
    from uavchaos.planning.techniques import validate_techniques

    try:
        validate_techniques(planner_config(args))  # and the planner's, --extra included
    except InvalidInputError as exc:
        from uavchaos.cli.plan import _flag_error

        raise _flag_error(exc) from None


def _fence(args: argparse.Namespace, env: Any) -> Any:
    if args.no_geofence or env is None:
        return None
    from uavchaos.mavlink.fence import Fence
    from uavchaos.planning.planner import PlannerConfig

    pc = PlannerConfig()
    try:
        return Fence.from_environment(
            env,
            args.fence_margin,
            boundary_offset_m=pc.boundary_offset_m,
            obstacle_clearance_m=pc.obstacle_clearance_m,
        )
    except InvalidInputError as exc:
        raise InvalidInputError("--fence-margin", exc.reason) from None


def run(args: argparse.Namespace) -> int:
    from uavchaos.mavlink import FlightConfig, MavlinkError, parse_connection, parse_origin

    if args.vehicles is not None or args.fleet is not None:
        from uavchaos.cli.fly_fleet import run_fleet

        return run_fleet(args)
    if args.sysid or args.sysid_base is not None or args.shared_link:
        raise CLIError("--sysid / --sysid-base / --shared-link need --vehicles N or --fleet FILE")
    from uavchaos.cli.plan import check_no_fleet_flags

    check_no_fleet_flags(args)
    if len(args.connect) != 1:
        raise CLIError("one --connect for one vehicle (several need --vehicles or --fleet)")
    args.connect = args.connect[0]
    parse_connection(args.connect)  # fail fast on a bad string
    origin = parse_origin(args.origin, "--origin") if args.origin else None
    if args.mode == "mission" and origin is None:
        raise CLIError("--mode mission needs --origin LAT,LON,ALT_M")
    key = None
    if args.signing_key:
        try:
            key = bytes.fromhex(args.signing_key)
        except ValueError:
            key = b""
        if len(key) != 32:
            raise CLIError("--signing-key must be 64 hex characters (32 bytes)")
    if not (math.isfinite(args.link_timeout) and args.link_timeout > 0):
        raise CLIError("--link-timeout must be > 0")
    _check_limits(args)
    if args.realtime:
        import os

        try:
            os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(10))
        except (OSError, AttributeError) as exc:
            raise CLIError(f"--realtime: cannot use SCHED_RR ({exc})") from None
    env = _environment(args)
    file_samples = _read_samples(args.samples) if env is None else None  # opened now
    fence = _fence(args, env)
    geofence = None if (args.no_geofence or env is None) else env.contains
    if args.mode == "offboard":
        cfg = FlightConfig(  # validated now; limits and fence filled in after connecting
            rate_hz=args.rate,
            frame=args.frame,
            origin=origin,
            end_action=args.end,
            geofence=geofence,
            link_timeout_s=args.link_timeout,
            fence=fence,
            fence_action=args.fence_action,
            max_accel_mps2=args.max_accel,
            max_jerk_mps3=args.max_jerk,
        )
    try:
        if args.mode == "offboard":
            summary = asyncio.run(_fly_offboard(args, env, cfg, key, file_samples))
        else:
            samples = file_samples or _samples(args, env, _vehicle(args))
            from uavchaos.runtime import freeze_long_lived_objects

            freeze_long_lived_objects()
            summary = asyncio.run(_fly_mission(args, samples, origin, geofence, key, fence))
    except MavlinkError as exc:
        sys.stderr.write(f"uavchaos fly: flight failed: {exc}\n")
        return 1
    if args.json:
        print(json.dumps(summary))
    else:
        flat = {
            k: (len(v) if isinstance(v, list) else v)
            for k, v in summary.items()
            if not isinstance(v, dict)
        }
        print(", ".join(f"{k}={v}" for k, v in flat.items()))
    if str(summary.get("outcome", "")).startswith("fence"):
        sys.stderr.write(
            f"uavchaos fly: flight failed: the fence ended it ({summary['outcome']}, "
            f"action {args.fence_action})\n"
        )
        return 1
    return 0


async def _progress(flight: Any, quiet: bool) -> None:
    if quiet:
        return
    while True:
        s = flight.status()
        pos = "" if s["north_m"] is None else f" at {s['north_m']:.1f}N {s['east_m']:.1f}E"
        sys.stderr.write(
            f"\r{s['phase']:<9} mode={s['mode']:<12} armed={int(s['armed'])} "
            f"plan t={s['reached_t_s']:8.1f} s{pos}   "
        )
        sys.stderr.flush()
        await asyncio.sleep(1.0)


async def _fly_offboard(
    args: argparse.Namespace, env: Any, cfg: Any, key: Any, file_samples: Any = None
) -> dict:
    import dataclasses

    from uavchaos.mavlink import Drone, OffboardFlight, flown_limits

    drone = await Drone.connect(
        args.connect, heartbeat_timeout_s=args.heartbeat_timeout, signing_key=key
    )
    try:
        ap_limits = None if args.no_autopilot_limits else await drone.read_limits()
        flown = flown_limits(args.max_accel, args.max_jerk, None, ap_limits)
        vehicle = _vehicle(args, flown)
        # planning set-up (numba, free space) off the event loop: the link stays served
        samples = file_samples or await asyncio.to_thread(_samples, args, env, vehicle)
        from uavchaos.runtime import freeze_long_lived_objects

        freeze_long_lived_objects()  # no 30 ms full GC passes between setpoints
        cfg = dataclasses.replace(
            cfg, max_accel_mps2=flown.max_accel_mps2, max_jerk_mps3=flown.max_jerk_mps3
        )
        flight = OffboardFlight(drone, samples, cfg)
        prog = asyncio.create_task(_progress(flight, args.quiet))
        try:
            report = await flight.run()
        finally:
            prog.cancel()
            if not args.quiet:
                sys.stderr.write("\n")
    finally:
        await drone.close()
    jit = sorted(report.interval_jitter_ms(cfg.rate_hz))
    t0 = report.send_times_s[0] if report.send_times_s else 0.0
    return {
        "outcome": report.outcome,
        "autopilot": str(drone.flavour),
        "setpoints_sent": report.setpoints_sent,
        "setpoints_blocked": report.setpoints_blocked,
        "plan_t_s": round(report.reached_t_s, 2),
        "pauses": report.pauses,
        "jitter_p99_ms": round(jit[int(0.99 * (len(jit) - 1))], 2) if jit else None,
        "model": vehicle.model,
        "speed_mps": vehicle.speed_mps,
        "max_accel_mps2": flown.max_accel_mps2,
        "max_jerk_mps3": flown.max_jerk_mps3,
        "max_speed_mps": flown.max_speed_mps,
        "limits_from": "request" if ap_limits is None else "request+autopilot",
        "limits": flown.as_dict(),
        "feedforward": report.feedforward,
        "fence_margin_m": None if cfg.fence is None else cfg.fence.margin_m,
        "fence_action": cfg.fence_action,
        "predictive_fence": report.predictive_fence,
        "max_excursion_m": round(report.max_excursion_m, 3),
        "fence_events": [{**e.as_dict(), "t_s": round(e.t_s - t0, 3)} for e in report.fence_events],
    }


async def _fly_mission(
    args: argparse.Namespace, samples: Any, origin: Any, fence: Any, key: Any, area: Any = None
) -> dict:
    """Upload and fly in AUTO; with the area's fence (``area``) the decimation keeps every
    leg, corner and stop inside it for the requested limits (docs/mavlink.md)."""
    from uavchaos.mavlink import Drone
    from uavchaos.mavlink.mission import MissionConfig, fly_mission

    drone = await Drone.connect(
        args.connect, heartbeat_timeout_s=args.heartbeat_timeout, signing_key=key
    )
    try:
        report = await fly_mission(
            drone,
            samples,
            MissionConfig(
                origin=origin,
                end_action=args.end,
                geofence=fence,
                speed_mps=args.speed,
                fence=area,
                max_accel_mps2=args.max_accel,
                max_jerk_mps3=args.max_jerk,
            ),
        )
    finally:
        await drone.close()
    return {
        "outcome": report.outcome,
        "autopilot": str(drone.flavour),
        "items": report.items_uploaded,
        "waypoints": len(report.waypoints),
        "waypoints_blocked": report.waypoints_blocked,
        "leg_speed_min_mps": round(min(report.leg_speeds_mps), 2)
        if report.leg_speeds_mps
        else None,
        "leg_speed_max_mps": round(max(report.leg_speeds_mps), 2)
        if report.leg_speeds_mps
        else None,
        "fence_unsafe": report.unsafe,
        "max_excursion_m": round(report.max_excursion_m, 3),
    }
