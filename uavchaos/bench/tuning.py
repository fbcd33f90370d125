"""``uavchaos bench tuning``: the thesis' future work, done (issue 15, docs/tuning.md).

For each of the 12 presets the bench tunes the planner (``uavchaos.tuning``: TPE over
the space derived from the option declarations, K tuning seeds per trial, warm-started
from the two hand-set configurations below) and then flies three configurations on
**held-out seeds** that no trial used:

- the thesis' hand-picked hybrid (Table 3: Arnold-Logistic, orientation + zoning, the
  preset's c and initial index; presets without a Table 3 hybrid row take the 50 m empty
  row's c = 0.65, index 3);
- our best hand-set chase (``uavchaos.bench.thesis.BEST_CHASE``: 1000 frontier legs to
  the nearest uncovered cell >= 1.35 m away, 8 m window, c = 1, ni = 301);
- the tuned profile (saved under ``docs/results/tuning_profiles/<preset>.json``).

Reported: median [IQR] time to 90 % over the held-out seeds, the observers' 30 s error
over the error of "stays where it is" beside it, the learned intruder's of issue 14
(``--learned-only``, after the study; ``--learned-flight-cap-s T``: on the first T s of
each flight), the tuned profile against the chase, trials per second on 1 and 2
workers, and the planner speed figures of issue 15 item 4.

Sensor range per area (so that every grid has 50 x 50 cells and a plan takes about a
second): 1 m at 50 m (the thesis'), 2 m at 100 m, 4 m at 200 m (the thesis' second
200 m setting). The vehicle is the thesis' unicycle at 1 m/s.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from uavchaos.bench._report import RESULTS_DIR, machine_line, md_table, write_section

DESCRIPTION = "tune every preset (Optuna), tuned vs thesis vs best hand-set chase on held-out seeds"
PRESETS = [f"{a}m-{o}obs" for a in (50, 100, 200) for o in (0, 1, 4, 5)]
SENSING_M = {50: 1.0, 100: 2.0, 200: 4.0}
PROFILES_DIR = RESULTS_DIR / "tuning_profiles"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--presets", default="all", help="comma list or 'all' (the 12 presets)")
    p.add_argument("--trials", type=int, default=30, help="trials per preset")
    p.add_argument("--seeds", type=int, default=3, help="K tuning seeds per trial (1..K)")
    p.add_argument(
        "--held-out", type=int, default=10, help="held-out seeds 101..100+N (never tuned on)"
    )
    p.add_argument("--batch", type=int, default=4)
    p.add_argument("--sampler-seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--dask", default=None, help="'local' or tcp://HOST:8786")
    p.add_argument(
        "--warm",
        default="chase,thesis",
        help="hand-set configurations tried first (chase, thesis, rays; '' for none)",
    )
    p.add_argument(
        "--techniques",
        default="all",
        help="techniques the studies may switch on (comma list, as `uavchaos tune`; default "
        "all): a narrower space, e.g. orientation,rays,scaling",
    )
    p.add_argument(
        "--reuse-held",
        default="",
        metavar="CACHE[,CACHE]",
        help="take the hand-set rows' held-out flights (thesis, chase, rays: the same "
        "configurations on the same seeds) from earlier sections' caches instead of flying "
        "them again; the first held-out seed of each is flown again and must give the same "
        "time, else the row is flown in full",
    )
    p.add_argument("--section", default="tuning", help="section of docs/results/tuning.md")
    p.add_argument("--skip-throughput", action="store_true")
    p.add_argument(
        "--speed-only",
        action="store_true",
        help="measure only the planner speed (issue 15 item 4) again and rewrite the "
        "report from the cached studies (--cache), the other figures unchanged",
    )
    p.add_argument(
        "--against",
        metavar="REV",
        default=None,
        help="with the speed: also measure git revision REV's uavchaos/ in the same run "
        "(before/after under the same load, and whether the samples are identical)",
    )
    p.add_argument("--cache", default="out/bench_cache/tuning.json", help="'' to disable")
    p.add_argument(
        "--learned-only",
        action="store_true",
        help="score the cached studies' rows (thesis, chase, rays, tuned) with the learned "
        "intruder of issue 14 and rewrite the report from the cache (--cache), nothing "
        "re-tuned; rows already in --learned-cache are not run again",
    )
    p.add_argument(
        "--learned-rows",
        default="tuned,rays,chase,thesis",
        help="with --learned-only: the rows to score, in this order per preset",
    )
    p.add_argument(
        "--no-run", action="store_true", help="with --learned-only: report from the caches only"
    )
    p.add_argument(
        "--learned-workers",
        type=int,
        default=1,
        help="with --learned-only: worker processes (--workers stays the study's, as reported)",
    )
    p.add_argument(
        "--learned-cache",
        default="out/bench_cache/tuning_learned.pkl",
        help="the learned intruder's scores per (preset, configuration, seeds)",
    )
    p.add_argument(
        "--learned-flight-cap-s",
        type=float,
        default=None,
        metavar="T",
        help="with --learned-only: the intruder trains on and scores the first T s of each "
        "flight (>= 600; as bench unpredictability's --flight-cap-s), t90 from the whole "
        "flights; the cells are marked (c). Default: whole flights",
    )


# ------------------------------------------------------------------- configurations
def thesis_config(preset: str) -> dict[str, Any]:
    """The thesis' hand-picked Arnold-Logistic hybrid for ``preset`` (Table 3)."""
    from uavchaos.bench.thesis import read_table3, row_spec

    area, obs = int(preset.split("m-")[0]), preset.split("m-")[1].removesuffix("obs")
    for i, row in enumerate(read_table3()):
        if (
            row["system"] == "arnold-logistic"
            and row["techniques"] == "orientation+zoning"
            and int(row["area_m"]) == area
            and row["obstacles"] == obs
        ):
            cfg = dict(row_spec(i, row).cfg)
            cfg["techniques"] = tuple(cfg["techniques"])
            return cfg
    return {
        "system": "arnold",
        "index": 3,
        "transit": "logistic",
        "techniques": ("orientation", "zoning"),
        "c": 0.65,
        "hit_threshold": 10 if area <= 50 else 100,
    }


def chase_config() -> dict[str, Any]:
    from uavchaos.bench.thesis import BEST_CHASE

    return {
        "system": "arnold",
        "index": 3,
        "transit": "logistic",
        "techniques": ("orientation", "frontier"),
        "c": 1.0,
        "block_steps": 301,
        "extra": dict(BEST_CHASE),
    }


def rays_config() -> dict[str, Any]:
    """The rays technique with its defaults (issue 10: 1000 straight legs, each the best
    of 64 chaotic headings), as ``bench flight`` and ``bench unpredictability`` fly it:
    the other hand-set configuration the tuned profiles must beat."""
    return {
        "system": "arnold",
        "index": 3,
        "transit": "logistic",
        "techniques": ("orientation", "rays"),
        "c": 1.0,
        "block_steps": 301,
    }


HAND_SET = {"chase": "best hand-set chase", "rays": "rays (defaults)"}


