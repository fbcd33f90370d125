"""``uavchaos analyze``: bifurcation diagrams, Lyapunov exponents and the system race.

Examples::

    uavchaos analyze bifurcation --system lorenz --param rho --range 0 200 --steps 400
    uavchaos analyze bifurcation --system logistic --param r --range 2.5 4 --steps 600
    uavchaos analyze lyapunov --system lorenz                  # exponents at the defaults
    uavchaos analyze lyapunov --system lorenz --param sigma --range 1 30 --steps 120
    uavchaos analyze race --seeds 20 --time-limit 30000

Coordinates are 1-based (1 = x, 2 = y, 3 = z), as the thesis' "index". Files go to
``--out`` (default ``out/analysis``): a CSV and a PNG per diagram or sweep.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from uavchaos.cli import CLIError
from uavchaos.errors import InvalidInputError
from uavchaos.systems import get_system

DEFAULT_OUT = Path("out/analysis")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "analyze",
        help="chaos analysis: bifurcation, lyapunov, race",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    what = p.add_subparsers(dest="analysis", required=True, parser_class=type(p))

    b = what.add_parser("bifurcation", help="bifurcation diagram against one parameter")
    _common(b, sweep_required=True, default_steps=400)
    b.add_argument("--coord", type=int, default=1, help="state coordinate, 1-based (default 1)")
    b.add_argument("--max-points", type=int, default=200, help="maxima kept per value (flows)")
    b.set_defaults(func=run_bifurcation)

    ly = what.add_parser("lyapunov", help="Lyapunov exponents (optionally against a parameter)")
    _common(ly, sweep_required=False, default_steps=200)
    ly.add_argument("--state", type=float, nargs="+", help="initial state (default: standard)")
    ly.add_argument(
        "--spectrum", action="store_true", help="in a sweep, compute the full spectrum too"
    )
    ly.set_defaults(func=run_lyapunov)

    r = what.add_parser("race", help="coverage race of every system on a preset")
    r.add_argument("--systems", default=None, help="comma list (default: all 15)")
    r.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    r.add_argument("--first-seed", type=int, default=0, help="seeds are FIRST..FIRST+N-1")
    r.add_argument("--preset", default="50m-0obs", help="environment preset (default 50m-0obs)")
    r.add_argument("--time-limit", type=float, default=30_000.0, help="t_s limit per run")
    r.add_argument("--index", type=int, default=None, help="heading coordinate (default 3/1)")
    r.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    r.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory")
    r.set_defaults(func=run_race)


def _common(p: argparse.ArgumentParser, sweep_required: bool, default_steps: int) -> None:
    p.add_argument("--system", required=True, help="registered system name, e.g. lorenz")
    p.add_argument("--param", required=sweep_required, help="parameter to sweep")
    p.add_argument(
        "--range", nargs=2, type=float, metavar=("START", "STOP"), required=sweep_required
    )
    p.add_argument("--steps", type=int, default=default_steps, help="number of values")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override another parameter (repeatable)",
    )
    p.add_argument("--t-s", type=float, default=None, help="measured time (maps: iterations)")
    p.add_argument("--transient-s", type=float, default=None, help="discarded transient")
    p.add_argument("--dt-s", type=float, default=0.01, help="RK4 step of flows (default 0.01)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory")


def _overrides(items: list[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise CLIError(f"--set expects NAME=VALUE, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise InvalidInputError(f"params.{name.strip()}", f"not a number: {value!r}") from None
    return out


def _sweep_values(args: argparse.Namespace) -> np.ndarray:
    from uavchaos.analysis.bifurcation import parameter_values

    return parameter_values(args.range[0], args.range[1], args.steps)


#: the most integration steps (flows: t / dt; maps: iterations) one run may ask for:
#: ~1e8 steps is minutes of compiled work; more never ends in practice
MAX_RUN_STEPS = 100_000_000


def _check_run_length(cls, args: argparse.Namespace) -> None:
    """``--t-s`` / ``--transient-s`` within :data:`MAX_RUN_STEPS` steps of ``--dt-s``."""
    dt = args.dt_s if cls.kind == "flow" else 1.0
    if not (math.isfinite(dt) and dt > 0):
        return  # the library names dt_s
    for flag, value in (("--t-s", args.t_s), ("--transient-s", args.transient_s)):
        if value is not None and math.isfinite(value) and value / dt > MAX_RUN_STEPS:
            unit, hint = ("s", "raise --dt-s or shorten") if cls.kind == "flow" else ("", "shorten")
            raise InvalidInputError(
                flag,
                f"{value:g} {unit or 'iterations'}: at most {MAX_RUN_STEPS:.0e} steps per run "
                f"({hint} the run)",
            )


def _out_dir(path: Path) -> Path:
    """The ``--out`` directory, created and checked writable before any computation."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".uavchaos-write-check"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise InvalidInputError("--out", f"cannot write to {path}: {exc.strerror}") from None
    return path


