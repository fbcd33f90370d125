"""The chaotic transit line between zones (thesis Sec. 4.2, eq. 4.2, and Sec. 5.2.2).

When map zoning decides to leave the current zone, the robot does not fly a straight
line to the next zone (an observer could predict it): it flies a *chaotic line* made
from a discrete chaotic map (Logistic or Henon), in three steps (thesis Sec. 4.2):

1. ``m = ceil(d / (v * dt))`` map iterations, ``d`` the straight distance, ``dt = 0.1 s``;
2. the robot model of eq. 2.4 turns each iterate into a step:
   ``theta_n = pi * s_n + sign * pi / 2``, ``X_{n+1} = X_n + v dt cos theta_n``,
   ``Y_{n+1} = Y_n + v dt sin theta_n``, starting at the robot's position;
3. a linear correction (MATLAB ``linspace``, eq. 4.2) ``X'_n = X_n + X^_n`` with
   ``X^_n = (n / m) * (goal - X_m)`` so that the line starts at the robot and ends
   exactly at the goal (the chosen zone's midpoint).

Obstacles (thesis Sec. 5.2.2, Fig. 5.1): the line is checked segment by segment against
the planner's free region; at the first segment that leaves it, the points from there
on are removed, the crossing point is pushed back into the free region by ``fo = 0.1 m``
(eq. 5.2), the line is rebuilt from the pushed point to the goal and one *hit* is
counted. After ``th`` hits the zone is given up (the caller tries the next one).

Flyability (ours, docs/hybrid.md): the thesis' corrected line can move faster than ``v`` (each
step is ``v dt`` plus the correction). We keep its shape and re-time it: every segment
takes ``length / v``, so the speed is exactly ``v``; zero-length segments are dropped.
The path starts at the robot's current position (that point is not repeated) and every
point and segment lies in the free region, so the planner's safety invariant holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from uavchaos.planning.freespace import FreeSpace, first_crossing, point_in_free
from uavchaos.planning.techniques.contract import PlannerView
from uavchaos.systems import get_system
from uavchaos.systems.dispatch import map_id, map_step

#: Push-out distance of a point that entered an obstacle (thesis Sec. 5.2.2: fo = 0.1 m).
PUSH_OUT_M = 0.1


@njit(cache=True)
def map_walk(sid, state, p, index, sign, step_m, x0, y0, m, out_x, out_y):
    """Eq. 2.4: ``m`` iterations of the map with id ``sid`` (:data:`MAP_IDS`) as robot
    steps of ``step_m`` from (x0, y0).

    ``state`` is advanced in place. Returns False if the map orbit diverged.
    """
    nxt = np.empty(state.shape[0])
    x = x0
    y = y0
    for k in range(m):
        map_step(sid, state, p, nxt)
        for i in range(state.shape[0]):
            state[i] = nxt[i]
        s = state[index]
        if not math.isfinite(s) or abs(s) > 1e6:
            return False
        theta = math.pi * s + sign * 0.5 * math.pi
        x += step_m * math.cos(theta)
        y += step_m * math.sin(theta)
        out_x[k] = x
        out_y[k] = y
    return True


@njit(cache=True)
def first_blocked(xs, ys, edges, bstart, bidx, bmeta):
    """First segment (k-1 -> k) of a polyline leaving the free region.

    Returns (k, edge, t): the index of the segment's end point, the free-region edge it
    crosses and where along the segment (t in [0, 1]); k = -1 if the polyline is free.
    """
    for k in range(1, xs.shape[0]):
        e, t = first_crossing(xs[k - 1], ys[k - 1], xs[k], ys[k], edges, bstart, bidx, bmeta, -1)
        if e >= 0:
            return k, e, t
    return -1, -1, 0.0


@njit(cache=True)
def _line_into(sid, state, initial, p, index, sign, step_m, x0, y0, gx, gy):
    """Steps 1-3 of the module doc, compiled (see :func:`chaotic_line`). ``sign`` 0 means
    "toward" (see :class:`MapWalker`)."""
    d = math.hypot(gx - x0, gy - y0)
    m = max(1, int(math.ceil(d / step_m - 1e-9)))
    if sign == 0.0:
        sign = -1.0 if gx >= x0 else 1.0
    xs = np.empty(m)
    ys = np.empty(m)
    if not map_walk(sid, state, p, index, sign, step_m, x0, y0, m, xs, ys):
        state[:] = initial  # a diverged map orbit (never for Logistic r = 4): restart it
        map_walk(sid, state, p, index, sign, step_m, x0, y0, m, xs, ys)
    cx = gx - xs[m - 1]
    cy = gy - ys[m - 1]
    for k in range(m):
        frac = (k + 1) / m  # linspace correction (eq. 4.2)
        xs[k] = xs[k] + frac * cx
        ys[k] = ys[k] + frac * cy
    xs[m - 1] = gx
    ys[m - 1] = gy
    return xs, ys


@njit(cache=True)
def push_out(edges, edge, cx, cy, fo_m):
    """Eq. 5.2: move a point on the free region's edge ``fo_m`` into the free side."""
    ex = edges[edge, 2] - edges[edge, 0]
    ey = edges[edge, 3] - edges[edge, 1]
    L = math.hypot(ex, ey)
    return cx - fo_m * ey / L, cy + fo_m * ex / L  # left normal = free side


