"""``uavchaos bench flight``: flown time to 90 % coverage at drone speeds.

Every planner is flown closed loop by the bundled mock's vehicle model (``sitl_mock.model.
CascadeModel``: PX4's offboard position/velocity cascade, MPC_XY_P 0.95, MPC_XY_VEL_P_ACC
1.8, tilt and airframe acceleration limits) in simulated time, faster than real time:
setpoints come from the streamer's own interpolation (:class:`uavchaos.mavlink.streamer.
PlanCursor`: position, velocity and acceleration feed-forward) at the streamer's rate and
are held between sends like MAVLink setpoints; the vehicle's positions are "reported" at
the telemetry rate, and coverage, excursion and the predictive fence are computed from
them with the same :class:`~uavchaos.planning.coverage.CoverageGrid` and
:class:`~uavchaos.mavlink.fence.Fence` as a real flight. One configuration is also flown
in real time over MAVLink against ``python -m sitl_mock`` (``--mavlink-check``) to show
that the simulated-time harness and the real link agree.

Each planner is compared with its own unicycle ideal (the thesis' robot at the same
speed), the boustrophedon sweep is flown under the same limits, and every multicopter
row reports its heading Lyapunov exponent and the three observers' 30 s prediction
errors (on the flown track), next to a random walk flown the same way.
"""

from __future__ import annotations

import argparse
import math
import pickle
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavchaos.bench._report import RESULTS_DIR, machine_line, md_table, run_cached

DESCRIPTION = "flown time to 90 % coverage at 5/10/15 m/s, closed loop on the mock's PX4 model"

SPEEDS_MPS = (5.0, 10.0, 15.0)
#: (field name, sensor range m, coverage model): thesis presets and a camera field
FIELDS: dict[str, tuple[float, str]] = {
    "50m-5obs": (1.0, "thesis"),
    "200m-5obs": (4.0, "thesis"),
    "field-500m": (20.0, "footprint"),
}
#: the airframe of the unseen model in the issue: 4 m/s^2; PX4 defaults for the rest
AIRFRAME_ACCEL_MPS2 = 4.0
#: the issue's goal: (field, speed) where the best chaotic planner is compared with 1.5 x sweep
GOAL = ("field-500m", 10.0)
RATE_HZ = 20.0
PHYSICS_HZ = 50.0
TELEMETRY_HZ = 10.0
#: the learned intruder at drone speed (uavchaos.planning.intruder, docs/unpredictability.md):
#: trained on the flown tracks of these seeds, scored on the held-out ones (as bench
#: unpredictability), every flight ending at 90 % reported coverage or this long
INTRUDER_SPEED_MPS = 10.0
INTRUDER_TRAIN_SEEDS = tuple(range(11, 22))
INTRUDER_TEST_SEEDS = tuple(range(1, 11))
INTRUDER_CAP_S = 3000.0


def field_environment(name: str) -> Any:
    from uavchaos.planning.environment import Environment, get_preset

    if name == "field-500m":
        return Environment.rectangle(500.0, 500.0, start_ne=(5.0, 5.0), name="field-500m")
    return get_preset(name)


#: the rows of the ``unpredictability`` levels (uavchaos.planning.levels): fast is the rays
#: row (its options exactly), balanced and high have rows of their own
LEVEL_ROWS: dict[str, str] = {
    "fast": "rays (1000 legs, 64 chaotic headings)",
    "balanced": "level balanced (rays; legs <= 8 s)",
    "high": "level high (rays; legs <= 10 s; picks >= 90 deg apart)",
}


def planner_specs() -> dict[str, dict[str, Any]]:
    """The planners flown (chaotic options as in ``bench thesis`` / ``bench baselines``)."""
    from uavchaos.bench.thesis import BEST_CHASE, chase
    from uavchaos.planning.levels import LEVELS

    base = {"system": "arnold", "index": 3}
    hybrid = {**base, "transit": "logistic", "c": 1.0, "block_steps": 301}
    return {
        "standard Arnold": base,
        "thesis hybrid": {**base, "transit": "logistic", "techniques": ("orientation", "zoning"),
                          "c": 0.65},
        "chase, 30 legs": {**hybrid, "techniques": ("orientation", "frontier"),
                           "extra": chase(30)},
        "best chase (1000 legs)": {**hybrid, "techniques": ("orientation", "frontier"),
                                   "extra": dict(BEST_CHASE)},
        # ours at speed: the best chase with its goal distance in cells, not metres
        "chase at speed (1000 legs, goals >= 2.5 cells)": {
            **hybrid, "techniques": ("orientation", "frontier"),
            "extra": chase(1000, frontier_size_power=0.0, frontier_min_cells=1),
            "min_goal_cells": 2.5,
        },
        # ours for multicopters: straight legs, the best of 64 chaotic headings each; the
        # `unpredictability` level fast (uavchaos.planning.levels), option for option
        "rays (1000 legs, 64 chaotic headings)": {**LEVELS["fast"]},
        # the other two levels: shorter legs, picks apart (docs/unpredictability.md)
        LEVEL_ROWS["balanced"]: {**LEVELS["balanced"]},
        LEVEL_ROWS["high"]: {**LEVELS["high"]},
        # the first high: picks 60 deg apart (learned to 0.77 on field-500m at 10 m/s)
        "rays (legs <= 10 s; picks >= 60 deg apart)": {
            **LEVELS["high"], "extra": {"ray_max_s": 10.0, "ray_spread_deg": 60.0},
        },
        "boustrophedon sweep": {"baseline": "boustrophedon"},
        "random walk": {"baseline": "random"},
    }  # fmt: skip


#: a variant row of ``--try``: "<planner row> + <JSON of technique options>"
VARIANT_SEP = " + "


def spec_for(name: str) -> dict[str, Any]:
    """The options of planner row ``name``, or of a ``--try`` variant: a row of
    :func:`planner_specs` with technique options (``extra``) merged over its own."""
    import json

    specs = planner_specs()
    if name in specs or VARIANT_SEP not in name:
        return specs[name]
    base, _, extra = name.partition(VARIANT_SEP)
    spec = dict(specs[base])
    spec["extra"] = {**dict(spec.get("extra") or {}), **json.loads(extra)}
    return spec


def variant_name(base: str, extra: dict[str, Any]) -> str:
    import json

    return f"{base}{VARIANT_SEP}{json.dumps(extra, sort_keys=True)}"


