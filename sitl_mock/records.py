"""What a mock vehicle records (read by tests) and keeps: received messages, events,
setpoints, mission items."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple


class Received(NamedTuple):
    t_s: float  # time.monotonic() at reception (kernel timestamp when available)
    msg: Any  # pymavlink message


class Event(NamedTuple):
    t_s: float
    kind: str
    detail: str


class Setpoint(NamedTuple):
    t_s: float  # kernel receive time (on loopback: when the sender's sendto() ran)
    north_m: float
    east_m: float
    down_m: float
    msg_type: str
    t_app_s: float  # when this process read the datagram
    velocity_mps: tuple[float, float, float] | None = None  # NED, None: ignored by type_mask
    accel_mps2: tuple[float, float, float] | None = None  # NED, None: ignored by type_mask


@dataclass
class MissionItem:
    seq: int
    frame: int
    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int | float
    y: int | float
    z: float
