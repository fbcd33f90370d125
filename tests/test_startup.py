"""Start-up of a plain ``uavchaos plan`` (issue 15 item 4): what it must not import.

A fresh process pays for every module it imports; a plain plan needs numpy, numba,
shapely and pydantic (the option declarations), not the other sub-commands' modules,
matplotlib (only for ``--plot``) or scipy.ndimage (only for the frontier techniques).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

SCRIPT = """
import gc, json, os, sys
from uavchaos.cli import main
rc = main()  # the command line: sys.argv[1:]
blas = os.environ.get("OPENBLAS_NUM_THREADS")
gc_ = [gc.isenabled(), gc.get_freeze_count()]
print(json.dumps({"rc": rc, "modules": sorted(sys.modules), "blas": blas, "gc": gc_}))
"""


def _plan_modules(*flags: str) -> tuple[int, set[str], str, str | None, list]:
    out = (
        subprocess.run(
            [sys.executable, "-c", SCRIPT, "plan", "--preset", "50m-0obs", "--quiet", *flags],
            capture_output=True,
            text=True,
            check=True,
        )
        .stdout.strip()
        .splitlines()
    )
    res = json.loads(out[-1])
    return res["rc"], set(res["modules"]), out[0], res["blas"], res["gc"]


def test_plain_plan_imports_only_what_it_runs():
    rc, modules, line, blas, gc_ = _plan_modules("--max-time", "30")
    assert rc == 0 and line.startswith("arnold on 50m-0obs:")
    loaded = {m for m in modules if m.split(".")[0] in ("matplotlib", "fastapi", "optuna")}
    loaded |= {m for m in modules if m.startswith(("scipy.ndimage", "uavchaos.bench"))}
    loaded |= {m for m in modules if m.startswith(("uavchaos.tuning", "uavchaos.cli.fly"))}
    # numba's BLAS probe is answered without SciPy's linear algebra (cli/startup.py)
    loaded |= {m for m in modules if m.startswith(("scipy.linalg", "numpy.f2py"))}
    assert not loaded
    assert "numba.np.arraymath" in modules  # numba's CPU target was set up
    # no technique named and no --extra: the technique modules are not imported
    assert not {m for m in modules if m.startswith("uavchaos.planning.techniques.")} - {
        "uavchaos.planning.techniques.contract"
    }
    # no OpenBLAS worker threads for a plan, unless the user asked for them
    assert blas == os.environ.get("OPENBLAS_NUM_THREADS", "1")
    # the collector is on again after the start-up, its objects frozen (cli.resume_gc)
    assert gc_[0] and gc_[1] > 50_000


def test_a_technique_or_an_extra_key_loads_the_registry():
    # (a technique named needs its module: every technique test runs that case)
    rc, modules, line, _, _ = _plan_modules("--max-time", "5", "--extra", "zone_policy=density")
    assert rc == 0 and line.startswith("arnold on 50m-0obs:")
    assert "uavchaos.planning.techniques.zoning.technique" in modules


def test_the_plain_planner_skips_only_what_the_registry_would_accept():
    # validate_techniques skips the registry when no technique is named and extra is
    # empty: what it skips is every model's check of its defaults, which must pass
    from uavchaos.errors import InvalidInputError
    from uavchaos.planning.planner import PlannerConfig
    from uavchaos.planning.techniques import build_techniques, option_models

    for model in option_models().values():
        model.from_extra({})
    assert build_techniques(PlannerConfig()) == []
    try:
        PlannerConfig(extra={"no_such_key": 1})
    except InvalidInputError as exc:
        assert exc.field == "planner.extra.no_such_key"
    else:
        raise AssertionError("an unknown extra key was accepted")


def test_plan_called_in_a_program_freezes_none_of_its_objects(capsys):
    import gc

    from uavchaos.cli import main

    # other in-process tests (fly, the service) freeze their start-up objects; those may
    # die during the plan, so the count may fall, but a freeze by main would raise it
    frozen = gc.get_freeze_count()
    assert main(["plan", "--preset", "50m-0obs", "--quiet", "--max-time", "5"]) == 0
    assert gc.isenabled() and gc.get_freeze_count() <= frozen
    assert capsys.readouterr().out.startswith("arnold on 50m-0obs:")


def test_bench_tuning_speed_only_needs_the_cached_studies(tmp_path):
    from uavchaos.cli import main

    missing = tmp_path / "none.json"
    assert main(["bench", "tuning", "--speed-only", "--cache", str(missing)]) == 2
    empty = tmp_path / "empty.json"
    empty.write_text("{}")
    assert main(["bench", "tuning", "--speed-only", "--cache", str(empty)]) == 2


def test_bench_tuning_speed_text_renders_old_and_new_measurements():
    from uavchaos.bench.tuning import PHASES_HEADER, SPEED_HEADER, _speed_text

    old = _speed_text([["200m-0obs, 4 m", "1.03 s", "2.87 s"]])
    assert "| 200m-0obs, 4 m | 1.03 s | 2.87 s |" in old and "Median of 3" in old
    new = _speed_text(
        {
            "rows": [
                ["200m-0obs, 4 m", "366,411", "0.45 s (0.5)", "0.50 s", "1.4 s (1.5)", "1.50 s"]
            ],
            "phases": [["plan", "0.400", "the compiled loop"]],
            "pieces": [["mirror", "0.060", "164 ns"]],
            "load": [0.5, 1.25],
        }
    )
    assert "| " + " | ".join(SPEED_HEADER) + " |" in new
    assert "| " + " | ".join(PHASES_HEADER) + " |" in new
    assert "| 200m-0obs, 4 m | 366,411 | 0.45 s (0.5) | 0.50 s | 1.4 s (1.5) | 1.50 s |" in new
    assert "Load average 0.5 before and 1.2 after" in new


NUMBA_PROBE = """
import json, sys
if sys.argv[1] == "start":
    from uavchaos.cli.startup import start_numba
    assert start_numba()
    assert "scipy.linalg" not in sys.modules
from numba.core.registry import cpu_target
cpu_target.target_context.refresh()  # numba's own set-up (its first dispatch), if not done
from numba.np import arraymath
out = {"blas": arraymath._HAVE_BLAS, "linalg": "scipy.linalg" in sys.modules}
if sys.argv[1] == "start":  # np.dot (BLAS) still compiles: numba imports SciPy's BLAS then
    import numba
    import numpy as np
    out["dot"] = float(numba.njit(lambda a, b: np.dot(a, b))(np.arange(3.0), np.arange(3.0)))
    out["linalg"] = "scipy.linalg.cython_blas" in sys.modules
print(json.dumps(out))
"""


def _probe(mode: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", NUMBA_PROBE, mode], capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_start_numba_answers_the_blas_probe_as_numba_does():
    from uavchaos.cli.startup import scipy_has_cython_blas

    own, ours = _probe("numba"), _probe("start")
    # the flag numba's probe sets (importing scipy.linalg.cython_blas) is the one
    # start_numba finds on disk without importing it
    assert ours["blas"] is own["blas"] is scipy_has_cython_blas() is own["linalg"]
    assert ours["dot"] == 5.0 and ours["linalg"]


def test_start_numba_does_nothing_once_numba_is_set_up():
    from numba.core.registry import cpu_target

    from uavchaos.cli.startup import start_numba

    cpu_target.target_context.refresh()
    assert start_numba() is False
