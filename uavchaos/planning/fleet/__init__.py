"""Fleet missions: several vehicles patrol one area (issue 12).

The *Partition* strategy: :func:`darp_partition` splits a free grid into N connected
parts with area in proportion to each vehicle's share (DARP, Kapoutsis et al. 2017);
:func:`partition_environment` does it for an :class:`~uavchaos.planning.environment.Environment`
and returns each vehicle's part as a polygon for the single-vehicle planner;
:class:`FleetPlanner` flies one single-vehicle planner per part and merges their samples
into one lazy, time-ordered stream of :class:`FleetBlock` with a combined coverage map,
deconflicted by :class:`Deconfliction` (altitude layers or horizontal strips).
"""

from uavchaos.planning.fleet.darp import MAX_VEHICLES, Partition, darp_partition
from uavchaos.planning.fleet.deconfliction import Deconfliction
from uavchaos.planning.fleet.partition import EnvironmentPartition, partition_environment
from uavchaos.planning.fleet.planner import (
    FleetBlock,
    FleetPlanner,
    VehicleSpec,
    default_partition_cell_m,
    spread_starts_ne,
    vehicle_seed,
)

__all__ = [
    "MAX_VEHICLES",
    "Deconfliction",
    "EnvironmentPartition",
    "FleetBlock",
    "FleetPlanner",
    "Partition",
    "VehicleSpec",
    "darp_partition",
    "default_partition_cell_m",
    "partition_environment",
    "spread_starts_ne",
    "vehicle_seed",
]
