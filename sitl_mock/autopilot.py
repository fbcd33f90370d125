"""The mock autopilot: a PX4- or ArduPilot-flavoured MAVLink 2 vehicle on a UDP socket.

One :class:`MockAutopilot` is one vehicle (one system id, one UDP socket). It runs on a
:class:`~sitl_mock.runner.MockRunner` thread (``start()``/``stop()`` make one for it), or
several share one runner (the 50-vehicle benchmark). Every message it accepts is recorded
(``received``), with the kernel's receive time when available, so tests can assert on the
vehicle's side of the link rather than on the test's wall clock.

Rules enforced (see docs/mavlink.md for sources): PX4 refuses OFFBOARD unless a setpoint
newer than ``COM_OF_LOSS_T`` arrived, and falls back to Hold (AUTO.LOITER) once setpoints
stop for ``COM_OF_LOSS_T``; both flavours refuse to arm when armed and to take off when
disarmed; ArduCopter takes NAV_TAKEOFF only in modes with a user takeoff (GUIDED,
LOITER, ...; not STABILIZE); disarming in the air is refused; an armed vehicle left on
the ground disarms itself after ``COM_DISARM_PRFLT``/``DISARM_DELAY``.
"""

from __future__ import annotations

import heapq
import math
import random
import socket
import struct
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from sitl_mock.model import (
    DYNAMICS,
    CascadeGains,
    CascadeModel,
    VehicleLimits,
    VehicleModel,
    make_model,
)
from uavchaos.mavlink.geo import GeoOrigin, geodetic_to_ned, ned_to_geodetic
from uavchaos.mavlink.modes import (
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_PX4,
    Flavour,
    decode_mode,
    encode_mode,
)

M = mavlink
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
DEFAULT_ORIGIN = GeoOrigin(47.397742, 8.545594, 488.0)

ALL_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_PREARM_CHECK
)

# Reported (and, where noted, used) parameters with their defaults. Sources: PX4
# src/modules/mc_pos_control/multicopter_*_params.c (gain: MPC_XY_P, MPC_XY_VEL_P_ACC,
# MPC_Z_P, MPC_Z_VEL_P_ACC; limits: MPC_XY_VEL_MAX, MPC_TILTMAX_AIR; autonomous:
# MPC_ACC_HOR, MPC_JERK_AUTO, MPC_XY_CRUISE; position mode: MPC_ACC_HOR_MAX, MPC_JERK_MAX),
# src/modules/navigator/geofence_params.c (GF_*), src/modules/commander (COM_*).
# ArduPilot: libraries/AC_AttitudeControl/AC_PosControl.cpp (PSC_*),
# libraries/AC_WPNav/AC_WPNav.cpp (WPNAV_*), libraries/AC_Fence/AC_Fence.cpp (FENCE_*),
# ArduCopter/Parameters.cpp (ANGLE_MAX, LAND_SPEED, RTL_ALT, DISARM_DELAY).
# docs/mock.md lists them all.
PX4_PARAMS = {
    "COM_OF_LOSS_T": 1.0,
    "COM_OBL_RC_ACT": 5.0,  # 5 = Hold
    "COM_DISARM_PRFLT": 10.0,
    "COM_DISARM_LAND": 2.0,
    "MIS_TAKEOFF_ALT": 2.5,
    "MPC_XY_CRUISE": 5.0,
    "MPC_XY_VEL_MAX": 12.0,  # used: cascade speed limit
    "MPC_XY_P": 0.95,  # used: position -> velocity (1/s)
    "MPC_XY_VEL_P_ACC": 1.8,  # used: velocity -> acceleration (1/s)
    "MPC_Z_P": 1.0,  # used
    "MPC_Z_VEL_P_ACC": 4.0,  # used
    "MPC_TILTMAX_AIR": 45.0,  # used: deg, horizontal acceleration <= g tan(tilt)
    "MPC_ACC_HOR": 3.0,  # used in AUTO modes only (braking of the square-root shaping)
    "MPC_ACC_HOR_MAX": 5.0,  # reported only
    "MPC_JERK_AUTO": 4.0,  # reported only (no jerk limit in the mock)
    "MPC_JERK_MAX": 8.0,  # reported only
    "MPC_Z_VEL_MAX_UP": 4.0,
    "MPC_LAND_SPEED": 1.5,
    "NAV_ACC_RAD": 2.0,
    "RTL_RETURN_ALT": 30.0,
    "GF_ACTION": 2.0,  # 2 = Hold (reported only: the mock has no geofence)
    "GF_PREDICT": 0.0,
    "MAV_SYS_ID": 1.0,
}
ARDUPILOT_PARAMS = {
    "PSC_POSXY_P": 1.0,  # used: position -> velocity (1/s)
    "PSC_VELXY_P": 2.0,  # used: velocity -> acceleration (1/s)
    "PSC_POSZ_P": 1.0,  # used
    "PSC_VELZ_P": 5.0,  # used
    "PSC_JERK_XY": 5.0,  # m/s^3, reported only (no jerk limit in the mock)
    "ANGLE_MAX": 3000.0,  # used: centidegrees, horizontal acceleration <= g tan(angle)
    "WPNAV_SPEED": 1000.0,  # used: cm/s, cascade speed limit and mission speed
    "WPNAV_ACCEL": 250.0,  # used: cm/s/s, braking of the square-root position controller
    "WPNAV_RADIUS": 200.0,  # cm
    "WPNAV_SPEED_UP": 250.0,
    "LAND_SPEED": 150.0,  # cm/s
    "RTL_ALT": 1500.0,  # cm
    "DISARM_DELAY": 10.0,
    "FS_GCS_ENABLE": 0.0,
    "FENCE_MARGIN": 2.0,  # m (reported only: the mock has no geofence)
    "FENCE_ACTION": 1.0,
    "SYSID_THISMAV": 1.0,
}


def default_params(
    flavour: Flavour | str,
    limits: VehicleLimits | None = None,
    sysid: int = 1,
    overrides: dict[str, float] | None = None,
) -> dict[str, float]:
    """The parameter table a vehicle starts with.

    ``limits.max_speed_mps`` sets the speed limit parameter (MPC_XY_VEL_MAX; WPNAV_SPEED
    capped at it) as before; ``limits.max_accel_mps2`` is the *airframe* limit and does not
    change MPC_ACC_HOR / WPNAV_ACCEL, which keep their defaults unless ``overrides`` set
    them. ``overrides`` win over everything (names not in the table are added).
    """
    lim = limits or VehicleLimits()
    if Flavour(flavour) == Flavour.PX4:
        params = dict(PX4_PARAMS)
        params["MPC_XY_VEL_MAX"] = lim.max_speed_mps
        params["MPC_XY_CRUISE"] = min(params["MPC_XY_CRUISE"], lim.max_speed_mps)
        params["MAV_SYS_ID"] = float(sysid)
    else:
        params = dict(ARDUPILOT_PARAMS)
        params["WPNAV_SPEED"] = min(params["WPNAV_SPEED"], lim.max_speed_mps * 100)
        params["SYSID_THISMAV"] = float(sysid)
    params.update({k: float(v) for k, v in (overrides or {}).items()})
    return params


