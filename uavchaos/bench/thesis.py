"""``uavchaos bench thesis``: reproduce the thesis' Tables 2 and 3, then go past them.

For every row of ``table3.csv`` (Arnold: standard, each technique, the Arnold-Logistic
hybrid) and every column of ``table2.csv`` (Lorenz with orientation control, index 1/2/3,
and the Lorenz-Henon hybrid) the bench runs our planner with the row's settings

* once from the thesis' start point (``seed=None``: the thesis' initial state), and
* once per named seed (``--seeds``, default 20: seeds 1..N perturb the initial states),

and reports the thesis value, ours from the thesis start, our median and interquartile
range, how many runs reached the target within the time cap, the improvement over the
standard system computed our way (1 - median / median of the standard row of the same
environment), the unpredictability figures (:mod:`uavchaos.planning.unpredictability`)
and the safety check (samples outside the free geometry, top speed).

``--rows standard`` writes ``docs/results/standard.md`` (the standard Arnold rows and the
Lorenz columns); ``--rows all`` (default) writes that, ``docs/results/thesis.md`` with the
figures (``docs/results/fig_*.png``), the "past the thesis" table (ideas of ours) and the
hybrid planning-speed section of ``docs/results/performance.md``.

Runs are spread over ``--workers`` processes; every run is bounded by a simulated-time
cap (``CAP_S``), so the bench always ends. Lorenz is integrated with ``eps = 1e-2``
(``--lorenz-eps``; the thesis does not give its tolerance): its adaptive step is ~0.02 s
and the planner's default 1e-4 makes each 4e5 s run cost minutes; standard and hybrid
Lorenz use the same value, so the comparison is fair.
"""

from __future__ import annotations

import argparse
import csv
import math
import pickle
import statistics
import time
from collections.abc import Sequence
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavchaos.bench._report import RESULTS_DIR, machine_line, md_table, write_section
from uavchaos.runtime import freeze_long_lived_objects

DESCRIPTION = "reproduce thesis Tables 2 and 3 (median/IQR over seeds), ideas past the thesis"
DATA_DIR = Path(__file__).parent / "thesis_data"
RATES = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
#: simulated-time cap per run (s), by area size; Lorenz has its own
CAP_S = {50: 60_000.0, 100: 250_000.0, 200: 600_000.0}
LORENZ_CAP_S = 300_000.0


def chase(chain: int, **more: Any) -> dict[str, Any]:
    """``extra`` of a frontier chase of ``chain`` legs to the nearest uncovered cell at
    least 2 m away (``more`` overrides or adds options)."""
    return {"frontier_chain": chain, "frontier_goal": "nearest", "frontier_min_m": 2.0, **more}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rows", choices=("standard", "all"), default="all")
    p.add_argument("--seeds", type=int, default=20, help="named seeds 1..N (>= 20 for reports)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument(
        "--dask",
        default=None,
        help="run on Dask: 'local' (a LocalCluster of --workers) or tcp://HOST:8786 "
        "(docs/tuning.md); default: local processes",
    )
    p.add_argument("--lorenz-eps", type=float, default=1e-2)
    p.add_argument("--lorenz-cap", type=float, default=LORENZ_CAP_S)
    p.add_argument("--skip-ideas", action="store_true")
    p.add_argument("--skip-figures", action="store_true")
    p.add_argument("--no-run", action="store_true", help="report from the cache only")
    p.add_argument("--skip-speed", action="store_true", help="skip the hybrid speed check")
    p.add_argument(
        "--speed-only", action="store_true", help="only the hybrid speed check (performance.md)"
    )
    p.add_argument(
        "--window-check",
        action="store_true",
        help="only the whole-map vs windowed region search comparison (performance.md)",
    )
    p.add_argument(
        "--cache",
        default="out/bench_cache/thesis.pkl",
        help="file of finished runs (resume / regenerate the report); '' to disable",
    )


# ------------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class Spec:
    """One configuration to run over seeds: planner settings + environment."""

    key: str
    preset: str
    sensing_m: float
    cfg: dict[str, Any]
    cap_s: float
    baseline: str | None = None  # a baseline planner instead of a chaotic one


@dataclass
class RunOut:
    key: str
    seed: int | None
    times: dict[float, float | None]
    t90: float | None
    pe_cv_m: float
    pe_circle_m: float
    lyap: float
    sim_s: float
    wall_s: float
    n_samples: int
    max_speed: float
    unsafe: int
    transit_frac: float
    path: dict[str, np.ndarray] | None = None
    goals: list[tuple[float, float]] = field(default_factory=list)
    pe_analog_m: float = math.nan  # the pattern-aware observer (unpredictability.py)


def geofence_ok(env: Any, east_m: np.ndarray, north_m: np.ndarray) -> np.ndarray:
    """``Environment.contains`` vectorised: in the area (boundary included), outside
    every obstacle (obstacle boundary excluded)."""
    import shapely

    ok = shapely.intersects_xy(env.area, east_m, north_m)
    for obs in env.obstacles:
        ok &= ~shapely.intersects_xy(obs, east_m, north_m)
    return ok


