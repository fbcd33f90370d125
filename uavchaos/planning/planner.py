"""Planners: lazy generators of time-stamped, collision-free coverage samples.

:func:`make_planner` builds a :class:`Planner` from value types (environment, vehicle,
sensor, planner configuration, stop condition). The planner advances in blocks of
``block_steps`` samples (the thesis' ni = 1001, Ch. 3); control techniques (thesis Ch. 4,
:mod:`uavchaos.planning.techniques`) act between blocks and may insert blocks of their own
(the chaotic transit line). Nothing is computed before it is asked for: ``blocks()`` and
``samples()`` are generators, so a stream can start before a plan ends and a patrol can
run forever.

The standard (uncontrolled) planner is a :class:`Planner` with no techniques: the flow's
coordinate ``index`` (1 = x, 2 = y, 3 = z) steers the heading (eq. 2.3), or for a map the
coordinate drives theta = pi * s + pi / 2 (eq. 2.4).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavchaos.errors import InvalidInputError
from uavchaos.planning.coverage import CoverageGrid, time_to
from uavchaos.planning.environment import Environment
from uavchaos.planning.freespace import FreeSpace, build_free_space
from uavchaos.planning.kernels import flow_block_for, map_block_for
from uavchaos.planning.options import REGULAR_POLICIES, PlannerOptions, check_fields, defaults
from uavchaos.planning.techniques.contract import PlannerView, Technique
from uavchaos.planning.trajectory import TrajectoryShaper, record_times_to_target
from uavchaos.planning.types import Sample, SampleBlock, Sensor, StopCondition, Vehicle
from uavchaos.systems import get_system
from uavchaos.systems.base import DynamicalSystem
from uavchaos.systems.chaos import is_chaotic
from uavchaos.systems.dispatch import flow_id, map_id

__all__ = [
    "REGULAR_POLICIES",
    "Planner",
    "PlannerConfig",
    "PlannerView",
    "PlanResult",
    "Technique",
    "make_planner",
]

#: The declared defaults (uavchaos.planning.options.PlannerOptions: one declaration).
_D = defaults(PlannerOptions)


@dataclass(frozen=True)
class PlannerConfig:
    """What to plan with. Every field is validated; errors name ``planner.<field>``.

    Each field's type, unit, bounds, default and doc are declared once, by
    :class:`uavchaos.planning.options.PlannerOptions` (the REST schema and the CLI flags
    derive from it too); technique options in ``extra`` by the technique's option model.

    - ``system``/``index``/``params``: the chaotic system driving the heading, the state
      coordinate used (1-based), parameter overrides.
    - ``seed``: None flies the thesis' initial state; an integer perturbs it
      reproducibly by up to ``ic_spread`` per coordinate (same seed, same samples).
    - ``regular_policy``: what a seeded run does when a short largest-Lyapunov-exponent
      estimate says the start state is regular (not chaotic): ``redraw`` (default, draw
      again, up to 32 times), ``keep`` or ``error``.
    - ``integrator``: ``adaptive`` (the thesis' step-doubling RK4) or ``rk4`` (fixed
      steps: two RK4 half-steps per sample of ``dt_s``, no error control).
    - ``dt_s``/``eps``/``h_min_s``: the adaptive RK4 (dt0 = 0.1 s, tolerance, floor).
    - ``boundary_offset_m`` (fo, eq. 5.1) and ``obstacle_clearance_m`` (eq. 5.2).
    - ``transit``/``techniques``/``c``/``f``/``zones``/``hit_threshold``: the hybrid planner
      (thesis Ch. 4-5; see :mod:`uavchaos.planning.techniques`).
    """

    system: str = _D["system"]
    index: int = _D["index"]
    params: Mapping[str, float] | None = _D["params"]
    seed: int | None = _D["seed"]
    ic_spread: float | None = _D["ic_spread"]
    regular_policy: str = _D["regular_policy"]
    integrator: str = _D["integrator"]
    dt_s: float = _D["dt_s"]
    eps: float = _D["eps"]
    h_min_s: float = _D["h_min_s"]
    block_steps: int = _D["block_steps"]
    boundary_offset_m: float = _D["boundary_offset_m"]
    obstacle_clearance_m: float = _D["obstacle_clearance_m"]
    map_sign: int = _D["map_sign"]
    transit: str | None = _D["transit"]
    techniques: tuple[str, ...] = _D["techniques"]
    c: float = _D["c"]
    f: float = _D["f"]
    zones: tuple[int, int] = _D["zones"]
    hit_threshold: int = _D["hit_threshold"]
    extra: Mapping[str, Any] = field(default_factory=dict)
    unpredictability: str | None = _D["unpredictability"]

    def __post_init__(self) -> None:
        if self.unpredictability is not None:
            self._apply_level()
        cls = get_system(self.system)
        cls.params_array(self.params)  # the system's own parameter names and values
        check_fields(self, PlannerOptions)  # types and bounds, as declared
        if not 1 <= self.index <= cls.dim:
            raise InvalidInputError(
                "planner.index", f"{cls.name} has coordinates 1..{cls.dim}, got {self.index}"
            )
        if self.h_min_s > self.dt_s:
            raise InvalidInputError("planner.h_min_s", "must not exceed dt_s")
        if self.transit is not None:
            t = get_system(self.transit)
            if t.kind != "map":
                raise InvalidInputError(
                    "planner.transit", f"{t.name} is a flow; transit needs a map"
                )
        from uavchaos.planning.techniques import validate_techniques

        validate_techniques(self)

    def _apply_level(self) -> None:
        """``unpredictability``: the level's options for every field left at its default
        (uavchaos.planning.levels); the frozen fields are set once, here."""
        from uavchaos.planning.levels import LEVELS, level_values

        if self.unpredictability not in LEVELS:
            raise InvalidInputError(
                "planner.unpredictability",
                f"one of {', '.join(LEVELS)} or null, got {self.unpredictability!r}",
            )
        given = {k: getattr(self, k) for k in LEVELS[self.unpredictability]}
        defaults = {k: _D[k] for k in given if k != "extra"}
        for key, value in level_values(self.unpredictability, given, defaults).items():
            object.__setattr__(self, key, tuple(value) if key == "techniques" else value)

    @property
    def system_cls(self) -> type[DynamicalSystem]:
        return get_system(self.system)


def draw_initial_state(config: PlannerConfig) -> tuple[np.ndarray, bool | None]:
    """The start state for ``config`` and whether it was judged chaotic (None: unchecked).

    Without a seed: the thesis' initial state, as is (reproduction). With a seed: the
    thesis state plus a uniform perturbation of ``ic_spread`` (default 0.1 for flows,
    0.02 for maps), redrawn while a short Lyapunov estimate calls it regular.
    """
    cls = config.system_cls
    ic = np.asarray(cls.initial_state, dtype=np.float64)
    p = cls.params_array(config.params)
    if config.seed is None:
        return ic.copy(), _is_chaotic(cls, ic, p)
    spread = config.ic_spread
    if spread is None:
        spread = 0.1 if cls.kind == "flow" else 0.02
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 0x5EED]))
    cand, chaotic = ic.copy(), None
    for _ in range(32):
        cand = ic + rng.uniform(-spread, spread, size=ic.shape)
        chaotic = _is_chaotic(cls, cand, p)
        if chaotic is None or chaotic or config.regular_policy == "keep":
            return cand, chaotic
        if config.regular_policy == "error":
            raise InvalidInputError("planner.seed", f"seed {config.seed} gives a regular orbit")
    return cand, chaotic


def _is_chaotic(cls: type[DynamicalSystem], state: np.ndarray, p: np.ndarray) -> bool | None:
    try:
        return bool(is_chaotic(cls, state, p))
    except (ValueError, FloatingPointError, ArithmeticError):
        return None


def approach_leg(
    start_xy: tuple[float, float], free_xy: tuple[float, float], speed_mps: float, dt_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_s, x_east, y_north) of the straight leg from the start to the nearest free point,
    flown at ``speed_mps`` in steps of at most ``speed_mps * dt_s`` (just the start when
    the start is already free)."""
    x0, y0 = start_xy
    x1, y1 = free_xy
    dist = math.hypot(x1 - x0, y1 - y0)
    n = int(math.ceil(dist / (speed_mps * dt_s))) if dist > 0 else 0
    frac = np.arange(n + 1) / max(n, 1)
    t = np.arange(n + 1) * (dist / max(n, 1) / speed_mps)
    return t, x0 + frac * (x1 - x0), y0 + frac * (y1 - y0)


