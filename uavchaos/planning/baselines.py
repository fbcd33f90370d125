"""Baseline coverage planners on the same environments, rules and value types.

Each baseline is a lazy planner with ``blocks()`` (an iterator of
:class:`~uavchaos.planning.types.SampleBlock`) and ``run()`` (a
:class:`~uavchaos.planning.planner.PlanResult`), flies at ``speed_mps`` at most, and keeps
every sample in the same free region as the chaotic planners
(:func:`uavchaos.planning.freespace.build_free_space`: the area eroded by the boundary
offset minus the obstacles inflated by the clearance). Coverage is counted by the same
:class:`~uavchaos.planning.coverage.CoverageGrid`.

- :class:`BoustrophedonPlanner`: the back-and-forth lawnmower sweep (Choset & Pignon,
  "Coverage path planning: the boustrophedon cellular decomposition", FSR 1997; Galceran
  & Carreras, "A survey on coverage path planning for robotics", RAS 61(12), 2013).
  Lanes one swath apart (the cell size for the thesis model, the sensor diameter for the
  footprint model) are clipped to the free region; the sweep greedily takes the nearest
  unswept lane interval and reaches it along the shortest path of the free region's
  visibility graph (Lozano-Perez & Wesley, CACM 22(10), 1979). PyPI's ``opencoverage``
  0.2.0 (alpha) plans camera-driven survey sweeps over obstacle-free polygons in
  geodetic coordinates, so it does not fit the obstacle presets; this is our own.
- :class:`WalkPlanner` ``kind="random"``: a random walk that draws a new uniform heading
  every ``turn_s`` (2 s); ``kind="levy"``: a Levy walk, straight legs of Pareto length
  ``p(l) ~ l^-mu`` (``mu = 2``, the optimal-search exponent of Viswanathan et al.,
  Nature 401, 1999) from ``levy_min_m``, truncated at the area's diagonal, uniform
  headings. Both mirror off the free region's edges exactly like the chaotic planners.

:func:`lower_bound_s` is the time a perfect sweep would need: free area / (swath x v).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from numba import njit
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, MultiLineString, Polygon

from uavchaos.errors import InvalidInputError
from uavchaos.planning.coverage import CoverageGrid, mark_segment
from uavchaos.planning.environment import Environment
from uavchaos.planning.freespace import FreeSpace, build_free_space, mirror_move, segment_is_free
from uavchaos.planning.planner import PlanResult, approach_leg
from uavchaos.planning.trajectory import TrajectoryShaper, record_times_to_target
from uavchaos.planning.types import SampleBlock, Sensor, StopCondition, Vehicle

BLOCK_STEPS = 1001


def swath_m(sensor: Sensor) -> float:
    """Width one pass covers: the cell (thesis model) or the sensor's diameter."""
    return sensor.cell_size_m if sensor.model == "thesis" else 2.0 * sensor.range_m


def lower_bound_s(env: Environment, sensor: Sensor, vehicle: Vehicle, target: float = 1.0) -> float:
    """``target`` x free area / (swath x speed): no planner can cover faster."""
    grid = CoverageGrid(env, sensor)
    area = grid.free_total * grid.cell_m**2
    return target * area / (swath_m(sensor) * vehicle.speed_mps)


