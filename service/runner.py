"""Mission runners: lazy, shared, resumable waypoint generation.

Each mission has one :class:`MissionRunner`. Its *producer* thread drives the planner
(``Planner.blocks()``) and keeps the most recent blocks in memory, so any number of
readers (HTTP or WebSocket streams) share one generation. A finite mission is computed
to its end in the background; an endless patrol only runs ``lookahead_samples`` ahead of
its furthest reader, so it costs nothing while nobody listens.

A reader that is behind the in-memory window (a client resuming an old ``seq``, or any
stream after a service restart) regenerates the plan privately from the stored request
and seed and skips to its ``seq``: the planner is deterministic, so the waypoints are the
same ones, byte for byte. The waypoint ``seq`` is the index of the sample in the plan.
"""

from __future__ import annotations

import asyncio
import bisect
import copy
import dataclasses
import functools
import hashlib
import itertools
import logging
import math
import pickle
import threading
import time
from collections import deque
from collections.abc import AsyncIterator, Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import anyio
import numpy as np

import uavchaos
from service.build import MissionInputs, build_inputs, times_dict
from service.config import Settings
from service.db import ACTIVE, MissionRow, MissionStore
from service.fleet import make_fleet_planner
from service.schemas import MissionCreate
from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import Environment
from uavchaos.planning.geodesy import Origin
from uavchaos.planning.planner import PlannerConfig, make_planner
from uavchaos.planning.types import SampleBlock, Sensor, StopCondition, Vehicle
from uavchaos.runtime import freeze_long_lived_objects

log = logging.getLogger("uavchaos.service")

PlannerFactory = Callable[..., Any]


@functools.cache
def checkpoint_version() -> str:
    """A digest of the planning code (uavchaos/, and service/fleet.py, whose
    FleetCheckpoint is pickled too): a stored planner checkpoint is used only by the code
    that wrote it (another version of the planner could continue it differently, and the
    stream would no longer be the same bytes).
    Computed once, when a patrol first stores or loads a checkpoint."""
    root = Path(uavchaos.__file__).parent
    h = hashlib.sha256(uavchaos.__version__.encode())
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    h.update(Path(__file__).with_name("fleet.py").read_bytes())  # fleet checkpoints' class
    return h.hexdigest()[:16]


def default_planner_factory(inputs: MissionInputs) -> Any:
    if inputs.fleet is not None:
        return make_fleet_planner(inputs)
    return make_planner(inputs.env, inputs.vehicle, inputs.sensor, inputs.config, inputs.stop)


def clone_planner(template: Any) -> Any:
    """A fresh copy of a planner that has not generated anything yet.

    Building a planner costs tens of milliseconds (free space, coverage grid, the initial
    state's chaos check); a copy costs ~0.1 ms and, the planner being deterministic,
    generates the very same samples (``Planner.checkpoint``: immutable heavy parts are
    shared, not copied). Other planner types (baselines, test doubles) are deep-copied.
    """
    checkpoint = getattr(template, "checkpoint", None)
    if checkpoint is not None:
        return checkpoint()
    return copy.deepcopy(template)


# -- encoding ---------------------------------------------------------------------------
_FMT_LOCAL = '{"seq":%d,"t_s":%r,"north_m":%r,"east_m":%r,"down_m":%r}'
_FMT_GEO = '{"seq":%d,"t_s":%r,"north_m":%r,"east_m":%r,"down_m":%r,"lat":%r,"lon":%r,"alt_m":%r}'
_FMT_DYN = ',"vn_mps":%r,"ve_mps":%r,"an_mps2":%r,"ae_mps2":%r}'
_FLEET_HEAD = '{"seq":%d,"vehicle":%d,'

#: a stream of a mission: ``None`` = the mission's own (every vehicle), ``k`` = vehicle k's
Channel = int | None


