"""Multicopter trajectories: re-time a coverage path so a real vehicle can track it.

The thesis' robot is a unicycle: constant speed, instant turns. A multicopter overshoots
such a turn by about v^2 / 2a (docs/flight.md). :class:`TrajectoryShaper` takes the
planner's path (any stream of :class:`~uavchaos.planning.types.SampleBlock`: the chaotic
flow, transit legs, baselines) and gives every sample a new time stamp, a velocity and
an acceleration, keeping the positions exactly. Since the positions are kept, the path
stays in the free region and the coverage after each sample is unchanged; only the
clock is slower where the vehicle must turn or brake.

The profile is the classic time-optimal velocity profile along a fixed path (forward
pass under the acceleration limit, backward pass under the braking limit; e.g. Lipp &
Boyd, "Minimum-time speed optimisation over a fixed path", IJC 2014, and the
numerical-integration method that TOPP-RA generalises: Pham & Pham, IEEE T-RO 2018),
written on the sampled path itself so that every bound holds exactly between samples:

* the velocity at sample i is ``V_i = v_i * T_i`` with ``T_i`` the unit bisector of the
  two chords meeting at i, and ``0 <= v_i <= speed_mps``;
* between samples the velocity changes linearly, ``V(t) = V_i + A_i (t - t_i)``, with the
  interval's constant acceleration ``A_i = (V_{i+1} - V_i) / dt_i`` and
  ``dt_i = 2 l_i / (v_i + v_{i+1})`` (l_i the chord length, so the mean speed over the
  interval is the chord over its time). Bounds: ``|V(t)| <= max(v_i, v_{i+1}) <= speed``
  (a norm is convex) and ``|A_i| <= max_accel_mps2`` is imposed pair by pair:
  ``|v' T' - v T| (v + v') <= 2 l a``. A sharp corner (large angle between T and T')
  therefore forces a low speed on both sides, a reflection becomes a braked turn;
* **braking envelope**: at every sample the straight stopping segment along ``V_i``, of
  length :func:`~uavchaos.planning.dynamics.stopping_distance_m` (v delay + v^2/2a +
  v a/2j), lies in the free region, so the vehicle can always stop without leaving it;
  the on-vehicle geofence in :mod:`uavchaos.mavlink.fence` predicts with the same
  function without the delay term, which leaves ``v * brake_delay_s`` of slack for a
  vehicle that tracks a little late.

The stream stays lazy: samples are committed once the buffered path beyond them is
longer than a braking horizon, with a terminal stop at the end of the buffer; committed
speeds are therefore always feasible for whatever follows (the terminal stop is the most
restrictive future), and a plan that ends stops at its last sample.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from uavchaos.errors import InvalidInputError
from uavchaos.planning.coverage import time_to
from uavchaos.planning.dynamics import (
    _speed_for_distance,
    stopping_distance_kernel,
    stopping_distance_m,
)
from uavchaos.planning.freespace import FreeSpace, first_crossing
from uavchaos.planning.types import SampleBlock, StopCondition, Vehicle

#: chords shorter than this are duplicates of the previous sample and are dropped
MIN_CHORD_M = 1e-9
#: relative slack kept below the acceleration bound, so rounding never breaks it
_SLACK = 1.0 - 1e-9


@njit(cache=True)
def _tangents(x, y, tx, ty, reverse, i0):
    """Unit bisectors of the chords at every interior sample from ``i0`` on."""
    n = x.shape[0]
    for i in range(i0, n):
        if i == 0 or i == n - 1:
            j0 = i - 1 if i == n - 1 else i
            dx = x[j0 + 1] - x[j0]
            dy = y[j0 + 1] - y[j0]
            L = math.hypot(dx, dy)
            tx[i] = dx / L
            ty[i] = dy / L
            reverse[i] = False
            continue
        ax = x[i] - x[i - 1]
        ay = y[i] - y[i - 1]
        la = math.hypot(ax, ay)
        bx = x[i + 1] - x[i]
        by = y[i + 1] - y[i]
        lb = math.hypot(bx, by)
        sx = ax / la + bx / lb
        sy = ay / la + by / lb
        ls = math.hypot(sx, sy)
        if ls < 1e-9:  # the path turns straight back: stop here
            tx[i] = bx / lb
            ty[i] = by / lb
            reverse[i] = True
        else:
            tx[i] = sx / ls
            ty[i] = sy / ls
            reverse[i] = False


@njit(cache=True)
def _up(b: float, k: float, q: float) -> float:
    """Largest b' >= b with (b' - b)^2 + q b'^2 <= k^2 (b, b' squared speeds)."""
    disc = k * k * (1.0 + q) - q * b * b
    if disc < 0.0:
        disc = 0.0
    return (b + math.sqrt(disc)) / (1.0 + q)


@njit(cache=True)
def profile_kernel(
    x,
    y,
    tx,
    ty,
    reverse,
    v0,
    vmax,
    amax,
    jmax,
    delay,
    edges,
    bstart,
    bidx,
    bmeta,
    out_v,
):
    """Time-optimal speeds ``out_v`` along the polyline (x, y) with unit tangents (tx, ty):
    ``out_v[0] = v0`` (fixed), ``out_v[-1] = 0`` (terminal stop).

    Interval i (chord l, tangents T, T' with T . T' = c, end speeds v, w) has the
    acceleration ``|w T' - v T| (v + w) / (2 l)``, and
    ``|w T' - v T|^2 (v + w)^2 = (w^2 - v^2)^2 + 2 v w (1 - c) (v + w)^2``. With squared
    speeds b = v^2, b' = w^2 and B = max(b, b') the second term is at most ``q B^2``,
    ``q = 8 (1 - c)``, so ``(b' - b)^2 + q B^2 <= (2 l a)^2`` bounds the acceleration: a
    friction circle shared by braking and turning. It caps both speeds of a sharp
    interval (``q B^2 <= (2 l a)^2``) and limits the change of b between them by a bound
    that only shrinks as B grows, so the classic forward (accelerate) / backward (brake)
    pass on b is exact and monotone: a lower terminal speed never raises a committed one,
    hence a committed speed is feasible for every continuation.
    """
    n = x.shape[0]
    blim = np.empty(n)
    kk = np.empty(n)
    qq = np.empty(n)
    reach = stopping_distance_kernel(vmax, amax, jmax, delay) + 1.0
    for i in range(n):
        lim = 0.0 if reverse[i] else vmax
        if lim > 0.0:  # braking envelope along the tangent
            k, t = first_crossing(
                x[i], y[i], x[i] + tx[i] * reach, y[i] + ty[i] * reach, edges, bstart, bidx,
                bmeta, -1,
            )  # fmt: skip
            if k >= 0:
                room = t * reach * (1.0 - 1e-9) - 1e-9
                lim = min(lim, _speed_for_distance(room, amax, jmax, delay))
        blim[i] = lim * lim
        if i + 1 < n:
            L = math.hypot(x[i + 1] - x[i], y[i + 1] - y[i])
            c = tx[i] * tx[i + 1] + ty[i] * ty[i + 1]
            kk[i] = 2.0 * L * amax * _SLACK
            qq[i] = max(8.0 * (1.0 - c), 0.0)
    for i in range(n - 1):  # the friction circle caps both ends of a sharp interval
        if qq[i] > 0.0:
            cap = kk[i] / math.sqrt(qq[i])
            blim[i] = min(blim[i], cap)
            blim[i + 1] = min(blim[i + 1], cap)
    b = np.empty(n)
    b[0] = v0 * v0
    blim[n - 1] = 0.0
    for i in range(n - 1):  # forward: accelerate as hard as the budget allows
        b[i + 1] = min(blim[i + 1], _up(b[i], kk[i], qq[i]))
    for i in range(n - 2, 0, -1):  # backward: brake in time for what follows
        b[i] = min(b[i], _up(b[i + 1], kk[i], qq[i]))
    out_v[0] = v0
    for i in range(1, n):
        out_v[i] = math.sqrt(b[i])


@njit(cache=True)
def timing_kernel(x, y, tx, ty, v, t0, out_t, out_vx, out_vy, out_ax, out_ay):
    """Time stamps, velocities and interval accelerations from the speeds ``v``."""
    n = x.shape[0]
    out_t[0] = t0
    for i in range(n):
        out_vx[i] = v[i] * tx[i]
        out_vy[i] = v[i] * ty[i]
    for i in range(n - 1):
        L = math.hypot(x[i + 1] - x[i], y[i + 1] - y[i])
        s = v[i] + v[i + 1]
        dt = 2.0 * L / s if s > 0.0 else math.inf
        out_t[i + 1] = out_t[i] + dt
        out_ax[i] = (out_vx[i + 1] - out_vx[i]) / dt
        out_ay[i] = (out_vy[i + 1] - out_vy[i]) / dt
    out_ax[n - 1] = 0.0
    out_ay[n - 1] = 0.0


@dataclass
class _Buffer:
    """Samples not yet committed (index 0 is the last committed sample, once any is)."""

    x: list[np.ndarray] = field(default_factory=list)
    y: list[np.ndarray] = field(default_factory=list)
    d: list[np.ndarray] = field(default_factory=list)
    c: list[np.ndarray] = field(default_factory=list)
    ph: list[np.ndarray] = field(default_factory=list)
    length_m: float = 0.0


def check_brakeable(free_space: FreeSpace, vehicle: Vehicle) -> None:
    """Refuse limits that cannot be flown here: when the stopping distance at cruise speed
    is longer than the free region's length (the long side of its minimum rotated
    rectangle), the vehicle could never reach that speed and still stop inside. Tighter
    places (corridors, gaps between obstacles) are handled by the speed profile, which
    slows down there."""
    need = stopping_distance_m(
        vehicle.speed_mps, vehicle.max_accel_mps2, vehicle.max_jerk_mps3, vehicle.brake_delay_s
    )
    rect = free_space.geometry.minimum_rotated_rectangle
    xy = np.asarray(rect.exterior.coords)
    span = float(np.hypot(*np.diff(xy[:3], axis=0).T).max()) if len(xy) >= 3 else 0.0
    if need > span:
        raise InvalidInputError(
            "vehicle.speed_mps",
            f"the area is too small to brake in: at {vehicle.speed_mps:g} m/s with "
            f"max_accel_mps2={vehicle.max_accel_mps2:g} the vehicle needs {need:.1f} m to "
            f"stop, but the free region is only {span:.1f} m long; lower the speed or "
            "raise the acceleration limit",
        )


class TrajectoryShaper:
    """Re-times a stream of path blocks into multicopter trajectory blocks (see module
    docstring). Deterministic and copyable (planner checkpoints deep-copy it)."""

    def __init__(
        self,
        free_space: FreeSpace,
        vehicle: Vehicle,
        stop: StopCondition | None = None,
        horizon_m: float | None = None,
    ) -> None:
        check_brakeable(free_space, vehicle)
        self.free_space = free_space
        self.vehicle = vehicle
        self.stop = stop or StopCondition()
        self.vmax = float(vehicle.speed_mps)
        self.amax = float(vehicle.max_accel_mps2)
        self.jmax = -1.0 if vehicle.max_jerk_mps3 is None else float(vehicle.max_jerk_mps3)
        self.delay = float(vehicle.brake_delay_s)
        brake = float(stopping_distance_kernel(self.vmax, self.amax, self.jmax, self.delay))
        #: committed samples are at least this far (path length) from the buffer's end
        self.horizon_m = float(horizon_m) if horizon_m is not None else 2.0 * brake + 5.0
        self.commit_m = max(self.horizon_m, 20.0)
        self._buf = _Buffer()
        # speed, time and tangent of the first buffered sample, once fixed
        self._fixed: tuple[float, float, float, float] | None = None
        self._prev_xy = (math.nan, math.nan)
        self.emitted = 0
        self.t_s = 0.0
        self._t_max = math.inf if self.stop.max_time_s is None else float(self.stop.max_time_s)
        self.finished = False
        self._lap0 = True
        self._last_cov = 0.0
        #: chord midpoints added between two samples at rest (see :meth:`_process`)
        self.midpoints = 0

    # -- input ------------------------------------------------------------------------
    def _push(self, block: SampleBlock) -> None:
        x = np.asarray(block.east_m, dtype=np.float64)
        y = np.asarray(block.north_m, dtype=np.float64)
        if not len(x):
            return
        b = self._buf
        # drop samples that do not move (duplicates of the one before)
        px = b.x[-1][-1] if b.x else self._prev_xy[0]
        py = b.y[-1][-1] if b.y else self._prev_xy[1]
        prev_x = np.concatenate(([px], x[:-1]))
        prev_y = np.concatenate(([py], y[:-1]))
        step = np.hypot(x - prev_x, y - prev_y)
        keep = ~(step <= MIN_CHORD_M)  # NaN (very first sample) is kept
        if not keep.all():
            # a dropped duplicate's coverage (never lower within a lap) goes to the kept
            # sample before it, which is the same point
            cov = np.asarray(block.coverage, dtype=np.float64).copy()
            for i in np.flatnonzero(~keep):
                j = i - 1
                while j >= 0 and not keep[j]:
                    j -= 1
                if j >= 0:
                    cov[j] = max(cov[j], cov[i])
                elif b.c:
                    b.c[-1] = b.c[-1].copy()
                    b.c[-1][-1] = max(b.c[-1][-1], cov[i])
            block = SampleBlock(
                block.t_s[keep], block.north_m[keep], block.east_m[keep], block.down_m[keep],
                cov[keep], block.phase,
            )  # fmt: skip
            x, y, step = x[keep], y[keep], step[keep]
            if not len(x):
                return
        b.x.append(x)
        b.y.append(y)
        b.d.append(np.asarray(block.down_m, dtype=np.float64))
        b.c.append(np.asarray(block.coverage, dtype=np.float64))
        b.ph.append(np.full(len(x), block.phase, dtype=object))
        self._prev_xy = (float(x[-1]), float(y[-1]))
        b.length_m += float(np.nansum(step))

    # -- output -----------------------------------------------------------------------
    def _process(self, final: bool) -> list[SampleBlock]:
        """Profile the buffer and commit its head. The first buffered sample's speed,
        time and tangent are fixed once an earlier window has committed the samples
        before it (its speed is what their last interval's acceleration was made with)."""
        b = self._buf
        if not b.x:
            return []
        x = np.concatenate(b.x)
        y = np.concatenate(b.y)
        d = np.concatenate(b.d)
        c = np.concatenate(b.c)
        ph = np.concatenate(b.ph)
        n = len(x)
        if n == 1:  # a plan of one sample (after a commit the buffer keeps at least 3)
            if not final:
                return []
            self._clear()
            zero = np.zeros(1)
            return self._split(zero.copy(), y, x, d, c, ph, zero, zero, zero, zero)
        tx = np.empty(n)
        ty = np.empty(n)
        rev = np.zeros(n, dtype=np.bool_)
        _tangents(x, y, tx, ty, rev, 0)
        if self._fixed is not None:
            v0, t0, tx[0], ty[0] = self._fixed
            rev[0] = False
        else:
            v0, t0 = 0.0, 0.0
        v = np.empty(n)
        for _ in range(3):
            profile_kernel(
                x, y, tx, ty, rev, v0, self.vmax, self.amax, self.jmax, self.delay,
                *self.free_space.arrays, v,
            )  # fmt: skip
            # an interval between two samples that must both be at rest (reversals, a
            # stop at the start or end, no room ahead) cannot be flown with one constant
            # acceleration: add its midpoint (on the chord, which is free), profile again
            rest = v == 0.0
            gap = np.flatnonzero(rest[:-1] & rest[1:])
            if not final:
                gap = gap[gap < n - 2]  # the buffer's provisional end is decided later
            if not gap.size:
                break
            at = gap + 1
            cx, cy = x[gap + 1] - x[gap], y[gap + 1] - y[gap]
            chord = np.hypot(cx, cy)
            x = np.insert(x, at, 0.5 * (x[gap] + x[gap + 1]))
            y = np.insert(y, at, 0.5 * (y[gap] + y[gap + 1]))
            d = np.insert(d, at, d[gap])
            c = np.insert(c, at, c[gap])
            ph = np.insert(ph, at, ph[gap])
            tx = np.insert(tx, at, cx / chord)
            ty = np.insert(ty, at, cy / chord)
            rev = np.insert(rev, at, False)
            n = len(x)
            v = np.empty(n)
            self.midpoints += int(gap.size)
        t = np.empty(n)
        vx = np.empty(n)
        vy = np.empty(n)
        ax = np.empty(n)
        ay = np.empty(n)
        timing_kernel(x, y, tx, ty, v, t0, t, vx, vy, ax, ay)
        if final:
            m = n
            self._clear()
        else:
            # commit the samples more than ``horizon_m`` of path before the buffer's end;
            # sample m (the first kept) then has its speed fixed
            seg = np.hypot(np.diff(x), np.diff(y))
            remaining = np.concatenate((np.cumsum(seg[::-1])[::-1], [0.0]))
            m = int(np.count_nonzero(remaining > self.horizon_m))
            m = min(m, n - 3)  # so both tangents of the interval after m are final
            if m <= 0:
                return []
            self._fixed = (float(v[m]), float(t[m]), float(tx[m]), float(ty[m]))
            b.x[:] = [x[m:]]
            b.y[:] = [y[m:]]
            b.d[:] = [d[m:]]
            b.c[:] = [c[m:]]
            b.ph[:] = [ph[m:]]
            b.length_m = float(seg[m:].sum())
        sl = slice(0, m)
        return self._split(
            t[sl], y[sl], x[sl], d[sl], c[sl], ph[sl], vy[sl], vx[sl], ay[sl], ax[sl]
        )

    def _clear(self) -> None:
        b = self._buf
        b.x.clear(), b.y.clear(), b.d.clear(), b.c.clear(), b.ph.clear()
        b.length_m = 0.0
        self._fixed = None

    def _block(self, t, n, e, d, c, ph, vn, ve, an, ae) -> SampleBlock:
        self.emitted += len(t)
        if len(t):
            self.t_s = float(t[-1])
        return SampleBlock(
            t_s=t, north_m=n, east_m=e, down_m=d, coverage=c, phase=str(ph[0] or "flow"),
            vn_mps=vn, ve_mps=ve, an_mps2=an, ae_mps2=ae,
        )  # fmt: skip

    def _split(self, t, n, e, d, c, ph, vn, ve, an, ae) -> list[SampleBlock]:
        """One block per run of equal phase, cut at the time limit."""
        if self._t_max < math.inf:
            k = int(np.searchsorted(t, self._t_max, side="right"))
            if k < len(t):
                self.finished = True
                t, n, e, d, c, ph = t[:k], n[:k], e[:k], d[:k], c[:k], ph[:k]
                vn, ve, an, ae = vn[:k], ve[:k], an[:k], ae[:k]
        if not len(t):
            return []
        cuts = np.flatnonzero(ph[1:] != ph[:-1]) + 1
        out = []
        for lo, hi in zip(np.concatenate(([0], cuts)), np.concatenate((cuts, [len(t)])),
                          strict=True):  # fmt: skip
            s = slice(int(lo), int(hi))
            out.append(
                self._block(
                    t[s].copy(), n[s].copy(), e[s].copy(), d[s].copy(), c[s].copy(), ph[s],
                    vn[s].copy(), ve[s].copy(), an[s].copy(), ae[s].copy(),
                )
            )  # fmt: skip
        return out

    def feed(self, block: SampleBlock) -> list[SampleBlock]:
        """Take one path block; return the trajectory blocks that can be committed."""
        if self.finished:
            return []
        self._push(block)
        if self._buf.length_m < self.horizon_m + self.commit_m:
            return []
        return self._process(final=False)

    def flush(self) -> list[SampleBlock]:
        """The path has ended: commit the rest, ending at rest."""
        if self.finished:
            return []
        out = self._process(final=True)
        self.finished = True
        return out

    def record_times(self, times: dict[float, float], block: SampleBlock) -> None:
        """Add to ``times`` the coverage targets first reached in this trajectory block
        (first lap only: a patrol's coverage drops when a new lap starts)."""
        if not self._lap0:
            return
        cov = block.coverage
        prev = np.concatenate(([self._last_cov], cov[:-1]))
        drop = np.flatnonzero(cov < prev - 1e-12)
        k = int(drop[0]) if len(drop) else len(cov)
        record_times_to_target(times, self.stop, block.t_s[:k], cov[:k])
        if len(drop):
            self._lap0 = False
        elif len(cov):
            self._last_cov = float(cov[-1])

    def shape(self, blocks: Iterable[SampleBlock]) -> Iterator[SampleBlock]:
        """Lazily re-time ``blocks`` (see :meth:`feed` / :meth:`flush`)."""
        for block in blocks:
            yield from self.feed(block)
            if self.finished:
                return
        yield from self.flush()


def record_times_to_target(
    times: dict[float, float], stop: StopCondition, t_s: np.ndarray, coverage: np.ndarray
) -> None:
    """Add to ``times`` every target of ``stop`` first reached within this block."""
    if not len(coverage):
        return
    last = float(coverage[-1])  # coverage never falls within a lap: a cheap pre-check
    targets = stop.targets + ((stop.target_coverage,) if stop.target_coverage else ())
    for target in targets:
        if target not in times and last >= target - 1e-12:
            tt = time_to(t_s, coverage, target)
            if tt is not None:
                times[target] = tt
