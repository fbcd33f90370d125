"""``uavchaos plan``: plan a chaotic coverage path and write its samples.

Examples::

    uavchaos plan --preset 50m-0obs --system arnold --out out/plan.ndjson --plot out/plan.png
    uavchaos plan --area area.geojson --obstacles nofly.geojson --start 5,15 --seed 3 \\
        --system arnold --transit logistic --techniques orientation,zoning --c 0.65

Every option flag is derived from the option declarations (uavchaos/planning/options.py):
same ranges and defaults as the library and the REST API; "none" gives null.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from uavchaos.cli import CLIError, resume_gc
from uavchaos.cli.startup import start_numba
from uavchaos.errors import InvalidInputError
from uavchaos.planning.options import (
    VALUE_MODELS,
    FleetOptions,
    Options,
    PatrolScoreOptions,
    PlannerOptions,
    SensorOptions,
    StopOptions,
    VehicleOptions,
    cli_flag,
    describe,
    option_spec,
    validate,
)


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
    groups = {
        "vehicle": p.add_argument_group("vehicle"),
        "sensor": p.add_argument_group("sensor"),
        "planner": p.add_argument_group("planner (technique options: --extra, docs/hybrid.md)"),
        "stop": p.add_argument_group("stop condition"),
    }
    for model in VALUE_MODELS:
        for name in model.model_fields:
            _add_flag(groups[model.section], model, name)
    groups["planner"].add_argument(
        "--profile",
        type=Path,
        help="a tuned profile (uavchaos tune --out, docs/tuning.md): its planner options "
        "are the base, planner flags given here override them (--extra key by key)",
    )
    fleet = p.add_argument_group("fleet (docs/fleet.md)")
    fleet.add_argument(
        "--vehicles",
        type=int,
        metavar="N",
        help="N identical vehicles (1-64) from the vehicle/sensor flags: vehicle 0 at the "
        "start, the others spread along the free region's inset boundary",
    )
    fleet.add_argument(
        "--fleet",
        type=Path,
        metavar="FLEET.json",
        help='JSON list of vehicles, e.g. [{"speed_mps": 2, "start_ne": [5, 5], '
        '"sensing_range_m": 1}]; unset fields: the flags\' values',
    )
    add_fleet_flags(fleet)
    patrol = p.add_argument_group("patrol scores (with --patrol and --max-time, docs/patrol.md)")
    for name in PatrolScoreOptions.model_fields:
        _add_flag(patrol, PatrolScoreOptions, name)
    out = p.add_argument_group("output")
    out.add_argument("--out", type=Path, help="samples file: .ndjson or .csv")
    out.add_argument("--plot", type=Path, help="PNG of path, obstacles and covered cells")
    out.add_argument("--quiet", action="store_true", help="no progress bar")
    out.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


# ------------------------------------------------------------- derived option flags
# Every option of VehicleOptions, SensorOptions, PlannerOptions and StopOptions
# (uavchaos/planning/options.py) is a flag: named by options.CLI_FLAGS or after the
# field, its help and default from the declaration. The flag's text becomes a value
# (_from_text) that the library validates, so the CLI accepts exactly what the library
# and the REST API accept; "none" gives null.
_LIST_FORMS = {"zones": "NxM", "techniques": "A,B", "targets": "X,Y"}


def _dest(model: type[Options], name: str) -> str:
    return f"opt__{model.section}__{name}"


def _add_flag(group: Any, model: type[Options], name: str) -> None:
    info = model.model_fields[name]
    spec = option_spec(model, name)
    flag = cli_flag(model, name)
    extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
    unit = f" [{extra['unit']}]" if "unit" in extra else ""
    default = info.get_default(call_default_factory=True)
    text = f"{info.description}{unit}; {describe(spec)}"
    kw: dict[str, Any] = {"dest": _dest(model, name), "default": None}
    if spec.kind == "dict":
        help_ = (
            "technique option KEY=VALUE (repeatable), e.g. zone_policy=free-centroid"
            if name == "extra"
            else f"{info.description} (KEY=VALUE, repeatable)"
        )
        group.add_argument(flag, action="append", metavar="KEY=VALUE", help=help_, **kw)
        return
    if spec.kind == "bool":
        group.add_argument(flag, action=argparse.BooleanOptionalAction, help=text, **kw)
        return
    if spec.kind == "tuple":
        shown = "x".join(map(str, default)) if name == "zones" else ",".join(map(str, default))
        metavar = _LIST_FORMS.get(name, "A,B")
    else:
        shown = "none" if default is None else str(default)
        metavar = (
            name.upper() if spec.kind != "choice" else "{" + ",".join(map(str, spec.choices)) + "}"
        )
    group.add_argument(flag, metavar=metavar, help=f"{text} (default {shown})", **kw)


def _scalar(text: str) -> Any:
    """A flag's text as a value: none/null, true/false, an int, a float, else the text."""
    low = text.strip().lower()
    if low in ("none", "null"):
        return None
    if low in ("true", "false"):
        return low == "true"
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            continue
    return text


