"""Ours: the "rays" technique, straight coverage legs picked among chaotic headings.

Why: the chase (``chase`` / the frontier chain) flies to the nearest uncovered cell along
the thesis' chaotic transit line. Its legs are short and every map iterate may turn the
line by up to 180 degrees, which a unicycle flies for free but a multicopter must brake
for: on a 500 m field with a 20 m camera at 10 m/s the best chase spends 30 % of its
flown time below 5 m/s (docs/flight.md). This technique keeps the chaotic choice and
makes each leg worth flying at speed.

After a flow block that fails the zoning criterion (eq. 4.1, as ``zoning``), up to
``ray_chain`` legs are chained. Each leg, read top to bottom:

1. ``ray_candidates`` headings ``theta_k = 2 pi u_k`` come from the transit map (Logistic
   by default), seeded like the flows; for the Logistic map ``u = (2 / pi) asin(sqrt(s))``,
   its conjugacy to the tent map, makes the headings uniform (other maps: ``u = s mod 1``).
2. Along each heading a ray runs from the vehicle to the free region's boundary, less
   ``ray_margin_m``. Every uncovered free cell the sensor would see along it gets its
   *entry length* (the footprint model: where the cell centre first comes within
   ``range_m`` of the ray, exactly; the thesis model: where the ray enters the cell,
   Amanatides & Woo's traversal as in :mod:`uavchaos.planning.coverage`).
3. A ray cut at length ``L`` gains the cells with entry length <= ``L`` and costs
   ``L / v`` seconds flown straight on; after a turn of more than ``ray_straight_deg``
   a multicopter stops and starts again, so the leg costs a rest-to-rest profile at
   ``ray_accel_mps2`` (``L / v + v / a``, or ``2 sqrt(L / a)`` when too short to reach
   ``v``) plus ``ray_turn_s`` (auto: ``a / j``, the jerk's ramps); the unicycle turns
   for free. Each ray is cut where gain per second is largest, at least ``ray_min_m``
   (auto: two cells) long.
4. Another map iterate picks one of the ``ray_pick`` best rays (1: the best); the leg is
   flown straight. When no ray gains a cell, the leg falls back to the chase's chaotic
   transit to the nearest uncovered region (``zoning``'s machinery and options).

The multicopter trajectory (:mod:`uavchaos.planning.trajectory`) then brakes before each
leg's end, so the safety invariant is kept by the same code as for every other plan.
Unpredictability comes from the headings (a chaotic orbit the observer does not know) and
the chaotic flow between chains; ``bench flight`` measures both speed and prediction error.
"""

from __future__ import annotations

import math
from collections.abc import Generator, Iterator
from typing import Annotated, ClassVar, Literal

import numpy as np
from numba import njit
from pydantic import Field

from uavchaos.planning.coverage import mark_segment
from uavchaos.planning.freespace import first_crossing, point_in_free
from uavchaos.planning.options import Float, Int, option, with_defaults
from uavchaos.planning.techniques import register
from uavchaos.planning.techniques.contract import PlannerView
from uavchaos.planning.techniques.transit import first_blocked, fly
from uavchaos.planning.techniques.zoning.technique import MapZoning, ZoningOptions
from uavchaos.planning.types import SampleBlock
from uavchaos.systems import get_system
from uavchaos.systems.dispatch import map_id, map_step

MODEL_THESIS = 0
#: a rounded turn tighter than this is flown as a stop and a turn on the spot
MIN_FILLET_RADIUS_M = 0.25


