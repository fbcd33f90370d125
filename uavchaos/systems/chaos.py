"""Lyapunov exponents and the chaos check of the systems (Benettin et al. 1980).

Layer ``systems`` (below ``planning``): the planner calls :func:`is_chaotic` on every
initial condition it draws, so the numerics live here; ``uavchaos.analysis.lyapunov``
re-exports this API and adds the parameter sweeps.

Flows: the state and ``k`` tangent vectors are integrated together with fixed-step RK4
(``d s / dt = rhs(s)``, ``d W / dt = jac(s) W``); after every step the tangent vectors are
re-orthonormalised by modified Gram-Schmidt (a QR factorisation) and the logarithms of
the diagonal of R are accumulated. ``k = 1`` gives the largest exponent, ``k = dim`` the
full spectrum. Maps: the same with ``W <- deriv(s) W``; for 1-D maps this is exactly the
orbit mean of ``log |f'(x)|``.

Time convention: the state and the tangent vectors evolve during ``transient_s`` without
being counted (the state settles on the attractor and the tangent vectors align with
the most expanding directions); the exponents are the growth rates over the following
``t_s``. For maps ``t_s`` and ``transient_s`` count iterations (one iteration = one unit
of time) and ``dt_s`` is ignored. A diverging orbit (non-finite or beyond 1e12) gives NaN.

References: G. Benettin, L. Galgani, A. Giorgilli & J.-M. Strelcyn (1980), Meccanica 15,
9-20 and 21-30; I. Shimada & T. Nagashima (1979), Prog. Theor. Phys. 61(6), 1605-1616.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence

import numba
import numpy as np

from uavchaos.errors import InvalidInputError
from uavchaos.systems.base import DynamicalSystem
from uavchaos.systems.dispatch import flow_jac, flow_rhs, map_deriv, map_step, system_id

FLOW_T_S = 200.0
FLOW_TRANSIENT_S = 50.0
FLOW_DT_S = 0.01
MAP_ITERATIONS = 20_000
MAP_TRANSIENT = 1_000
DIVERGED = 1e12


# ----------------------------------------------------------------------------- numba kernels


@numba.njit(cache=True)
def _gram_schmidt(w: np.ndarray, logs: np.ndarray, count: bool) -> bool:
    """Orthonormalise the columns of ``w`` in place; add log of the norms to ``logs``."""
    d, k = w.shape
    for j in range(k):
        for i in range(j):
            dot = 0.0
            for r in range(d):
                dot += w[r, i] * w[r, j]
            for r in range(d):
                w[r, j] -= dot * w[r, i]
        nrm = 0.0
        for r in range(d):
            nrm += w[r, j] * w[r, j]
        nrm = math.sqrt(nrm)
        if not (nrm > 0.0) or not math.isfinite(nrm):
            return False
        for r in range(d):
            w[r, j] /= nrm
        if count:
            logs[j] += math.log(nrm)
    return True


@numba.njit(cache=False)
def _tangent_deriv(rhs, jac, s, w, p, ds, dw, jm):
    rhs(s, p, ds)
    jac(s, p, jm)
    d, k = w.shape
    for i in range(d):
        for j in range(k):
            acc = 0.0
            for r in range(d):
                acc += jm[i, r] * w[r, j]
            dw[i, j] = acc


@numba.njit(cache=False)
def _flow_exponents(rhs, jac, s0, p, k, dt, n_transient, n_steps):
    """Benettin/QR for a flow: returns the k exponents (NaN if the orbit diverges)."""
    d = s0.size
    s = s0.copy()
    w = np.zeros((d, k))
    for j in range(k):
        w[j, j] = 1.0
    logs = np.zeros(k)
    ds1 = np.empty(d)
    ds2 = np.empty(d)
    ds3 = np.empty(d)
    ds4 = np.empty(d)
    dw1 = np.empty((d, k))
    dw2 = np.empty((d, k))
    dw3 = np.empty((d, k))
    dw4 = np.empty((d, k))
    jm = np.empty((d, d))
    st = np.empty(d)
    wt = np.empty((d, k))
    out = np.full(k, np.nan)
    for n in range(n_transient + n_steps):
        _tangent_deriv(rhs, jac, s, w, p, ds1, dw1, jm)
        for i in range(d):
            st[i] = s[i] + 0.5 * dt * ds1[i]
            for j in range(k):
                wt[i, j] = w[i, j] + 0.5 * dt * dw1[i, j]
        _tangent_deriv(rhs, jac, st, wt, p, ds2, dw2, jm)
        for i in range(d):
            st[i] = s[i] + 0.5 * dt * ds2[i]
            for j in range(k):
                wt[i, j] = w[i, j] + 0.5 * dt * dw2[i, j]
        _tangent_deriv(rhs, jac, st, wt, p, ds3, dw3, jm)
        for i in range(d):
            st[i] = s[i] + dt * ds3[i]
            for j in range(k):
                wt[i, j] = w[i, j] + dt * dw3[i, j]
        _tangent_deriv(rhs, jac, st, wt, p, ds4, dw4, jm)
        ok = True
        for i in range(d):
            s[i] += dt / 6.0 * (ds1[i] + 2.0 * ds2[i] + 2.0 * ds3[i] + ds4[i])
            ok = ok and abs(s[i]) < DIVERGED  # False for NaN too
            for j in range(k):
                w[i, j] += dt / 6.0 * (dw1[i, j] + 2.0 * dw2[i, j] + 2.0 * dw3[i, j] + dw4[i, j])
        if not ok:
            return out
        if not _gram_schmidt(w, logs, n >= n_transient):
            return out
    total = n_steps * dt
    for j in range(k):
        out[j] = logs[j] / total
    return out


@numba.njit(cache=False)
def _map_exponents(step, deriv, s0, p, k, n_transient, n_steps):
    """Benettin/QR for a map: returns the k exponents per iteration (NaN if diverging)."""
    d = s0.size
    s = s0.copy()
    nxt = np.empty(d)
    w = np.zeros((d, k))
    for j in range(k):
        w[j, j] = 1.0
    w2 = np.empty((d, k))
    jm = np.empty((d, d))
    logs = np.zeros(k)
    out = np.full(k, np.nan)
    for n in range(n_transient + n_steps):
        deriv(s, p, jm)
        for i in range(d):
            for j in range(k):
                acc = 0.0
                for r in range(d):
                    acc += jm[i, r] * w[r, j]
                w2[i, j] = acc
        step(s, p, nxt)
        ok = True
        for i in range(d):
            s[i] = nxt[i]
            ok = ok and abs(s[i]) < DIVERGED  # False for NaN too
        if not ok:
            return out
        w[:, :] = w2
        if d == 1 and k == 1:
            a = abs(w[0, 0])
            # log|f'(x)| = -inf only at an exact critical point: clip to the float range
            if a < 1e-300:
                a = 1e-300
            if n >= n_transient:
                logs[0] += math.log(a)
            w[0, 0] = 1.0
        elif not _gram_schmidt(w, logs, n >= n_transient):
            return out
    for j in range(k):
        out[j] = logs[j] / n_steps
    return out


# ------------------------------------------------ the same, for registered systems by id
# (cacheable: no function arguments; see uavchaos.systems.dispatch)


@numba.njit(cache=True)
def _tangent_deriv_id(sid, s, w, p, ds, dw, jm):
    flow_rhs(sid, s, p, ds)
    flow_jac(sid, s, p, jm)
    d, k = w.shape
    for i in range(d):
        for j in range(k):
            acc = 0.0
            for r in range(d):
                acc += jm[i, r] * w[r, j]
            dw[i, j] = acc


@numba.njit(cache=True)
def _flow_exponents_id(sid, s0, p, k, dt, n_transient, n_steps):
    """``_flow_exponents`` for registered flow ``sid`` (cacheable)."""
    d = s0.size
    s = s0.copy()
    w = np.zeros((d, k))
    for j in range(k):
        w[j, j] = 1.0
    logs = np.zeros(k)
    ds1 = np.empty(d)
    ds2 = np.empty(d)
    ds3 = np.empty(d)
    ds4 = np.empty(d)
    dw1 = np.empty((d, k))
    dw2 = np.empty((d, k))
    dw3 = np.empty((d, k))
    dw4 = np.empty((d, k))
    jm = np.empty((d, d))
    st = np.empty(d)
    wt = np.empty((d, k))
    out = np.full(k, np.nan)
    for n in range(n_transient + n_steps):
        _tangent_deriv_id(sid, s, w, p, ds1, dw1, jm)
        for i in range(d):
            st[i] = s[i] + 0.5 * dt * ds1[i]
            for j in range(k):
                wt[i, j] = w[i, j] + 0.5 * dt * dw1[i, j]
        _tangent_deriv_id(sid, st, wt, p, ds2, dw2, jm)
        for i in range(d):
            st[i] = s[i] + 0.5 * dt * ds2[i]
            for j in range(k):
                wt[i, j] = w[i, j] + 0.5 * dt * dw2[i, j]
        _tangent_deriv_id(sid, st, wt, p, ds3, dw3, jm)
        for i in range(d):
            st[i] = s[i] + dt * ds3[i]
            for j in range(k):
                wt[i, j] = w[i, j] + dt * dw3[i, j]
        _tangent_deriv_id(sid, st, wt, p, ds4, dw4, jm)
        ok = True
        for i in range(d):
            s[i] += dt / 6.0 * (ds1[i] + 2.0 * ds2[i] + 2.0 * ds3[i] + ds4[i])
            ok = ok and abs(s[i]) < DIVERGED  # False for NaN too
            for j in range(k):
                w[i, j] += dt / 6.0 * (dw1[i, j] + 2.0 * dw2[i, j] + 2.0 * dw3[i, j] + dw4[i, j])
        if not ok:
            return out
        if not _gram_schmidt(w, logs, n >= n_transient):
            return out
    total = n_steps * dt
    for j in range(k):
        out[j] = logs[j] / total
    return out


@numba.njit(cache=True)
def _map_exponents_id(sid, s0, p, k, n_transient, n_steps):
    """``_map_exponents`` for registered map ``sid`` (cacheable)."""
    d = s0.size
    s = s0.copy()
    nxt = np.empty(d)
    w = np.zeros((d, k))
    for j in range(k):
        w[j, j] = 1.0
    w2 = np.empty((d, k))
    jm = np.empty((d, d))
    logs = np.zeros(k)
    out = np.full(k, np.nan)
    for n in range(n_transient + n_steps):
        map_deriv(sid, s, p, jm)
        for i in range(d):
            for j in range(k):
                acc = 0.0
                for r in range(d):
                    acc += jm[i, r] * w[r, j]
                w2[i, j] = acc
        map_step(sid, s, p, nxt)
        ok = True
        for i in range(d):
            s[i] = nxt[i]
            ok = ok and abs(s[i]) < DIVERGED  # False for NaN too
        if not ok:
            return out
        w[:, :] = w2
        if d == 1 and k == 1:
            a = abs(w[0, 0])
            # log|f'(x)| = -inf only at an exact critical point: clip to the float range
            if a < 1e-300:
                a = 1e-300
            if n >= n_transient:
                logs[0] += math.log(a)
            w[0, 0] = 1.0
        elif not _gram_schmidt(w, logs, n >= n_transient):
            return out
    for j in range(k):
        out[j] = logs[j] / n_steps
    return out


# ----------------------------------------------------------------------------- Python API


def _validate(cls: type[DynamicalSystem], state0, params, t_s, dt_s, transient_s):
    s0 = cls._state(cls.initial_state if state0 is None else state0)
    if not np.all(np.isfinite(s0)):
        raise InvalidInputError("state", "must be finite")
    p = cls._params(params)
    if cls.kind == "flow":
        t = FLOW_T_S if t_s is None else float(t_s)
        tr = FLOW_TRANSIENT_S if transient_s is None else float(transient_s)
        dt = FLOW_DT_S if dt_s is None else float(dt_s)
        if not (math.isfinite(dt) and dt > 0.0):
            raise InvalidInputError("dt_s", f"must be a finite number > 0, got {dt_s!r}")
        n_steps, n_tr = int(round(t / dt)), int(round(tr / dt))
    else:
        t = MAP_ITERATIONS if t_s is None else float(t_s)
        tr = MAP_TRANSIENT if transient_s is None else float(transient_s)
        n_steps, n_tr, dt = int(round(t)), int(round(tr)), 1.0
    if not (math.isfinite(t) and n_steps >= 1):
        raise InvalidInputError("t_s", f"must give at least one step, got {t_s!r}")
    if not (math.isfinite(tr) and n_tr >= 0):
        raise InvalidInputError("transient_s", f"must be finite and >= 0, got {transient_s!r}")
    return s0, p, dt, n_tr, n_steps


def _exponents(cls, s0, p, k, dt, n_tr, n_steps) -> np.ndarray:
    # Single runs (largest_lyapunov, lyapunov_spectrum, is_chaotic) of registered systems
    # use the id-dispatched kernels: compiled once for all systems and cached on disk, so
    # a new process (a planner, the service) pays ~0.1 s instead of ~2 s of compilation
    # per system, at about 3x the per-step cost (is_chaotic: ~5-15 ms instead of 2-5 ms).
    sid = system_id(cls)
    if cls.kind == "flow":
        if sid is not None:
            return _flow_exponents_id(sid, s0, p, k, dt, n_tr, n_steps)
        return _flow_exponents(cls.rhs, cls.jac, s0, p, k, dt, n_tr, n_steps)
    if sid is not None:
        return _map_exponents_id(sid, s0, p, k, n_tr, n_steps)
    return _map_exponents(cls.step, cls.deriv, s0, p, k, n_tr, n_steps)


def largest_lyapunov(
    system_cls: type[DynamicalSystem],
    state0: Sequence[float] | np.ndarray | None = None,
    params: Mapping[str, float] | Sequence[float] | np.ndarray | None = None,
    t_s: float | None = None,
    dt_s: float | None = None,
    transient_s: float | None = None,
) -> float:
    """Largest Lyapunov exponent (1/s for flows, per iteration for maps; NaN if diverging).

    Defaults: flows ``t_s = 200``, ``dt_s = 0.01``, ``transient_s = 50``; maps 20 000
    iterations after 1 000. ``state0`` None = the system's standard initial state;
    ``params`` None = defaults, a mapping = overrides, or a full parameter array.
    """
    s0, p, dt, n_tr, n = _validate(system_cls, state0, params, t_s, dt_s, transient_s)
    return float(_exponents(system_cls, s0, p, 1, dt, n_tr, n)[0])


def lyapunov_spectrum(
    system_cls: type[DynamicalSystem],
    state0: Sequence[float] | np.ndarray | None = None,
    params: Mapping[str, float] | Sequence[float] | np.ndarray | None = None,
    t_s: float | None = None,
    dt_s: float | None = None,
    transient_s: float | None = None,
) -> np.ndarray:
    """All ``dim`` Lyapunov exponents, largest first (QR / Gram-Schmidt method)."""
    s0, p, dt, n_tr, n = _validate(system_cls, state0, params, t_s, dt_s, transient_s)
    return _exponents(system_cls, s0, p, system_cls.dim, dt, n_tr, n)


def is_chaotic(
    system_cls: type[DynamicalSystem],
    state0: Sequence[float] | np.ndarray | None = None,
    params: Mapping[str, float] | Sequence[float] | np.ndarray | None = None,
    threshold: float = 0.01,
    t_s: float | None = None,
) -> bool:
    """Cheap check for the planner: is the largest exponent above ``threshold``?

    Flows: ``t_s`` (default 100) of measurement after an equally long transient, dt 0.01;
    maps: ``t_s`` iterations (default 5 000) after as many. The transient equal to the
    measuring window makes sub-exponential (e.g. linear, from shear on a KAM torus)
    tangent growth count at most ``ln 2 / t_s``. False for a diverging orbit. About
    1-10 ms after numba compilation (flows ~30 ms); the exponent is memoised per exact
    start state and parameters, so a process planning the same seeds again (tuning
    trials, benches, the service) computes it once.
    """
    flow = system_cls.kind == "flow"
    t = (100.0 if flow else 5_000.0) if t_s is None else float(t_s)
    s0, p, dt, n_tr, n = _validate(system_cls, state0, params, t, 0.01 if flow else None, t)
    lle = _largest_memo(system_cls, s0.tobytes(), p.tobytes(), dt, n_tr, n)
    return bool(math.isfinite(lle) and lle > float(threshold))


@functools.lru_cache(maxsize=4096)
def _largest_memo(
    cls: type[DynamicalSystem], s0: bytes, p: bytes, dt: float, n_tr: int, n: int
) -> float:
    """:func:`largest_lyapunov` of validated inputs (float64 bytes), memoised."""
    s0_a = np.frombuffer(s0, dtype=np.float64).copy()
    p_a = np.frombuffer(p, dtype=np.float64).copy()
    return float(_exponents(cls, s0_a, p_a, 1, dt, n_tr, n)[0])
