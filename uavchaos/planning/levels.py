"""The ``unpredictability`` setting: named points on the measured frontier between speed
and learnability (``uavchaos bench unpredictability``, docs/unpredictability.md).

Each level is a set of planner options. :func:`apply_level` gives them to every option a
configuration leaves at its declared default; options given explicitly win, and the
level's technique options (``extra``) are merged under the configuration's own.

Measured at the thesis' robot (1 m/s, 1 m sensor), four 50 m presets, 10 held-out seeds
(docs/results/unpredictability.md): time to 90 % as a multiple of the sweep bound, and the
learned intruder's 30 s error / stay (worst preset):

| level | planner | x bound | error / stay |
|---|---|---|---|
| fast | rays, best of 3 chaotic headings | 1.00 | 0.74 |
| balanced | rays, legs <= 8 s | 0.94 | 0.76 |
| high | rays, legs <= 10 s, picks >= 90 deg apart | 1.15 | 0.85 |

At drone speeds (``bench flight``, flown at 10 m/s) ``fast`` is the fastest chaotic
planner but learnable on a 500 m field with a camera footprint (0.43); ``high`` keeps 0.85
or more on every field at up to 1.43 x fast's flown time. Picks 60 deg apart (the first
``high``) gave 0.79 there. (The 500 m field's figures are those with the zoning
criterion's footprint count, ``visit_count`` auto; before it, 0.58, 0.81 and 0.77.)
"""

from __future__ import annotations

from typing import Any

_HYBRID: dict[str, Any] = {
    "system": "arnold",
    "index": 3,
    "transit": "logistic",
    "c": 1.0,
    "block_steps": 301,
    "techniques": ("orientation", "rays"),
}

LEVELS: dict[str, dict[str, Any]] = {
    "none": {},  # the options as given
    "fast": {**_HYBRID, "extra": {}},
    "balanced": {**_HYBRID, "extra": {"ray_max_s": 8.0}},
    "high": {**_HYBRID, "extra": {"ray_max_s": 10.0, "ray_spread_deg": 90.0}},
}


def level_values(level: str, given: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """The option values of a configuration ``given`` under ``level``: the level's value
    wherever ``given`` holds the declared default, ``extra`` merged (given keys win)."""
    out = dict(given)
    for key, value in LEVELS[level].items():
        if key == "extra":
            out["extra"] = {**value, **dict(given.get("extra") or {})}
        elif given.get(key) == defaults.get(key):
            out[key] = value
    return out