class _RayFields(ZoningOptions):
    """Options of ``rays`` (its fallback transit takes the zoning/chase options)."""

    #: a fleet's scaled windows: the choice of ``uavchaos bench fleet --window-exponents``
    #: (docs/results/fleet_windows.md). Up to ``ray_chain`` covering legs follow a leave,
    #: so in a small part the flow, slow for a multicopter there, should hand over soon
    fleet_window_exponent: ClassVar[float | None] = 3.0

    ray_chain: Int = option(1000, ge=1, le=100_000, doc="ray legs chained per leave")
    ray_candidates: Int = option(64, ge=1, le=4096, doc="chaotic headings tried per leg")
    ray_pick: Int = option(3, ge=1, le=4096, doc="a map iterate picks one of the best this many")
    ray_min_m: Literal["auto"] | Annotated[Float, Field(gt=0, le=1e5)] = option(
        "auto", unit="m", accepts='"auto" or a number of metres in (0, 100000]',
        doc="shortest leg: auto (two coverage cells) or metres",
    )  # fmt: skip
    ray_max_s: Literal["none"] | None | Annotated[Float, Field(gt=0, le=1e6)] = option(
        None, unit="s", accepts='"none" (or null) or a number of seconds > 0',
        doc="longest leg, in seconds at the vehicle's speed (none: to the free region's "
        "edge); shorter legs turn more often, so an intruder learns less",
    )  # fmt: skip
    ray_margin_m: Float = option(
        1.0, gt=0, le=1e3, unit="m", doc="a leg ends this far before the free region's edge"
    )
    ray_turn_s: Literal["auto"] | Annotated[Float, Field(ge=0, le=1e4)] = option(
        "auto", unit="s", accepts='"auto" or a number of seconds in [0, 10000]',
        doc="extra seconds a turn costs: auto (a multicopter a/j, the unicycle 0) or seconds",
    )  # fmt: skip
    ray_accel_mps2: Literal["auto", "none"] | None | Annotated[Float, Field(gt=0, le=1e3)] = (
        option(
            "auto", unit="m/s^2", accepts='"auto", "none" (or null) or a number in (0, 1000]',
            doc="a leg after a turn starts and ends at rest at this acceleration: auto (a "
            "multicopter's max_accel_mps2, the unicycle none: no rest) or m/s^2",
        )
    )  # fmt: skip
    ray_spread_deg: Float = option(
        0.0, ge=0, le=180, unit="deg",
        doc="the best rays a map iterate picks from differ in heading by at least this "
        "(0: the best ray_pick as they come); spread choices are harder to learn",
    )  # fmt: skip
    ray_straight_deg: Float = option(
        5.0, ge=0, le=180, unit="deg", doc="a heading change up to this costs no turn"
    )
    ray_fillet_m: Literal["auto", "none"] | None | Annotated[Float, Field(ge=0, le=1e4)] = (
        option(
            "none", unit="m",
            accepts='"auto", "none" (or null) or a number of metres in [0, 10000]',
            doc="turns at speed: the next leg is chosen before this leg ends and the corner "
            "is rounded by an arc whose tangents are at most this long (auto: a "
            "multicopter's full-speed turn radius speed^2 / max_accel, the unicycle none; "
            "none or 0: every turn at rest)",
        )
    )  # fmt: skip


#: the fallback transit is the chase's (nearest uncovered region)
RayOptions = with_defaults(
    _RayFields, "RayOptions", __name__,
    zone_policy="frontier", frontier_goal="nearest", frontier_min_m=2.0,
)  # fmt: skip


# ----------------------------------------------------------------- compiled helpers
@njit(cache=True)
def ray_length(x0, y0, ux, uy, reach, edges, bstart, bidx, bmeta):
    """Distance from (x0, y0) along (ux, uy) to the free region's edge (<= reach)."""
    k, t = first_crossing(x0, y0, x0 + reach * ux, y0 + reach * uy, edges, bstart, bidx, bmeta, -1)
    return reach if k < 0 else t * reach


