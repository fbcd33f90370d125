"""Technique 1, orientation control (thesis Sec. 4.1).

"If the coverage rate in the previous iteration equals the coverage rate in the current
iteration", the robot keeps visiting the same cells: switch the state coordinate of the
chaotic system that drives the heading (the "index", x -> y -> z -> x for a 3-D flow,
eq. 2.3). An iteration is one block of ``block_steps`` samples (ni = 1001, Ch. 3).

Decision (parameter ``extra["orientation_min_new_cells"]``, default 1): "did not grow"
means fewer than this many new cells in the block; the thesis' literal reading is 1
(coverage exactly unchanged).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from uavchaos.planning.techniques import register
from uavchaos.planning.techniques._options import opt_int
from uavchaos.planning.types import SampleBlock


class OrientationControl:
    """Switch the heading index when a block covered (almost) no new cell."""

    name = "orientation"

    def __init__(self, config: Any) -> None:
        self.min_new_cells = opt_int(config.extra, "orientation_min_new_cells", 1, 0, 10**9)
        self._count_before: int | None = None
        self.switches = 0

    def on_start(self, planner: Any) -> None:
        self._count_before = planner.grid.covered_count

    def after_block(self, planner: Any, block: SampleBlock) -> Iterator[SampleBlock]:
        count = planner.grid.covered_count
        before = self._count_before if self._count_before is not None else count
        if block.phase == "flow" and count - before < self.min_new_cells:
            dim = planner.system_cls.dim
            planner.index = planner.index % dim + 1
            self.switches += 1
        self._count_before = count
        return iter(())

    def after_transit(self, planner: Any) -> None:
        """Called by zoning after a transit, so that the transit's cells do not count."""
        self._count_before = planner.grid.covered_count


@register("orientation")
def _make(config: Any) -> OrientationControl:
    return OrientationControl(config)