class _BaselineBase:
    """What PlanResult.from_blocks needs, and the shared stop logic."""

    chaotic: bool | None = None

    def __init__(
        self,
        env: Environment,
        vehicle: Vehicle | None,
        sensor: Sensor | None,
        stop: StopCondition | None,
        boundary_offset_m: float,
        obstacle_clearance_m: float,
        dt_s: float,
    ) -> None:
        self.env = env
        self.vehicle = vehicle or Vehicle()
        self.sensor = sensor or Sensor()
        self.stop = stop or StopCondition()
        if self.stop.endless or self.stop.patrol:
            raise InvalidInputError("stop", "baselines need a coverage target or a time limit")
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise InvalidInputError("baseline.dt_s", "must be a finite number > 0")
        self.dt_s = float(dt_s)
        step = self.vehicle.speed_mps * self.dt_s * 1.01
        self.free_space: FreeSpace = build_free_space(
            env, boundary_offset_m, obstacle_clearance_m, step
        )
        self.grid = CoverageGrid(env, self.sensor)
        self.pos = np.array([env.start_ne[1], env.start_ne[0], 0.0])
        self.times_to_target: dict[float, float] = {}
        self.initial_state = np.zeros(0)

    @property
    def t_s(self) -> float:
        return float(self.pos[2])

    def _target_count(self) -> int:
        return self.stop.target_count(self.grid.free_total)

    def _t_max(self) -> float:
        return math.inf if self.stop.max_time_s is None else float(self.stop.max_time_s)

    def _stopped(self) -> bool:
        return self.pos[2] >= self._t_max() or self.grid.covered_count >= self._target_count()

    def _block(self, t, x, y, cov, phase: str) -> SampleBlock:
        if not self.vehicle.dynamic:
            record_times_to_target(self.times_to_target, self.stop, t, cov)
        return SampleBlock(t, y, x, np.full(len(t), self.vehicle.down_m), cov, phase)

    def _approach(self) -> SampleBlock:
        t, x, y = approach_leg(
            (self.pos[0], self.pos[1]),
            self.free_space.start_xy,
            self.vehicle.speed_mps,
            self.dt_s,
        )
        cov = self.grid.add_path(y, x)
        self.pos[:] = (x[-1], y[-1], t[-1])
        return self._block(t, x, y, cov, "approach")

    def blocks(self) -> Iterator[SampleBlock]:
        """The baseline's path; with the multicopter model re-timed into a trajectory
        under the same limits as the chaotic planners (its lane ends brake too)."""
        if not self.vehicle.dynamic:
            yield from self._path_blocks()
            return
        shaper = TrajectoryShaper(self.free_space, self.vehicle, self.stop)
        for block in shaper.shape(self._path_blocks()):
            shaper.record_times(self.times_to_target, block)
            yield block

    def _path_blocks(self) -> Iterator[SampleBlock]:  # pragma: no cover - abstract
        raise NotImplementedError

    def run(self) -> PlanResult:
        return PlanResult.from_blocks(self, list(self.blocks()))  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- walks
@njit(cache=True)
def walk_block(
    cos_h,
    sin_h,
    pos,
    M,
    step_m,
    dt_s,
    edges,
    bstart,
    bidx,
    bmeta,
    covered,
    free,
    gmeta,
    counter,
    free_total,
    target_count,
    t_max,
    out_t,
    out_x,
    out_y,
    out_cov,
):
    """Fly one step of ``step_m`` per given heading, mirroring off free-region edges."""
    n = cos_h.shape[0]
    for k in range(n):
        if counter[0] >= target_count or pos[2] >= t_max:
            return k
        ux = M[0, 0] * cos_h[k] + M[0, 1] * sin_h[k]
        uy = M[1, 0] * cos_h[k] + M[1, 1] * sin_h[k]
        x0 = pos[0]
        y0 = pos[1]
        nx, ny = mirror_move(x0, y0, step_m * ux, step_m * uy, M, edges, bstart, bidx, bmeta)
        pos[0] = nx
        pos[1] = ny
        pos[2] += dt_s
        counter[0] += mark_segment(x0, y0, nx, ny, covered, free, gmeta)
        out_t[k] = pos[2]
        out_x[k] = nx
        out_y[k] = ny
        out_cov[k] = counter[0] / free_total
    return n


