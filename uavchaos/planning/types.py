"""Value types through which the planning stages talk (Fields2Cover style).

Units and frames are in the names: local NED metres (``north_m``, ``east_m``,
``down_m``), mission time ``t_s`` in seconds, speeds in ``_mps``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from uavchaos.errors import InvalidInputError
from uavchaos.planning.options import (
    PX4_MPC_ACC_HOR_MPS2,
    PX4_MPC_JERK_AUTO_MPS3,
    VEHICLE_MODELS,
    SensorOptions,
    StopOptions,
    VehicleOptions,
    check_fields,
    defaults,
)

__all__ = [
    "PX4_MPC_ACC_HOR_MPS2",
    "PX4_MPC_JERK_AUTO_MPS3",
    "VEHICLE_MODELS",
    "CoverageModel",
    "Sample",
    "SampleBlock",
    "Sensor",
    "StopCondition",
    "Vehicle",
    "VehicleModelName",
]

CoverageModel = Literal["thesis", "footprint"]
#: ``unicycle``: the thesis' robot (constant speed, instant turns); ``multicopter``: a
#: point mass with speed, acceleration and jerk limits (see docs/flight.md).
VehicleModelName = Literal["unicycle", "multicopter"]

#: Declared defaults of the value types below (uavchaos.planning.options).
_V = defaults(VehicleOptions)
_S = defaults(SensorOptions)
_T = defaults(StopOptions)


class Sample(NamedTuple):
    """One time-stamped setpoint of a plan, in the local NED frame.

    Multicopter plans also carry the horizontal velocity at the sample and the constant
    acceleration of the interval that starts at it (``None`` for unicycle plans)."""

    t_s: float
    north_m: float
    east_m: float
    down_m: float
    vn_mps: float | None = None
    ve_mps: float | None = None
    an_mps2: float | None = None
    ae_mps2: float | None = None


@dataclass(frozen=True)
class SampleBlock:
    """A run of consecutive samples as numpy columns, with coverage after each sample.

    ``coverage`` is the covered fraction of free cells once the path up to and including
    that sample is accounted for. ``phase`` names what produced the block ("approach",
    "flow", "transit", ...), so a consumer can tell planner stages apart.
    """

    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    down_m: np.ndarray
    coverage: np.ndarray
    phase: str = "flow"
    #: multicopter plans: velocity at each sample and acceleration of the interval that
    #: starts there (``v[i+1] = v[i] + a[i] * (t[i+1] - t[i])``); None for unicycle plans
    vn_mps: np.ndarray | None = None
    ve_mps: np.ndarray | None = None
    an_mps2: np.ndarray | None = None
    ae_mps2: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def has_dynamics(self) -> bool:
        return self.vn_mps is not None

    def samples(self) -> list[Sample]:
        cols = (self.t_s, self.north_m, self.east_m, self.down_m)
        if self.vn_mps is None:
            return [
                Sample(float(t), float(n), float(e), float(d))
                for t, n, e, d in zip(*cols, strict=True)
            ]
        assert self.ve_mps is not None and self.an_mps2 is not None and self.ae_mps2 is not None
        return [
            Sample(*(float(v) for v in row))
            for row in zip(*cols, self.vn_mps, self.ve_mps, self.an_mps2, self.ae_mps2, strict=True)
        ]


@dataclass(frozen=True)
class Vehicle:
    """The flying platform: cruise speed, constant altitude above the origin, dynamics.

    ``model="unicycle"`` is the thesis' robot (the default of the library and of the
    thesis reproduction). ``model="multicopter"`` re-times every plan so that it can be
    tracked: |v| <= ``speed_mps``, |a| <= ``max_accel_mps2`` between samples, and the
    straight-line stopping distance (:func:`uavchaos.planning.dynamics.stopping_distance_m`,
    which uses ``max_jerk_mps3``) stays inside the free region at every sample. Defaults
    are PX4's MPC_ACC_HOR (3 m/s^2) and MPC_JERK_AUTO (4 m/s^3); ``max_speed_mps`` (e.g.
    MPC_XY_VEL_MAX) bounds ``speed_mps`` when given. Fields are declared (type, unit,
    bounds, default, doc) by :class:`uavchaos.planning.options.VehicleOptions`.
    """

    speed_mps: float = _V["speed_mps"]
    altitude_m: float = _V["altitude_m"]
    model: VehicleModelName = _V["model"]
    max_accel_mps2: float = _V["max_accel_mps2"]
    max_jerk_mps3: float | None = _V["max_jerk_mps3"]
    max_speed_mps: float | None = _V["max_speed_mps"]
    #: the plan keeps ``speed * brake_delay_s`` more room than the on-vehicle fence
    #: predicts (setpoint period, link latency, tracking lag), so a vehicle that tracks
    #: a little late does not trip the fence on a nominal plan
    brake_delay_s: float = _V["brake_delay_s"]

    def __post_init__(self) -> None:
        check_fields(self, VehicleOptions)  # types and bounds, as declared
        if self.max_speed_mps is not None and self.speed_mps > self.max_speed_mps + 1e-12:
            raise InvalidInputError(
                "vehicle.speed_mps",
                f"{self.speed_mps} m/s is above the vehicle's maximum "
                f"max_speed_mps={self.max_speed_mps} m/s",
            )

    @property
    def dynamic(self) -> bool:
        """True for the multicopter model (plans carry velocity and acceleration)."""
        return self.model == "multicopter"

    @property
    def down_m(self) -> float:
        return -float(self.altitude_m)


@dataclass(frozen=True)
class Sensor:
    """The sensor: range and how coverage is counted.

    ``thesis``: grid cell size = ``range_m``; a cell is covered once the path crosses it.
    ``footprint``: cell size ``cell_m`` (default ``range_m / 2``); a cell is covered when
    its centre comes within ``range_m`` of the path (a downward camera or radar disc).
    """

    range_m: float = _S["range_m"]
    model: CoverageModel = _S["model"]
    cell_m: float | None = _S["cell_m"]

    def __post_init__(self) -> None:
        check_fields(self, SensorOptions)  # types and bounds, as declared

    @property
    def cell_size_m(self) -> float:
        if self.cell_m is not None:
            return float(self.cell_m)
        return float(self.range_m) if self.model == "thesis" else float(self.range_m) / 2.0


@dataclass(frozen=True)
class StopCondition:
    """When a plan ends: a coverage target, a time limit, both, or never (patrol).

    With ``patrol=True`` the plan never ends: every time coverage reaches
    ``rearm_coverage`` the coverage map is cleared (a new lap starts), so the vehicle
    keeps surveilling. ``max_time_s`` still bounds a patrol when given.
    """

    target_coverage: float | None = _T["target_coverage"]
    max_time_s: float | None = _T["max_time_s"]
    patrol: bool = _T["patrol"]
    rearm_coverage: float = _T["rearm_coverage"]
    targets: tuple[float, ...] = _T["targets"]

    def __post_init__(self) -> None:
        check_fields(self, StopOptions)  # types and bounds, as declared

    @property
    def endless(self) -> bool:
        return self.max_time_s is None and (self.patrol or self.target_coverage is None)

    def target_count(self, free_cells: int) -> int:
        """Covered cells (of ``free_cells``) at which a plan stops or a patrol starts a new
        lap; ``free_cells + 1`` (never) when it stops on time alone."""
        if self.patrol:
            frac = self.rearm_coverage
        elif self.target_coverage is not None:
            frac = self.target_coverage
        else:
            return free_cells + 1
        return max(1, math.ceil(frac * free_cells - 1e-9))