class Planner:
    """A lazy coverage planner over one environment (see module docstring)."""

    def __init__(
        self,
        env: Environment,
        vehicle: Vehicle | None = None,
        sensor: Sensor | None = None,
        config: PlannerConfig | None = None,
        stop: StopCondition | None = None,
        techniques: Sequence[Technique] | None = None,
    ) -> None:
        self.env = env
        self.vehicle = vehicle or Vehicle()
        self.sensor = sensor or Sensor()
        self.config = config or PlannerConfig()
        self.stop = stop or StopCondition()
        cls = self.config.system_cls
        self.system_cls = cls
        self.params = cls.params_array(self.config.params)
        max_step = self.vehicle.speed_mps * self.config.dt_s * self.config.f * 1.01
        self.free_space: FreeSpace = build_free_space(
            env, self.config.boundary_offset_m, self.config.obstacle_clearance_m, max_step
        )
        self.grid = CoverageGrid(env, self.sensor)
        self.state, self.chaotic = draw_initial_state(self.config)
        self.initial_state = self.state.copy()
        self.index = self.config.index  # 1-based; techniques may switch it
        self.time_scale = 1.0  # technique 3 (scaling) sets it to f
        self.M = np.eye(2)
        self.pos = np.array([env.start_ne[1], env.start_ne[0], 0.0])  # x_east, y_north, t_s
        self.hstate = np.array([self.config.dt_s])
        self.lap = 0
        self.times_to_target: dict[float, float] = {}
        self.lap_times_s: list[float] = []
        self.samples_emitted = 0
        self.blocks_emitted = 0
        if techniques is None:
            from uavchaos.planning.techniques import build_techniques

            techniques = build_techniques(self.config)
        self.techniques = list(techniques)
        #: Fleet hooks (the shared-map strategy, uavchaos.planning.fleet.shared); inert
        #: unless a fleet sets them. ``external_cells``: the net change of
        #: ``grid.covered_count`` made by others (a fleet writing the vehicles' shared map
        #: into ``grid``), which techniques subtract from their own gains;
        #: ``goal_gate``: None, or an object whose ``order(planner, ranked)`` reorders a
        #: transit's candidate goals and ``heading(planner, goal_xy, eta_s)`` is told the
        #: goal flown to (None after a leg that did not reach it).
        self.external_cells = 0
        self.goal_gate: Any = None
        self._done = False
        #: Checkpoints (see :meth:`checkpoint`): every this many samples, ``blocks()``
        #: hands ``(seq, checkpoint)`` to ``checkpoint_sink``; None/0: never.
        self.checkpoint_every_samples: int | None = None
        self.checkpoint_sink: Callable[[int, Planner], None] | None = None
        self._resumable = False
        self._last_checkpoint = 0
        #: multicopter model: the path is re-timed into a trackable trajectory
        self.shaper: TrajectoryShaper | None = (
            TrajectoryShaper(self.free_space, self.vehicle, self.stop)
            if self.vehicle.dynamic
            else None
        )

    # -- state -----------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return float(self.pos[2])

    @property
    def position_ne(self) -> tuple[float, float]:
        return (float(self.pos[1]), float(self.pos[0]))

    @property
    def coverage_fraction(self) -> float:
        return self.grid.fraction

    @property
    def done(self) -> bool:
        return self._done

    def _target_count(self) -> int:
        return self.stop.target_count(self.grid.free_total)

    def _t_max(self) -> float:
        return math.inf if self.stop.max_time_s is None else float(self.stop.max_time_s)

    def _finish_block(self, t, x, y, cov, phase: str) -> SampleBlock:
        n = t.shape[0]
        block = SampleBlock(
            t_s=t,
            north_m=y,
            east_m=x,
            down_m=np.full(n, self.vehicle.down_m),
            coverage=cov,
            phase=phase,
        )
        if self.lap == 0 and self.shaper is None:
            record_times_to_target(self.times_to_target, self.stop, t, cov)
        self.samples_emitted += n
        self.blocks_emitted += 1
        return block

    def emit_path(
        self, north_m: np.ndarray, east_m: np.ndarray, t_s: np.ndarray, phase: str
    ) -> SampleBlock:
        """Account for a path that a technique flies (e.g. a transit line): marks its
        coverage, moves the robot to its end and returns it as a block. The caller
        guarantees the path is free and flyable (speed <= v between samples)."""
        prev = self.position_ne
        cov = self.grid.add_path(north_m, east_m, prev_ne=prev)
        if len(t_s):
            self.pos[0] = east_m[-1]
            self.pos[1] = north_m[-1]
            self.pos[2] = t_s[-1]
        return self._finish_block(
            np.asarray(t_s, float),
            np.asarray(east_m, float),
            np.asarray(north_m, float),
            cov,
            phase,
        )

    # -- generation ------------------------------------------------------------------
    def _approach(self) -> SampleBlock:
        """The first sample (the start) and, when the start lies within the safety
        margins, a straight leg at speed v into the free region."""
        t, x, y = approach_leg(
            (self.pos[0], self.pos[1]),
            self.free_space.start_xy,
            self.vehicle.speed_mps,
            self.config.dt_s,
        )
        cov = self.grid.add_path(y, x)
        self.pos[:] = (x[-1], y[-1], t[-1])
        return self._finish_block(t, x, y, cov, "approach")

    def _motion_block(self, n_steps: int) -> SampleBlock:
        out_t = np.empty(n_steps)
        out_x = np.empty(n_steps)
        out_y = np.empty(n_steps)
        out_c = np.empty(n_steps)
        g = self.grid
        args = (
            self.state,
            self.params,
            self.index - 1,
            self.pos,
            self.M,
        )
        common = (
            *self.free_space.arrays,
            g.covered,
            g.free,
            g.meta,
            g.counter,
            float(g.free_total),
            self._target_count(),
            self._t_max(),
            n_steps,
            out_t,
            out_x,
            out_y,
            out_c,
        )
        if self.system_cls.kind == "flow":
            n = flow_block_for(flow_id(self.system_cls.name))(
                *args,
                self.hstate,
                self.vehicle.speed_mps,
                self.time_scale,
                self.config.eps if self.config.integrator == "adaptive" else np.inf,
                self.config.h_min_s,
                self.config.dt_s,
                *common,
            )
        else:
            n = map_block_for(map_id(self.system_cls.name))(
                *args,
                float(self.config.map_sign),
                self.vehicle.speed_mps,
                self.time_scale,
                self.config.dt_s,
                *common,
            )
        return self._finish_block(out_t[:n], out_x[:n], out_y[:n], out_c[:n], "flow")

    @property
    def time_limit_s(self) -> float:
        """The stop condition's time limit (inf: none)."""
        return self._t_max()

    def stopped(self) -> bool:
        """True once the stop condition holds (time limit, or coverage target reached)."""
        if self.pos[2] >= self._t_max():
            return True
        if self.stop.patrol or self.stop.target_coverage is None:
            return False
        return self.grid.covered_count >= self._target_count()

    _stopped = stopped  # the former private name

    @property
    def samples_out(self) -> int:
        """Samples handed to the consumer so far (the path's samples for a unicycle, the
        re-timed trajectory's for a multicopter, which lags the path by a horizon)."""
        return self.samples_emitted if self.shaper is None else self.shaper.emitted

    def blocks(self) -> Iterator[SampleBlock]:
        """Lazily yield blocks of samples until the stop condition holds (or forever).

        On a planner made by :meth:`checkpoint`, continues from the checkpoint instead:
        the samples are then exactly those the original produced from that point on.
        With the multicopter model the blocks are the re-timed trajectory
        (:mod:`uavchaos.planning.trajectory`): same positions and coverage, new times,
        velocity and acceleration columns."""
        if self.shaper is None:
            yield from self._path_blocks()
            return
        for block in self.shaper.shape(self._path_blocks()):
            self.shaper.record_times(self.times_to_target, block)
            yield block

    def _path_blocks(self) -> Iterator[SampleBlock]:
        if self._resumable:
            self._resumable = False
            yield from self._generate()
            return
        if self.blocks_emitted:
            raise RuntimeError("a Planner generates once; make a new one to replan")
        yield self._approach()
        for tech in self.techniques:
            on_start = getattr(tech, "on_start", None)  # optional hook (e.g. scaling)
            if on_start is not None:
                on_start(self)
        yield from self._generate()

    def checkpoint(self) -> Planner:
        """A copy of this planner whose ``blocks()`` continues from here (the next sample
        is number ``samples_emitted``; from the start for a planner that has not
        generated yet). Only meaningful between motion blocks, which is where
        ``blocks()`` calls ``checkpoint_sink``; immutable heavy parts (environment, free
        space, free-cell mask, configuration) are shared, not copied. The copy itself
        makes no checkpoints, and :meth:`checkpoint` of it gives a fresh copy."""
        memo: dict[int, Any] = {id(self.checkpoint_sink): None}
        for obj in (self.env, self.free_space, self.config, self.vehicle, self.sensor,
                    self.stop, self.grid.free, getattr(self.grid, "env", None),
                    getattr(self.grid, "sensor", None)):  # fmt: skip
            if obj is not None:
                memo[id(obj)] = obj
        copy_ = copy.deepcopy(self, memo)
        copy_.checkpoint_sink = None
        copy_.checkpoint_every_samples = None
        copy_._resumable = self._resumable or self.blocks_emitted > 0
        return copy_

    def _generate(self) -> Iterator[SampleBlock]:
        while not self.stopped():
            every = self.checkpoint_every_samples  # read each time: set after start
            if (
                every
                and self.checkpoint_sink is not None
                and self.samples_emitted - self._last_checkpoint >= every
            ):
                self._last_checkpoint = self.samples_emitted
                self.checkpoint_sink(self.samples_out, self.checkpoint())
            block = self._motion_block(self.config.block_steps)
            if len(block):
                yield block
            if self.stop.patrol and self.grid.covered_count >= self._target_count():
                self.lap_times_s.append(self.t_s)
                self.lap += 1
                self.grid.reset()
                x, y = self.pos[0], self.pos[1]
                self.grid.add_path(np.array([y]), np.array([x]))
                continue
            if self.stopped():
                break
            for tech in self.techniques:
                for extra in tech.after_block(self, block):
                    if len(extra):
                        yield extra
                if self.stopped():
                    break
            if len(block) == 0 and self.stopped():
                break
        self._done = True

    def samples(self) -> Iterator[Sample]:
        """Lazily yield every sample as a :class:`Sample`."""
        for block in self.blocks():
            yield from block.samples()

    def run(self) -> PlanResult:
        """Run to the stop condition (which must be finite) and collect the whole plan."""
        if self.stop.endless:
            raise InvalidInputError("stop", "an endless patrol cannot be run to completion")
        blocks = list(self.blocks())
        return PlanResult.from_blocks(self, blocks)