def run_spec(args: tuple[Spec, int | None, bool]) -> RunOut:
    """Run one configuration for one seed (in a worker process)."""
    from uavchaos.planning.baselines import make_baseline
    from uavchaos.planning.environment import get_preset
    from uavchaos.planning.planner import Planner, PlannerConfig
    from uavchaos.planning.types import Sensor, StopCondition
    from uavchaos.planning.unpredictability import lyapunov_heading, prediction_error

    spec, seed, keep_path = args
    env = get_preset(spec.preset)
    sensor = Sensor(range_m=spec.sensing_m)
    stop = StopCondition(target_coverage=0.9, max_time_s=spec.cap_s, targets=RATES)
    t0 = time.perf_counter()
    goals: list[tuple[float, float]] = []
    if spec.baseline:
        planner: Any = make_baseline(spec.baseline, env, sensor=sensor, stop=stop, seed=seed)
        res = planner.run()
    else:
        cfg = dict(spec.cfg)
        cfg["techniques"] = tuple(cfg.get("techniques", ()))
        planner = Planner(env, sensor=sensor, config=PlannerConfig(seed=seed, **cfg), stop=stop)
        res = planner.run()
        for tech in planner.techniques:
            goals.extend(getattr(tech, "goals", []))
    wall = time.perf_counter() - t0
    times = {r: res.time_to(r) for r in RATES}
    pe = prediction_error(res.t_s, res.north_m, res.east_m, analog=True)
    lyap = lyapunov_heading(res.t_s, res.north_m, res.east_m)
    inside = geofence_ok(env, res.east_m, res.north_m)
    dt = np.diff(res.t_s)
    step = np.hypot(np.diff(res.north_m), np.diff(res.east_m))
    speed = float((step / np.where(dt > 0, dt, np.nan)).max()) if dt.size else 0.0
    if (dt <= 0).any():
        speed = math.inf
    path = None
    if keep_path:
        k = max(1, len(res.t_s) // 60_000)
        path = {
            "east_m": res.east_m[::k],
            "north_m": res.north_m[::k],
            "phase": res.phase[::k],
        }
    return RunOut(
        spec.key,
        seed,
        times,
        times[0.9],
        pe.cv_m,
        pe.circle_m,
        lyap,
        float(res.t_s[-1]),
        wall,
        len(res.t_s),
        speed,
        int((~inside).sum()),
        float(np.mean(res.phase == "transit")),
        path,
        goals,
        pe.analog_m,
    )


def _spec_id(spec: Spec, seed: int | None) -> str:
    return f"{spec!r}|{seed}"


def _load_cache(path: Path | None) -> dict[str, RunOut]:
    out: dict[str, RunOut] = {}
    if path is None or not path.exists():
        return out
    with open(path, "rb") as fh:
        while True:
            try:
                ident, run = pickle.load(fh)
            except (EOFError, pickle.UnpicklingError):
                break
            out[ident] = run
    return out


def run_all(
    specs: Sequence[Spec],
    seeds: Sequence[int],
    workers: int,
    keep_paths: set[str] = frozenset(),
    cache: Path | None = None,
    run_missing: bool = True,
    dask: str | None = None,
) -> dict[str, list[RunOut]]:
    """Every spec from the thesis start (seed None) and for every seed.

    With ``cache`` (a file), finished runs are appended to it as they complete and runs
    already there are not repeated, so an interrupted bench resumes and a report can be
    regenerated without rerunning. ``dask`` runs them on a Dask cluster
    (:func:`uavchaos.tuning.executor.open_executor`: ``local`` or a scheduler address).
    """
    from uavchaos.tuning.executor import open_executor

    jobs = [(s, None, s.key in keep_paths) for s in specs]
    jobs += [(s, seed, False) for s in specs for seed in seeds]
    done = _load_cache(cache)
    out: dict[str, list[RunOut]] = {s.key: [] for s in specs}
    todo = []
    for job in jobs:
        hit = done.get(_spec_id(job[0], job[1]))
        if hit is not None and (hit.path is not None or not job[2]):
            hit.key = job[0].key
            out[job[0].key].append(hit)
        else:
            todo.append(job)

    # the quick runs first, then the slow Lorenz runs seed by seed, so that a report made
    # from a partial cache (--no-run) has whole tables and balanced Lorenz seeds
    def order(job: tuple[Spec, int | None, bool]) -> tuple[int, int, float]:
        slow = job[0].cfg.get("system") == "lorenz"
        return (int(slow), (-1 if job[1] is None else job[1]) if slow else 0, job[0].cap_s)

    todo.sort(key=order)
    if todo and not run_missing:
        print(f"  {len(todo)} runs missing from the cache (not run)", flush=True)
        todo = []
    if todo:
        # import the library before forking: the workers then share one consistent copy
        # (other engineers may be editing the working tree while a bench runs)
        import uavchaos.planning.baselines  # noqa: F401
        import uavchaos.planning.planner  # noqa: F401
        import uavchaos.planning.unpredictability  # noqa: F401

        t0 = time.perf_counter()
        if cache is not None:
            cache.parent.mkdir(parents=True, exist_ok=True)
        fh = open(cache, "ab") if cache is not None else None  # noqa: SIM115
        try:
            with open_executor(dask, workers) as pool:
                ex = pool.executor
                futures = {ex.submit(run_spec, job): job for job in todo}
                for n, fut in enumerate(as_completed(futures), 1):
                    job = futures[fut]
                    try:
                        r = fut.result()
                    except Exception as exc:  # one failed run must not lose the others
                        print(f"  run {job[0].key} seed {job[1]} failed: {exc!r}", flush=True)
                        continue
                    out[job[0].key].append(r)
                    if fh is not None:
                        pickle.dump((_spec_id(job[0], job[1]), r), fh)
                        fh.flush()
                    if n % 25 == 0 or n == len(todo):
                        print(
                            f"  {n}/{len(todo)} runs, {time.perf_counter() - t0:.0f} s",
                            flush=True,
                        )
        finally:
            if fh is not None:
                fh.close()
    for runs in out.values():
        runs.sort(key=lambda r: -1 if r.seed is None else r.seed)
    return out


# -------------------------------------------------------------------------- statistics
def _t(runs: list[RunOut], rate: float = 0.9) -> list[float]:
    return [r.times[rate] if r.times[rate] is not None else math.inf for r in runs]


def summarize(runs: list[RunOut], rate: float = 0.9) -> dict[str, Any]:
    """Thesis-start value, median and IQR over the seeded runs (censored runs = inf)."""
    start = [r for r in runs if r.seed is None]
    seeded = [r for r in runs if r.seed is not None]
    ts = np.array(_t(seeded, rate))
    ok = np.isfinite(ts)
    med = float(np.median(ts)) if ts.size else math.nan
    q1, q3 = np.percentile(ts, [25, 75]) if ts.size else (math.nan, math.nan)
    return {
        "start": start[0].times[rate] if start else None,
        "median": med,
        "q1": float(q1),
        "q3": float(q3),
        "reached": int(ok.sum()),
        "n": int(ts.size),
        "pe_cv": float(np.nanmedian([r.pe_cv_m for r in seeded])) if seeded else math.nan,
        "pe_circle": float(np.nanmedian([r.pe_circle_m for r in seeded])) if seeded else math.nan,
        "pe_analog": _nanmedian([getattr(r, "pe_analog_m", math.nan) for r in seeded]),
        "lyap": float(np.nanmedian([r.lyap for r in seeded])) if seeded else math.nan,
        "unsafe": sum(r.unsafe for r in runs),
        "max_speed": max((r.max_speed for r in runs), default=0.0),
        "transit": float(np.nanmedian([r.transit_frac for r in seeded])) if seeded else 0.0,
        "wall_per_sim": sum(r.wall_s for r in runs) / max(sum(r.sim_s for r in runs), 1e-9),
    }


def fmt_s(v: float | None) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "not reached"
    if v >= 1e5:
        return f"{v:.3g}"
    return f"{v:,.0f}"


def _nanmedian(vals: list[float]) -> float:
    a = np.asarray(vals, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.median(a)) if a.size else math.nan


def pe_txt(s: dict[str, Any]) -> str:
    """The three observers' median 30 s errors: CV / circle / pattern-aware."""
    pat = s.get("pe_analog", math.nan)
    pat_txt = f"{pat:.1f}" if math.isfinite(pat) else "-"
    return f"{s['pe_cv']:.1f} / {s['pe_circle']:.1f} / {pat_txt}"


def fmt_iqr(s: dict[str, Any]) -> str:
    if s["n"] == 0:
        return "not run"
    return f"{fmt_s(s['median'])} [{fmt_s(s['q1'])}, {fmt_s(s['q3'])}]"


def improvement(med: float, ref: float) -> float:
    if not (math.isfinite(med) and math.isfinite(ref)) or ref <= 0:
        return math.nan
    return 100.0 * (1.0 - med / ref)


def fmt_pct(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:+.1f}"


def factor_note(thesis: float | None, ours: float, cap: float = math.inf) -> str:
    """'x2.3 slower/faster' when ours differs from the thesis by more than 2x."""
    if thesis is None or thesis <= 0:
        return ""
    if not math.isfinite(ours):
        if thesis > cap:
            return ""  # thesis value above our cap: consistent with not reaching it
        if thesis * 2.0 > cap:
            return f"not reached by our cap {fmt_s(cap)} s (< 2x the thesis value)"
        return f"**not reached by our cap {fmt_s(cap)} s (> 2x the thesis value)**"
    r = ours / thesis
    if r > 2.0:
        return f"**ours {r:.1f}x slower**"
    if r < 0.5:
        return f"**ours {1 / r:.1f}x faster**"
    return ""


# -------------------------------------------------------------------------- the rows
def read_table3() -> list[dict[str, str]]:
    with open(DATA_DIR / "table3.csv") as fh:
        return list(csv.DictReader(fh))


def read_table2() -> list[dict[str, str]]:
    with open(DATA_DIR / "table2.csv") as fh:
        return list(csv.DictReader(fh))


def row_spec(i: int, row: dict[str, str]) -> Spec:
    """Planner settings for one row of table3.csv (thesis settings, our defaults else)."""
    area = int(row["area_m"])
    techniques = [] if row["techniques"] == "none" else row["techniques"].split("+")
    cfg: dict[str, Any] = {
        "system": "arnold",
        "index": int(row["initial_index"]),
        "techniques": techniques,
        "hit_threshold": 10 if area <= 50 else 100,  # thesis Sec. 5.2.2
    }
    if row["system"] == "arnold-logistic":
        cfg["transit"] = "logistic"
    if row["c"]:
        cfg["c"] = float(row["c"])
    if row["f"]:
        cfg["f"] = float(row["f"])
    preset = f"{area}m-{row['obstacles']}obs"
    return Spec(f"t3-{i}", preset, float(row["sensing_range_m"]), cfg, CAP_S[area])


def table2_specs(eps: float, cap: float) -> dict[str, Spec]:
    out = {}
    for idx in (1, 2, 3):
        col = f"lorenz_orientation_index{idx}_s"
        cfg = {"system": "lorenz", "index": idx, "techniques": ["orientation"], "eps": eps}
        out[col] = Spec(f"t2-{col}", "50m-0obs", 1.0, cfg, cap)
    col = "lorenz_henon_c0.1_index3_s"
    cfg = {
        "system": "lorenz",
        "index": 3,
        "transit": "henon",
        "techniques": ["orientation", "zoning"],
        "c": 0.1,
        "eps": eps,
    }
    out[col] = Spec(f"t2-{col}", "50m-0obs", 1.0, cfg, cap)
    return out


#: Lorenz-Henon with our techniques (with the thesis' c = 0.1 and its 16 fixed midpoints
#: our tight-turning Lorenz robot keeps re-covering the same neighbourhoods, see
#: thesis.md): frontier transit aimed at uncovered regions, 30 legs, windows of ~100 s.
def lorenz_ours_spec(eps: float, cap: float) -> Spec:
    cfg = {
        "system": "lorenz",
        "index": 3,
        "transit": "henon",
        "techniques": ["orientation", "frontier"],
        "c": 1.0,
        "eps": eps,
        "block_steps": 5001,
        "extra": chase(30),
    }
    return Spec("t2-ours-lorenz-henon", "50m-0obs", 1.0, cfg, cap)


#: Our Arnold-Logistic settings per 50 m preset (the obstacle policy of ours and a
#: tuned c, found by the sweep in docs/hybrid.md), reported next to the thesis' rows.
def arnold_ours_specs() -> list[Spec]:
    out = []
    for obs in (0, 1, 4, 5):
        cfg = {
            "system": "arnold",
            "index": 3,
            "transit": "logistic",
            "techniques": ["orientation", "zoning"],
            "c": 1.0,
            "block_steps": 501,
            "extra": {"zone_policy": "free-centroid"},
        }
        out.append(Spec(f"ours-fc-{obs}", f"50m-{obs}obs", 1.0, cfg, CAP_S[50]))
        cfg2 = {
            "system": "arnold",
            "index": 3,
            "transit": "logistic",
            "techniques": ["orientation", "frontier"],
            "c": 1.0,
            "block_steps": 301,
            "extra": chase(5),
        }
        out.append(Spec(f"ours-fr5-{obs}", f"50m-{obs}obs", 1.0, cfg2, CAP_S[50]))
    return out


#: Our fastest chase: 1000 legs to the nearest uncovered cell >= 1.35 m away in any
#: region (no minimum size), searched within 8 m of the robot (cheap legs).
BEST_CHASE = chase(
    1000,
    frontier_min_m=1.35,
    frontier_size_power=0.0,
    frontier_min_cells=1,
    frontier_window_m=8.0,
)


def idea_specs() -> list[tuple[str, str, Spec]]:
    """Ideas past the thesis on the 50 m empty preset: (idea, settings, spec)."""
    base = {"system": "arnold", "index": 3, "transit": "logistic", "c": 1.0}
    ideas: list[tuple[str, str, dict[str, Any]]] = [
        ("thesis hybrid (reference)", "orientation+zoning, c=0.65, density policy",
         {"techniques": ["orientation", "zoning"], "c": 0.65}),
        ("free-centroid goals", "zoning, c=1.0, ni=501",
         {"techniques": ["orientation", "zoning"], "block_steps": 501,
          "extra": {"zone_policy": "free-centroid"}}),
        ("finer zones (8 x 8)", "zoning, c=1.0, zones 8x8, free-centroid",
         {"techniques": ["orientation", "zoning"], "zones": (8, 8),
          "extra": {"zone_policy": "free-centroid"}}),
        ("scaling f=3 with zoning", "zoning+scaling, c=1.0, f=3, free-centroid",
         {"techniques": ["orientation", "zoning", "scaling"], "f": 3.0,
          "extra": {"zone_policy": "free-centroid"}}),
        ("transit to nearest large uncovered region", "frontier, c=1.0, deepest cell, ni=301",
         {"techniques": ["orientation", "frontier"], "block_steps": 301}),
        ("frontier chase, 5 legs", "frontier, c=1.0, chain 5, nearest >= 2 m, ni=301",
         {"techniques": ["orientation", "frontier"], "block_steps": 301,
          "extra": chase(5)}),
        ("frontier chase, 30 legs", "frontier, c=1.0, chain 30, nearest >= 2 m, ni=301",
         {"techniques": ["orientation", "frontier"], "block_steps": 301,
          "extra": chase(30)}),
        ("frontier chase, 100 legs", "frontier, c=1.0, chain 100, nearest >= 1.5 m, ni=301",
         {"techniques": ["orientation", "frontier"], "block_steps": 301,
          "extra": chase(100, frontier_min_m=1.5, frontier_size_power=0.0)}),
        ("frontier chase, 1000 legs", "frontier, c=1.0, chain 1000, nearest >= 1.5 m, ni=301",
         {"techniques": ["orientation", "frontier"], "block_steps": 301,
          "extra": chase(1000, frontier_min_m=1.5, frontier_size_power=0.0)}),
        ("frontier chase, 1000 legs, any region, 8 m window",
         "frontier, c=1.0, chain 1000, nearest >= 1.35 m, min cells 1, window 8 m, ni=301",
         {"techniques": ["orientation", "frontier"], "block_steps": 301,
          "extra": BEST_CHASE}),
    ]  # fmt: skip
    out = []
    for k, (idea, settings, over) in enumerate(ideas):
        cfg = {**base, **over}
        out.append((idea, settings, Spec(f"idea-{k}", "50m-0obs", 1.0, cfg, CAP_S[50])))
    for name in ("random", "levy"):
        spec = Spec(f"idea-{name}", "50m-0obs", 1.0, {}, CAP_S[50], baseline=name)
        out.append((f"{name} walk (baseline, the bar)", "turn every 2 s" if name == "random"
                    else "Pareto legs, mu = 2", spec))  # fmt: skip
    return out


# ----------------------------------------------------------------------------- report
def _std_key(rows: list[dict[str, str]], row: dict[str, str]) -> str | None:
    for i, r in enumerate(rows):
        if (
            r["system"] == "arnold"
            and r["techniques"] == "none"
            and r["area_m"] == row["area_m"]
            and r["obstacles"] == row["obstacles"]
            and r["sensing_range_m"] == row["sensing_range_m"]
        ):
            return f"t3-{i}"
    return None


def table3_markdown(rows, results, only_standard: bool) -> tuple[str, list[str]]:
    header = [
        "system", "techniques", "preset", "sensing (m)", "f", "c", "index",
        "thesis t90 (s)", "thesis impr. %", "ours, thesis start", "ours median [IQR]",
        "reached", "ours impr. % (medians)", "30 s pred. err. CV / circle / pattern (m)",
        "heading LE (1/s)", "vs thesis",
    ]  # fmt: skip
    body, notes = [], []
    stats = {k: summarize(v) for k, v in results.items()}
    for i, row in enumerate(rows):
        if only_standard and row["techniques"] != "none":
            continue
        s = stats[f"t3-{i}"]
        std = _std_key(rows, row)
        imp = improvement(s["median"], stats[std]["median"]) if std else math.nan
        if row["techniques"] == "none":
            imp_txt = "(reference)"
        else:
            imp_txt = fmt_pct(imp)
            if math.isfinite(imp) and imp < 0:
                imp_txt += " (slower than standard)"
        thesis = float(row["t90_s"])
        flag = factor_note(thesis, s["median"], CAP_S[int(row["area_m"])]) if s["n"] else ""
        if flag:
            notes.append(
                f"- {row['system']} {row['techniques']} {row['area_m']} m, "
                f"{row['obstacles']} obstacles, sensing {row['sensing_range_m']} m: "
                f"thesis {fmt_s(thesis)} s, our median {fmt_s(s['median'])} s ({flag})."
            )
        body.append([
            row["system"], row["techniques"], f"{row['area_m']}m-{row['obstacles']}obs",
            row["sensing_range_m"], row["f"] or "-", row["c"] or "-", row["initial_index"],
            fmt_s(thesis), row["improvement_pct"] or "-", fmt_s(s["start"]), fmt_iqr(s),
            f"{s['reached']}/{s['n']}", imp_txt,
            pe_txt(s), f"{s['lyap']:.3f}", flag,
        ])  # fmt: skip
    return md_table(header, body), notes


def table2_markdown(t2rows, specs, results) -> tuple[str, list[str]]:
    cols = list(specs)
    header = ["coverage"]
    for c in cols:
        header += [f"{c} thesis", "ours start", "ours median [IQR]"]
    body, notes = [], []
    for row in t2rows:
        rate = float(row["coverage_rate"])
        line = [f"{rate:.1f}"]
        for c in cols:
            s = summarize(results[specs[c].key], rate)
            line += [fmt_s(float(row[c])), fmt_s(s["start"]), fmt_iqr(s)]
            if rate == 0.9 and s["n"]:
                flag = factor_note(float(row[c]), s["median"], specs[c].cap_s)
                if flag:
                    notes.append(
                        f"- {c} at 90 %: thesis {fmt_s(float(row[c]))} s, "
                        f"our median {fmt_s(s['median'])} s ({flag})."
                    )
        body.append(line)
    return md_table(header, body), notes


def unpred_line(specs: dict[str, Spec], results) -> str:
    header = [
        "column",
        "reached 90 %",
        "30 s pred. err. CV / circle / pattern (m)",
        "heading LE (1/s)",
    ]
    body = []
    for c, sp in specs.items():
        s = summarize(results[sp.key])
        body.append(
            [c, f"{s['reached']}/{s['n']}", pe_txt(s),
             f"{s['lyap']:.3f}"]
        )  # fmt: skip
    return md_table(header, body)


WHY_STANDARD = """\
Why our numbers differ from the thesis' where they do:

- Each thesis value is **one run** from one start state with hand-picked settings; a
  chaotic planner's time to 90 % varies by a factor of about 1.5-2 between nearby start
  states (see the IQR columns), so single values within that band are not differences.
  Our thesis-start runs (seed None) use the thesis' initial states exactly.
- Our robot flies the continuous mirror mapping of `freespace.py` (the step is reflected,
  never faster than `v`) instead of the thesis' point jumps (eq. 5.1/5.2 applied after
  the step), and coverage counts every cell crossed between samples.
- 200 m, no obstacle, 1 m sensing: our standard Arnold needs about 9.6e4 s against the
  thesis' 1.72e5 s (1.8x faster, inside 2x). Every technique row there is measured
  against our faster reference, which is why our improvements are smaller than the
  thesis'.
- Lorenz (Table 2): our Lorenz-with-orientation columns follow the thesis from 10 % to
  80 % (inside 2x nearly everywhere). At 90 % the thesis' values (3.99e5-7.01e5 s) lie
  above the cap of this bench (3e5 s, chosen to keep the bench under 40 min): "not
  reached" agrees with them; 3-5 of 20 seeds per column do reach 90 % before the cap.
- Lorenz-Henon with the thesis' settings (c = 0.1, index 3) matches or beats the thesis
  up to 60 % and then stalls (0/20 seeds reach 90 % within 3e5 s, thesis 1.92e5 s): its
  transits always aim at one of 16 fixed zone midpoints, and our Lorenz robot turns so
  tightly (its 30 s prediction error is about 1 m: it circles within a few metres) that
  it re-covers the neighbourhood of the midpoint it lands on. The thesis' robot evidently
  spread further (its Lorenz integration tolerance is not given). Aiming the transit at
  uncovered cells instead (our frontier transit) reaches 90 % in about 1.6e4 s.
- Orientation control alone (Sec. 4.1) switches the index only when a whole block of
  1001 steps found no new cell, which happens late in a mission; our medians show no
  consistent gain from it (-14 % to +38 %), where the thesis reports -7 % to +29 % from
  single runs.
- The thesis' hybrid with obstacles ranks zones by distance first, which sends the robot
  to a neighbouring, often already covered zone; its gain shrinks to -4 % to +31 % in our
  medians. Our free-centroid policy (aim at the uncovered part of the least covered zone
  in sight) restores it.
"""


def learned_pointer_standard() -> str:
    """standard.md's pointer to the learned intruder's scores of its rows."""
    from uavchaos.bench.unpredictability import FLIGHT_CAP_S

    return (
        "The single-flight observers above see one flight each. The learned intruder "
        "(trained on other seeds of the same planner, the strongest observer we have) "
        "scores these configurations in [unpredictability.md](unpredictability.md): "
        "Table 3's standard rows and the Lorenz columns at 50 m on whole flights (second "
        "table), Table 3's 100 m and 200 m rows, with their 1 m or 4 m sensor, on the first "
        f"{FLIGHT_CAP_S:,.0f} s of each flight (third table).\n"
    )


def _panel(env_name: str, run: RunOut, title: str):
    from uavchaos.planning.environment import get_preset
    from uavchaos.plotting_planning import Panel

    assert run.path is not None
    return Panel(
        get_preset(env_name),
        run.path["east_m"],
        run.path["north_m"],
        title,
        run.path["phase"],
        run.goals,
    )


def figures(rows, specs2, results, out_dir: Path) -> list[str]:
    """Figs. 6.1, 7.1, 7.2 in spirit: thesis-start runs of the compared systems."""
    from uavchaos.plotting_planning import plot_trajectory_panels

    def start_run(key: str) -> RunOut | None:
        return next((r for r in results.get(key, []) if r.seed is None and r.path), None)

    made = []
    # Fig 6.1: Lorenz (orientation, index 3) vs Lorenz-Henon
    panels = []
    for col in ("lorenz_orientation_index3_s", "lorenz_henon_c0.1_index3_s"):
        if col in specs2:
            r = start_run(specs2[col].key)
            if r:
                panels.append(_panel("50m-0obs", r, f"{col} (thesis start)"))
    r = start_run("t2-ours-lorenz-henon")
    if r:
        panels.append(_panel("50m-0obs", r, "Lorenz-Henon, our frontier transit"))
    if panels:
        plot_trajectory_panels(panels, out_dir / "fig_6_1_lorenz.png", ncols=3)
        made.append("fig_6_1_lorenz.png")
    for fig, area in (("fig_7_1_arnold_50m.png", "50"), ("fig_7_2_arnold_200m.png", "200")):
        panels = []
        for i, row in enumerate(rows):
            if row["area_m"] != area or row["sensing_range_m"] != "1":
                continue
            if row["techniques"] not in ("orientation", "orientation+zoning"):
                continue
            r = start_run(f"t3-{i}")
            if r:
                preset = f"{area}m-{row['obstacles']}obs"
                panels.append(_panel(preset, r, f"{row['system']} {row['techniques']} {preset}"))
        if panels:
            plot_trajectory_panels(panels, out_dir / fig, ncols=4 if area == "50" else 2)
            made.append(fig)
    # ours, past the thesis: the thesis hybrid next to frontier chases (50m-0obs)
    panels = []
    for key, title in (
        ("idea-0", "thesis hybrid, c=0.65"),
        ("idea-5", "ours: frontier chase, 5 legs"),
        ("idea-6", "ours: frontier chase, 30 legs"),
        ("idea-8", "ours: frontier chase, 1000 legs"),
    ):
        r = start_run(key)
        if r:
            panels.append(_panel("50m-0obs", r, f"{title} (thesis start, to 90 %)"))
    if panels:
        plot_trajectory_panels(panels, out_dir / "fig_ours_50m.png", ncols=4)
        made.append("fig_ours_50m.png")
    return made


_LORENZ = {"system": "lorenz", "index": 3, "eps": 1e-2}

#: (planner, the standard planner it is compared with, configuration). Every hybrid of
#: the reports is here with its settings, plus the shipped defaults of our techniques
#: and the whole-map region search (an opt-out of the automatic window).
SPEED_CONFIGS: list[tuple[str, str, dict[str, Any]]] = [
    ("standard Arnold", "standard Arnold", {}),
    ("thesis hybrid: orientation+zoning, c=0.65", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "zoning"], "c": 0.65}),
    ("thesis hybrid + scaling f=3", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "zoning", "scaling"], "c": 0.65,
        "f": 3.0}),
    ("ours: free-centroid, c=1, ni=501", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "zoning"], "c": 1.0,
        "block_steps": 501, "extra": {"zone_policy": "free-centroid"}}),
    ("ours: frontier (defaults: deepest cell, auto window)", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "frontier"], "c": 1.0}),
    ("ours: chase (defaults: 30 legs, auto window)", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "chase"], "c": 1.0}),
    ("ours: frontier chase 5 legs (auto window)", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "frontier"], "c": 1.0,
        "block_steps": 301,
        "extra": chase(5)}),
    ("ours: frontier chase 5 legs, 25 m window", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "frontier"], "c": 1.0,
        "block_steps": 301, "extra": chase(5, frontier_window_m=25.0)}),
    ("ours: frontier chase 30 legs, 25 m window", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "frontier"], "c": 1.0,
        "block_steps": 301, "extra": chase(30, frontier_window_m=25.0)}),
    ("ours: frontier chase 1000 legs (auto window)", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "frontier"], "c": 1.0,
        "block_steps": 301,
        "extra": chase(1000, frontier_min_m=1.5, frontier_size_power=0.0)}),
    ("ours: frontier chase 1000 legs, 25 m window", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "frontier"], "c": 1.0,
        "block_steps": 301,
        "extra": chase(1000, frontier_window_m=25.0, frontier_min_m=1.5,
                            frontier_size_power=0.0)}),
    ("ours: frontier chase 1000 legs, any region, 8 m window", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "frontier"], "c": 1.0,
        "block_steps": 301, "extra": BEST_CHASE}),
    ("opt-out: frontier chase 5 legs, whole map (window none)", "standard Arnold", {
        "transit": "logistic", "techniques": ["orientation", "frontier"], "c": 1.0,
        "block_steps": 301,
        "extra": chase(5, frontier_window_m=None)}),
    ("standard Lorenz", "standard Lorenz", {**_LORENZ}),
    ("thesis Lorenz-Henon: orientation+zoning, c=0.1", "standard Lorenz", {
        **_LORENZ, "transit": "henon", "techniques": ["orientation", "zoning"], "c": 0.1}),
    ("ours: Lorenz-Henon frontier chase 30 legs, ni=5001", "standard Lorenz", {
        **_LORENZ, "transit": "henon", "techniques": ["orientation", "frontier"], "c": 1.0,
        "block_steps": 5001,
        "extra": chase(30)}),
]  # fmt: skip