def _from_text(model: type[Options], name: str, raw: Any) -> Any:
    spec = option_spec(model, name)
    if spec.kind == "dict":
        return parse_extra(raw, cli_flag(model, name)) if raw else None
    if spec.kind == "bool":
        return raw
    text = str(raw)
    if spec.kind == "tuple":
        if name == "zones":
            parts = text.lower().replace(",", "x").split("x")
        else:
            parts = [t for t in text.split(",") if t.strip()]
        item = spec.item
        if item is not None and item.kind == "str":
            return tuple(t.strip() for t in parts)
        return tuple(_scalar(t) for t in parts)
    if spec.kind == "str":
        return None if spec.nullable and text.strip().lower() in ("none", "null") else text
    if spec.kind == "choice" and all(isinstance(c, str) for c in spec.choices):
        low = text.strip().lower()
        if spec.nullable and low in ("none", "null") and low not in spec.choices:
            return None
        return text
    return _scalar(text)


def option_values(args: argparse.Namespace, model: type[Options]) -> dict[str, Any]:
    """The options of ``model`` given on the command line (absent ones: the declared
    default), as values for the library's value type."""
    out: dict[str, Any] = {}
    for name in model.model_fields:
        raw = getattr(args, _dest(model, name), None)
        if raw is not None:
            out[name] = _from_text(model, name, raw)
    return out


def _flag_error(exc: InvalidInputError) -> InvalidInputError:
    """Name the flag next to the option: ``--speed (vehicle.speed_mps): ...``."""
    field = exc.field
    if field.startswith("planner.extra."):
        return InvalidInputError(f"--extra {field.removeprefix('planner.extra.')}", exc.reason)
    for model in VALUE_MODELS:
        for name in model.model_fields:
            if field == f"{model.section}.{name}" or field.startswith(f"{model.section}.{name}."):
                return InvalidInputError(f"{cli_flag(model, name)} ({field})", exc.reason)
    return exc


def value_types(args: argparse.Namespace) -> tuple[Any, Any, Any, Any]:
    """(Vehicle, Sensor, PlannerConfig, StopCondition) from the flags; a bad value is an
    InvalidInputError naming the flag and the option."""
    from uavchaos.planning.planner import PlannerConfig
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle

    planner_kw = option_values(args, PlannerOptions)
    if getattr(args, "profile", None) is not None:
        from uavchaos.tuning.profile import load_profile

        base = load_profile(args.profile, "--profile").planner_values()
        planner_kw = {
            **base,
            **planner_kw,
            "extra": {**base.get("extra", {}), **(planner_kw.get("extra") or {})},
        }
    try:
        vehicle = Vehicle(**option_values(args, VehicleOptions))
        sensor = Sensor(**option_values(args, SensorOptions))
        config = PlannerConfig(**planner_kw)
        stop = StopCondition(**option_values(args, StopOptions))
    except InvalidInputError as exc:
        raise _flag_error(exc) from None
    return vehicle, sensor, config, stop