# ------------------------------------------------------------------------ the flight
@dataclass
class Flown:
    """A closed-loop flight in simulated time, measured from the reported positions."""

    t_s: np.ndarray  # telemetry times
    north_m: np.ndarray
    east_m: np.ndarray
    coverage: np.ndarray
    excursion_m: np.ndarray
    fence_events: int
    time_to_90_s: float | None
    plan_end_s: float | None

    @property
    def max_excursion_m(self) -> float:
        return float(self.excursion_m.max()) if self.excursion_m.size else 0.0

    @property
    def mean_speed_mps(self) -> float:
        if self.t_s.size < 2:
            return 0.0
        d = np.hypot(np.diff(self.north_m), np.diff(self.east_m)).sum()
        return float(d / (self.t_s[-1] - self.t_s[0]))


def simulate_flight(
    samples: Iterable[Any],
    env: Any,
    sensor: Any,
    *,
    accel_mps2: float = 3.0,
    jerk_mps3: float | None = 4.0,
    airframe_accel_mps2: float = AIRFRAME_ACCEL_MPS2,
    flavour: str = "px4",
    target: float = 0.9,
    max_time_s: float = 1e5,
    rate_hz: float = RATE_HZ,
    physics_hz: float = PHYSICS_HZ,
    telemetry_hz: float = TELEMETRY_HZ,
    fence_margin_m: float | None = None,
    settle_s: float = 10.0,
) -> Flown:
    """Fly ``samples`` with the mock's cascade in simulated time (see module docstring).

    ``accel_mps2``/``jerk_mps3`` are the limits the predictive fence assumes (the flown
    limits); ``airframe_accel_mps2`` is what the simulated airframe can do. The flight
    ends when the reported coverage reaches ``target``, ``settle_s`` after the plan's
    end, or at ``max_time_s``."""
    from sitl_mock.model import CascadeGains, CascadeModel, VehicleLimits
    from uavchaos.mavlink.fence import Fence
    from uavchaos.mavlink.streamer import PlanCursor
    from uavchaos.planning.coverage import CoverageGrid

    cursor = PlanCursor(samples)
    t0 = cursor.first_t_s()
    p0 = cursor.state(t0).position
    gains = CascadeGains.px4() if flavour == "px4" else CascadeGains.ardupilot()
    gains.xy_speed_max_mps = 20.0  # what an operator flying 15 m/s sets MPC_XY_VEL_MAX to
    model = CascadeModel(
        VehicleLimits(max_speed_mps=20.0, max_accel_mps2=airframe_accel_mps2), gains, p0[0], p0[1]
    )
    model.down_m = p0[2]
    fence = Fence.from_environment(env, fence_margin_m)
    grid = CoverageGrid(env, sensor)
    dt = 1.0 / physics_hz
    send_every = max(1, round(physics_hz / rate_hz))
    tel_every = max(1, round(physics_hz / telemetry_hz))
    ts, ns, es, cs, xs = [], [], [], [], []
    events = 0
    t90 = None
    plan_end = None
    sp_p, sp_v, sp_a = p0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    prev = (p0[0], p0[1])
    k = 0
    while True:
        t = k * dt
        if t > max_time_s:
            break
        if k % send_every == 0:
            tp = t0 + t
            if plan_end is None and cursor.done_at(tp):
                plan_end = t
            st = cursor.state(tp)
            sp_p, sp_v, sp_a = st.position, st.velocity, st.acceleration
            cursor.forget_before(tp - 1.0)
        model.step(dt, sp_p, sp_v, accel_ff=sp_a)
        k += 1
        if k % tel_every == 0:
            n, e = model.north_m, model.east_m
            cov = grid.add_path(np.array([n]), np.array([e]), prev_ne=prev)
            prev = (n, e)
            ts.append(k * dt)
            ns.append(n)
            es.append(e)
            cs.append(float(cov[-1]))
            xs.append(fence.excursion_m(n, e))
            if fence.predict(n, e, model.vn_mps, model.ve_mps, accel_mps2, jerk_mps3).breach:
                events += 1
            if t90 is None and cs[-1] >= target - 1e-12:
                t90 = k * dt
                break
            if plan_end is not None and k * dt > plan_end + settle_s:
                break
    return Flown(
        np.array(ts), np.array(ns), np.array(es), np.array(cs), np.array(xs), events, t90,
        plan_end,
    )  # fmt: skip


# ------------------------------------------------------------------------------ runs
@dataclass
class FlightRun:
    field_name: str
    planner: str
    speed_mps: float
    seed: int
    ideal_t90_s: float | None  # the unicycle at the same speed (the thesis' robot)
    planned_t90_s: float | None  # the multicopter trajectory
    flown_t90_s: float | None  # measured from the simulated vehicle's reported positions
    max_excursion_m: float
    mean_speed_mps: float
    fence_events: int
    pe_cv_m: float
    pe_circle_m: float
    pe_analog_m: float
    lyap: float
    plan_wall_s: float
    ideal_wall_s: float
    sim_s: float
    track: dict[str, np.ndarray] | None = field(default=None)


def _make(env: Any, vehicle: Any, sensor: Any, spec: dict[str, Any], seed: int, stop: Any):
    from uavchaos.planning.baselines import make_baseline
    from uavchaos.planning.planner import PlannerConfig, make_planner

    spec = dict(spec)
    if "baseline" in spec:
        return make_baseline(spec["baseline"], env, vehicle, sensor, stop, seed)
    cells = spec.pop("min_goal_cells", None)
    if cells is not None:
        spec["extra"] = {**spec["extra"], "frontier_min_m": cells * sensor.cell_size_m}
    spec["techniques"] = tuple(spec.get("techniques", ()))
    return make_planner(env, vehicle, sensor, PlannerConfig(seed=seed, **spec), stop)