#: Simulated-time cap of one Lorenz speed-check run (the Lorenz planners need 1e5-6e5 s
#: to 90 %, if ever; the rate per simulated second is what is compared). Arnold runs go
#: to 90 % (capped at CAP_S).
LORENZ_SPEED_CAP_S = 60_000.0


def speed_check(presets: Sequence[str] = ("50m-0obs", "200m-0obs"), seeds=(1, 2, 3)) -> str:
    """Wall time per simulated second of each planner to 90 % (Lorenz: at most
    ``LORENZ_SPEED_CAP_S``), one process, after a warm-up, same seeds; configurations
    interleaved so that load changes hit all alike."""
    from uavchaos.planning.environment import get_preset
    from uavchaos.planning.planner import Planner, PlannerConfig
    from uavchaos.planning.types import StopCondition

    def once(preset: str, over: dict[str, Any], seed: int) -> tuple[float, float]:
        cfg = {"system": "arnold", "index": 3, **over}
        cfg["techniques"] = tuple(cfg.get("techniques", ()))
        cap = LORENZ_SPEED_CAP_S if cfg["system"] == "lorenz" else CAP_S[int(preset.split("m")[0])]
        t0 = time.perf_counter()
        p = Planner(
            get_preset(preset),
            config=PlannerConfig(seed=seed, **cfg),
            stop=StopCondition(0.9, max_time_s=cap),
        )
        for _ in p.blocks():
            pass
        return time.perf_counter() - t0, p.t_s

    for _, _, over in SPEED_CONFIGS:  # warm-up (numba caches, imports)
        once("50m-0obs", {**over}, 1)
    freeze_long_lived_objects()  # as the service does: no 30 ms full GC passes
    rows = []
    worst: dict[bool, float] = {False: 0.0, True: 0.0}  # opt-out rows apart
    for preset in presets:
        per: dict[str, list[float]] = {name: [] for name, _, _ in SPEED_CONFIGS}
        for seed in seeds:
            for name, _, over in SPEED_CONFIGS:
                wall, sim = once(preset, over, seed)
                per[name].append(wall / sim)
        for name, base, _ in SPEED_CONFIGS:
            m = statistics.median(per[name])
            ratio = m / statistics.median(per[base])
            opt_out = name.startswith("opt-out")
            worst[opt_out] = max(worst[opt_out], ratio)
            rows.append([preset, name, base, f"{1e6 * m:.1f}", f"{ratio:.2f}"])
    return (
        "## Hybrid planner speed (per simulated second)\n\n"
        f"Machine: {machine_line()}. Command: `uavchaos bench thesis --speed-only` (also "
        "run at the end of `uavchaos bench thesis`). Wall time (planner construction, "
        "flow, techniques, transit planning, coverage) to 90 % (Lorenz flows: at most "
        f"{LORENZ_SPEED_CAP_S:,.0f} simulated seconds), per simulated second, median over "
        f"seeds {list(seeds)}, one process, after a warm-up and `gc.freeze` (as the "
        "service does, `uavchaos/runtime.py`), configurations interleaved; "
        "the ratio is to the standard planner of the same flow. Target: within 2x. "
        f"Worst ratio: **{worst[False]:.2f}** over every hybrid of the reports and the "
        f"shipped defaults; {worst[True]:.2f} for the whole-map region search on large "
        "maps (the opt-out `frontier_window_m: none`: one compiled pass over every cell "
        "per leg). Each transit leg is compiled end to end (region ranking, chaotic line "
        "with the Sec. 5.2.2 hit procedure, re-timing; docs/hybrid.md).\n\n"
        + md_table(["preset", "planner", "compared with", "us per simulated s", "ratio"], rows)
    )


