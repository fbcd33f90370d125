"""Bundled mock autopilot (PX4 / ArduPilot flavours) for closed-loop tests and demos.

In-process::

    from sitl_mock import MockAutopilot, MockConfig
    with MockAutopilot(MockConfig(flavour="px4", remote=("127.0.0.1", port))) as ap:
        ...  # ap.port is the vehicle's UDP port; ap.received / ap.setpoints record traffic

Command line: ``python -m sitl_mock --flavour px4 --sysid 1 --origin LAT,LON,ALT --port P``.

The vehicle flies a PX4 / ArduPilot position-velocity cascade whose gains are the
parameters (``MockConfig.params`` / ``--param NAME=VALUE`` / PARAM_SET);
``MockConfig(dynamics="kinematic")`` / ``--dynamics kinematic`` selects the older
kinematic follower. Flavour differences are data (:mod:`sitl_mock.profiles`); the mock
imports nothing from ``uavchaos``. See docs/mock.md.
"""

from sitl_mock.autopilot import FaultConfig, MockAutopilot, MockConfig
from sitl_mock.geo import DEFAULT_ORIGIN, GeoOrigin
from sitl_mock.model import (
    CascadeGains,
    CascadeModel,
    KinematicModel,
    VehicleLimits,
    VehicleModel,
    make_model,
)
from sitl_mock.profiles import (
    ARDUPILOT,
    ARDUPILOT_PARAMS,
    PROFILES,
    PX4,
    PX4_PARAMS,
    Flavour,
    FlavourProfile,
    cascade_gains,
    default_params,
    profile_of,
)
from sitl_mock.records import Event, MissionItem, Received, Setpoint
from sitl_mock.runner import MockRunner

__all__ = [
    "ARDUPILOT",
    "ARDUPILOT_PARAMS",
    "DEFAULT_ORIGIN",
    "PROFILES",
    "PX4",
    "PX4_PARAMS",
    "CascadeGains",
    "CascadeModel",
    "Event",
    "FaultConfig",
    "Flavour",
    "FlavourProfile",
    "GeoOrigin",
    "KinematicModel",
    "MissionItem",
    "MockAutopilot",
    "MockConfig",
    "MockRunner",
    "Received",
    "Setpoint",
    "VehicleLimits",
    "VehicleModel",
    "cascade_gains",
    "default_params",
    "make_model",
    "profile_of",
]