class WalkPlanner(_BaselineBase):
    """Random walk (new heading every ``turn_s``) or Levy walk (Pareto leg lengths)."""

    def __init__(
        self,
        env: Environment,
        vehicle: Vehicle | None = None,
        sensor: Sensor | None = None,
        stop: StopCondition | None = None,
        kind: str = "random",
        seed: int | None = None,
        turn_s: float = 2.0,
        levy_mu: float = 2.0,
        levy_min_m: float = 1.0,
        boundary_offset_m: float = 0.5,
        obstacle_clearance_m: float = 0.5,
        dt_s: float = 0.1,
    ) -> None:
        super().__init__(env, vehicle, sensor, stop, boundary_offset_m, obstacle_clearance_m, dt_s)
        if kind not in ("random", "levy"):
            raise InvalidInputError("baseline.kind", "must be 'random' or 'levy'")
        if not (turn_s > 0 and levy_mu > 1 and levy_min_m > 0):
            raise InvalidInputError("baseline", "need turn_s > 0, levy_mu > 1, levy_min_m > 0")
        self.kind = kind
        self.turn_s = float(turn_s)
        self.levy_mu = float(levy_mu)
        self.levy_min_m = float(levy_min_m)
        self.rng = np.random.default_rng(np.random.SeedSequence([seed or 0, 0xBA5E]))
        minx, miny, maxx, maxy = env.area.bounds
        self.levy_max_m = math.hypot(maxx - minx, maxy - miny)
        self.M = np.eye(2)
        self._left = 0  # steps left in the current leg
        self._heading = 0.0

    def _leg_steps(self) -> int:
        step = self.vehicle.speed_mps * self.dt_s
        if self.kind == "random":
            return max(1, int(round(self.turn_s / self.dt_s)))
        u = self.rng.random()
        length = self.levy_min_m * (1.0 - u) ** (-1.0 / (self.levy_mu - 1.0))
        return max(1, int(round(min(length, self.levy_max_m) / step)))

    def _headings(self, n: int) -> np.ndarray:
        out = np.empty(n)
        k = 0
        while k < n:
            if self._left == 0:
                self._heading = self.rng.uniform(-math.pi, math.pi)
                self._left = self._leg_steps()
            take = min(self._left, n - k)
            out[k : k + take] = self._heading
            self._left -= take
            k += take
        return out

    def _path_blocks(self) -> Iterator[SampleBlock]:
        yield self._approach()
        g = self.grid
        step = self.vehicle.speed_mps * self.dt_s
        while not self._stopped():
            h = self._headings(BLOCK_STEPS)
            out = [np.empty(BLOCK_STEPS) for _ in range(4)]
            n = walk_block(
                np.cos(h), np.sin(h), self.pos, self.M, step, self.dt_s,
                *self.free_space.arrays, g.covered, g.free, g.meta, g.counter,
                float(g.free_total), self._target_count(), self._t_max(), *out,
            )  # fmt: skip
            if n:
                yield self._block(out[0][:n], out[1][:n], out[2][:n], out[3][:n], self.kind)