def encode_waypoints(
    block: SampleBlock,
    start_seq: int,
    origin: Origin | None,
    vehicle: np.ndarray | None = None,
) -> list[str]:
    """One JSON object (text) per sample: ``seq``, ``t_s``, NED metres and, with an
    origin, ``lat``/``lon``/``alt_m``; multicopter plans add ``vn_mps``, ``ve_mps`` (the
    velocity at the sample) and ``an_mps2``, ``ae_mps2`` (the acceleration of the
    interval that starts there). Floats are written with ``repr`` (lossless). Fleet
    samples (``vehicle``: each sample's vehicle) get ``"vehicle": k`` after ``seq``."""
    cols = [block.t_s, block.north_m, block.east_m, block.down_m]
    if origin is not None:
        lat, lon, alt = origin.to_geodetic(block.north_m, block.east_m, block.down_m)
        cols += [np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)]
        fmt = _FMT_GEO
    else:
        fmt = _FMT_LOCAL
    if block.has_dynamics:
        cols += [block.vn_mps, block.ve_mps, block.an_mps2, block.ae_mps2]
        fmt = fmt[:-1] + _FMT_DYN
    lists = [np.asarray(c, dtype=np.float64).tolist() for c in cols]
    for c in lists:
        if not all(map(math.isfinite, c)):
            raise ValueError("planner produced a non-finite sample")
    if vehicle is None:
        return [fmt % (start_seq + k, *vals) for k, vals in enumerate(zip(*lists, strict=True))]
    fmt = _FLEET_HEAD + fmt[len('{"seq":%d,') :]
    return [
        fmt % (start_seq + k, v, *vals)
        for k, (v, *vals) in enumerate(zip(np.asarray(vehicle).tolist(), *lists, strict=True))
    ]


def _subset(block: Any, idx: np.ndarray) -> Any:
    """The samples ``idx`` of a block (every numpy column taken)."""
    return dataclasses.replace(
        block,
        **{
            f.name: getattr(block, f.name)[idx]
            for f in dataclasses.fields(block)
            if isinstance(getattr(block, f.name), np.ndarray)
        },
    )


class Block:
    """A planner block at a known ``start`` seq, encoded on first read (then cached).

    A fleet block (samples with a ``vehicle`` column) is also read per vehicle:
    ``vstart[k]`` is the seq, in vehicle k's own stream, of the block's first sample of
    vehicle k; ``texts(k)`` are vehicle k's samples numbered that way."""

    __slots__ = ("start", "raw", "origin", "vstart", "_texts", "_lock", "_vcount")

    def __init__(
        self,
        start: int,
        raw: SampleBlock,
        origin: Origin | None,
        vstart: tuple[int, ...] | None = None,
    ) -> None:
        self.start = start
        self.raw = raw
        self.origin = origin
        self.vstart = vstart
        self._texts: dict[Channel, list[str]] = {}
        self._lock = threading.Lock()
        self._vcount: tuple[int, ...] | None = None
        if vstart is not None:
            counts = np.bincount(np.asarray(raw.vehicle), minlength=len(vstart))  # type: ignore[attr-defined]
            self._vcount = tuple(int(c) for c in counts[: len(vstart)])

    def __len__(self) -> int:
        return len(self.raw)

    @property
    def end(self) -> int:
        return self.start + len(self.raw)

    def start_of(self, channel: Channel) -> int:
        return self.start if channel is None else self.vstart[channel]  # type: ignore[index]

    def end_of(self, channel: Channel) -> int:
        if channel is None:
            return self.end
        return self.vstart[channel] + self._vcount[channel]  # type: ignore[index]

    def vehicle_ends(self) -> tuple[int, ...] | None:
        if self.vstart is None or self._vcount is None:
            return None
        return tuple(a + n for a, n in zip(self.vstart, self._vcount, strict=True))

    def global_seq(self, channel: Channel, seq: int) -> int:
        """The mission seq of sample ``seq`` of ``channel`` (inside this block)."""
        if channel is None:
            return seq
        idx = np.flatnonzero(np.asarray(self.raw.vehicle) == channel)  # type: ignore[attr-defined]
        return self.start + int(idx[seq - self.vstart[channel]])  # type: ignore[index]

    def texts(self, channel: Channel = None) -> list[str]:
        got = self._texts.get(channel)
        if got is None:
            with self._lock:
                got = self._texts.get(channel)
                if got is None:
                    got = self._encode(channel)
                    self._texts[channel] = got
        return got

    def _encode(self, channel: Channel) -> list[str]:
        if self.vstart is None:
            return encode_waypoints(self.raw, self.start, self.origin)
        vehicle = np.asarray(self.raw.vehicle)  # type: ignore[attr-defined]
        if channel is None:
            return encode_waypoints(self.raw, self.start, self.origin, vehicle)
        idx = np.flatnonzero(vehicle == channel)
        if not idx.size:
            return []
        sub = _subset(self.raw, idx)
        return encode_waypoints(sub, self.vstart[channel], self.origin, vehicle[idx])


