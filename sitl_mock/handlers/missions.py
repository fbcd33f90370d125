"""The mission protocol (upload, download, clear, set current; dispatched by message id)
and flying the mission (dispatched by the item's command id)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink

from sitl_mock.geo import geodetic_to_ned
from sitl_mock.records import Event, MissionItem

if TYPE_CHECKING:
    from sitl_mock.autopilot import MockAutopilot

M = mavlink
Vec3 = tuple[float, float, float]
Guidance = tuple[Vec3 | None, float | None]  # (target, speed limit)

_GLOBAL_AMSL_FRAMES = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT)
RESEND_AFTER_S = 0.3  # re-request a mission item not received after this long


class MissionHandler:
    def __init__(self, ap: MockAutopilot) -> None:
        self.ap = ap
        self.upload: dict[str, Any] | None = None  # an upload in progress
        self._protocol: dict[int, Callable[[Any, int, int, float], None]] = {
            M.MAVLINK_MSG_ID_MISSION_COUNT: self._count,
            M.MAVLINK_MSG_ID_MISSION_ITEM_INT: self._item,
            M.MAVLINK_MSG_ID_MISSION_ITEM: self._item,
            M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: self._request_list,
            M.MAVLINK_MSG_ID_MISSION_REQUEST_INT: self._request,
            M.MAVLINK_MSG_ID_MISSION_REQUEST: self._request,
            M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: self._clear_all,
            M.MAVLINK_MSG_ID_MISSION_SET_CURRENT: self._set_current,
        }
        # items flown: the item's command -> guidance, or None: item done, go on
        self._flown: dict[int, Callable[[MissionItem, float], Guidance | None]] = {
            M.MAV_CMD_DO_CHANGE_SPEED: self._fly_change_speed,
            M.MAV_CMD_NAV_TAKEOFF: self._fly_takeoff,
            M.MAV_CMD_NAV_WAYPOINT: self._fly_waypoint,
            M.MAV_CMD_NAV_LAND: self._fly_land,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._fly_rtl,
        }

    def messages(self) -> dict[int, Callable[[Any, float], None]]:
        return {mid: self._handle for mid in self._protocol}

    # ------------------------------------------------------------------ protocol
    def _handle(self, msg: Any, now: float) -> None:
        mav = self.ap.mav
        src_s, src_c = msg.get_srcSystem(), msg.get_srcComponent()
        mid = msg.get_msgId()
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in (0, None):  # only the flight plan: fences and rally points refused
            if mid == M.MAVLINK_MSG_ID_MISSION_COUNT:
                mav.mission_ack_send(src_s, src_c, M.MAV_MISSION_UNSUPPORTED, mtype)
            elif mid == M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST:
                mav.mission_count_send(src_s, src_c, 0, mtype)
            return
        self._protocol[mid](msg, src_s, src_c, now)

    def _count(self, msg: Any, src_s: int, src_c: int, now: float) -> None:
        mav = self.ap.mav
        if msg.count == 0:
            self.ap.mission = []
            mav.mission_ack_send(src_s, src_c, M.MAV_MISSION_ACCEPTED, 0)
            return
        self.upload = {"count": msg.count, "items": [], "src": (src_s, src_c), "last_req_t": now}
        mav.mission_request_int_send(src_s, src_c, 0, 0)

    def _item(self, msg: Any, src_s: int, src_c: int, now: float) -> None:
        ap = self.ap
        mav = ap.mav
        up = self.upload
        if up is None:
            if ap.mission and msg.seq == len(ap.mission) - 1:  # our ACK was lost: again
                mav.mission_ack_send(src_s, src_c, M.MAV_MISSION_ACCEPTED, 0)
            return
        expected = len(up["items"])
        if msg.seq != expected:
            mav.mission_request_int_send(src_s, src_c, expected, 0)
            return
        up["items"].append(
            MissionItem(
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
            ap.mission = up["items"]
            self.upload = None
            ap.mission_current = 1 if ap.profile.mission_has_home else 0
            ap.events.append(Event(now, "mission", f"{len(ap.mission)} items"))
            mav.mission_ack_send(src_s, src_c, M.MAV_MISSION_ACCEPTED, 0)
        else:
            up["last_req_t"] = now
            mav.mission_request_int_send(src_s, src_c, expected + 1, 0)

    def _request_list(self, msg: Any, src_s: int, src_c: int, now: float) -> None:
        self.ap.mav.mission_count_send(src_s, src_c, len(self.ap.mission), 0)

    def _request(self, msg: Any, src_s: int, src_c: int, now: float) -> None:
        ap = self.ap
        if not 0 <= msg.seq < len(ap.mission):
            return
        it = ap.mission[msg.seq]
        x = it.x if isinstance(it.x, int) else int(it.x * 1e7)
        y = it.y if isinstance(it.y, int) else int(it.y * 1e7)
        ap.mav.mission_item_int_send(
            src_s,
            src_c,
            it.seq,
            it.frame,
            it.command,
            int(it.seq == ap.mission_current),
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

    def _clear_all(self, msg: Any, src_s: int, src_c: int, now: float) -> None:
        self.ap.mission = []
        self.ap.mission_current = 0
        self.ap.mav.mission_ack_send(src_s, src_c, M.MAV_MISSION_ACCEPTED, 0)

    def _set_current(self, msg: Any, src_s: int, src_c: int, now: float) -> None:
        if 0 <= msg.seq < len(self.ap.mission):
            self.ap.mission_current = msg.seq
            self.ap.telemetry_handler.send(M.MAVLINK_MSG_ID_MISSION_CURRENT, now)

    def resend_pending_request(self, now: float) -> None:
        """Re-request the next mission item (covers lost packets)."""
        up = self.upload
        if up is None:
            return
        if now - up.get("last_req_t", 0.0) > RESEND_AFTER_S:
            up["last_req_t"] = now
            src_s, src_c = up["src"]
            self.ap.mav.mission_request_int_send(src_s, src_c, len(up["items"]), 0)

    # ------------------------------------------------------------------ flying
    def target(self, now: float) -> Guidance:
        """Where the mission flies now (and at what speed); advances past done items."""
        ap = self.ap
        m = ap.model
        items = ap.mission
        for _ in range(len(items) + 1):
            if ap.mission_current >= len(items):
                if ap.profile.hold_after_mission:
                    ap.set_mode(ap.profile.hold_mode, now, "mission complete")
                return ap.hold_target or m.position(), None
            it = items[ap.mission_current]
            if ap.profile.mission_has_home and it.seq == 0:
                self.advance(now, reached=False)
                continue
            fly = self._flown.get(it.command)
            if fly is None:  # not a command the mock flies: skipped
                self.advance(now, reached=False)
                continue
            guidance = fly(it, now)
            if guidance is not None:
                return guidance
        return m.position(), None

    def advance(self, now: float, reached: bool = True) -> None:
        ap = self.ap
        if reached:
            ap.mav.mission_item_reached_send(ap.mission[ap.mission_current].seq)
        ap.mission_current += 1
        ap.hold_target = ap.model.position()
        ap.telemetry_handler.send(M.MAVLINK_MSG_ID_MISSION_CURRENT, now)

    def item_ned(self, it: MissionItem) -> Vec3:
        origin = self.ap.origin
        if it.frame == M.MAV_FRAME_LOCAL_NED:
            return float(it.x), float(it.y), float(it.z)
        lat = it.x / 1e7 if isinstance(it.x, int) else float(it.x)
        lon = it.y / 1e7 if isinstance(it.y, int) else float(it.y)
        if it.frame in _GLOBAL_AMSL_FRAMES:
            alt = it.z
        else:  # relative to home
            alt = origin.alt_m + it.z
        return geodetic_to_ned(origin, lat, lon, alt)

    def _fly_change_speed(self, it: MissionItem, now: float) -> Guidance | None:
        if it.param2 > 0:
            self.ap.mission_speed_mps = float(it.param2)
        self.advance(now)
        return None

    def _fly_takeoff(self, it: MissionItem, now: float) -> Guidance | None:
        m = self.ap.model
        alt = it.z if it.frame != M.MAV_FRAME_LOCAL_NED else -it.z
        if it.frame in _GLOBAL_AMSL_FRAMES:
            alt = it.z - self.ap.origin.alt_m
        target = (m.north_m, m.east_m, -float(alt))
        if abs(m.down_m - target[2]) < 0.5:
            self.advance(now)
            return None
        return target, None

    def _fly_waypoint(self, it: MissionItem, now: float) -> Guidance | None:
        ap = self.ap
        target = self.item_ned(it)
        if math.dist(target, ap.model.position()) < max(ap.flight.acceptance_m(), 0.3):
            self.advance(now)
            return None
        return target, ap.flight.cruise_mps()

    def _fly_land(self, it: MissionItem, now: float) -> Guidance:
        ap = self.ap
        ap.set_mode(ap.profile.land_mode, now, "mission")
        return (ap.model.north_m, ap.model.east_m, 1.0), None

    def _fly_rtl(self, it: MissionItem, now: float) -> Guidance:
        ap = self.ap
        ap.set_mode(ap.profile.rtl_mode, now, "mission")
        return ap.flight.rtl_target()[0], None