def warm_configs(
    preset: str, names: str, techniques: tuple[str, ...] | None = None
) -> list[dict[str, Any]]:
    """The ``--warm`` configurations; with ``techniques`` (the space's), each must use
    only those (a warm start is a point of the space)."""
    from uavchaos.errors import InvalidInputError

    make = {"chase": chase_config, "rays": rays_config, "thesis": lambda: thesis_config(preset)}
    out = []
    for name in (n.strip() for n in names.split(",") if n.strip()):
        if name not in make:
            raise InvalidInputError("--warm", f"unknown {name!r}; known: {', '.join(make)}")
        cfg = make[name]()
        outside = [t for t in cfg["techniques"] if techniques is not None and t not in techniques]
        if outside:
            raise InvalidInputError(
                "--warm", f"{name} uses {', '.join(outside)}, which --techniques does not allow"
            )
        out.append(cfg)
    return out


def bench_space(args: argparse.Namespace) -> Any:
    """The studies' search space: every technique, or those ``--techniques`` names."""
    from uavchaos.planning.techniques import option_models
    from uavchaos.tuning.space import SearchSpace, parse_names

    return SearchSpace(techniques=parse_names(args.techniques, option_models(), "--techniques"))


#: the hand-set rows of a table line, which ``--reuse-held`` may take from a cache
HAND_ROWS = ("thesis", "chase", "rays")


def reused_rows(paths: str, preset: str, n_seeds: int) -> dict[str, dict[str, Any]]:
    """``preset``'s hand-set rows from the earlier caches ``paths`` (comma list; the first
    holding a row on as many held-out seeds wins), each marked with its cache."""
    from uavchaos.errors import InvalidInputError

    out: dict[str, dict[str, Any]] = {}
    for path in (p.strip() for p in paths.split(",") if p.strip()):
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise InvalidInputError("--reuse-held", f"cannot read {path}: {exc}") from None
        held = data.get(preset, {}).get("held", {})
        for name in HAND_ROWS:
            row = held.get(name)
            if name not in out and row is not None and len(row["times"]) == n_seeds:
                out[name] = {**row, "reused_from": path}
    return out


# ------------------------------------------------------------------------- running
def problem_for(preset: str, objectives: tuple[str, ...] = ("time",)) -> Any:
    from uavchaos.cli.tune import default_cap_s
    from uavchaos.planning.environment import get_preset
    from uavchaos.planning.options import SensorOptions, VehicleOptions
    from uavchaos.planning.types import Sensor, Vehicle
    from uavchaos.tuning.objective import Problem

    env = get_preset(preset)
    vehicle, sensor = Vehicle(speed_mps=1.0), Sensor(range_m=SENSING_M[int(preset[:-6])])
    v = {n: getattr(vehicle, n) for n in VehicleOptions.model_fields}
    s = {n: getattr(sensor, n) for n in SensorOptions.model_fields}
    return Problem(env, v, s, 0.9, default_cap_s(env, vehicle, sensor), objectives)


def _same(a: float | None, b: float | None) -> bool:
    """Equal, or both NaN (a score a short flight has none of)."""
    nan = isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)
    return a == b or nan


def held_out(
    pool: Any,
    preset: str,
    configs: dict[str, dict[str, Any]],
    seeds: list[int],
    reused: dict[str, dict[str, Any]] | None = None,
):
    """Each configuration on the held-out seeds: times (None: not reached), scores.

    A row in ``reused`` (the same configuration on the same seeds, from an earlier
    cache) is not flown again but checked: its first seed is flown, and the row is kept
    (marked ``check``) when that flight's time and score are the cached ones, else the
    row is flown in full (marked ``reflown``)."""
    from uavchaos.tuning.objective import run_seed

    reused = {k: v for k, v in (reused or {}).items() if k in configs}
    prob = problem_for(preset, ("time", "observers"))
    futs = {
        (name, s): pool.executor.submit(run_seed, (prob, cfg, s))
        for name, cfg in configs.items()
        for s in (seeds[:1] if name in reused else seeds)
    }
    out: dict[str, dict[str, Any]] = {}
    for name in configs:
        if name in reused:
            first = futs[(name, seeds[0])].result()
            row = reused[name]
            if _same(first.t_target_s, row["times"][0]) and _same(first.score, row["scores"][0]):
                out[name] = {**row, "check": f"seed {seeds[0]} flown again: same time and score"}
                continue
            rest = {s: pool.executor.submit(run_seed, (prob, configs[name], s)) for s in seeds[1:]}
            rs = [first, *(rest[s].result() for s in seeds[1:])]
        else:
            rs = [futs[(name, s)].result() for s in seeds]
        out[name] = {
            "times": [r.t_target_s for r in rs],
            "scores": [r.score for r in rs],
            "unsafe": sum(r.unsafe for r in rs),
            "errors": [r.error for r in rs if r.error],
            "cap_s": prob.max_time_s,
        }
        if name in reused:
            out[name]["reflown"] = (
                f"seed {seeds[0]} gave another time than {reused[name]['reused_from']}"
            )
    return out


#: the learned intruder's training flights (issue 14's eleven; neither the tuning seeds
#: 1..K nor the held-out seeds 101.., which it is scored on)
LEARNED_TRAIN_SEEDS = tuple(range(11, 22))
LEARNED_ROWS = ("thesis", "chase", "rays", "tuned")
#: a learned job: (preset, configuration JSON, training seeds, held-out seeds), and with
#: ``--learned-flight-cap-s`` a fifth element, the observed first seconds of each flight
LearnedJob = tuple[Any, ...]


def check_learned_cap(cap_s: float | None) -> float | None:
    """``--learned-flight-cap-s``: None (whole flights) or seconds >= bench
    unpredictability's shortest observed flight (its ``--flight-cap-s`` rule)."""
    from uavchaos.bench.unpredictability import MIN_FLIGHT_CAP_S
    from uavchaos.errors import InvalidInputError

    if cap_s is not None and not (math.isfinite(cap_s) and cap_s >= MIN_FLIGHT_CAP_S):
        raise InvalidInputError(
            "--learned-flight-cap-s",
            f"must be a number of seconds >= {MIN_FLIGHT_CAP_S:g}, got {cap_s:g}",
        )
    return cap_s


def _canonical(cfg: dict[str, Any]) -> str:
    """A configuration as sorted JSON (tuples as lists): the learned cache's key."""
    return json.dumps(cfg, sort_keys=True, default=list)


def learned_key(job: LearnedJob) -> str:
    """The learned cache's key; a capped job's ends in ``|first T s`` (a whole-flight
    job's key is the one it always was)."""
    import hashlib

    preset, cfg, train, test = job[:4]
    digest = hashlib.sha256(cfg.encode()).hexdigest()[:16]
    key = f"{preset}|{digest}|{train[0]}-{train[-1]}|{test[0]}-{test[-1]}"
    return key + (f"|first {job[4]:g} s" if len(job) > 4 else "")


def first_seconds(track: Any, cap_s: float | None) -> Any:
    """The first ``cap_s`` s of a flight's track (all of it for None): its samples at
    t <= cap_s, the rule of bench unpredictability's 100 m and 200 m rows."""
    if cap_s is None:
        return track
    k = track.t_s <= cap_s
    return type(track)(track.t_s[k], track.north_m[k], track.east_m[k])


