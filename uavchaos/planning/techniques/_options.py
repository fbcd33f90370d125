"""Reading technique options from ``PlannerConfig.extra`` with their ranges.

Each reader returns the default when the key is absent and otherwise checks type and
range, raising :class:`InvalidInputError` naming ``planner.extra.<key>`` and the reason
(HTTP 422 in the service, a one-line error with exit code 2 in the CLI). The upper
bounds keep a request from asking for unbounded work (e.g. a billion hit rounds).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from uavchaos.errors import InvalidInputError


def _field(key: str) -> str:
    return f"planner.extra.{key}"


def opt_int(extra: Mapping[str, Any], key: str, default: int, lo: int, hi: int) -> int:
    """An integer in [lo, hi] (a float with an integral value is accepted)."""
    v = extra.get(key, default)
    if isinstance(v, float) and math.isfinite(v) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int):
        raise InvalidInputError(_field(key), f"must be an integer in [{lo}, {hi}]")
    if not lo <= v <= hi:
        raise InvalidInputError(_field(key), f"must be in [{lo}, {hi}], got {v}")
    return v


def opt_float(
    extra: Mapping[str, Any],
    key: str,
    default: float,
    lo: float,
    hi: float,
    lo_open: bool = False,
) -> float:
    """A finite number in [lo, hi] (or (lo, hi] with ``lo_open``)."""
    v = extra.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InvalidInputError(_field(key), "must be a finite number")
    left = "(" if lo_open else "["
    if (v <= lo if lo_open else v < lo) or v > hi:
        raise InvalidInputError(_field(key), f"must be in {left}{lo:g}, {hi:g}], got {v:g}")
    return float(v)


def opt_choice(extra: Mapping[str, Any], key: str, default: Any, choices: Sequence[Any]) -> Any:
    """One of ``choices`` (compared with ==; 1 and 1.0 are the same choice)."""
    v = extra.get(key, default)
    if isinstance(v, bool) or v not in choices:
        shown = ", ".join(str(c) for c in choices)
        raise InvalidInputError(_field(key), f"must be one of {shown}")
    return v


def opt_bool(extra: Mapping[str, Any], key: str, default: bool) -> bool:
    v = extra.get(key, default)
    if not isinstance(v, bool):
        raise InvalidInputError(_field(key), "must be true or false")
    return v