def _pair(text: str, field: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise InvalidInputError(field, f"expected NORTH_M,EAST_M, got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise InvalidInputError(field, "coordinates must be finite")
    return (a, b)


def parse_extra(items: list[str], flag: str = "--extra") -> dict[str, object]:
    """``KEY=VALUE`` options: VALUE becomes a bool, int or float when it reads as one."""
    out: dict[str, object] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise InvalidInputError(flag, f"expected KEY=VALUE, got {item!r}")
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
            raise InvalidInputError(flag, f"{key}: value must be finite")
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
    except UnicodeDecodeError:
        raise InvalidInputError(field, f"{path} is not UTF-8 text (JSON expected)") from None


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
    from uavchaos.planning.planner import make_planner

    env = build_environment(args)
    vehicle, sensor, config, stop = value_types(args)
    start_numba()  # numba's set-up without SciPy's linear algebra (cli/startup.py)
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


def _check_plot_path(path: Path) -> None:
    """Fail fast on a bad ``--plot`` path, before planning: a ``.png`` file we can write
    (its directory is created; a file made only by the check is removed again)."""
    if path.suffix.lower() != ".png":
        raise InvalidInputError("--plot", f"must end in .png, got {path.name!r}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        existed = path.exists()
        with path.open("ab"):
            pass
        if not existed:
            path.unlink()
    except OSError as exc:
        raise InvalidInputError("--plot", f"cannot write {path}: {exc.strerror}") from None


def _path_length_m(prev_ne: tuple[float, float] | None, north_m: Any, east_m: Any) -> float:
    """Length of a block's path, from the previous block's last point when there is one."""
    import numpy as np

    gap = 0.0 if prev_ne is None else math.hypot(north_m[0] - prev_ne[0], east_m[0] - prev_ne[1])
    return gap + float(np.hypot(np.diff(north_m), np.diff(east_m)).sum())


def _coverage_bar(desc: str) -> Any:
    """A coverage progress bar (0-100 %) on stderr."""
    from tqdm import tqdm

    return tqdm(
        total=100.0,
        unit="%",
        desc=desc,
        file=sys.stderr,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}",
        disable=None,
    )


def patrol_scorer(args: argparse.Namespace, stop: Any, env: Any, sensors: Any) -> Any:
    """The :class:`~uavchaos.planning.patrol.PatrolScorer` of a ``--patrol`` plan (its
    options from the patrol-score flags), None for other plans; a patrol-score flag
    without ``--patrol`` is an error."""
    values = option_values(args, PatrolScoreOptions)
    if not stop.patrol:
        if values:
            flag = cli_flag(PatrolScoreOptions, next(iter(values)))
            raise CLIError(f"{flag} scores a patrol: it needs --patrol")
        return None
    from uavchaos.planning.patrol import PatrolScorer

    try:
        options = validate(PatrolScoreOptions, values)
    except InvalidInputError as exc:
        name = exc.field.removeprefix("patrol.")
        known = name in PatrolScoreOptions.model_fields
        flag = cli_flag(PatrolScoreOptions, name) if known else "--taus-s"
        raise InvalidInputError(f"{flag} ({exc.field})", exc.reason) from None
    return PatrolScorer(env, sensors, options)


def patrol_line(scores: dict[str, Any]) -> str:
    """One line of patrol scores for the text summary."""
    win, idl = scores["window"], scores["idleness"]
    if not win["started"]:
        return f"patrol: the first lap ({win['first_lap_coverage']:g} seen) was not completed"
    pd = "; ".join(
        f"P_D({k} s) mean {d['mean'] if d['mean'] is None else round(d['mean'], 3)}, "
        f"observing {d['observing'] if d['observing'] is None else round(d['observing'], 3)}"
        for k, d in scores["detection"].items()
    )
    return (
        f"patrol over {win['start_s']:,.0f}-{win['end_s']:,.0f} s: idleness avg "
        f"{idl['avg_idleness_s']:,.1f} s, worst {idl['worst_idleness_s']:,.1f} s; {pd}"
    )


def run(args: argparse.Namespace) -> int:
    import numpy as np

    if args.vehicles is not None or args.fleet is not None:
        return run_fleet(args)
    check_no_fleet_flags(args)
    if args.out is not None:
        _open_writer(args.out)[0].close()  # fail fast on a bad path before planning
    if args.plot is not None:
        _check_plot_path(args.plot)
    planner = build_planner(args)
    resume_gc()  # paused during start-up (uavchaos.cli.main)
    if planner.stop.endless:
        raise CLIError("an endless plan needs --max-time or a --target")
    from uavchaos.planning.reach import check_target_reachable

    try:
        check_target_reachable(planner)  # a target it can never reach would plan for ever
    except InvalidInputError as exc:
        raise _flag_error(exc) from None
    scorer = patrol_scorer(args, planner.stop, planner.env, planner.sensor)
    dynamic = planner.vehicle.dynamic
    fh, fmt = _open_writer(args.out, dynamic) if args.out else (None, "")
    bar = None if args.quiet else _coverage_bar(f"{planner.config.system} coverage")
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
            if scorer is not None:
                scorer.feed(block.t_s, n, e)
            length_m += _path_length_m(last, n, e)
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
    if scorer is not None:
        summary["patrol"] = scorer.scores().as_dict()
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
        if "patrol" in summary:
            print(patrol_line(summary["patrol"]))
        if args.out:
            print(f"samples: {args.out}")
        if args.plot:
            print(f"plot: {args.plot}")
    return 0


# ------------------------------------------------------------------ fleet (issue 12)
# The fleet flags of `uavchaos plan` and `uavchaos fly` (one helper adds them, one builds
# the FleetPlanner's options from them): every FleetOptions field (options.py), derived
# from its declaration like the other option flags, and the Deconfliction's three. The
# policies and defaults below are uavchaos.planning.fleet.deconfliction's POLICIES and
# DEFAULT_*_M, spelt out so that building the parser does not import shapely
# (tests/test_fly_fleet_options.py checks that they agree).
_DECONFLICTION_FLAGS = (
    ("--deconfliction", "deconfliction"),
    ("--separation", "separation"),
    ("--vertical-separation", "vertical_separation"),
)
_DECONFLICTION_DEFAULTS = {"policy": "layers", "separation_m": 5.0, "vertical_separation_m": 5.0}


def add_fleet_flags(group: Any) -> None:
    """Add the fleet option flags to ``group``. They default to None, so that
    :func:`fleet_flags_given` sees which were given; :func:`fleet_planner_options` fills
    in the declared defaults."""
    for name in FleetOptions.model_fields:
        _add_flag(group, FleetOptions, name)
    group.add_argument(
        "--deconfliction",
        choices=("layers", "horizontal"),
        default=None,
        help="layers (default): vehicle k at altitude + k * --vertical-separation, starts "
        "--separation from the other parts; horizontal (partition strategy only): parts "
        "shrunk by --separation strips",
    )
    group.add_argument(
        "--separation",
        type=float,
        default=None,
        metavar="M",
        help="horizontal separation between vehicles, m (default 5)",
    )
    group.add_argument(
        "--vertical-separation",
        type=float,
        default=None,
        metavar="M",
        help="spacing of the altitude layers, m (default 5)",
    )


def fleet_flags_given(args: argparse.Namespace) -> list[str]:
    """The fleet option flags given on the command line, in the help's order."""
    given = [
        cli_flag(FleetOptions, name)
        for name in FleetOptions.model_fields
        if getattr(args, _dest(FleetOptions, name), None) is not None
    ]
    return given + [flag for flag, dest in _DECONFLICTION_FLAGS if getattr(args, dest) is not None]


def check_no_fleet_flags(args: argparse.Namespace) -> None:
    """A fleet option flag without ``--vehicles`` / ``--fleet`` is an error (not ignored)."""
    given = fleet_flags_given(args)
    if given:
        raise CLIError(f"{given[0]} is a fleet option: it needs --vehicles N or --fleet FILE")


def fleet_planner_options(args: argparse.Namespace) -> dict[str, Any]:
    """The FleetPlanner's keyword options from the fleet flags (absent ones: the declared
    defaults): ``deconfliction`` (a Deconfliction), ``strategy``, ``goal_radius_m``,
    ``goal_rule``, ``lane_windows``, ``lane_window_exponent``. A bad value is an
    InvalidInputError naming the flag; so is a policy the strategy cannot guarantee
    (``--deconfliction horizontal`` with ``--strategy shared``), refused here, before
    planning or connecting, as the FleetPlanner refuses it."""
    from uavchaos.planning.fleet import Deconfliction
    from uavchaos.planning.fleet.strategies import STRATEGIES

    try:
        options = validate(FleetOptions, option_values(args, FleetOptions))
    except InvalidInputError as exc:
        flag = cli_flag(FleetOptions, exc.field.removeprefix("fleet."))
        raise InvalidInputError(f"{flag} ({exc.field})", exc.reason) from None
    values = dict(_DECONFLICTION_DEFAULTS)
    flags = {}
    for key, (flag, dest) in zip(_DECONFLICTION_DEFAULTS, _DECONFLICTION_FLAGS, strict=True):
        flags[f"deconfliction.{key}"] = flag
        if getattr(args, dest) is not None:
            values[key] = getattr(args, dest)
    try:
        deconfliction = Deconfliction(**values)
    except InvalidInputError as exc:
        raise InvalidInputError(flags.get(exc.field, "--deconfliction"), exc.reason) from None
    policies = STRATEGIES[options.strategy].policies
    if deconfliction.policy not in policies:
        raise InvalidInputError(
            "--deconfliction",
            f"{deconfliction.policy!r} is not available with --strategy {options.strategy} "
            f"(it guarantees {', '.join(policies)}): vehicles sharing one region have no "
            "horizontal separation at every instant; use layers, or --strategy partition",
        )
    return {"deconfliction": deconfliction, **options.model_dump()}


def build_fleet(args: argparse.Namespace):
    """The FleetPlanner of ``--vehicles N`` / ``--fleet FILE`` (Partition strategy).

    ``--vehicles N``: N copies of the flags' vehicle and sensor; vehicle 0 starts at the
    start (preset's or ``--start``), the others evenly spaced along the free region's
    outer boundary inset by max(boundary offset, 1.5 partition cells)
    (:func:`~uavchaos.planning.fleet.spread_starts_ne`). ``--fleet``: one object per
    vehicle (:func:`~uavchaos.planning.fleet.specs.vehicle_specs`), unset keys from the
    flags, a missing ``start_ne`` from the same spread."""
    from uavchaos.planning.fleet import (
        MAX_VEHICLES,
        FleetPlanner,
        VehicleSpec,
        fleet_starts_ne,
    )
    from uavchaos.planning.fleet.specs import vehicle_specs

    if args.vehicles is not None and args.fleet is not None:
        raise CLIError("give either --vehicles N or --fleet FILE, not both")
    fleet_options = fleet_planner_options(args)
    env = build_environment(args)
    vehicle, sensor, config, stop = value_types(args)
    start_numba()  # numba's set-up without SciPy's linear algebra (cli/startup.py)
    if args.vehicles is not None:
        flag = "--vehicles"
        if not 1 <= args.vehicles <= MAX_VEHICLES:
            raise InvalidInputError(flag, f"must be 1 to {MAX_VEHICLES}, got {args.vehicles}")
        items: list[Any] = [{}] * args.vehicles
    else:
        flag = "--fleet"
        items = load_json(args.fleet, flag)
    try:
        count = len(items) if isinstance(items, list) else 0
        starts = None
        if count and not all(isinstance(i, dict) and "start_ne" in i for i in items):
            separation_m = fleet_options["deconfliction"].separation_m
            starts = fleet_starts_ne(env, min(count, MAX_VEHICLES), config, [sensor], separation_m)
        specs = vehicle_specs(items, vehicle, sensor, starts)
        return FleetPlanner(
            env,
            [VehicleSpec(s.vehicle, s.sensor, s.start_ne) for s in specs],
            config,
            stop,
            **fleet_options,
        )
    except InvalidInputError as exc:  # (the strategy's policies: fleet_planner_options)
        reason = exc.reason
        spread = [
            k for k, i in enumerate(items) if not (isinstance(i, dict) and "start_ne" in i)
        ] if starts is not None else []  # fmt: skip
        if any(exc.field.startswith(f"vehicles[{k}].start") for k in spread):
            reason += (
                f"; the starts {flag} left open were spread over the area: {count} vehicles "
                "may be more than it can separate (use fewer, or give their start_ne)"
            )
        raise InvalidInputError(f"{flag} {exc.field}", reason) from None


def _open_fleet_writer(path: Path, dynamic: bool):
    """Like _open_writer, with an integer ``vehicle`` column after ``t_s``."""
    fh, _ = _open_writer(path, dynamic)
    names = ("north_m", "east_m", "down_m") + (DYNAMIC_COLUMNS if dynamic else ())
    if path.suffix.lower() == ".csv":
        fh.seek(0)
        fh.truncate()
        fh.write(",".join(("t_s", "vehicle", *names)) + "\n")
        fmt = "{:.4f},{:d}," + ",".join("{:.4f}" for _ in names) + "\n"
    else:
        fmt = (
            '{{"t_s": {:.4f}, "vehicle": {:d}, '
            + ", ".join(f'"{k}": {{:.4f}}' for k in names)
            + "}}\n"
        )
    return fh, fmt


def run_fleet(args: argparse.Namespace) -> int:
    """``uavchaos plan --vehicles N | --fleet FILE``: the merged samples with a ``vehicle``
    field, the combined coverage and the same figures per vehicle."""
    import numpy as np

    if args.out is not None:
        _open_writer(args.out)[0].close()  # fail fast on a bad path before planning
    if args.plot is not None:
        _check_plot_path(args.plot)
    fleet = build_fleet(args)
    resume_gc()  # paused during start-up (uavchaos.cli.main)
    if fleet.stop.endless:
        raise CLIError("an endless plan needs --max-time or a --target")
    scorer = patrol_scorer(args, fleet.stop, fleet.env, [s.sensor for s in fleet.vehicles])
    fh, fmt = _open_fleet_writer(args.out, fleet.dynamic) if args.out else (None, "")
    bar = None if args.quiet else _coverage_bar(f"{fleet.config.system} x{fleet.size} coverage")
    n_samples = 0
    length_m = [0.0] * fleet.size
    last: list[tuple[float, float] | None] = [None] * fleet.size
    t_end_s, coverage = 0.0, 0.0
    kept: list[tuple[np.ndarray, ...]] = []  # --plot: (north_m, east_m, vehicle, coverage)
    try:
        for block in fleet.blocks():
            n_samples += len(block)
            if not len(block):
                continue
            t_end_s, coverage = float(block.t_s[-1]), float(block.coverage[-1])
            if args.plot:
                kept.append((block.north_m, block.east_m, block.vehicle, block.coverage))
            if scorer is not None:
                scorer.feed(block.t_s, block.north_m, block.east_m, block.vehicle)
            if fh is not None:
                dyn = [getattr(block, k) for k in DYNAMIC_COLUMNS] if fleet.dynamic else []
                cols = np.column_stack([block.north_m, block.east_m, block.down_m, *dyn])
                fh.write(
                    "".join(
                        fmt.format(t, v, *row)
                        for t, v, row in zip(
                            block.t_s.tolist(),
                            block.vehicle.tolist(),
                            cols.tolist(),
                            strict=True,
                        )
                    )
                )
            for k in np.unique(block.vehicle).tolist():
                mine = block.vehicle == k
                n, e = block.north_m[mine], block.east_m[mine]
                length_m[k] += _path_length_m(last[k], n, e)
                last[k] = (float(n[-1]), float(e[-1]))
            if bar is not None:
                bar.n = 100.0 * coverage
                bar.set_postfix_str(f"t={t_end_s:,.0f} s", refresh=True)
    finally:
        if fh is not None:
            fh.close()
        if bar is not None:
            bar.close()

    def _r(v: float | None) -> float | None:
        return None if v is None else round(v, 3)

    t90 = fleet.times_to_target.get(0.9)
    per_vehicle = []
    for k, (spec, lane_times) in enumerate(
        zip(fleet.vehicles, fleet.vehicle_times_to_target, strict=True)
    ):
        per_vehicle.append(
            {
                "vehicle": k,
                "start_ne": list(spec.start_ne),
                "speed_mps": spec.vehicle.speed_mps,
                "sensing_range_m": spec.sensor.range_m,
                "share": round(fleet.shares[k], 6),
                "part_area_m2": (
                    None if fleet.partition is None else round(fleet.partition.areas_m2[k], 3)
                ),
                "flown_area_m2": round(fleet.parts[k].area, 3),
                "altitude_m": fleet.vehicles_flown[k].altitude_m,
                "seed": fleet.planners[k].config.seed,
                "block_steps": fleet.planners[k].config.block_steps,
                "samples": fleet.vehicle_samples[k],
                "coverage": round(fleet.part_coverage[k], 6),
                "time_to_90_s": _r(lane_times.get(0.9)),
                "times_to_target_s": {f"{t:g}": round(v, 3) for t, v in sorted(lane_times.items())},
                "path_length_m": round(length_m[k], 3),
            }
        )
    summary = {
        "system": fleet.config.system,
        "environment": fleet.env.name,
        "strategy": fleet.strategy.name,
        "lane_windows": fleet.lane_windows,
        "lane_window_exponent": fleet.lane_window_exponent,
        "fleet_size": fleet.size,
        "deconfliction": {
            "policy": fleet.deconfliction.policy,
            "separation_m": fleet.deconfliction.separation_m,
            "vertical_separation_m": fleet.deconfliction.vertical_separation_m,
        },
        "reachable_coverage": round(fleet.reachable_coverage, 6),
        "samples": n_samples,
        "vehicle_model": fleet.vehicles[0].vehicle.model,
        "t_end_s": round(t_end_s, 3),
        "coverage": round(coverage, 6),
        "time_to_90_s": _r(t90),
        "times_to_target_s": {
            f"{k:g}": round(v, 3) for k, v in sorted(fleet.times_to_target.items())
        },
        "path_length_m": round(sum(length_m), 3),
        "seed": fleet.config.seed,
        "partition_converged": (
            None if fleet.partition is None else fleet.partition.partition.converged
        ),
        "vehicles": per_vehicle,
    }
    if scorer is not None:
        summary["patrol"] = scorer.scores().as_dict()
    if args.plot:
        _plot_fleet(fleet, kept, args.plot, f"{100 * coverage:.1f} % at t = {t_end_s:,.0f} s")
        summary["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(summary))
    else:
        t90_txt = "not reached" if t90 is None else f"{t90:,.1f} s"
        print(
            f"{summary['system']} x{fleet.size} on {summary['environment']}: time to 90 % = "
            f"{t90_txt}; coverage {100 * coverage:.1f} % at t = {t_end_s:,.1f} s; "
            f"{n_samples} samples"
        )
        for v in per_vehicle:
            vt = v["time_to_90_s"]
            print(
                f"  vehicle {v['vehicle']}: part {v['part_area_m2']:,.0f} m2, coverage "
                f"{100 * v['coverage']:.1f} %, time to 90 % = "
                f"{'not reached' if vt is None else f'{vt:,.1f} s'}, {v['samples']} samples"
            )
        if "patrol" in summary:
            print(patrol_line(summary["patrol"]))
        if args.out:
            print(f"samples: {args.out}")
        if args.plot:
            print(f"plot: {args.plot}")
    return 0


def _plot_fleet(fleet: Any, kept: list[tuple[Any, ...]], path: Path, status: str) -> None:
    """The fleet's ``--plot``: every vehicle's track in its style, the parts (partition
    strategy) and the combined covered cells of the samples (the service's coverage.png
    rule: replayed from the samples, current lap, not the planner's grid that runs ahead)."""
    import numpy as np

    from service.coverage import samples_grid
    from uavchaos.plotting import plot_coverage

    if kept:
        n, e, veh, cov = (np.concatenate(c) for c in zip(*kept, strict=True))
    else:
        n, e, veh, cov = np.empty(0), np.empty(0), np.empty(0, np.int64), np.empty(0)
    grid = samples_grid(fleet.grid, n, e, cov, veh)
    mine = [veh == k for k in range(fleet.size)]
    plot_coverage(
        fleet.env,
        np.empty(0),
        np.empty(0),
        grid.covered,
        grid,
        path,
        free_mask=grid.free,
        title=f"{fleet.config.system} x{fleet.size} ({fleet.strategy.name}) on "
        f"{fleet.env.name}: {status}",
        tracks=[(n[m], e[m]) for m in mine],
        parts=None if fleet.partition is None else list(fleet.parts),
    )
