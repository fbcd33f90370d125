"""COMMAND_LONG / COMMAND_INT (dispatched by command id) and mode requests (SET_MODE,
MAV_CMD_DO_SET_MODE). The flavour's rules come from the vehicle's profile."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink

from sitl_mock.profiles import EXTERNAL, MISSION, TAKEOFF
from sitl_mock.records import Event

if TYPE_CHECKING:
    from sitl_mock.autopilot import MockAutopilot

M = mavlink
A = M.MAV_RESULT_ACCEPTED
D = M.MAV_RESULT_DENIED
UNSUPPORTED = M.MAV_RESULT_UNSUPPORTED
FORCE_DISARM = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm even in the air

# (params 1-7, the message, now) -> MAV_RESULT to acknowledge, or None: already acknowledged
Command = Callable[[list[float], Any, float], int | None]


class CommandHandler:
    def __init__(self, ap: MockAutopilot) -> None:
        self.ap = ap
        self.commands: dict[int, Command] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            M.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            M.MAV_CMD_NAV_LAND: self._land,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._return_to_launch,
            M.MAV_CMD_DO_SET_MODE: self._do_set_mode,
            M.MAV_CMD_MISSION_START: self._mission_start,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            M.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._request_capabilities,
            M.MAV_CMD_GET_HOME_POSITION: self._get_home_position,
            M.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
        }

    def messages(self) -> dict[int, Callable[[Any, float], None]]:
        return {
            M.MAVLINK_MSG_ID_COMMAND_LONG: self._command_message,
            M.MAVLINK_MSG_ID_COMMAND_INT: self._command_message,
            M.MAVLINK_MSG_ID_SET_MODE: self._set_mode_message,
        }

    def _command_message(self, msg: Any, now: float) -> None:
        cmd = msg.command
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if msg.get_msgId() == M.MAVLINK_MSG_ID_COMMAND_INT:
            p += [msg.x, msg.y, msg.z]
        else:
            p += [msg.param5, msg.param6, msg.param7]
        handler = self.commands.get(cmd)
        result = handler(p, msg, now) if handler is not None else UNSUPPORTED
        if result is not None:
            self.ap.ack(msg, cmd, result, now)

    # ------------------------------------------------------------------ modes
    def try_mode(self, name: str, now: float) -> int:
        """Switch to a mode if the flavour's rules allow it; returns the MAV_RESULT."""
        ap = self.ap
        prof = ap.profile
        if name == prof.external_mode and prof.external_loss is not None:
            if now - ap.last_setpoint_t > prof.external_loss.read(ap.params):
                ap.statustext(4, prof.external_refused_text)
                return D
        if name == prof.mission_mode:
            if len(ap.mission) < prof.mission_min_items:
                if prof.mission_refused_text:
                    ap.statustext(4, prof.mission_refused_text)
                return D
            if ap.behaviour() != MISSION and ap.mission_current >= len(ap.mission):
                ap.mission_current = 0
        ap.set_mode(name, now, "command")
        return A

    def _set_mode_message(self, msg: Any, now: float) -> None:
        name = self.ap.profile.modes.decode(msg.custom_mode)
        if name is not None:
            self.try_mode(name, now)

    def _do_set_mode(self, p: list[float], msg: Any, now: float) -> int:
        if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return UNSUPPORTED
        name = self.ap.profile.modes.from_do_set_mode(p[1], p[2])
        if name is None:
            return D
        return self.try_mode(name, now)

    # ------------------------------------------------------------------ flight
    def _arm_disarm(self, p: list[float], msg: Any, now: float) -> int:
        ap = self.ap
        m = ap.model
        if p[0] >= 0.5:
            if ap.armed:
                ap.statustext(4, "Arming denied: already armed")
                return D
            if (
                ap.profile.arm_needs_mission_in_mission_mode
                and ap.behaviour() == MISSION
                and not ap.mission
            ):
                return D
            ap.armed = True
            ap.landed_since = now
            ap.after_landing = False
            ap.hold_target = m.position()
            ap.events.append(Event(now, "arm", ""))
            ap.statustext(6, "Armed")
            return A
        if not ap.armed:
            return A
        if not m.on_ground and int(p[1]) != FORCE_DISARM:
            ap.statustext(4, "Disarming denied: not landed")
            return D
        ap.armed = False
        ap.events.append(Event(now, "disarm", "commanded"))
        return A

    def _takeoff(self, p: list[float], msg: Any, now: float) -> int:
        ap = self.ap
        m = ap.model
        rules = ap.profile.takeoff
        if not ap.armed:
            ap.statustext(4, "Takeoff denied: disarmed")
            return D
        if not m.on_ground and ap.behaviour() != TAKEOFF:
            return D
        if rules.allowed_modes is not None and ap.mode not in rules.allowed_modes:
            ap.statustext(4, rules.refused_text.format(mode=ap.mode))
            return D
        if math.isfinite(p[6]):
            alt = p[6] - ap.origin.alt_m if rules.amsl else p[6]
        else:
            alt = rules.default_alt.read(ap.params) if rules.default_alt is not None else 0.0
        if rules.min_alt_m is not None:
            alt = max(alt, rules.min_alt_m)
        if alt <= 0.0:
            return D
        if rules.mode is not None:
            ap.set_mode(rules.mode, now, "command")
        target = (m.north_m, m.east_m, -alt)
        if ap.behaviour() == EXTERNAL:
            ap.ext_target = target
            ap.ext_velocity = None
            ap.ext_accel = None
        else:
            ap.hold_target = target
        ap.landed_since = now
        return A

    def _land(self, p: list[float], msg: Any, now: float) -> int:
        if not self.ap.armed:
            return D
        self.ap.set_mode(self.ap.profile.land_mode, now, "command")
        return A

    def _return_to_launch(self, p: list[float], msg: Any, now: float) -> int:
        if not self.ap.armed:
            return D
        self.ap.set_mode(self.ap.profile.rtl_mode, now, "command")
        return A

    def _mission_start(self, p: list[float], msg: Any, now: float) -> int:
        ap = self.ap
        if not ap.mission:
            return D
        if not ap.armed:
            ap.statustext(4, "Mission start denied: disarmed")
            return D
        first = int(p[0]) if p[0] > 0 else 0
        ap.mission_current = min(first, len(ap.mission))
        ap.set_mode(ap.profile.mission_mode, now, "command")
        ap.landed_since = now
        return A

    def _change_speed(self, p: list[float], msg: Any, now: float) -> int:
        if p[1] > 0:
            self.ap.mission_speed_mps = float(p[1])
        return A

    # ------------------------------------------------------------------ telemetry
    def _set_message_interval(self, p: list[float], msg: Any, now: float) -> int:
        return self.ap.telemetry_handler.set_interval(int(p[0]), p[1], now)

    def _request_message(self, p: list[float], msg: Any, now: float) -> int | None:
        mid = int(p[0])
        if not self.ap.telemetry_handler.can_send(mid):
            return UNSUPPORTED
        self._ack_then_send(msg, M.MAV_CMD_REQUEST_MESSAGE, mid, now)
        return None

    def _request_capabilities(self, p: list[float], msg: Any, now: float) -> None:
        cmd = M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
        self._ack_then_send(msg, cmd, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, now)

    def _get_home_position(self, p: list[float], msg: Any, now: float) -> None:
        cmd = M.MAV_CMD_GET_HOME_POSITION
        self._ack_then_send(msg, cmd, M.MAVLINK_MSG_ID_HOME_POSITION, now)

    def _ack_then_send(self, msg: Any, cmd: int, mid: int, now: float) -> None:
        self.ap.ack(msg, cmd, A, now)
        self.ap.telemetry_handler.send(mid, now)
