"""``uavchaos bench fleet``: fleet coverage and patrol scores (issue 12).

For N = 1, 2, 4, 8 identical multicopters (10 m/s, PX4 limits) on the 200 m presets and
a 500 m x 500 m field, every fleet strategy registered in
:data:`uavchaos.planning.fleet.STRATEGIES` flies an endless patrol with the fastest chaotic
planner of ``bench flight`` at drone speed, "rays (1000 legs, 64 chaotic headings)" (the
*rays* rows: the goal, the claim and the default strategy are judged on them). Rows kept
for the reader: the same planner with every vehicle's planner window fixed
(``lane_windows="fixed"``, the fleet before the window scaling) and the earlier chaotic
planner, "best chase (1000 legs)" (*chase*). Next to them two baselines on the same DARP
partition, the same starts and the same altitude layers: N boustrophedon sweeps (one per
part, repeated from where the last one ended) and N random walks (one per part).
Every run is scored by :class:`uavchaos.planning.patrol.PatrolScorer`: time to 90 %
(the first lap), then idleness and P_D(tau) over a window of ``--window`` s after it;
every run's planned positions are checked for separation at every sample time.
Definitions: docs/patrol.md; results: docs/results/fleet.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import pickle
import re
import time
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavchaos.bench._report import RESULTS_DIR, machine_line, md_table

DESCRIPTION = (
    "fleet: time to 90 percent coverage for N = 1, 2, 4, 8 vehicles per strategy, idleness and P_D "
    "against N sweeps and N random walks, separation"
)

#: field -> (sensor range m, coverage model), as in bench flight
FIELDS: dict[str, tuple[float, str]] = {
    "200m-0obs": (4.0, "thesis"),
    "200m-5obs": (4.0, "thesis"),
    "field-500m": (20.0, "footprint"),
}
VEHICLES = (1, 2, 4, 8)
SPEED_MPS = 10.0
TAUS_S = (60.0, 300.0, 900.0)
WINDOW_S = 3600.0
#: the issue's goal: T(N) <= GOAL_FACTOR * T(1) / N
GOAL_FACTOR = 1.25
#: chaotic planner families: row prefix -> the ``bench flight`` planner flown in every part
CHAOTIC: dict[str, str] = {
    "rays": "rays (1000 legs, 64 chaotic headings)",
    "chase": "best chase (1000 legs)",
}
#: the family the goal, the claim and the default strategy are judged on
PRIMARY = "rays"
#: families flown only when named (``--diagnose ... --planners "rounded partition"``):
#: row prefix -> (the ``bench flight`` planner, options added to it)
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    # rays with rounded turns between legs (ray_fillet_m auto: docs/flight.md)
    "rounded": (CHAOTIC["rays"], {"ray_fillet_m": "auto"}),
    # the shipped default planner (`unpredictability` high), checked by --window-exponents
    "high": ("level high (rays; legs <= 10 s; picks >= 90 deg apart)", {}),
}
#: the family ``--window-exponents`` checks its choice on: the shipped default level
SHIPPED = "high"
#: suffix of a row whose vehicles keep the config's planner window (lane_windows="fixed")
FIXED = " (fixed windows)"
#: suffix of a row flown with scaled windows of its own exponent
#: (``lane_window_exponent``), e.g. "rays partition (windows p=0.5)"; a row without it
#: flies the library's default
_EXPONENT = re.compile(r" \(windows p=([0-9]+(?:\.[0-9]+)?)\)$")
#: the exponent of the fleet before ``bench fleet --window-exponents`` chose the default
#: (the square root: docs/fleet.md); its row is kept for the reader
EARLIER_EXPONENT = 0.5
#: the exponents ``--window-exponents`` flies by default
EXPONENTS = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)
#: cached rows of the earlier report (chase, before the window scaling) under their names
_RENAMED = {
    "chaotic partition": "chase partition (fixed windows)",
    "chaotic shared": "chase shared",
    "chase partition, fixed windows": "chase partition (fixed windows)",
    "rays partition, fixed windows": "rays partition (fixed windows)",
}
BASELINES = ("sweeps", "random walks")
TOL_M = 1e-6


def strategies() -> list[str]:
    """The registered fleet strategies (the bench picks up any new one)."""
    from uavchaos.planning.fleet import STRATEGIES

    return list(STRATEGIES)


@functools.cache
def family_exponent(family: str = PRIMARY) -> float:
    """The window exponent a row of ``family`` flies by default: the library's
    ``lane_window_exponent`` (auto: the one its planner's techniques declare). Cached:
    every job's cache key asks for it (:func:`flown_job`)."""
    from uavchaos.bench.flight import planner_specs
    from uavchaos.planning.fleet.planner import window_exponent
    from uavchaos.planning.options import FleetOptions, defaults

    base = VARIANTS[family][0] if family in VARIANTS else CHAOTIC[family]
    techniques = tuple(planner_specs()[base].get("techniques", ()))
    return window_exponent(defaults(FleetOptions)["lane_window_exponent"], techniques)


def default_exponent() -> float:
    """The window exponent of the judged rows (the primary family's, by default)."""
    return family_exponent(PRIMARY)


def exponent_row(p: float, strategy: str = "partition", family: str = PRIMARY) -> str:
    """The row of ``family`` (default the primary) flown with window exponent ``p``."""
    return f"{family} {strategy} (windows p={p:g})"


def row_exponent(name: str) -> float:
    """The ``lane_window_exponent`` a chaotic row flies: its own, else its family's."""
    m = _EXPONENT.search(name)
    return float(m.group(1)) if m else family_exponent(name.partition(" ")[0])


def planners() -> list[str]:
    """The rows: rays per strategy (judged), rays with the earlier window exponent
    (:data:`EARLIER_EXPONENT`, when the default is another), rays with fixed windows and
    chase per strategy (for the reader: the shared strategy's vehicles fly the whole region
    and keep the config's window anyway), then the baselines."""
    scaled = [s for s in strategies() if s != "shared"]
    earlier = [] if default_exponent() == EARLIER_EXPONENT else [
        exponent_row(EARLIER_EXPONENT, s) for s in scaled
    ]  # fmt: skip
    return [
        *(f"{PRIMARY} {s}" for s in strategies()),
        *earlier,
        *(f"{PRIMARY} {s}{FIXED}" for s in scaled),
        *(f"chase {s}{FIXED if s in scaled else ''}" for s in strategies()),
        *BASELINES,
    ]


def parse_planner(name: str) -> tuple[str, str, str] | None:
    """(family, strategy, lane_windows) of a chaotic row; None for a baseline."""
    if name in BASELINES:
        return None
    family, _, rest = name.partition(" ")
    if rest.endswith(FIXED):
        return family, rest.removesuffix(FIXED), "fixed"
    m = _EXPONENT.search(rest)
    return family, rest if m is None else rest[: m.start()], "scaled"


def primary_names(names: Sequence[str]) -> list[str]:
    """The judged rows: the primary family with the default scaled windows, one per
    strategy."""
    out = []
    for n in names:
        parsed = parse_planner(n)
        if (parsed is not None and parsed[0] == PRIMARY and parsed[2] == "scaled"
                and _EXPONENT.search(n) is None):  # fmt: skip
            out.append(n)
    return out


def flown_job(job: tuple[str, str, int, int, float]) -> tuple[str, str, int, int, float]:
    """The run a job is, as cached: rows that fly the same fleet share it. One vehicle
    flies the whole area with the config's window (every row of a family and strategy is
    one run at N = 1); the shared strategy keeps the config's window; a scaled partition
    row is named by its exponent (``rays partition`` is ``rays partition (windows p=X)``
    for the default X)."""
    f, name, n, seed, window = job
    parsed = parse_planner(name)
    if parsed is None:
        return job
    family, strategy, windows = parsed
    if n == 1 or strategy == "shared":
        return (f, f"{family} {strategy}", n, seed, window)
    if windows == "fixed":
        return job
    return (f, f"{family} {strategy} (windows p={row_exponent(name):g})", n, seed, window)


def strategy_of(name: str) -> str:
    parsed = parse_planner(name)
    return name if parsed is None else parsed[1]


@dataclass
class FleetRun:
    field_name: str
    planner: str
    vehicles: int
    seed: int
    first_lap_s: float | None  # time to 90 % (every vehicle's sensor, one grid)
    scores: dict[str, Any]  # PatrolScores.as_dict()
    violations: int  # pairs x sample times closer than the policy allows
    min_horizontal_m: float | None  # closest approach of two vehicles on one layer
    start_rule_ok: bool
    samples: int
    sim_s: float
    wall_s: float
    partition_converged: bool | None = None
    extra: dict[str, Any] = field(default_factory=dict)


# ------------------------------------------------------------------------- the runs
def _setup(
    field_name: str, count: int, seed: int, strategy: str, cap_s: float | None,
    family: str = PRIMARY, lane_windows: str = "scaled", extra: dict[str, Any] | None = None,
    lane_window_exponent: float | None = None,
):  # fmt: skip
    """The fleet planner of a run (a patrol bounded by ``cap_s``); ``extra``: technique
    options added to the row's planner (``--diagnose ... --extra KEY=VALUE``);
    ``lane_window_exponent``: the scaled windows' exponent (None: the library's)."""
    from uavchaos.bench.flight import field_environment, planner_specs
    from uavchaos.planning.fleet import (
        Deconfliction,
        FleetPlanner,
        VehicleSpec,
        fleet_starts_ne,
    )
    from uavchaos.planning.planner import PlannerConfig
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle

    env = field_environment(field_name)
    rng_m, model = FIELDS[field_name]
    sensor = Sensor(range_m=rng_m, model=model)  # type: ignore[arg-type]
    vehicle = Vehicle(speed_mps=SPEED_MPS, model="multicopter")
    if family in VARIANTS:
        base, added = VARIANTS[family]
        spec = dict(planner_specs()[base])
        spec["extra"] = {**spec.get("extra", {}), **added}
    else:
        spec = dict(planner_specs()[CHAOTIC[family]])
    if extra:
        spec["extra"] = {**spec.get("extra", {}), **extra}
    spec["techniques"] = tuple(spec.get("techniques", ()))
    config = PlannerConfig(seed=seed, **spec)
    starts = fleet_starts_ne(env, count, config, [sensor], Deconfliction().separation_m)
    specs = [VehicleSpec(vehicle, sensor, s) for s in starts]
    stop = StopCondition(patrol=True, max_time_s=cap_s)
    windows: dict[str, Any] = {"lane_windows": lane_windows}
    if lane_window_exponent is not None:
        windows["lane_window_exponent"] = lane_window_exponent
    fp = FleetPlanner(env, specs, config, stop, strategy=strategy, **windows)
    return env, sensor, fp


def cap_s(field_name: str, window_s: float) -> float:
    """Simulated time a run may take: 20 x the perfect sweep of the field plus the window
    (a run whose first lap is not done by then is reported as not reaching 90 %)."""
    from uavchaos.bench.flight import field_environment
    from uavchaos.planning.baselines import lower_bound_s
    from uavchaos.planning.types import Sensor, Vehicle

    rng_m, model = FIELDS[field_name]
    env = field_environment(field_name)
    bound = lower_bound_s(env, Sensor(rng_m, model), Vehicle(speed_mps=SPEED_MPS), 0.9)  # type: ignore[arg-type]
    return 20.0 * bound + window_s


def _sweep_patrol(env: Any, vehicle: Any, sensor: Any, t_end_s: float) -> Iterator[Any]:
    """Boustrophedon sweeps of ``env`` one after another, each from where the last ended
    (the greedy nearest-lane order then runs the field back the other way)."""
    from uavchaos.errors import InvalidInputError
    from uavchaos.planning.baselines import BoustrophedonPlanner
    from uavchaos.planning.environment import Environment
    from uavchaos.planning.types import StopCondition

    t0, start = 0.0, env.start_ne
    while t0 < t_end_s:
        try:
            here = Environment(env.area, env.obstacles, start, name=env.name)
        except InvalidInputError:
            here = env
        bp = BoustrophedonPlanner(here, vehicle, sensor, StopCondition(None, t_end_s - t0))
        last = None
        for b in bp.blocks():
            if len(b):
                yield (b.t_s + t0, b.north_m, b.east_m, b.down_m)
                last = b
        if last is None or last.t_s[-1] <= 1e-9:
            return
        t0 += float(last.t_s[-1])
        start = (float(last.north_m[-1]), float(last.east_m[-1]))


def _walk_patrol(env: Any, vehicle: Any, sensor: Any, t_end_s: float, seed: int) -> Iterator[Any]:
    from uavchaos.planning.baselines import WalkPlanner
    from uavchaos.planning.types import StopCondition

    wp = WalkPlanner(env, vehicle, sensor, StopCondition(None, t_end_s), kind="random", seed=seed)
    for b in wp.blocks():
        if len(b):
            yield (b.t_s, b.north_m, b.east_m, b.down_m)


def merge_streams(streams: Sequence[Iterator[Any]]) -> Iterator[tuple[np.ndarray, ...]]:
    """Merge per-vehicle streams of (t_s, north_m, east_m, down_m) blocks into blocks of
    (t_s, vehicle, north_m, east_m, down_m) in time order (ties: lower vehicle), lazily:
    everything up to the earliest last-known time of the vehicles still flying."""
    pending: list[list[tuple[np.ndarray, ...]]] = [[] for _ in streams]
    done = [False] * len(streams)
    while True:
        for k, s in enumerate(streams):
            while not done[k] and not pending[k]:
                nxt = next(s, None)
                if nxt is None:
                    done[k] = True
                else:
                    pending[k].append(nxt)
        known = [math.inf if done[k] else float(p[-1][0][-1]) for k, p in enumerate(pending)]
        horizon = min(known)
        out: list[tuple[np.ndarray, ...]] = []
        for k, p in enumerate(pending):
            while p:
                t = p[0][0]
                n = int(np.searchsorted(t, horizon, side="right"))
                if n == t.size:
                    b = p.pop(0)
                    out.append((b[0], np.full(t.size, k), *b[1:]))
                    continue
                if n:
                    b = p[0]
                    out.append((b[0][:n], np.full(n, k), *(c[:n] for c in b[1:])))
                    p[0] = tuple(c[n:] for c in b)
                break
        if not out:
            return
        cols = [np.concatenate([o[i] for o in out]) for i in range(5)]
        order = np.lexsort((cols[1], cols[0]))
        yield tuple(c[order] for c in cols)
        if all(done) and not any(pending):
            return


def separation(
    tracks: Sequence[tuple[np.ndarray, ...]], dc: Any, parts: Sequence[Any], starts: Sequence[Any]
) -> tuple[int, float | None, bool]:
    """(violations, closest horizontal approach of two vehicles on one layer, start rule):
    every vehicle's planned position, linear in time, at every sample time of any vehicle
    and the midpoints (as tests/test_fleet_deconfliction.py)."""
    from shapely.geometry import Point

    if len(tracks) < 2:
        return 0, None, True
    t_all = np.unique(np.concatenate([tr[0] for tr in tracks]))
    grid = np.unique(np.concatenate([t_all, (t_all[:-1] + t_all[1:]) / 2]))
    pos = [tuple(np.interp(grid, tr[0], c) for c in tr[1:]) for tr in tracks]
    bad = 0
    closest = math.inf
    for k in range(len(tracks)):
        for j in range(k):
            horiz = np.hypot(pos[k][0] - pos[j][0], pos[k][1] - pos[j][1])
            vert = np.abs(pos[k][2] - pos[j][2])
            ok = horiz >= dc.separation_m - TOL_M
            if dc.policy == "layers":
                ok |= vert >= dc.vertical_separation_m - TOL_M
            bad += int(np.count_nonzero(~ok))
            same = vert < dc.vertical_separation_m - TOL_M
            if same.any():
                closest = min(closest, float(horiz[same].min()))
    rule = True
    for k, s in enumerate(starts):
        p = Point(s[1], s[0])
        for j, part in enumerate(parts):
            if j != k and p.distance(part) < dc.separation_m - TOL_M:
                rule = False
    return bad, (None if math.isinf(closest) else closest), rule


def run_one(job: tuple[str, str, int, int, float]) -> FleetRun:
    """One (field, planner, N, seed): patrol until the window after the first lap is
    scored (or the cap), with separation checked (runs in a worker). A window of 0: the
    first lap only (``--window-exponents``), no patrol scores."""
    from uavchaos.planning.fleet import vehicle_seed
    from uavchaos.planning.patrol import PatrolScorer

    field_name, planner, count, seed, window_s = job
    wall = time.perf_counter()
    cap = cap_s(field_name, window_s)
    parsed = parse_planner(planner)
    # the baselines fly the partition strategy's parts, starts and layers
    family, strategy, windows = parsed or (PRIMARY, "partition", "scaled")
    exponent = row_exponent(planner) if parsed is not None else None
    env, sensor, fp = _setup(
        field_name, count, seed, strategy, cap, family, windows, lane_window_exponent=exponent
    )
    first_lap_only = window_s == 0
    scorer = PatrolScorer(
        env, [s.sensor for s in fp.vehicles],
        {"taus_s": TAUS_S, "first_lap_coverage": 0.9, "window_s": window_s or 1.0},
    )  # fmt: skip
    blocks: Iterable[tuple[np.ndarray, ...]]
    if parsed is not None:
        blocks = ((b.t_s, b.vehicle, b.north_m, b.east_m, b.down_m) for b in fp.blocks())
        parts = list(fp.parts)
    else:  # the partition strategy's parts, starts and layers
        streams = []
        for k in range(fp.size):
            part_env = fp.planners[k].env
            flown = fp.vehicles_flown[k]
            if planner == "sweeps":
                streams.append(_sweep_patrol(part_env, flown, sensor, cap))
            else:
                streams.append(_walk_patrol(part_env, flown, sensor, cap, vehicle_seed(seed, k)))
        blocks = merge_streams(streams)
        parts = list(fp.parts)
    cols: list[list[np.ndarray]] = [[] for _ in range(5)]
    samples = 0
    for b in blocks:
        t, veh, n, e, d = b
        taken = scorer.feed(t, n, e, veh)
        for c, arr in zip(cols, (t, veh, n, e, d), strict=True):
            c.append(arr[:taken])
        samples += taken
        if scorer.complete or (first_lap_only and scorer.first_lap_s is not None):
            break
    t, veh, n, e, d = (np.concatenate(c) for c in cols)
    tracks = [tuple(c[veh == k] for c in (t, n, e, d)) for k in range(fp.size)]
    bad, closest, rule = separation(
        tracks, fp.deconfliction, parts, [s.start_ne for s in fp.vehicles]
    )
    return FleetRun(
        field_name, planner, count, seed, scorer.first_lap_s, scorer.scores().as_dict(), bad,
        closest, rule, samples, float(t[-1]) if t.size else 0.0, time.perf_counter() - wall,
        None if fp.partition is None else bool(fp.partition.partition.converged),
        {} if exponent is None else {"lane_window_exponent": exponent},
    )  # fmt: skip


# ------------------------------------------------------------------------ diagnosis
def diagnose_run(
    field_name: str, planner: str, count: int, seed: int, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Where one chaotic fleet run's time goes, per vehicle (``--diagnose``): its part's
    free area and planner window; how long it flies before it covers (climb: the plan
    starts at its layer; the start is in its part); its first chaotic flow phase (until
    the zoning criterion first hands over to the technique's legs) and the part coverage
    then; its own time to 90 % of its part (or its part's coverage when the fleet's lap
    ends: a patrol clears every grid at the fleet's 90 %); the time it flies below half
    its speed (turns and stops) before that and the median stretch it flies at half its
    speed or more (between two slowdowns). Flown for the first lap."""
    import shapely

    parsed = parse_planner(planner)
    if parsed is None:
        raise ValueError(f"{planner!r} is not a chaotic row")
    family, strategy, windows = parsed
    env, sensor, fp = _setup(
        field_name, count, seed, strategy, None, family, windows, extra, row_exponent(planner)
    )
    phases: list[list[tuple[str, float]]] = [[] for _ in range(fp.size)]
    for lane in fp.lanes:

        def wrap(blocks: Iterator[Any], k: int = lane.k) -> Iterator[Any]:
            for b in blocks:
                if len(b):
                    phases[k].append((b.phase, float(b.t_s[-1])))
                yield b

        lane.blocks = wrap(lane.blocks)
    t90: list[float | None] = [None] * fp.size
    slow = [0.0] * fp.size
    last_t = [0.0] * fp.size
    first_cover = [math.inf] * fp.size
    part_cov = [0.0] * fp.size
    stretches: list[list[float]] = [[] for _ in range(fp.size)]  # flown at >= half speed
    run_m = [0.0] * fp.size
    last_ne: list[tuple[float, float] | None] = [None] * fp.size
    combined = None
    for b in fp.blocks():  # the first lap: the fleet's 90 %, then the grids are cleared
        hit = np.flatnonzero(b.coverage >= 0.9)
        if hit.size:
            combined = float(b.t_s[hit[0]])
        for k in range(fp.size):
            mine = b.vehicle == k
            if not mine.any() or t90[k] is not None:
                continue
            t, cov = b.t_s[mine], b.part_coverage[mine]
            dt = np.diff(np.concatenate(([last_t[k]], t)))
            hit = np.flatnonzero(cov >= 0.9)
            upto = hit[0] + 1 if hit.size else t.size
            if b.vn_mps is not None:
                speed = np.hypot(b.vn_mps[mine], b.ve_mps[mine])  # type: ignore[index]
                half = 0.5 * fp.vehicles_flown[k].speed_mps
                slow[k] += float(dt[:upto][speed[:upto] < half].sum())
                n_m, e_m = b.north_m[mine][:upto], b.east_m[mine][:upto]
                prev = last_ne[k] or (float(n_m[0]), float(e_m[0]))
                step = np.hypot(np.diff(np.concatenate(([prev[0]], n_m))),
                                np.diff(np.concatenate(([prev[1]], e_m))))  # fmt: skip
                for fast, d_m in zip(speed[:upto] >= half, step, strict=True):
                    if fast:
                        run_m[k] += float(d_m)
                    elif run_m[k] > 0:
                        stretches[k].append(run_m[k])
                        run_m[k] = 0.0
                last_ne[k] = (float(n_m[-1]), float(e_m[-1]))
            if np.isinf(first_cover[k]):
                moved = np.flatnonzero(cov > cov[0] + 1e-12)
                if moved.size:
                    first_cover[k] = float(t[moved[0]])
            if hit.size:
                t90[k] = float(t[hit[0]])
            part_cov[k] = float(cov[upto - 1])
            last_t[k] = float(t[-1])
        if fp.lap > 0 or combined is not None and all(x is not None for x in t90):
            break
    area = float(env.free_geometry.area)
    rows = []
    for k, lane in enumerate(fp.lanes):
        flow_end = next((t for ph, t in phases[k] if ph not in ("flow", "approach")), None)
        flow_t = 0.0
        for ph, t in phases[k]:
            if ph not in ("flow", "approach"):
                break
            flow_t = t
        start = fp.vehicles[k].start_ne
        rows.append({
            "vehicle": k,
            "part_m2": float(lane.planner.env.free_geometry.area),
            "share": float(lane.planner.env.free_geometry.area) / area,
            "block_steps": int(lane.planner.config.block_steps),
            "start_in_part": bool(shapely.covers(fp.parts[k], shapely.Point(start[1], start[0]))),
            "first_cover_s": first_cover[k],
            # None: the flow lasted the whole lap
            "flow_s": flow_t if flow_end is not None else None,
            "t90_part_s": t90[k],
            "part_coverage": part_cov[k],
            "slow_s": slow[k],
            "stretch_m": float(np.median(stretches[k])) if stretches[k] else math.nan,
        })  # fmt: skip
    return {"t90_s": combined, "vehicles": rows}


def diagnose(
    cases: Sequence[tuple[str, int]], names: Sequence[str], seeds: int,
    extra: dict[str, Any] | None = None,
) -> str:  # fmt: skip
    """The ``--diagnose`` report (markdown): per case and row, every vehicle of seed 1,
    then the combined time to 90 % and the medians over seeds 1..``seeds``."""
    out = []
    for field_name, count in cases:
        for name in names:
            runs = [diagnose_run(field_name, name, count, s, extra) for s in range(1, seeds + 1)]
            rows = []
            for v in runs[0]["vehicles"]:
                t90 = v["t90_part_s"]
                rows.append([v["vehicle"], f"{v['part_m2']:,.0f}", f"{v['share']:.3f}",
                             v["block_steps"], "yes" if v["start_in_part"] else "no",
                             f"{v['first_cover_s']:.1f}",
                             "whole lap" if v["flow_s"] is None else f"{v['flow_s']:.0f}",
                             f"{v['part_coverage']:.2f} at the lap" if t90 is None
                             else f"{t90:.0f}",
                             f"{v['slow_s']:.0f}", f"{v['stretch_m']:.0f}"])  # fmt: skip
            t90s = [r["t90_s"] for r in runs]
            own = [[v["t90_part_s"] or math.inf for v in r["vehicles"]] for r in runs]
            short = [sum(v["t90_part_s"] is None for v in r["vehicles"]) for r in runs]
            low = [min(v["part_coverage"] for v in r["vehicles"]) for r in runs]
            flows = [[r["t90_s"] if v["flow_s"] is None else v["flow_s"] for v in r["vehicles"]]
                     for r in runs]  # fmt: skip
            slows = [[v["slow_s"] for v in r["vehicles"]] for r in runs]
            legs = [[v["stretch_m"] for v in r["vehicles"]] for r in runs]
            out += [
                f"### {field_name}, N = {count}, {name}"
                + "".join(f" + {k}={v}" for k, v in (extra or {}).items()),
                "",
                md_table(
                    [
                        "vehicle",
                        "part free m^2",
                        "share",
                        "window (samples)",
                        "start in part",
                        "first new cell (s)",
                        "first flow phase (s)",
                        "own 90 % (s)",
                        "below half speed before (s)",
                    ],
                    rows,
                ),  # fmt: skip
                "",
                f"Seed 1: combined time to 90 % {t90s[0] or math.inf:,.0f} s. Seeds "
                f"1..{seeds}: combined {_fmt(_q(t90s))} s; per run, the vehicles' median "
                f"first flow phase {_fmt(_q([float(np.median(f)) for f in flows]))} s (a flow "
                "lasting the whole lap counted as the lap), the "
                f"fastest part's own 90 % {_fmt(_q([min(o) for o in own]))} s, parts short of "
                f"90 % at the lap {_fmt(_q(short))} (the lowest at "
                f"{_fmt(_q(low, False), 2)}), median time below half speed "
                f"{_fmt(_q([float(np.median(x)) for x in slows]))} s, median stretch flown at "
                f"half speed or more {_fmt(_q([float(np.nanmedian(x)) for x in legs]))} m.",
                "",
            ]
    return "\n".join(out)


# --------------------------------------------------------------------------- report
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=int, default=5, help="named seeds 1..N")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--fields", default=",".join(FIELDS), help="comma list of " + ", ".join(FIELDS))
    p.add_argument("--vehicles", default=",".join(map(str, VEHICLES)), help="comma list of N")
    p.add_argument("--planners", default="all", help="comma list of planner names, or all")
    p.add_argument("--window", type=float, default=WINDOW_S, help="scored window after the "
                   "first lap, s")  # fmt: skip
    p.add_argument("--cache", default="out/bench_cache/fleet.pkl", help="'' to disable")
    p.add_argument("--no-run", action="store_true", help="report from the cache only")
    p.add_argument("--out", default=None, help="report file (default docs/results/fleet.md; "
                   "with --window-exponents docs/results/fleet_windows.md)")  # fmt: skip
    p.add_argument("--extra", action="append", default=[], metavar="KEY=VALUE",
                   help="with --diagnose: a technique option added to every chaotic row's "
                   "planner (repeatable), e.g. ray_candidates=256")  # fmt: skip
    p.add_argument("--diagnose", default="", metavar="FIELD:N,...",
                   help="print where the chaotic rows' time goes, per vehicle, for these "
                   "(field, N) cases (seeds 1..--seeds; rows: --planners, default rays "
                   "partition and rays partition, fixed windows) instead of the bench")  # fmt: skip
    p.add_argument("--window-exponents", default="", metavar="P,...",
                   help="instead of the bench: the rays partition's first laps with each "
                   "lane_window_exponent P (default list: "
                   + ",".join(f"{e:g}" for e in EXPONENTS) + " with 'default'), the goal per "
                   "exponent and the bench's choice of the default (docs/results/"
                   "fleet_windows.md)")  # fmt: skip


def _key(job: tuple[str, str, int, int, float]) -> str:
    return f"{job[0]}|{job[1]}|{job[2]}|{job[3]}|{job[4]:g}"


def _migrate(done: dict[str, FleetRun]) -> None:
    """Cached runs of earlier reports under the keys they are flown as now
    (:func:`flown_job`): renamed rows (:data:`_RENAMED`), and scaled partition rows at
    N > 1 cached before the window exponent was an option, which flew
    :data:`EARLIER_EXPONENT`."""
    for key in list(done):
        f_, p_, n_, seed_, window_ = key.split("|")
        name = _RENAMED.get(p_, p_)
        parsed = parse_planner(name)
        if (parsed is not None and int(n_) > 1 and parsed[1] != "shared"
                and parsed[2] == "scaled" and _EXPONENT.search(name) is None):  # fmt: skip
            name = exponent_row(EARLIER_EXPONENT, parsed[1], parsed[0])
        job = flown_job((f_, name, int(n_), int(seed_), float(window_)))
        new = _key(job)
        if new != key and new not in done:
            run = done.pop(key)
            run.planner = job[1]
            done[new] = run


def run_jobs(
    jobs: Sequence[tuple[str, str, int, int, float]],
    workers: int,
    cache: Path | None,
    no_run: bool = False,
) -> dict[str, FleetRun]:
    """The runs of ``jobs`` (keyed by :func:`_key`, each with its row's name), flown or
    from ``cache``: jobs that fly the same fleet (:func:`flown_job`) are one run, the
    second and later marked ``copy_of`` (so a report counts each run once)."""
    done: dict[str, FleetRun] = {}
    if cache is not None and cache.exists():
        with open(cache, "rb") as fh:
            done = pickle.load(fh)
        _migrate(done)
    flown = {_key(j): flown_job(j) for j in jobs}
    todo = list({_key(t): t for t in flown.values() if _key(t) not in done}.values())
    # the longest first (more vehicles, larger field), so the workers end together
    todo.sort(key=lambda j: (-j[2], j[0] != "field-500m"))
    if todo and not no_run:
        print(f"fleet bench: {len(todo)} runs to do, {len(flown) - len(todo)} cached", flush=True)
        ex = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
        mapped = ex.map(run_one, todo) if ex is not None else map(run_one, todo)
        try:
            for k, (job, res) in enumerate(zip(todo, mapped, strict=True)):
                done[_key(job)] = res
                if cache is not None:
                    cache.parent.mkdir(parents=True, exist_ok=True)
                    with open(cache, "wb") as fh:
                        pickle.dump(done, fh)
                lap = "-" if res.first_lap_s is None else f"{res.first_lap_s:,.0f} s"
                print(f"  {k + 1}/{len(todo)} {_key(job)}: t90 {lap}, {res.violations} "
                      f"violations, {res.wall_s:.0f} s wall", flush=True)  # fmt: skip
        finally:
            if ex is not None:
                ex.shutdown()
    out: dict[str, FleetRun] = {}
    given: set[str] = set()
    for j in jobs:
        key, run_key = _key(j), _key(flown[_key(j)])
        if run_key not in done or key in out:
            continue
        run = done[run_key]
        extra = dict(run.extra)
        if run_key in given:
            extra["copy_of"] = run_key
        given.add(run_key)
        out[key] = dataclasses.replace(run, planner=j[1], extra=extra)
    return out


def _q(vals: Sequence[float | None], inf_missing: bool = True) -> tuple[float, float, float]:
    """Median and IQR (a missing value: infinitely slow / absent)."""
    arr = (
        [math.inf if v is None else float(v) for v in vals]
        if inf_missing
        else [float(v) for v in vals if v is not None]
    )
    if not arr:
        return (math.nan, math.nan, math.nan)
    q = np.percentile(np.array(arr), [25, 50, 75], method="lower")
    return float(q[1]), float(q[0]), float(q[2])


def _fmt(m: tuple[float, float, float], digits: int = 0) -> str:
    if math.isnan(m[0]):
        return "-"
    if not math.isfinite(m[0]):
        return "not reached"

    def f(x: float) -> str:
        return "inf" if not math.isfinite(x) else f"{x:,.{digits}f}"

    return f"{f(m[0])} [{f(m[1])}, {f(m[2])}]"


def _runs(results: dict[str, FleetRun], f: str, name: str, n: int) -> list[FleetRun]:
    """The runs of one (field, row, N) cell of a report."""
    return [r for r in results.values() if (r.field_name, r.planner, r.vehicles) == (f, name, n)]


def _median(results: dict[str, FleetRun], f: str, name: str, n: int, get: Any) -> float:
    """The median of ``get`` over that cell's runs where it is not None (nan if none)."""
    vals = [v for v in (get(r) for r in _runs(results, f, name, n)) if v is not None]
    return float(np.median(vals)) if vals else math.nan


def _get(r: FleetRun, *path: str) -> float | None:
    cur: Any = r.scores
    for p in path:
        cur = cur.get(p) if isinstance(cur, dict) else None
    return None if cur is None else float(cur)


def report(
    results: dict[str, FleetRun], seeds: int, fields: Sequence[str], counts: Sequence[int],
    names: Sequence[str], window_s: float, elapsed_s: float,
) -> str:  # fmt: skip
    runs = functools.partial(_runs, results)

    chaotic = primary_names(names)
    every_chaotic = [p for p in names if parse_planner(p) is not None]
    # time to 90 %
    rows = []
    goal_rows = []
    better: dict[str, int] = {p: 0 for p in chaotic}
    tally: dict[str, list[int]] = {p: [0, 0] for p in names}  # goal met, cases (N > 1)
    missed: list[str] = []  # the judged rows' misses
    for f in fields:
        for name in names:
            t1 = _q([r.first_lap_s for r in runs(f, name, 1)])[0] if 1 in counts else math.nan
            for n in counts:
                rs = runs(f, name, n)
                if not rs:
                    continue
                m = _q([r.first_lap_s for r in rs])
                bound = GOAL_FACTOR * t1 / n if math.isfinite(t1) else math.nan
                met = "-" if math.isnan(bound) or n == 1 else (
                    "met" if m[0] <= bound else "not met")  # fmt: skip
                if met != "-":
                    tally[name][0] += met == "met"
                    tally[name][1] += 1
                    if met == "not met" and name in chaotic:
                        over = 100 * (m[0] / bound - 1)
                        missed.append(f"{name} {f} N={n}: {_fmt(m).split(' [')[0]} s "
                                      f"against {bound:,.0f} s (+{over:.0f} %)")  # fmt: skip
                speedup = t1 / m[0] if math.isfinite(m[0]) and math.isfinite(t1) else math.nan
                rows.append([f, name, n, _fmt(m), f"{speedup:.2f}" if speedup == speedup else "-",
                             "-" if n == 1 or math.isnan(bound) else f"{bound:,.0f}", met,
                             sum(r.violations for r in rs)])  # fmt: skip
        for n in (c for c in counts if c > 1):
            meds = {p: _q([r.first_lap_s for r in runs(f, p, n)])[0] for p in chaotic}
            meds = {p: v for p, v in meds.items() if not math.isnan(v)}
            if meds:
                best = min(meds, key=lambda p: meds[p])
                better[best] += 1
                goal_rows.append(f"{f} N={n}: {best.removeprefix(f'{PRIMARY} ')}")
    header_t = ["field", "planner", "N", "time to 90 % (s) median [IQR]", "T(1) / T(N)",
                f"goal {GOAL_FACTOR:g} T(1)/N (s)", "goal", "separation violations"]  # fmt: skip
    # patrol scores
    prow = []
    for f in fields:
        for n in counts:
            for name in names:
                rs = runs(f, name, n)
                if not rs:
                    continue
                cells = [f, n, name,
                         _fmt(_q([_get(r, "idleness", "avg_idleness_s") for r in rs], False)),
                         _fmt(_q([_get(r, "idleness", "worst_idleness_s") for r in rs], False)),
                         _fmt(_q([_get(r, "patrolling_sim", "worst_avg_idleness_s") for r in rs],
                                 False))]  # fmt: skip
                for tau in TAUS_S:
                    k = f"{tau:g}"
                    mean = _q([_get(r, "detection", k, "mean") for r in rs], False)
                    obs = _q([_get(r, "detection", k, "observing") for r in rs], False)
                    cells.append(f"{_fmt(mean, 3)} / {_fmt(obs, 3)}")
                prow.append(cells)
    header_p = ["field", "N", "planner", "avg idleness (s)", "worst idleness (s)",
                "worst_avg_idleness (s)",
                *(f"P_D({tau:g} s) mean / observing" for tau in TAUS_S)]  # fmt: skip
    # the claim: chaotic fleet vs sweeps on the observing intruder's P_D for short tau
    claim = []
    short = f"{TAUS_S[0]:g}"
    wins = total = 0
    claim_tally: dict[str, list[int]] = {p: [0, 0] for p in every_chaotic}
    for f in fields:
        for n in counts:
            sw = _q([_get(r, "detection", short, "observing") for r in runs(f, "sweeps", n)], False)
            for p in every_chaotic:
                ch = _q([_get(r, "detection", short, "observing") for r in runs(f, p, n)], False)
                if math.isnan(sw[0]) or math.isnan(ch[0]):
                    continue
                claim_tally[p][0] += ch[0] > sw[0]
                claim_tally[p][1] += 1
                if p in chaotic:
                    total += 1
                    wins += ch[0] > sw[0]
                claim.append([f, n, p, f"{ch[0]:.3f}", f"{sw[0]:.3f}",
                              "yes" if ch[0] > sw[0] else "no"])  # fmt: skip
    # a fixed-window row at N = 1 is its scaled row's run (run_jobs): counted once
    all_runs = [r for r in results.values() if "copy_of" not in r.extra]
    violations = sum(r.violations for r in all_runs)
    rule_ok = all(r.start_rule_ok for r in all_runs)
    closest = [r.min_horizontal_m for r in all_runs if r.min_horizontal_m is not None]
    default = max(better, key=lambda p: better[p]) if better else None
    cmd = (f"uavchaos bench fleet --seeds {seeds} --fields {','.join(fields)} --vehicles "
           f"{','.join(map(str, counts))} --window {window_s:g}")  # fmt: skip
    lines = [
        "# Fleet coverage and patrol scores",
        "",
        f"Machine: {machine_line()}. Command: `{cmd}` (the runs took "
        f"{sum(r.wall_s for r in all_runs) / 60:.0f} worker-minutes, niced, on a machine "
        f"shared with other work; this report {elapsed_s:.0f} s). Seeds 1..{seeds}: medians "
        "and inter-quartile ranges [25 %, 75 %]; a run that does not reach 90 % counts as "
        "infinitely slow.",
        "",
        f"N identical multicopters at {SPEED_MPS:g} m/s (PX4's MPC_ACC_HOR 3 m/s^2, "
        f"MPC_JERK_AUTO 4 m/s^3), starts spread along the inset boundary (`plan --vehicles`), "
        "altitude layers 5 m apart (the default deconfliction). Chaotic planner of the "
        f"*{PRIMARY}* rows (the goal, the claim and the default strategy are judged on them): "
        f"*{CHAOTIC[PRIMARY]}* of `bench flight`, its fastest chaotic planner at drone speed "
        "(Arnold flow, straight legs along the best of 64 chaotic headings), one per vehicle, "
        "for every registered fleet strategy ("
        + ", ".join(f"`{s}`" for s in (strategy_of(p) for p in chaotic))
        + "); each vehicle's planner window scaled to its part (`lane_windows='scaled'`: "
        f"`block_steps x (part area / free area) ^ {default_exponent():g}`, "
        "`lane_window_exponent`, the choice of `bench fleet --window-exponents`, "
        "[fleet_windows.md](fleet_windows.md); docs/fleet.md). For the reader: "
        + (
            f"*{exponent_row(EARLIER_EXPONENT)}*, the same with the earlier exponent "
            f"{EARLIER_EXPONENT:g} (the window the same multiple of the part's linear size); "
            if default_exponent() != EARLIER_EXPONENT
            else ""
        )
        + "*"
        + f"{PRIMARY} partition{FIXED}"
        + "*, the same "
        "with every vehicle's window fixed (the fleet before the scaling), and *chase*, the "
        f"earlier report's planner *{CHAOTIC['chase']}* (frontier chase, fixed windows; "
        "its field-500m rows flown again with the zoning criterion's footprint count). "
        "Baselines on the partition strategy's DARP parts, "
        "starts and layers: *sweeps*, "
        "one boustrophedon sweep per part, repeated from where the last ended; *random walks*, "
        "one per part (new uniform heading every 2 s). Fields: "
        + ", ".join(
            f"{k} (sensor {r:g} m, {m} coverage)" for k, (r, m) in FIELDS.items() if k in fields
        )  # fmt: skip
        + ".",
        "",
        "Every run is an endless patrol scored by `uavchaos.planning.patrol.PatrolScorer` "
        "(docs/patrol.md): *time to 90 %* is its first lap (90 % of the free cells seen by "
        f"the fleet); idleness and P_D are scored over the {window_s:g} s after it.",
        "",
        "## Separation",
        "",
        f"Separation violations over every run (planned positions of every pair at every "
        f"sample time and midpoint, {len(all_runs)} runs): **{violations}**; start rule "
        f"(every start {'' if rule_ok else 'NOT '}at least the separation from every other "
        "vehicle's region) held in "
        f"{'every' if rule_ok else 'not every'} run. "
        + (
            f"Two vehicles on one layer came no closer than {min(closest):.2f} m."
            if closest
            else "No two vehicles ever shared a layer."
        ),  # fmt: skip
        "",
        "## Time to 90 %",
        "",
        f"Goal (issue 12): T(N) <= {GOAL_FACTOR:g} x T(1) / N, per field and N.",
        "",
        md_table(header_t, rows),
        "",
        "Goal met (median T(N) against its own T(1), N > 1): "
        + "; ".join(f"{p} {m} of {c}" for p, (m, c) in tally.items() if c)
        + ".",
        "",
    ]
    if default is not None and sum(better.values()):
        lines += [
            "Faster chaotic strategy (median time to 90 %) per field and N > 1: "
            + "; ".join(goal_rows)
            + f". **{default.removeprefix(f'{PRIMARY} ')}** is faster in {better[default]} of "
            f"{sum(better.values())} cases.",
            "",
        ]
    choice = None
    if len(chaotic) > 1:
        more, choice = strategy_choice(results, fields, counts, chaotic, tally)
        lines += more
    lines += [
        "## Idleness and detection probability",
        "",
        "*avg idleness*: the time since a sensor last saw a cell, averaged over cells and the "
        "window; *worst idleness*: its largest value; *worst_avg_idleness*: patrolling_sim's "
        "worst per-cell mean visit interval. P_D(tau): *mean*, a random intruder (cell and "
        "start uniform); *observing*, an intruder who starts as a vehicle leaves the cell. "
        "Medians [IQR] over seeds.",
        "",
        md_table(header_p, prow),
        "",
        f"### Claim: the chaotic fleet beats the sweeps on the observing intruder's P_D({short} s)",
        "",
        f"Holds in **{wins} of {total}** (field, N, strategy) cases for the {PRIMARY} rows "
        "(medians over seeds); per row: "
        + "; ".join(f"{p} {w} of {c}" for p, (w, c) in claim_tally.items() if c)
        + ".",
        "",
        md_table(
            ["field", "N", "planner", f"observing P_D({short} s)", "sweeps", "higher"], claim
        ),  # fmt: skip
        "",
    ]
    summary = [
        "## Summary",
        "",
        f"- Separation: **{violations}** violations over {len(all_runs)} runs.",
        f"- Goal T(N) <= {GOAL_FACTOR:g} T(1)/N (median, N > 1): "
        + "; ".join(f"{p} met in {m} of {c}" for p, (m, c) in tally.items() if c)
        + ".",
        f"- Claim (chaotic fleet above the sweeps on the observing intruder's P_D({short} s)): "
        f"holds in {wins} of {total} (field, N, strategy) cases for the {PRIMARY} rows.",
    ]
    if missed:
        summary.append(
            f"- Goal missed by the {PRIMARY} rows in: " + "; ".join(missed) + ". Why: docs/"
            'fleet.md "Where the fleet\'s time goes" and "Where issue 12 stands".'
        )
    if choice is not None:
        from uavchaos.planning.options import FleetOptions, defaults

        shipped = defaults(FleetOptions)["strategy"]
        picked = strategy_of(choice)
        summary.append(
            f"- Default strategy by the bench: **{picked}** (meets the goal in more cases, then "
            'the four-figure vote; see "Choosing the default strategy"). The library\'s default '
            f"(`FleetOptions.strategy`) is **{shipped}**"
            + ("." if picked == shipped else
               ': not changed with this report (docs/fleet.md, "Where issue 12 stands").')
        )  # fmt: skip
    at = lines.index("## Separation")
    lines[at:at] = [*summary, ""]
    return "\n".join(lines)


def strategy_choice(
    results: dict[str, FleetRun], fields: Sequence[str], counts: Sequence[int],
    chaotic: Sequence[str], goal_tally: dict[str, list[int]] | None = None,
) -> tuple[list[str], str]:  # fmt: skip
    """The strategies side by side (N > 1): which is better on each figure, counted; and
    the default: the strategy meeting the issue's goal T(N) <= 1.25 T(1)/N in more cases
    (``goal_tally``: planner -> (met, cases)), then, on a tie, the one better in most
    cases over all four figures (docs/fleet.md, "Choosing the default strategy")."""
    short = f"{TAUS_S[0]:g}"
    figs = {  # name -> (getter, larger is better)
        "time to 90 % (s)": (lambda r: r.first_lap_s, False),
        "avg idleness (s)": (lambda r: _get(r, "idleness", "avg_idleness_s"), False),
        f"P_D({short} s) mean": (lambda r: _get(r, "detection", short, "mean"), True),
        f"P_D({short} s) observing": (lambda r: _get(r, "detection", short, "observing"), True),
    }
    wins = {(fig, p): 0 for fig in figs for p in chaotic}
    rows = []
    for f in fields:
        for n in (c for c in counts if c > 1):
            row: list[object] = [f, n]
            for fig, (get, larger) in figs.items():
                meds = {}
                for p in chaotic:
                    vals = [get(r) for r in _runs(results, f, p, n)]
                    meds[p] = _q(vals, inf_missing=fig.startswith("time"))[0]
                ok = {p: v for p, v in meds.items() if not math.isnan(v)}
                if not ok:
                    row.append("-")
                    continue
                best = (max if larger else min)(ok, key=lambda p: ok[p])
                wins[(fig, best)] += 1
                digits = 3 if fig.startswith("P_D") else 0
                row.append(" / ".join(_fmt((meds[p],) * 3, digits).split(" [")[0]
                                      for p in chaotic))  # fmt: skip
            rows.append(row)
    names = " / ".join(strategy_of(p) for p in chaotic)
    summary = "; ".join(
        f"{fig}: " + ", ".join(f"{p.removeprefix(f'{PRIMARY} ')} {wins[(fig, p)]}" for p in chaotic)
        for fig in figs
    )
    total = {p: sum(wins[(fig, p)] for fig in figs) for p in chaotic}
    met = {p: (goal_tally or {}).get(p, [0, 0])[0] for p in chaotic}
    choice = max(chaotic, key=lambda p: (met[p], total[p]))
    short_name = {p: p.removeprefix(f"{PRIMARY} ") for p in chaotic}
    return [
        "## Choosing the default strategy",
        "",
        "Rule: the default is the strategy that meets the issue's goal "
        f"(T(N) <= {GOAL_FACTOR:g} T(1)/N) in more (field, N) cases; on a tie, the one better "
        "in more cases summed over the four figures below (docs/fleet.md says why the goal "
        "comes first).",
        "",
        "Goal met: " + ", ".join(f"{short_name[p]} {met[p]}" for p in chaotic) + ". "
        f"Medians per field and N > 1, {names}. Cases each strategy is better in: {summary}. "
        "Summed over the four figures: "
        + ", ".join(f"{short_name[p]} {total[p]}" for p in chaotic)
        + f". The bench's choice for the default is **{short_name[choice]}**.",
        "",
        md_table(["field", "N", *figs], rows),
        "",
    ], choice


def figures(results: dict[str, FleetRun], fields: Sequence[str], counts: Sequence[int],
            names: Sequence[str], fig_dir: Path) -> list[tuple[str, str]]:  # fmt: skip
    """Time to 90 % against N per field (with the goal line), and P_D(tau) per planner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir.mkdir(parents=True, exist_ok=True)
    out = []

    med = functools.partial(_median, results)

    fig, axes = plt.subplots(1, len(fields), figsize=(4.5 * len(fields), 4), squeeze=False)
    for ax, f in zip(axes[0], fields, strict=True):
        judged = primary_names(names)
        for name in names:
            ys = [med(f, name, n, lambda r: r.first_lap_s) for n in counts]
            side = parse_planner(name) is not None and name not in judged  # for the reader
            ax.plot(counts, ys, "--" if side else "-", marker="o", label=name,
                    alpha=0.6 if side else 1.0)  # fmt: skip
        for name in judged:
            if 1 in counts:
                t1 = med(f, name, 1, lambda r: r.first_lap_s)
                ax.plot(counts, [GOAL_FACTOR * t1 / n for n in counts], ":", color="0.5")
                break
        ax.set_title(f"{f} (dotted: {GOAL_FACTOR:g} T(1)/N)", fontsize=9)
        ax.set_xlabel("vehicles N")
        ax.set_ylabel("time to 90 % (s)")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    p = fig_dir / "fleet_t90.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    out.append((f"figures/{p.name}", "time to 90 % against the number of vehicles"))
    n_show = max(counts)
    fig, axes = plt.subplots(1, len(fields), figsize=(4.5 * len(fields), 4), squeeze=False)
    for ax, f in zip(axes[0], fields, strict=True):
        shown = [n for n in names if parse_planner(n) is None or n in primary_names(names)]
        for colour, name in enumerate(shown):
            for kind, style in (("mean", "-"), ("observing", "--")):
                ys = [med(f, name, n_show,
                          lambda r, k=f"{tau:g}", kind=kind: _get(r, "detection", k, kind))
                      for tau in TAUS_S]  # fmt: skip
                ax.plot(TAUS_S, ys, style, marker="o", color=f"C{colour}",
                        label=f"{name} ({kind})")  # fmt: skip
        ax.set_title(f"{f}, N = {n_show}", fontsize=9)
        ax.set_xlabel("attack duration tau (s)")
        ax.set_ylabel("P_D")
        ax.set_xscale("log")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    p = fig_dir / "fleet_pd.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    out.append((f"figures/{p.name}", f"P_D against tau, N = {n_show}"))
    return out


def frontier(results: dict[str, FleetRun], fields: Sequence[str], counts: Sequence[int],
             names: Sequence[str], fig_dir: Path) -> str:  # fmt: skip
    """Issue 14's frontier for fleets: time to 90 % (over the sweeps' at the same field and
    N) against the observing intruder's P_D(60 s), per (field, N, row), with its figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    tau = f"{TAUS_S[0]:g}"

    med = functools.partial(_median, results)

    # the rows kept for the reader (fixed windows, an earlier window exponent) left out
    shown = [n for n in names if FIXED not in n and _EXPONENT.search(n) is None]
    rows, points = [], []
    for f in fields:
        for n in counts:
            sweep = med(f, "sweeps", n, lambda r: r.first_lap_s)
            for name in shown:
                t90 = med(f, name, n, lambda r: r.first_lap_s)
                pd = med(f, name, n, lambda r: _get(r, "detection", tau, "observing"))
                if math.isnan(pd):
                    continue
                x = t90 / sweep if math.isfinite(t90) and sweep > 0 else math.nan
                points.append((f, n, name, x, pd))
                rows.append([f, n, name, "-" if math.isnan(t90) else f"{t90:,.0f}",
                             "not reached" if math.isnan(x) else f"{x:.2f}",
                             f"{pd:.3f}"])  # fmt: skip
    if not rows:
        return ""
    fig, axes = plt.subplots(1, len(fields), figsize=(4.5 * len(fields), 4), squeeze=False)
    markers = "osD^v<>p*hX"
    for ax, f in zip(axes[0], fields, strict=True):
        for colour, name in enumerate(shown):
            for i, n in enumerate(counts):
                pts = [(x, y) for ff, nn, nm, x, y in points
                       if (ff, nn, nm) == (f, n, name) and math.isfinite(x)]  # fmt: skip
                if pts:
                    ax.plot(*zip(*pts, strict=True), markers[i % len(markers)],
                            color=f"C{colour}", label=f"{name}, N={n}")  # fmt: skip
        ax.set_title(f"{f}", fontsize=9)
        ax.set_xlabel("time to 90 % / sweeps' (same N)")
        ax.set_ylabel(f"observing P_D({tau} s)")
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if v in (2, 3, 5) else ""))
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=5, ncol=2)
    fig.tight_layout()
    fig_dir.mkdir(parents=True, exist_ok=True)
    p = fig_dir / "fleet_frontier.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return (
        "\n## The frontier for fleets: speed against the observing intruder\n\n"
        "Issue 14's frontier (docs/unpredictability.md) for the fleet rows above: each "
        f"row's median time to 90 % over the sweeps' at the same field and N (left: faster), "
        f"against the median P_D({tau} s) of the observing intruder, who starts right after "
        "a vehicle leaves the cell (up: harder to attack unseen). Rows with fixed windows "
        "are left out (they are the same planners, slower). Same runs as the tables above.\n\n"
        + md_table(
            ["field", "N", "row", "time to 90 % (s)", "x sweeps' time", f"observing P_D({tau} s)"],
            rows,
        )  # fmt: skip
        + f"\n\n![time to 90 % against the observing P_D({tau} s)](figures/{p.name})\n"
    )


