"""The horizontal limits an autopilot flies with, read from its parameters.

The parameters and their scales are the flavour profile's ``limit_params``
(:mod:`uavchaos.mavlink.profiles`). PX4 (src/modules/mc_pos_control/multicopter_*_params.c):
``MPC_ACC_HOR`` (m/s², the AUTO trajectory generator's horizontal acceleration),
``MPC_XY_VEL_MAX`` (m/s), ``MPC_JERK_AUTO`` (m/s³). ArduPilot Copter (AC_WPNav,
AC_PosControl): ``WPNAV_ACCEL`` (cm/s², /100), ``WPNAV_SPEED`` (cm/s, /100),
``PSC_JERK_XY`` (m/s³). A parameter the autopilot does not answer is ``None`` (not an
error). :func:`stricter` combines them with the request's.
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import asdict, dataclass, field
from typing import Any

from uavchaos.mavlink.errors import ParamTimeoutError
from uavchaos.mavlink.profiles import profile_of


@dataclass(frozen=True)
class AutopilotLimits:
    """Horizontal limits in SI units (None: not read); ``params``: the raw values read."""

    max_accel_mps2: float | None = None
    max_speed_mps: float | None = None
    max_jerk_mps3: float | None = None
    params: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _usable(v: float | None) -> float | None:
    return float(v) if v is not None and math.isfinite(v) and v > 0 else None


async def read_autopilot_limits(drone: Any, timeout_s: float = 1.0) -> AutopilotLimits:
    """Read the flavour's three limit parameters at once (each within ``timeout_s``);
    missing, non-finite or non-positive values are None."""
    specs = profile_of(drone.flavour).limit_params

    async def one(name: str) -> float | None:
        try:
            return float(await drone.get_param(name, timeout_s))
        except ParamTimeoutError:
            return None

    raw = await asyncio.gather(*(one(spec.name) for spec in specs))
    pairs = list(zip(raw, specs, strict=True))
    values = [_usable(None if r is None else spec.to_si(r)) for r, spec in pairs]
    params = {spec.name: r for r, spec in pairs if r is not None}
    return AutopilotLimits(values[0], values[1], values[2], params)


def stricter(a: float | None, b: float | None) -> float | None:
    """The smaller of two limits, ignoring a missing (None) one."""
    if a is None:
        return b
    if b is None:
        return a
    return min(float(a), float(b))


@dataclass(frozen=True)
class FlownLimits:
    """The limits a flight uses: the stricter of the request's and the autopilot's."""

    max_accel_mps2: float
    max_jerk_mps3: float | None
    max_speed_mps: float | None
    requested: dict[str, float | None]
    autopilot: dict[str, float | None] | None  # None: not read

    def as_dict(self) -> dict[str, Any]:
        return {
            "max_accel_mps2": self.max_accel_mps2,
            "max_jerk_mps3": self.max_jerk_mps3,
            "max_speed_mps": self.max_speed_mps,
            "requested": dict(self.requested),
            "autopilot": None if self.autopilot is None else dict(self.autopilot),
        }


def flown_limits(
    max_accel_mps2: float,
    max_jerk_mps3: float | None,
    max_speed_mps: float | None,
    autopilot: AutopilotLimits | None,
) -> FlownLimits:
    """Combine the request's limits with the autopilot's (None: not read)."""
    ap = autopilot or AutopilotLimits()
    accel = stricter(max_accel_mps2, ap.max_accel_mps2)
    assert accel is not None
    return FlownLimits(
        max_accel_mps2=accel,
        max_jerk_mps3=stricter(max_jerk_mps3, ap.max_jerk_mps3),
        max_speed_mps=stricter(max_speed_mps, ap.max_speed_mps),
        requested={
            "max_accel_mps2": max_accel_mps2,
            "max_jerk_mps3": max_jerk_mps3,
            "max_speed_mps": max_speed_mps,
        },
        autopilot=None
        if autopilot is None
        else {
            "max_accel_mps2": ap.max_accel_mps2,
            "max_jerk_mps3": ap.max_jerk_mps3,
            "max_speed_mps": ap.max_speed_mps,
        },
    )
