"""Fleet missions: several vehicles patrol one area (issue 12).

The *Partition* strategy: :func:`darp_partition` splits a free grid into N connected
parts with area in proportion to each vehicle's share (DARP, Kapoutsis et al. 2017);
:func:`partition_environment` does it for an :class:`~uavchaos.planning.environment.Environment`
and returns each vehicle's part as a polygon for the single-vehicle planner;
:class:`FleetPlanner` flies one single-vehicle planner per part and merges their samples
into one lazy, time-ordered stream of :class:`FleetBlock` with a combined coverage map,
deconflicted by :class:`Deconfliction` (altitude layers or horizontal strips).

The *shared-map* strategy (``FleetPlanner(..., strategy="shared")``): every vehicle flies
the whole free region on one shared coverage map, and a transit goal another vehicle is
heading to or reaches sooner is skipped (:mod:`~uavchaos.planning.fleet.shared`). The
strategies are registered in :data:`STRATEGIES` (:mod:`~uavchaos.planning.fleet.strategies`).
"""

from uavchaos.planning.fleet.darp import MAX_VEHICLES, Partition, darp_partition
from uavchaos.planning.fleet.deconfliction import Deconfliction
from uavchaos.planning.fleet.partition import EnvironmentPartition, partition_environment
from uavchaos.planning.fleet.planner import (
    FleetBlock,
    FleetPlanner,
    VehicleSpec,
    default_partition_cell_m,
    fleet_starts_ne,
    interior_starts_ne,
    spread_starts_ne,
    vehicle_seed,
)
from uavchaos.planning.fleet.shared import GoalBoard, GoalGate, SharedMap
from uavchaos.planning.fleet.strategies import STRATEGIES, Layout, Strategy

__all__ = [
    "MAX_VEHICLES",
    "STRATEGIES",
    "Deconfliction",
    "EnvironmentPartition",
    "FleetBlock",
    "FleetPlanner",
    "GoalBoard",
    "GoalGate",
    "Layout",
    "Partition",
    "SharedMap",
    "Strategy",
    "VehicleSpec",
    "darp_partition",
    "default_partition_cell_m",
    "partition_environment",
    "fleet_starts_ne",
    "interior_starts_ne",
    "spread_starts_ne",
    "vehicle_seed",
]