@njit(cache=True)
def ray_entries(x0, y0, ux, uy, length, covered, free, meta, stamp, sid, out):
    """Entry lengths of the uncovered free cells the sensor sees along the ray
    [0, length]; returns how many were written to ``out`` (unsorted).

    ``stamp`` (int64 per cell) and ``sid`` deduplicate cells within one call."""
    gx0 = meta[0]
    gy0 = meta[1]
    cell = meta[2]
    nx = int(meta[3])
    ny = int(meta[4])
    n = 0
    if int(meta[5]) == MODEL_THESIS:
        # Amanatides & Woo, as coverage.mark_segment: each cell entered, where it is entered
        fx = (x0 - gx0) / cell
        fy = (y0 - gy0) / cell
        i = int(math.floor(fx))
        j = int(math.floor(fy))
        step_i = 1 if ux > 0 else -1
        step_j = 1 if uy > 0 else -1
        t_dx = abs(cell / ux) if ux != 0.0 else np.inf
        t_dy = abs(cell / uy) if uy != 0.0 else np.inf
        if ux > 0:
            t_mx = (math.floor(fx) + 1.0 - fx) * t_dx
        elif ux < 0:
            t_mx = (fx - math.floor(fx)) * t_dx
        else:
            t_mx = np.inf
        if uy > 0:
            t_my = (math.floor(fy) + 1.0 - fy) * t_dy
        elif uy < 0:
            t_my = (fy - math.floor(fy)) * t_dy
        else:
            t_my = np.inf
        enter = 0.0
        while enter <= length:
            if 0 <= i < nx and 0 <= j < ny and free[i, j] and not covered[i, j]:
                if n < out.shape[0]:
                    out[n] = enter
                    n += 1
            if t_mx < t_my:
                enter = t_mx
                i += step_i
                t_mx += t_dx
            else:
                enter = t_my
                j += step_j
                t_my += t_dy
        return n
    r = meta[6]
    r2 = r * r
    h = 0.5 * cell
    steps = int(math.ceil(length / h)) + 1
    for s in range(steps + 1):
        d = min(s * h, length)
        qx = x0 + d * ux
        qy = y0 + d * uy
        i0 = max(int(math.floor((qx - r - gx0) / cell)), 0)
        i1 = min(int(math.floor((qx + r - gx0) / cell)), nx - 1)
        j0 = max(int(math.floor((qy - r - gy0) / cell)), 0)
        j1 = min(int(math.floor((qy + r - gy0) / cell)), ny - 1)
        for i in range(i0, i1 + 1):
            cx = gx0 + (i + 0.5) * cell
            for j in range(j0, j1 + 1):
                c = i * ny + j
                if stamp[c] == sid or covered[i, j] or not free[i, j]:
                    continue
                stamp[c] = sid
                cy = gy0 + (j + 0.5) * cell
                px = cx - x0
                py = cy - y0
                proj = px * ux + py * uy
                d2 = px * px + py * py - proj * proj
                if d2 > r2:
                    continue
                half = math.sqrt(r2 - d2)
                if proj + half < 0.0:
                    continue
                enter = max(proj - half, 0.0)
                if enter <= length and n < out.shape[0]:
                    out[n] = enter
                    n += 1
    return n


@njit(cache=True)
def leg_time(length, speed, turn_s, accel):
    """Seconds a leg of ``length`` costs: ``L / v`` flown straight on (``turn_s`` < 0),
    else ``L / v + turn_s``; with ``accel`` > 0 a rest-to-rest profile at ``accel``
    (``2 sqrt(L / a)`` when the leg is too short to reach ``v``), plus ``turn_s``."""
    if turn_s < 0.0:
        return length / speed
    if accel > 0.0:
        if length * accel < speed * speed:
            return 2.0 * math.sqrt(length / accel) + turn_s
        return length / speed + speed / accel + turn_s
    return length / speed + turn_s


@njit(cache=True)
def best_cut(entries, n, length, min_m, speed, turn_s, accel, slack):
    """(score, cut length, cells gained) of the best cut of one ray: gain per second
    ``k / leg_time(L)`` over the cuts at the sorted entry lengths (>= ``min_m``)."""
    if n == 0 or length < min_m:
        return 0.0, 0.0, 0
    e = np.sort(entries[:n])
    best = 0.0
    best_l = 0.0
    best_k = 0
    for k in range(n):
        if k + 1 < n and e[k + 1] <= max(e[k], min_m):
            continue  # take every cell that comes at the same cut
        cut = min(max(e[k] + slack, min_m), length)
        if e[k] > cut:
            break
        score = (k + 1) / leg_time(cut, speed, turn_s, accel)
        if score > best:
            best = score
            best_l = cut
            best_k = k + 1
    return best, best_l, best_k


