"""Technique 3, system scaling (thesis Sec. 4.3).

The thesis multiplies the robot's trajectory points by ``f`` (2 to 6) and advances the
time by ``dt * f``. Read as in the thesis README: the chaotic pattern is stretched in
space (wider turns, longer straight runs) while the speed stays ``v``: per flow step of
``h`` the robot moves ``v * f * h`` and mission time advances ``f * h``. The planning
kernels implement this through ``planner.time_scale``; this technique sets it to ``f``
before the first motion block.

Ours (issue 3, "scaling tied to the sensor"): ``extra["scaling_mode"] = "sensor"`` sets
``f = max(1, f_per_m * sensing range)`` instead of the fixed ``config.f``, i.e. the
turn radius grows with the swath (``extra["scaling_f_per_m"]``, default 1.0). The
planner's free-space buckets were sized for ``config.f``; the scale is therefore capped
at ``config.f`` (give ``--f`` as the upper bound).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from uavchaos.planning.techniques import register
from uavchaos.planning.techniques._options import opt_choice, opt_float
from uavchaos.planning.types import SampleBlock


class SystemScaling:
    name = "scaling"

    def __init__(self, config: Any) -> None:
        self.f = float(config.f)
        self.mode = opt_choice(config.extra, "scaling_mode", "fixed", ("fixed", "sensor"))
        self.f_per_m = opt_float(config.extra, "scaling_f_per_m", 1.0, 0.0, 1e3, lo_open=True)

    def scale_for(self, planner: Any) -> float:
        if self.mode == "sensor":
            return min(self.f, max(1.0, self.f_per_m * planner.sensor.range_m))
        return self.f

    def on_start(self, planner: Any) -> None:
        planner.time_scale = self.scale_for(planner)

    def after_block(self, planner: Any, block: SampleBlock) -> Iterator[SampleBlock]:
        return iter(())


@register("scaling")
def _make(config: Any) -> SystemScaling:
    return SystemScaling(config)
