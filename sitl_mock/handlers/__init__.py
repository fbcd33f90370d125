"""The mock autopilot's message handlers, one class per protocol.

Each handler holds a reference to its :class:`~sitl_mock.autopilot.MockAutopilot` (whose
attributes are the vehicle state) and publishes the messages it handles as a table,
``messages() -> {message id: handler(msg, now)}``; the autopilot dispatches through the
union of these tables. Commands, outgoing messages and mission items are dispatched the
same way, through dicts keyed by command / message id.
"""

from sitl_mock.handlers.commands import CommandHandler
from sitl_mock.handlers.missions import MissionHandler
from sitl_mock.handlers.params import ParamHandler
from sitl_mock.handlers.setpoints import SetpointHandler
from sitl_mock.handlers.telemetry import TelemetryHandler

__all__ = [
    "CommandHandler",
    "MissionHandler",
    "ParamHandler",
    "SetpointHandler",
    "TelemetryHandler",
]