def _check_param(cls, param: str) -> None:
    if param not in cls.param_names:
        raise InvalidInputError(
            "param",
            f"unknown parameter {param!r} of {cls.name}; known: {', '.join(cls.param_names)}",
        )


def run_bifurcation(args: argparse.Namespace) -> int:
    from uavchaos.analysis.bifurcation import bifurcation

    cls = get_system(args.system)
    _check_param(cls, args.param)
    _check_run_length(cls, args)
    values = _sweep_values(args)
    _out_dir(args.out)
    if not 1 <= args.coord <= cls.dim:
        raise InvalidInputError("coord", f"must be 1..{cls.dim} for {cls.name}, got {args.coord}")
    overrides = _overrides(args.set)
    cls.params_array(overrides)
    t0 = time.perf_counter()
    res = bifurcation(
        cls,
        args.param,
        values,
        coord=args.coord - 1,
        params=overrides,
        transient_s=args.transient_s,
        t_s=args.t_s,
        dt_s=args.dt_s,
        max_points=args.max_points,
    )
    elapsed = time.perf_counter() - t0
    from uavchaos.plotting_analysis import plot_bifurcation

    stem = args.out / f"bifurcation_{cls.name}_{args.param}"
    stem.parent.mkdir(parents=True, exist_ok=True)
    pairs = res.pairs()
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([args.param, f"{'max_' if cls.kind == 'flow' else ''}coord{args.coord}"])
        w.writerows((f"{a:.6g}", f"{b:.8g}") for a, b in pairs)
    plot_bifurcation(res, stem.with_suffix(".png"))
    print(
        f"{cls.name} {args.param} in [{values[0]:g}, {values[-1]:g}], {values.size} values: "
        f"{len(pairs)} points, {int(res.diverged.sum())} diverged, {elapsed:.2f} s"
    )
    print(f"wrote {stem.with_suffix('.csv')} and {stem.with_suffix('.png')}")
    return 0


def run_lyapunov(args: argparse.Namespace) -> int:
    from uavchaos.analysis.lyapunov import largest_lyapunov, lyapunov_spectrum, lyapunov_sweep

    cls = get_system(args.system)
    _check_run_length(cls, args)
    overrides = _overrides(args.set)
    params = cls.params_array(overrides)
    state0 = None
    if args.state is not None:
        if len(args.state) != cls.dim:
            raise InvalidInputError("state", f"{cls.name} needs {cls.dim} values")
        if not all(math.isfinite(v) for v in args.state):
            raise InvalidInputError("state", "must be finite")
        state0 = np.array(args.state)
    kw = {"t_s": args.t_s, "transient_s": args.transient_s, "dt_s": args.dt_s}
    unit = "1/s" if cls.kind == "flow" else "per iteration"
    if args.param is None:
        if args.range is not None:
            raise CLIError("--range needs --param")
        lle = largest_lyapunov(cls, state0, params, **kw)
        spec = lyapunov_spectrum(cls, state0, params, **kw)
        print(f"{cls.name} {dict(zip(cls.param_names, params.tolist(), strict=True))}")
        print(f"largest Lyapunov exponent: {lle:.4f} {unit}")
        print("spectrum: " + ", ".join(f"{v:.4f}" for v in spec) + f"  (sum {spec.sum():.4f})")
        return 0
    _check_param(cls, args.param)
    if args.range is None:
        raise CLIError("--param needs --range START STOP")
    values = _sweep_values(args)
    _out_dir(args.out)
    t0 = time.perf_counter()
    ex = lyapunov_sweep(cls, args.param, values, state0, overrides, spectrum=args.spectrum, **kw)
    elapsed = time.perf_counter() - t0
    ex2 = ex if ex.ndim == 2 else ex[:, None]
    from uavchaos.plotting_analysis import plot_lyapunov_sweep

    stem = args.out / f"lyapunov_{cls.name}_{args.param}"
    stem.parent.mkdir(parents=True, exist_ok=True)
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([args.param] + [f"lambda{j + 1}" for j in range(ex2.shape[1])])
        for v, row in zip(values, ex2, strict=True):
            w.writerow([f"{v:.6g}"] + [f"{x:.6g}" for x in row])
    plot_lyapunov_sweep(cls.name, args.param, values, ex2, stem.with_suffix(".png"))
    best = int(np.nanargmax(ex2[:, 0])) if np.isfinite(ex2[:, 0]).any() else None
    if best is not None:
        print(
            f"max largest exponent {ex2[best, 0]:.4f} {unit} at {args.param} = {values[best]:.4g} "
            f"({values.size} values, {elapsed:.2f} s)"
        )
    print(f"wrote {stem.with_suffix('.csv')} and {stem.with_suffix('.png')}")
    return 0


