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

Cost: a commit is one compiled call (:func:`retime_kernel`) on preallocated columns
(chord lengths computed once, when a sample is buffered; phases as integer ids), so the
Python work is per block, not per sample. Two shortcuts leave every bit of the result
as the plain algorithm gives it (``tests/test_trajectory_kernels.py`` compares them):
the envelope ray is not cast while a lower bound of the distance to the nearest edge
(exact at one sample, less the path flown since) exceeds its reach, and the passes skip
the square root of :func:`_up` where an exact test with margins shows the speed limit
wins the ``min`` (:func:`_up_reaches`; most samples cruise at the limit).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator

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


# Rows of the shaper's scratch array (see :func:`retime_kernel`); one column per buffered
# sample, reused from one commit to the next instead of allocated per commit.
_TX, _TY, _BLIM, _KK, _QQ, _B, _V, _T, _VX, _VY, _AX, _AY = range(12)
_ROWS = 12


@njit(cache=True)
def _chords(x, y, n, seg):
    """Chord lengths ``seg[i] = |p[i+1] - p[i]|`` (numpy's ``hypot`` gives the same)."""
    for i in range(n - 1):
        seg[i] = math.hypot(x[i + 1] - x[i], y[i + 1] - y[i])


@njit(cache=True)
def _append_kernel(bx, by, bd, bc, bs, lo, x, y, d, c, px, py):
    """Copy a path block into the buffer's columns from ``lo`` on, with the chord from
    the sample before (``bs``; from (px, py), NaN before the first sample, for the first
    one). False if a sample repeats the one before (the caller then drops it)."""
    for i in range(x.shape[0]):
        qx = px if i == 0 else x[i - 1]
        qy = py if i == 0 else y[i - 1]
        step = math.hypot(x[i] - qx, y[i] - qy)
        if step <= MIN_CHORD_M:
            return False
        j = lo + i
        bx[j] = x[i]
        by[j] = y[i]
        bd[j] = d[i]
        bc[j] = c[i]
        bs[j] = step
    return True


@njit(cache=True)
def _tangents(x, y, seg, n, tx, ty, reverse):
    """Unit bisectors of the chords at every interior sample (chord directions at the
    ends); ``reverse[i]`` where the path turns straight back at i."""
    for i in range(n):
        if i == 0 or i == n - 1:
            j0 = i - 1 if i == n - 1 else i
            L = seg[j0]
            tx[i] = (x[j0 + 1] - x[j0]) / L
            ty[i] = (y[j0 + 1] - y[j0]) / L
            reverse[i] = False
            continue
        la = seg[i - 1]
        lb = seg[i]
        bx = x[i + 1] - x[i]
        by = y[i + 1] - y[i]
        sx = (x[i] - x[i - 1]) / la + bx / lb
        sy = (y[i] - y[i - 1]) / la + by / lb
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
def _edge_distance(x, y, edges):
    """Distance from (x, y) to the nearest free-region edge."""
    best = math.inf
    for k in range(edges.shape[0]):
        ax = edges[k, 0]
        ay = edges[k, 1]
        ex = edges[k, 2] - ax
        ey = edges[k, 3] - ay
        L2 = ex * ex + ey * ey
        u = ((x - ax) * ex + (y - ay) * ey) / L2 if L2 > 0.0 else 0.0
        u = min(max(u, 0.0), 1.0)
        dx = ax + u * ex - x
        dy = ay + u * ey - y
        best = min(best, dx * dx + dy * dy)
    return math.sqrt(best)


#: slack (m) of the envelope's distance test: far above the rounding of the ray cast
_CLEAR_M = 1e-5


@njit(cache=True)
def _up(b: float, k: float, q: float) -> float:
    """Largest b' >= b with (b' - b)^2 + q b'^2 <= k^2 (b, b' squared speeds)."""
    disc = k * k * (1.0 + q) - q * b * b
    if disc < 0.0:
        disc = 0.0
    return (b + math.sqrt(disc)) / (1.0 + q)


