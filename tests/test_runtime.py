"""uavchaos.runtime: start-up objects leave the cyclic collector's full passes."""

from __future__ import annotations

import gc

from uavchaos.runtime import freeze_long_lived_objects


def test_freeze_moves_live_objects_to_the_permanent_generation() -> None:
    keep = [[i] for i in range(1000)]  # tracked containers alive at the freeze
    try:
        frozen = freeze_long_lived_objects()
        assert frozen == gc.get_freeze_count() >= 1000
        tracked = {id(o) for o in gc.get_objects()}
        assert not any(id(x) in tracked for x in keep)  # frozen objects are not walked
        # garbage made afterwards is still collected
        a: list = []
        a.append(a)
        del a
        assert gc.collect() >= 1
    finally:
        gc.unfreeze()
