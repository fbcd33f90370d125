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
import json, os, sys
from uavchaos.cli import main
rc = main(sys.argv[1:])
blas = os.environ.get("OPENBLAS_NUM_THREADS")
print(json.dumps({"rc": rc, "modules": sorted(sys.modules), "blas": blas}))
"""


def _plan_modules(*flags: str) -> tuple[int, set[str], str, str | None]:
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
    return res["rc"], set(res["modules"]), out[0], res["blas"]


def test_plain_plan_imports_only_what_it_runs():
    rc, modules, line, blas = _plan_modules("--max-time", "30")
    assert rc == 0 and line.startswith("arnold on 50m-0obs:")
    loaded = {m for m in modules if m.split(".")[0] in ("matplotlib", "fastapi", "optuna")}
    loaded |= {m for m in modules if m.startswith(("scipy.ndimage", "uavchaos.bench"))}
    loaded |= {m for m in modules if m.startswith(("uavchaos.tuning", "uavchaos.cli.fly"))}
    assert not loaded
    assert "uavchaos.planning.techniques.zoning.frontier" in modules  # registry still loaded
    # no OpenBLAS worker threads for a plan, unless the user asked for them
    assert blas == os.environ.get("OPENBLAS_NUM_THREADS", "1")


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