# --------------------------------------------------------------- window exponents
def exponent_choice(
    results: dict[str, FleetRun], fields: Sequence[str], counts: Sequence[int],
    exponents: Sequence[float], family: str = PRIMARY,
) -> tuple[dict[float, tuple[int, int, float]], float | None]:  # fmt: skip
    """Per exponent: (goal met, cases, geometric mean of N T(N) / T(1) over the cases)
    from the medians over seeds, N > 1; and the choice: the exponent meeting the goal
    T(N) <= 1.25 T(1)/N in the most (field, N) cases, then the lowest geometric mean (a
    case that never reaches 90 % counts as infinitely slow)."""

    def med(f: str, name: str, n: int) -> float:
        return _q([r.first_lap_s for r in _runs(results, f, name, n)])[0]

    table: dict[float, tuple[int, int, float]] = {}
    for p in exponents:
        met = cases = 0
        logs: list[float] = []
        for f in fields:
            t1 = med(f, f"{family} partition", 1)
            for n in (c for c in counts if c > 1):
                tn = med(f, exponent_row(p, family=family), n)
                if not (math.isfinite(t1) and not math.isnan(tn)):
                    continue
                cases += 1
                met += tn <= GOAL_FACTOR * t1 / n
                logs.append(math.log(n * tn / t1) if math.isfinite(tn) else math.inf)
        gm = math.exp(sum(logs) / len(logs)) if logs else math.nan
        table[p] = (met, cases, gm)
    ranked = [p for p in exponents if table[p][1]]
    if not ranked:
        return table, None
    return table, min(ranked, key=lambda p: (-table[p][0], table[p][2], p))