def learned_job(job: LearnedJob) -> dict[str, Any]:
    """One row's learned intruder (in a worker): the configuration flown to 90 % (the
    table's stop and cap) on the training and the held-out seeds, the intruder trained on
    the first and scored on the second (``learned_intruder_score`` asserts the split);
    with a cap (``job[4]``), on the first ``job[4]`` s of each of those flights.
    Also returns the held-out times to 90 % (from the whole flights), which must be the
    table's (the same plans)."""
    from uavchaos.planning.intruder import Track, learned_intruder_score
    from uavchaos.planning.types import Sensor
    from uavchaos.tuning.objective import run_seed

    preset, cfg_json, train, test = job[:4]
    cap_s = job[4] if len(job) > 4 else None
    t0 = time.perf_counter()
    prob = problem_for(preset, ("time", "learned"))  # "learned": the tracks come back
    cfg = json.loads(cfg_json)
    tracks, t90 = {}, {}
    for seed in (*train, *test):
        r = run_seed((prob, cfg, seed))
        if r.error or r.track is None:
            raise RuntimeError(f"{preset} seed {seed}: {r.error}")
        tracks[seed], t90[seed] = first_seconds(Track(*r.track), cap_s), r.t_target_s
    score = learned_intruder_score(
        lambda s: tracks[s], prob.env, Sensor(**prob.sensor), train, test
    )
    return {
        "score": score.as_dict(),
        "t90_s": [t90[s] for s in test],
        "wall_s": time.perf_counter() - t0,
    }


def learned_configs(results: dict[str, Any], preset: str) -> dict[str, dict[str, Any]]:
    """The rows of ``preset``'s table line as configurations (the tuned one: the study's)."""
    return {
        "thesis": thesis_config(preset),
        "chase": chase_config(),
        "rays": rays_config(),
        "tuned": results[preset]["tuned"],
    }


def learned_jobs(
    results: dict[str, Any], presets: list[str], rows: list[str], cap_s: float | None = None
) -> list[LearnedJob]:
    """The learned jobs of ``rows`` on ``presets``; with ``cap_s``, capped jobs."""
    jobs: list[LearnedJob] = []
    for preset in presets:
        if preset not in results:
            continue
        test = tuple(range(101, 101 + len(results[preset]["held"]["tuned"]["times"])))
        cfgs = learned_configs(results, preset)
        for row in rows:
            job: LearnedJob = (preset, _canonical(cfgs[row]), LEARNED_TRAIN_SEEDS, test)
            jobs.append(job if cap_s is None else (*job, float(cap_s)))
    return jobs


def load_learned(path: str) -> dict[str, Any]:
    import pickle

    if not path or not Path(path).exists():
        return {}
    with open(path, "rb") as fh:
        return pickle.load(fh)


def tune_preset(pool: Any, preset: str, args: argparse.Namespace) -> dict[str, Any]:
    from uavchaos.cli.tune import make_profile
    from uavchaos.tuning.profile import save_profile
    from uavchaos.tuning.study import TuneSettings, trial_config, tune

    problem = problem_for(preset)
    settings = TuneSettings(
        trials=args.trials,
        seeds=tuple(range(1, args.seeds + 1)),
        batch=args.batch,
        sampler_seed=args.sampler_seed,
        study_name=f"bench-{preset}",
        warm_start=tuple(warm_configs(preset, args.warm, bench_space(args).techniques)),
    )
    t0 = time.perf_counter()
    res = tune(problem, bench_space(args), settings, pool, progress=True)
    wall = time.perf_counter() - t0
    profile = make_profile(f"tuned-{preset}", res, problem, settings, preset)
    where = PROFILES_DIR if args.section == "tuning" else PROFILES_DIR / args.section
    save_profile(profile, where / f"{preset}.json")
    tuned = trial_config(res.best)
    complete, failed = res.counts
    configs = {
        "thesis": thesis_config(preset),
        "chase": chase_config(),
        "rays": rays_config(),
        "tuned": tuned,
    }
    seeds = list(range(101, 101 + args.held_out))
    reused = reused_rows(args.reuse_held, preset, len(seeds)) if args.reuse_held else {}
    held = held_out(pool, preset, configs, seeds, reused)
    return {
        "preset": preset,
        "sensing_m": SENSING_M[int(preset[:-6])],
        "tuned": {k: list(v) if isinstance(v, tuple) else v for k, v in tuned.items()},
        "best_trial": res.best.number,
        "tuning_value_s": res.best.values[0],
        "warm_values_s": [
            t.values[0] if t.values else None for t in res.study.trials[: len(settings.warm_start)]
        ],
        "trials": complete + failed,
        "failed": failed,
        "wall_s": wall,
        "held": held,
    }


def throughput(workers: int, trials: int = 8) -> float:
    """Trials per second of a small study (50m-0obs, 2 seeds, batch 4) on local
    processes."""
    from uavchaos.tuning.executor import open_executor
    from uavchaos.tuning.space import SearchSpace
    from uavchaos.tuning.study import TuneSettings, tune

    with open_executor(None, workers) as pool:
        res = tune(
            problem_for("50m-0obs"),
            SearchSpace(),
            TuneSettings(trials=trials, seeds=(1, 2), batch=4, sampler_seed=5),
            pool,
        )
    return res.trials_per_s


SPEED_PRESETS = (("200m-0obs", 4.0), ("50m-0obs", 1.0))
SPEED_REPEATS = 7
SPEED_HEADER = [
    "standard Arnold to 90 %",
    "samples",
    "planning CPU: best (median)",
    "planning wall",
    "fresh `uavchaos plan` CPU: best (median)",
    "fresh wall",
]
PHASES_HEADER = ["fresh `uavchaos plan` (200m-0obs, 4 m), phase", "CPU s", "what"]
PIECES_HEADER = ["piece of the compiled loop (200m-0obs, 4 m)", "CPU s", "per sample"]

# A fresh process timing the phases of ``uavchaos plan`` (CPU time, cumulative marks),
# with what ``uavchaos.cli.main`` and ``cli.plan`` do for a plan (one OpenBLAS thread, no
# cyclic GC during the start-up, numba's set-up by ``cli.startup.start_numba``, the
# start-up's objects frozen when the collector resumes)
_PHASES_SCRIPT = """
import gc, json, os, sys, time
c = [time.process_time()]
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as uavchaos.cli.main does for a plan
gc.disable()  # as main does during a plan's start-up
from uavchaos.cli import build_parser
from uavchaos.cli import plan as P
args = build_parser("plan").parse_args(["plan", *sys.argv[1:]])
c.append(time.process_time())
env = P.build_environment(args)
vehicle, sensor, config, stop = P.value_types(args)
c.append(time.process_time())
from uavchaos.cli.startup import start_numba
assert start_numba()  # what cli.plan.build_planner does before the planner
c.append(time.process_time())
from uavchaos.planning.planner import make_planner
planner = make_planner(env, vehicle, sensor, config, stop)
gc.freeze()  # as cli.resume_gc does in a fresh process
gc.enable()
c.append(time.process_time())
n = sum(len(b) for b in planner.blocks())
c.append(time.process_time())
print(json.dumps({"marks": c, "samples": n}))
"""
_PHASES = (
    ("imports, option declarations, parser", "pydantic, the option models, the plan flags"),
    ("environment and option values", "numpy, shapely, numba's import"),
    (
        "numba's CPU target set-up",
        "its registries (`cli.startup.start_numba`: no scipy.linalg for the BLAS probe)",
    ),
    ("planner set-up", "3 cached kernels loaded, chaos check, free region, grid"),
    ("plan", "the compiled loop and the blocks"),
)


