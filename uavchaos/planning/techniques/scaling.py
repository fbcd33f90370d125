"""Technique 3, system scaling (thesis Sec. 4.3).

The thesis multiplies the robot's trajectory points by ``f`` (2 to 6) and advances the
time by ``dt * f``. Read as in the thesis README: the chaotic pattern is stretched in
space (wider turns, longer straight runs) while the speed stays ``v``: per flow step of
``h`` the robot moves ``v * f * h`` and mission time advances ``f * h``. The planning
kernels implement this through ``planner.time_scale``; this technique sets it to ``f``
before the first motion block.

Ours ("scaling tied to the sensor"): ``extra["scaling_mode"] = "sensor"`` sets
``f = max(1, f_per_m * sensing range)`` instead of the fixed ``config.f``, i.e. the
turn radius grows with the swath (``extra["scaling_f_per_m"]``, default 1.0; both
declared by :class:`ScalingOptions`). The
planner's free-space buckets were sized for ``config.f``; the scale is therefore capped
at ``config.f`` (give ``--f`` as the upper bound).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from uavchaos.planning.options import Choice, Float, TechniqueOptions, option
from uavchaos.planning.techniques import register
from uavchaos.planning.techniques.contract import PlannerView
from uavchaos.planning.types import SampleBlock


class ScalingOptions(TechniqueOptions):
    """Options of technique 3 (keys of ``PlannerConfig.extra``)."""

    scaling_mode: Choice("fixed", "sensor") = option(
        "fixed", doc="fixed: f = config.f; sensor: f = max(1, scaling_f_per_m * range_m)"
    )
    scaling_f_per_m: Float = option(
        1.0, gt=0, le=1e3, unit="1/m", doc="scale per metre of sensing range (mode sensor)"
    )


class SystemScaling:
    name = "scaling"

    def __init__(self, config: Any) -> None:
        self.f = float(config.f)
        opts = ScalingOptions.from_extra(config.extra)
        self.mode = opts.scaling_mode
        self.f_per_m = opts.scaling_f_per_m

    def scale_for(self, planner: PlannerView) -> float:
        if self.mode == "sensor":
            return min(self.f, max(1.0, self.f_per_m * planner.sensor.range_m))
        return self.f

    def on_start(self, planner: PlannerView) -> None:
        planner.time_scale = self.scale_for(planner)

    def after_block(self, planner: PlannerView, block: SampleBlock) -> Iterator[SampleBlock]:
        return iter(())


@register("scaling", ScalingOptions)
def _make(config: Any) -> SystemScaling:
    return SystemScaling(config)
