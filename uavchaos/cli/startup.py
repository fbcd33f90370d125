"""Start-up of a fresh ``uavchaos plan`` process (issue 15 item 4, docs/tuning.md).

numba's first dispatch (here: the first cached kernel the planner loads) sets up its
CPU target: it imports every lowering registry, and one of them,
``numba.np.arraymath``, probes for BLAS at import by importing
``scipy.linalg.cython_blas``. That import runs ``scipy.linalg``'s ``__init__``
(SciPy 1.17: its array-API layer, which touches every lazy submodule of numpy,
``numpy.f2py`` and ``numpy.testing`` included, and the docstring parsing of its
decorators): 0.15-0.2 s of a 1.4 s fresh plan, for a probe whose only use is
``numba.np.arraymath._HAVE_BLAS``, read when ``np.correlate`` or ``np.convolve`` is
*compiled* (no kernel of ours uses them; a plan runs no BLAS).

:func:`start_numba` does that set-up itself (the same call, ``refresh()`` of the CPU
target context, only earlier) with the probe's import refused
(``sys.modules[name] = None``: "the import raises ModuleNotFoundError", Python's
import reference), then sets ``_HAVE_BLAS`` to what the probe would have found: whether
SciPy ships ``scipy/linalg/cython_blas`` (found with ``PathFinder.find_spec``, which
imports nothing). Every numba function that *uses* BLAS (``np.dot``, ``np.linalg``)
calls numba's ``ensure_blas()`` when it is compiled, which imports
``scipy.linalg.cython_blas`` then, with numba's integer-width check, as without this.
``tests/test_startup.py`` checks the flag against numba's own probe and that
``np.dot`` compiles and runs after it.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys

_BLAS_PROBE = "scipy.linalg.cython_blas"


def scipy_has_cython_blas() -> bool:
    """Whether the installed SciPy has ``scipy.linalg.cython_blas``, without importing
    SciPy (numba's probe imports it: :func:`start_numba`)."""
    spec = importlib.util.find_spec("scipy")  # a top-level name: imports nothing
    if spec is None or not spec.submodule_search_locations:
        return False
    linalg = [os.path.join(p, "linalg") for p in spec.submodule_search_locations]
    return importlib.machinery.PathFinder.find_spec(_BLAS_PROBE, linalg) is not None


def start_numba() -> bool:
    """Set up numba's CPU target as its first dispatch would, without importing
    ``scipy.linalg`` for the BLAS probe (module doc). Returns False, doing nothing, when
    it is too late or moot: numba's registries already loaded, or scipy.linalg already
    imported (the probe is then free)."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return False
    from numba.core.registry import cpu_target

    refused = _BLAS_PROBE not in sys.modules
    if refused:
        sys.modules[_BLAS_PROBE] = None  # type: ignore[assignment]
    try:
        cpu_target.target_context.refresh()
    finally:
        if refused and sys.modules.get(_BLAS_PROBE, 0) is None:
            del sys.modules[_BLAS_PROBE]
    from numba.np import arraymath

    arraymath._HAVE_BLAS = scipy_has_cython_blas()
    return True