def run_one(args: tuple[str, str, float, int, bool]) -> FlightRun:
    """One (field, planner, speed, seed): ideal, planned and flown (in a worker)."""
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle
    from uavchaos.planning.unpredictability import lyapunov_heading, prediction_error

    field_name, planner_name, speed, seed, keep = args
    env = field_environment(field_name)
    rng, model = FIELDS[field_name]
    sensor = Sensor(range_m=rng, model=model)  # type: ignore[arg-type]
    spec = spec_for(planner_name)
    cap = 400_000.0 / speed
    stop = StopCondition(0.9, max_time_s=cap)
    t = time.perf_counter()
    ideal = _make(env, Vehicle(speed_mps=speed), sensor, spec, seed, stop)
    ideal.run()
    ideal_wall = time.perf_counter() - t
    vehicle = Vehicle(speed_mps=speed, model="multicopter")
    t = time.perf_counter()
    planned = _make(env, vehicle, sensor, spec, seed, stop)
    planned.run()
    plan_wall = time.perf_counter() - t
    flyer = _make(env, vehicle, sensor, spec, seed, StopCondition(None, max_time_s=cap))
    flown = simulate_flight(_samples(flyer), env, sensor, max_time_s=cap)
    pe = prediction_error(flown.t_s, flown.north_m, flown.east_m, analog=True)
    lyap = lyapunov_heading(flown.t_s, flown.north_m, flown.east_m)
    track = None
    if keep:
        k = max(1, len(flown.t_s) // 20_000)
        track = {"north_m": flown.north_m[::k], "east_m": flown.east_m[::k]}
    return FlightRun(
        field_name, planner_name, speed, seed, ideal.times_to_target.get(0.9),
        planned.times_to_target.get(0.9), flown.time_to_90_s, flown.max_excursion_m,
        flown.mean_speed_mps, flown.fence_events, pe.cv_m, pe.circle_m, pe.analog_m, lyap,
        plan_wall, ideal_wall, float(flown.t_s[-1]) if flown.t_s.size else 0.0, track,
    )  # fmt: skip


def _samples(planner: Any):
    for block in planner.blocks():
        yield from block.samples()


#: (field, planner, speed, training seeds, test seeds)
IntruderJob = tuple[str, str, float, tuple[int, ...], tuple[int, ...]]


def intruder_one(job: IntruderJob) -> dict[str, Any]:
    """One (field, planner, speed): the learned intruder trained on the flown tracks
    (reported positions) of the training seeds and scored on the test seeds' (in a
    worker). The flights are ``run_one``'s, ending at 90 % reported coverage or after
    ``INTRUDER_CAP_S``."""
    from uavchaos.planning.intruder import Track, learned_intruder_score
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle

    field_name, planner_name, speed, train, test = job
    t0 = time.perf_counter()
    env = field_environment(field_name)
    rng, model = FIELDS[field_name]
    sensor = Sensor(range_m=rng, model=model)  # type: ignore[arg-type]
    spec = spec_for(planner_name)
    vehicle = Vehicle(speed_mps=speed, model="multicopter")
    stop = StopCondition(None, max_time_s=400_000.0 / speed)
    tracks: dict[int, Track] = {}
    for seed in (*train, *test):
        flyer = _make(env, vehicle, sensor, spec, seed, stop)
        flown = simulate_flight(_samples(flyer), env, sensor, max_time_s=INTRUDER_CAP_S)
        tracks[seed] = Track(flown.t_s, flown.north_m, flown.east_m)
    score = learned_intruder_score(lambda s: tracks[s], env, sensor, train, test)
    return {
        "score": score.as_dict(),
        "flight_s": float(np.median([tracks[s].t_s[-1] for s in test])),
        "wall_s": time.perf_counter() - t0,
    }


def _intruder_key(job: IntruderJob) -> str:
    f, name, v, train, test = job
    return f"{f}|{name}|{v:g}|{train[0]}-{train[-1]}|{test[0]}-{test[-1]}"


def run_intruder(jobs: Sequence[IntruderJob], workers: int, cache: Path | None,
                 no_run: bool = False) -> dict[str, Any]:  # fmt: skip
    def progress(job: IntruderJob, res: Any) -> str:
        h30 = next(h for h in res["score"]["horizons"] if h["horizon_s"] == 30.0)
        return (f"  {_intruder_key(job)}: 30 s error/stay {h30['error_over_stay']:.2f}"
                f" ({res['wall_s']:.0f} s)")  # fmt: skip

    return run_cached(jobs, intruder_one, _intruder_key, workers, cache, run=not no_run,
                      announce="flight bench, learned intruder", progress=progress)  # fmt: skip


def intruder_report(results: dict[str, FlightRun], scores: dict[str, Any],
                    jobs: Sequence[IntruderJob]) -> str:  # fmt: skip
    """The learned intruder beside the flown time, per (field, planner) at the speed."""
    if not jobs:
        return ""
    header = ["field", "planner", "flown t90 (s) median [IQR]", "x sweep's flown t90",
              "learned 10 / 30 / 60 s error (m)", "stay 30 s (m)", "30 s error / stay",
              "10 / 60 s error / stay", "stronger learner (30 s)",
              "flight (s, median)"]  # fmt: skip
    rows = []
    worst: dict[str, tuple[float, float]] = {}
    missing: list[str] = []
    speed = jobs[0][2]
    for job in jobs:
        f, name, v, train, test = job
        res = scores.get(_intruder_key(job))
        if res is None:
            missing.append(f"{f}: {name}")
            continue
        by_h = {h["horizon_s"]: h for h in res["score"]["horizons"]}
        flown = _med([r.flown_t90_s for r in _runs(results, f, name, v)])
        sweep = _med([r.flown_t90_s for r in _runs(results, f, "boustrophedon sweep", v)])
        x = flown[0] / sweep[0] if math.isfinite(flown[0]) and sweep[0] > 0 else math.inf
        r30 = float(by_h[30.0]["error_over_stay"])
        rows.append([
            f, name, _fmt(flown), f"{x:.2f}" if math.isfinite(x) else "-",
            " / ".join(f"{by_h[h]['error_m']:.1f}" for h in (10.0, 30.0, 60.0)),
            f"{by_h[30.0]['stay_m']:.1f}", f"**{r30:.2f}**",
            f"{by_h[10.0]['error_over_stay']:.2f} / {by_h[60.0]['error_over_stay']:.2f}",
            by_h[30.0]["learner"], f"{res['flight_s']:,.0f}",
        ])  # fmt: skip
        w = worst.get(name, (0.0, math.inf))
        worst[name] = (max(w[0], x), min(w[1], r30))
    train, test = jobs[0][3], jobs[0][4]
    lines = [
        f"- {name}: worst {w[0]:.2f} x the sweep's flown time, worst 30 s error / stay {w[1]:.2f}"
        for name, w in worst.items()
        if "baseline" not in planner_specs()[name]
    ]
    return (
        f"## The learned intruder at {speed:g} m/s\n\n"
        "The learned intruder of `bench unpredictability` (`uavchaos.planning.intruder`, "
        "docs/unpredictability.md), here on the **flown** tracks (the reported positions at "
        f"{TELEMETRY_HZ:g} Hz) of the multicopter flights above: trained on seeds "
        f"{train[0]}..{train[-1]} ({len(train)} flights), scored on the held-out seeds "
        f"{test[0]}..{test[-1]} ({len(test)} flights) that it never saw; every flight ends at "
        f"90 % reported coverage or after {INTRUDER_CAP_S:,.0f} s. The coverage map it "
        "replays uses the field's sensor (cells of 1, 4 and 10 m). *x sweep's flown t90*: "
        "the flown time to 90 % (the table above) over the sweep's. Cached in "
        "`out/bench_cache/flight_intruder.pkl`.\n\n"
        "Worst over the fields:\n\n" + "\n".join(lines) + "\n\n" + md_table(header, rows) + "\n"
        + (f"\nNot scored yet ({len(missing)} of {len(jobs)} rows; the same command scores "
           "them, resuming from the cache): " + "; ".join(missing) + ".\n" if missing else "")
    )  # fmt: skip


# ---------------------------------------------------------------------------- report
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=int, default=5, help="named seeds 1..N")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--fields", default=",".join(FIELDS), help="comma list of " + ", ".join(FIELDS))
    p.add_argument("--speeds", default=",".join(f"{v:g}" for v in SPEEDS_MPS))
    p.add_argument("--planners", default="all", help="comma list of planner names, or all")
    p.add_argument("--cache", default="out/bench_cache/flight.pkl", help="'' to disable")
    p.add_argument("--no-run", action="store_true", help="report from the cache only")
    p.add_argument("--skip-speed", action="store_true", help="skip the planning-speed check")
    p.add_argument(
        "--intruder-planners",
        default="all",
        help="planners scored by the learned intruder at --intruder-speed ('' none, or all)",
    )
    p.add_argument("--intruder-speed", type=float, default=INTRUDER_SPEED_MPS)
    p.add_argument(
        "--intruder-level-speeds", default="", metavar="V,V",
        help="also score the unpredictability levels' rows with the learned intruder at "
        "these speeds (comma list, each one of --speeds), a section per speed",
    )  # fmt: skip
    p.add_argument(
        "--intruder-level-rows", choices=("levels", "all"), default="levels",
        help="rows scored at --intruder-level-speeds: the levels' (default) or every "
        "--intruder-planners row, as at --intruder-speed",
    )  # fmt: skip
    p.add_argument("--intruder-train-seeds", type=int, default=len(INTRUDER_TRAIN_SEEDS),
                   help="training flights: seeds 11..10+N")  # fmt: skip
    p.add_argument("--intruder-test-seeds", type=int, default=len(INTRUDER_TEST_SEEDS),
                   help="held-out flights: seeds 1..N (N <= 10)")  # fmt: skip
    p.add_argument("--intruder-cache", default="out/bench_cache/flight_intruder.pkl",
                   help="'' to disable")  # fmt: skip
    p.add_argument(
        "--try", dest="try_cases", default="", metavar="FIELD:SPEED,...",
        help="score variants of --try-base with the learned intruder at these (field, "
        "speed) cases and print a table (no report is written; cached with the intruder)",
    )  # fmt: skip
    p.add_argument("--try-base", default="high", metavar="PLANNER",
                   help="the row the variants start from: a level (fast, balanced, high) "
                   "or a planner row's name (default: high)")  # fmt: skip
    p.add_argument(
        "--try-variant", action="append", default=[], metavar="KEY=VALUE,...",
        help="one variant: technique options over the base's (repeatable, one row each)",
    )  # fmt: skip
    p.add_argument(
        "--mavlink-check",
        action="store_true",
        help="also fly one configuration in real time over MAVLink against the mock",
    )