def fleet_size(planner: Any) -> int | None:
    """Vehicles of a fleet planner (None: a single vehicle)."""
    counts = getattr(planner, "vehicle_counts", None)
    return None if counts is None else len(counts)


# -- reads ------------------------------------------------------------------------------
DATA, WAIT, END, BEHIND = "data", "wait", "end", "behind"


@dataclass
class Read:
    kind: str
    texts: list[str]


class PrivateReader:
    """A reader's own planner, regenerating the plan to reach old seqs: from the seed,
    or from a checkpoint whose next sample is ``start_seq`` (fleet: and whose vehicles'
    next samples are ``vstart``); ``channel`` selects one vehicle of a fleet."""

    def __init__(
        self,
        inputs: MissionInputs,
        planner: Any,
        start_seq: int = 0,
        channel: Channel = None,
        vstart: tuple[int, ...] | None = None,
    ) -> None:
        self.inputs = inputs
        self._it: Iterator[SampleBlock] = planner.blocks()
        self._block: Block | None = None
        self._next_start = start_seq
        self.start_seq = start_seq
        self.channel = channel
        size = fleet_size(planner)
        self._vnext = None if size is None else (vstart or (0,) * size)

    def read(self, seq: int, max_n: int) -> list[str]:
        """Waypoints from ``seq`` (at most ``max_n``); empty when the plan has ended."""
        ch = self.channel
        while self._block is None or self._block.end_of(ch) <= seq:
            try:
                raw = next(self._it)
            except StopIteration:
                return []
            self._block = Block(self._next_start, raw, self.inputs.origin, self._vnext)
            self._next_start += len(raw)
            self._vnext = self._block.vehicle_ends()
        off = seq - self._block.start_of(ch)
        return self._block.texts(ch)[off : off + max_n]