@njit(cache=True)
def _append(buf, n, vals, count):
    if n + count > buf.shape[0]:
        grown = np.empty(max(2 * buf.shape[0], n + count))
        grown[:n] = buf[:n]
        buf = grown
    buf[n : n + count] = vals[:count]
    return buf


@njit(cache=True)
def transit_kernel(
    sid, state, initial, p, index, sign, step_m, x0, y0, gx, gy, edges, bstart,
    bidx, bmeta, hit_threshold, fo_m, max_points,
):  # fmt: skip
    """:func:`plan_transit` in one compiled call: returns (xs, ys, reached, hits)."""
    out_x = np.empty(64)
    out_y = np.empty(64)
    n = 0
    n_pts = 0
    hits = 0
    cx0 = x0
    cy0 = y0
    while True:
        xs, ys = _line_into(sid, state, initial, p, index, sign, step_m, cx0, cy0, gx, gy)
        m = xs.shape[0]
        px = np.empty(m + 1)
        py = np.empty(m + 1)
        px[0] = cx0
        py[0] = cy0
        px[1:] = xs
        py[1:] = ys
        k, e, t = first_blocked(px, py, edges, bstart, bidx, bmeta)
        if k < 0:
            bad = -1
            for q in range(m):  # belt and braces: a point on an edge
                if point_in_free(xs[q], ys[q], edges, bstart, bidx, bmeta) != 1:
                    bad = q
                    break
            if bad < 0:
                out_x = _append(out_x, n, xs, m)
                out_y = _append(out_y, n, ys, m)
                n += m
                return out_x[:n], out_y[:n], True, hits
            k = bad + 1
            e = -1
        # keep the free part, push the crossing point out (eq. 5.2), rebuild from there
        hits += 1
        keep = k - 1
        out_x = _append(out_x, n, xs, keep)
        out_y = _append(out_y, n, ys, keep)
        n += keep
        lx = px[k - 1]
        ly = py[k - 1]
        if e >= 0:
            ccx = lx + t * (px[k] - lx)
            ccy = ly + t * (py[k] - ly)
            qx, qy = push_out(edges, e, ccx, ccy, fo_m)
            f, _ = first_crossing(lx, ly, qx, qy, edges, bstart, bidx, bmeta, -1)
            if f < 0 and point_in_free(qx, qy, edges, bstart, bidx, bmeta) != 0:
                pt = np.empty(1)
                pt[0] = qx
                out_x = _append(out_x, n, pt, 1)
                pt[0] = qy
                out_y = _append(out_y, n, pt, 1)
                n += 1
                keep += 1
        n_pts += keep
        if keep:
            cx0 = out_x[n - 1]
            cy0 = out_y[n - 1]
        if hits >= hit_threshold or n_pts >= max_points:
            return out_x[:n], out_y[:n], False, hits