def compile_bytecode(root: Path) -> None:
    """Write the bytecode of the ``uavchaos`` package under ``root`` (``compileall``), as
    a (non-editable) ``pip install`` does and as Python does at a first import unless
    ``PYTHONDONTWRITEBYTECODE`` is set (as on this machine, where every process would
    otherwise compile the ~300 KB of sources a plan imports: the "no bytecode" rows)."""
    import compileall

    compileall.compile_dir(str(root / "uavchaos"), quiet=1)


def _cpu_children() -> float:
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def planner_speed(against: str | None = None) -> dict[str, Any]:
    """Issue 15 item 4: the standard planner to 90 % (seed None), in this process after
    a warm-up (CPU and wall time) and as a fresh ``uavchaos plan`` process (wall, and the
    child's CPU time); then where a fresh 200m-0obs plan spends its time (phases) and
    the pieces of the compiled loop timed alone. Medians of :data:`SPEED_REPEATS`.
    ``against``: a git revision whose ``uavchaos/`` is measured in the same run,
    interleaved with this tree (:func:`_before_after`)."""
    import os

    from uavchaos.planning.environment import get_preset
    from uavchaos.planning.planner import Planner, PlannerConfig
    from uavchaos.planning.types import Sensor, StopCondition

    load = [os.getloadavg()[0]]
    compile_bytecode(Path(__file__).resolve().parents[2])  # this tree's (see the doc)
    rows = []
    for preset, sensing in SPEED_PRESETS:

        def once(preset: str = preset, sensing: float = sensing) -> tuple[float, float, int]:
            c0, t0 = time.process_time(), time.perf_counter()
            res = Planner(
                get_preset(preset),
                sensor=Sensor(range_m=sensing),
                config=PlannerConfig(),
                stop=StopCondition(target_coverage=0.9, max_time_s=1e6),
            ).run()
            return time.process_time() - c0, time.perf_counter() - t0, len(res.t_s)

        once()
        warm = [once() for _ in range(SPEED_REPEATS)]
        cmd = [sys.executable, "-m", "uavchaos", "plan", "--preset", preset]
        cmd += ["--sensing-range", str(sensing), "--quiet"]
        walls, cpus = [], []
        for _ in range(SPEED_REPEATS):
            c0, t0 = _cpu_children(), time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            walls.append(time.perf_counter() - t0)
            cpus.append(_cpu_children() - c0)
        med = statistics.median
        cpu = [w[0] for w in warm]
        rows.append(
            [
                f"{preset}, {sensing:g} m",
                f"{warm[0][2]:,}",
                f"{min(cpu):.2f} s ({med(cpu):.2f})",
                f"{med(w[1] for w in warm):.2f} s",
                f"{min(cpus):.2f} s ({med(cpus):.2f})",
                f"{med(walls):.2f} s",
            ]
        )
    phases = _fresh_phases()
    pieces = _loop_pieces()
    out = {"rows": rows, "phases": phases, "pieces": pieces, "bytecode": True}
    if against is not None:
        out["against"] = _before_after(against)
    load.append(os.getloadavg()[0])
    out["load"] = load
    return out


# A child timing warm plans of 200m-0obs (CPU, after a warm-up) and hashing the samples
_WARM_SCRIPT = """
import hashlib, json, time
from uavchaos.planning.environment import get_preset
from uavchaos.planning.planner import Planner, PlannerConfig
from uavchaos.planning.types import Sensor, StopCondition
def once():
    c = time.process_time()
    r = Planner(get_preset("200m-0obs"), sensor=Sensor(range_m=4.0), config=PlannerConfig(),
                stop=StopCondition(target_coverage=0.9, max_time_s=1e6)).run()
    return time.process_time() - c, r
once()
cpu, r = min((once() for _ in range(3)), key=lambda x: x[0])
h = hashlib.sha256(b"".join(a.tobytes() for a in (r.t_s, r.north_m, r.east_m, r.coverage)))
print(json.dumps({"cpu": cpu, "sha": h.hexdigest(), "samples": len(r.t_s)}))
"""


