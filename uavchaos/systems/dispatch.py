"""Integer-dispatched kernels, so that compiled planner loops can be cached on disk.

numba cannot cache a function that receives another jitted function as an argument, so
a planner loop taking ``cls.rhs`` recompiles in every process (seconds per system). The
planner's loops instead take a small integer ``sid`` and call :func:`flow_rhs` /
:func:`map_step`, which branch to the registered kernels; everything is then an ordinary
module-level global and ``cache=True`` works. :func:`flow_id` / :func:`map_id` give the
ids.

Everything here comes from the class lists (``FLOW_CLASSES`` in ``flows.py``,
``MAP_CLASSES`` in ``maps.py``): the id of a system is its index there, and the four
if-chains are generated into ``_dispatch_gen.py`` by ``python -m
uavchaos.systems.gen_dispatch``. Importing this module fails if the generated file is
stale; ``tests/test_systems_dispatch.py`` checks that it is current and that every
registered system gives the same numbers as its own kernel.
"""

from __future__ import annotations

from uavchaos.errors import InvalidInputError
from uavchaos.systems._dispatch_gen import (
    FLOW_NAMES,
    MAP_NAMES,
    flow_jac,
    flow_rhs,
    map_deriv,
    map_step,
)
from uavchaos.systems.base import DynamicalSystem
from uavchaos.systems.flows import FLOW_CLASSES
from uavchaos.systems.maps import MAP_CLASSES

FLOW_IDS: dict[str, int] = {cls.name: i for i, cls in enumerate(FLOW_CLASSES)}
MAP_IDS: dict[str, int] = {cls.name: i for i, cls in enumerate(MAP_CLASSES)}

if FLOW_NAMES != tuple(FLOW_IDS) or MAP_NAMES != tuple(MAP_IDS):
    raise RuntimeError(
        "uavchaos/systems/_dispatch_gen.py does not match FLOW_CLASSES / MAP_CLASSES: "
        "run `python -m uavchaos.systems.gen_dispatch`"
    )

__all__ = [
    "FLOW_IDS",
    "FLOW_NAMES",
    "MAP_IDS",
    "MAP_NAMES",
    "flow_id",
    "flow_jac",
    "flow_rhs",
    "map_deriv",
    "map_id",
    "map_step",
    "system_id",
]


def flow_id(name: str) -> int:
    try:
        return FLOW_IDS[name]
    except KeyError:
        raise InvalidInputError("system", f"{name!r} is not a registered flow") from None


def map_id(name: str) -> int:
    try:
        return MAP_IDS[name]
    except KeyError:
        raise InvalidInputError("system", f"{name!r} is not a registered map") from None


def system_id(cls: type[DynamicalSystem]) -> int | None:
    """The id of a *registered* system class (flow or map id by its kind), else None
    (also for a subclass of a registered system, whose kernels may differ)."""
    classes = FLOW_CLASSES if cls.kind == "flow" else MAP_CLASSES
    ids = FLOW_IDS if cls.kind == "flow" else MAP_IDS
    sid = ids.get(cls.name)
    if sid is None or classes[sid] is not cls:
        return None
    return sid