@njit(cache=True)
def retime_kernel(xs, ys, x0, y0, t0_s, speed_mps):
    """:func:`retime` compiled: (xs, ys, t) without the zero-length segments."""
    n = xs.shape[0]
    ox = np.empty(n)
    oy = np.empty(n)
    ot = np.empty(n)
    k = 0
    acc = 0.0
    lx = x0
    ly = y0
    for q in range(n):
        seg = math.hypot(xs[q] - lx, ys[q] - ly)
        lx = xs[q]
        ly = ys[q]
        if seg > 1e-9:
            acc += seg
            ox[k] = xs[q]
            oy[k] = ys[q]
            ot[k] = t0_s + acc / speed_mps
            k += 1
    return ox[:k], oy[:k], ot[:k]


def chaotic_line(
    walker: MapWalker, start_xy: tuple[float, float], goal_xy: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Steps 1-3 above: the corrected chaotic line from ``start_xy`` to ``goal_xy``.

    Returns the points after the start (x = east, y = north); the last is the goal.
    Advances the walker's map state.
    """
    return _line_into(*walker.kernel_args, *start_xy, *goal_xy)


@dataclass
class MapWalker:
    """A discrete chaotic map driving the transit robot model (eq. 2.4).

    ``sign`` of the pi/2 term: ``"toward"`` (ours, default) picks +1 when the goal lies
    west of the robot and -1 when east, so that the map's mean drift (cos theta has the
    sign of -sign for the Logistic map) points towards the goal and the correction of
    eq. 4.2 stays small; ``+1``/``-1`` fix it (the thesis ties the sign to the nearest
    boundary, which for a line between two interior points is undefined).
    """

    system: str
    index: int  # 0-based coordinate of the map state that drives theta
    state: np.ndarray
    step_m: float
    sign: str | int = "toward"
    _cls: type = field(init=False, repr=False)
    _p: np.ndarray = field(init=False, repr=False)
    _initial: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._cls = get_system(self.system)
        self._p = self._cls.params_array(None)
        self.state = np.asarray(self.state, dtype=np.float64).copy()
        self._initial = self.state.copy()

    @property
    def kernel_args(self) -> tuple:
        """(map id, state, initial state, parameters, index, sign, step_m) as the
        compiled kernels take them; sign 0.0 stands for ``"toward"``."""
        sign = 0.0 if self.sign == "toward" else float(self.sign)
        sid = map_id(self.system)
        return (sid, self.state, self._initial, self._p, self.index, sign, self.step_m)


def make_walker(
    map_name: str,
    seed: int | None,
    speed_mps: float,
    dt_s: float,
    sign: str | int = "toward",
    step_m: float | None = None,
) -> MapWalker:
    """The transit map from its thesis initial state, perturbed by ``seed`` (as flows).
    Each map iterate is one step of ``step_m`` (default ``speed_mps * dt_s``, the
    thesis' eq. 2.4)."""
    cls = get_system(map_name)
    state = np.asarray(cls.initial_state, dtype=np.float64).copy()
    if seed is not None:
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7A2]))
        state = state + rng.uniform(-0.02, 0.02, size=state.shape)
        if map_name == "logistic":
            state = np.clip(state, 1e-3, 1 - 1e-3)
    return MapWalker(map_name, 0, state, speed_mps * dt_s if step_m is None else step_m, sign)


@dataclass
class TransitLeg:
    """The outcome of :func:`plan_transit`: the points flown and whether the goal was met."""

    xs: np.ndarray
    ys: np.ndarray
    reached: bool
    hits: int