def cascade_gains(
    flavour: Flavour | str, params: dict[str, float], auto_mode: bool = False
) -> CascadeGains:
    """The cascade's gains and limits read from a parameter table.

    PX4: MPC_XY_P, MPC_XY_VEL_P_ACC, MPC_XY_VEL_MAX, MPC_TILTMAX_AIR, MPC_Z_P,
    MPC_Z_VEL_P_ACC; a linear position loop in OFFBOARD, and in AUTO modes (``auto_mode``)
    a square-root one braking at MPC_ACC_HOR (standing in for the trajectory generator).
    ArduPilot: PSC_POSXY_P, PSC_VELXY_P, WPNAV_SPEED (cm/s), ANGLE_MAX (cdeg), PSC_POSZ_P,
    PSC_VELZ_P, and always the square-root controller braking at WPNAV_ACCEL (cm/s/s).
    """
    p = params
    if Flavour(flavour) == Flavour.PX4:
        return CascadeGains(
            pos_xy_p_per_s=p["MPC_XY_P"],
            vel_xy_p_per_s=p["MPC_XY_VEL_P_ACC"],
            xy_speed_max_mps=p["MPC_XY_VEL_MAX"],
            tilt_max_deg=p["MPC_TILTMAX_AIR"],
            pos_shaping_accel_mps2=p["MPC_ACC_HOR"] if auto_mode else None,
            pos_z_p_per_s=p["MPC_Z_P"],
            vel_z_p_per_s=p["MPC_Z_VEL_P_ACC"],
        )
    return CascadeGains(
        pos_xy_p_per_s=p["PSC_POSXY_P"],
        vel_xy_p_per_s=p["PSC_VELXY_P"],
        xy_speed_max_mps=p["WPNAV_SPEED"] / 100.0,
        tilt_max_deg=p["ANGLE_MAX"] / 100.0,
        pos_shaping_accel_mps2=p["WPNAV_ACCEL"] / 100.0,
        pos_z_p_per_s=p["PSC_POSZ_P"],
        vel_z_p_per_s=p["PSC_VELZ_P"],
    )


EXTERNAL = "external"
HOLD = "hold"
TAKEOFF = "takeoff"
MISSION = "mission"
RTL = "rtl"
LAND = "land"


@dataclass
class FaultConfig:
    """Fault injection. Times are seconds after ``start()``."""

    loss_pct: float = 0.0  # each datagram, each direction, dropped with this probability
    latency_s: float = 0.0  # added one way, each direction
    outages: list[tuple[float, float]] = field(default_factory=list)  # (start_s, duration_s)
    reboot_at_s: list[float] = field(default_factory=list)
    reboot_duration_s: float = 1.5
    seed: int = 0


@dataclass
class MockConfig:
    flavour: Flavour = Flavour.PX4
    sysid: int = 1
    origin: GeoOrigin = DEFAULT_ORIGIN
    bind_host: str = "127.0.0.1"
    bind_port: int = 0  # 0: the OS picks; read ``MockAutopilot.port``
    remote: tuple[str, int] | None = None  # None: reply to the last sender
    limits: VehicleLimits = field(default_factory=VehicleLimits)
    faults: FaultConfig = field(default_factory=FaultConfig)
    telemetry_hz: float = 10.0  # ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT
    status_hz: float = 1.0  # HEARTBEAT, SYS_STATUS, EXTENDED_SYS_STATE (HOME_POSITION / 2)
    physics_hz: float = 50.0
    signing_key: bytes | None = None  # 32 bytes: sign outgoing, refuse unsigned incoming
    record_max: int = 200_000
    params: dict[str, float] = field(default_factory=dict)  # overrides
    # "cascade" (PX4 / ArduPilot position-velocity cascade, gains from ``params``) or
    # "kinematic" (the older follower; see sitl_mock/model.py)
    dynamics: str = "cascade"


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
class _Item:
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


class _Writer:
    def __init__(self, ap: MockAutopilot) -> None:
        self.ap = ap

    def write(self, buf: bytes) -> None:
        self.ap._send_raw(bytes(buf))


