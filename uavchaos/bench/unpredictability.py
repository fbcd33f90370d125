"""``uavchaos bench unpredictability``: speed against a learned intruder, measured.

For every planner and technique setting the project reports, on the thesis' 50 m
presets (1 m sensor, 1 m/s, the thesis' robot) and two areas that no planner was designed
on (the closed-loop tests' 60 m square with three no-fly squares and an irregular
pentagon with two obstacles):

- time to 90 % coverage over the **test seeds** (median [IQR]), and as a multiple of the
  sweep bound (free area / (swath x v): a perfect boustrophedon);
- the learned intruder (:mod:`uavchaos.planning.intruder`), trained on the flights of
  the **training seeds** of the same configuration and scored on the test seeds it never
  saw: median error and error / stay at 10, 30 and 60 s;
- the single-flight observers (constant velocity, circle, pattern) at 30 s, for
  comparison.

Then every planner row of docs/results/baselines.md and thesis.md, on its own preset with
its own options: the 50 m rows as above (whole flights, 1 m sensor), and the 100 m and
200 m rows with the sensor and time cap their report flies (:func:`large_specs`). Their
flights are long (25,000-200,000 s), so the intruder trains on and is scored on the
first ``--flight-cap-s`` seconds of each flight (:data:`FLIGHT_CAP_S`), and time to 90 %
comes from the whole test flights, planned to the report's cap (planning is cheap; the
intruder's features and its k-NN queries are what grow with the flight).

The plot draws time (x bound) against the 30 s error / stay: the frontier between speed
and unpredictability. Goal (issue): a hybrid with a median time to 90 % <= 1.35 x the
sweep bound on every 50 m preset and error / stay >= 0.8 at 30 s.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavchaos.bench._report import RESULTS_DIR, machine_line, md_table, run_cached

DESCRIPTION = "time to 90 % against a learned intruder's 30 s error / stay (speed vs learnability)"

PRESETS_50 = ("50m-0obs", "50m-1obs", "50m-4obs", "50m-5obs")
HELD_OUT_AREAS = ("60m-3obs", "pentagon-2obs")
TRAIN_SEEDS = tuple(range(11, 22))  # eleven flights, as the intruder
TEST_SEEDS = tuple(range(1, 11))  # ten held-out seeds per row
CAP_S = 12_000.0
GOAL_BOUND_X = 1.35
GOAL_RATIO = 0.8
PRESETS_LARGE = tuple(f"{a}m-{o}obs" for a in (100, 200) for o in (0, 1, 4, 5))
#: the observed flight on the 100 / 200 m presets (s): the intruder trains on and scores
#: the first FLIGHT_CAP_S of each flight (the cost measured: docs/unpredictability.md)
FLIGHT_CAP_S = 6_000.0
#: the shortest observed flight accepted: the 60 s horizon after the 30 s lag, many times
MIN_FLIGHT_CAP_S = 600.0


def environment(name: str) -> Any:
    from shapely.geometry import Polygon, box

    from uavchaos.planning.environment import Environment, get_preset

    if name == "60m-3obs":
        obstacles = (box(12, 12, 20, 20), box(35, 10, 43, 18), box(22, 38, 30, 46))
        return Environment(box(0, 0, 60, 60), obstacles, (5.0, 5.0), name=name)
    if name == "pentagon-2obs":
        area = Polygon([(0, 0), (55, -8), (70, 30), (35, 62), (-5, 40)])
        sq = Polygon([(31.0, 20.0), (40.0, 21.0), (39.0, 30.0), (30.0, 29.0)])
        tri = Polygon([(10, 35), (20, 30), (18, 42)])
        return Environment(area, (sq, tri), (4.0, 6.0), name=name)
    return get_preset(name)


def planner_specs() -> dict[str, dict[str, Any]]:
    """The settings the project reports (bench thesis / baselines / flight), at 1 m/s."""
    from uavchaos.bench.thesis import BEST_CHASE, chase

    base = {"system": "arnold", "index": 3}
    hybrid = {**base, "transit": "logistic", "c": 1.0, "block_steps": 301}
    rays = {**hybrid, "techniques": ("orientation", "rays")}
    return {
        "standard Arnold": base,
        "thesis hybrid": {**base, "transit": "logistic", "techniques": ("orientation", "zoning"),
                          "c": 0.65},
        "chase (30 legs)": {**hybrid, "techniques": ("orientation", "frontier"),
                           "extra": chase(30)},
        "best chase (1000 legs)": {**hybrid, "techniques": ("orientation", "frontier"),
                                   "extra": dict(BEST_CHASE)},
        "rays (best of 3)": {**rays, "extra": {}},
        "rays (best of 1)": {**rays, "extra": {"ray_pick": 1}},
        "rays (best of 8)": {**rays, "extra": {"ray_pick": 8}},
        "rays (best of 16)": {**rays, "extra": {"ray_pick": 16}},
        # on the frontier's good side: short legs turn before an intruder's horizon
        "rays (legs <= 8 s)": {**rays, "extra": {"ray_max_s": 8.0}},
        "rays (legs <= 10 s; 60 deg apart)": {
            **rays, "extra": {"ray_max_s": 10.0, "ray_spread_deg": 60.0},
        },
        # the level high: 90 deg apart keeps 0.8 on bench flight's 500 m field at 10 m/s
        "rays (legs <= 10 s; 90 deg apart)": {
            **rays, "extra": {"ray_max_s": 10.0, "ray_spread_deg": 90.0},
        },
        "boustrophedon sweep": {"baseline": "boustrophedon"},
        "random walk": {"baseline": "random"},
        "Levy walk": {"baseline": "levy"},
    }  # fmt: skip


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """The same planner configuration (PlannerConfig equality: declared defaults filled)."""
    from uavchaos.planning.planner import PlannerConfig

    if "baseline" in a or "baseline" in b:
        return a.get("baseline") == b.get("baseline")
    a, b = dict(a), dict(b)
    for d in (a, b):
        d["techniques"] = tuple(d.get("techniques", ()))
    return PlannerConfig(**a) == PlannerConfig(**b)


def cross_specs() -> list[tuple[str, str, str, dict[str, Any]]]:
    """Every planner row of docs/results/baselines.md and thesis.md on the 50 m presets
    (the thesis' robot, as here): (report, row, preset, planner options), the options
    read from ``bench baselines`` / ``bench thesis`` (``bench.thesis``'s specs)."""
    from uavchaos.bench import thesis as th

    base = planner_specs()
    out: list[tuple[str, str, str, dict[str, Any]]] = []
    for preset in PRESETS_50:
        for row in ("boustrophedon sweep", "random walk", "Levy walk", "standard Arnold",
                    "thesis hybrid", "chase (30 legs)", "best chase (1000 legs)"):  # fmt: skip
            out.append(("baselines.md", row, preset, base[row]))
    for i, row in enumerate(th.read_table3()):
        if row["area_m"] != "50":
            continue
        spec = th.row_spec(i, row)
        tech = row["techniques"]
        label = f"Table 3: {row['system']} {tech}, index {row['initial_index']}"
        label += f", c={row['c']}" if row["c"] else ""
        out.append(("thesis.md", label, spec.preset, dict(spec.cfg)))
    for spec in th.arnold_ours_specs():
        label = ("ours: free-centroid, c=1, ni=501" if spec.key.startswith("ours-fc")
                 else "ours: frontier chase 5 legs")  # fmt: skip
        out.append(("thesis.md", f"50 m hybrids, {label}", spec.preset, dict(spec.cfg)))
    for idea, _, spec in th.idea_specs():
        cfg = {"baseline": spec.baseline} if spec.baseline else dict(spec.cfg)
        out.append(("thesis.md", f"past the thesis: {idea}", spec.preset, cfg))
    for col, spec in th.table2_specs(1e-2, th.LORENZ_CAP_S).items():
        out.append(("thesis.md", f"Table 2: {col.removesuffix('_s')}", spec.preset,
                    dict(spec.cfg)))  # fmt: skip
    spec = th.lorenz_ours_spec(1e-2, th.LORENZ_CAP_S)
    out.append(("thesis.md", "Table 2: Lorenz-Henon, ours (frontier chase, 30 legs)",
                spec.preset, dict(spec.cfg)))  # fmt: skip
    return out


def all_specs() -> dict[str, dict[str, Any]]:
    """The reported planners and, under its row's name, every configuration of
    :func:`cross_specs` that is none of them."""
    out = dict(planner_specs())
    for _, name, _, cfg in cross_specs():
        if not any(_same(cfg, c) for c in out.values()):
            out.setdefault(name, cfg)
    return out


def cross_jobs(areas: Sequence[str]) -> list[tuple[str, str, str]]:
    """(report, row, bench planner name) per :func:`cross_specs` row on ``areas``: the
    reported planner of the same configuration where there is one."""
    specs = all_specs()
    out = []
    for report_name, row, preset, cfg in cross_specs():
        if preset not in areas:
            continue
        name = next(n for n, c in specs.items() if _same(cfg, c))
        out.append((report_name, f"{preset}|{row}", name))
    return out


@dataclass(frozen=True)
class LargeSpec:
    """One planner row of baselines.md / thesis.md on a 100 m or 200 m preset."""

    report: str
    row: str  # its name in the table (and the planner name of its job)
    preset: str
    sensing_m: float
    cfg: dict[str, Any]  # planner options; {"baseline": kind} for a baseline
    cap_s: float  # the report's simulated-time cap (the t90 flights)


def large_specs() -> list[LargeSpec]:
    """Every planner row of docs/results/baselines.md and thesis.md on the 100 m and
    200 m presets (100 m first), each with the sensor, options and time cap its bench
    runs: ``bench.baselines.preset_specs`` and ``bench.thesis``'s Table 3 specs."""
    from uavchaos.bench import baselines as bl
    from uavchaos.bench import thesis as th

    base = planner_specs()
    out: list[LargeSpec] = []
    for preset in PRESETS_LARGE:
        for label, spec in bl.preset_specs(preset):
            if spec.baseline:
                name = next(n for n, c in base.items() if c.get("baseline") == spec.baseline)
                cfg: dict[str, Any] = {"baseline": spec.baseline}
            else:
                name, cfg = label, dict(spec.cfg)
            out.append(LargeSpec("baselines.md", name, preset, spec.sensing_m, cfg, spec.cap_s))
    for i, row in enumerate(th.read_table3()):
        if row["area_m"] == "50":
            continue
        spec = th.row_spec(i, row)
        label = f"Table 3: {row['system']} {row['techniques']}, index {row['initial_index']}"
        label += f", f={row['f']}" if row["f"] else ""
        label += f", c={row['c']}" if row["c"] else ""
        label += f", sensing {row['sensing_range_m']} m"
        out.append(LargeSpec("thesis.md", label, spec.preset, spec.sensing_m, dict(spec.cfg),
                             spec.cap_s))  # fmt: skip
    # 100 m first, then 200 m; at each size the planners flown at a smaller size too
    # come first (they answer whether the score changes with the area), stable otherwise
    smaller = {_group(r, row) for r, row, _, _ in cross_specs()}
    smaller |= {_group(s.report, s.row) for s in out if s.preset.startswith("100m")}
    out.sort(key=lambda s: (int(s.preset.split("m")[0]), _group(s.report, s.row) not in smaller))
    return out


def _same_large(a: LargeSpec, b: LargeSpec) -> bool:
    """The same flights: planner options, sensor and time cap."""
    return a.sensing_m == b.sensing_m and a.cap_s == b.cap_s and _same(a.cfg, b.cfg)


def large_planners() -> dict[tuple[str, float, float], LargeSpec]:
    """One entry per distinct configuration of :func:`large_specs`, keyed by the name of
    the first row that flies it, its sensor and its cap (a walk's cap differs by area)."""
    out: dict[tuple[str, float, float], LargeSpec] = {}
    for spec in large_specs():
        if not any(_same_large(spec, o) for o in out.values()):
            key = (spec.row, spec.sensing_m, spec.cap_s)
            if key in out:
                raise ValueError(f"two configurations named {key!r}")
            out[key] = spec
    return out


def large_jobs(
    presets: Sequence[str], train: tuple[int, ...], test: tuple[int, ...], observe_s: float
) -> list[tuple[str, str, str, tuple[Any, ...]]]:
    """(report, "preset|row", planner name, job) per :func:`large_specs` row on
    ``presets``; a row of the same configuration as another shares its job."""
    planners = large_planners()
    out = []
    for spec in large_specs():
        if spec.preset not in presets:
            continue
        name = next(k[0] for k, o in planners.items() if _same_large(spec, o))
        job = (spec.preset, name, train, test, spec.sensing_m, float(observe_s), spec.cap_s)
        out.append((spec.report, f"{spec.preset}|{spec.row}", name, job))
    return out


def _planner(env: Any, spec: dict[str, Any], seed: int, stop: Any, sensing_m: float = 1.0) -> Any:
    from uavchaos.planning.baselines import make_baseline
    from uavchaos.planning.planner import PlannerConfig, make_planner
    from uavchaos.planning.types import Sensor, Vehicle

    vehicle, sensor = Vehicle(speed_mps=1.0), Sensor(sensing_m)
    spec = dict(spec)
    if "baseline" in spec:
        return make_baseline(spec["baseline"], env, vehicle, sensor, stop, seed)
    spec["techniques"] = tuple(spec.get("techniques", ()))
    return make_planner(env, vehicle, sensor, PlannerConfig(seed=seed, **spec), stop)


@dataclass
class Row:
    area: str
    planner: str
    t90_s: list[float]  # per test seed (inf: not reached)
    bound_s: float
    score: dict[str, Any]  # IntruderScore.as_dict()
    observers_m: tuple[float, float, float]  # CV / circle / pattern, 30 s, median of tests
    wall_s: float
    # the 100 / 200 m rows (class defaults: the rows cached before them)
    observed_s: float | None = None  # the intruder saw the first observed_s of each flight
    sensing_m: float = 1.0
    cap_s: float = CAP_S  # t90 flights' cap
    plan_s: float = math.nan  # wall time of the plans / of features + training + scoring
    score_s: float = math.nan


def _observed(planner: Any, observe_s: float, whole: bool) -> Any:
    """The first ``observe_s`` of the planner's flight as a Track; with ``whole`` the plan
    is run on to its stop (its times to target), else left there."""
    from uavchaos.planning.intruder import Track

    ts, ns, es = [], [], []
    seen = False
    for b in planner.blocks():
        if not seen:
            k = b.t_s <= observe_s
            ts.append(b.t_s[k])
            ns.append(b.north_m[k])
            es.append(b.east_m[k])
            seen = bool(b.t_s[-1] >= observe_s)
        if seen and not whole:
            break
    return Track(np.concatenate(ts), np.concatenate(ns), np.concatenate(es))


def run_large(job: tuple[Any, ...]) -> Row:
    """One 100 / 200 m row: every seed's first ``observe_s`` s for the intruder and the
    observers, the test seeds planned on to 90 % (or the report's cap) for t90."""
    from uavchaos.planning.baselines import lower_bound_s
    from uavchaos.planning.intruder import learned_intruder_score
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle
    from uavchaos.planning.unpredictability import prediction_error

    area, name, train, test, sensing_m, observe_s, cap_s = job
    t0 = time.perf_counter()
    env = environment(area)
    spec = large_planners()[(name, sensing_m, cap_s)]
    sensor = Sensor(sensing_m)
    stop = StopCondition(0.9, max_time_s=cap_s)
    tracks: dict[int, Any] = {}
    t90: dict[int, float] = {}
    for seed in (*train, *test):
        p = _planner(env, spec.cfg, seed, stop, sensing_m)
        tracks[seed] = _observed(p, observe_s, whole=seed in test)
        if seed in test:
            t90[seed] = p.times_to_target.get(0.9, math.inf)
    t1 = time.perf_counter()
    score = learned_intruder_score(lambda s: tracks[s], env, sensor, train, test)
    obs = [prediction_error(tracks[s].t_s, tracks[s].north_m, tracks[s].east_m, analog=True)
           for s in test]  # fmt: skip
    med = tuple(float(np.median([getattr(o, k) for o in obs]))
                for k in ("cv_m", "circle_m", "analog_m"))  # fmt: skip
    bound = lower_bound_s(env, sensor, Vehicle(speed_mps=1.0), 0.9)
    t2 = time.perf_counter()
    return Row(area, name, [t90[s] for s in test], bound, score.as_dict(), med,  # type: ignore[arg-type]
               t2 - t0, observe_s, sensing_m, cap_s, t1 - t0, t2 - t1)  # fmt: skip


def run_one(job: tuple[Any, ...]) -> Row:
    """One (area, planner): plans of every seed, the intruder, the observers."""
    if len(job) > 4:
        return run_large(job)
    from uavchaos.planning.baselines import lower_bound_s
    from uavchaos.planning.intruder import Track, learned_intruder_score
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle
    from uavchaos.planning.unpredictability import prediction_error

    area, name, train, test = job
    t0 = time.perf_counter()
    env = environment(area)
    spec = all_specs()[name]
    stop = StopCondition(0.9, max_time_s=CAP_S)
    tracks: dict[int, Any] = {}
    t90: dict[int, float] = {}
    for seed in (*train, *test):
        p = _planner(env, spec, seed, stop)
        tracks[seed] = Track.from_blocks(p.blocks())
        t90[seed] = p.times_to_target.get(0.9, math.inf)
    score = learned_intruder_score(lambda s: tracks[s], env, Sensor(1.0), train, test)
    obs = [prediction_error(tracks[s].t_s, tracks[s].north_m, tracks[s].east_m, analog=True)
           for s in test]  # fmt: skip
    med = tuple(float(np.median([getattr(o, k) for o in obs]))
                for k in ("cv_m", "circle_m", "analog_m"))  # fmt: skip
    bound = lower_bound_s(env, Sensor(1.0), Vehicle(speed_mps=1.0), 0.9)
    return Row(area, name, [t90[s] for s in test], bound, score.as_dict(), med,  # type: ignore[arg-type]
               time.perf_counter() - t0)  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--areas", default=",".join(PRESETS_50 + HELD_OUT_AREAS))
    p.add_argument("--planners", default="all", help="comma list of planner names, or all")
    p.add_argument("--train-seeds", type=int, default=len(TRAIN_SEEDS),
                   help="training flights: seeds 11..10+N")  # fmt: skip
    p.add_argument("--test-seeds", type=int, default=len(TEST_SEEDS), help="held-out: 1..N")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--cache", default="out/bench_cache/unpredictability.pkl", help="'' off")
    p.add_argument("--no-run", action="store_true", help="report from the cache only")
    p.add_argument(
        "--fleet-cache", default="out/bench_cache/fleet.pkl", metavar="FILE",
        help="bench fleet's cache: its runs (never flown here) give the fleet frontier "
        "section, time to 90 %% against the observing intruder's P_D ('' to leave it out)",
    )  # fmt: skip
    p.add_argument(
        "--no-cross",
        action="store_true",
        help="skip the rows of baselines.md / thesis.md that are none of the planners",
    )
    p.add_argument(
        "--large-presets",
        default=",".join(PRESETS_LARGE),
        help="the 100 / 200 m presets whose baselines.md / thesis.md rows are scored ('' none)",
    )
    p.add_argument(
        "--flight-cap-s",
        type=float,
        default=FLIGHT_CAP_S,
        help="on the 100 / 200 m presets the intruder trains on and scores the first "
        f"FLIGHT_CAP_S s of each flight (>= {MIN_FLIGHT_CAP_S:,.0f}); t90 from whole flights",
    )
    p.add_argument(
        "--cap-check-presets",
        default="",
        help="100 / 200 m presets whose rows are also scored on --cap-check-s (what the "
        "flight cap changes); '' none",
    )
    p.add_argument(
        "--cap-check-s",
        default="whole",
        help="the other observed flight of --cap-check-presets: seconds, or 'whole' (to 90 %% "
        "or the report's cap)",
    )
    p.add_argument("--out", default=str(RESULTS_DIR / "unpredictability.md"))


def _key(job: tuple[Any, ...]) -> str:
    key = f"{job[0]}|{job[1]}|{job[2][0]}-{job[2][-1]}|{job[3][0]}-{job[3][-1]}"
    if len(job) > 4:  # a 100 / 200 m row: its sensor, cap and observed flight
        seen = "whole flight" if math.isinf(job[5]) else f"first {job[5]:g} s"
        key += f"|sensor {job[4]:g} m|cap {job[6]:g} s|{seen}"
    return key


def _h(row: Row, horizon_s: float) -> dict[str, Any]:
    return next(h for h in row.score["horizons"] if abs(h["horizon_s"] - horizon_s) < 1e-9)


def _ratio(row: Row, horizon_s: float) -> float:
    return float(_h(row, horizon_s)["error_over_stay"])


def _fmt_t(vals: Sequence[float]) -> str:
    """Median [IQR]: the median as the x-bound column's (``np.median``: the mean of the
    middle two of an even count), the quartiles without interpolating into inf."""
    a = np.array(vals, dtype=float)
    q = np.percentile(a, [25, 75], method="lower")
    med = float(np.median(a))
    if not math.isfinite(med):
        return "not reached"
    hi = f"{q[1]:,.0f}" if math.isfinite(q[1]) else "inf"
    return f"{med:,.0f} [{q[0]:,.0f}, {hi}]"


def report(rows: dict[str, Row], areas: Sequence[str], names: Sequence[str],
           train: Sequence[int], test: Sequence[int], elapsed_s: float,
           more_cmd: str = "") -> str:  # fmt: skip
    header = ["area", "planner", "t90 (s) median [IQR]", "x sweep bound",
              "learned 10 / 30 / 60 s error (m)", "stay 30 s (m)", "30 s error / stay",
              "10 / 60 s error / stay", "stronger learner (30 s)",
              "single-flight CV / circle / pattern 30 s (m)"]  # fmt: skip
    body = []
    goal: dict[str, dict[str, tuple[float, float]]] = {}
    held: dict[str, dict[str, tuple[float, float]]] = {}
    for a in areas:
        for n in names:
            r = rows.get(f"{a}|{n}")
            if r is None:
                continue
            med = float(np.median(r.t90_s))
            x = med / r.bound_s
            h30 = _h(r, 30.0)
            body.append([
                a, n, _fmt_t(r.t90_s), f"{x:.2f}" if math.isfinite(x) else "-",
                " / ".join(f"{_h(r, h)['error_m']:.1f}" for h in (10.0, 30.0, 60.0)),
                f"{h30['stay_m']:.1f}", f"**{h30['error_over_stay']:.2f}**",
                f"{_ratio(r, 10.0):.2f} / {_ratio(r, 60.0):.2f}", h30["learner"],
                " / ".join(f"{v:.1f}" for v in r.observers_m),
            ])  # fmt: skip
            if a in PRESETS_50:
                goal.setdefault(n, {})[a] = (x, float(h30["error_over_stay"]))
            else:
                held.setdefault(n, {})[a] = (x, float(h30["error_over_stay"]))
    lines = []
    met_by = []
    for n, per in goal.items():
        if "baseline" in planner_specs()[n] or set(per) != set(PRESETS_50):
            continue
        worst_x = max(v[0] for v in per.values())
        worst_r = min(v[1] for v in per.values())
        ok = worst_x <= GOAL_BOUND_X and worst_r >= GOAL_RATIO
        verdict_n = "**meets**" if ok else "does not meet"
        line = (f"- {n}: worst time {worst_x:.2f} x the bound, worst 30 s error / stay "
                f"{worst_r:.2f}: {verdict_n} the goal")  # fmt: skip
        if held.get(n):  # the areas no planner was designed on
            hx = max(v[0] for v in held[n].values())
            hr = min(v[1] for v in held[n].values())
            line += (f"; held-out areas ({', '.join(held[n])}): worst {hx:.2f} x, "
                     f"{hr:.2f}")  # fmt: skip
        lines.append(line)
        if ok:
            met_by.append(n)
    from uavchaos.planning.levels import LEVELS

    specs = planner_specs()
    levels = [f"{lv} = {n}" for lv, opts in LEVELS.items() if lv != "none"
              for n in names if _same(specs[n], opts)]  # fmt: skip
    if levels:
        lines.append("\nThe `unpredictability` levels (`uavchaos.planning.levels`) are rows of "
                     "this table, option for option: " + "; ".join(levels) + ".")  # fmt: skip
    cmd = (f"uavchaos bench unpredictability --areas {','.join(areas)} --train-seeds "
           f"{len(train)} --test-seeds {len(test)}{more_cmd}")  # fmt: skip
    verdict = (
        f"**Goal** (a hybrid with median time to 90 % <= {GOAL_BOUND_X} x the sweep bound on "
        f"every 50 m preset and learned-intruder 30 s error / stay >= {GOAL_RATIO}): "
        + (f"**met** by {', '.join(met_by)}." if met_by else "**not met**.")
    )
    return (
        "# Speed against a learned intruder\n\n"
        f"Machine: {machine_line()}. Command: `{cmd}` ({elapsed_s / 60:.1f} min for the rows not "
        "in the cache `out/bench_cache/unpredictability.pkl`). The thesis' robot (1 m/s, 1 m "
        f"sensor). Training flights: seeds {train[0]}..{train[-1]}; held-out test flights: seeds "
        f"{test[0]}..{test[-1]} (the intruder never sees them). The learned intruder "
        "(`uavchaos.planning.intruder`, docs/unpredictability.md) predicts the position 10, 30 "
        "and 60 s ahead from what an observer on the ground can know (the past track, the "
        "area, the cells already covered); per horizon the stronger of gradient boosting and "
        "k-NN. *error / stay*: its median error over the median error of predicting that the "
        "vehicle stays where it is (1: nothing learned; 0: predicted exactly). The "
        "single-flight observers (constant velocity, circle, pattern) see one flight only. "
        "*x sweep bound*: time over free area / (1 m swath x 1 m/s); the thesis' cell-crossing "
        "model counts up to sqrt(2) cells per metre on a diagonal, so < 1 is possible "
        "(docs/flight.md).\n\n"
        + verdict
        + "\n\n"
        + "\n".join(lines)
        + "\n\n"
        + md_table(header, body)
        + "\n"
    )


def cross_report(rows: dict[str, Row], cross: Sequence[tuple[str, str, str]],
                 large: bool = False) -> str:  # fmt: skip
    """The learned intruder on every planner row of baselines.md and thesis.md (50 m);
    ``large``: the 100 / 200 m table follows (:func:`large_report`)."""
    header = ["report", "row", "preset", "same configuration as", "t90 (s) median [IQR]",
              "x sweep bound", "learned 30 s error (m)", "stay 30 s (m)",
              "learned 30 s error / stay", "10 / 60 s error / stay",
              "single-flight pattern 30 s (m)"]  # fmt: skip
    body, missing = [], []
    for report_name, key, name in cross:
        preset, row = key.split("|", 1)
        r = rows.get(f"{preset}|{name}")
        if r is None:
            missing.append(f"{report_name} {row} ({preset})")
            continue
        x = float(np.median(r.t90_s)) / r.bound_s
        body.append([
            report_name, row, preset, name if name != row else "-", _fmt_t(r.t90_s),
            f"{x:.2f}" if math.isfinite(x) else "-", f"{_h(r, 30.0)['error_m']:.1f}",
            f"{_h(r, 30.0)['stay_m']:.1f}", f"**{_ratio(r, 30.0):.2f}**",
            f"{_ratio(r, 10.0):.2f} / {_ratio(r, 60.0):.2f}", f"{r.observers_m[2]:.1f}",
        ])  # fmt: skip
    text = (
        "## The learned intruder on every planner row of baselines.md and thesis.md\n\n"
        "Each planner row of [baselines.md](baselines.md) and [thesis.md](thesis.md) on the "
        "50 m presets (the thesis' robot, 1 m/s, 1 m sensor: the robot of this bench), with "
        "the options those benches run (`bench.thesis`'s specs), scored here by the learned "
        "intruder: the same training (11..21) and held-out test seeds (1..10) as above. "
        "*Same configuration as*: the row above that is this configuration option for option "
        "(its cached result). t90 is over this bench's 10 test seeds (those reports use 20 "
        "seeds, 1..20, so their medians differ a little) and capped at "
        f"{CAP_S:,.0f} s (theirs: 60,000 s; Lorenz 300,000 s): a row not reaching 90 % "
        "here is still scored on its capped flights. An error / stay near 1 with a small "
        "stay error (the Lorenz rows: the robot circles within a few metres) says the robot "
        "hardly leaves where it is in 30 s, not that it is hard to find. "
        + ("The 100 m and 200 m rows of those reports follow in the next table, each with "
           "its report's sensor (1 m, and 4 m on some 200 m rows of Table 3), the first "
           "part of each flight observed."
           if large else
           "The 100 m and 200 m rows of those reports are not scored here.")
        + "\n\n" + md_table(header, body) + "\n"
    )  # fmt: skip
    if missing:
        text += "\nNot computed yet: " + "; ".join(missing) + ".\n"
    return text


def _group(report_name: str, row: str) -> str:
    """The row's planner across sizes: a baseline by name, a Table 3 row by system,
    techniques and sensor (its index, c and f vary with the preset)."""
    if not row.startswith("Table 3: "):
        return f"{report_name} {row}"
    head = row.removeprefix("Table 3: ").split(",")[0]
    sens = next((p.strip() for p in row.split(",") if p.strip().startswith("sensing")),
                "sensing 1 m")  # fmt: skip
    return f"Table 3: {head}, {sens}"


def large_report(
    rows: dict[str, Row],
    large: Sequence[tuple[str, str, str, tuple[Any, ...]]],
    cross: Sequence[tuple[str, str, str]],
    observe_s: float,
) -> str:
    """The learned intruder on the 100 m and 200 m planner rows of baselines.md and
    thesis.md, and every row's 30 s error / stay by area."""
    header = ["report", "row", "preset", "sensor (m)", "same configuration as",
              "t90 (s) median [IQR]", "x sweep bound", "observed / t90",
              "learned 30 s error (m)", "stay 30 s (m)", "learned 30 s error / stay",
              "10 / 60 s error / stay", "single-flight pattern 30 s (m)"]  # fmt: skip
    body, missing = [], []
    by_area: dict[str, dict[int, list[float]]] = {}
    for report_name, key, name in cross:  # the 50 m rows, for the by-area table
        r = rows.get(f"{key.split('|', 1)[0]}|{name}")
        if r is not None:
            grp = _group(report_name, key.split("|", 1)[1])
            by_area.setdefault(grp, {}).setdefault(50, []).append(_ratio(r, 30.0))
    walls = []
    for report_name, key, name, job in large:
        preset, row = key.split("|", 1)
        r = rows.get(_key(job))
        if r is None:
            missing.append(f"{report_name} {row} ({preset})")
            continue
        walls.append(r.wall_s)
        med = float(np.median(r.t90_s))
        x = med / r.bound_s
        share = f"{observe_s / med:.2f}" if math.isfinite(med) else "< " + (
            f"{observe_s / r.cap_s:.2f}")  # fmt: skip
        body.append([
            report_name, row, preset, f"{r.sensing_m:g}", name if name != row else "-",
            _fmt_t(r.t90_s), f"{x:.2f}" if math.isfinite(x) else "-", share,
            f"{_h(r, 30.0)['error_m']:.1f}", f"{_h(r, 30.0)['stay_m']:.1f}",
            f"**{_ratio(r, 30.0):.2f}**", f"{_ratio(r, 10.0):.2f} / {_ratio(r, 60.0):.2f}",
            f"{r.observers_m[2]:.1f}",
        ])  # fmt: skip
        area = int(preset.split("m")[0])
        by_area.setdefault(_group(report_name, row), {}).setdefault(area, []).append(
            _ratio(r, 30.0)
        )
    sizes = (50, 100, 200)
    summary = []
    for grp, per in by_area.items():
        if not any(a in per for a in sizes[1:]):
            continue

        def cell(a: int, per: dict[int, list[float]] = per) -> str:
            v = per.get(a)
            if not v:
                return "-"
            lo, hi = min(v), max(v)
            txt = f"{lo:.2f}" if lo == hi else f"{lo:.2f}-{hi:.2f}"
            return f"{txt} ({len(v)})"

        summary.append([grp, *(cell(a) for a in sizes)])
    cost = (f" A row took {min(walls):.0f}-{max(walls):.0f} s here (median "
            f"{float(np.median(walls)):.0f} s; niced, one worker)." if walls else "")  # fmt: skip
    text = (
        "## The learned intruder on the 100 m and 200 m rows of baselines.md and thesis.md\n\n"
        "Each planner row of [baselines.md](baselines.md) and [thesis.md](thesis.md) on the "
        "100 m and 200 m presets, with the sensor (*sensor*: 1 m, or 4 m where Table 3 "
        "flies 4 m), options and time cap its report runs (`bench.baselines.preset_specs`, "
        "`bench.thesis.row_spec`: Table 3 uses hit threshold 100 beyond 50 m), the robot "
        "at 1 m/s. Same training (11..21) and held-out test seeds (1..10) as above. "
        f"**The intruder trains on, and is scored on, the first {observe_s:,.0f} s of each "
        f"flight** (`--flight-cap-s {observe_s:g}`): these flights take 6,000-200,000 s, "
        "and the intruder's features and k-NN queries grow with the flight "
        '(docs/unpredictability.md, "The 100 m and 200 m rows"). So these scores are of '
        "the first part of a flight, while much of the area is still uncovered; the 50 m "
        "rows above are of whole flights. *t90*: the ten test flights planned on to 90 % "
        "within the report's cap (baselines.md: the same seeds, so the same medians; "
        "thesis.md: 20 seeds, so its medians differ a little). *observed / t90*: "
        f"{observe_s:,.0f} s over the median t90 (how much of a flight the intruder saw; "
        "< x: not reached within the cap). *x sweep bound*: with the row's sensor."
        + cost
        + "\n\n"
        + md_table(header, body)
        + "\n"
    )
    if missing:
        text += "\nNot scored (did not fit in the run's time): " + "; ".join(missing) + ".\n"
    text += (
        "\n### Learned 30 s error / stay by area\n\n"
        "Per planner, the range over the presets (their count in brackets) of the learned "
        f"intruder's 30 s error / stay: 50 m, whole flights; 100 m and 200 m, the first "
        f"{observe_s:,.0f} s. A Table 3 planner is its system and techniques (index, c "
        "and f vary with the preset as in the thesis; beyond 50 m its hit threshold is "
        "100).\n\n" + md_table(["planner", "50 m", "100 m", "200 m"], summary) + "\n"
    )
    return text


def _seen(observe_s: float) -> str:
    return "whole flights" if math.isinf(observe_s) else f"the first {observe_s:,.0f} s"


def cap_check_report(
    rows: dict[str, Row],
    large: Sequence[tuple[str, str, str, tuple[Any, ...]]],
    check: Sequence[tuple[str, str, str, tuple[Any, ...]]],
    observe_s: float,
    other_s: float,
) -> str:
    """What the flight cap changes: the rows of ``check`` observed on ``other_s`` against
    the same rows on ``observe_s`` (the table above)."""
    first = {key: job for _, key, _, job in large}
    a, b = _seen(observe_s), _seen(other_s)
    header = ["report", "row", "preset", "t90 (s) median", f"30 s error / stay, {a}",
              f"30 s error / stay, {b}", "difference", f"10 / 60 s, {a}", f"10 / 60 s, {b}",
              f"stay 30 s (m), {a} / {b}"]  # fmt: skip
    body, missing, diffs = [], [], []
    walls: list[tuple[float, float]] = []
    for report_name, key, _, job in check:
        preset, row = key.split("|", 1)
        r1, r2 = rows.get(_key(first[key])) if key in first else None, rows.get(_key(job))
        if r1 is None or r2 is None:
            missing.append(f"{report_name} {row} ({preset})")
            continue
        d = _ratio(r2, 30.0) - _ratio(r1, 30.0)
        diffs.append(d)
        walls.append((r1.wall_s, r2.wall_s))
        body.append([
            report_name, row, preset, _fmt_t(r2.t90_s).split(" [")[0],
            f"{_ratio(r1, 30.0):.2f}", f"{_ratio(r2, 30.0):.2f}", f"{d:+.2f}",
            f"{_ratio(r1, 10.0):.2f} / {_ratio(r1, 60.0):.2f}",
            f"{_ratio(r2, 10.0):.2f} / {_ratio(r2, 60.0):.2f}",
            f"{_h(r1, 30.0)['stay_m']:.1f} / {_h(r2, 30.0)['stay_m']:.1f}",
        ])  # fmt: skip
    span = (f" The 30 s error / stay moves by {min(diffs):+.2f} to {max(diffs):+.2f} "
            f"(median {float(np.median(diffs)):+.2f})." if diffs else "")  # fmt: skip
    if walls:
        span += (f" A row took {min(w[0] for w in walls):.0f}-{max(w[0] for w in walls):.0f} s "
                 f"on {a} and {min(w[1] for w in walls):.0f}-{max(w[1] for w in walls):.0f} s "
                 f"on {b} (niced, one worker).")  # fmt: skip
    text = (
        "### What the flight cap changes\n\n"
        f"The rows of {', '.join(sorted({k.split('|', 1)[0] for _, k, _, _ in check}))} "
        f"scored twice: the intruder trained on and scored on {a} of each flight (the "
        f"table above) and on {b}"
        + (" (to 90 % or the report's cap, as the 50 m rows)" if math.isinf(other_s) else "")
        + f", same seeds.{span}\n\n"
        + md_table(header, body)
        + "\n"
    )
    if missing:
        text += "\nNot scored (did not fit in the run's time): " + "; ".join(missing) + ".\n"
    return text


def figure(rows: dict[str, Row], areas: Sequence[str], names: Sequence[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 5.5))
    markers = "osD^v<>pXP*h"
    for k, n in enumerate(names):
        xs, ys = [], []
        for a in areas:
            r = rows.get(f"{a}|{n}")
            if r is None:
                continue
            xs.append(float(np.median(r.t90_s)) / r.bound_s)
            ys.append(_ratio(r, 30.0))
        if xs:
            ax.scatter(xs, ys, marker=markers[k % len(markers)], label=n, alpha=0.8)
    ax.axvline(GOAL_BOUND_X, color="grey", ls="--", lw=1)
    ax.axhline(GOAL_RATIO, color="grey", ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("time to 90 % / sweep bound (median of test seeds; log)")
    ax.set_ylabel("learned intruder: 30 s error / stay")
    ax.set_title("Speed against learnability (every area; goal: upper left of the dashes)")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from uavchaos.cli import CLIError

    t0 = time.perf_counter()
    areas = [a for a in args.areas.split(",") if a]
    specs = planner_specs()
    names = list(specs) if args.planners == "all" else args.planners.split(",")
    for n in names:
        if n not in specs:
            raise CLIError(f"unknown planner {n!r}; one of {', '.join(specs)}")
    for a in areas:
        try:
            environment(a)
        except Exception as exc:  # noqa: BLE001 - reported as a CLI error
            raise CLIError(f"unknown area {a!r}: {exc}") from None
    if args.train_seeds < 2 or args.test_seeds < 1:
        raise CLIError("need --train-seeds >= 2 and --test-seeds >= 1")
    large_presets = [a for a in args.large_presets.split(",") if a]
    for a in large_presets:
        if a not in PRESETS_LARGE:
            raise CLIError(f"--large-presets: unknown preset {a!r}; one of "
                           f"{', '.join(PRESETS_LARGE)}")  # fmt: skip
    cap = args.flight_cap_s
    if not (math.isfinite(cap) and cap >= MIN_FLIGHT_CAP_S):
        raise CLIError(f"--flight-cap-s must be a number of seconds >= {MIN_FLIGHT_CAP_S:g}, "
                       f"got {cap:g}")  # fmt: skip
    check_presets = [a for a in args.cap_check_presets.split(",") if a]
    for a in check_presets:
        if a not in PRESETS_LARGE:
            raise CLIError(f"--cap-check-presets: unknown preset {a!r}; one of "
                           f"{', '.join(PRESETS_LARGE)}")  # fmt: skip
    if set(check_presets) - set(large_presets):
        raise CLIError("--cap-check-presets must be among --large-presets")
    if args.cap_check_s == "whole":
        cap2 = math.inf
    else:
        try:
            cap2 = float(args.cap_check_s)
        except ValueError:
            cap2 = math.nan
        if not (math.isfinite(cap2) and cap2 >= MIN_FLIGHT_CAP_S) or cap2 == cap:
            raise CLIError(f"--cap-check-s must be 'whole' or seconds >= {MIN_FLIGHT_CAP_S:g} "
                           f"other than --flight-cap-s, got {args.cap_check_s!r}")  # fmt: skip
    train = tuple(range(11, 11 + args.train_seeds))
    test = tuple(range(1, 1 + args.test_seeds))
    if set(train) & set(test):
        raise CLIError("training and test seeds overlap: use --test-seeds <= 10")
    jobs = [(a, n, train, test) for a in areas for n in names]
    cross = [] if args.no_cross else cross_jobs(areas)
    for _, key, n in cross:  # a row of baselines.md / thesis.md on its own preset
        job = (key.split("|", 1)[0], n, train, test)
        if job not in jobs:
            jobs.append(job)
    large = [] if args.no_cross else large_jobs(large_presets, train, test, cap)
    check = [] if args.no_cross else large_jobs(check_presets, train, test, cap2)
    for *_, job in large + check:  # 100 m first, then 200 m, then the cap check
        if job not in jobs:
            jobs.append(job)
    cache = Path(args.cache) if args.cache else None

    def progress(job: tuple[Any, ...], row: Row) -> str:
        return (f"  {job[0]} | {job[1]}: t90 {float(np.median(row.t90_s)):,.0f} s, 30 s "
                f"error/stay {_ratio(row, 30.0):.2f} ({row.wall_s:.0f} s)")  # fmt: skip

    done = run_cached(jobs, run_one, _key, args.workers, cache, run=not args.no_run,
                      announce="unpredictability bench", progress=progress)  # fmt: skip
    rows = {f"{j[0]}|{j[1]}": done[_key(j)] for j in jobs if _key(j) in done and len(j) == 4}
    rows.update({_key(j): done[_key(j)] for j in jobs if _key(j) in done and len(j) > 4})
    more = (f" --large-presets {','.join(large_presets)} --flight-cap-s {cap:g}"
            if large else "")  # fmt: skip
    if check:
        more += f" --cap-check-presets {','.join(check_presets)} --cap-check-s {args.cap_check_s}"
    md = report(rows, areas, names, train, test, time.perf_counter() - t0, more)
    fig = RESULTS_DIR / "figures" / "unpredictability_frontier.png"
    figure(rows, areas, names, fig)
    md += "\n![speed against learnability](figures/unpredictability_frontier.png)\n"
    if cross:
        md += "\n" + cross_report(rows, cross, large=bool(large))
    if large:
        md += "\n" + large_report(rows, large, cross, cap)
    if check:
        md += "\n" + cap_check_report(rows, large, check, cap, cap2)
    if args.fleet_cache:
        md += fleet_section(Path(args.fleet_cache))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(md)
    print(f"wrote {out}", flush=True)
    return 0


def fleet_section(cache: Path, fig_dir: Path | None = None) -> str:
    """Issue 14's frontier for fleets, from ``bench fleet``'s cached runs (its report's
    fields, vehicle counts, rows and seeds; nothing is flown here)."""
    from uavchaos.bench import fleet as bf

    fields, counts, names = list(bf.FIELDS), list(bf.VEHICLES), bf.planners()
    seeds = 5  # the fleet report's --seeds
    jobs = [(f, p, n, s, bf.WINDOW_S) for f in fields for n in counts for p in names
            for s in range(1, seeds + 1)]  # fmt: skip
    results = bf.run_jobs(jobs, 1, cache, no_run=True) if cache.exists() else {}
    if not results:
        return (f"\n## The frontier for fleets\n\nNot drawn: no cached fleet runs in "
                f"`{cache}` (run `uavchaos bench fleet` first).\n")  # fmt: skip
    text = bf.frontier(results, fields, counts, names, fig_dir or RESULTS_DIR / "figures")
    here = "for the rows of [fleet.md](fleet.md) (`uavchaos bench fleet`, seeds 1..5)"
    return text.replace("for the fleet rows above", here, 1).replace(
        " Same runs as the tables above.", "", 1
    )