def _key(job: tuple[str, str, float, int, bool]) -> str:
    return f"{job[0]}|{job[1]}|{job[2]:g}|{job[3]}"


def run_jobs(jobs: Sequence[tuple[str, str, float, int, bool]], workers: int,
             cache: Path | None, no_run: bool = False) -> dict[str, FlightRun]:  # fmt: skip
    done: dict[str, FlightRun] = {}
    if cache is not None and cache.exists():
        with open(cache, "rb") as fh:
            done = pickle.load(fh)
    todo = [j for j in jobs if _key(j) not in done]
    if todo and not no_run:
        print(f"flight bench: {len(todo)} runs to do, {len(jobs) - len(todo)} cached", flush=True)
        with ProcessPoolExecutor(max_workers=max(1, workers)) as ex:
            for k, (job, res) in enumerate(zip(todo, ex.map(run_one, todo), strict=True)):
                done[_key(job)] = res
                if cache is not None and (k % 10 == 9 or k == len(todo) - 1):
                    cache.parent.mkdir(parents=True, exist_ok=True)
                    with open(cache, "wb") as fh:
                        pickle.dump(done, fh)
                print(f"  {k + 1}/{len(todo)} {_key(job)}: flown t90 "
                      f"{res.flown_t90_s if res.flown_t90_s is None else round(res.flown_t90_s)}"
                      f" s, excursion {res.max_excursion_m:.2f} m", flush=True)  # fmt: skip
    return {_key(j): done[_key(j)] for j in jobs if _key(j) in done}


def _runs(results: dict[str, FlightRun], f: str, name: str, v: float) -> list[FlightRun]:
    return [r for r in results.values() if (r.field_name, r.planner, r.speed_mps) == (f, name, v)]


def _med(vals: Sequence[float | None]) -> tuple[float, float, float]:
    """Median and IQR; an unreached target counts as infinitely slow."""
    arr = np.array([math.inf if v is None else float(v) for v in vals])
    if not arr.size:
        return (math.nan, math.nan, math.nan)
    q = np.percentile(arr, [25, 50, 75], method="lower")
    return float(q[1]), float(q[0]), float(q[2])


def _fmt(m: tuple[float, float, float]) -> str:
    if not math.isfinite(m[0]):
        return "not reached"
    hi = "inf" if not math.isfinite(m[2]) else f"{m[2]:,.0f}"
    return f"{m[0]:,.0f} [{m[1]:,.0f}, {hi}]"