# ---------------------------------------------------------------------- boustrophedon
class BoustrophedonPlanner(_BaselineBase):
    """Greedy lawnmower sweep over the free region (see module docstring)."""

    def __init__(
        self,
        env: Environment,
        vehicle: Vehicle | None = None,
        sensor: Sensor | None = None,
        stop: StopCondition | None = None,
        lane_spacing_m: float | None = None,
        boundary_offset_m: float = 0.5,
        obstacle_clearance_m: float = 0.5,
        dt_s: float = 0.1,
        inset_m: float = 0.02,
    ) -> None:
        super().__init__(env, vehicle, sensor, stop, boundary_offset_m, obstacle_clearance_m, dt_s)
        self.lane_spacing_m = float(lane_spacing_m or swath_m(self.sensor))
        if not (math.isfinite(self.lane_spacing_m) and self.lane_spacing_m > 0):
            raise InvalidInputError("baseline.lane_spacing_m", "must be a finite number > 0")
        self.inner: Polygon = self.free_space.geometry.buffer(-inset_m, join_style="mitre")
        if self.inner.is_empty:
            raise InvalidInputError("obstacles", "free region too thin for a sweep")
        self._nodes = self._visibility_nodes()

    # -- geometry
    def lanes(self) -> list[tuple[float, float, float]]:
        """Lane intervals (x_a, x_b, y) one swath apart, aligned with the grid rows."""
        minx, miny, maxx, maxy = self.inner.bounds
        gy0 = self.grid.origin_xy[1]
        s = self.lane_spacing_m
        j0 = math.floor((miny - gy0) / s)
        out = []
        for j in range(j0, int(math.ceil((maxy - gy0) / s)) + 1):
            y = min(max(gy0 + (j + 0.5) * s, miny + 1e-6), maxy - 1e-6)
            if out and abs(out[-1][2] - y) < 1e-9:
                continue
            cut = self.inner.intersection(LineString([(minx - 1, y), (maxx + 1, y)]))
            parts = cut.geoms if isinstance(cut, MultiLineString) else [cut]
            for part in parts:
                if isinstance(part, LineString) and part.length > 1e-6:
                    xs = [c[0] for c in part.coords]
                    out.append((min(xs), max(xs), y))
        return out

    def _visibility_nodes(self) -> np.ndarray:
        inner = self.inner.buffer(-0.03, join_style="mitre")
        geoms = getattr(inner, "geoms", [inner])
        pts = []
        for g in geoms:
            for ring in [g.exterior, *g.interiors]:
                pts.extend(list(ring.coords)[:-1])
        return np.array(pts, dtype=float).reshape(-1, 2)

    def connect(self, a: tuple[float, float], b: tuple[float, float]) -> list[tuple[float, float]]:
        """Shortest free polyline from a to b (excluding a), via the visibility graph."""
        fs = self.free_space
        if segment_is_free(fs, a[0], a[1], b[0], b[1]):
            return [b]
        pts = np.vstack([np.array([a, b]), self._nodes])
        n = len(pts)
        rows, cols, w = [], [], []
        for i in range(n):
            for j in range(i + 1, n):
                if segment_is_free(fs, *pts[i], *pts[j]) and segment_is_free(fs, *pts[j], *pts[i]):
                    d = float(np.hypot(*(pts[j] - pts[i])))
                    rows += [i, j]
                    cols += [j, i]
                    w += [d, d]
        graph = csr_matrix((w, (rows, cols)), shape=(n, n))
        dist, pred = dijkstra(graph, indices=0, return_predecessors=True)
        if not math.isfinite(dist[1]):
            return []  # b unreachable (another component): skip it
        path = []
        k = 1
        while k != 0:
            path.append((float(pts[k][0]), float(pts[k][1])))
            k = pred[k]
        return path[::-1]

    def waypoints(self) -> list[tuple[float, float]]:
        """The whole sweep as waypoints (x = east, y = north) from the start."""
        lanes = self.lanes()
        todo = set(range(len(lanes)))
        cur = (float(self.pos[0]), float(self.pos[1]))
        cur = self.free_space.start_xy
        out = [cur]
        while todo:
            best = None
            for k in todo:
                xa, xb, y = lanes[k]
                for end, other in (((xa, y), (xb, y)), ((xb, y), (xa, y))):
                    d = math.hypot(end[0] - cur[0], end[1] - cur[1])
                    if best is None or d < best[0]:
                        best = (d, k, end, other)
            assert best is not None
            _, k, end, other = best
            todo.discard(k)
            leg = self.connect(cur, end)
            if not leg:
                continue
            out.extend(leg)
            out.append(other)
            cur = other
        return out

    def _path_blocks(self) -> Iterator[SampleBlock]:
        yield self._approach()
        wp = np.array(self.waypoints())
        step = self.vehicle.speed_mps * self.dt_s
        seg = np.hypot(np.diff(wp[:, 0]), np.diff(wp[:, 1]))
        xs: list[np.ndarray] = []
        ys: list[np.ndarray] = []
        for k in np.flatnonzero(seg > 1e-9):
            n = int(math.ceil(seg[k] / step))
            frac = np.arange(1, n + 1) / n
            xs.append(wp[k, 0] + frac * (wp[k + 1, 0] - wp[k, 0]))
            ys.append(wp[k, 1] + frac * (wp[k + 1, 1] - wp[k, 1]))
        if not xs:
            return
        x = np.concatenate(xs)
        y = np.concatenate(ys)
        px = np.concatenate(([self.pos[0]], x))
        py = np.concatenate(([self.pos[1]], y))
        t = self.pos[2] + np.cumsum(np.hypot(np.diff(px), np.diff(py))) / self.vehicle.speed_mps
        target = self._target_count()
        for i in range(0, len(x), BLOCK_STEPS):
            if self._stopped():
                return
            bx, by, bt = x[i : i + BLOCK_STEPS], y[i : i + BLOCK_STEPS], t[i : i + BLOCK_STEPS]
            prev = (float(self.pos[1]), float(self.pos[0]))
            before = self.grid.covered_count
            cov = self.grid.add_path(by, bx, prev_ne=prev)
            # stop exactly at the target or the time limit, like the chaotic planners
            reached = np.flatnonzero(
                (cov * self.grid.free_total >= target - 1e-9) | (bt >= self._t_max())
            )
            if reached.size and before < target:
                n = int(reached[0]) + 1
                bx, by, bt, cov = bx[:n], by[:n], bt[:n], cov[:n]
            self.pos[:] = (bx[-1], by[-1], bt[-1])
            yield self._block(bt, bx, by, cov, "sweep")


def make_baseline(
    name: str,
    env: Environment,
    vehicle: Vehicle | None = None,
    sensor: Sensor | None = None,
    stop: StopCondition | None = None,
    seed: int | None = None,
) -> _BaselineBase:
    """``boustrophedon``, ``random`` (random walk) or ``levy`` (Levy walk)."""
    if name == "boustrophedon":
        return BoustrophedonPlanner(env, vehicle, sensor, stop)
    if name in ("random", "levy"):
        return WalkPlanner(env, vehicle, sensor, stop, kind=name, seed=seed)
    raise InvalidInputError("baseline", f"unknown baseline {name!r}")