def _before_after(rev: str) -> dict[str, Any]:
    """``uavchaos/`` of git revision ``rev`` (``git archive``, its own numba cache) against
    this tree, same run, alternating: the warm plan's CPU time (a child's best of 3 after
    a warm-up), a fresh ``uavchaos plan``'s CPU and wall time, and whether the two trees'
    samples are identical (sha256 of the samples). Fresh processes run with each tree's
    bytecode compiled (:func:`compile_bytecode`) and, in the "no bytecode" rows, from a
    copy holding the sources only (``PYTHONDONTWRITEBYTECODE`` is set on this machine:
    such a process compiles every module of the tree it imports)."""
    import io
    import os
    import shutil
    import tarfile
    import tempfile

    repo = Path(__file__).resolve().parents[2]
    tar = subprocess.run(
        ["git", "archive", rev, "uavchaos"], cwd=repo, check=True, capture_output=True
    ).stdout
    with tempfile.TemporaryDirectory(prefix="uavchaos-before-") as tmp:
        roots = {
            "before": Path(tmp, "before"),
            "before_src": Path(tmp, "before_src"),
            "after": repo,
            "after_src": Path(tmp, "after_src"),
        }
        for name in ("before", "before_src"):
            with tarfile.open(fileobj=io.BytesIO(tar)) as tf:
                tf.extractall(roots[name], filter="data")
        shutil.copytree(
            repo / "uavchaos",
            roots["after_src"] / "uavchaos",
            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"),
        )
        compile_bytecode(roots["before"])
        compile_bytecode(repo)
        # the working directory comes first on a child's sys.path: each tree's own
        envs = {
            name: dict(os.environ, PYTHONPATH=str(root))
            if root == repo
            else dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=f"{root}/numba")
            for name, root in roots.items()
        }
        cmd = [sys.executable, "-m", "uavchaos", "plan", "--preset", "200m-0obs"]
        cmd += ["--sensing-range", "4", "--quiet"]
        got: dict[str, dict[str, list[Any]]] = {
            k: {"warm": [], "wall": [], "cpu": [], "sha": []} for k in envs
        }

        def warm(name: str) -> dict[str, Any]:
            out = subprocess.run(
                [sys.executable, "-c", _WARM_SCRIPT], env=envs[name], cwd=roots[name],
                check=True, capture_output=True, text=True,
            ).stdout  # fmt: skip
            return json.loads(out.strip().splitlines()[-1])

        def fresh(name: str) -> None:
            c0, t0 = _cpu_children(), time.perf_counter()
            subprocess.run(cmd, env=envs[name], cwd=roots[name], check=True, capture_output=True)
            got[name]["wall"].append(time.perf_counter() - t0)
            got[name]["cpu"].append(_cpu_children() - c0)

        for name in envs:  # compile each copy's kernels into its own cache
            if name in ("before", "after"):
                warm(name)
            else:
                fresh(name)
            got[name]["wall"].clear()
            got[name]["cpu"].clear()
        for _ in range(SPEED_REPEATS):
            for name in envs:
                if name in ("before", "after"):  # bytecode does not change a warm plan
                    w = warm(name)
                    got[name]["warm"].append(w["cpu"])
                    got[name]["sha"].append(w["sha"])
                fresh(name)
    med = statistics.median

    def row(label: str, g: dict[str, list[Any]]) -> list[str]:
        warm_txt = f"{min(g['warm']):.2f} s ({med(g['warm']):.2f})" if g["warm"] else "-"
        cpu_txt = f"{min(g['cpu']):.2f} s ({med(g['cpu']):.2f})"
        return [label, warm_txt, cpu_txt, f"{med(g['wall']):.2f} s"]

    def ratio(label: str, a: dict[str, list[Any]], b: dict[str, list[Any]]) -> list[str]:
        warm_txt = (
            f"{min(a['warm']) / min(b['warm']):.2f} ({med(a['warm']) / med(b['warm']):.2f})"
            if a["warm"]
            else "-"
        )
        return [
            label,
            warm_txt,
            f"{min(a['cpu']) / min(b['cpu']):.2f} ({med(a['cpu']) / med(b['cpu']):.2f})",
            f"{med(a['wall']) / med(b['wall']):.2f}",
        ]

    rows = [
        row(f"before ({rev})", got["before"]),
        row("after (this tree)", got["after"]),
        ratio("after / before", got["after"], got["before"]),
        row(f"before ({rev}), no bytecode", got["before_src"]),
        row("after, no bytecode", got["after_src"]),
        ratio("after / before, no bytecode", got["after_src"], got["before_src"]),
    ]
    identical = len(set(got["before"]["sha"] + got["after"]["sha"])) == 1
    return {"rev": rev, "rows": rows, "identical": identical, "bytecode": True}


def _fresh_phases() -> list[list[str]]:
    """Median CPU time of each phase of a fresh plan (200m-0obs, 4 m), in a child."""
    cmd = [sys.executable, "-c", _PHASES_SCRIPT, "--preset", "200m-0obs"]
    cmd += ["--sensing-range", "4", "--quiet"]
    runs = []
    for _ in range(SPEED_REPEATS):
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        marks = json.loads(out.strip().splitlines()[-1])["marks"]
        runs.append([b - a for a, b in zip(marks, marks[1:], strict=False)])
    out_rows = []
    for k, (name, what) in enumerate(_PHASES):
        out_rows.append([name, f"{statistics.median(r[k] for r in runs):.3f}", what])
    total = statistics.median(sum(r) for r in runs)
    out_rows.append(["total after the interpreter's start", f"{total:.3f}", ""])
    return out_rows


def _loop_pieces() -> list[list[str]]:
    """The compiled loop's pieces timed alone over the 200m-0obs plan's samples: the
    step-doubling RK4 of Arnold (as specialised in ``kernels.flow_block_for``, and as
    the generic loop called it before: id an argument, one (9, n) scratch array), the
    libm floor under it (35 sin/cos pairs per accepted step: 11 right-hand sides of 3
    pairs, 2 pairs for the heading), mirror mapping and coverage marking of the plan's
    own steps."""
    import math

    from numba import njit

    from uavchaos.planning.coverage import mark_segment
    from uavchaos.planning.environment import get_preset
    from uavchaos.planning.freespace import mirror_move
    from uavchaos.planning.integrate import adaptive_step, adaptive_step_into
    from uavchaos.planning.planner import Planner, PlannerConfig
    from uavchaos.planning.types import Sensor, StopCondition
    from uavchaos.systems.dispatch import FLOW_IDS

    arnold = FLOW_IDS["arnold"]  # a closure constant, as in kernels.flow_block_for

    @njit(cache=False)
    def rk(state, p, n, eps, h_min, dt0):  # pragma: no cover - compiled
        d = state.shape[0]
        a = [np.empty(d) for _ in range(9)]
        h = dt0
        t = 0.0
        for _ in range(n):
            taken, h = adaptive_step_into(
                arnold, state, p, min(h, dt0), eps, h_min, a[0], a[1], a[2], a[3], a[4], a[5],
                a[6], a[7], a[8],
            )  # fmt: skip
            t += taken
        return t

    @njit(cache=False)
    def rk_generic(sid, state, p, n, eps, h_min, dt0):  # pragma: no cover - compiled
        work = np.empty((9, state.shape[0]))
        h = dt0
        t = 0.0
        for _ in range(n):
            taken, h = adaptive_step(sid, state, p, min(h, dt0), eps, h_min, work)
            t += taken
        return t

    @njit(cache=False)
    def trig(n):  # pragma: no cover - compiled
        acc = 0.0
        for k in range(n):
            q = 1e-7 * k
            acc += math.sin(q + acc * 1e-300) * math.cos(q + acc * 1e-300)
        return acc

    @njit(cache=False)
    def mirror(x, y, M, edges, bstart, bidx, bmeta):  # pragma: no cover - compiled
        acc = 0.0
        for k in range(x.shape[0] - 1):
            nx, _ = mirror_move(
                x[k], y[k], x[k + 1] - x[k], y[k + 1] - y[k], M, edges, bstart, bidx, bmeta
            )
            acc += nx
        return acc

    @njit(cache=False)
    def mark(x, y, covered, free, meta):  # pragma: no cover - compiled
        acc = 0
        for k in range(x.shape[0] - 1):
            acc += mark_segment(x[k], y[k], x[k + 1], y[k + 1], covered, free, meta)
        return acc

    planner = Planner(
        get_preset("200m-0obs"),
        sensor=Sensor(range_m=4.0),
        config=PlannerConfig(),
        stop=StopCondition(target_coverage=0.9, max_time_s=1e6),
    )
    res = planner.run()
    x, y = res.east_m, res.north_m
    n = len(x) - 1
    cfg, g, fs = planner.config, planner.grid, planner.free_space
    state0 = planner.initial_state
    jobs = {
        "step-doubling RK4 (Arnold, 11 right-hand sides per step)": lambda: rk(
            state0.copy(), planner.params, n, cfg.eps, cfg.h_min_s, cfg.dt_s
        ),
        "the same, generic (the id an argument: the loop before issue 15 item 4)": lambda: (
            rk_generic(arnold, state0.copy(), planner.params, n, cfg.eps, cfg.h_min_s, cfg.dt_s)
        ),
        "libm floor under it: 35 sin/cos pairs per step": lambda: trig(35 * n),
        "mirror mapping (`mirror_move`)": lambda: mirror(x, y, np.eye(2), *fs.arrays),
        "coverage marking (`mark_segment`)": lambda: mark(
            x, y, np.zeros_like(g.covered), g.free, g.meta
        ),
    }
    rows = []
    for name, job in jobs.items():
        job()  # compile
        ts = []
        for _ in range(SPEED_REPEATS):
            c0 = time.process_time()
            job()
            ts.append(time.process_time() - c0)
        t = statistics.median(ts)
        rows.append([name, f"{t:.3f}", f"{1e9 * t / n:,.0f} ns"])
    return rows