def window_check(seeds: Sequence[int] = range(1, 11), workers: int = 2) -> str:
    """Coverage with the region search on the whole map vs in a window (the evidence
    for ``frontier_window_m="auto"``): our two frontier techniques at their defaults on
    maps larger than the auto window (100 m with 4 obstacles, 200 m empty)."""
    specs, names = [], []
    for preset in ("100m-4obs", "200m-0obs"):
        for tech in ("chase", "frontier"):
            for label, window in (("whole map", None), ("32 m (auto)", 32.0), ("50 m", 50.0)):
                cfg = {
                    "system": "arnold", "index": 3, "transit": "logistic", "c": 1.0,
                    "techniques": ["orientation", tech], "extra": {"frontier_window_m": window},
                }  # fmt: skip
                key = f"win-{preset}-{tech}-{window}"
                specs.append(Spec(key, preset, 1.0, cfg, CAP_S[int(preset.split("m")[0])]))
                names.append((preset, tech, label))
    res = run_all(specs, list(seeds), workers)
    rows = []
    for spec, (preset, tech, label) in zip(specs, names, strict=True):
        sm = summarize([r for r in res[spec.key] if r.seed is not None])
        rows.append([preset, tech, label, fmt_iqr(sm), f"{sm['reached']}/{sm['n']}"])
    return (
        "## Region search window (frontier techniques)\n\n"
        f"Machine: {machine_line()}. Command: `uavchaos bench thesis --window-check`. "
        f"Time to 90 % (median [IQR], seeds {list(seeds)[0]}..{list(seeds)[-1]}) of our "
        "frontier techniques at their defaults with the region search on the whole map, "
        "in the automatic 32-cell window, or in a 50 m window, on maps larger than the "
        "window. Planning speed with and without the window: the hybrid section.\n\n"
        + md_table(["preset", "technique", "search", "t90 median [IQR] (s)", "reached"], rows)
    )


