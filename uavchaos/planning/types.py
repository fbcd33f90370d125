"""Value types through which the planning stages talk (Fields2Cover style).

Units and frames are in the names: local NED metres (``north_m``, ``east_m``,
``down_m``), mission time ``t_s`` in seconds, speeds in ``_mps``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np

from uavchaos.errors import InvalidInputError

CoverageModel = Literal["thesis", "footprint"]
#: ``unicycle``: the thesis' robot (constant speed, instant turns); ``multicopter``: a
#: point mass with speed, acceleration and jerk limits (see docs/flight.md).
VehicleModelName = Literal["unicycle", "multicopter"]
VEHICLE_MODELS: tuple[str, ...] = ("unicycle", "multicopter")

#: PX4 defaults (src/modules/mc_pos_control/multicopter_*_params.c): MPC_ACC_HOR and
#: MPC_JERK_AUTO, the AUTO trajectory generator's horizontal acceleration and jerk.
PX4_MPC_ACC_HOR_MPS2 = 3.0
PX4_MPC_JERK_AUTO_MPS3 = 4.0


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


def _positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(name, f"must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise InvalidInputError(name, f"must be a finite number > 0, got {value!r}")
    return v


@dataclass(frozen=True)
class Vehicle:
    """The flying platform: cruise speed, constant altitude above the origin, dynamics.

    ``model="unicycle"`` is the thesis' robot (the default of the library and of the
    thesis reproduction). ``model="multicopter"`` re-times every plan so that it can be
    tracked: |v| <= ``speed_mps``, |a| <= ``max_accel_mps2`` between samples, and the
    straight-line stopping distance (:func:`uavchaos.planning.dynamics.stopping_distance_m`,
    which uses ``max_jerk_mps3``) stays inside the free region at every sample. Defaults
    are PX4's MPC_ACC_HOR (3 m/s^2) and MPC_JERK_AUTO (4 m/s^3); ``max_speed_mps`` (e.g.
    MPC_XY_VEL_MAX) bounds ``speed_mps`` when given.
    """

    speed_mps: float = 1.0
    altitude_m: float = 10.0
    model: VehicleModelName = "unicycle"
    max_accel_mps2: float = PX4_MPC_ACC_HOR_MPS2
    max_jerk_mps3: float | None = PX4_MPC_JERK_AUTO_MPS3
    max_speed_mps: float | None = None
    #: the plan keeps ``speed * brake_delay_s`` more room than the on-vehicle fence
    #: predicts (setpoint period, link latency, tracking lag), so a vehicle that tracks
    #: a little late does not trip the fence on a nominal plan
    brake_delay_s: float = 0.2

    def __post_init__(self) -> None:
        _positive("vehicle.speed_mps", self.speed_mps)
        if not math.isfinite(float(self.altitude_m)):
            raise InvalidInputError("vehicle.altitude_m", "must be finite")
        if self.model not in VEHICLE_MODELS:
            raise InvalidInputError(
                "vehicle.model", f"must be 'unicycle' or 'multicopter', got {self.model!r}"
            )
        _positive("vehicle.max_accel_mps2", self.max_accel_mps2)
        if self.max_jerk_mps3 is not None:
            _positive("vehicle.max_jerk_mps3", self.max_jerk_mps3)
        d = float(self.brake_delay_s)
        if not (math.isfinite(d) and 0.0 <= d <= 10.0):
            raise InvalidInputError("vehicle.brake_delay_s", "must be in 0..10 s")
        if self.max_speed_mps is not None:
            _positive("vehicle.max_speed_mps", self.max_speed_mps)
            if float(self.speed_mps) > float(self.max_speed_mps) + 1e-12:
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

    range_m: float = 1.0
    model: CoverageModel = "thesis"
    cell_m: float | None = None

    def __post_init__(self) -> None:
        _positive("sensor.range_m", self.range_m)
        if self.model not in ("thesis", "footprint"):
            raise InvalidInputError(
                "sensor.model", f"must be 'thesis' or 'footprint', got {self.model!r}"
            )
        if self.cell_m is not None:
            _positive("sensor.cell_m", self.cell_m)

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

    target_coverage: float | None = 0.9
    max_time_s: float | None = None
    patrol: bool = False
    rearm_coverage: float = 0.9
    targets: tuple[float, ...] = field(default=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9))

    def __post_init__(self) -> None:
        if self.target_coverage is not None:
            tc = float(self.target_coverage)
            if not (math.isfinite(tc) and 0.0 < tc <= 1.0):
                raise InvalidInputError("stop.target_coverage", "must be in (0, 1]")
        if self.max_time_s is not None:
            _positive("stop.max_time_s", self.max_time_s)
        rc = float(self.rearm_coverage)
        if not (math.isfinite(rc) and 0.0 < rc <= 1.0):
            raise InvalidInputError("stop.rearm_coverage", "must be in (0, 1]")
        for t in self.targets:
            if not (math.isfinite(float(t)) and 0.0 < float(t) <= 1.0):
                raise InvalidInputError("stop.targets", "every target must be in (0, 1]")

    @property
    def endless(self) -> bool:
        return self.max_time_s is None and (self.patrol or self.target_coverage is None)