@njit(cache=True)
def _up_reaches(b: float, k: float, q: float, B: float) -> bool:
    """True only if ``_up(b, k, q) >= B`` as computed (then ``min(B, _up(b, k, q))`` is
    B): ``(b + sqrt(disc)) / (1 + q) >= B`` tested without the square root and the
    division, with a margin (1e-12 on B, 1e-9 on the squares) far above their rounding
    (3 ulp). False when unsure; the caller then computes ``_up``. This keeps the long
    dependency chain of square roots and divisions out of the passes wherever the speed
    sits at its limit (cruise), and the speeds bit for bit."""
    h = B * (1.0 + q) * (1.0 + 1e-12) - b
    if h <= 0.0:
        return True
    disc = k * k * (1.0 + q) - q * b * b  # as in _up
    return disc >= h * h * (1.0 + 1e-9)


@njit(cache=True)
def profile_kernel(
    x, y, seg, tx, ty, reverse, n, v0, vmax, amax, jmax, delay, edges, bstart, bidx, bmeta,
    blim, kk, qq, b, out_v,
):  # fmt: skip
    """Time-optimal speeds ``out_v[:n]`` along the polyline (x, y) with chord lengths
    ``seg`` and unit tangents (tx, ty): ``out_v[0] = v0`` (fixed), ``out_v[n-1] = 0``
    (terminal stop); ``blim``, ``kk``, ``qq``, ``b`` are scratch.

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

    The braking envelope is cast from the interior samples only: the first sample's
    speed is given and the last one's is 0, so their envelopes bound nothing.
    """
    reach = stopping_distance_kernel(vmax, amax, jmax, delay) + 1.0
    # a lower bound of the distance to the nearest edge, minus the envelope's reach: while
    # it is positive the envelope cannot meet an edge and its ray is not cast (exact
    # distance at a sample, then less the path length flown since). A distance that
    # falls short by some metres cannot clear the reach before that much more path has
    # been flown (it grows at most as fast): ``wait``, so near walls it is not
    # recomputed at every sample
    clear = -1.0
    wait = 0.0
    for i in range(n):
        lim = 0.0 if reverse[i] else vmax
        if lim > 0.0 and 0 < i < n - 1:  # braking envelope along the tangent
            if clear <= 0.0 and wait <= 0.0:
                clear = _edge_distance(x[i], y[i], edges) - reach - _CLEAR_M
                wait = -clear
            if clear <= 0.0:
                k, t = first_crossing(
                    x[i], y[i], x[i] + tx[i] * reach, y[i] + ty[i] * reach, edges, bstart,
                    bidx, bmeta, -1,
                )  # fmt: skip
                if k >= 0:
                    room = t * reach * (1.0 - 1e-9) - 1e-9
                    lim = min(lim, _speed_for_distance(room, amax, jmax, delay))
        blim[i] = lim * lim
        if i + 1 < n:
            clear -= seg[i]
            wait -= seg[i]
            c = tx[i] * tx[i + 1] + ty[i] * ty[i + 1]
            kk[i] = 2.0 * seg[i] * amax * _SLACK
            qq[i] = max(8.0 * (1.0 - c), 0.0)
    for i in range(n - 1):  # the friction circle caps both ends of a sharp interval
        if qq[i] > 0.0:
            cap = kk[i] / math.sqrt(qq[i])
            blim[i] = min(blim[i], cap)
            blim[i + 1] = min(blim[i + 1], cap)
    b[0] = v0 * v0
    blim[n - 1] = 0.0
    for i in range(n - 1):  # forward: accelerate as hard as the budget allows
        lim = blim[i + 1]
        if _up_reaches(b[i], kk[i], qq[i], lim):
            b[i + 1] = lim
        else:
            b[i + 1] = min(lim, _up(b[i], kk[i], qq[i]))
    for i in range(n - 2, 0, -1):  # backward: brake in time for what follows
        if not _up_reaches(b[i + 1], kk[i], qq[i], b[i]):
            b[i] = min(b[i], _up(b[i + 1], kk[i], qq[i]))
    out_v[0] = v0
    for i in range(1, n):
        out_v[i] = math.sqrt(b[i])