def hybrid_50m_summary(n_seeds: int = 20, workers: int = 2) -> list[dict[str, Any]]:
    """Standard Arnold vs our Arnold-Logistic (frontier chase, 5 legs) median t90 in the
    50 m presets (the slow test of the headline in docs/hybrid.md, "Results")."""
    rows = read_table3()
    std_specs = [row_spec(i, r) for i, r in enumerate(rows) if r["area_m"] == "50"]
    std_specs = [s for s in std_specs if not s.cfg["techniques"]]
    ours = [s for s in arnold_ours_specs() if s.key.startswith("ours-fr5")]
    res = run_all(std_specs + ours, range(1, n_seeds + 1), workers)
    out = []
    for s, o in zip(std_specs, ours, strict=True):
        ms, mo = summarize(res[s.key])["median"], summarize(res[o.key])["median"]
        out.append({"preset": s.preset, "improvement_pct": improvement(mo, ms)})
    return out


def run(args: argparse.Namespace) -> int:
    t_start = time.perf_counter()
    if args.window_check:
        section = window_check(workers=args.workers)
        write_section("performance.md", "frontier-window", section, title="Performance")
        print(f"wrote {RESULTS_DIR / 'performance.md'} (frontier-window)", flush=True)
        return 0
    if args.speed_only:
        write_section("performance.md", "hybrid", speed_check(), title="Performance")
        print(f"wrote {RESULTS_DIR / 'performance.md'} (hybrid)", flush=True)
        return 0
    seeds = list(range(1, args.seeds + 1))
    rows = read_table3()
    t2rows = read_table2()
    only_std = args.rows == "standard"
    specs = [row_spec(i, r) for i, r in enumerate(rows)]
    if only_std:
        specs = [s for s, r in zip(specs, rows, strict=True) if r["techniques"] == "none"]
    specs2 = table2_specs(args.lorenz_eps, args.lorenz_cap)
    if only_std:
        specs2 = {k: v for k, v in specs2.items() if "henon" not in k}
    extra: list[Spec] = []
    ideas: list[tuple[str, str, Spec]] = []
    if not only_std:
        extra = [lorenz_ours_spec(args.lorenz_eps, args.lorenz_cap), *arnold_ours_specs()]
        if not args.skip_ideas:
            ideas = idea_specs()
    all_specs = specs + list(specs2.values()) + extra + [s for _, _, s in ideas]
    keep = set() if args.skip_figures else {s.key for s in all_specs}
    print(f"bench thesis: {len(all_specs)} configurations x (1 + {len(seeds)} seeds)", flush=True)
    cache = Path(args.cache) if args.cache else None
    results = run_all(all_specs, seeds, args.workers, keep, cache, not args.no_run, args.dask)
    elapsed = time.perf_counter() - t_start
    cpu_min = sum(r.wall_s for rs in results.values() for r in rs) / 60.0
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    seeds_txt = f"{seeds[0]}..{seeds[-1]}" if seeds else "none"
    head = (
        f"Machine: {machine_line()}. Command: `uavchaos bench thesis --rows {args.rows} "
        f"--seeds {args.seeds} --workers {args.workers}` (this invocation {elapsed / 60:.1f} min; "
        f"planning {cpu_min:.0f} min summed over runs, cached runs included). "
        f"Seeds: {seeds_txt} (named, reproducible); 'thesis start' = seed None, the "
        "thesis' initial state. Time caps (simulated): "
        + ", ".join(f"{k} m: {fmt_s(v)} s" for k, v in CAP_S.items())
        + f"; Lorenz {fmt_s(args.lorenz_cap)} s with eps = {args.lorenz_eps:g}. "
        "Runs that do not reach the target within the cap count as infinitely slow in the "
        "median ('not reached' when more than half of them did not). Coverage: thesis model, "
        "cells = sensing range, free cells only. Improvement = 1 - our median / our median "
        "of the standard row of the same environment.\n"
    )
    all_unsafe = sum(r.unsafe for rs in results.values() for r in rs)
    top_speed = max((r.max_speed for rs in results.values() for r in rs), default=0.0)
    n_runs = sum(len(rs) for rs in results.values())
    safety = (
        f"Safety over every run of this bench ({n_runs} runs): **{all_unsafe} samples** "
        "outside the area or "
        f"inside an obstacle; top speed between samples **{top_speed:.4f} x v** "
        "(limit 1.05).\n"
    )
    t3_std, notes3s = table3_markdown(rows, results, only_standard=True)
    t2_std_specs = {k: v for k, v in specs2.items() if "henon" not in k}
    t2_std, notes2s = table2_markdown(t2rows, t2_std_specs, results)
    notes = notes3s + notes2s
    std_md = (
        "# Standard planners against the thesis\n\n" + head + "\n" + safety
        + "\n## Table 3, standard Arnold rows (time to 90 %)\n\n" + t3_std
        + "\n\n## Table 2, Lorenz columns (Lorenz with orientation control, as in the "
        "thesis)\n\n" + t2_std + "\n\nUnpredictability of these runs:\n\n"
        + unpred_line(t2_std_specs, results)
        + "\n\n## Where we differ by more than 2x\n\n"
        + ("\n".join(notes) if notes else "Nowhere: every median is within 2x of the thesis.")
        + "\n\n" + WHY_STANDARD + "\n" + learned_pointer_standard()
    )  # fmt: skip
    (RESULTS_DIR / "standard.md").write_text(std_md)
    print(f"wrote {RESULTS_DIR / 'standard.md'}", flush=True)
    if only_std:
        return 0
    t3_all, notes3 = table3_markdown(rows, results, only_standard=False)
    t2_all, notes2 = table2_markdown(t2rows, specs2, results)
    figs = [] if args.skip_figures else figures(rows, specs2, results, RESULTS_DIR)
    md = ["# Thesis reproduction: Tables 2 and 3, and past them\n", head, safety]
    md += ["## Table 3 (Arnold; time to 90 %)\n", t3_all, ""]
    md += [must_show_50m(rows, results), ""]
    md += ["## Table 2 (Lorenz vs Lorenz-Henon, coverage times by rate)\n", t2_all, ""]
    md += [lorenz_summary(specs2, results), "", unpred_line(specs2, results), ""]
    md += ["## Where we differ from the thesis by more than 2x\n"]
    md += ["\n".join(notes3 + notes2) if notes3 + notes2 else "Nowhere.", "", WHY_STANDARD]
    if ideas:
        md += [ideas_markdown(ideas, results), ""]
    if figs:
        md += ["## Figures (thesis start runs)\n"]
        md += [f"![{f}]({f})\n" for f in figs]
    (RESULTS_DIR / "thesis.md").write_text("\n".join(md) + "\n")
    print(f"wrote {RESULTS_DIR / 'thesis.md'}", flush=True)
    if not args.skip_speed:
        print("speed check ...", flush=True)
        write_section("performance.md", "hybrid", speed_check(), title="Performance")
    return 0