AGAINST_HEADER = [
    "200m-0obs, 4 m, same run",
    "warm plan CPU: best (median)",
    "fresh CPU: best (median)",
    "fresh wall",
]


def _against_text(against: dict[str, Any] | None) -> str:
    if against is None:
        return ""
    same = "identical" if against["identical"] else "**not identical**"
    return (
        "\n\n"
        + md_table(AGAINST_HEADER, against["rows"])
        + f"\n\nBefore and after measured alternately in one run (`--against "
        f"{against['rev']}`: that revision's `uavchaos/` from `git archive`, with its own "
        f"numba cache), so both saw the same load; {SPEED_REPEATS} children each (warm "
        "plan: a child's best of 3 after a warm-up). The samples of both trees: "
        f"{same} (sha256)."
        + (
            " Fresh processes: each tree with its bytecode compiled (`compileall`, as "
            "`pip install` does, and Python at a first import unless "
            "`PYTHONDONTWRITEBYTECODE` is set), and, in the no-bytecode rows, a copy of "
            "the sources only: this machine sets `PYTHONDONTWRITEBYTECODE=1`, so such a "
            "process compiles every module of the tree it imports."
            if against.get("bytecode")
            else ""
        )
    )


def _speed_text(speed: Any) -> str:
    """The "Planner speed" subsection from the measured figures."""
    if isinstance(speed, list):  # an older cache: planning and fresh wall time only
        return (
            "### Planner speed (issue 15 item 4)\n\n"
            + md_table(["standard Arnold to 90 %", "planning", "fresh `uavchaos plan`"], speed)
            + "\n\nMedian of 3 (planning after a warm-up run in the same process). "
            'Not changed here: see docs/tuning.md, "Planning throughput".'
        )
    lo, hi = speed["load"]
    return (
        "### Planner speed (issue 15 item 4)\n\n"
        + md_table(SPEED_HEADER, speed["rows"])
        + f"\n\n{SPEED_REPEATS} runs each: the best CPU time (the least disturbed by the "
        "other jobs on the machine) and the median; planning: in this process after a "
        "warm-up run (the chaos check of the start state is then memoised, about 0.03 s "
        "of a first plan); fresh: a new `uavchaos plan --quiet` process each time, its CPU "
        "time (user + sys) and wall time"
        + (
            ", with the tree's bytecode compiled (`compileall`, as `pip install` does)"
            if speed.get("bytecode")
            else ""
        )
        + ". Goals (issue 15): planning <= 0.5 s, a fresh "
        f"process <= 1.5 s. Load average {lo:.1f} before and {hi:.1f} after measuring "
        "(the 2 cores are shared: other jobs slow the CPU time too, and wall time above "
        "CPU time is waiting for a core). Phases and pieces: median CPU time.\n\n"
        + md_table(PHASES_HEADER, speed["phases"])
        + "\n\n"
        + md_table(PIECES_HEADER, speed["pieces"])
        + _against_text(speed.get("against"))
        + "\n\nHow the loop was made faster and why the samples stay identical: "
        'docs/tuning.md, "Planning throughput". `uavchaos bench tuning --speed-only` '
        "measures this subsection again and leaves the rest of the report as it is."
    )


# ------------------------------------------------------------------------ the report
def _stats(times: list[float | None], cap: float) -> tuple[float, float, float, int]:
    ts = np.array([t if t is not None else math.inf for t in times])
    q1, med, q3 = np.percentile(ts, [25, 50, 75])
    return float(med), float(q1), float(q3), int(np.isfinite(ts).sum())


def _fmt(times: list[float | None], cap: float) -> str:
    med, q1, q3, n = _stats(times, cap)

    def f(v: float) -> str:
        return "n.r." if not math.isfinite(v) else f"{v:,.0f}"

    miss = f" ({len(times) - n} n.r.)" if n < len(times) else ""
    return f"{f(med)} [{f(q1)}-{f(q3)}]{miss}"


def _unp(scores: list[float]) -> str:
    a = np.array([s for s in scores if s is not None and math.isfinite(s)])
    return f"{np.median(a):.2f}" if a.size else "-"


def _settings(cfg: dict[str, Any]) -> str:
    techs = "+".join(cfg.get("techniques", ())) or "none"
    parts = [f"index {cfg['index']}", techs]
    if cfg.get("transit"):
        z = cfg.get("zones", (4, 4))
        parts += [
            f"transit {cfg['transit']}",
            f"c {cfg.get('c', 0.65):.2f}",
            f"zones {z[0]}x{z[1]}",
            f"th {cfg.get('hit_threshold', 10)}",
        ]
    if "block_steps" in cfg:
        parts.append(f"ni {cfg['block_steps']}")
    ex = cfg.get("extra", {})
    for key, label in (
        ("zone_policy", "policy"),
        ("frontier_chain", "chain"),
        ("frontier_goal", "goal"),
        ("frontier_min_m", "min"),
        ("frontier_window_m", "window"),
        ("ray_chain", "rays"),
        ("ray_candidates", "headings"),
        ("ray_pick", "pick"),
        ("scaling_f_per_m", "f/m"),
    ):
        if key in ex:
            v = ex[key]
            parts.append(f"{label} {v:.3g}" if isinstance(v, float) else f"{label} {v}")
    if "scaling" in cfg.get("techniques", ()):
        parts.append(f"f {cfg.get('f', 1.0):.2f}")
    return ", ".join(parts)


#: the mark of a cell scored on the first T s of each flight (``--learned-flight-cap-s``)
CAPPED_MARK = " (c)"


def _learned_cell(
    learned: dict[str, Any], results: dict[str, Any], preset: str, row: str
) -> tuple[str, str | None, float | None]:
    """(the learned intruder's 30 s error / stay of a table cell or "-", a problem with
    it: None, "missing", or "times differ" when its plans are not the table's, and the
    flight cap it was scored with: None for whole flights). A whole-flight score wins;
    without one, the capped score with the longest cap is shown, marked."""
    if row not in results[preset]["held"]:
        return "-", None, None
    (job,) = learned_jobs(results, [preset], [row])
    key = learned_key(job)
    cap_s: float | None = None
    got = learned.get(key)
    if got is None:
        caps = [float(k.removeprefix(key + "|first ").removesuffix(" s"))
                for k in learned if k.startswith(key + "|first ")]  # fmt: skip
        if not caps:
            return "-", "missing", None
        cap_s = max(caps)
        got = learned[learned_key((*job, cap_s))]
    h30 = next(h for h in got["score"]["horizons"] if abs(h["horizon_s"] - 30.0) < 1e-9)
    cell = f"{h30['error_over_stay']:.2f}" + (CAPPED_MARK if cap_s is not None else "")
    if got["t90_s"] != results[preset]["held"][row]["times"]:
        return cell + " (other plans)", "times differ", cap_s
    return cell, None, cap_s