class MockAutopilot:
    """A simulated vehicle speaking MAVLink 2 over UDP."""

    def __init__(self, config: MockConfig | None = None, **kwargs: Any) -> None:
        cfg = config or MockConfig(**kwargs)
        self.cfg = cfg
        self.flavour = Flavour(cfg.flavour)
        self.sysid = cfg.sysid
        self.origin = cfg.origin
        self._rng = random.Random(cfg.faults.seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
            self._kernel_ts = True
        except OSError:
            self._kernel_ts = False
        self.sock.bind((cfg.bind_host, cfg.bind_port))
        self.sock.setblocking(False)
        self.port: int = self.sock.getsockname()[1]
        self.remote: tuple[str, int] | None = cfg.remote
        self.mav = M.MAVLink(_Writer(self), srcSystem=cfg.sysid, srcComponent=1)
        self.mav.robust_parsing = True
        if cfg.signing_key is not None:
            if len(cfg.signing_key) != 32:
                raise ValueError("signing_key must be 32 bytes")
            self.mav.signing.secret_key = cfg.signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.allow_unsigned_callback = lambda _mav, _msgid: False
            self.mav.signing.link_id = 0
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)
        if cfg.dynamics not in DYNAMICS:
            raise ValueError(f"dynamics must be one of {DYNAMICS}, got {cfg.dynamics!r}")
        self.params = default_params(self.flavour, cfg.limits, cfg.sysid, cfg.params)
        self.lock = threading.RLock()
        # records (read by tests from other threads; append-only)
        self.received: deque[Received] = deque(maxlen=cfg.record_max)
        self.events: list[Event] = []
        self.setpoints: deque[Setpoint] = deque(maxlen=cfg.record_max)
        self.track: deque[tuple[float, float, float, float]] = deque(maxlen=cfg.record_max)
        self.commands: list[tuple[float, int, int]] = []  # (t_s, command, result)
        self.sent_counts: dict[str, int] = {}
        self.dropped_in = 0
        self.dropped_out = 0
        self._delayed_out: list[tuple[float, int, bytes]] = []
        self._delayed_in: list[tuple[float, int, bytes, float]] = []
        self._seq = 0
        self.t_start = time.monotonic()
        self._outages = [(self.t_start + s, self.t_start + s + d) for s, d in cfg.faults.outages]
        self._reboots = sorted(self.t_start + s for s in cfg.faults.reboot_at_s)
        self._outage_until = 0.0
        self._in_outage = False
        self._reset_vehicle(self.t_start)
        self.mission: list[_Item] = []
        self._upload: dict[str, Any] | None = None
        self._running = False
        self._runner: Any = None
        self._t_app = 0.0

    # ------------------------------------------------------------------ state
    def _reset_vehicle(self, now: float, keep_position: bool = False) -> None:
        old = getattr(self, "model", None)
        self.model: VehicleModel | CascadeModel = make_model(
            self.cfg.dynamics, self.cfg.limits, self._gains(auto_mode=True)
        )
        if keep_position and old is not None:
            self.model.north_m, self.model.east_m = old.north_m, old.east_m
        self.t_boot = now
        self.armed = False
        self.mode = "AUTO.LOITER" if self.flavour == Flavour.PX4 else "STABILIZE"
        self.hold_target: tuple[float, float, float] | None = None
        self.ext_target: tuple[float, float, float] | None = None
        self.ext_velocity: tuple[float, float, float] | None = None
        self.ext_accel: tuple[float, float, float] | None = None
        self.last_setpoint_t = -math.inf
        self.mission_current = 0
        self.mission_speed_mps: float | None = None
        self.rtl_phase = "climb"
        self.landed_since = now
        self.after_landing = False
        self._last_phys = now
        status = 1.0 / self.cfg.status_hz
        self.streams: dict[int, float] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: status,
            M.MAVLINK_MSG_ID_SYS_STATUS: status,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: status,
            M.MAVLINK_MSG_ID_ATTITUDE: 1.0 / self.cfg.telemetry_hz,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 1.0 / self.cfg.telemetry_hz,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 1.0 / self.cfg.telemetry_hz,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
            M.MAVLINK_MSG_ID_HOME_POSITION: 2.0 * status,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
        }
        self._next_due = {mid: now for mid in self.streams}

    @property
    def mode_number(self) -> int:
        return encode_mode(self.flavour, self.mode)

    def _param(self, name: str) -> float:
        return self.params[name]

    def _gains(self, auto_mode: bool) -> CascadeGains:
        return cascade_gains(self.flavour, self.params, auto_mode)

    @property
    def offboard_loss_s(self) -> float:
        return self.params.get("COM_OF_LOSS_T", 1.0)

    def behaviour(self) -> str:
        m = self.mode
        if self.flavour == Flavour.PX4:
            return {
                "OFFBOARD": EXTERNAL,
                "AUTO.TAKEOFF": TAKEOFF,
                "AUTO.MISSION": MISSION,
                "AUTO.RTL": RTL,
                "AUTO.LAND": LAND,
            }.get(m, HOLD)
        return {"GUIDED": EXTERNAL, "AUTO": MISSION, "RTL": RTL, "LAND": LAND}.get(m, HOLD)

    def _set_mode(self, name: str, now: float, by: str) -> None:
        if name == self.mode:
            return
        self.mode = name
        self.hold_target = self.model.position()
        if name in ("AUTO.RTL", "RTL"):
            self.rtl_phase = "climb"
        if self.flavour == Flavour.ARDUPILOT and name == "GUIDED":
            self.ext_target = self.model.position() if not self.model.on_ground else None
            self.ext_velocity = None
            self.ext_accel = None
        self.events.append(Event(now, "mode", f"{name} by {by}"))
        if self.flavour == Flavour.PX4:
            self._statustext(6, f"Mode: {name}")

    # ------------------------------------------------------------------ public (thread-safe)
    def start(self) -> MockAutopilot:
        """Run this vehicle on its own runner thread."""
        from sitl_mock.runner import MockRunner

        self._runner = MockRunner([self])
        self._runner.start()
        return self

    def stop(self) -> None:
        if self._runner is not None:
            self._runner.stop()
            self._runner = None

    def close(self) -> None:
        self.stop()
        self.sock.close()

    def __enter__(self) -> MockAutopilot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def pilot_set_mode(self, name: str) -> None:
        """Simulate a pilot flipping the RC mode switch."""
        with self.lock:
            encode_mode(self.flavour, name)
            self._set_mode(name.upper(), time.monotonic(), "pilot")

    def start_outage(self, duration_s: float) -> None:
        with self.lock:
            now = time.monotonic()
            self._outages.append((now, now + duration_s))

    def reboot(self) -> None:
        with self.lock:
            self._reboots.append(time.monotonic())
            self._reboots.sort()

    def snapshot(self) -> dict[str, Any]:
        with self.lock:
            n, e, d = self.model.position()
            return {
                "armed": self.armed,
                "mode": self.mode,
                "north_m": n,
                "east_m": e,
                "down_m": d,
                "on_ground": self.model.on_ground,
                "mission_current": self.mission_current,
                "mission_count": len(self.mission),
            }

    def received_of(self, msg_type: str) -> list[Received]:
        return [r for r in list(self.received) if r.msg.get_type() == msg_type]

    # ------------------------------------------------------------------ link layer
    def _link_down(self, now: float) -> bool:
        return any(a <= now < b for a, b in self._outages)

    def _send_raw(self, buf: bytes) -> None:
        now = time.monotonic()
        if self._link_down(now) or self.remote is None:
            self.dropped_out += 1
            return
        f = self.cfg.faults
        if f.loss_pct > 0 and self._rng.random() * 100.0 < f.loss_pct:
            self.dropped_out += 1
            return
        if f.latency_s > 0:
            self._seq += 1
            heapq.heappush(self._delayed_out, (now + f.latency_s, self._seq, buf))
            return
        self._sendto(buf)

    def _sendto(self, buf: bytes) -> None:
        if self.remote is None:
            return
        try:
            self.sock.sendto(buf, self.remote)
        except OSError:
            self.dropped_out += 1

    def _read_socket(self, wall_minus_mono: float) -> None:
        """Drain the socket (called by the runner when readable)."""
        for _ in range(256):
            try:
                if self._kernel_ts:
                    data, anc, _flags, addr = self.sock.recvmsg(65535, 64)
                else:
                    data, addr = self.sock.recvfrom(65535)
                    anc = []
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            now = time.monotonic()
            t_rx = now
            for level, kind, cdata in anc:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(cdata) >= 16:
                    sec, nsec = struct.unpack("qq", cdata[:16])
                    t_rx = min(now, sec + nsec * 1e-9 - wall_minus_mono)
            with self.lock:
                self._t_app = now
                self._on_datagram(data, addr, now, t_rx)

    def _on_datagram(self, data: bytes, addr: tuple[str, int], now: float, t_rx: float) -> None:
        if self._link_down(now):
            self.dropped_in += 1
            return
        f = self.cfg.faults
        if f.loss_pct > 0 and self._rng.random() * 100.0 < f.loss_pct:
            self.dropped_in += 1
            return
        if self.cfg.remote is None:
            self.remote = addr
        if f.latency_s > 0:
            self._seq += 1
            heapq.heappush(self._delayed_in, (now + f.latency_s, self._seq, data, t_rx))
            return
        self._process(data, t_rx)

    def _process(self, data: bytes, t_rx: float) -> None:
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - malformed input must never kill the vehicle
            return
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                continue
            self.received.append(Received(t_rx, msg))
            try:
                self._handle(msg, t_rx)
            except Exception as exc:  # noqa: BLE001
                self.events.append(Event(t_rx, "error", f"{msg.get_type()}: {exc!r}"))

    @property
    def rejected_unsigned(self) -> int:
        return self.mav.signing.reject_count + self.mav.signing.badsig_count

    # ------------------------------------------------------------------ periodic work
    def next_wakeup(self) -> float:
        t = self._last_phys + 1.0 / self.cfg.physics_hz
        t = min(t, min(self._next_due.values()))
        if self._delayed_out:
            t = min(t, self._delayed_out[0][0])
        if self._delayed_in:
            t = min(t, self._delayed_in[0][0])
        return t

    def tick(self, now: float) -> None:
        with self.lock:
            while self._delayed_in and self._delayed_in[0][0] <= now:
                _, _, data, t_rx = heapq.heappop(self._delayed_in)
                self._t_app = now
                self._process(data, t_rx)
            while self._delayed_out and self._delayed_out[0][0] <= now:
                _, _, buf = heapq.heappop(self._delayed_out)
                if not self._link_down(now):
                    self._sendto(buf)
            down = self._link_down(now)
            if down != self._in_outage:
                self._in_outage = down
                self.events.append(Event(now, "outage_start" if down else "outage_end", ""))
            if self._upload is not None:
                self.resend_pending_request(now)
            if self._reboots and self._reboots[0] <= now:
                self._reboots.pop(0)
                self._do_reboot(now)
            dt = now - self._last_phys
            if dt >= 1.0 / self.cfg.physics_hz:
                self._last_phys = now
                self._physics(min(dt, 0.1), now)
            for mid, interval in self.streams.items():
                if interval > 0 and self._next_due[mid] <= now:
                    self._next_due[mid] = max(self._next_due[mid] + interval, now)
                    self._send_message(mid, now)

    def _do_reboot(self, now: float) -> None:
        dur = self.cfg.faults.reboot_duration_s
        self._outages.append((now, now + dur))
        self.events.append(Event(now, "reboot", f"{dur:.1f} s silent"))
        self._reset_vehicle(now + dur, keep_position=True)
        self._last_phys = now

    def _physics(self, dt: float, now: float) -> None:
        m = self.model
        if not self.armed:
            m.stop()
            m.down_m = 0.0
            self.track.append((now, m.north_m, m.east_m, m.down_m))
            return
        beh = self.behaviour()
        target: tuple[float, float, float] | None = None
        vel_ff = None
        acc_ff = None
        speed_limit = None
        descent_limit = None
        if beh == EXTERNAL:
            if self.flavour == Flavour.PX4 and now - self.last_setpoint_t > self.offboard_loss_s:
                self._statustext(4, "Offboard lost: switching to Hold")
                self._set_mode("AUTO.LOITER", now, "failsafe")
                target = self.hold_target
            elif self.flavour == Flavour.ARDUPILOT and m.on_ground and self.ext_target is None:
                target = None
            else:
                target = self.ext_target
                vel_ff = self.ext_velocity
                acc_ff = self.ext_accel
                if target is None and vel_ff is None:
                    target = self.hold_target
                    acc_ff = None
        elif beh == HOLD:
            target = self.hold_target
        elif beh == TAKEOFF:
            target = self.hold_target
            if target is not None and abs(m.down_m - target[2]) < 0.3:
                self._set_mode("AUTO.LOITER", now, "takeoff complete")
        elif beh == LAND:
            target = (m.north_m, m.east_m, 1.0)
            descent_limit = self._land_speed()
        elif beh == RTL:
            target, descent_limit = self._rtl_target()
        elif beh == MISSION:
            target, speed_limit = self._mission_target(now)
        if target is None and vel_ff is None and not m.on_ground:
            target = m.position()
        if target is None and vel_ff is None:
            m.stop()
        else:
            if isinstance(m, CascadeModel):
                # gains read from the parameter table every tick: PARAM_SET takes effect;
                # the linear position loop in OFFBOARD (PX4), the shaped one otherwise
                m.gains = self._gains(auto_mode=self.behaviour() != EXTERNAL)
            # sub-steps of at most 20 ms keep the integration accurate when the thread
            # was late (a loaded machine), so a late tick does not bend the track
            n_sub = max(1, math.ceil(dt / 0.02))
            for _ in range(n_sub):
                m.step(dt / n_sub, target, vel_ff, speed_limit, descent_limit, acc_ff)
        # landed / auto-disarm
        if m.on_ground and abs(m.vd_mps) < 0.3:
            if beh in (LAND, RTL) and not self.after_landing:
                self.after_landing = True
                self.landed_since = now
            takeoff_pending = beh == TAKEOFF or (
                beh == EXTERNAL and target is not None and target[2] < -0.3
            )
            if beh == MISSION and self.mission_current < len(self.mission):
                takeoff_pending = True
            if takeoff_pending:
                self.landed_since = now
            limit = self._disarm_delay(self.after_landing)
            if now - self.landed_since > limit:
                self.armed = False
                self.events.append(Event(now, "disarm", "auto-disarm on ground"))
                self._statustext(6, "Disarmed by auto-disarm")
        else:
            self.landed_since = now
            self.after_landing = False
        self.track.append((now, m.north_m, m.east_m, m.down_m))

    def _disarm_delay(self, after_landing: bool) -> float:
        if self.flavour == Flavour.PX4:
            return self.params["COM_DISARM_LAND" if after_landing else "COM_DISARM_PRFLT"]
        return 2.0 if after_landing else self.params["DISARM_DELAY"]

    def _land_speed(self) -> float:
        if self.flavour == Flavour.PX4:
            return self.params["MPC_LAND_SPEED"]
        return self.params["LAND_SPEED"] / 100.0

    def _rtl_alt(self) -> float:
        if self.flavour == Flavour.PX4:
            return self.params["RTL_RETURN_ALT"]
        return self.params["RTL_ALT"] / 100.0

    def _cruise(self) -> float:
        if self.mission_speed_mps:
            return self.mission_speed_mps
        if self.flavour == Flavour.PX4:
            return self.params["MPC_XY_CRUISE"]
        return self.params["WPNAV_SPEED"] / 100.0

    def _acceptance_m(self) -> float:
        if self.flavour == Flavour.PX4:
            return self.params["NAV_ACC_RAD"]
        return self.params["WPNAV_RADIUS"] / 100.0

    def _rtl_target(self) -> tuple[tuple[float, float, float], float | None]:
        m = self.model
        alt = max(self._rtl_alt(), -m.down_m)
        if self.rtl_phase == "climb":
            if -m.down_m >= min(self._rtl_alt(), 1e9) - 0.5 or -m.down_m >= alt - 0.5:
                self.rtl_phase = "return"
            return (m.north_m, m.east_m, -alt), None
        if self.rtl_phase == "return":
            if math.hypot(m.north_m, m.east_m) < 1.0:
                self.rtl_phase = "land"
            return (0.0, 0.0, m.down_m if self.rtl_phase == "land" else -alt), None
        return (0.0, 0.0, 1.0), self._land_speed()

    def _item_ned(self, it: _Item) -> tuple[float, float, float]:
        if it.frame == M.MAV_FRAME_LOCAL_NED:
            return float(it.x), float(it.y), float(it.z)
        lat = it.x / 1e7 if isinstance(it.x, int) else float(it.x)
        lon = it.y / 1e7 if isinstance(it.y, int) else float(it.y)
        if it.frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT):
            alt = it.z
        else:  # relative to home
            alt = self.origin.alt_m + it.z
        return geodetic_to_ned(self.origin, lat, lon, alt)

    def _mission_items(self) -> list[_Item]:
        if self.flavour == Flavour.ARDUPILOT:
            return self.mission  # seq 0 is home and never flown
        return self.mission

    def _mission_target(self, now: float) -> tuple[tuple[float, float, float] | None, float | None]:
        m = self.model
        items = self.mission
        for _ in range(len(items) + 1):
            if self.mission_current >= len(items):
                if self.flavour == Flavour.PX4:
                    self._set_mode("AUTO.LOITER", now, "mission complete")
                return self.hold_target or m.position(), None
            it = items[self.mission_current]
            if self.flavour == Flavour.ARDUPILOT and it.seq == 0:
                self._advance_mission(now, reached=False)
                continue
            if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
                if it.param2 > 0:
                    self.mission_speed_mps = float(it.param2)
                self._advance_mission(now)
                continue
            if it.command == M.MAV_CMD_NAV_TAKEOFF:
                alt = it.z if it.frame != M.MAV_FRAME_LOCAL_NED else -it.z
                if it.frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT):
                    alt = it.z - self.origin.alt_m
                target = (m.north_m, m.east_m, -float(alt))
                if abs(m.down_m - target[2]) < 0.5:
                    self._advance_mission(now)
                    continue
                return target, None
            if it.command == M.MAV_CMD_NAV_WAYPOINT:
                target = self._item_ned(it)
                dist = math.dist(target, m.position())
                if dist < max(self._acceptance_m(), 0.3):
                    self._advance_mission(now)
                    continue
                return target, self._cruise()
            if it.command == M.MAV_CMD_NAV_LAND:
                self._set_mode(
                    "AUTO.LAND" if self.flavour == Flavour.PX4 else "LAND", now, "mission"
                )
                return (m.north_m, m.east_m, 1.0), None
            if it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self._set_mode("AUTO.RTL" if self.flavour == Flavour.PX4 else "RTL", now, "mission")
                return self._rtl_target()[0], None
            self._advance_mission(now, reached=False)
        return m.position(), None

    def _advance_mission(self, now: float, reached: bool = True) -> None:
        if reached:
            self.mav.mission_item_reached_send(self.mission[self.mission_current].seq)
        self.mission_current += 1
        self.hold_target = self.model.position()
        self._send_message(M.MAVLINK_MSG_ID_MISSION_CURRENT, now)

    # ------------------------------------------------------------------ outgoing messages
    def _boot_ms(self, now: float) -> int:
        return max(0, int((now - self.t_boot) * 1000)) & 0xFFFFFFFF

    def _statustext(self, severity: int, text: str) -> None:
        self.mav.statustext_send(severity, text[:50].encode())

    def _heartbeat(self) -> None:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        beh = self.behaviour()
        if self.flavour == Flavour.ARDUPILOT:
            base |= M.MAV_MODE_FLAG_STABILIZE_ENABLED
            if beh in (EXTERNAL, MISSION, RTL, LAND):
                base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
            autopilot = MAV_AUTOPILOT_ARDUPILOTMEGA
        else:
            autopilot = MAV_AUTOPILOT_PX4
            if beh in (EXTERNAL, MISSION, RTL, LAND, TAKEOFF, HOLD):
                base |= M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED
            base |= M.MAV_MODE_FLAG_STABILIZE_ENABLED
        status = M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY
        self.mav.heartbeat_send(M.MAV_TYPE_QUADROTOR, autopilot, base, self.mode_number, status, 3)

    def _landed_state(self) -> int:
        m = self.model
        beh = self.behaviour()
        if not self.armed or (m.on_ground and abs(m.vd_mps) < 0.3 and beh != TAKEOFF):
            return M.MAV_LANDED_STATE_ON_GROUND
        if beh == TAKEOFF or (m.down_m > -1.0 and m.vd_mps < -0.2):
            return M.MAV_LANDED_STATE_TAKEOFF
        if beh in (LAND,) or (beh == RTL and self.rtl_phase == "land"):
            return M.MAV_LANDED_STATE_LANDING
        return M.MAV_LANDED_STATE_IN_AIR

    def _send_message(self, mid: int, now: float) -> bool:
        m = self.model
        mav = self.mav
        name = M.mavlink_map[mid].msgname if mid in M.mavlink_map else str(mid)
        self.sent_counts[name] = self.sent_counts.get(name, 0) + 1
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            self._heartbeat()
        elif mid == M.MAVLINK_MSG_ID_SYS_STATUS:
            mav.sys_status_send(
                ALL_SENSORS, ALL_SENSORS, ALL_SENSORS, 200, 16000, 500, 90, 0, 0, 0, 0, 0, 0
            )
        elif mid == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            mav.extended_sys_state_send(M.MAV_VTOL_STATE_UNDEFINED, self._landed_state())
        elif mid == M.MAVLINK_MSG_ID_ATTITUDE:
            roll, pitch, yaw = m.attitude()
            mav.attitude_send(self._boot_ms(now), roll, pitch, yaw, 0.0, 0.0, m.yaw_rate_rps)
        elif mid == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            mav.local_position_ned_send(
                self._boot_ms(now), m.north_m, m.east_m, m.down_m, m.vn_mps, m.ve_mps, m.vd_mps
            )
        elif mid == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lat, lon, alt = ned_to_geodetic(self.origin, m.north_m, m.east_m, m.down_m)
            hdg = int(math.degrees(m.yaw_rad) % 360 * 100)
            mav.global_position_int_send(
                self._boot_ms(now),
                int(round(lat * 1e7)),
                int(round(lon * 1e7)),
                int(round(alt * 1000)),
                int(round(-m.down_m * 1000)),
                int(m.vn_mps * 100),
                int(m.ve_mps * 100),
                int(m.vd_mps * 100),
                hdg,
            )
        elif mid == M.MAVLINK_MSG_ID_GPS_RAW_INT:
            lat, lon, alt = ned_to_geodetic(self.origin, m.north_m, m.east_m, m.down_m)
            mav.gps_raw_int_send(
                int((now - self.t_boot) * 1e6),
                M.GPS_FIX_TYPE_3D_FIX,
                int(round(lat * 1e7)),
                int(round(lon * 1e7)),
                int(round(alt * 1000)),
                80,
                120,
                int(m.speed_mps * 100),
                65535,
                14,
            )
        elif mid == M.MAVLINK_MSG_ID_HOME_POSITION:
            o = self.origin
            mav.home_position_send(
                int(round(o.lat_deg * 1e7)),
                int(round(o.lon_deg * 1e7)),
                int(round(o.alt_m * 1000)),
                0.0,
                0.0,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
            )
        elif mid == M.MAVLINK_MSG_ID_MISSION_CURRENT:
            if not self.mission:
                return True
            mav.mission_current_send(min(self.mission_current, len(self.mission) - 1))
        elif mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            caps = (
                M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            )
            if self.flavour == Flavour.PX4:
                caps |= M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                version = (1 << 24) | (15 << 16) | (0 << 8) | 255
            else:
                caps |= M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                version = (4 << 24) | (5 << 16) | (7 << 8) | 255
            mav.autopilot_version_send(
                caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.sysid, [0] * 18
            )
        elif mid == M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
            o = self.origin
            mav.gps_global_origin_send(
                int(round(o.lat_deg * 1e7)), int(round(o.lon_deg * 1e7)), int(o.alt_m * 1000)
            )
        else:
            return False
        return True

    def _ack(self, msg: Any, command: int, result: int, now: float) -> None:
        self.commands.append((now, command, result))
        self.mav.command_ack_send(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    # ------------------------------------------------------------------ incoming messages
    def _for_me(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        return ts in (0, self.sysid)

    def _handle(self, msg: Any, now: float) -> None:
        t = msg.get_type()
        if t == "HEARTBEAT":
            return
        if not self._for_me(msg):
            return
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            self._handle_command(msg, now)
        elif t == "SET_POSITION_TARGET_LOCAL_NED":
            self._handle_setpoint_local(msg, now)
        elif t == "SET_POSITION_TARGET_GLOBAL_INT":
            self._handle_setpoint_global(msg, now)
        elif t == "SET_MODE":
            self._handle_set_mode_msg(msg, now)
        elif t in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            self._handle_param(msg, t)
        elif t.startswith("MISSION_"):
            self._handle_mission(msg, t, now)
        elif t == "REQUEST_DATA_STREAM":
            if msg.req_message_rate > 0 and msg.start_stop:
                interval = 1.0 / msg.req_message_rate
                for mid in (
                    M.MAVLINK_MSG_ID_ATTITUDE,
                    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                ):
                    self.streams[mid] = min(self.streams[mid], interval)

    # commands ---------------------------------------------------------
    def _handle_command(self, msg: Any, now: float) -> None:
        cmd = msg.command
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if msg.get_type() == "COMMAND_INT":
            p += [msg.x, msg.y, msg.z]
        else:
            p += [msg.param5, msg.param6, msg.param7]
        result = self._command(cmd, p, msg, now)
        if result is not None:
            self._ack(msg, cmd, result, now)

    def _command(self, cmd: int, p: list[float], msg: Any, now: float) -> int | None:
        A = M.MAV_RESULT_ACCEPTED
        D = M.MAV_RESULT_DENIED
        m = self.model
        if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] >= 0.5:
                if self.armed:
                    self._statustext(4, "Arming denied: already armed")
                    return D
                if self.flavour == Flavour.PX4 and self.behaviour() == MISSION and not self.mission:
                    return D
                self.armed = True
                self.landed_since = now
                self.after_landing = False
                self.hold_target = m.position()
                self.events.append(Event(now, "arm", ""))
                self._statustext(6, "Armed")
                return A
            if not self.armed:
                return A
            if not m.on_ground and int(p[1]) != 21196:
                self._statustext(4, "Disarming denied: not landed")
                return D
            self.armed = False
            self.events.append(Event(now, "disarm", "commanded"))
            return A
        if cmd == M.MAV_CMD_NAV_TAKEOFF:
            if not self.armed:
                self._statustext(4, "Takeoff denied: disarmed")
                return D
            if not m.on_ground and self.behaviour() != TAKEOFF:
                return D
            if self.flavour == Flavour.ARDUPILOT:
                # ArduCopter/takeoff.cpp: only modes with a user takeoff (not STABILIZE,
                # ACRO), never downwards
                if self.mode not in ("GUIDED", "LOITER", "POSHOLD", "ALT_HOLD"):
                    self._statustext(4, f"Takeoff not supported in {self.mode}")
                    return D
                alt = p[6] if math.isfinite(p[6]) else 0.0
                if alt <= 0.0:
                    return D
                if self.mode == "GUIDED":
                    self.ext_target = (m.north_m, m.east_m, -alt)
                    self.ext_velocity = None
                    self.ext_accel = None
                else:
                    self.hold_target = (m.north_m, m.east_m, -alt)
                self.landed_since = now
                return A
            if math.isfinite(p[6]):
                alt = p[6] - self.origin.alt_m
            else:
                alt = self.params["MIS_TAKEOFF_ALT"]
            alt = max(alt, 1.0)
            self._set_mode("AUTO.TAKEOFF", now, "command")
            self.hold_target = (m.north_m, m.east_m, -alt)
            self.landed_since = now
            return A
        if cmd == M.MAV_CMD_NAV_LAND:
            if not self.armed:
                return D
            self._set_mode("AUTO.LAND" if self.flavour == Flavour.PX4 else "LAND", now, "command")
            return A
        if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if not self.armed:
                return D
            self._set_mode("AUTO.RTL" if self.flavour == Flavour.PX4 else "RTL", now, "command")
            return A
        if cmd == M.MAV_CMD_DO_SET_MODE:
            return self._request_mode(p, now)
        if cmd == M.MAV_CMD_MISSION_START:
            if not self.mission:
                return D
            if not self.armed:
                self._statustext(4, "Mission start denied: disarmed")
                return D
            first = int(p[0]) if p[0] > 0 else 0
            self.mission_current = min(first, len(self.mission))
            self._set_mode(
                "AUTO.MISSION" if self.flavour == Flavour.PX4 else "AUTO", now, "command"
            )
            self.landed_since = now
            return A
        if cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid = int(p[0])
            if mid not in M.mavlink_map:
                return D
            interval_us = p[1]
            if mid not in self.streams and not self._can_send(mid):
                return M.MAV_RESULT_UNSUPPORTED
            if interval_us < 0:
                self.streams[mid] = 0.0
            elif interval_us == 0:
                self.streams[mid] = 1.0 / self.cfg.telemetry_hz
            else:
                self.streams[mid] = max(interval_us / 1e6, 0.005)
            self._next_due[mid] = now
            return A
        if cmd == M.MAV_CMD_REQUEST_MESSAGE:
            mid = int(p[0])
            if self._can_send(mid):
                self._ack(msg, cmd, A, now)
                self._send_message(mid, now)
                return None
            return M.MAV_RESULT_UNSUPPORTED
        if cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(msg, cmd, A, now)
            self._send_message(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, now)
            return None
        if cmd == M.MAV_CMD_GET_HOME_POSITION:
            self._ack(msg, cmd, A, now)
            self._send_message(M.MAVLINK_MSG_ID_HOME_POSITION, now)
            return None
        if cmd == M.MAV_CMD_DO_CHANGE_SPEED:
            if p[1] > 0:
                self.mission_speed_mps = float(p[1])
            return A
        return M.MAV_RESULT_UNSUPPORTED

    _SENDABLE = (
        M.MAVLINK_MSG_ID_HEARTBEAT,
        M.MAVLINK_MSG_ID_SYS_STATUS,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        M.MAVLINK_MSG_ID_ATTITUDE,
        M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        M.MAVLINK_MSG_ID_GPS_RAW_INT,
        M.MAVLINK_MSG_ID_HOME_POSITION,
        M.MAVLINK_MSG_ID_MISSION_CURRENT,
        M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
        M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
    )

    def _can_send(self, mid: int) -> bool:
        return mid in self._SENDABLE

    def _mode_from_params(self, base: float, p2: float, p3: float) -> str | None:
        try:
            if self.flavour == Flavour.PX4:
                main, sub = int(p2), int(p3)
                custom = (main << 16) | (sub << 24)
                if main == 4 and sub == 0:
                    custom |= 3 << 24  # AUTO without sub mode: PX4 goes to Hold
                name = decode_mode(self.flavour, custom)
            else:
                name = decode_mode(self.flavour, int(p2))
        except (ValueError, OverflowError):
            return None
        if name.startswith("UNKNOWN"):
            return None
        return name

    def _request_mode(self, p: list[float], now: float) -> int:
        if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_UNSUPPORTED
        name = self._mode_from_params(p[0], p[1], p[2])
        if name is None:
            return M.MAV_RESULT_DENIED
        return self._try_mode(name, now)

    def _try_mode(self, name: str, now: float) -> int:
        if self.flavour == Flavour.PX4:
            if name == "OFFBOARD" and now - self.last_setpoint_t > self.offboard_loss_s:
                self._statustext(4, "Switching to Offboard is currently not available")
                return M.MAV_RESULT_DENIED
            if name == "AUTO.MISSION" and not self.mission:
                self._statustext(4, "Mission mode: no valid mission")
                return M.MAV_RESULT_DENIED
        else:
            if name == "AUTO" and len(self.mission) < 2:
                return M.MAV_RESULT_DENIED
        if name in ("AUTO.MISSION", "AUTO") and self.behaviour() != MISSION:
            if self.mission_current >= len(self.mission):
                self.mission_current = 0
        self._set_mode(name, now, "command")
        return M.MAV_RESULT_ACCEPTED

    def _handle_set_mode_msg(self, msg: Any, now: float) -> None:
        if self.flavour == Flavour.PX4:
            name = decode_mode(self.flavour, msg.custom_mode)
        else:
            name = decode_mode(self.flavour, msg.custom_mode)
        if not name.startswith("UNKNOWN"):
            self._try_mode(name, now)

    # setpoints ---------------------------------------------------------
    def _accept_setpoint(
        self,
        now: float,
        pos: tuple[float, float, float] | None,
        vel: tuple[float, float, float] | None,
        msg_type: str,
        acc: tuple[float, float, float] | None = None,
    ) -> None:
        self.last_setpoint_t = now
        if pos is not None:
            self.setpoints.append(
                Setpoint(now, pos[0], pos[1], pos[2], msg_type, max(self._t_app, now), vel, acc)
            )
        beh = self.behaviour()
        if beh != EXTERNAL:
            return
        if self.flavour == Flavour.ARDUPILOT and self.model.on_ground:
            return  # ArduCopter needs NAV_TAKEOFF first
        self.ext_target = pos
        self.ext_velocity = vel
        self.ext_accel = acc

    @staticmethod
    def _mask_parts(
        mask: int,
        vx: float,
        vy: float,
        vz: float,
        afx: float = 0.0,
        afy: float = 0.0,
        afz: float = 0.0,
    ) -> tuple[bool, Any, Any]:
        """POSITION_TARGET_TYPEMASK (common.xml; a set bit means "ignore"): bits 0-2
        position, 3-5 velocity, 6-8 acceleration, 9 the acceleration fields are a force
        (not supported: ignored), 10 yaw, 11 yaw rate (the mock yaws along its velocity).
        A vector is used when none of its three bits is set and all its values are finite.
        Returns (position used, velocity or None, acceleration or None)."""
        pos_ok = not mask & 0b111
        vel = None if mask & 0b111000 else (vx, vy, vz)
        if vel is not None and not all(math.isfinite(v) for v in vel):
            vel = None
        acc = None if mask & 0b1_1100_0000 or mask & (1 << 9) else (afx, afy, afz)
        if acc is not None and not all(math.isfinite(a) for a in acc):
            acc = None
        return pos_ok, vel, acc

    def _handle_setpoint_local(self, msg: Any, now: float) -> None:
        pos_ok, vel, acc = self._mask_parts(
            msg.type_mask, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz
        )
        pos = None
        if pos_ok:
            if msg.coordinate_frame == M.MAV_FRAME_LOCAL_NED:
                pos = (msg.x, msg.y, msg.z)
            elif msg.coordinate_frame == M.MAV_FRAME_LOCAL_OFFSET_NED:
                n, e, d = self.model.position()
                pos = (n + msg.x, e + msg.y, d + msg.z)
            else:
                return
        if pos is None and vel is None:
            return
        self._accept_setpoint(now, pos, vel, "LOCAL_NED", acc)

    def _handle_setpoint_global(self, msg: Any, now: float) -> None:
        pos_ok, vel, acc = self._mask_parts(
            msg.type_mask, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz
        )
        pos = None
        if pos_ok:
            lat, lon = msg.lat_int / 1e7, msg.lon_int / 1e7
            if msg.coordinate_frame == M.MAV_FRAME_GLOBAL_INT:
                alt = msg.alt
            elif msg.coordinate_frame in (
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
            ):
                alt = self.origin.alt_m + msg.alt
            else:
                return
            pos = geodetic_to_ned(self.origin, lat, lon, alt)
        if pos is None and vel is None:
            return
        self._accept_setpoint(now, pos, vel, "GLOBAL_INT", acc)

    # parameters ---------------------------------------------------------
    def _send_param(self, index: int) -> None:
        names = list(self.params)
        name = names[index]
        self.mav.param_value_send(
            name.encode(), float(self.params[name]), M.MAV_PARAM_TYPE_REAL32, len(names), index
        )

    def _handle_param(self, msg: Any, t: str) -> None:
        names = list(self.params)
        if t == "PARAM_REQUEST_LIST":
            for i in range(len(names)):
                self._send_param(i)
            return
        pid = msg.param_id
        if isinstance(pid, bytes):
            pid = pid.decode(errors="ignore")
        pid = pid.rstrip("\x00")
        if t == "PARAM_REQUEST_READ":
            if msg.param_index >= 0:
                if msg.param_index < len(names):
                    self._send_param(msg.param_index)
            elif pid in self.params:
                self._send_param(names.index(pid))
            return
        if pid in self.params:  # PARAM_SET
            self.params[pid] = float(msg.param_value)
            self._send_param(names.index(pid))

    # missions ---------------------------------------------------------
    def _handle_mission(self, msg: Any, t: str, now: float) -> None:
        mav = self.mav
        src_s, src_c = msg.get_srcSystem(), msg.get_srcComponent()
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in (0, None) and t not in ("MISSION_ACK",):
            if t == "MISSION_COUNT":
                mav.mission_ack_send(src_s, src_c, M.MAV_MISSION_UNSUPPORTED, mtype)
            elif t == "MISSION_REQUEST_LIST":
                mav.mission_count_send(src_s, src_c, 0, mtype)
            return
        if t == "MISSION_COUNT":
            if msg.count == 0:
                self.mission = []
                mav.mission_ack_send(src_s, src_c, M.MAV_MISSION_ACCEPTED, 0)
                return
            self._upload = {
                "count": msg.count,
                "items": [],
                "src": (src_s, src_c),
                "last_req_t": now,
            }
            mav.mission_request_int_send(src_s, src_c, 0, 0)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            up = self._upload
            if up is None:
                if self.mission and msg.seq == len(self.mission) - 1:
                    mav.mission_ack_send(src_s, src_c, M.MAV_MISSION_ACCEPTED, 0)
                return
            expected = len(up["items"])
            if msg.seq != expected:
                mav.mission_request_int_send(src_s, src_c, expected, 0)
                return
            up["items"].append(
                _Item(
                    msg.seq,
                    msg.frame,
                    msg.command,
                    msg.param1,
                    msg.param2,
                    msg.param3,
                    msg.param4,
                    msg.x,
                    msg.y,
                    msg.z,
                )
            )
            if len(up["items"]) == up["count"]:
                self.mission = up["items"]
                self._upload = None
                self.mission_current = 1 if self.flavour == Flavour.ARDUPILOT else 0
                self.events.append(Event(now, "mission", f"{len(self.mission)} items"))
                mav.mission_ack_send(src_s, src_c, M.MAV_MISSION_ACCEPTED, 0)
            else:
                up["last_req_t"] = now
                mav.mission_request_int_send(src_s, src_c, expected + 1, 0)
        elif t == "MISSION_REQUEST_LIST":
            mav.mission_count_send(src_s, src_c, len(self.mission), 0)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if 0 <= msg.seq < len(self.mission):
                it = self.mission[msg.seq]
                x = it.x if isinstance(it.x, int) else int(it.x * 1e7)
                y = it.y if isinstance(it.y, int) else int(it.y * 1e7)
                mav.mission_item_int_send(
                    src_s,
                    src_c,
                    it.seq,
                    it.frame,
                    it.command,
                    int(it.seq == self.mission_current),
                    1,
                    it.param1,
                    it.param2,
                    it.param3,
                    it.param4,
                    x,
                    y,
                    it.z,
                    0,
                )
        elif t == "MISSION_CLEAR_ALL":
            self.mission = []
            self.mission_current = 0
            mav.mission_ack_send(src_s, src_c, M.MAV_MISSION_ACCEPTED, 0)
        elif t == "MISSION_SET_CURRENT":
            if 0 <= msg.seq < len(self.mission):
                self.mission_current = msg.seq
                self._send_message(M.MAVLINK_MSG_ID_MISSION_CURRENT, now)

    def resend_pending_request(self, now: float) -> None:
        """Re-request the next mission item (called by the runner; covers lost packets)."""
        up = self._upload
        if up is None:
            return
        last = up.get("last_req_t", 0.0)
        if now - last > 0.3:
            up["last_req_t"] = now
            src_s, src_c = up["src"]
            self.mav.mission_request_int_send(src_s, src_c, len(up["items"]), 0)