def plan_transit(
    fs: FreeSpace,
    walker: MapWalker,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    hit_threshold: int,
    fo_m: float = PUSH_OUT_M,
    max_points: int | None = None,
) -> TransitLeg:
    """The chaotic line with the obstacle procedure of Sec. 5.2.2 (see module doc), one
    compiled call (:func:`transit_kernel`).

    The returned points exclude ``start_xy``; every segment from ``start_xy`` on lies in
    the free region. When the goal is not reached (``hit_threshold`` hits, or the point
    budget ``max_points`` is spent), the points flown until the last push-out are kept:
    the robot has flown them.
    """
    if max_points is None:
        minx, miny, maxx, maxy = fs.bounds
        max_points = int(20 * math.hypot(maxx - minx, maxy - miny) / walker.step_m) + 100
    xs, ys, reached, hits = transit_kernel(
        *walker.kernel_args, float(start_xy[0]), float(start_xy[1]), float(goal_xy[0]),
        float(goal_xy[1]), *fs.arrays, int(hit_threshold), float(fo_m), int(max_points),
    )  # fmt: skip
    return TransitLeg(xs, ys, bool(reached), int(hits))


def retime(
    xs: np.ndarray, ys: np.ndarray, start_xy: tuple[float, float], t0_s: float, speed_mps: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time-stamp a path from ``start_xy`` at exactly ``speed_mps`` (flyability).

    Zero-length segments are dropped so that time stamps strictly increase.
    """
    return retime_kernel(
        np.ascontiguousarray(xs, dtype=np.float64),
        np.ascontiguousarray(ys, dtype=np.float64),
        float(start_xy[0]), float(start_xy[1]), float(t0_s), float(speed_mps),
    )  # fmt: skip


def densify(
    xs: np.ndarray, ys: np.ndarray, start_xy: tuple[float, float], max_step_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Split every segment of the path from ``start_xy`` longer than ``max_step_m`` into
    equal straight pieces (the same path, sampled densely enough for coverage and
    streaming)."""
    px = np.concatenate(([start_xy[0]], xs))
    py = np.concatenate(([start_xy[1]], ys))
    seg = np.hypot(np.diff(px), np.diff(py))
    n = np.maximum(1, np.ceil(seg / max_step_m - 1e-9).astype(np.int64))
    if np.all(n == 1):
        return xs, ys
    k = np.repeat(np.arange(len(seg)), n)
    frac = (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n) + 1) / np.repeat(n, n)
    return px[k] + frac * np.diff(px)[k], py[k] + frac * np.diff(py)[k]


def fly(
    planner: PlannerView,
    xs: np.ndarray,
    ys: np.ndarray,
    chunk: int = 256,
    phase: str = "transit",
    max_step_m: float | None = None,
):
    """Emit a free path (x = east, y = north) through ``planner.emit_path`` in chunks,
    re-timed at the vehicle speed, stopping early when the planner's stop condition
    (coverage target or time limit) is met. Yields the blocks. ``max_step_m``: split
    longer segments (a line made of coarse steps)."""
    if xs.shape[0] == 0:
        return
    start = (float(planner.pos[0]), float(planner.pos[1]))
    if max_step_m is not None:
        xs, ys = densify(xs, ys, start, max_step_m)
    xs, ys, t = retime(xs, ys, start, planner.t_s, planner.vehicle.speed_mps)
    t_max = planner.time_limit_s
    for i in range(0, xs.shape[0], chunk):
        cx, cy, ct = xs[i : i + chunk], ys[i : i + chunk], t[i : i + chunk]
        if ct[-1] > t_max:
            n = int(np.searchsorted(ct, t_max, side="right")) + 1
            cx, cy, ct = cx[:n], cy[:n], ct[:n]
        yield planner.emit_path(cy, cx, ct, phase=phase)
        if planner.stopped():
            return