# ------------------------------------------------------------------------ technique
class RayChase(MapZoning):
    """Ours: chained straight legs, each the best of chaotic headings (module doc)."""

    name = "rays"
    options_model = RayOptions

    def __init__(self, config) -> None:
        super().__init__(config)
        o = self.options_model.from_extra(config.extra)
        self.chain = o.ray_chain
        self.candidates = o.ray_candidates
        self.pick = o.ray_pick
        self.min_opt = o.ray_min_m
        self.max_s = None if o.ray_max_s in (None, "none") else float(o.ray_max_s)
        self.margin_m = o.ray_margin_m
        self.turn_opt = o.ray_turn_s
        self.accel_opt = o.ray_accel_mps2
        self.straight_rad = math.radians(o.ray_straight_deg)
        self.spread_rad = math.radians(o.ray_spread_deg)
        self.fillet_opt = o.ray_fillet_m
        self.fillet_m = 0.0
        self.full_radius_m = 0.0
        #: the next leg, chosen before this one ended: (heading, length, start x, start y,
        #: planner samples emitted when it was chosen); used only if nothing flew since
        self._pending: tuple[float, float, float, float, int] | None = None
        self.fillets = 0
        self.rays = 0
        self.fallbacks = 0
        self._heading: float | None = None
        self._map_state: np.ndarray | None = None
        self._stamp: np.ndarray | None = None
        self._entries: np.ndarray | None = None
        self._sid = 0

    # ------------------------------------------------------------------ set-up
    def on_start(self, planner: PlannerView) -> None:
        super().on_start(planner)
        cls = get_system(self.map_name)
        state = np.asarray(cls.initial_state, dtype=np.float64).copy()
        if self.seed is not None:  # as make_walker, another stream of the same seed
            rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0x7A3]))
            state = state + rng.uniform(-0.02, 0.02, size=state.shape)
        else:
            state = state + 1e-3  # not the transit walker's orbit
        if self.map_name == "logistic":
            state = np.clip(state, 1e-3, 1 - 1e-3)
        self._map_state = state
        self._map_initial = state.copy()
        self._map_p = cls.params_array(None)
        self._map_id = map_id(self.map_name)
        dyn = bool(getattr(planner.vehicle, "dynamic", False))
        accel = self.accel_opt
        if accel == "auto":
            accel = float(planner.vehicle.max_accel_mps2) if dyn else None
        self.turn_accel = 0.0 if accel is None or accel == "none" else float(accel)
        if self.turn_opt == "auto":
            j = planner.vehicle.max_jerk_mps3
            a = float(planner.vehicle.max_accel_mps2)
            self.turn_s = a / float(j) if dyn and j else 0.0
        else:
            self.turn_s = float(self.turn_opt)
        cell = planner.grid.cell_m
        self.min_m = 2.0 * cell if self.min_opt == "auto" else float(self.min_opt)
        v = float(planner.vehicle.speed_mps)
        a = float(planner.vehicle.max_accel_mps2)
        self.full_radius_m = v * v / a if dyn and a > 0 else 0.0
        self.speed_mps, self.accel_mps2 = v, a
        if self.fillet_opt == "auto":
            self.fillet_m = self.full_radius_m
        elif self.fillet_opt in (None, "none"):
            self.fillet_m = 0.0
        else:
            self.fillet_m = float(self.fillet_opt)
        if not dyn:  # the unicycle turns for free: nothing to round
            self.fillet_m = 0.0

    def _u(self) -> float:
        """The next map iterate, as a number in [0, 1) (module doc, step 1)."""
        assert self._map_state is not None
        nxt = np.empty_like(self._map_state)
        map_step(self._map_id, self._map_state, self._map_p, nxt)
        if not np.all(np.isfinite(nxt)) or np.any(np.abs(nxt) > 1e6):
            nxt = self._map_initial.copy()  # a diverged orbit: restart it
        self._map_state[:] = nxt
        s = float(nxt[0])
        if self.map_name == "logistic":
            u = (2.0 / math.pi) * math.asin(math.sqrt(min(max(s, 0.0), 1.0)))
        else:
            u = s % 1.0
        return min(u, math.nextafter(1.0, 0.0))

    # ------------------------------------------------------------------- legs
    def after_block(self, planner: PlannerView, block: SampleBlock) -> Iterator[SampleBlock]:
        self._track(block)
        yield from super().after_block(planner, block)

    def _track(self, block: SampleBlock) -> None:
        if len(block) >= 2:
            de = float(block.east_m[-1] - block.east_m[-2])
            dn = float(block.north_m[-1] - block.north_m[-2])
            if de * de + dn * dn > 0:
                self._heading = math.atan2(dn, de)

    def transit(self, planner: PlannerView) -> Generator[SampleBlock, None, bool]:
        """One leg: the best of the chaotic rays, else the chase's transit."""
        if self._map_state is None:  # unpickled before on_start, or never started
            self.on_start(planner)
        leg = self._take_pending(planner)
        if leg is None:
            leg = self.choose(planner)
        if leg is None:
            self.fallbacks += 1
            gen = super().transit(planner)
            while True:
                try:
                    block = next(gen)
                except StopIteration as stop:
                    return bool(stop.value)
                self._track(block)
                yield block
        theta, length = leg
        x0, y0 = float(planner.pos[0]), float(planner.pos[1])
        ux, uy = math.cos(theta), math.sin(theta)
        hold = min(self.fillet_m, 0.5 * length)  # flown once the next leg is known
        if not (yield from self._fly_to(planner, x0 + (length - hold) * ux,
                                        y0 + (length - hold) * uy)):  # fmt: skip
            return True
        self._heading = theta
        if hold > 0.0:
            if not (yield from self._round_corner(planner, theta, length, x0, y0, hold)):
                return True
        self.rays += 1
        self.transits += 1
        for tech in planner.techniques:
            hook = getattr(tech, "after_transit", None)
            if hook is not None:
                hook(planner)
        return True

    def _fly_to(
        self, planner: PlannerView, x: float, y: float
    ) -> Generator[SampleBlock, None, bool]:
        """Fly straight to (x, y); False once the planner's stop condition holds."""
        px, py = float(planner.pos[0]), float(planner.pos[1])
        if math.hypot(x - px, y - py) <= 1e-9:
            return not planner.stopped()
        v, dt = planner.vehicle.speed_mps, planner.config.dt_s
        for block in fly(planner, np.array([x]), np.array([y]), max_step_m=v * dt):
            yield block
            if planner.stopped():
                return False
        return True

    def _take_pending(self, planner: PlannerView) -> tuple[float, float] | None:
        """The leg chosen at the last corner, if the vehicle is where it starts."""
        pending, self._pending = self._pending, None
        if pending is None:
            return None
        theta, length, x, y, seq = pending
        here = (float(planner.pos[0]), float(planner.pos[1]))
        if seq != planner.samples_emitted or math.hypot(here[0] - x, here[1] - y) > 1e-9:
            return None
        return theta, length

    def _round_corner(
        self, planner: PlannerView, theta: float, length: float, x0: float, y0: float,
        hold: float,
    ) -> Generator[SampleBlock, None, bool]:  # fmt: skip
        """The last ``hold`` metres of the leg (x0, y0) + [0, length] along ``theta``:
        choose the next leg from the leg's end E as if the leg were flown to E (the held
        stretch marked on a copy of the map), then round the corner E by a circular arc
        tangent to both legs (tangents t = r tan(phi / 2) <= ``hold``, half the next leg,
        and the full-speed radius; the trajectory then flies it at up to sqrt(a r)), if
        the arc lies in the free region; else fly to E and turn there at rest. The next
        leg is kept for the next ``transit`` call. False once the planner stops."""
        ux, uy = math.cos(theta), math.sin(theta)
        ex, ey = x0 + length * ux, y0 + length * uy
        grid = planner.grid
        covered = grid.covered.copy()
        px, py = float(planner.pos[0]), float(planner.pos[1])
        mark_segment(px, py, ex, ey, covered, grid.free, grid.meta)
        nxt = self.choose(planner, origin=(ex, ey), covered=covered, hold=hold)
        fillet = None
        rounded = None if nxt is None else self._fillet(_angle(nxt[0], theta), hold, nxt[1])
        if nxt is not None and rounded is not None:
            t, r, _ = rounded
            step_m = planner.vehicle.speed_mps * planner.config.dt_s
            fillet = fillet_arc(ex, ey, theta, nxt[0], t, r, step_m)
            edges, bstart, bidx, bmeta = planner.free_space.arrays
            if first_blocked(fillet[0], fillet[1], edges, bstart, bidx, bmeta)[0] >= 0:
                fillet = None
            else:
                nxt = (nxt[0], nxt[1] - t)
        if fillet is None:
            if not (yield from self._fly_to(planner, ex, ey)):
                return False
        else:
            xs, ys = fillet
            if not (yield from self._fly_to(planner, float(xs[0]), float(ys[0]))):
                return False
            for block in fly(planner, xs[1:], ys[1:], phase="transit"):
                yield block
                if planner.stopped():
                    return False
            self.fillets += 1
            self._heading = nxt[0] if nxt is not None else theta
        if nxt is not None:
            here = (float(planner.pos[0]), float(planner.pos[1]))
            self._pending = (nxt[0], nxt[1], here[0], here[1], planner.samples_emitted)
        return True

    def __getstate__(self) -> dict:
        state = super().__getstate__()
        state["_stamp"] = state["_entries"] = None  # scratch, rebuilt on the next leg
        return state

    def choose(
        self, planner: PlannerView, origin: tuple[float, float] | None = None,
        covered: np.ndarray | None = None, hold: float = 0.0,
    ) -> tuple[float, float] | None:  # fmt: skip
        """(heading, length) of the leg to fly from ``origin`` (default: the vehicle's
        position) over the map ``covered`` (default: the planner's), or None when no ray
        gains a cell. ``hold``: the metres of the current leg not flown yet (a corner
        being rounded: a turn into a ray is then scored as the rounded turn's loss)."""
        grid = planner.grid
        fs = planner.free_space
        edges, bstart, bidx, bmeta = fs.arrays
        minx, miny, maxx, maxy = fs.bounds
        reach = math.hypot(maxx - minx, maxy - miny) + 1.0
        if self._stamp is None or self._stamp.shape[0] != grid.free.size:
            self._stamp = np.zeros(grid.free.size, dtype=np.int64)
            self._entries = np.empty(grid.free.size, dtype=np.float64)
        out = self._entries
        if origin is None:
            x0, y0 = float(planner.pos[0]), float(planner.pos[1])
        else:
            x0, y0 = origin
        if covered is None:
            covered = grid.covered
        v = float(planner.vehicle.speed_mps)
        slack = 1e-3 * grid.cell_m
        found: list[tuple[float, float, float]] = []
        for _ in range(self.candidates):
            theta = 2.0 * math.pi * self._u()
            ux, uy = math.cos(theta), math.sin(theta)
            length = ray_length(x0, y0, ux, uy, reach, edges, bstart, bidx, bmeta)
            length -= self.margin_m
            if self.max_s is not None:
                length = min(length, self.max_s * v)
            if length < max(self.min_m, 1e-6):
                continue
            self._sid += 1
            n = ray_entries(
                x0, y0, ux, uy, length, covered, grid.free, grid.meta, self._stamp,
                self._sid, out,
            )  # fmt: skip
            turn, accel = self.turn_s if self._turns(theta) else -1.0, self.turn_accel
            if turn >= 0.0 and self.fillet_m > 0.0 and self._heading is not None:
                rounded = self._fillet(_angle(theta, self._heading), hold, length)
                if rounded is not None:
                    turn, accel = rounded[2], 0.0
            score, cut, gained = best_cut(out, n, length, self.min_m, v, turn, accel, slack)
            if gained == 0:
                continue
            end_x, end_y = x0 + cut * ux, y0 + cut * uy
            if point_in_free(end_x, end_y, edges, bstart, bidx, bmeta) != 1:
                continue
            found.append((score, theta, cut))
        if not found:
            return None
        best = best_spread(found, self.pick, self.spread_rad)
        k = int(self._u() * len(best))
        _, theta, cut = best[k]
        return theta, cut

    def _fillet(self, phi: float, hold: float, next_m: float) -> tuple[float, float, float] | None:
        """(t, r, seconds lost) of the rounded turn by ``phi`` between a leg whose last
        ``hold`` metres are not flown yet and a leg of ``next_m``; None when stopping and
        turning on the spot is as fast. Time lost against flying the same path at full
        speed v: braking to the corner speed u = min(v, sqrt(a r)) and back,
        (v - u)^2 / (a v), and the arc of r phi flown at u, r phi (1 / u - 1 / v); a turn
        at rest loses v / a + ``ray_turn_s`` (:func:`leg_time`)."""
        if phi <= self.straight_rad or hold <= 0.0:
            return None
        tan_half = math.tan(0.5 * phi)
        t = min(hold, 0.5 * next_m, self.full_radius_m * tan_half)
        r = t / tan_half
        if r < MIN_FILLET_RADIUS_M:
            return None
        v, a = self.speed_mps, self.accel_mps2
        u = min(v, math.sqrt(a * r))
        lost = (v - u) ** 2 / (a * v) + r * phi * (1.0 / u - 1.0 / v)
        if lost >= v / a + self.turn_s:
            return None
        return t, r, lost

    def _turns(self, theta: float) -> bool:
        if self._heading is None:
            return False
        return _angle(theta, self._heading) > self.straight_rad


