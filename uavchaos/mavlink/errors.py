"""Typed errors of the MAVLink streamer (all :class:`~uavchaos.errors.UavchaosError`)."""

from __future__ import annotations

from uavchaos.errors import UavchaosError

MAV_RESULT_NAMES = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
}


class MavlinkError(UavchaosError):
    """Base class of streamer errors."""


class ConnectionFailedError(MavlinkError):
    """The connection string could not be opened."""


class HeartbeatTimeoutError(MavlinkError):
    """No autopilot heartbeat arrived in time."""


class LinkLostError(MavlinkError):
    """The link stayed down longer than the reconnect timeout."""


class CommandError(MavlinkError):
    """A command was not carried out."""

    def __init__(self, command: str, message: str) -> None:
        self.command = command
        super().__init__(f"{command}: {message}")


class CommandDeniedError(CommandError):
    """COMMAND_ACK was not ACCEPTED, after every retry."""

    def __init__(self, command: str, result: int, attempts: int, statustext: str = "") -> None:
        self.result = result
        self.result_name = MAV_RESULT_NAMES.get(result, str(result))
        self.attempts = attempts
        self.statustext = statustext
        extra = f" ({statustext})" if statustext else ""
        super().__init__(command, f"{self.result_name} after {attempts} attempt(s){extra}")


class CommandTimeoutError(CommandError):
    """No COMMAND_ACK after every retransmission."""

    def __init__(self, command: str, attempts: int) -> None:
        self.attempts = attempts
        super().__init__(command, f"no COMMAND_ACK after {attempts} attempt(s)")


class ModeChangedError(MavlinkError):
    """Someone else (a pilot, a failsafe) changed the flight mode; streaming stopped."""

    def __init__(self, mode: str, expected: str) -> None:
        self.mode = mode
        self.expected = expected
        super().__init__(f"flight mode changed to {mode} (expected {expected}); streaming stopped")


class GeofenceViolation(MavlinkError):
    """A setpoint lay outside the geofence (it was not sent)."""

    def __init__(self, north_m: float, east_m: float, t_s: float) -> None:
        self.north_m = north_m
        self.east_m = east_m
        self.t_s = t_s
        super().__init__(f"setpoint at t={t_s:.2f} s ({north_m:.1f} N, {east_m:.1f} E) outside")


class MissionUploadError(MavlinkError):
    """The autopilot did not accept the uploaded mission."""


class VehicleStateError(MavlinkError):
    """The vehicle is not in a state the operation needs (e.g. not flying)."""


class ParamTimeoutError(MavlinkError):
    """No PARAM_VALUE answered a PARAM_REQUEST_READ in time (missing or lost)."""

    def __init__(self, name: str, timeout_s: float, attempts: int) -> None:
        self.name = name
        self.timeout_s = timeout_s
        self.attempts = attempts
        super().__init__(
            f"parameter {name}: no PARAM_VALUE within {timeout_s:g} s ({attempts} request(s))"
        )