def _exponent_table(
    results: dict[str, FleetRun], fields: Sequence[str], counts: Sequence[int],
    exponents: Sequence[float], family: str,
) -> str:  # fmt: skip
    """Time to 90 % per (field, N) and exponent, with the goal, for ``family``."""

    runs = functools.partial(_runs, results)

    rows = []
    for f in fields:
        t1 = _q([r.first_lap_s for r in runs(f, f"{family} partition", 1)])
        if 1 in counts:
            rows.append([f, 1, *([_fmt(t1)] * len(exponents)), "-"])
        for n in (c for c in counts if c > 1):
            goal = GOAL_FACTOR * t1[0] / n
            cells = []
            for p in exponents:
                m = _q([r.first_lap_s for r in runs(f, exponent_row(p, family=family), n)])
                mark = "" if math.isnan(m[0]) or math.isnan(goal) else (
                    " met" if m[0] <= goal else " not met")  # fmt: skip
                cells.append(_fmt(m) + mark)
            rows.append([f, n, *cells, "-" if math.isnan(goal) else f"{goal:,.0f}"])
    return md_table(["field", "N", *(f"p = {p:g}" for p in exponents),
                     f"goal {GOAL_FACTOR:g} T(1)/N (s)"], rows)  # fmt: skip


def exponent_report(
    results: dict[str, FleetRun], seeds: int, fields: Sequence[str], counts: Sequence[int],
    exponents: Sequence[float], elapsed_s: float,
) -> str:  # fmt: skip
    """The ``--window-exponents`` report (markdown): the primary family's time to 90 %
    per exponent and the choice; then the shipped default level (:data:`SHIPPED`) at the
    choice and at :data:`EARLIER_EXPONENT`, if flown."""
    table, choice = exponent_choice(results, fields, counts, exponents)
    shipped = default_exponent()
    all_runs = [r for r in results.values() if "copy_of" not in r.extra]
    cmd = (f"uavchaos bench fleet --window-exponents {','.join(f'{p:g}' for p in exponents)} "
           f"--seeds {seeds} --fields {','.join(fields)} --vehicles "
           f"{','.join(map(str, counts))}")  # fmt: skip
    lines = [
        "# Fleet windows: choosing `lane_window_exponent`",
        "",
        f"Machine: {machine_line()}. Command: `{cmd}` (the runs took "
        f"{sum(r.wall_s for r in all_runs) / 60:.0f} worker-minutes; this report "
        f"{elapsed_s:.0f} s). Seeds 1..{seeds}: medians and inter-quartile ranges [25 %, 75 %] "
        "of the time to 90 % (the first lap, s); a run that does not reach 90 % counts as "
        "infinitely slow.",
        "",
        f"The fleets of `uavchaos bench fleet` ([fleet.md](fleet.md)): N identical "
        f"multicopters at {SPEED_MPS:g} m/s with PX4's limits, *{CHAOTIC[PRIMARY]}* in every "
        "DARP part (the partition strategy), starts spread along the inset boundary, layers "
        "5 m apart. Each vehicle's planner window is `block_steps x (part area / free area) "
        "^ p` (`FleetOptions.lane_window_exponent`, docs/fleet.md): p = 0 is the whole "
        "area's window, 0.5 the same multiple of the part's linear size (the fleet before "
        "this report), 1 the same share of the part's lap. One vehicle keeps `block_steps` "
        "whatever p, so T(1) is one run per field and seed. Only the first lap is flown.",
        "",
        "## Time to 90 % per exponent",
        "",
        f"Goal (issue 12): T(N) <= {GOAL_FACTOR:g} x T(1) / N.",
        "",
        _exponent_table(results, fields, counts, exponents, PRIMARY),
        "",
        "## The choice",
        "",
        "Rule: the exponent that meets the goal in the most (field, N > 1) cases; on a tie, "
        "the lowest geometric mean of N T(N) / T(1) over the cases (1 would be a perfect "
        "split of the work).",
        "",
        md_table(["p", "goal met", "geometric mean of N T(N) / T(1)"],
                 [[f"{p:g}", f"{m} of {c}", f"{g:.3f}"] for p, (m, c, g) in table.items()]),
        "",
    ]  # fmt: skip
    if choice is not None:
        lines += [
            f"The bench's choice: **p = {choice:g}**. What these fleets fly by default "
            "(`FleetOptions.lane_window_exponent` auto: the exponent the planner's "
            f"techniques declare, here the rays technique's `fleet_window_exponent`) is "
            f"**{shipped:g}**" + ("." if choice == shipped else ": not the bench's choice."),
            "",
        ]
        checked = sorted({EARLIER_EXPONENT, choice})
        check, _ = exponent_choice(results, fields, counts, checked, SHIPPED)
        if any(c for _, c, _ in check.values()):
            lines += [
                f"## Check: the shipped default planner (`unpredictability` {SHIPPED})",
                "",
                f"*{VARIANTS[SHIPPED][0]}* of `bench flight`, the planner `uavchaos plan` "
                "flies by default, in the same fleets at the choice and at "
                f"p = {EARLIER_EXPONENT:g}. Goal met: "
                + "; ".join(f"p = {p:g} {m} of {c}" for p, (m, c, _) in check.items())
                + ".",
                "",
                _exponent_table(results, fields, counts, checked, SHIPPED),
                "",
            ]
    return "\n".join(lines)


