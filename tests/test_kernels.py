"""The per-system block loops (uavchaos.planning.kernels) against the generic kernels.

``flow_block_for(sid)`` / ``map_block_for(sid)`` compile one loop per system with the id
as a constant, so that LLVM inlines the system into every RK4 stage (issue 15 item 4).
They must give exactly the samples of the same algorithm composed step by step from the
id-dispatched kernels the loops were specialised from (``integrate.adaptive_step`` with
a runtime id, ``freespace.mirror_move``, ``coverage.mark_segment``, ``dispatch.map_step``),
bit for bit, reflections included.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavchaos.planning.coverage import mark_segment
from uavchaos.planning.environment import get_preset
from uavchaos.planning.freespace import mirror_move
from uavchaos.planning.integrate import adaptive_step
from uavchaos.planning.kernels import flow_block_for, map_block_for
from uavchaos.planning.planner import Planner, PlannerConfig
from uavchaos.planning.types import Sensor, StopCondition
from uavchaos.systems.dispatch import FLOW_IDS, MAP_IDS, map_step

N_STEPS = 3000


def _setup(system: str, index: int, preset: str = "50m-1obs", sensing_m: float = 1.0):
    pl = Planner(
        get_preset(preset),
        sensor=Sensor(range_m=sensing_m),
        config=PlannerConfig(system=system, index=index, seed=3),
        stop=StopCondition(target_coverage=0.99, max_time_s=1e6),
    )
    pos = np.array([*pl.free_space.start_xy, 0.0])
    return pl, pos


def _reference_flow(sid, state, p, index, pos, M, hstate, speed, scale, eps, h_min, dt0, pl, n):
    """The flow block loop in Python over the generic (runtime-id) compiled pieces;
    returns the samples and how many steps were mirrored."""
    edges, bstart, bidx, bmeta = pl.free_space.arrays
    g = pl.grid
    work = np.empty((9, state.shape[0]))
    out = np.empty((4, n))
    mirrored = 0
    h = hstate[0]
    c0 = math.cos(state[index])
    s0 = math.sin(state[index])
    for k in range(n):
        taken, h = adaptive_step(sid, state, p, min(h, dt0), eps, h_min, work)
        qm = work[1, index]
        c1 = math.cos(state[index])
        s1 = math.sin(state[index])
        cx = (c0 + 4.0 * math.cos(qm) + c1) / 6.0
        cy = (s0 + 4.0 * math.sin(qm) + s1) / 6.0
        c0, s0 = c1, s1
        step = speed * scale * taken
        ux = M[0, 0] * cx + M[0, 1] * cy
        uy = M[1, 0] * cx + M[1, 1] * cy
        x0, y0 = pos[0], pos[1]
        nx, ny = mirror_move(x0, y0, step * ux, step * uy, M, edges, bstart, bidx, bmeta)
        mirrored += (nx, ny) != (x0 + step * ux, y0 + step * uy)
        pos[0], pos[1] = nx, ny
        pos[2] += scale * taken
        g.counter[0] += mark_segment(x0, y0, nx, ny, g.covered, g.free, g.meta)
        out[:, k] = (pos[2], nx, ny, g.counter[0] / g.free_total)
    hstate[0] = h
    return out, mirrored


@pytest.mark.parametrize(
    "system, index, eps, scale, speed",
    [
        ("arnold", 3, 1e-4, 1.0, 1.0),
        ("lorenz", 1, 1e-4, 1.0, 10.0),  # short adaptive steps: fast enough to reach walls
        ("rossler", 2, np.inf, 2.5, 1.0),  # fixed steps, system scaling
    ],
)
def test_flow_block_for_matches_the_generic_kernels_bit_for_bit(system, index, eps, scale, speed):
    sid = FLOW_IDS[system]
    dt0, h_min = 0.1, 1e-6
    results = []
    for compiled in (True, False):
        pl, pos = _setup(system, index)
        state, M, hstate = pl.state.copy(), np.eye(2), np.array([dt0])
        if compiled:
            out = np.empty((4, N_STEPS))
            g = pl.grid
            n = flow_block_for(sid)(
                state, pl.params, index - 1, pos, M, hstate, speed, scale, eps, h_min, dt0,
                *pl.free_space.arrays, g.covered, g.free, g.meta, g.counter,
                float(g.free_total), 10**9, math.inf, N_STEPS, *out,
            )  # fmt: skip
            assert n == N_STEPS
        else:
            out, mirrored = _reference_flow(
                sid, state, pl.params, index - 1, pos, M, hstate, speed, scale, eps, h_min,
                dt0, pl, N_STEPS,
            )  # fmt: skip
        results.append((out, state, pos, M, hstate, pl.grid.covered.copy()))
    assert mirrored > 0  # the run met the walls
    (a, *ra), (b, *rb) = results
    assert np.array_equal(a, b)
    for x, y in zip(ra, rb, strict=True):
        assert np.array_equal(x, y)


@pytest.mark.parametrize("system, index, sign", [("henon", 1, 1.0), ("logistic", 1, -1.0)])
def test_map_block_for_matches_the_generic_kernels_bit_for_bit(system, index, sign):
    sid = MAP_IDS[system]
    dt, speed, scale = 0.1, 1.0, 1.0
    results = []
    for compiled in (True, False):
        pl, pos = _setup(system, index)
        state, M = pl.state.copy(), np.eye(2)
        g = pl.grid
        edges, bstart, bidx, bmeta = pl.free_space.arrays
        out = np.empty((4, N_STEPS))
        if compiled:
            n = map_block_for(sid)(
                state, pl.params, index - 1, pos, M, sign, speed, scale, dt,
                *pl.free_space.arrays, g.covered, g.free, g.meta, g.counter,
                float(g.free_total), 10**9, math.inf, N_STEPS, *out,
            )  # fmt: skip
            assert n == N_STEPS
        else:
            nxt = np.empty(state.shape[0])
            for k in range(N_STEPS):
                map_step(sid, state, pl.params, nxt)
                state[:] = nxt
                theta = math.pi * state[index - 1] + sign * 0.5 * math.pi
                c, s = math.cos(theta), math.sin(theta)
                step = speed * scale * dt
                ux = M[0, 0] * c + M[0, 1] * s
                uy = M[1, 0] * c + M[1, 1] * s
                x0, y0 = pos[0], pos[1]
                nx, ny = mirror_move(x0, y0, step * ux, step * uy, M, edges, bstart, bidx, bmeta)
                pos[0], pos[1] = nx, ny
                pos[2] += scale * dt
                g.counter[0] += mark_segment(x0, y0, nx, ny, g.covered, g.free, g.meta)
                out[:, k] = (pos[2], nx, ny, g.counter[0] / g.free_total)
        results.append((out, state, pos, M, g.covered.copy()))
    for x, y in zip(*results, strict=True):
        assert np.array_equal(x, y)


def test_block_loops_stop_at_the_target_and_keep_the_step_size():
    pl, pos = _setup("arnold", 3)
    g = pl.grid
    out = np.empty((4, N_STEPS))
    hstate = np.array([0.1])
    target = int(g.counter[0]) + 5
    n = flow_block_for(FLOW_IDS["arnold"])(
        pl.state, pl.params, 2, pos, np.eye(2), hstate, 1.0, 1.0, 1e-4, 1e-6, 0.1,
        *pl.free_space.arrays, g.covered, g.free, g.meta, g.counter, float(g.free_total),
        target, math.inf, N_STEPS, *out,
    )  # fmt: skip
    assert 0 < n < N_STEPS and g.counter[0] == target
    assert out[3, n - 1] == target / g.free_total
    assert 0 < hstate[0] <= 2 * 0.1  # the next step size: at most twice dt0 after an easy step


def test_one_loop_per_system_compiled_once_and_unknown_ids_refused():
    sid = FLOW_IDS["arnold"]
    assert flow_block_for(sid) is flow_block_for(sid)
    assert flow_block_for(sid) is not flow_block_for(FLOW_IDS["lorenz"])
    with pytest.raises(ValueError, match="no registered flow"):
        flow_block_for(len(FLOW_IDS))
    with pytest.raises(ValueError, match="no registered map"):
        map_block_for(-1)


def test_chaos_check_is_memoised_per_exact_start_state():
    from uavchaos.systems import get_system
    from uavchaos.systems.chaos import _largest_memo, is_chaotic, largest_lyapunov

    cls = get_system("arnold")
    s = np.array(cls.initial_state, float) + np.array([0.0123, -0.045, 0.078])
    first = is_chaotic(cls, s)
    hits = _largest_memo.cache_info().hits
    assert is_chaotic(cls, s.copy()) is first and _largest_memo.cache_info().hits == hits + 1
    lle = largest_lyapunov(cls, s, t_s=100.0, dt_s=0.01, transient_s=100.0)
    assert first is (lle > 0.01)  # the memo holds the same exponent the check computed
    assert is_chaotic(cls, s, threshold=lle + 1.0) is False  # threshold applied per call
    is_chaotic(cls, s + 1e-12)  # another state: computed, not a hit
    assert _largest_memo.cache_info().hits == hits + 2
