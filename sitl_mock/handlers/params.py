"""PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET (replies PARAM_VALUE, REAL32)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink

if TYPE_CHECKING:
    from sitl_mock.autopilot import MockAutopilot

M = mavlink


class ParamHandler:
    def __init__(self, ap: MockAutopilot) -> None:
        self.ap = ap

    def messages(self) -> dict[int, Callable[[Any, float], None]]:
        return {
            M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._request_list,
            M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._request_read,
            M.MAVLINK_MSG_ID_PARAM_SET: self._set,
        }

    def send(self, index: int) -> None:
        params = self.ap.params
        names = list(params)
        name = names[index]
        self.ap.mav.param_value_send(
            name.encode(), float(params[name]), M.MAV_PARAM_TYPE_REAL32, len(names), index
        )

    @staticmethod
    def _param_id(msg: Any) -> str:
        pid = msg.param_id
        if isinstance(pid, bytes):
            pid = pid.decode(errors="ignore")
        return pid.rstrip("\x00")

    def _request_list(self, msg: Any, now: float) -> None:
        for i in range(len(self.ap.params)):
            self.send(i)

    def _request_read(self, msg: Any, now: float) -> None:
        pid = self._param_id(msg)
        names = list(self.ap.params)
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self.send(msg.param_index)
        elif pid in self.ap.params:
            self.send(names.index(pid))

    def _set(self, msg: Any, now: float) -> None:
        pid = self._param_id(msg)
        if pid in self.ap.params:
            self.ap.params[pid] = float(msg.param_value)
            self.send(list(self.ap.params).index(pid))