def _exponents(text: str) -> list[float]:
    """The ``--window-exponents`` list, each checked as the option declares it."""
    from uavchaos.cli import CLIError
    from uavchaos.errors import InvalidInputError
    from uavchaos.planning.options import FleetOptions, validate

    if text == "default":
        return list(EXPONENTS)
    out: list[float] = []
    for item in (t for t in text.split(",") if t):
        try:
            p = float(item)
            validate(FleetOptions, {"lane_window_exponent": p})
        except ValueError:
            raise CLIError(f"--window-exponents: expected numbers, got {item!r}") from None
        except InvalidInputError as exc:
            raise CLIError(f"--window-exponents: {item}: {exc.reason}") from None
        if p not in out:
            out.append(p)
    if not out:
        raise CLIError("--window-exponents: expected a comma list of exponents, or default")
    return out


def run(args: argparse.Namespace) -> int:
    from uavchaos.cli import CLIError

    t0 = time.perf_counter()
    fields = [f for f in args.fields.split(",") if f]
    for f in fields:
        if f not in FIELDS:
            raise CLIError(f"--fields: unknown field {f!r}; one of {', '.join(FIELDS)}")
    try:
        counts = sorted({int(v) for v in args.vehicles.split(",") if v})
    except ValueError:
        raise CLIError(
            f"--vehicles: expected a comma list of integers, got {args.vehicles!r}"
        ) from None
    if not counts or not all(1 <= n <= 64 for n in counts):
        raise CLIError("--vehicles: every N must be 1 to 64")
    if args.seeds < 1:
        raise CLIError("--seeds: must be at least 1")
    if not (math.isfinite(args.window) and args.window > max(TAUS_S)):
        raise CLIError(f"--window: must be a number of seconds above {max(TAUS_S):g}")
    if args.window_exponents:
        if args.diagnose or args.extra or args.planners != "all":
            raise CLIError("--window-exponents: not with --diagnose, --extra or --planners "
                           "(it flies the rays partition rows)")  # fmt: skip
        exponents = _exponents(args.window_exponents)
        cache = Path(args.cache) if args.cache else None

        def sweep(family: str, ps: Sequence[float]) -> dict[str, FleetRun]:
            jobs = [(f, exponent_row(p, family=family) if n > 1 else f"{family} partition",
                     n, s, 0.0) for f in fields for n in counts for p in ps
                    for s in range(1, args.seeds + 1)]  # fmt: skip
            return run_jobs(jobs, args.workers, cache, args.no_run)

        results = sweep(PRIMARY, exponents)
        _, choice = exponent_choice(results, fields, counts, exponents)
        if choice is not None:  # the shipped default planner, at the choice and before
            results.update(sweep(SHIPPED, sorted({EARLIER_EXPONENT, choice})))
        md = exponent_report(results, args.seeds, fields, counts, exponents,
                             time.perf_counter() - t0)  # fmt: skip
        out = Path(args.out or RESULTS_DIR / "fleet_windows.md")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(md + "\n")
        print(f"wrote {out}", flush=True)
        return 0
    known = planners()
    names = known if args.planners == "all" else [p for p in args.planners.split(",") if p]
    variants = [f"{v} {s}" for v in VARIANTS for s in strategies()] if args.diagnose else []
    for name in names:
        parsed = parse_planner(name)
        if (args.diagnose and _EXPONENT.search(name) and parsed is not None
                and parsed[0] in CHAOTIC and parsed[1] in strategies()):  # fmt: skip
            continue  # a row of its own exponent, for --diagnose
        if name not in known and name not in variants:
            raise CLIError(
                f"--planners: unknown planner {name!r}; one of {', '.join(known + variants)}"
            )
    if args.extra and not args.diagnose:
        raise CLIError("--extra: only with --diagnose (the bench's rows are fixed)")
    if args.diagnose:
        cases = []
        for item in (c for c in args.diagnose.split(",") if c):
            f, _, n = item.partition(":")
            if f not in FIELDS or not n.isdigit() or not 1 <= int(n) <= 64:
                raise CLIError(f"--diagnose: expected FIELD:N (FIELD one of {', '.join(FIELDS)}, "
                               f"N 1 to 64), got {item!r}")  # fmt: skip
            cases.append((f, int(n)))
        rows = [p for p in names if parse_planner(p) is not None]
        if args.planners == "all":
            rows = [f"{PRIMARY} partition", f"{PRIMARY} partition{FIXED}"]
        extra = None
        if args.extra:
            from uavchaos.cli.plan import parse_extra
            from uavchaos.errors import InvalidInputError
            from uavchaos.planning.techniques import check_extra

            try:
                extra = parse_extra(args.extra)
                check_extra(extra)
            except InvalidInputError as exc:
                raise CLIError(f"--extra {exc.field.removeprefix('planner.extra.')}: "
                               f"{exc.reason}") from None  # fmt: skip
        print(diagnose(cases, rows, args.seeds, extra), flush=True)
        return 0
    jobs = [(f, p, n, s, float(args.window)) for f in fields for n in counts for p in names
            for s in range(1, args.seeds + 1)]  # fmt: skip
    cache = Path(args.cache) if args.cache else None
    results = run_jobs(jobs, args.workers, cache, args.no_run)
    md = report(results, args.seeds, fields, counts, names, args.window, time.perf_counter() - t0)
    out = Path(args.out or RESULTS_DIR / "fleet.md")
    out.parent.mkdir(parents=True, exist_ok=True)
    if results:
        figs = figures(results, fields, counts, names, out.parent / "figures")
        md += "\n" + "\n".join(f"![{c}]({p})" for p, c in figs)
        md += "\n" + frontier(results, fields, counts, names, out.parent / "figures")
    out.write_text(md + "\n")
    print(f"wrote {out}", flush=True)
    return 0
