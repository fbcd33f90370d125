"""Fleet missions: several vehicles patrol one area (issue 12).

The *Partition* strategy: :func:`darp_partition` splits a free grid into N connected
parts with area in proportion to each vehicle's share (DARP, Kapoutsis et al. 2017);
:func:`partition_environment` does it for an :class:`~uavchaos.planning.environment.Environment`
and returns each vehicle's part as a polygon for the single-vehicle planner.
"""

from uavchaos.planning.fleet.darp import MAX_VEHICLES, Partition, darp_partition
from uavchaos.planning.fleet.partition import EnvironmentPartition, partition_environment

__all__ = [
    "MAX_VEHICLES",
    "EnvironmentPartition",
    "Partition",
    "darp_partition",
    "partition_environment",
]