def report(results: dict[str, FlightRun], seeds: int, fields: Sequence[str],
           speeds: Sequence[float], planners: Sequence[str], elapsed_s: float,
           intruder: tuple[Sequence[str], float, Sequence[int], Sequence[int]] | None = None,
           level_speeds: Sequence[float] = (), level_rows: str = "levels",
           ) -> str:  # fmt: skip
    from uavchaos.planning.options import PRODUCT_UNPREDICTABILITY

    header = [
        "field", "v (m/s)", "planner", "flown t90 (s) median [IQR]", "flown / ideal",
        "planned t90 (s)", "unicycle ideal t90 (s)", "max excursion (m)", "mean speed (m/s)",
        "fence events", "30 s pred. err. CV / circle / pattern (m)", "heading LE (1/s)",
    ]  # fmt: skip
    rows = []
    worst_exc = 0.0
    goal_lines = []
    goal = ""
    for f in fields:
        for v in speeds:
            sweep_flown = sweep_ideal = None
            best: tuple[float, str, float] | None = None
            rw_pe = math.nan
            rw_all = [math.nan] * 3
            for name in planners:
                runs = _runs(results, f, name, v)
                if not runs:
                    continue
                flown = _med([r.flown_t90_s for r in runs])
                ideal = _med([r.ideal_t90_s for r in runs])
                planned = _med([r.planned_t90_s for r in runs])
                exc = max(r.max_excursion_m for r in runs)
                worst_exc = max(worst_exc, exc)
                pe = [float(np.median([getattr(r, a) for r in runs]))
                      for a in ("pe_cv_m", "pe_circle_m", "pe_analog_m")]  # fmt: skip
                ratio = flown[0] / ideal[0] if math.isfinite(flown[0]) else math.inf
                rows.append([
                    f, f"{v:g}", name, _fmt(flown), f"{ratio:.2f}" if math.isfinite(ratio)
                    else "-", _fmt(planned), _fmt(ideal), f"{exc:.2f}",
                    f"{np.median([r.mean_speed_mps for r in runs]):.2f}",
                    str(sum(r.fence_events for r in runs)),
                    " / ".join(f"{x:.1f}" for x in pe),
                    f"{np.median([r.lyap for r in runs]):.3f}",
                ])  # fmt: skip
                if name == "boustrophedon sweep":
                    sweep_flown, sweep_ideal = flown[0], ideal[0]
                elif name == "random walk":
                    rw_pe, rw_all = min(pe[0], pe[1]), pe
                elif best is None or flown[0] < best[0]:
                    # the better (smaller-error) generic observer, as bench thesis
                    best = (flown[0], name, min(pe[0], pe[1]), ideal[0], pe)
            if sweep_flown and best is not None:
                goal_lines.append(
                    f"- {f} at {v:g} m/s: best chaotic planner **{best[1]}**, flown "
                    f"{best[0]:,.0f} s = **{best[0] / sweep_flown:.2f} x** the sweep's "
                    f"{sweep_flown:,.0f} s (its unicycle ideal: {best[3] / sweep_flown:.2f} x); "
                    f"its better generic observer misses by {best[2]:.1f} m (random walk: "
                    f"{rw_pe:.1f} m)"
                )
                if (f, v) == GOAL:
                    # every observer (CV, circle, pattern) misses it at least as far
                    unpred = all(b >= r for b, r in zip(best[4], rw_all, strict=True))
                    met = best[0] <= 1.5 * sweep_flown and unpred
                    goal = (
                        f"**Goal** (issue: at {v:g} m/s on {f} the best chaotic planner within "
                        "1.5 x the sweep's flown time, prediction errors at or above the random "
                        f"walk's): **{'met' if met else 'not met'}**: "
                        f"{best[0] / sweep_flown:.2f} x "
                        f"by **{best[1]}**; its 30 s prediction errors (CV / circle / pattern) "
                        + " / ".join(f"{x:.1f}" for x in best[4])
                        + " m against the random "
                        "walk's " + " / ".join(f"{x:.1f}" for x in rw_all) + " m. It "
                        f"splits into the planner's unicycle ideal, {best[3] / sweep_flown:.2f}"
                        " x the sweep's flown time (its coverage efficiency at this sensor "
                        f"scale), times what the dynamics cost it, {best[0] / best[3]:.2f} x "
                        "(the sweep's lane ends cost it "
                        f"{sweep_flown / sweep_ideal:.2f} x)."
                    )
    cmd = (
        f"uavchaos bench flight --seeds {seeds} --fields {','.join(fields)} "
        f"--speeds {','.join(f'{v:g}' for v in speeds)}"
    )
    if intruder is not None:
        inames, ispeed, train, test = intruder
        which = "all" if list(inames) == list(planners) else ",".join(inames)
        cmd += (
            f" --intruder-planners '{which}' --intruder-speed {ispeed:g} "
            f"--intruder-train-seeds {len(train)} --intruder-test-seeds {len(test)}"
        )
        if level_speeds:
            cmd += " --intruder-level-speeds " + ",".join(f"{v:g}" for v in level_speeds)
            cmd += " --intruder-level-rows all" * (level_rows == "all")
    return (
        "# Flown coverage at drone speeds\n\n"
        f"Machine: {machine_line()}. Command: `{cmd}` ({elapsed_s / 60:.1f} min for the runs "
        f"not yet in the cache `out/bench_cache/flight.pkl`; {len(results)} runs). Seeds "
        f"1..{seeds}: medians and inter-quartile ranges; a run that does not reach 90 % "
        "counts as infinitely slow.\n\n"
        "Every planner is flown closed loop, in simulated time, by the bundled mock's "
        "vehicle: PX4's offboard position/velocity cascade (MPC_XY_P 0.95, MPC_XY_VEL_P_ACC "
        f"1.8), airframe acceleration {AIRFRAME_ACCEL_MPS2:g} m/s^2, setpoints with position, "
        f"velocity and acceleration feed-forward at {RATE_HZ:g} Hz, positions reported at "
        f"{TELEMETRY_HZ:g} Hz. Plans: the multicopter model with PX4's defaults "
        "(MPC_ACC_HOR 3 m/s^2, MPC_JERK_AUTO 4 m/s^3). *Flown t90*: coverage measured from "
        "the reported positions. *Planned t90*: the multicopter trajectory's own clock. "
        "*Unicycle ideal*: the thesis' robot at the same speed (instant turns), the "
        "planner's own ideal. *Max excursion*: how far a reported position went outside the "
        "area or into an obstacle (worst over seeds). *Fence events*: reported states whose "
        "predicted stop (v^2/2a + v a/2j along the velocity) left the fence (0.25 m margin). "
        "Unpredictability is measured on the flown track. Fields: "
        + ", ".join(f"{k} (sensor {r:g} m, {m} coverage)" for k, (r, m) in FIELDS.items())
        + ". The `unpredictability` levels (docs/unpredictability.md) are rows, option for "
        "option: "
        + "; ".join(f"{lv} = {row}" for lv, row in LEVEL_ROWS.items() if row in planners)
        + f" (the shipped default: {PRODUCT_UNPREDICTABILITY}; the learned intruder at the "
        "end).\n\n"
        f"Worst excursion over every run: **{worst_exc:.3f} m**.\n\n"
        + (goal + "\n\n" if goal else "")
        + "\n".join(goal_lines)
        + "\n\n"
        + md_table(header, rows)
        + "\n"
    )


