"""Start-up of a plain ``uavchaos plan`` (issue 15 item 4): what it must not import.

A fresh process pays for every module it imports; a plain plan needs numpy, numba,
shapely and pydantic (the option declarations), not the other sub-commands' modules,
matplotlib (only for ``--plot``) or scipy.ndimage (only for the frontier techniques).
"""

from __future__ import annotations

import json
import subprocess
import sys

SCRIPT = """
import json, sys
from uavchaos.cli import main
rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "modules": sorted(sys.modules)}))
"""


def _plan_modules(*flags: str) -> tuple[int, set[str], str]:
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
    return res["rc"], set(res["modules"]), out[0]


def test_plain_plan_imports_only_what_it_runs():
    rc, modules, line = _plan_modules("--max-time", "30")
    assert rc == 0 and line.startswith("arnold on 50m-0obs:")
    loaded = {m for m in modules if m.split(".")[0] in ("matplotlib", "fastapi", "optuna")}
    loaded |= {m for m in modules if m.startswith(("scipy.ndimage", "uavchaos.bench"))}
    loaded |= {m for m in modules if m.startswith(("uavchaos.tuning", "uavchaos.cli.fly"))}
    assert not loaded
    assert "uavchaos.planning.techniques.zoning.frontier" in modules  # registry still loaded