def must_show_50m(rows, results) -> str:
    """The headline: hybrid vs standard Arnold per 50 m preset, medians over seeds."""
    header = [
        "preset", "standard median", "thesis hybrid (thesis c, policy auto)", "impr. %",
        "ours: free-centroid, c=1, ni=501", "impr. %", "ours: frontier chase 5 legs",
        "impr. %",
    ]  # fmt: skip
    body = []
    imps: dict[str, list[float]] = {"thesis": [], "fc": [], "fr": []}
    for obs in ("0", "1", "4", "5"):
        std = next(
            i for i, r in enumerate(rows)
            if r["area_m"] == "50" and r["obstacles"] == obs and r["techniques"] == "none"
        )  # fmt: skip
        hyb = next(
            i for i, r in enumerate(rows)
            if r["area_m"] == "50" and r["obstacles"] == obs
            and r["system"] == "arnold-logistic"
        )  # fmt: skip
        ms = summarize(results[f"t3-{std}"])["median"]
        line = [f"50m-{obs}obs", fmt_s(ms)]
        keys = (("thesis", f"t3-{hyb}"), ("fc", f"ours-fc-{obs}"), ("fr", f"ours-fr5-{obs}"))
        for tag, key in keys:
            m = summarize(results[key])["median"]
            imp = improvement(m, ms)
            imps[tag].append(imp)
            line += [fmt_s(m), fmt_pct(imp) + (" (slower)" if imp < 0 else "")]
        body.append(line)
    avg = ["average", ""]
    for tag in ("thesis", "fc", "fr"):
        avg += ["", fmt_pct(float(np.mean(imps[tag])))]
    body.append(avg)
    return (
        "### Arnold-Logistic vs standard Arnold in the 50 m presets (medians over the seeds)\n\n"
        "Thesis: 25.8 % faster on average. 'thesis hybrid' uses the row's c and the thesis' "
        "zone ranking (density without obstacles, distance with); 'free-centroid' is our "
        "obstacle policy (docs/hybrid.md); 'frontier chase' is our transit aimed at the "
        "nearest large uncovered region, 5 legs per transit.\n\n" + md_table(header, body)
    )


