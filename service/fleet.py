"""Fleet missions in the service: :class:`uavchaos.planning.fleet.FleetPlanner` as the
mission runner's planner (issue 12; docs/fleet.md, "Service").

The runner needs of its planner ``blocks()`` (lazy; endless for a patrol),
``times_to_target``, ``lap``, ``grid`` and checkpoints: a copy that continues with the very
same samples, made on request (``checkpoint()`` of an unstarted planner: a fresh copy,
~1 ms instead of the partition's and N planners' tens of milliseconds) or handed to
``checkpoint_sink`` every ``checkpoint_every_samples`` samples (resume behind the
in-memory window, and a patrol's continuation after a restart). :class:`FleetMission`
adds those to a FleetPlanner, which has no checkpoints of its own:

- each vehicle's single-vehicle planner hands out its own checkpoints (the library's
  ``Planner.checkpoint``, at safe points between motion blocks) to this module;
- between two merged blocks, a :class:`FleetCheckpoint` is the fleet's state: the merge's
  counters, a copy of the combined and the part coverage grids, and per vehicle its
  latest planner checkpoint plus how many of that checkpoint's samples the merge already
  consumed (skipped when the copy runs: the samples the merge had buffered come again,
  cut at the same place);
- the planners being deterministic, the copy's merged stream is the original's, byte for
  byte (tested in ``tests/test_service_fleet.py``).

This relies on FleetPlanner's merge state (its ``lanes``, ``grid``, ``lap`` ...), which is
not a public API: the byte-identity tests fail when it changes. A ``FleetPlanner.checkpoint``
in the library would replace it.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from service.build import times_dict
from uavchaos.errors import InvalidInputError
from uavchaos.planning.coverage import CoverageGrid
from uavchaos.planning.fleet import FleetBlock, FleetPlanner
from uavchaos.planning.types import SampleBlock

__all__ = ["FleetCheckpoint", "FleetMission", "make_fleet_planner"]


def make_fleet_planner(inputs: Any) -> FleetMission:
    """The fleet mission of ``inputs`` (a :class:`service.build.MissionInputs` with
    ``fleet``); errors name the request's fields (a start the client gave as ``start``
    is named so, not ``start_ne``)."""
    fp = _fleet_planner(inputs)
    if fp.shared_map:  # its planners share a map and a goal board: no checkpoints
        return FleetMission(None, fp, functools.partial(_fleet_planner, inputs))
    return FleetMission(FleetCheckpoint.initial(fp))


def _fleet_planner(inputs: Any) -> FleetPlanner:
    fleet = inputs.fleet
    try:
        return FleetPlanner(
            inputs.env,
            list(fleet.specs),
            inputs.config,
            inputs.stop,
            deconfliction=fleet.deconfliction,
            **fleet.options.model_dump(),  # every FleetOptions field, as the CLI passes them
        )
    except InvalidInputError as exc:
        raise request_error(exc, fleet.start_fields) from None


def request_error(exc: InvalidInputError, start_fields: Any) -> InvalidInputError:
    """A library error about vehicle k's start, named as the request gave it: the
    ``start_ne`` or ``start`` of the entry, the mission's ``start`` (vehicle 0), or, for a
    start the service chose, ``vehicles`` (the fleet does not fit); a partition that did
    not converge (``vehicles[k].part``) is ``vehicles`` too."""
    n = len(start_fields)
    for k, name in enumerate(start_fields):
        if exc.field in (f"vehicles[{k}].start_ne", f"vehicles[{k}].start"):
            if name is None:
                return InvalidInputError(
                    "vehicles",
                    f"{n} vehicles cannot be separated in this area (vehicle {k}'s start, "
                    f"chosen by the service: {exc.reason}); use fewer vehicles, or give "
                    "their starts",
                )
            return InvalidInputError(name, exc.reason)
        if exc.field == f"vehicles[{k}].part":  # DARP did not converge
            return InvalidInputError(
                "vehicles",
                f"the area could not be split among {n} vehicles (vehicle {k}: "
                f"{exc.reason}); use fewer vehicles, or move their starts",
            )
    return exc


def _copy_grid(grid: CoverageGrid) -> CoverageGrid:
    """A coverage grid with its own covered cells and counter (the geometry is shared)."""
    out = copy.copy(grid)
    out.covered = grid.covered.copy()
    out.counter = grid.counter.copy()
    return out


def _skip(blocks: Iterator[SampleBlock], n: int) -> Iterator[SampleBlock]:
    """``blocks`` without its first ``n`` samples (the block holding sample ``n`` cut)."""
    for block in blocks:
        if n >= len(block):
            n -= len(block)
            continue
        if n:
            block = dataclasses.replace(
                block,
                **{
                    f.name: getattr(block, f.name)[n:]
                    for f in dataclasses.fields(block)
                    if isinstance(getattr(block, f.name), np.ndarray)
                },
            )
            n = 0
        yield block


@dataclass
class _LaneState:
    """One vehicle at a fleet checkpoint."""

    planner: Any  #: a planner checkpoint, never run (``.checkpoint()``: a fresh copy)
    skip: int  #: samples of its stream the merge had consumed
    part_grid: CoverageGrid
    samples: int  #: this vehicle's samples merged so far (its next seq)
    last_ne: tuple[float, float] | None
    times_to_target: dict[float, float]


class FleetCheckpoint:
    """A fleet's state between two merged blocks (picklable); :meth:`checkpoint` gives a
    :class:`FleetMission` that continues from there."""

    def __init__(self, shell: FleetPlanner, lanes: list[Any], states: list[_LaneState]) -> None:
        self.shell = shell  # the FleetPlanner's attributes, without live generators
        self.lanes = lanes  # its lanes' attributes, likewise
        self.states = states

    @classmethod
    def initial(cls, fp: FleetPlanner) -> FleetCheckpoint:
        """The state of a FleetPlanner that has not generated yet."""
        return cls._of(fp, [(0, lane.planner.checkpoint()) for lane in fp.lanes])

    @classmethod
    def _of(cls, fp: FleetPlanner, planners: list[tuple[int, Any]]) -> FleetCheckpoint:
        shell = copy.copy(fp)
        shell.grid = _copy_grid(fp.grid)
        shell.times_to_target = dict(fp.times_to_target)
        shell.lap_times_s = list(fp.lap_times_s)
        shell.lanes = []
        lanes, states = [], []
        for lane, (base, planner) in zip(fp.lanes, planners, strict=True):
            bare = copy.copy(lane)
            bare.planner = bare.blocks = bare.part_grid = None
            bare.pending = []
            lanes.append(bare)
            states.append(
                _LaneState(
                    planner,
                    lane.samples - base,
                    _copy_grid(lane.part_grid),
                    lane.samples,
                    lane.last_ne,
                    dict(lane.times_to_target),
                )
            )
        return cls(shell, lanes, states)

    @property
    def grid(self) -> CoverageGrid:
        return self.shell.grid

    @property
    def vehicle_counts(self) -> tuple[int, ...]:
        """Each vehicle's samples before this point (its stream's next seq)."""
        return tuple(s.samples for s in self.states)

    @property
    def memory_bytes(self) -> int:
        """About what this checkpoint holds: its coverage maps (combined, per part, and
        each vehicle planner's), for the runner's checkpoint budget."""
        grids = [self.shell.grid, *(s.part_grid for s in self.states)]
        grids += [getattr(s.planner, "grid", None) for s in self.states]
        return sum(int(g.covered.nbytes) + 65_536 for g in grids if g is not None)

    def checkpoint(self) -> FleetMission:
        return FleetMission(self)


class FleetMission:
    """A FleetPlanner with checkpoints (module docstring), as the runner's planner.

    The ``shared`` strategy's planners read one coverage map and a goal board, which a
    copy of each planner would not share: such a fleet (``fp`` with ``rebuild``, a
    function making a new FleetPlanner of the same request) hands out no checkpoints,
    and a copy is built anew (tens of milliseconds per vehicle)."""

    def __init__(
        self,
        state: FleetCheckpoint | None,
        fp: FleetPlanner | None = None,
        rebuild: Any = None,
    ) -> None:
        self._state = state
        self._rebuild = rebuild
        self.checkpoint_every_samples: int | None = None
        self.checkpoint_sink: Any = None
        self._started = False
        self._lane_ckpts: list[list[tuple[int, Any]]] = []
        if state is None:
            assert fp is not None and rebuild is not None
            self.fp = fp
            return
        fp = copy.copy(state.shell)
        fp.grid = _copy_grid(state.shell.grid)
        fp.times_to_target = dict(state.shell.times_to_target)
        fp.lap_times_s = list(state.shell.lap_times_s)
        fp._started = fp._done = False
        fp.lanes = []
        #: per vehicle: (its seq, planner checkpoint), the latest one the merge passed first
        self._lane_ckpts: list[list[tuple[int, Any]]] = []
        for bare, s in zip(state.lanes, state.states, strict=True):
            lane = copy.copy(bare)
            lane.planner = s.planner.checkpoint()
            lane.blocks = _skip(lane.planner.blocks(), s.skip)
            lane.part_grid = _copy_grid(s.part_grid)
            lane.pending = []
            lane.finished = False
            lane.samples = s.samples
            lane.last_ne = s.last_ne
            lane.times_to_target = dict(s.times_to_target)
            fp.lanes.append(lane)
            self._lane_ckpts.append([(s.samples - s.skip, s.planner)])
        self.fp = fp

    # -- what the runner reads ---------------------------------------------------------
    @property
    def grid(self) -> CoverageGrid:
        return self.fp.grid

    @property
    def times_to_target(self) -> dict[float, float]:
        return self.fp.times_to_target

    @property
    def lap(self) -> int:
        return self.fp.lap

    @property
    def size(self) -> int:
        return self.fp.size

    @property
    def vehicle_counts(self) -> tuple[int, ...]:
        return self.fp.vehicle_samples

    def progress(self) -> list[dict[str, Any]]:
        """Each vehicle's progress (``Progress.vehicles`` of the API): its samples, the
        coverage of its own part (current lap), its times to the targets there (first
        lap), and what it flies: altitude (its layer), part area, start."""
        fp = self.fp
        return [
            {
                "vehicle": k,
                "samples": int(n),
                "coverage": float(cov),
                "times_to_target_s": times_dict(times),
                "altitude_m": float(fp.vehicles_flown[k].altitude_m),
                "part_area_m2": float(fp.parts[k].area),
                "start_ne": [float(fp.vehicles[k].start_ne[0]), float(fp.vehicles[k].start_ne[1])],
            }
            for k, (n, cov, times) in enumerate(
                zip(fp.vehicle_samples, fp.part_coverage, fp.vehicle_times_to_target, strict=True)
            )
        ]

    # -- generation ------------------------------------------------------------------
    def blocks(self) -> Iterator[FleetBlock]:
        """The FleetPlanner's merged blocks; every ``checkpoint_every_samples`` a
        :class:`FleetCheckpoint` of the point before a block goes to ``checkpoint_sink``
        (with that block's first seq)."""
        if self._started:
            raise RuntimeError("a FleetMission generates once; checkpoint() for a copy")
        self._started = True
        fp = self.fp
        if self._rebuild is not None:
            yield from fp.blocks()
            return
        merged = fp.blocks()
        last = fp.samples_emitted
        while True:
            every, sink = self.checkpoint_every_samples, self.checkpoint_sink
            lane_every = max(1, every // fp.size) if every and sink is not None else None
            for k, lane in enumerate(fp.lanes):  # read each time: set after the start
                lane.planner.checkpoint_every_samples = lane_every
                lane.planner.checkpoint_sink = (
                    None if lane_every is None else functools.partial(self._lane_checkpoint, k)
                )
            snap = None
            if lane_every is not None and fp.samples_emitted - last >= every:
                snap = (fp.samples_emitted, self._snapshot())
            block = next(merged, None)
            if block is None:  # (a snapshot of the end would continue past it: dropped)
                return
            if snap is not None:
                last = snap[0]
                sink(*snap)
            yield block

    def _lane_checkpoint(self, k: int, seq: int, planner: Any) -> None:
        ckpts = self._lane_ckpts[k]
        ckpts.append((seq, planner))
        merged = self.fp.lanes[k].samples
        usable = [i for i, (s, _) in enumerate(ckpts) if s <= merged]
        if usable:
            del ckpts[: usable[-1]]

    def _snapshot(self) -> FleetCheckpoint:
        planners = []
        for lane, ckpts in zip(self.fp.lanes, self._lane_ckpts, strict=True):
            planners.append(max((c for c in ckpts if c[0] <= lane.samples), key=lambda c: c[0]))
        return FleetCheckpoint._of(self.fp, planners)

    def checkpoint(self) -> FleetMission:
        """A fresh copy of an unstarted fleet; of a started one, a copy continuing after
        the last block handed out (only then: between blocks)."""
        if self._rebuild is not None:
            if self._started:
                raise RuntimeError("a shared-map fleet has no checkpoints once started")
            return FleetMission(None, self._rebuild(), self._rebuild)
        return FleetMission(self._state if not self._started else self._snapshot())