def _names(text: str, specs: dict[str, Any]) -> list[str]:
    """Planner names from a comma list (a name may hold a comma: ``chase, 30 legs``)."""
    from uavchaos.cli import CLIError

    out: list[str] = []
    part = ""
    for tok in text.split(","):
        part = f"{part},{tok}" if part else tok.strip()
        if part in specs:
            out.append(part)
            part = ""
    if part:
        raise CLIError(f"unknown planner {part!r}; one of {', '.join(specs)}")
    return out


def try_variants(args: argparse.Namespace) -> str:
    """``--try``: the learned intruder's 30 s error / stay and the flight's length for the
    base row and each variant, per (field, speed); a table for the reader, not the report."""
    from uavchaos.cli import CLIError
    from uavchaos.cli.plan import parse_extra
    from uavchaos.errors import InvalidInputError
    from uavchaos.planning.techniques import check_extra

    specs = planner_specs()
    base = LEVEL_ROWS.get(args.try_base, args.try_base)
    if base not in specs or "baseline" in specs[base]:
        raise CLIError(f"--try-base: expected a level or a chaotic planner row, got "
                       f"{args.try_base!r}")  # fmt: skip
    cases = []
    for item in (c for c in args.try_cases.split(",") if c):
        f, _, v = item.partition(":")
        try:
            speed = float(v)
        except ValueError:
            speed = math.nan
        if f not in FIELDS or not 0 < speed <= 200:
            raise CLIError(f"--try: expected FIELD:SPEED (FIELD one of {', '.join(FIELDS)}, "
                           f"SPEED in (0, 200] m/s), got {item!r}")  # fmt: skip
        cases.append((f, speed))
    names = [base]
    for item in args.try_variant:
        try:
            extra = parse_extra([t for t in item.split(",") if t], "--try-variant")
            check_extra(extra)
        except InvalidInputError as exc:
            raise CLIError(f"--try-variant {exc.field.removeprefix('planner.extra.')}: "
                           f"{exc.reason}") from None  # fmt: skip
        names.append(variant_name(base, extra))
    if not (2 <= args.intruder_train_seeds and 1 <= args.intruder_test_seeds <= 10):
        raise CLIError("need --intruder-train-seeds >= 2 and 1 <= --intruder-test-seeds <= 10")
    train = tuple(range(11, 11 + args.intruder_train_seeds))
    test = tuple(range(1, 1 + args.intruder_test_seeds))
    jobs = [(f, n, v, train, test) for f, v in cases for n in names]
    icache = Path(args.intruder_cache) if args.intruder_cache else None
    scores = run_intruder(jobs, args.workers, icache, args.no_run)
    rows = []
    for job in jobs:
        res = scores.get(_intruder_key(job))
        if res is None:
            continue
        f, name, v = job[:3]
        by_h = {h["horizon_s"]: h for h in res["score"]["horizons"]}
        label = "base" if name == base else name.partition(VARIANT_SEP)[2]
        rows.append([f, f"{v:g}", label, f"**{by_h[30.0]['error_over_stay']:.2f}**",
                     f"{by_h[10.0]['error_over_stay']:.2f} / "
                     f"{by_h[60.0]['error_over_stay']:.2f}",
                     f"{by_h[30.0]['stay_m']:.1f}", f"{res['flight_s']:,.0f}"])  # fmt: skip
    head = (f"Base: {base}. The learned intruder trained on the flown tracks of seeds "
            f"{train[0]}..{train[-1]}, scored on {test[0]}..{test[-1]}; a flight ends at 90 % "
            f"reported coverage or after {INTRUDER_CAP_S:,.0f} s.\n\n")  # fmt: skip
    return head + md_table(["field", "m/s", "variant (technique options over the base)",
                            "30 s error / stay", "10 / 60 s", "stay 30 s (m)",
                            "flight (s, median of the test seeds)"], rows)  # fmt: skip


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    if args.try_cases or args.try_variant:
        if not args.try_cases:
            from uavchaos.cli import CLIError

            raise CLIError("--try-variant: only with --try FIELD:SPEED")
        print(try_variants(args), flush=True)
        return 0
    fields = [f for f in args.fields.split(",") if f]
    for f in fields:
        if f not in FIELDS:
            from uavchaos.cli import CLIError

            raise CLIError(f"unknown field {f!r}; one of {', '.join(FIELDS)}")
    speeds = [float(v) for v in args.speeds.split(",") if v]
    specs = planner_specs()
    names = list(specs) if args.planners == "all" else _names(args.planners, specs)
    jobs = [(f, p, v, s, False) for f in fields for v in speeds for p in names
            for s in range(1, args.seeds + 1)]  # fmt: skip
    inames = [] if not args.intruder_planners else (
        names if args.intruder_planners == "all" else _names(args.intruder_planners, specs)
    )  # fmt: skip
    if inames and not (2 <= args.intruder_train_seeds and 1 <= args.intruder_test_seeds <= 10):
        from uavchaos.cli import CLIError

        raise CLIError("need --intruder-train-seeds >= 2 and 1 <= --intruder-test-seeds <= 10")
    train = tuple(range(11, 11 + args.intruder_train_seeds))
    test = tuple(range(1, 1 + args.intruder_test_seeds))
    ijobs = [(f, n, args.intruder_speed, train, test) for f in fields for n in inames]
    try:
        lspeeds = [float(v) for v in args.intruder_level_speeds.split(",") if v.strip()]
    except ValueError:
        lspeeds = [math.nan]
    if any(v not in speeds or v == args.intruder_speed for v in lspeeds):
        from uavchaos.cli import CLIError

        raise CLIError(
            f"--intruder-level-speeds: expected speeds of --speeds other than "
            f"--intruder-speed, got {args.intruder_level_speeds!r}"
        )
    level_rows = (
        inames
        if args.intruder_level_rows == "all"
        else [n for n in LEVEL_ROWS.values() if n in names]
    )
    level_jobs = {v: [(f, n, v, train, test) for f in fields for n in level_rows] for v in lspeeds}
    # the intruder's table reads the flown times at its speed (and the sweep's)
    ispeed = [] if args.intruder_speed in speeds or not inames else [args.intruder_speed]
    jobs += [(f, p, v, s, False) for f in fields for v in ispeed
             for p in dict.fromkeys([*inames, "boustrophedon sweep"])
             for s in range(1, args.seeds + 1)]  # fmt: skip
    cache = Path(args.cache) if args.cache else None
    results = run_jobs(jobs, args.workers, cache, args.no_run)
    icache = Path(args.intruder_cache) if args.intruder_cache else None
    scores = run_intruder([*ijobs, *(j for js in level_jobs.values() for j in js)],
                          args.workers, icache, args.no_run)  # fmt: skip
    md = report(results, args.seeds, fields, speeds, names, time.perf_counter() - t0,
                intruder=(inames, args.intruder_speed, train, test),
                level_speeds=lspeeds, level_rows=args.intruder_level_rows)  # fmt: skip
    figs = figures(fields, speeds, names, results)
    md += "\n" + "\n".join(f"![{c}]({p})" for p, c in figs) + "\n"
    if ijobs:
        md += "\n" + intruder_report(results, scores, ijobs)
    for js in level_jobs.values():
        md += "\n" + intruder_report(results, scores, js)
    if not args.skip_speed:
        md += "\n" + speed_check() + "\n"
    if args.mavlink_check:
        md += "\n" + mavlink_check() + "\n"
    if args.skip_speed or args.mavlink_check:
        flags = " --skip-speed" * args.skip_speed + " --mavlink-check" * args.mavlink_check
        md = md.replace("`uavchaos bench flight ", f"`uavchaos bench flight{flags} ", 1)
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    out = RESULTS_DIR / "flight.md"
    out.write_text(md)
    print(f"wrote {out}", flush=True)
    return 0


