"""The coverage race between systems (thesis Sec. 2.3 and Ch. 9).

Every system, at its thesis/literature parameters, drives the *standard* planner (no
control technique) over one preset from many seeds; a seed perturbs the system's initial
state reproducibly (``PlannerConfig.seed``, see :func:`uavchaos.planning.planner.
draw_initial_state`). For each system: the per-seed time to 90 % coverage (NaN when not
reached within ``time_limit_s``), its median and interquartile range with misses counted
as +inf (censored, so a system failing on more than half of the seeds has median
"not reached"), the fraction of seeds that missed, and the largest Lyapunov exponent at
the standard initial state. Pure: no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np

from uavchaos.analysis.lyapunov import largest_lyapunov
from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import get_preset
from uavchaos.planning.planner import PlannerConfig, make_planner
from uavchaos.planning.types import Sensor, StopCondition, Vehicle
from uavchaos.systems import SYSTEMS, get_system

TARGET = 0.9


@dataclass(frozen=True)
class RaceEntry:
    system: str
    index: int
    seeds: tuple[int, ...]
    times_s: np.ndarray  # (n_seeds,), NaN = not reached within the limit
    final_coverage: np.ndarray  # (n_seeds,)
    chaotic: tuple[bool | None, ...]  # the planner's check of each drawn start state
    lle: float  # largest Lyapunov exponent at the standard start and parameters
    time_limit_s: float
    heading: HeadingStats | None = None  # how the system steers (explains the ranking)

    @property
    def miss_fraction(self) -> float:
        return float(np.mean(~np.isfinite(self.times_s)))

    def quantile(self, q: float) -> float:
        """Quantile of the time to 90 % with misses as +inf (inf if it falls on a miss)."""
        t = np.sort(np.where(np.isfinite(self.times_s), self.times_s, np.inf))
        pos = q * (t.size - 1)
        lo, hi = int(math.floor(pos)), int(math.ceil(pos))
        if not (math.isfinite(t[lo]) and math.isfinite(t[hi])):
            return math.inf
        return float(t[lo] + (t[hi] - t[lo]) * (pos - lo))

    @property
    def median_s(self) -> float:
        return self.quantile(0.5)

    @property
    def iqr_s(self) -> float:
        q1, q3 = self.quantile(0.25), self.quantile(0.75)
        return q3 - q1 if math.isfinite(q3) else math.inf

    @property
    def reaches_90(self) -> bool:
        """True when most seeds (median) reach 90 % within the limit."""
        return math.isfinite(self.median_s)


@numba.njit(cache=False)
def _flow_orbit(rhs, s0, p, dt, n_transient, n):
    d = s0.size
    s = s0.copy()
    k1 = np.empty(d)
    k2 = np.empty(d)
    k3 = np.empty(d)
    k4 = np.empty(d)
    tmp = np.empty(d)
    out = np.empty((n, d))
    rates = np.empty((n, d))
    for i in range(n_transient + n):
        rhs(s, p, k1)
        if i >= n_transient:
            out[i - n_transient] = s
            rates[i - n_transient] = k1
        for j in range(d):
            tmp[j] = s[j] + 0.5 * dt * k1[j]
        rhs(tmp, p, k2)
        for j in range(d):
            tmp[j] = s[j] + 0.5 * dt * k2[j]
        rhs(tmp, p, k3)
        for j in range(d):
            tmp[j] = s[j] + dt * k3[j]
        rhs(tmp, p, k4)
        for j in range(d):
            s[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    return out, rates


@numba.njit(cache=False)
def _map_orbit(step, s0, p, n_transient, n):
    s = s0.copy()
    nxt = np.empty_like(s)
    out = np.empty((n, s.size))
    for i in range(n_transient + n):
        step(s, p, nxt)
        s[:] = nxt
        if i >= n_transient:
            out[i - n_transient] = s
    return out


@dataclass(frozen=True)
class HeadingStats:
    """How a system steers the robot (thesis eqs. 2.3, 2.4), from its orbit.

    ``concentration``: mean resultant length |mean(exp(i theta))| of the heading, 0 =
    headings spread evenly, 1 = always the same direction (a drift). Flows:
    ``median_turn_radius_m`` = v / |d theta / dt| at 1 m/s (eq. 2.3, theta = the state
    coordinate); a radius far below the 1 m cell means the robot spins in place. Maps:
    ``median_heading_jump_deg``, the median |change of heading| per 0.1 s step (eq. 2.4);
    a large jump every step makes the path a random walk of 0.1 m steps.
    """

    system: str
    index: int
    concentration: float
    median_turn_radius_m: float  # NaN for maps
    median_heading_jump_deg: float  # NaN for flows


def heading_stats(system: str, index: int | None = None, t_s: float = 500.0) -> HeadingStats:
    """:class:`HeadingStats` along the orbit from the standard start (speed 1 m/s; maps
    use theta = pi * s + pi / 2 and ``t_s / 0.1`` iterations)."""
    cls = get_system(system)
    idx = default_index(system) if index is None else int(index)
    if not 1 <= idx <= cls.dim:
        raise InvalidInputError("index", f"must be 1..{cls.dim} for {cls.name}")
    s0 = cls.initial_state_array()
    p = cls.params_array()
    if cls.kind == "flow":
        dt = 0.01
        orbit, rates = _flow_orbit(cls.rhs, s0, p, dt, 5000, int(t_s / dt))
        theta = orbit[:, idx - 1]
        radius = float(np.median(1.0 / np.maximum(np.abs(rates[:, idx - 1]), 1e-12)))
        jump = math.nan
    else:
        orbit = _map_orbit(cls.step, s0, p, 1000, int(t_s / 0.1))
        theta = math.pi * orbit[:, idx - 1] + 0.5 * math.pi
        d = np.angle(np.exp(1j * np.diff(theta)))
        jump = float(np.degrees(np.median(np.abs(d))))
        radius = math.nan
    conc = float(np.abs(np.mean(np.exp(1j * theta))))
    return HeadingStats(cls.name, idx, conc, radius, jump)


def default_index(system: str) -> int:
    """Heading coordinate used in the race: 3 (z) for flows, as the thesis' Arnold runs
    (Table 3) and its hybrid Lorenz; 1 (x) for maps (eq. 2.4)."""
    return 3 if get_system(system).kind == "flow" else 1


def _one_run(args: tuple[str, int, int, str, float, float]) -> tuple[float, float, bool | None]:
    system, index, seed, preset, time_limit_s, range_m = args

    env = get_preset(preset)
    config = PlannerConfig(system=system, index=index, seed=seed)
    stop = StopCondition(target_coverage=TARGET, max_time_s=time_limit_s)
    result = make_planner(env, Vehicle(speed_mps=1.0), Sensor(range_m=range_m), config, stop).run()
    t90 = result.time_to(TARGET)
    reached = t90 is not None and t90 <= time_limit_s
    return (float(t90) if reached else math.nan, result.final_coverage, result.chaotic)


def run_race(
    systems: Sequence[str] | None = None,
    seeds: Sequence[int] = tuple(range(20)),
    preset: str = "50m-0obs",
    time_limit_s: float = 30_000.0,
    index: int | None = None,
    range_m: float = 1.0,
    jobs: int = 1,
    progress: Callable[[str, int, float], None] | None = None,
) -> list[RaceEntry]:
    """Race ``systems`` (default: all registered) over ``seeds``; entries ranked by
    (median time to 90 %, miss fraction). ``index`` None = :func:`default_index`;
    ``jobs`` > 1 runs seeds in that many worker processes."""
    names = list(SYSTEMS) if systems is None else [get_system(s).name for s in systems]
    seeds = tuple(int(s) for s in seeds)
    if not seeds or any(s < 0 for s in seeds):
        raise InvalidInputError("seeds", "need at least one non-negative seed")
    if not (math.isfinite(float(time_limit_s)) and float(time_limit_s) > 0):
        raise InvalidInputError("time_limit_s", "must be a finite number > 0")
    if int(jobs) < 1:
        raise InvalidInputError("jobs", "must be >= 1")
    tasks: list[tuple[str, int, int, str, float, float]] = []
    for name in names:
        idx = default_index(name) if index is None else int(index)
        idx = min(idx, get_system(name).dim)
        tasks += [(name, idx, s, preset, float(time_limit_s), float(range_m)) for s in seeds]
    if int(jobs) == 1:
        results = []
        for task in tasks:
            results.append(_one_run(task))
            if progress is not None:
                progress(task[0], task[2], results[-1][0])
    else:
        with ProcessPoolExecutor(max_workers=int(jobs)) as pool:
            results = []
            for task, res in zip(tasks, pool.map(_one_run, tasks), strict=True):
                results.append(res)
                if progress is not None:
                    progress(task[0], task[2], res[0])
    entries = []
    for k, name in enumerate(names):
        chunk = results[k * len(seeds) : (k + 1) * len(seeds)]
        cls = get_system(name)
        entries.append(
            RaceEntry(
                system=name,
                index=tasks[k * len(seeds)][1],
                seeds=seeds,
                times_s=np.array([r[0] for r in chunk]),
                final_coverage=np.array([r[1] for r in chunk]),
                chaotic=tuple(r[2] for r in chunk),
                lle=largest_lyapunov(cls),
                time_limit_s=float(time_limit_s),
                heading=heading_stats(name, tasks[k * len(seeds)][1]),
            )
        )
    entries.sort(
        key=lambda e: (
            e.median_s,
            e.miss_fraction,
            e.quantile(0.25),
            -float(np.median(e.final_coverage)),
        )
    )
    return entries