@dataclass
class PlanResult:
    """A finished plan: the samples as columns, coverage after each, and its metrics."""

    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    down_m: np.ndarray
    coverage: np.ndarray
    phase: np.ndarray
    times_to_target: dict[float, float]
    initial_state: np.ndarray
    chaotic: bool | None
    covered: np.ndarray
    free: np.ndarray
    vn_mps: np.ndarray | None = None
    ve_mps: np.ndarray | None = None
    an_mps2: np.ndarray | None = None
    ae_mps2: np.ndarray | None = None

    @classmethod
    def from_blocks(cls, planner: Planner, blocks: list[SampleBlock]) -> PlanResult:
        def cat(name: str) -> np.ndarray:
            return np.concatenate([getattr(b, name) for b in blocks])

        dyn = bool(blocks) and all(b.has_dynamics for b in blocks)

        return cls(
            cat("t_s"),
            cat("north_m"),
            cat("east_m"),
            cat("down_m"),
            cat("coverage"),
            np.concatenate([np.full(len(b), b.phase) for b in blocks]),
            dict(planner.times_to_target),
            planner.initial_state,
            planner.chaotic,
            planner.grid.covered.copy(),
            planner.grid.free.copy(),
            *((cat("vn_mps"), cat("ve_mps"), cat("an_mps2"), cat("ae_mps2")) if dyn else ()),
        )

    def time_to(self, target: float) -> float | None:
        return time_to(self.t_s, self.coverage, target)

    @property
    def final_coverage(self) -> float:
        return float(self.coverage[-1]) if self.coverage.size else 0.0


def make_planner(
    env: Environment,
    vehicle: Vehicle | None = None,
    sensor: Sensor | None = None,
    config: PlannerConfig | None = None,
    stop: StopCondition | None = None,
) -> Planner:
    """Build the planner the configuration asks for (standard or hybrid)."""
    return Planner(env, vehicle, sensor, config, stop)