@njit(cache=True)
def timing_kernel(seg, tx, ty, v, n, t0, out_t, out_vx, out_vy, out_ax, out_ay):
    """Time stamps, velocities and interval accelerations from the speeds ``v``."""
    out_t[0] = t0
    for i in range(n):
        out_vx[i] = v[i] * tx[i]
        out_vy[i] = v[i] * ty[i]
    for i in range(n - 1):
        s = v[i] + v[i + 1]
        dt = 2.0 * seg[i] / s if s > 0.0 else math.inf
        out_t[i + 1] = out_t[i] + dt
        out_ax[i] = (out_vx[i + 1] - out_vx[i]) / dt
        out_ay[i] = (out_vy[i + 1] - out_vy[i]) / dt
    out_ax[n - 1] = 0.0
    out_ay[n - 1] = 0.0


@njit(cache=True)
def _rest_gaps(v, n, final):
    """Intervals whose two ends are both at rest (the buffer's last one only if final)."""
    count = 0
    last = n - 1 if final else n - 2
    for i in range(last):
        if v[i] == 0.0 and v[i + 1] == 0.0:
            count += 1
    return count


@njit(cache=True)
def _commit_count(seg, n, horizon):
    """How many samples lie more than ``horizon`` of path before the buffer's end (the
    path length after sample i summed from the end, as ``cumsum`` of the reversed chords
    does)."""
    r = 0.0
    for i in range(n - 2, -1, -1):
        r += seg[i]
        if not r > horizon:
            continue
        return i + 1  # r grows towards the start: every sample before i is farther
    return 0


@njit(cache=True)
def retime_kernel(
    x, y, seg, n, tangents, final, fixed, v0, t0, ftx, fty, vmax, amax, jmax, delay,
    horizon, edges, bstart, bidx, bmeta, w, rev,
):  # fmt: skip
    """One commit's work on the ``n`` buffered samples with chord lengths ``seg``, in one
    compiled call: tangents (unless ``tangents`` is False: kept from the caller, chords
    computed here), speed profile. If two samples at rest follow each other (see
    :meth:`TrajectoryShaper._process`), returns ``(number of such intervals, 0)`` with
    the speeds in ``w[_V]`` and stops there; else also the timing, and returns
    ``(0, m)`` with m the samples to commit (all if final; at most n - 3 otherwise).
    Results are in the rows of ``w`` and in ``rev``."""
    tx = w[_TX]
    ty = w[_TY]
    v = w[_V]
    if not tangents:
        _chords(x, y, n, seg)
    else:
        _tangents(x, y, seg, n, tx, ty, rev)
        if fixed:
            tx[0] = ftx
            ty[0] = fty
            rev[0] = False
    profile_kernel(
        x, y, seg, tx, ty, rev, n, v0, vmax, amax, jmax, delay, edges, bstart, bidx, bmeta,
        w[_BLIM], w[_KK], w[_QQ], w[_B], v,
    )  # fmt: skip
    gaps = _rest_gaps(v, n, final)
    if gaps:
        return gaps, 0
    timing_kernel(seg, tx, ty, v, n, t0, w[_T], w[_VX], w[_VY], w[_AX], w[_AY])
    if final:
        return 0, n
    return 0, min(_commit_count(seg, n, horizon), n - 3)