def _by_row(cells: list[str], presets: int) -> str:
    """``["50m-0obs thesis", ...]`` as "thesis (all 12 presets); chase (50m-0obs, ...)"."""
    per: dict[str, list[str]] = {}
    for c in cells:
        preset, row = c.split(" ", 1)
        per.setdefault(row, []).append(preset)
    return "; ".join(
        f"{row} ({f'all {presets} presets' if len(ps) == presets else ', '.join(ps)})"
        for row, ps in per.items()
    )


def _reuse_note(results: dict[str, Any]) -> str:
    """What ``--reuse-held`` took from earlier caches, and how it was checked."""
    kept: dict[str, list[str]] = {}
    reflown: list[str] = []
    for preset in PRESETS:
        for name, row in results.get(preset, {}).get("held", {}).items():
            if "check" in row:
                kept.setdefault(row["reused_from"], []).append(f"{preset} {name}")
            elif "reflown" in row:
                reflown.append(f"{preset} {name}")
    if not kept and not reflown:
        return ""
    n = len(results.keys() - {"_measured"})
    text = "".join(
        f" Held-out rows not flown again, taken from `{path}` (the same configurations on "
        f"the same seeds): {_by_row(cells, n)}; each checked by flying its first held-out "
        "seed again, which gave the cached time and score."
        for path, cells in kept.items()
    )
    if reflown:
        text += (
            " Flown again in full because the check's seed gave another time (the planner "
            "changed since that cache): " + ", ".join(reflown) + "."
        )
    return text


def report(
    results: dict[str, dict[str, Any]],
    args: argparse.Namespace,
    extra: str,
    learned: dict[str, Any] | None = None,
) -> str:
    learned = learned or {}
    rows, settings_rows = [], []
    missing: list[str] = []
    differ: list[str] = []
    capped: dict[float, list[str]] = {}
    met = 0
    for preset in PRESETS:
        r = results.get(preset)
        if r is None:
            continue
        h = r["held"]
        cap = h["tuned"]["cap_s"]
        tuned_med = _stats(h["tuned"]["times"], cap)[0]
        hand = {k: _stats(h[k]["times"], cap)[0] for k in HAND_SET if k in h}
        best = min(hand, key=lambda k: hand[k])
        gain = 1.0 - tuned_med / hand[best] if math.isfinite(hand[best]) else math.nan
        chase_gain = 1.0 - tuned_med / hand["chase"] if math.isfinite(hand["chase"]) else math.nan
        ok = math.isfinite(gain) and gain >= 0.10
        met += ok
        unsafe = sum(h[k]["unsafe"] for k in h)
        row = [preset, f"{r['sensing_m']:g}"]
        for k in ("thesis", *HAND_SET, "tuned"):
            cell, problem, cap_s = _learned_cell(learned, results, preset, k)
            if cap_s is not None:
                capped.setdefault(cap_s, []).append(f"{preset} {k}")
            if problem == "missing":
                missing.append(f"{preset} {k}")
            elif problem is not None:
                differ.append(f"{preset} {k}")
            row += (
                [_fmt(h[k]["times"], cap), _unp(h[k]["scores"]), cell]
                if k in h
                else ["-", "-", "-"]
            )
        row += [
            f"{100 * chase_gain:+.1f} %",
            f"{100 * gain:+.1f} % ({best})" + (" **met**" if ok else ""),
            unsafe,
        ]
        rows.append(row)
        settings_rows.append(
            [
                preset,
                _settings(r["tuned"]),
                f"{r['tuning_value_s']:,.0f}",
                " / ".join("-" if v is None else f"{v:,.0f}" for v in r["warm_values_s"]),
                f"{r['trials']} ({r['failed']} failed)",
                f"{r['wall_s']:.0f} s",
            ]
        )
    n = len(rows)
    held = f"101..{100 + args.held_out}"
    reuse = _reuse_note(results)
    cmd = (
        f"uavchaos bench tuning --trials {args.trials} --seeds {args.seeds} "
        f"--held-out {args.held_out} --batch {args.batch} --sampler-seed {args.sampler_seed} "
        f"--workers {args.workers}"
        + (f" --warm {args.warm}" if args.warm != "chase,thesis" else "")
        + (f" --techniques {args.techniques}" if args.techniques != "all" else "")
        + (f" --presets {args.presets}" if args.presets != "all" else "")
        + (f" --section {args.section} --cache {args.cache}" if args.section != "tuning" else "")
        + (f" --reuse-held {args.reuse_held}" if args.reuse_held else "")
        + (" --skip-throughput" if args.skip_throughput and args.section != "tuning" else "")
    )
    return "\n\n".join(
        [
            f"Command: `{cmd}` ({machine_line()}). Tuning seeds 1..{args.seeds} (median per "
            f"trial), {args.trials} TPE trials per preset, the first ones being the hand-set "
            f"configurations {args.warm or 'none'} (warm start); evaluation on held-out "
            f"seeds {held}, never used in "
            "tuning. Unicycle at 1 m/s; sensor range per area so each grid has 50 x 50 "
            "cells; time cap per plan: 10 x the sweep time (n.r.: not reached within it).",
            "### Time to 90 % on held-out seeds: median [IQR] (s), and unpredictability",
            "`unp.`: the best of the existing observers' (constant velocity, circle, "
            'pattern-aware) median 30 s error over the error of "stays where it is" '
            "(higher: less predictable). `learned 30 s`: the learned intruder's (issue 14, "
            "docs/unpredictability.md) median 30 s error over the stay error, trained on "
            f"the same configuration flown to 90 % with seeds {LEARNED_TRAIN_SEEDS[0]}.."
            f"{LEARNED_TRAIN_SEEDS[-1]} and scored on the held-out flights {held} (the "
            "same plans as the times: checked, seed by seed), scored after the study "
            "(`uavchaos bench tuning "
            "--learned-only`, nothing re-tuned; `-`: not scored yet, named below the "
            "table). "
            "`tuned vs chase`: 1 - tuned median / chase median; `tuned vs best "
            "hand-set`: against the faster of the chase and the rays technique with its "
            "defaults (issue 10, the newest technique; a warm start only where `--warm` names "
            "it). "
            "`unsafe`: samples outside the fence over all held-out runs.",
            md_table(
                [
                    "preset",
                    "sensor m",
                    "thesis (Table 3)",
                    "unp.",
                    "learned 30 s",
                    "best hand-set chase",
                    "unp.",
                    "learned 30 s",
                    "rays (defaults)",
                    "unp.",
                    "learned 30 s",
                    "tuned",
                    "unp.",
                    "learned 30 s",
                    "tuned vs chase",
                    "tuned vs best hand-set",
                    "unsafe",
                ],
                rows,
            ),
            "Goal (tuned >= 10 % faster than the best hand-set configuration on held-out "
            f"seeds): met on "
            f"**{met} of {n}** presets."
            + (
                f" Learned intruder not scored yet ({len(missing)} of {4 * n} cells): "
                + _by_row(missing, n)
                + "."
                if missing
                else ""
            )
            + (
                " Learned intruder on other plans than the times' (the planner changed "
                "since the study; marked): " + ", ".join(differ) + "."
                if differ
                else ""
            )
            + "".join(
                f" `{CAPPED_MARK.strip()}`: the learned intruder trained on and scored on the "
                f"first {cap:,.0f} s of each flight (`--learned-flight-cap-s {cap:g}`, as bench "
                "unpredictability's 100 m and 200 m rows; the times to 90 % are the whole "
                f"flights'): {_by_row(cells, n)}."
                for cap, cells in sorted(capped.items())
            )
            + reuse,
            "### Tuned parameters",
            "`tuning value`: the tuned trial's median over the tuning seeds; `warm`: the "
            "warm-start configurations' values on the same seeds (the first trials).",
            md_table(
                [
                    "preset",
                    "tuned settings",
                    "tuning value s",
                    "warm s",
                    "trials",
                    "wall",
                ],  # fmt: skip
                settings_rows,
            ),
            extra,
        ]
    )