def _impr_txt(med: float, ref: float, cap: float) -> str:
    imp = improvement(med, ref)
    if math.isfinite(imp):
        return fmt_pct(imp)
    if math.isfinite(med) and not math.isfinite(ref):
        return f"at least {fmt_pct(improvement(med, cap))} (the reference is censored at the cap)"
    return "n/a"


def lorenz_summary(specs2, results) -> str:
    cap = specs2["lorenz_henon_c0.1_index3_s"].cap_s
    lh = summarize(results[specs2["lorenz_henon_c0.1_index3_s"].key])["median"]
    ours = summarize(results["t2-ours-lorenz-henon"])
    meds = {k: summarize(results[v.key])["median"] for k, v in specs2.items() if "henon" not in k}
    best_k = min(meds, key=lambda k: meds[k])
    lines = [
        "### Lorenz-Henon vs Lorenz at 90 % (medians over the seeds)\n",
        "Thesis: about 52 % faster than the best Lorenz column (index 2).",
        "",
        f"- best Lorenz column (ours): {best_k}, median {fmt_s(meds[best_k])} s",
        f"- Lorenz-Henon, thesis settings (c = 0.1, index 3): median {fmt_s(lh)} s, "
        f"improvement {_impr_txt(lh, meds[best_k], cap)} %",
        f"- Lorenz-Henon, our frontier transit (c = 1, 30 legs, ni = 5001): median "
        f"{fmt_iqr(ours)} s, reached {ours['reached']}/{ours['n']}, improvement "
        f"{_impr_txt(ours['median'], meds[best_k], cap)} %; 30 s prediction error "
        f"{pe_txt(ours)} m (CV / circle / pattern)",
    ]
    if not math.isfinite(meds[best_k]):
        lines.append(
            "- the Lorenz medians are censored at the cap, so the improvement is at least "
            "1 - hybrid median / cap."
        )
    return "\n".join(lines)