class _Buffer:
    """Samples not yet committed (index 0 is the last committed sample, once any is), in
    preallocated columns that grow by doubling; phases as small integer ids."""

    def __init__(self, capacity: int = 2048) -> None:
        self.x = np.empty(capacity)
        self.y = np.empty(capacity)
        self.d = np.empty(capacity)
        self.c = np.empty(capacity)
        self.ph = np.empty(capacity, dtype=np.int32)
        #: chord from the sample before (the first one's is not used)
        self.s = np.empty(capacity)
        self.n = 0
        self.length_m = 0.0

    def reserve(self, n: int) -> None:
        """Room for ``n`` samples (capacity doubled as needed, buffered samples kept)."""
        cap = len(self.x)
        if n <= cap:
            return
        while cap < n:
            cap *= 2
        for name in ("x", "y", "d", "c", "ph", "s"):
            old = getattr(self, name)
            new = np.empty(cap, dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def append(self, x, y, d, c, ph: int, s) -> None:
        k = len(x)
        lo = self.n
        self.reserve(lo + k)
        hi = lo + k
        self.x[lo:hi] = x
        self.y[lo:hi] = y
        self.d[lo:hi] = d
        self.c[lo:hi] = c
        self.ph[lo:hi] = ph
        self.s[lo:hi] = s
        self.n = hi

    def replace(self, x, y, d, c, ph, seg) -> None:
        """The buffer becomes these columns (``seg``: the chords between them)."""
        self.n = 0
        k = len(x)
        self.reserve(k)
        self.x[:k], self.y[:k], self.d[:k], self.c[:k], self.ph[:k] = x, y, d, c, ph
        self.s[1:k] = seg
        self.n = k

    def drop_head(self, m: int) -> None:
        """Forget the first ``m`` samples (committed)."""
        k = self.n - m
        for a in (self.x, self.y, self.d, self.c, self.ph, self.s):
            a[:k] = a[m : self.n]
        self.n = k

    def clear(self) -> None:
        self.n = 0
        self.length_m = 0.0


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
        # scratch columns of the compiled re-timing (rows _TX.._AY) and reversal flags
        self._work = np.empty((_ROWS, len(self._buf.x)))
        self._rev = np.empty(len(self._buf.x), dtype=np.bool_)
        # phase names by id (the buffer holds ids), and ids by name
        self._phases: list = []
        self._phase_ids: dict = {}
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
    def _phase_id(self, phase) -> int:
        pid = self._phase_ids.get(phase)
        if pid is None:
            pid = self._phase_ids[phase] = len(self._phases)
            self._phases.append(phase)
        return pid

    def _push(self, block: SampleBlock) -> None:
        x = np.asarray(block.east_m, dtype=np.float64)
        y = np.asarray(block.north_m, dtype=np.float64)
        k = len(x)
        if not k:
            return
        b = self._buf
        # the previous point is the last buffered sample (NaN before the first)
        px, py = self._prev_xy
        d = np.asarray(block.down_m, dtype=np.float64)
        c = np.asarray(block.coverage, dtype=np.float64)
        lo = b.n
        b.reserve(lo + k)
        if _append_kernel(b.x, b.y, b.d, b.c, b.s, lo, x, y, d, c, px, py):
            b.ph[lo : lo + k] = self._phase_id(block.phase)
            b.n = lo + k
            self._prev_xy = (float(x[-1]), float(y[-1]))
            total = float(b.s[lo : lo + k].sum())
            if math.isnan(total):  # the very first sample has no step
                total = float(np.nansum(b.s[lo : lo + k]))
            b.length_m += total
            return
        # drop samples that do not move (duplicates of the one before)
        dx = np.empty(k)
        dy = np.empty(k)
        dx[0] = x[0] - px
        dy[0] = y[0] - py
        np.subtract(x[1:], x[:-1], out=dx[1:])
        np.subtract(y[1:], y[:-1], out=dy[1:])
        step = np.hypot(dx, dy)
        keep = ~(step <= MIN_CHORD_M)  # NaN (very first sample) is kept
        cov = block.coverage
        down = block.down_m
        if not keep.all():
            # a dropped duplicate's coverage (never lower within a lap) goes to the kept
            # sample before it, which is the same point
            cov = np.asarray(cov, dtype=np.float64).copy()
            for i in np.flatnonzero(~keep):
                j = i - 1
                while j >= 0 and not keep[j]:
                    j -= 1
                if j >= 0:
                    cov[j] = max(cov[j], cov[i])
                elif b.n:
                    b.c[b.n - 1] = max(b.c[b.n - 1], cov[i])
            x, y, step = x[keep], y[keep], step[keep]
            cov, down = cov[keep], np.asarray(down)[keep]
            if not len(x):
                return
        # chords between the samples kept (a dropped duplicate's step is not one)
        chord = np.hypot(x - np.concatenate(([px], x[:-1])), y - np.concatenate(([py], y[:-1])))
        b.append(x, y, down, cov, self._phase_id(block.phase), chord)
        self._prev_xy = (float(x[-1]), float(y[-1]))
        total = float(step.sum())
        if math.isnan(total):  # the very first sample has no step
            total = float(np.nansum(step))
        b.length_m += total

    # -- output -----------------------------------------------------------------------
    def _scratch(self, n: int) -> None:
        if self._work.shape[1] < n:
            cap = max(n, 2 * self._work.shape[1])
            self._work = np.empty((_ROWS, cap))
            self._rev = np.empty(cap, dtype=np.bool_)

    def _process(self, final: bool) -> list[SampleBlock]:
        """Profile the buffer and commit its head. The first buffered sample's speed,
        time and tangent are fixed once an earlier window has committed the samples
        before it (its speed is what their last interval's acceleration was made with).

        The work is one compiled call (:func:`retime_kernel`) on the buffer's columns;
        only the rare interval between two samples at rest comes back here, to get its
        chord midpoint."""
        b = self._buf
        n = b.n
        if not n:
            return []
        x, y, d, c, ph, seg = b.x[:n], b.y[:n], b.d[:n], b.c[:n], b.ph[:n], b.s[1:n]
        if n == 1:  # a plan of one sample (after a commit the buffer keeps at least 3)
            if not final:
                return []
            x, y, d, c, ph = x.copy(), y.copy(), d.copy(), c.copy(), ph.copy()
            self._clear()
            zero = np.zeros(1)
            return self._split(zero.copy(), y, x, d, c, ph, zero, zero, zero, zero)
        if self._fixed is not None:
            v0, t0, ftx, fty = self._fixed
            fixed = True
        else:
            v0, t0, ftx, fty = 0.0, 0.0, 0.0, 0.0
            fixed = False
        self._scratch(n)
        w, rev = self._work, self._rev
        args = (self.vmax, self.amax, self.jmax, self.delay, self.horizon_m,
                *self.free_space.arrays, w, rev)  # fmt: skip
        gaps, m = retime_kernel(x, y, seg, n, True, final, fixed, v0, t0, ftx, fty, *args)
        inserted = False
        for it in range(3):
            if not gaps:
                break
            # an interval between two samples that must both be at rest (reversals, a
            # stop at the start or end, no room ahead) cannot be flown with one constant
            # acceleration: add its midpoint (on the chord, which is free), profile again
            v = w[_V, :n]
            rest = v == 0.0
            gap = np.flatnonzero(rest[:-1] & rest[1:])
            if not final:
                gap = gap[gap < n - 2]  # the buffer's provisional end is decided later
            at = gap + 1
            cx, cy = x[gap + 1] - x[gap], y[gap + 1] - y[gap]
            chord = np.hypot(cx, cy)
            tx = np.insert(w[_TX, :n], at, cx / chord)
            ty = np.insert(w[_TY, :n], at, cy / chord)
            r = np.insert(rev[:n], at, False)
            x = np.insert(x, at, 0.5 * (x[gap] + x[gap + 1]))
            y = np.insert(y, at, 0.5 * (y[gap] + y[gap + 1]))
            d = np.insert(d, at, d[gap])
            c = np.insert(c, at, c[gap])
            ph = np.insert(ph, at, ph[gap])
            n = len(x)
            self.midpoints += int(gap.size)
            inserted = True
            self._scratch(n)
            w, rev = self._work, self._rev
            w[_TX, :n], w[_TY, :n], rev[:n] = tx, ty, r
            args = (*args[:-2], w, rev)
            seg = np.empty(n - 1)  # the chords, computed by the kernel
            gaps, m = retime_kernel(x, y, seg, n, False, final, fixed, v0, t0, ftx, fty, *args)
            if it == 2 and gaps:  # still at rest twice in a row: time it as it is
                m = n if final else min(_commit_count(seg, n, self.horizon_m), n - 3)
                timing_kernel(seg, w[_TX], w[_TY], w[_V], n, t0,
                              w[_T], w[_VX], w[_VY], w[_AX], w[_AY])  # fmt: skip
        if final:
            m = n
        elif m <= 0:
            return []
        sl = slice(0, m)
        out = self._split(
            w[_T, sl], y[sl], x[sl], d[sl], c[sl], ph[sl], w[_VY, sl], w[_VX, sl],
            w[_AY, sl], w[_AX, sl],
        )  # fmt: skip
        if final:
            self._clear()
            return out
        # sample m (the first kept) now has its speed fixed
        self._fixed = (float(w[_V, m]), float(w[_T, m]), float(w[_TX, m]), float(w[_TY, m]))
        length_m = float(seg[m:].sum())
        if inserted:
            b.replace(x[m:], y[m:], d[m:], c[m:], ph[m:], seg[m:])
        else:
            b.drop_head(m)
        b.length_m = length_m
        return out

    def _clear(self) -> None:
        self._buf.clear()
        self._fixed = None

    def _block(self, t, n, e, d, c, ph, vn, ve, an, ae) -> SampleBlock:
        self.emitted += len(t)
        if len(t):
            self.t_s = float(t[-1])
        return SampleBlock(
            t_s=t, north_m=n, east_m=e, down_m=d, coverage=c,
            phase=str(self._phases[ph] or "flow"), vn_mps=vn, ve_mps=ve, an_mps2=an,
            ae_mps2=ae,
        )  # fmt: skip

    def _split(self, t, n, e, d, c, ph, vn, ve, an, ae) -> list[SampleBlock]:
        """One block per run of equal phase, cut at the time limit (copies: the columns
        given are views of the shaper's buffers)."""
        k = len(t)
        if self._t_max < math.inf:
            k = int(np.searchsorted(t, self._t_max, side="right"))
            if k < len(t):
                self.finished = True
        if not k:
            return []
        cuts = np.flatnonzero(ph[1:k] != ph[: k - 1]) + 1
        if not len(cuts):
            return [self._block(t[:k].copy(), n[:k].copy(), e[:k].copy(), d[:k].copy(),
                                c[:k].copy(), int(ph[0]), vn[:k].copy(), ve[:k].copy(),
                                an[:k].copy(), ae[:k].copy())]  # fmt: skip
        out = []
        for lo, hi in zip(np.concatenate(([0], cuts)), np.concatenate((cuts, [k])),
                          strict=True):  # fmt: skip
            s = slice(int(lo), int(hi))
            out.append(
                self._block(
                    t[s].copy(), n[s].copy(), e[s].copy(), d[s].copy(), c[s].copy(),
                    int(ph[s.start]), vn[s].copy(), ve[s].copy(), an[s].copy(), ae[s].copy(),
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
        if not len(cov):
            return
        # the first sample whose coverage is lower than the one before (a new lap)
        if cov[0] < self._last_cov - 1e-12:
            k = 0
        else:
            drop = np.flatnonzero(cov[1:] < cov[:-1] - 1e-12)
            k = int(drop[0]) + 1 if len(drop) else len(cov)
        record_times_to_target(times, self.stop, block.t_s[:k], cov[:k])
        if k < len(cov):
            self._lap0 = False
        else:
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