def figures(fields, speeds, names, results) -> list[tuple[str, str]]:
    """Flown t90 against speed per field, and one plan-vs-flown track with the fence."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = []
    fig_dir = RESULTS_DIR / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(fields), figsize=(5 * len(fields), 4), squeeze=False)
    for ax, f in zip(axes[0], fields, strict=True):
        for name in names:
            ys = []
            for v in speeds:
                runs = [
                    r.flown_t90_s
                    for r in results.values()
                    if r.field_name == f and r.planner == name and r.speed_mps == v
                ]
                ys.append(_med(runs)[0] if runs else math.nan)
            ax.plot(speeds, ys, marker="o", label=name)
        ax.set_title(f)
        ax.set_xlabel("speed (m/s)")
        ax.set_ylabel("flown time to 90 % (s)")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    p = fig_dir / "flight_t90.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    out.append((f"figures/{p.name}", "flown time to 90 % against speed"))
    # one track: plan and flown positions with the fence, 50m-5obs at 10 m/s
    if "50m-5obs" in fields:
        run = run_one(("50m-5obs", "standard Arnold", 10.0, 1, True))
        out.append(track_figure(run, fig_dir / "flight_track_50m.png"))
    return out


def track_figure(run: FlightRun, path: Path) -> tuple[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavchaos.planning.planner import PlannerConfig, make_planner
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle

    env = field_environment(run.field_name)
    rng, model = FIELDS[run.field_name]
    spec = dict(planner_specs()[run.planner])
    spec["techniques"] = tuple(spec.get("techniques", ()))
    plan = make_planner(env, Vehicle(speed_mps=run.speed_mps, model="multicopter"),
                        Sensor(rng, model), PlannerConfig(seed=run.seed, **spec),  # type: ignore[arg-type]
                        StopCondition(0.9)).run()  # fmt: skip
    fig, ax = plt.subplots(figsize=(6, 6))
    x, y = env.area.exterior.xy
    ax.plot(x, y, "k-", lw=1.5, label="fence (area)")
    for o in env.obstacles:
        ox, oy = o.exterior.xy
        ax.fill(ox, oy, color="0.6", label=None)
    ax.plot(plan.east_m, plan.north_m, "-", lw=0.4, color="tab:blue", label="plan")
    assert run.track is not None
    ax.plot(run.track["east_m"], run.track["north_m"], "-", lw=0.4, color="tab:red",
            alpha=0.7, label="flown (reported)")  # fmt: skip
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(f"{run.planner} at {run.speed_mps:g} m/s on {run.field_name}: "
                 f"max excursion {run.max_excursion_m:.2f} m", fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return (f"figures/{path.name}", "plan and flown track with the fence")


def _plan_wall(
    env: Any, vehicle: Any, cfg: dict[str, Any], seed: int
) -> tuple[float, float, float]:
    """(CPU s, simulated s, CPU s of the re-timing) of one plan of ``env`` to 90 %: the
    process's CPU time, so that a machine shared with other jobs does not skew the ratio
    (the planner is single-threaded, so on an idle machine CPU and wall time agree). The
    re-timing's share (multicopter: the shaper's ``feed``, ``flush`` and
    ``record_times``, timed in place; 0 for the unicycle) says what is left of the
    difference."""
    from uavchaos.planning.planner import PlannerConfig, make_planner
    from uavchaos.planning.types import Sensor, StopCondition

    p = make_planner(env, vehicle, Sensor(1.0), PlannerConfig(seed=seed, **cfg), StopCondition(0.9))
    shaping = [0.0]
    if p.shaper is not None:
        for name in ("feed", "flush", "record_times"):
            method = getattr(p.shaper, name)

            def timed(*args: Any, _method: Any = method) -> Any:
                t0 = time.process_time()
                try:
                    return _method(*args)
                finally:
                    shaping[0] += time.process_time() - t0

            setattr(p.shaper, name, timed)  # the instance's, shadowing the method
    t = time.process_time()
    res = p.run()
    return time.process_time() - t, float(res.t_s[-1]), shaping[0]


#: runs per seed and model in :func:`speed_check` (the fastest is kept)
SPEED_RUNS = 3


def speed_check(seeds: Sequence[int] = (1, 2, 3)) -> str:
    """Planning cost of the multicopter model: CPU time per simulated second of a plan of
    the 200 m preset to 90 %, multicopter over unicycle: each seed planned ``SPEED_RUNS`` times
    per model, the models interleaved so that load changes hit both alike (the first run
    also warms the compiled kernels and caches), the fastest run kept (on a shared
    machine a run only gets slower: load, and fresh memory, which a virtual machine may
    hand out slowly), median over ``seeds``."""
    import gc

    from uavchaos.planning.environment import get_preset
    from uavchaos.planning.types import Vehicle

    env = get_preset("200m-0obs")
    configs = {
        "standard Arnold": {"system": "arnold", "index": 3},
        "thesis hybrid": {"system": "arnold", "index": 3, "transit": "logistic",
                          "techniques": ("orientation", "zoning"), "c": 0.65},
    }  # fmt: skip
    rows = []
    worst = 0.0
    for name, cfg in configs.items():
        for v in (1.0, 5.0, 10.0):
            rate: dict[str, list[float]] = {"unicycle": [], "multicopter": []}
            shaping: list[float] = []
            for seed in seeds:
                runs: dict[str, list[tuple[float, float, float]]] = {}
                for _ in range(SPEED_RUNS):  # the first also warms: compiled kernels, caches
                    for model in ("unicycle", "multicopter"):
                        gc.collect()
                        vehicle = Vehicle(speed_mps=v, model=model)
                        runs.setdefault(model, []).append(_plan_wall(env, vehicle, cfg, seed))
                for model, done in runs.items():
                    wall, sim, shape_s = min(done, key=lambda r: r[0] / r[1])
                    rate[model].append(wall / sim)
                    if model == "multicopter":
                        shaping.append(shape_s / sim)
            uni, mc = float(np.median(rate["unicycle"])), float(np.median(rate["multicopter"]))
            worst = max(worst, mc / uni)
            rows.append([name, f"{v:g}", f"{uni * 1e6:.1f}", f"{mc * 1e6:.1f}",
                         f"{float(np.median(shaping)) * 1e6:.1f}", f"{mc / uni:.2f}"])  # fmt: skip
    return (
        "## Planning speed of the multicopter model\n\n"
        "CPU time per simulated second of a plan of 200m-0obs to 90 % (thesis sensor, "
        f"1 m), median of seeds {', '.join(map(str, seeds))}; each seed planned "
        f"{SPEED_RUNS} times per model, the models interleaved, the fastest run kept (the "
        "first also warms the compiled kernels). "
        f"Target <= 2 x the unicycle; worst ratio **{worst:.2f} x**. *Re-timing*: the "
        "multicopter plan's time in the trajectory shaper (`uavchaos/planning/trajectory.py`"
        ", timed in place), part of its total.\n\n"
        + md_table(
            [
                "planner",
                "v (m/s)",
                "unicycle (us per sim-s)",
                "multicopter (us per sim-s)",
                "of which re-timing",
                "ratio",
            ],
            rows,
        )  # fmt: skip
    )


def mavlink_check() -> str:
    """One configuration flown in real time over MAVLink against the mock (PX4 flavour,
    cascade dynamics) next to the simulated-time harness: the harness is what the bench
    trusts, this shows it agrees with a real link."""
    import asyncio

    from sitl_mock import MockAutopilot, MockConfig
    from sitl_mock.model import VehicleLimits
    from uavchaos.mavlink.fence import Fence
    from uavchaos.mavlink.streamer import FlightConfig, fly_offboard
    from uavchaos.planning.planner import PlannerConfig, make_planner
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle

    env = field_environment("50m-5obs")
    sensor = Sensor(1.0)
    vehicle = Vehicle(speed_mps=10.0, model="multicopter")
    dur = 120.0

    def planner():
        return make_planner(env, vehicle, sensor, PlannerConfig(seed=1),
                            StopCondition(None, max_time_s=dur))  # fmt: skip

    sim = simulate_flight(_samples(planner()), env, sensor, max_time_s=dur, target=1.01)
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    cfg = MockConfig(
        remote=("127.0.0.1", port), dynamics="cascade",
        limits=VehicleLimits(max_speed_mps=20.0, max_accel_mps2=AIRFRAME_ACCEL_MPS2),
        params={"MPC_XY_VEL_MAX": 20.0},
    )  # fmt: skip
    with MockAutopilot(cfg).start():
        fence = Fence.from_environment(env)
        flight = FlightConfig(rate_hz=RATE_HZ, fence=fence, max_accel_mps2=3.0, max_jerk_mps3=4.0)
        report = asyncio.run(fly_offboard(f"udpin://127.0.0.1:{port}", planner().samples(), flight))
    exc = report.max_excursion_m  # while the plan is flown (the streamer's own measure)
    return (
        "## Cross-check: simulated time vs a real MAVLink link\n\n"
        f"standard Arnold, 50m-5obs, 10 m/s, seed 1, {dur:.0f} s of plan, flown once by "
        "`simulate_flight` and once in real time through `OffboardFlight` against "
        "`MockAutopilot` (PX4 flavour, cascade, airframe "
        f"{AIRFRAME_ACCEL_MPS2:g} m/s^2, {RATE_HZ:g} Hz setpoints, {TELEMETRY_HZ:g} Hz "
        "telemetry). The MAVLink excursion is the streamer's own, over the reported positions "
        "while the plan is flown: the mock takes off at the local origin, which in this preset "
        "lies inside the corner no-fly square, so take-off and the approach to the plan's "
        "start are not counted.\n\n"
        + md_table(
            ["", "simulated time", "MAVLink, real time"],
            [
                ["max excursion (m)", f"{sim.max_excursion_m:.3f}", f"{exc:.3f}"],
                ["predicted-fence events", str(sim.fence_events), str(len(report.fence_events))],
                ["outcome", "-", str(getattr(report, "outcome", "-"))],
            ],
        )  # fmt: skip
        + "\n"
    )
