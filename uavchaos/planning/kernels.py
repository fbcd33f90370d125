"""The compiled hot loops: one block of robot motion driven by a flow or a map.

A block advances the chaotic system, turns its chosen coordinate into a heading
(eq. 2.3 for flows, eq. 2.4 for maps), moves the robot with mirror mapping
(:func:`uavchaos.planning.freespace.mirror_move`) and marks coverage, sample by sample,
stopping early when the coverage target or the time limit is reached. Mutable state
(system state, position, reflection matrix, step size, coverage) lives in small arrays
updated in place, so consecutive blocks continue seamlessly.

One loop is compiled per registered system (:func:`flow_block_for`,
:func:`map_block_for`): the system id is a constant of the compiled function (a closure
variable), so LLVM folds the id dispatch of :mod:`uavchaos.systems.dispatch` and inlines
the system's right-hand side into every RK4 stage; the step-doubling step itself is
inlined by numba (``adaptive_step_into``) and works on nine separate scratch vectors
allocated once per block. This halves the time per sample of the single loop that took
the id as an argument (docs/tuning.md, "Planning throughput"); the floating-point
operations and their order are the same, so the samples are byte-identical. numba caches
each system's loop on disk under the system's name (:func:`_cached`); a system's first
plan on a machine compiles its loop once (a few seconds).

The two loops repeat their last few lines (mirror move, coverage mark, record) on
purpose: this loop is the planner's hot path.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numba import njit

from uavchaos.planning.coverage import mark_segment
from uavchaos.planning.freespace import mirror_move
from uavchaos.planning.integrate import adaptive_step_into
from uavchaos.systems.dispatch import FLOW_IDS, FLOW_NAMES, MAP_IDS, MAP_NAMES, map_step


def _cached(loop: Any, system: str) -> Any:
    """``njit(cache=True)`` of one system's loop under a name of its own.

    numba keeps one on-disk index per function name and first line; the loops of all
    systems would share one, and two processes compiling two systems at once (pytest
    workers, tuning workers) could each pick the same free data file for their entry,
    leaving one system's index entry pointing at the other's machine code. With the
    system in the name each system has its own index and data files, and concurrent
    writers of one system write the same code.
    """
    loop.__qualname__ = f"{loop.__qualname__}_{system.replace('-', '_')}"
    return njit(cache=True)(loop)


@functools.cache
def flow_block_for(sid: int) -> Any:
    """The compiled block loop of flow ``sid`` (:data:`uavchaos.systems.dispatch.FLOW_IDS`).

    ``flow_block_for(sid)(state, p, index, pos, M, hstate, ...)`` advances a flow-driven
    robot by up to ``n_steps`` accepted steps. ``pos`` = [x_east, y_north, t_s];
    ``hstate`` = [h_next]. The robot moves ``speed_mps * time_scale * h`` per flow step of
    ``h`` and mission time advances ``time_scale * h`` (system scaling, technique 3:
    ``time_scale = f``). The loop returns the number of samples written.
    """
    if sid not in FLOW_IDS.values():
        raise ValueError(f"no registered flow has id {sid!r}")

    def flow_block(
        state,
        p,
        index,
        pos,
        M,
        hstate,
        speed_mps,
        time_scale,
        eps,
        h_min,
        dt0,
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
        n_steps,
        out_t,
        out_x,
        out_y,
        out_cov,
    ):
        d = state.shape[0]
        full = np.empty(d)
        half = np.empty(d)
        fine = np.empty(d)
        k1 = np.empty(d)
        k2 = np.empty(d)
        k3 = np.empty(d)
        k4 = np.empty(d)
        tmp = np.empty(d)
        k1b = np.empty(d)
        h = hstate[0]
        c0 = math.cos(state[index])
        s0 = math.sin(state[index])
        for k in range(n_steps):
            if counter[0] >= target_count or pos[2] >= t_max:
                hstate[0] = h
                return k
            taken, h = adaptive_step_into(
                sid, state, p, min(h, dt0), eps, h_min, full, half, fine, k1, k2, k3, k4,
                tmp, k1b,
            )  # fmt: skip
            # eq. 2.3 over the step by Simpson's rule on q at the start, middle and end:
            # the mean heading vector has length <= 1, so the step is never longer than v h.
            qm = half[index]
            c1 = math.cos(state[index])
            s1 = math.sin(state[index])
            cx = (c0 + 4.0 * math.cos(qm) + c1) / 6.0
            cy = (s0 + 4.0 * math.sin(qm) + s1) / 6.0
            c0 = c1
            s0 = s1
            step = speed_mps * time_scale * taken
            ux = M[0, 0] * cx + M[0, 1] * cy
            uy = M[1, 0] * cx + M[1, 1] * cy
            x0 = pos[0]
            y0 = pos[1]
            nx, ny = mirror_move(x0, y0, step * ux, step * uy, M, edges, bstart, bidx, bmeta)
            pos[0] = nx
            pos[1] = ny
            pos[2] += time_scale * taken
            counter[0] += mark_segment(x0, y0, nx, ny, covered, free, gmeta)
            out_t[k] = pos[2]
            out_x[k] = nx
            out_y[k] = ny
            out_cov[k] = counter[0] / free_total
        hstate[0] = h
        return n_steps

    return _cached(flow_block, FLOW_NAMES[sid])


@functools.cache
def map_block_for(sid: int) -> Any:
    """The compiled block loop of map ``sid`` (:data:`uavchaos.systems.dispatch.MAP_IDS`).

    ``map_block_for(sid)(state, p, index, pos, M, sign, ...)`` advances a map-driven robot
    (eq. 2.4): theta = pi * s[index] + sign * pi / 2. One map iteration per step of
    ``dt``; the sign of the pi/2 term is the thesis' boundary-dependent sign, and mirror
    mapping keeps flipping the motion at walls through ``M``. The loop returns the number
    of samples written.
    """
    if sid not in MAP_IDS.values():
        raise ValueError(f"no registered map has id {sid!r}")

    def map_block(
        state,
        p,
        index,
        pos,
        M,
        sign,
        speed_mps,
        time_scale,
        dt,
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
        n_steps,
        out_t,
        out_x,
        out_y,
        out_cov,
    ):
        nxt = np.empty(state.shape[0])
        for k in range(n_steps):
            if counter[0] >= target_count or pos[2] >= t_max:
                return k
            map_step(sid, state, p, nxt)
            for i in range(state.shape[0]):
                state[i] = nxt[i]
            theta = math.pi * state[index] + sign * 0.5 * math.pi
            c = math.cos(theta)
            s = math.sin(theta)
            step = speed_mps * time_scale * dt
            ux = M[0, 0] * c + M[0, 1] * s
            uy = M[1, 0] * c + M[1, 1] * s
            x0 = pos[0]
            y0 = pos[1]
            nx, ny = mirror_move(x0, y0, step * ux, step * uy, M, edges, bstart, bidx, bmeta)
            pos[0] = nx
            pos[1] = ny
            pos[2] += time_scale * dt
            counter[0] += mark_segment(x0, y0, nx, ny, covered, free, gmeta)
            out_t[k] = pos[2]
            out_x[k] = nx
            out_y[k] = ny
            out_cov[k] = counter[0] / free_total
        return n_steps

    return _cached(map_block, MAP_NAMES[sid])
