"""Lyapunov exponents of the registered systems: the single runs and the chaos check
(re-exported from :mod:`uavchaos.systems.chaos`, layer ``systems``, because the planner
needs :func:`is_chaotic`) and the parameter sweeps (this module, layer ``analysis``).

See :mod:`uavchaos.systems.chaos` for the method (Benettin et al. 1980), the time
convention and the references.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numba
import numpy as np

from uavchaos.errors import InvalidInputError
from uavchaos.systems.base import DynamicalSystem
from uavchaos.systems.chaos import (
    DIVERGED,
    FLOW_DT_S,
    FLOW_T_S,
    FLOW_TRANSIENT_S,
    MAP_ITERATIONS,
    MAP_TRANSIENT,
    _flow_exponents,
    _map_exponents,
    _validate,
    is_chaotic,
    largest_lyapunov,
    lyapunov_spectrum,
)

__all__ = [
    "DIVERGED",
    "FLOW_DT_S",
    "FLOW_T_S",
    "FLOW_TRANSIENT_S",
    "MAP_ITERATIONS",
    "MAP_TRANSIENT",
    "is_chaotic",
    "largest_lyapunov",
    "lyapunov_spectrum",
    "lyapunov_sweep",
    "sweep_params",
]


# ----------------------------------------------------------------------------- numba kernels
# (throughput path: kernels passed as arguments, compiled once per process)


@numba.njit(cache=False)
def _flow_sweep(rhs, jac, s0, ps, k, dt, n_transient, n_steps):
    out = np.empty((ps.shape[0], k))
    for i in range(ps.shape[0]):
        out[i] = _flow_exponents(rhs, jac, s0, ps[i], k, dt, n_transient, n_steps)
    return out


@numba.njit(cache=False)
def _map_sweep(step, deriv, s0, ps, k, n_transient, n_steps):
    out = np.empty((ps.shape[0], k))
    for i in range(ps.shape[0]):
        out[i] = _map_exponents(step, deriv, s0, ps[i], k, n_transient, n_steps)
    return out


# ----------------------------------------------------------------------------- Python API


def sweep_params(
    system_cls: type[DynamicalSystem],
    param: str,
    values: Sequence[float] | np.ndarray,
    params: Mapping[str, float] | None = None,
) -> np.ndarray:
    """A (len(values), n_params) C-contiguous array: defaults (+ overrides), ``param`` swept."""
    base = system_cls.params_array(params)
    if param not in system_cls.param_names:
        raise InvalidInputError(
            "param",
            f"unknown parameter {param!r} of {system_cls.name}; "
            f"known: {', '.join(system_cls.param_names)}",
        )
    vals = np.asarray(values, dtype=np.float64).reshape(-1)
    if vals.size == 0 or not np.all(np.isfinite(vals)):
        raise InvalidInputError("range", "parameter values must be finite and not empty")
    ps = np.repeat(base[None, :], vals.size, axis=0)
    ps[:, system_cls.param_names.index(param)] = vals
    return np.ascontiguousarray(ps)


def lyapunov_sweep(
    system_cls: type[DynamicalSystem],
    param: str,
    values: Sequence[float] | np.ndarray,
    state0: Sequence[float] | np.ndarray | None = None,
    params: Mapping[str, float] | None = None,
    t_s: float | None = None,
    dt_s: float | None = None,
    transient_s: float | None = None,
    spectrum: bool = False,
) -> np.ndarray:
    """Exponents for each value of ``param``: shape (n,) (largest) or (n, dim) (spectrum).

    One compiled loop over the parameter values (no Python loop of runs).
    """
    ps = sweep_params(system_cls, param, values, params)
    s0, _, dt, n_tr, n = _validate(system_cls, state0, None, t_s, dt_s, transient_s)
    k = system_cls.dim if spectrum else 1
    # throughput path: kernels passed as arguments (compiled once per process, ~3x faster
    # per step than the id-dispatched, disk-cached path of the single runs)
    if system_cls.kind == "flow":
        out = _flow_sweep(system_cls.rhs, system_cls.jac, s0, ps, k, dt, n_tr, n)
    else:
        out = _map_sweep(system_cls.step, system_cls.deriv, s0, ps, k, n_tr, n)
    return out if spectrum else out[:, 0]
