"""The study: Optuna's TPE (one objective) or NSGA-II (two), in batched ask/tell.

Each round asks ``batch`` trials of the sampler, samples their options
(:meth:`SearchSpace.suggest`), submits one task per (trial, seed) to the pool, waits for
all of them and tells the trials in their order. The sampler therefore sees the same
history whatever the number of workers or the order in which tasks finish: a study
with the same sampler seed, space, problem and batch gives the same trials (and the
same best trial) twice. A trial whose options the library refuses, or one whose seed
errors or leaves the fence, is told as failed (its reason in the trial's user
attributes), and the study goes on.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from uavchaos.errors import InvalidInputError
from uavchaos.tuning.executor import Pool
from uavchaos.tuning.objective import Problem, SeedResult, TrialScore, run_seed, score_trial
from uavchaos.tuning.space import SearchSpace

DIRECTIONS = {"time": "minimize", "observers": "maximize", "learned": "maximize"}
PICKS = ("balanced", "fastest", "least-predictable")


@dataclass
class TuneSettings:
    trials: int = 40
    seeds: tuple[int, ...] = (1, 2, 3)
    batch: int = 4
    sampler_seed: int = 0
    study_name: str = "uavchaos-tune"
    storage: str | None = None  # None: in memory; else a JournalStorage file
    pick: str = "balanced"
    #: hand-set planner configurations tried first (a warm start; each must be a point
    #: of the space: :meth:`SearchSpace.params_of`)
    warm_start: tuple[dict[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise InvalidInputError("--trials", f"must be at least 1, got {self.trials}")
        if not self.seeds:
            raise InvalidInputError("--seeds", "give at least one seed")
        if self.batch < 1:
            raise InvalidInputError("--batch", f"must be at least 1, got {self.batch}")
        if self.pick not in PICKS:
            raise InvalidInputError("--pick", f"must be one of {', '.join(PICKS)}")


@dataclass
class TuneResult:
    study: Any  # optuna.Study
    best: Any  # optuna.trial.FrozenTrial (the picked one)
    pareto: list[Any]
    configs: dict[int, dict[str, Any]] = field(default_factory=dict)
    wall_s: float = 0.0
    sampler: str = ""

    @property
    def trials_per_s(self) -> float:
        done = len(self.study.trials)
        return done / self.wall_s if self.wall_s > 0 else math.nan

    @property
    def counts(self) -> tuple[int, int]:
        from optuna.trial import TrialState

        states = [t.state for t in self.study.trials]
        return states.count(TrialState.COMPLETE), states.count(TrialState.FAIL)


def make_sampler(objectives: Sequence[str], seed: int, trials: int, batch: int) -> Any:
    import warnings

    import optuna

    # multivariate/group TPE is marked experimental by Optuna (stable since 2.x in use)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    if len(objectives) == 1:
        return optuna.samplers.TPESampler(
            seed=seed,
            n_startup_trials=max(2, min(10, trials // 3)),
            multivariate=True,
            group=True,
        )
    return optuna.samplers.NSGAIISampler(
        seed=seed, population_size=max(4, min(50, batch * max(1, trials // (4 * batch))))
    )


def make_storage(path: str | None) -> Any:
    """None: in memory; a path: Optuna's JournalStorage on a file (append-only log with
    file locks: safe for several processes on one machine, unlike SQLite)."""
    if path is None:
        return None
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    try:
        return JournalStorage(JournalFileBackend(str(path)))
    except OSError as exc:
        raise InvalidInputError("--storage", f"cannot open {path}: {exc.strerror}") from None


def _pick(pareto: list[Any], how: str) -> Any:
    # one objective: ties on it (trials that all hit the time cap) are all "best"
    if len(pareto) == 1 or how == "fastest" or len(pareto[0].values) < 2:
        return min(pareto, key=lambda t: (t.values[0], t.number))
    if how == "least-predictable":
        return max(pareto, key=lambda t: (t.values[1], -t.number))
    # balanced: nearest the utopia point after scaling each objective to [0, 1] on the front
    t_lo, t_hi = min(t.values[0] for t in pareto), max(t.values[0] for t in pareto)
    s_lo, s_hi = min(t.values[1] for t in pareto), max(t.values[1] for t in pareto)

    def dist(t: Any) -> float:
        a = (t.values[0] - t_lo) / (t_hi - t_lo or 1.0)
        b = (s_hi - t.values[1]) / (s_hi - s_lo or 1.0)
        return math.hypot(a, b)

    return min(pareto, key=lambda t: (dist(t), t.number))


class _Progress:
    """A bar on stderr: trials done, best so far, trials per second."""

    def __init__(self, total: int, enabled: bool, objectives: Sequence[str]) -> None:
        self.bar = None
        self.t0 = time.perf_counter()
        self.objectives = objectives
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, file=sys.stderr, unit="trial", desc="tune")

    def update(self, n: int, study: Any) -> None:
        if self.bar is None:
            return
        rate = self.bar.n + n
        rate /= max(time.perf_counter() - self.t0, 1e-9)
        post: dict[str, str] = {"trials/s": f"{rate:.2f}"}
        try:
            if len(self.objectives) == 1:
                post["best"] = f"{study.best_value:,.0f} s"
            else:
                front = study.best_trials
                post["front"] = str(len(front))
                post["fastest"] = f"{min(t.values[0] for t in front):,.0f} s"
        except ValueError:
            post["best"] = "none yet"
        self.bar.set_postfix(post, refresh=False)
        self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def tune(
    problem: Problem,
    space: SearchSpace,
    settings: TuneSettings,
    pool: Pool,
    progress: bool = False,
) -> TuneResult:
    """Run the study to ``settings.trials`` finished trials (resuming a stored one)."""
    import optuna
    from optuna.trial import TrialState

    from uavchaos.planning.planner import PlannerConfig

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    for name in problem.objectives:
        if name not in DIRECTIONS:
            raise InvalidInputError("--objectives", f"unknown objective {name!r}")
    sampler = make_sampler(
        problem.objectives, settings.sampler_seed, settings.trials, settings.batch
    )
    study = optuna.create_study(
        study_name=settings.study_name,
        storage=make_storage(settings.storage),
        sampler=sampler,
        directions=[DIRECTIONS[o] for o in problem.objectives],
        load_if_exists=True,
    )
    if [d.name.lower() for d in study.directions] != [DIRECTIONS[o] for o in problem.objectives]:
        raise InvalidInputError("--storage", f"study {settings.study_name!r} has other objectives")
    if not study.trials:
        for cfg in settings.warm_start:
            study.enqueue_trial(space.params_of(cfg), skip_if_exists=True)
    configs: dict[int, dict[str, Any]] = {}
    bar = _Progress(settings.trials, progress, problem.objectives)
    t0 = time.perf_counter()
    try:
        while True:
            done = len([t for t in study.trials if t.state.is_finished()])
            if done >= settings.trials:
                break
            n = min(settings.batch, settings.trials - done)
            asked = [study.ask() for _ in range(n)]
            jobs: dict[int, dict[str, Any]] = {}
            futures: dict[int, list[Any]] = {}
            refused: dict[int, str] = {}
            for trial in asked:
                cfg = space.suggest(trial)
                trial.set_user_attr("config", _jsonable(cfg))
                try:
                    PlannerConfig(**cfg)
                except InvalidInputError as exc:
                    refused[trial.number] = f"refused: {exc}"
                    continue
                jobs[trial.number] = cfg
                futures[trial.number] = [
                    pool.executor.submit(run_seed, (problem, cfg, seed)) for seed in settings.seeds
                ]
            for trial in asked:
                k = trial.number
                if k in refused:
                    trial.set_user_attr("reason", refused[k])
                    study.tell(trial, state=TrialState.FAIL)
                    continue
                results: list[SeedResult] = []
                for seed, fut in zip(settings.seeds, futures[k], strict=True):
                    try:
                        results.append(fut.result())
                    except Exception as exc:  # a lost worker: the trial fails
                        results.append(SeedResult(seed, error=f"{type(exc).__name__}: {exc}"))
                score: TrialScore = score_trial(problem, results)
                trial.set_user_attr("reached", score.reached)
                trial.set_user_attr("seed_times_s", [r.t_target_s for r in score.seeds])
                trial.set_user_attr("wall_s", sum(r.wall_s for r in score.seeds))
                configs[k] = jobs[k]
                if score.values is None:
                    trial.set_user_attr("reason", score.reason)
                    study.tell(trial, state=TrialState.FAIL)
                else:
                    study.tell(trial, score.values)
            bar.update(n, study)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    complete = [t for t in study.trials if t.state == TrialState.COMPLETE]
    if not complete:
        reasons = {t.user_attrs.get("reason", "?") for t in study.trials}
        raise InvalidInputError("tune", "every trial failed: " + "; ".join(sorted(reasons))[:500])
    pareto = sorted(study.best_trials, key=lambda t: t.values[0])
    best = _pick(pareto, settings.pick)
    return TuneResult(study, best, pareto, configs, wall, type(sampler).__name__)


def _jsonable(cfg: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()}


def trial_config(trial: Any) -> dict[str, Any]:
    """A finished trial's planner options (from its user attributes)."""
    cfg = dict(trial.user_attrs["config"])
    for key in ("techniques", "zones"):
        if isinstance(cfg.get(key), list):
            cfg[key] = tuple(cfg[key])
    return cfg