def ideas_markdown(ideas, results) -> str:
    from uavchaos.bench.unpredictability import FLIGHT_CAP_S

    header = [
        "idea", "settings", "median t90 (s) [IQR]", "reached",
        "30 s pred. err. CV / circle / pattern (m)", "heading LE (1/s)", "transit share",
    ]  # fmt: skip
    body = []
    best = None
    bar: dict[str, Any] | None = None
    for idea, settings, spec in ideas:
        s = summarize(results[spec.key])
        body.append([
            idea, settings, fmt_iqr(s), f"{s['reached']}/{s['n']}",
            pe_txt(s), f"{s['lyap']:.3f}",
            f"{100 * s['transit']:.0f} %",
        ])  # fmt: skip
        if spec.baseline:
            if spec.baseline == "random":
                bar = s
            continue
        if best is None or s["median"] < best[1]["median"]:
            best = (idea, s)
    assert best is not None
    verdict = ""
    if bar is not None:
        need = 0.8 * min(bar["pe_cv"], bar["pe_circle"])
        got = min(best[1]["pe_cv"], best[1]["pe_circle"])
        verdict = (
            f" Its 30 s prediction error (better observer) is {got:.1f} m against the bar "
            f"0.8 x the random walk's = {need:.1f} m: "
            + ("**met**." if got >= need else "**not met**.")
        )
        pat, bar_pat = best[1].get("pe_analog", math.nan), bar.get("pe_analog", math.nan)
        if math.isfinite(pat) and math.isfinite(bar_pat):
            verdict += (
                f" The pattern-aware observer (analogues, up to rotation and mirror) predicts "
                f"it to {pat:.1f} m and the random walk to {bar_pat:.1f} m: "
                + (
                    "still at least 0.8 x."
                    if pat >= 0.8 * bar_pat
                    else "below 0.8 x, its pattern is seen through."
                )
            )
    return (
        "## Past the thesis: 50m-0obs, ideas of ours (medians over the seeds)\n\n"
        "Thesis best: 4,980 s (one run); 1 m-swath lower bound 2,250 s; the bar for "
        "unpredictability: 30 s prediction error >= 0.8 x the random walk's (better of the "
        f"two observers). Best median: **{best[0]}**, {fmt_iqr(best[1])} s.{verdict}\n\n"
        + md_table(header, body)
        + "\n\nA caveat, and its test: with hundreds of legs per transit the frontier chase "
        "hops between uncovered cells 1.5-2 m apart, and its path looks like a row-by-row, "
        "sweep-like pattern with chaotic jitter (fig_ours_50m.png). The two generic "
        "observers rate a lawnmower sweep as hard to predict (it reverses at row ends, see "
        "baselines.md), so their figures alone could flatter such a path. The third, "
        "pattern-aware observer is the test: it predicts a boustrophedon sweep to a few "
        "centimetres (baselines.md), so its column says how much of a planner's "
        "unpredictability survives an observer who has learnt the planner's habits; compare "
        "the chases' values with the random walk's in the table above. The 30-leg chase "
        "(about half of the time on the Arnold flow) is the variant whose path also looks "
        "chaotic; it reaches 90 % in about 3,700 s, below the thesis' 4,980 s. Lorenz-based "
        "planners are predictable 30 s "
        "ahead (about 1-2 m) because the Lorenz robot circles within a few metres: the "
        "unpredictability bar is only met by the Arnold-based ones. The learned intruder "
        "(trained on other seeds of the same planner, the strongest observer we have) scores "
        "every planner row of this report in [unpredictability.md](unpredictability.md): "
        "the 50 m rows (Tables 2 and 3, the 50 m hybrids, these ideas) on whole flights "
        "(second table), Table 3's 100 m and 200 m rows, with their 1 m or 4 m sensor, on "
        f"the first {FLIGHT_CAP_S:,.0f} s of each flight (third table; any row not scored is "
        "named there).\n"
    )