def race_rows(entries) -> list[list[object]]:
    """Table rows for race entries (shared with ``bench systems``)."""
    rows: list[list[object]] = []
    for rank, e in enumerate(entries, 1):
        med = f"{e.median_s:.0f}" if math.isfinite(e.median_s) else "not reached"
        iqr = f"{e.iqr_s:.0f}" if math.isfinite(e.iqr_s) else "-"
        rows.append(
            [
                rank,
                e.system,
                e.index,
                med,
                iqr,
                f"{100 * e.miss_fraction:.0f} %",
                f"{np.median(e.final_coverage):.3f}",
                f"{e.lle:.3f}",
                _steering(e.heading),
                f"{e.heading.concentration:.2f}" if e.heading is not None else "-",
            ]
        )
    return rows


def _steering(h) -> str:
    if h is None:
        return "-"
    if math.isfinite(h.median_turn_radius_m):
        return f"turn radius {h.median_turn_radius_m:.2g} m"
    return f"jump {h.median_heading_jump_deg:.0f} deg/step"


RACE_HEADER = [
    "rank",
    "system",
    "index",
    "median t90 [s]",
    "IQR [s]",
    "missed 90 %",
    "median final coverage",
    "LLE",
    "steering",
    "heading concentration",
]


def run_race(args: argparse.Namespace) -> int:
    from uavchaos.analysis.race import run_race as race
    from uavchaos.bench._report import md_table

    if args.seeds < 1 or args.first_seed < 0:
        raise InvalidInputError("seeds", "need --seeds >= 1 and --first-seed >= 0")
    if not (math.isfinite(args.time_limit) and args.time_limit > 0):
        raise InvalidInputError("time_limit", "must be a finite number > 0")
    systems = None
    if args.systems:
        systems = [get_system(s).name for s in args.systems.split(",") if s.strip()]
    from uavchaos.planning.environment import get_preset

    get_preset(args.preset)
    _out_dir(args.out)
    seeds = tuple(range(args.first_seed, args.first_seed + args.seeds))

    def progress(system: str, seed: int, t90: float) -> None:
        sys.stderr.write(f"\r{system:16s} seed {seed:3d}: t90 {t90:8.0f} s   ")
        sys.stderr.flush()

    entries = race(
        systems,
        seeds,
        preset=args.preset,
        time_limit_s=args.time_limit,
        index=args.index,
        jobs=args.jobs,
        progress=progress if sys.stderr.isatty() else None,
    )
    if sys.stderr.isatty():
        sys.stderr.write("\n")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"race_{args.preset}.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["system", "index", "seed", "t90_s", "final_coverage", "chaotic"])
        for e in entries:
            for s, t, c, ch in zip(e.seeds, e.times_s, e.final_coverage, e.chaotic, strict=True):
                w.writerow(
                    [e.system, e.index, s, "" if not np.isfinite(t) else f"{t:.1f}", f"{c:.4f}", ch]
                )
    from uavchaos.plotting_analysis import plot_race

    plot_race(
        [e.system for e in entries],
        [e.times_s for e in entries],
        args.time_limit,
        args.out / f"race_{args.preset}.png",
    )
    print(f"preset {args.preset}, seeds {seeds[0]}..{seeds[-1]}, limit {args.time_limit:g} s")
    print(md_table(RACE_HEADER, race_rows(entries)))
    print(f"wrote {path} and {path.with_suffix('.png')}")
    return 0