class MissionRunner:
    """One mission's shared generation, progress and in-memory window (see module doc)."""

    def __init__(
        self,
        row: MissionRow,
        inputs: MissionInputs,
        settings: Settings,
        store: MissionStore,
        factory: Callable[[MissionInputs], Any] = default_planner_factory,
        planner: Any = None,
        blocks: Iterator[SampleBlock] | None = None,
    ) -> None:
        """``planner``/``blocks``: an already started planner (the one that validated the
        request at creation) to continue from; otherwise one is made from ``inputs``."""
        self.id = row.id
        self.inputs = inputs
        self.settings = settings
        self.store = store
        self.factory = factory
        self.endless = row.endless
        self.status = row.status
        self.cond = threading.Condition()
        self.window: deque[Block] = deque()
        #: fleet missions: the vehicles (None: one vehicle)
        self.size: int | None = None if inputs.fleet is None else inputs.fleet.size
        channels: list[Channel] = [None, *range(self.size or 0)]
        self._starts: dict[Channel, deque[int]] = {c: deque() for c in channels}
        self.window_samples = 0
        self.head = 0
        self.final: int | None = None if row.status == ACTIVE else (row.total_samples or 0)
        #: fleet: each vehicle's next seq (its stream's head), its final count once ended,
        #: and its progress (samples, coverage of its part, times; from the database
        #: until this process generated as far)
        self.vheads: tuple[int, ...] = (0,) * (self.size or 0)
        self.vprogress: list[dict[str, Any]] | None = row.vehicles
        if self.vprogress is None and planner is not None and self.size is not None:
            self.vprogress = planner.progress()  # (a new mission: its first block)
        self.vfinal: tuple[int, ...] | None = None
        if self.size is not None and row.status != ACTIVE:
            self.vfinal = tuple(int(v.get("samples", 0)) for v in (row.vehicles or []))
            if len(self.vfinal) != self.size:
                self.vfinal = (0,) * self.size
        self.demand = 0
        self.readers = 0
        self.coverage = row.coverage
        self.t_s = row.t_s
        self.times: dict[str, float] = dict(row.times_to_target_s)
        self.laps = row.laps
        self.persisted = row.samples
        self._planner = planner
        self._blocks = blocks
        self._created = time.monotonic()
        self._running_free = False
        self._template: Any = None
        self._template_lock = threading.Lock()
        self._cancel = False
        self._shutdown = False
        self._thread: threading.Thread | None = None
        self._last_persist = 0.0
        self._ckpts: list[tuple[int, Any]] = []  # (seq, resumable planner), by seq
        self._ckpt_lock = threading.Lock()
        self._ckpt_every = settings.checkpoint_samples
        self._stored_loaded = False

    # -- producer --------------------------------------------------------------------
    def start(self) -> None:
        if self.status != ACTIVE or self._thread is not None:
            return
        self._thread = threading.Thread(
            target=self._produce, name=f"mission-{self.id[:8]}", daemon=True
        )
        self._thread.start()

    def _produce(self) -> None:
        status, error = "completed", None
        limit = None if self.endless else self.settings.max_mission_samples
        try:
            planner, it = self._planner, self._blocks
            if planner is None or it is None:
                planner = self._resume_point()
                if planner is None:
                    planner = self.factory(self.inputs)
                    self.vheads = (0,) * (self.size or 0)
                it = planner.blocks()
            self._planner = self._blocks = None
            if self._ckpt_every:
                planner.checkpoint_every_samples = self._ckpt_every
                planner.checkpoint_sink = self._on_checkpoint
            for raw in it:
                n = len(raw)
                if n == 0:
                    continue
                with self.cond:
                    if self._cancel or self._shutdown:
                        break
                    vstart = self.vheads if self.size is not None else None
                    blk = Block(self.head, raw, self.inputs.origin, vstart)
                    self.window.append(blk)
                    for c, starts in self._starts.items():
                        starts.append(blk.start_of(c))
                    self.window_samples += n
                    while self.window_samples - len(self.window[0]) >= self.settings.buffer_samples:
                        self.window_samples -= len(self.window.popleft())
                        for starts in self._starts.values():
                            starts.popleft()
                    self.head += n
                    self.vheads = blk.vehicle_ends() or ()
                    if self.size is not None:  # (with head: they agree)
                        self.vprogress = planner.progress()
                    self.coverage = float(raw.coverage[-1])
                    self.t_s = float(raw.t_s[-1])
                    self.cond.notify_all()
                self.times = times_dict(getattr(planner, "times_to_target", {}))
                self.laps = int(getattr(planner, "lap", 0))
                self._persist()
                if not self._running_free:
                    self._wait_first_reader()
                if limit is not None and self.head >= limit:
                    error = f"stopped at the service limit of {limit} samples"
                    break
                if self.endless:
                    with self.cond:
                        while (
                            not (self._cancel or self._shutdown)
                            and self.head >= self.demand + self.settings.lookahead_samples
                        ):
                            self.cond.wait(1.0)
            if self._cancel:
                status = "cancelled"
        except InvalidInputError as exc:
            status, error = "failed", f"{exc.field}: {exc.reason}"
        except Exception as exc:  # a planner bug must not kill the service
            log.exception("mission %s failed", self.id)
            status, error = "failed", f"internal planner error: {type(exc).__name__}: {exc}"
        if self._shutdown and not self._cancel:
            with self.cond:
                self.final = self.head  # open streams end; the mission stays "running"
                self.vfinal = self.vheads if self.size is not None else None
                self.cond.notify_all()
            self._persist(force=True)
            return
        # the database first: whoever sees the runner finished finds the row finished too
        self._persist(force=True)
        self.store.finish(self.id, status, self.head, error)
        with self.cond:
            self.final = self.head
            self.vfinal = self.vheads if self.size is not None else None
            self.status = status
            self.cond.notify_all()

    def _wait_first_reader(self) -> None:
        """Readers first: right after creation the producer holds back (the numba kernels
        keep the GIL for a whole block) until a reader needs more than is buffered, or
        ``background_start_s`` passed; then it runs free (finite) / by lookahead (patrol).
        This keeps the first streamed waypoint fast."""
        deadline = self._created + self.settings.background_start_s
        with self.cond:
            while not (self._cancel or self._shutdown) and self.demand < self.head:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self.cond.wait(left)
        self._running_free = True

    def _persist(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_persist < self.settings.progress_interval_s:
            return
        self._last_persist = now
        if self.head > self.persisted:
            self.store.update_progress(
                self.id, self.head, self.t_s, self.coverage, self.times, self.laps, self.vprogress
            )
            self.persisted = self.head

    def new_planner(self) -> Any:
        """A planner at the start of this mission's plan (a copy of a cached template)."""
        with self._template_lock:
            if self._template is None:
                self._template = self.factory(self.inputs)
            return clone_planner(self._template)

    # -- checkpoints -------------------------------------------------------------------
    def _on_checkpoint(self, seq: int, ckpt: Any) -> None:
        """The producer's planner made a checkpoint (its next sample is ``seq``)."""
        with self._ckpt_lock:
            if self._ckpts and seq <= self._ckpts[-1][0]:
                return
            self._ckpts.append((seq, ckpt))
            if len(self._ckpts) > self._max_checkpoints(ckpt):
                # thin out: every other one (the first kept), and space new ones wider
                self._ckpts = self._ckpts[::2]
                self._ckpt_every *= 2
        if self.endless and self.settings.stored_checkpoints:
            try:
                blob = pickle.dumps(ckpt, protocol=pickle.HIGHEST_PROTOCOL)
                self.store.put_checkpoint(
                    self.id, seq, checkpoint_version(), blob, self.settings.stored_checkpoints
                )
            except Exception:  # a checkpoint is an optimisation: never fail the mission
                log.exception("mission %s: could not store the checkpoint at %d", self.id, seq)

    def _max_checkpoints(self, ckpt: Any) -> int:
        """How many checkpoints this mission keeps: ``max_checkpoints``, fewer when their
        coverage maps would pass ``checkpoint_budget_mib`` (never fewer than 2)."""
        grid = getattr(ckpt, "grid", None)
        each = int(getattr(getattr(grid, "covered", None), "nbytes", 0)) + 65_536
        each = int(getattr(ckpt, "memory_bytes", each))  # a fleet's: all its maps
        budget = int(self.settings.checkpoint_budget_mib * 2**20)
        return max(2, min(self.settings.max_checkpoints, budget // each))

    def _load_stored(self) -> None:
        """Checkpoints in the database (a patrol's, from an earlier process)."""
        if self._stored_loaded:
            return
        self._stored_loaded = True
        if not (self.endless and self.settings.stored_checkpoints):
            return
        loaded = []
        for seq, blob in self.store.checkpoints(self.id, checkpoint_version()):
            try:
                loaded.append((seq, pickle.loads(blob)))
            except Exception:  # written by another version: regenerate instead
                log.warning("mission %s: stored checkpoint at %d unreadable", self.id, seq)
        with self._ckpt_lock:
            self._ckpts = sorted({**dict(loaded), **dict(self._ckpts)}.items())

    def _resume_point(self) -> Any:
        """After a restart: the latest stored checkpoint a patrol has reached (a planner
        that continues from there; ``head`` moves to its seq), or None."""
        self._load_stored()
        best = self.checkpoint_at(self.persisted)
        if best is None:
            return None
        seq, planner = best
        self.head = seq
        self.vheads = tuple(getattr(planner, "vehicle_counts", ()))
        return planner

    def checkpoint_at(self, seq: int, channel: Channel = None) -> tuple[int, Any] | None:
        """A fresh planner continuing from the latest checkpoint at or before ``seq``
        (of ``channel``'s stream: a fleet checkpoint knows each vehicle's next seq)."""
        with self._ckpt_lock:
            at = [c[0] if channel is None else c[1].vehicle_counts[channel] for c in self._ckpts]
            i = bisect.bisect_right(at, seq) - 1
            if i < 0:
                return None
            start, ckpt = self._ckpts[i]
        return start, ckpt.checkpoint()

    def private_reader(self, seq: int, channel: Channel = None) -> PrivateReader:
        """A reader's own planner for ``seq``: from the nearest checkpoint, else the seed."""
        self._load_stored()
        best = self.checkpoint_at(seq, channel)
        if best is not None:
            start, planner = best
            vstart = getattr(planner, "vehicle_counts", None)
            return PrivateReader(self.inputs, planner, start, channel, vstart)
        return PrivateReader(self.inputs, self.new_planner(), 0, channel)

    def cancel(self) -> None:
        with self.cond:
            self._cancel = True
            self.cond.notify_all()
        if self._thread is None:  # nothing running here: finish directly
            with self.cond:
                self.final = self.head if self.final is None else self.final
                self.status = "cancelled"
            self.store.finish(self.id, "cancelled", max(self.head, self.persisted))
        else:
            self._thread.join(timeout=10.0)

    def shutdown(self) -> None:
        with self.cond:
            self._shutdown = True
            self.cond.notify_all()

    def join(self, timeout: float) -> None:
        if self._thread is not None:
            self._thread.join(timeout)

    # -- readers ---------------------------------------------------------------------
    def final_of(self, channel: Channel) -> int | None:
        """The end of ``channel``'s stream once the mission ended (None while running)."""
        if channel is None or self.final is None:
            return self.final
        return None if self.vfinal is None else self.vfinal[channel]

    def read(self, seq: int, max_n: int, channel: Channel = None) -> Read:
        """What a reader at ``seq`` of ``channel`` gets now (never blocks on generation)."""
        with self.cond:
            final = self.final_of(channel)
            head = self.head if channel is None else self.vheads[channel]
            blk = None
            if seq < head and self.window and seq >= self.window[0].start_of(channel):
                blk = self.window[bisect.bisect_right(self._starts[channel], seq) - 1]
            # what this reader needs, in the mission's seqs (a vehicle's reader waiting
            # for more needs the mission to go on)
            need = self.head if channel is not None and seq >= head else seq
            if blk is not None:
                need = blk.global_seq(channel, seq)
            if need > self.demand:
                self.demand = need
                self.cond.notify_all()
            if final is not None and seq >= final:
                return Read(END, [])
            if seq >= head:
                # a finished mission loaded from the database has no window: regenerate
                return Read(WAIT if self.status == ACTIVE else BEHIND, [])
            if blk is None:
                return Read(BEHIND, [])
        off = seq - blk.start_of(channel)
        n = max_n if final is None else min(max_n, final - seq)
        return Read(DATA, blk.texts(channel)[off : off + n])

    async def stream(
        self,
        from_seq: int,
        limit: int | None,
        rate_wps: float,
        batch_max: int = 500,
        channel: Channel = None,
    ) -> AsyncIterator[tuple[int, list[str]]]:
        """Batches ``(first_seq, texts)`` from ``from_seq``: at most ``limit`` waypoints,
        paced to ``rate_wps``; ends with the plan (never, for a patrol without limit).
        ``channel``: one vehicle of a fleet (its own seqs)."""
        seq, sent, delay = from_seq, 0, 0.001
        private: PrivateReader | None = None
        t0 = time.monotonic()
        # paced streams send a batch every ~0.2 s (per-message overhead dominates otherwise)
        per_batch = max(1, min(batch_max, math.ceil(rate_wps * 0.2)))
        self.readers += 1
        try:
            while limit is None or sent < limit:
                want = per_batch if limit is None else min(per_batch, limit - sent)
                res = self.read(seq, want, channel)
                if res.kind == END:
                    return
                if res.kind == WAIT:
                    await asyncio.sleep(delay)
                    delay = min(delay * 2.0, 0.05)
                    continue
                delay = 0.001
                texts = res.texts
                if res.kind == DATA:
                    private = None  # caught up with the shared window
                if res.kind == BEHIND:
                    try:
                        if private is None:
                            private = await anyio.to_thread.run_sync(
                                self.private_reader, seq, channel
                            )
                        texts = await anyio.to_thread.run_sync(private.read, seq, want)
                    except Exception:  # the planner failed regenerating: end the stream
                        log.exception("mission %s: regeneration failed at seq %d", self.id, seq)
                        return
                    final = self.final_of(channel)
                    if final is not None:
                        texts = texts[: max(0, final - seq)]
                    if not texts:
                        return
                if not texts:
                    await asyncio.sleep(delay)
                    continue
                yield seq, texts
                seq += len(texts)
                sent += len(texts)
                if limit is not None and sent >= limit:
                    return  # no pacing wait after the last waypoint asked for
                ahead = sent / rate_wps - (time.monotonic() - t0)
                await asyncio.sleep(ahead if ahead > 0 else 0)
        finally:
            self.readers -= 1


class StreamLimitError(Exception):
    """Too many open streams (HTTP 429)."""


class MissionRegistry:
    """All runners of this process, created lazily from the database."""

    def __init__(
        self,
        store: MissionStore,
        settings: Settings,
        factory: Callable[[MissionInputs], Any] = default_planner_factory,
        max_idle_runners: int = 16,
    ) -> None:
        self.store = store
        self.settings = settings
        self.factory = factory
        self.max_idle_runners = max_idle_runners
        self._runners: dict[str, MissionRunner] = {}
        self._lock = threading.Lock()
        self.open_streams = 0

    def inputs_for(self, row: MissionRow) -> MissionInputs:
        return build_inputs(MissionCreate.model_validate(row.request), row.seed)

    def create(
        self, row: MissionRow, inputs: MissionInputs, planner: Any, blocks: Iterator[SampleBlock]
    ) -> MissionRunner:
        runner = MissionRunner(
            row, inputs, self.settings, self.store, self.factory, planner, blocks
        )
        with self._lock:
            self._runners[row.id] = runner
            self._evict()
        runner.start()
        return runner

    def get(self, row: MissionRow) -> MissionRunner | None:
        """The runner of a mission (None when its stored request no longer builds)."""
        with self._lock:
            runner = self._runners.get(row.id)
        if runner is not None:
            return runner
        try:
            inputs = self.inputs_for(row)
        except (InvalidInputError, ValueError) as exc:
            if row.status == ACTIVE:
                self.store.finish(row.id, "failed", row.samples, f"stored request invalid: {exc}")
            return None
        runner = MissionRunner(row, inputs, self.settings, self.store, self.factory)
        with self._lock:
            runner = self._runners.setdefault(row.id, runner)
            self._evict()
        runner.start()
        return runner

    def _evict(self) -> None:
        idle = [r for r in self._runners.values() if r.status != ACTIVE and r.readers == 0]
        for r in idle[: max(0, len(idle) - self.max_idle_runners)]:
            del self._runners[r.id]

    def peek(self, mission_id: str) -> MissionRunner | None:
        with self._lock:
            return self._runners.get(mission_id)

    def running_count(self) -> int:
        with self._lock:
            return sum(1 for r in self._runners.values() if r.status == ACTIVE)

    def resume_all(self) -> None:
        """After a restart: continue every mission that was running."""
        for row in self.store.running():
            self.get(row)

    def shutdown(self, timeout_s: float = 5.0) -> None:
        with self._lock:
            runners = list(self._runners.values())
        for r in runners:
            r.shutdown()
        deadline = time.monotonic() + timeout_s
        for r in runners:
            r.join(max(0.0, deadline - time.monotonic()))

    # -- stream slots ----------------------------------------------------------------
    def acquire_stream(self) -> None:
        with self._lock:
            if self.open_streams >= self.settings.max_open_streams:
                limit = self.settings.max_open_streams
                raise StreamLimitError(f"{self.open_streams} streams open; the limit is {limit}")
            self.open_streams += 1

    def release_stream(self) -> None:
        with self._lock:
            self.open_streams = max(0, self.open_streams - 1)


def warm_up() -> None:
    """Compile the numba kernels once (a tiny plan), so the first mission is fast."""
    env = Environment.rectangle(10.0, 10.0, start_ne=(1.0, 1.0))
    for system in ("arnold", "henon"):
        try:
            cfg = PlannerConfig(system=system, index=1, seed=0, block_steps=50)
        except InvalidInputError:
            continue
        p = make_planner(env, Vehicle(), Sensor(), cfg, StopCondition(max_time_s=10.0))
        for _ in itertools.islice(p.blocks(), 3):
            pass
    # everything loaded so far lives as long as the server: keep it out of the cyclic
    # collector's full passes (~30 ms each otherwise; see uavchaos.runtime)
    freeze_long_lived_objects()
