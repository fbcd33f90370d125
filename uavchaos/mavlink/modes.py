"""Flight-mode encodings of PX4 and ArduPilot Copter as carried in ``HEARTBEAT.custom_mode``.

PX4 packs its mode as ``main_mode << 16 | sub_mode << 24`` (px4_custom_mode.h; OFFBOARD is
main mode 6, so ``custom_mode == 6 << 16 == 393216``). ArduCopter uses a plain mode number
(GUIDED = 4, AUTO = 3, RTL = 6, LAND = 9). Both set ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``
in ``base_mode``; MAVSDK reads the mode only when that flag is set.

The tables live in the flavour profiles (:mod:`uavchaos.mavlink.profiles`, built from
pymavlink's own tables); this module is the by-flavour view of them. The mock has its own
tables (``sitl_mock.profiles``); tests/test_mock_modes.py checks both against pymavlink.
"""

from __future__ import annotations

from uavchaos.mavlink.profiles import PROFILES, Flavour, profile_for_autopilot

__all__ = [
    "EXTERNAL_MODE",
    "HOLD_MODE",
    "LAND_MODE",
    "MISSION_MODE",
    "RTL_MODE",
    "TAKEOFF_MODE",
    "Flavour",
    "decode_mode",
    "encode_mode",
    "flavour_of_autopilot",
]

# The mode an external controller flies in, per flavour (and hold, land, ...).
EXTERNAL_MODE = {f: p.external_mode for f, p in PROFILES.items()}
MISSION_MODE = {f: p.mission_mode for f, p in PROFILES.items()}
HOLD_MODE = {f: p.hold_mode for f, p in PROFILES.items()}
LAND_MODE = {f: p.land_mode for f, p in PROFILES.items()}
RTL_MODE = {f: p.rtl_mode for f, p in PROFILES.items()}
TAKEOFF_MODE = {f: p.takeoff.mode for f, p in PROFILES.items()}


def encode_mode(flavour: Flavour, name: str) -> int:
    """``custom_mode`` for a mode name; raises ``KeyError`` for an unknown name."""
    return PROFILES[flavour].modes.encode(name)


def decode_mode(flavour: Flavour, custom_mode: int) -> str:
    """Mode name for a ``custom_mode``; ``"UNKNOWN(n)"`` when not in the table."""
    return PROFILES[flavour].modes.decode(custom_mode)


def flavour_of_autopilot(autopilot: int) -> Flavour | None:
    prof = profile_for_autopilot(autopilot)
    return None if prof is None else prof.flavour