def run(args: argparse.Namespace) -> int:
    from uavchaos.errors import InvalidInputError

    check_learned_cap(args.learned_flight_cap_s)  # bad T: one line, exit 2, before any plan
    if args.learned_flight_cap_s is not None and not args.learned_only:
        raise InvalidInputError("--learned-flight-cap-s", "needs --learned-only")
    if args.speed_only:
        return _speed_only(args)
    if args.learned_only:
        return _learned_only(args)
    from uavchaos.tuning.executor import open_executor

    presets = PRESETS if args.presets == "all" else [p.strip() for p in args.presets.split(",")]
    # bad --techniques / --warm / --reuse-held: one line, exit 2, before any plan
    warm_configs(presets[0], args.warm, bench_space(args).techniques)
    if args.reuse_held:
        reused_rows(args.reuse_held, presets[0], args.held_out)
    cache_path = Path(args.cache) if args.cache else None
    results: dict[str, dict[str, Any]] = {}
    if cache_path is not None and cache_path.exists():
        results = json.loads(cache_path.read_text())
    t0 = time.perf_counter()
    with open_executor(args.dask, args.workers) as pool:
        for preset in presets:
            if preset in results:
                continue
            print(f"== {preset}", flush=True)
            results[preset] = tune_preset(pool, preset, args)
            if cache_path is not None:
                cache_path.parent.mkdir(parents=True, exist_ok=True)
                cache_path.write_text(json.dumps(results, indent=1))
            r = results[preset]
            print(
                f"  tuned {r['tuning_value_s']:,.0f} s on tuning seeds, "
                f"{time.perf_counter() - t0:.0f} s so far",
                flush=True,
            )
        # every hand-set configuration on the held-out seeds (added to older caches)
        for preset in [p for p in presets if p in results]:
            held = results[preset]["held"]
            missing = {"rays": rays_config()} if "rays" not in held else {}
            if missing:
                seeds = list(range(101, 101 + len(held["tuned"]["times"])))
                held.update(held_out(pool, preset, missing, seeds))
                if cache_path is not None:
                    cache_path.write_text(json.dumps(results, indent=1))
    measured = results.get("_measured")
    if measured is None and not args.skip_throughput:
        measured = {
            "rates": {str(w): throughput(w) for w in (1, 2)},
            "speed": planner_speed(args.against),
        }
        results["_measured"] = measured
        if cache_path is not None:
            cache_path.write_text(json.dumps(results, indent=1))
    _write_report(results, args)
    return 0


def _speed_only(args: argparse.Namespace) -> int:
    """``--speed-only``: measure the planner speed again into the cached results and
    rewrite the report (every other figure comes from the cache, unchanged)."""
    from uavchaos.errors import InvalidInputError

    cache_path = Path(args.cache) if args.cache else None
    if cache_path is None or not cache_path.exists():
        raise InvalidInputError("--speed-only", f"needs the cached studies ({args.cache!r})")
    results = json.loads(cache_path.read_text())
    if "rates" not in results.get("_measured", {}):
        raise InvalidInputError("--speed-only", f"{cache_path} holds no trials per second")
    results["_measured"]["speed"] = planner_speed(args.against)
    cache_path.write_text(json.dumps(results, indent=1))
    _write_report(results, args)
    return 0


def _learned_only(args: argparse.Namespace) -> int:
    """``--learned-only``: the learned intruder on the cached studies' rows (the tuned
    configurations from the cache, the hand-set ones from this file), into
    ``--learned-cache`` after every row, then the report rewritten from the caches."""
    from uavchaos.bench._report import run_cached
    from uavchaos.errors import InvalidInputError

    cache_path = Path(args.cache) if args.cache else None
    if cache_path is None or not cache_path.exists():
        raise InvalidInputError("--learned-only", f"needs the cached studies ({args.cache!r})")
    results = json.loads(cache_path.read_text())
    presets = PRESETS if args.presets == "all" else [p.strip() for p in args.presets.split(",")]
    rows = [r.strip() for r in args.learned_rows.split(",") if r.strip()]
    for r in rows:
        if r not in LEARNED_ROWS:
            raise InvalidInputError("--learned-rows", f"unknown {r!r}; one of {LEARNED_ROWS}")
    jobs = learned_jobs(results, presets, rows, args.learned_flight_cap_s)

    def progress(job: tuple[Any, ...], got: dict[str, Any]) -> str:
        h = next(h for h in got["score"]["horizons"] if abs(h["horizon_s"] - 30.0) < 1e-9)
        return f"  {job[0]}: 30 s error / stay {h['error_over_stay']:.2f} ({got['wall_s']:.0f} s)"

    if args.learned_cache:
        run_cached(
            jobs, learned_job, learned_key, args.learned_workers, Path(args.learned_cache),
            run=not args.no_run, announce="learned intruder (bench tuning)", progress=progress,
        )  # fmt: skip
    _write_report(results, args)
    return 0


def _write_report(results: dict[str, Any], args: argparse.Namespace) -> None:
    extra = []
    measured = results.get("_measured")
    if measured is not None:
        rates = {int(w): v for w, v in measured["rates"].items()}
        extra.append(
            "### Trials per second\n\n"
            + md_table(
                ["workers (local processes)", "trials/s"],
                [[w, f"{v:.2f}"] for w, v in rates.items()],
            )
            + "\n\n8 trials of 2 seeds (50m-0obs, sensor 1 m, batch 4, sampler seed 5); a "
            "trial is as slow as its slowest seed in the batch, so 2 workers give less than "
            "twice the rate."
        )
        extra.append(_speed_text(measured["speed"]))
    text = report(results, args, "\n\n".join(extra), load_learned(args.learned_cache))
    write_section("tuning.md", args.section, text, title="Tuning: the thesis' future work")
    print(f"wrote {RESULTS_DIR / 'tuning.md'}", flush=True)
