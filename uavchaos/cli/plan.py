"""``uavchaos plan``: plan a chaotic coverage path and write its samples.

Examples::

    uavchaos plan --preset 50m-0obs --system arnold --out out/plan.ndjson --plot out/plan.png
    uavchaos plan --area area.geojson --obstacles nofly.geojson --start 5,15 --seed 3 \\
        --system arnold --transit logistic --techniques orientation,zoning --c 0.65
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from uavchaos.cli import CLIError
from uavchaos.errors import InvalidInputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a coverage path",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    where = p.add_argument_group("environment (local metres: x = east_m, y = north_m)")
    where.add_argument("--preset", help="thesis layout, e.g. 50m-0obs, 100m-5obs, 200m-4obs")
    where.add_argument("--area", type=Path, help="GeoJSON Polygon/Feature/FeatureCollection")
    where.add_argument("--obstacles", type=Path, help="GeoJSON with obstacle polygons")
    where.add_argument("--start", help="start point NORTH_M,EAST_M (default: preset's start)")
    veh = p.add_argument_group("vehicle and sensor")
    veh.add_argument("--speed", type=float, default=1.0, help="speed_mps (default 1)")
    veh.add_argument("--altitude", type=float, default=10.0, help="altitude_m (default 10)")
    veh.add_argument(
        "--model",
        choices=("unicycle", "multicopter"),
        default="unicycle",
        help="vehicle model: the thesis' unicycle (default here) or a multicopter with "
        "acceleration and jerk limits (the default of everything that flies)",
    )
    veh.add_argument(
        "--max-accel", type=float, default=3.0, help="max_accel_mps2 (PX4 MPC_ACC_HOR, 3)"
    )
    veh.add_argument(
        "--max-jerk",
        type=_optional_float,
        default=4.0,
        help="max_jerk_mps3 (PX4 MPC_JERK_AUTO, 4; 'none': no jerk term)",
    )
    veh.add_argument("--max-speed", type=float, default=None, help="max_speed_mps bound")
    veh.add_argument("--sensing-range", type=float, default=1.0, help="range_m (default 1)")
    veh.add_argument("--coverage-model", choices=("thesis", "footprint"), default="thesis")
    veh.add_argument("--cell", type=float, default=None, help="grid cell_m (default by model)")
    pl = p.add_argument_group("planner")
    pl.add_argument("--system", default="arnold", help="flow or map driving the heading")
    pl.add_argument("--index", type=int, default=3, help="state coordinate for the heading (1-3)")
    pl.add_argument("--seed", type=int, default=None, help="perturb the initial state (seeded)")
    pl.add_argument("--eps", type=float, default=1e-4, help="adaptive RK4 tolerance")
    pl.add_argument("--integrator", choices=("adaptive", "rk4"), default="adaptive")
    pl.add_argument("--transit", default=None, help="map for the chaotic transit line")
    pl.add_argument("--techniques", default="", help="comma list: orientation,zoning,scaling")
    pl.add_argument("--c", type=float, default=0.65, help="zoning criterion c (eq. 4.1)")
    pl.add_argument("--f", type=float, default=1.0, help="system scaling factor f")
    pl.add_argument("--zones", default="4x4", help="zoning grid, e.g. 4x4")
    pl.add_argument(
        "--extra",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="technique option (repeatable), e.g. zone_policy=free-centroid; see docs/hybrid.md",
    )
    stop = p.add_argument_group("stop condition")
    stop.add_argument("--target", type=float, default=0.9, help="coverage target (default 0.9)")
    stop.add_argument("--max-time", type=float, default=None, help="time limit t_s")
    out = p.add_argument_group("output")
    out.add_argument("--out", type=Path, help="samples file: .ndjson or .csv")
    out.add_argument("--plot", type=Path, help="PNG of path, obstacles and covered cells")
    out.add_argument("--quiet", action="store_true", help="no progress bar")
    out.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def _optional_float(text: str) -> float | None:
    if text.strip().lower() in ("none", "null", "off"):
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'none', got {text!r}") from None


def _pair(text: str, field: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise InvalidInputError(field, f"expected NORTH_M,EAST_M, got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise InvalidInputError(field, "coordinates must be finite")
    return (a, b)


def parse_extra(items: list[str]) -> dict[str, object]:
    """``KEY=VALUE`` options: VALUE becomes a bool, int or float when it reads as one."""
    out: dict[str, object] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise InvalidInputError("--extra", f"expected KEY=VALUE, got {item!r}")
        value: object = text
        if text.lower() in ("true", "false"):
            value = text.lower() == "true"
        else:
            for conv in (int, float):
                try:
                    value = conv(text)
                    break
                except ValueError:
                    continue
        if isinstance(value, float) and not math.isfinite(value):
            raise InvalidInputError("--extra", f"{key}: value must be finite")
        out[key.strip()] = value
    return out


def load_json(path: Path, field: str) -> Any:
    """Read a JSON file given on the command line; errors name the option."""
    try:
        return json.loads(path.read_text())
    except OSError as exc:
        raise InvalidInputError(field, f"cannot read {path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise InvalidInputError(field, f"{path} is not valid JSON: {exc.msg}") from None


def build_environment(args: argparse.Namespace):
    from uavchaos.planning.environment import Environment, get_preset

    start = _pair(args.start, "--start") if args.start else None
    if args.preset and args.area:
        raise CLIError("give either --preset or --area, not both")
    if args.preset:
        env = get_preset(args.preset)
        obstacles = list(env.obstacles)
        if args.obstacles:
            from uavchaos.planning.environment import polygons_from_geojson

            obstacles += polygons_from_geojson(
                load_json(args.obstacles, "--obstacles"), "--obstacles"
            )
        if start is None and not args.obstacles:
            return env
        return Environment(env.area, tuple(obstacles), start or env.start_ne, env.name)
    if args.area:
        obs = load_json(args.obstacles, "--obstacles") if args.obstacles else None
        return Environment.from_geojson(
            load_json(args.area, "--area"), obs, start, name=args.area.stem
        )
    raise CLIError("give --preset NAME or --area FILE.geojson")


def build_planner(args: argparse.Namespace):
    from uavchaos.planning.planner import PlannerConfig, make_planner
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle

    env = build_environment(args)
    try:
        zx, zy = (int(v) for v in args.zones.lower().split("x"))
    except ValueError:
        raise InvalidInputError("--zones", f"expected NxM, got {args.zones!r}") from None
    techniques = tuple(t.strip() for t in args.techniques.split(",") if t.strip())
    config = PlannerConfig(
        system=args.system,
        index=args.index,
        seed=args.seed,
        eps=args.eps,
        integrator=args.integrator,
        extra=parse_extra(args.extra),
        transit=args.transit,
        techniques=techniques,
        c=args.c,
        f=args.f,
        zones=(zx, zy),
    )
    stop = StopCondition(target_coverage=args.target, max_time_s=args.max_time)
    vehicle = Vehicle(
        speed_mps=args.speed,
        altitude_m=args.altitude,
        model=args.model,
        max_accel_mps2=args.max_accel,
        max_jerk_mps3=args.max_jerk,
        max_speed_mps=args.max_speed,
    )
    sensor = Sensor(range_m=args.sensing_range, model=args.coverage_model, cell_m=args.cell)
    return make_planner(env, vehicle, sensor, config, stop)


DYNAMIC_COLUMNS = ("vn_mps", "ve_mps", "an_mps2", "ae_mps2")


def _open_writer(path: Path, dynamic: bool = False):
    """The samples file and a row format; multicopter plans add velocity and
    acceleration columns (``vn_mps, ve_mps, an_mps2, ae_mps2``)."""
    suffix = path.suffix.lower()
    if suffix not in (".ndjson", ".csv"):
        raise InvalidInputError("--out", f"must end in .ndjson or .csv, got {path.name!r}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fh = path.open("w", newline="")
    except OSError as exc:
        raise InvalidInputError("--out", f"cannot write {path}: {exc.strerror}") from None
    names = ("t_s", "north_m", "east_m", "down_m") + (DYNAMIC_COLUMNS if dynamic else ())
    if suffix == ".csv":
        fh.write(",".join(names) + "\n")
        fmt = ",".join("{:.4f}" for _ in names) + "\n"
    else:
        fmt = "{{" + ", ".join(f'"{k}": {{:.4f}}' for k in names) + "}}\n"
    return fh, fmt


def run(args: argparse.Namespace) -> int:
    import numpy as np

    if args.out is not None:
        _open_writer(args.out)[0].close()  # fail fast on a bad path before planning
    planner = build_planner(args)
    if planner.stop.endless:
        raise CLIError("an endless plan needs --max-time or a --target")
    dynamic = planner.vehicle.dynamic
    fh, fmt = _open_writer(args.out, dynamic) if args.out else (None, "")
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(
            total=100.0,
            unit="%",
            desc=f"{planner.config.system} coverage",
            file=sys.stderr,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}",
            disable=None,
        )
    path_n: list[np.ndarray] = []
    path_e: list[np.ndarray] = []
    n_samples = 0
    length_m = 0.0
    last = None
    t_end_s, coverage = 0.0, 0.0
    try:
        for block in planner.blocks():
            n_samples += len(block)
            if len(block):
                t_end_s, coverage = float(block.t_s[-1]), float(block.coverage[-1])
            if fh is not None:
                cols = np.column_stack(
                    [block.t_s, block.north_m, block.east_m, block.down_m]
                    + ([getattr(block, k) for k in DYNAMIC_COLUMNS] if dynamic else [])
                )
                fh.write("".join(fmt.format(*row) for row in cols.tolist()))
            n, e = block.north_m, block.east_m
            if last is not None:
                length_m += math.hypot(n[0] - last[0], e[0] - last[1])
            length_m += float(np.hypot(np.diff(n), np.diff(e)).sum())
            last = (n[-1], e[-1])
            if args.plot:
                path_n.append(n)
                path_e.append(e)
            if bar is not None:
                bar.n = 100.0 * coverage
                bar.set_postfix_str(f"t={t_end_s:,.0f} s", refresh=True)
    finally:
        if fh is not None:
            fh.close()
        if bar is not None:
            bar.close()
    t90 = planner.times_to_target.get(0.9)
    summary = {
        "system": planner.config.system,
        "environment": planner.env.name,
        "samples": n_samples,
        "vehicle_model": planner.vehicle.model,
        "t_end_s": round(t_end_s, 3),
        "coverage": round(coverage, 6),
        "time_to_90_s": None if t90 is None else round(t90, 3),
        "times_to_target_s": {
            f"{k:g}": round(v, 3) for k, v in sorted(planner.times_to_target.items())
        },
        "path_length_m": round(length_m, 3),
        "seed": planner.config.seed,
        "initial_state": [float(v) for v in planner.initial_state],
        "chaotic_start": planner.chaotic,
    }
    if args.plot:
        from uavchaos.plotting import plot_coverage

        plot_coverage(
            planner.env,
            np.concatenate(path_n),
            np.concatenate(path_e),
            planner.grid.covered,
            planner.grid,
            args.plot,
            free_mask=planner.grid.free,
            title=f"{planner.config.system} on {planner.env.name}: "
            f"{100 * coverage:.1f} % at t = {t_end_s:,.0f} s",
        )
        summary["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(summary))
    else:
        t90_txt = "not reached" if t90 is None else f"{t90:,.1f} s"
        print(
            f"{summary['system']} on {summary['environment']}: time to 90 % = {t90_txt}; "
            f"coverage {100 * summary['coverage']:.1f} % at t = {summary['t_end_s']:,.1f} s; "
            f"{n_samples} samples, path {length_m:,.0f} m"
        )
        if args.out:
            print(f"samples: {args.out}")
        if args.plot:
            print(f"plot: {args.plot}")
    return 0