def fillet_arc(
    ex: float, ey: float, theta_in: float, theta_out: float, t: float, r: float, step_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """The corner E of two legs (headings ``theta_in`` then ``theta_out``) rounded by a
    circle of radius ``r`` tangent to both, the tangent points ``t = r tan(phi / 2)``
    before and after E (phi the heading change): the points from the first tangent point
    to the second, at most ``step_m`` apart (the classic fillet of a polyline corner)."""
    ux, uy = math.cos(theta_in), math.sin(theta_in)
    cross = ux * math.sin(theta_out) - uy * math.cos(theta_out)
    side = 1.0 if cross >= 0.0 else -1.0  # +1: a left (counter-clockwise) turn
    ax, ay = ex - t * ux, ey - t * uy
    cx, cy = ax - side * r * uy, ay + side * r * ux  # the centre, on the turn's side
    phi = _angle(theta_out, theta_in)
    n = max(int(math.ceil(r * phi / step_m)), 1)
    a0 = math.atan2(ay - cy, ax - cx)
    ang = a0 + side * phi * np.arange(n + 1) / n
    xs = cx + r * np.cos(ang)
    ys = cy + r * np.sin(ang)
    xs[0], ys[0] = ax, ay
    xs[-1] = ex + t * math.cos(theta_out)
    ys[-1] = ey + t * math.sin(theta_out)
    return xs, ys


def best_spread(
    found: list[tuple[float, float, float]], pick: int, spread_rad: float
) -> list[tuple[float, float, float]]:
    """The ``pick`` best (score, heading, length) rays, each at least ``spread_rad`` in
    heading from every better one kept (0: simply the ``pick`` best)."""
    ranked = sorted(found, key=lambda f: -f[0])
    if spread_rad <= 0:
        return ranked[:pick]
    best: list[tuple[float, float, float]] = []
    for f in ranked:
        if all(_angle(f[1], b[1]) >= spread_rad for b in best):
            best.append(f)
            if len(best) == pick:
                break
    return best


def _angle(a: float, b: float) -> float:
    """The angle between two headings, in [0, pi]."""
    return abs((a - b + math.pi) % (2.0 * math.pi) - math.pi)


@register("rays", RayOptions)
def _make_rays(config) -> RayChase:
    return RayChase(config)
