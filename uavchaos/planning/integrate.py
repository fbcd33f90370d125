"""Integrators for the chaotic flows: fixed-step RK4 and the thesis' adaptive RK4.

The thesis (Ch. 3) integrates with RK4 and an adaptive step: start at dt = 0.1, compare
one step of dt with two steps of dt/2 and keep the finer result when they differ by more
than ``eps``. We implement that as classic step doubling (Press et al., *Numerical
Recipes*, 3rd ed., Sec. 17.2): a step of size h is accepted when the two estimates agree
within ``eps`` (max-norm), and the more accurate two-half-step result is kept; otherwise
h is halved (down to ``h_min``) and the step retried; after an easy step h grows back
towards ``dt0``. All kernels are numba-compiled and take the flow's integer id ``sid``
(:mod:`uavchaos.systems.dispatch`), so they compile once and are cached on disk.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from uavchaos.systems.dispatch import flow_rhs


@njit(cache=True, inline="always")
def _rk4_given_k1(sid, state, p, h, k1, out, k2, k3, k4, tmp):
    """RK4 step of size h reusing an already evaluated ``k1 = rhs(state)``."""
    n = state.shape[0]
    for i in range(n):
        tmp[i] = state[i] + 0.5 * h * k1[i]
    flow_rhs(sid, tmp, p, k2)
    for i in range(n):
        tmp[i] = state[i] + 0.5 * h * k2[i]
    flow_rhs(sid, tmp, p, k3)
    for i in range(n):
        tmp[i] = state[i] + h * k3[i]
    flow_rhs(sid, tmp, p, k4)
    for i in range(n):
        out[i] = state[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def rk4_step(sid, state, p, h, out, k1, k2, k3, k4, tmp):
    """One classic RK4 step of size h from ``state`` into ``out`` (all 1-D float64)."""
    flow_rhs(sid, state, p, k1)
    _rk4_given_k1(sid, state, p, h, k1, out, k2, k3, k4, tmp)


@njit(cache=True, inline="always")
def adaptive_step_into(sid, state, p, h, eps, h_min, full, half, fine, k1, k2, k3, k4, tmp, k1b):
    """:func:`adaptive_step` on nine separate scratch vectors, inlined into its caller
    (numba IR inlining): the planner's block loops call it with a constant ``sid``, so
    LLVM folds the dispatch and inlines the flow's right-hand side into every stage.
    ``half`` holds the state at the middle of the accepted step afterwards."""
    n = state.shape[0]
    flow_rhs(sid, state, p, k1)
    fixed = eps == np.inf
    while True:
        if not fixed:
            _rk4_given_k1(sid, state, p, h, k1, full, k2, k3, k4, tmp)
        _rk4_given_k1(sid, state, p, 0.5 * h, k1, half, k2, k3, k4, tmp)
        flow_rhs(sid, half, p, k1b)
        _rk4_given_k1(sid, half, p, 0.5 * h, k1b, fine, k2, k3, k4, tmp)
        err = 0.0
        if fixed:
            break
        for i in range(n):
            d = abs(fine[i] - full[i])
            if d > err:
                err = d
        if err <= eps or h <= h_min or not np.isfinite(err):
            break
        h = max(0.5 * h, h_min)
    for i in range(n):
        state[i] = fine[i]
    h_next = h
    if not fixed and err < eps / 32.0:
        h_next = 2.0 * h
    return h, h_next


@njit(cache=True)
def adaptive_step(sid, state, p, h, eps, h_min, work):
    """One accepted step-doubling RK4 step; updates ``state`` in place.

    ``work`` is a (9, n) scratch array; after the call ``work[1]`` holds the state at the
    middle of the accepted step (used for the robot's heading quadrature). Returns
    ``(h_taken, h_next)``. The full step and the first half step share their first stage
    (11 right-hand sides per try). ``eps = inf`` turns error control off: the step is then
    two fixed RK4 half-steps of ``h / 2`` (7 right-hand sides), the fixed-step integrator.
    """
    return adaptive_step_into(
        sid, state, p, h, eps, h_min, work[0], work[1], work[2], work[3], work[4], work[5],
        work[6], work[7], work[8],
    )  # fmt: skip


@njit(cache=True)
def integrate_rk4(sid, state0, p, dt, n_steps):
    """Fixed-step RK4 trajectory: array (n_steps + 1, dim) starting at ``state0``."""
    n = state0.shape[0]
    out = np.empty((n_steps + 1, n))
    out[0] = state0
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    for i in range(n_steps):
        rk4_step(sid, out[i], p, dt, out[i + 1], k1, k2, k3, k4, tmp)
    return out


@njit(cache=True)
def integrate_adaptive(sid, state0, p, t_end, dt0, eps, h_min):
    """Adaptive step-doubling RK4 from t = 0 to ``t_end``: returns (t, states)."""
    n = state0.shape[0]
    cap = int(t_end / h_min) + 2
    cap = min(cap, 10_000_000)
    ts = np.empty(cap)
    ys = np.empty((cap, n))
    ts[0] = 0.0
    ys[0] = state0
    state = state0.copy()
    work = np.empty((9, n))
    full = work[0]
    half = work[1]
    fine = work[2]
    k1 = work[3]
    k2 = work[4]
    k3 = work[5]
    k4 = work[6]
    tmp = work[7]
    k1b = work[8]
    t = 0.0
    h = dt0
    k = 1
    while t < t_end and k < cap:
        h = min(h, t_end - t, dt0)
        taken, h = adaptive_step_into(
            sid, state, p, h, eps, h_min, full, half, fine, k1, k2, k3, k4, tmp, k1b
        )
        t += taken
        ts[k] = t
        ys[k] = state
        k += 1
    return ts[:k], ys[:k]
