"""Process-level tuning for the long-running entry points (CLI, service, benches).

Not imported by the planning library: calling it is the entry point's decision.

A full (generation 2) pass of Python's cyclic garbage collector walks every tracked
object; after numpy, scipy, shapely, numba and the compiled kernels are loaded that is
~120,000 objects and takes 25-35 ms here, and it triggers every few planner runs, so it
shows up as 35 ms stalls in a first-waypoint latency or a setpoint stream.
:func:`freeze_long_lived_objects` collects once and moves every object alive at that
point into the permanent generation (``gc.freeze``), which later passes skip: the
start-up objects live for the whole process anyway. Garbage made afterwards is collected
as before.
"""

from __future__ import annotations

import gc


def freeze_long_lived_objects() -> int:
    """Collect, then freeze every surviving object; returns how many are frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()
