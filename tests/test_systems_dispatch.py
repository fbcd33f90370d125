import numpy as np
import pytest

from uavchaos.systems import FLOWS, MAPS, Lorenz, gen_dispatch
from uavchaos.systems.dispatch import (
    FLOW_IDS,
    MAP_IDS,
    flow_rhs,
    map_step,
    system_id,
)
from uavchaos.systems.flows import FLOW_CLASSES
from uavchaos.systems.maps import MAP_CLASSES


def test_every_registered_system_has_a_dispatch_id():
    assert set(FLOW_IDS) == set(FLOWS)
    assert set(MAP_IDS) == set(MAPS)
    assert sorted(FLOW_IDS.values()) == list(range(len(FLOWS)))
    assert sorted(MAP_IDS.values()) == list(range(len(MAPS)))


@pytest.mark.parametrize("name", sorted(FLOWS))
def test_flow_dispatch_matches_the_system_kernel(name):
    cls = FLOWS[name]
    rng = np.random.default_rng(1)
    p = cls.params_array()
    for _ in range(5):
        s = np.asarray(cls.initial_state, float) + rng.normal(0, 0.5, cls.dim)
        a = np.empty(cls.dim)
        flow_rhs(FLOW_IDS[name], s, p, a)
        assert np.array_equal(a, cls.f(s))


@pytest.mark.parametrize("name", sorted(MAPS))
def test_map_dispatch_matches_the_system_kernel(name):
    cls = MAPS[name]
    p = cls.params_array()
    s = np.asarray(cls.initial_state, float)
    a = np.empty(cls.dim)
    map_step(MAP_IDS[name], s, p, a)
    assert np.array_equal(a, cls.f(s))


def test_generated_dispatch_is_current():
    # a new system class in FLOW_CLASSES / MAP_CLASSES needs
    # `python -m uavchaos.systems.gen_dispatch` (and the file committed)
    assert gen_dispatch.TARGET.read_text() == gen_dispatch.render()


def test_ids_follow_the_class_lists():
    assert list(FLOW_IDS) == [cls.name for cls in FLOW_CLASSES]
    assert list(MAP_IDS) == [cls.name for cls in MAP_CLASSES]
    for name, cls in {**FLOWS, **MAPS}.items():
        assert system_id(cls) == (FLOW_IDS if cls.kind == "flow" else MAP_IDS)[name]


def test_a_new_system_is_rendered_into_every_chain():
    class Extra(Lorenz):
        name = "extra"

    src = gen_dispatch.render(flows=(*FLOW_CLASSES, Extra))
    assert '"extra",' in src
    n = len(FLOW_CLASSES)
    # Extra reuses Lorenz's kernels: the last branch of both flow chains calls them
    assert f"    elif sid == {n - 1}:\n        _shimizu_morioka_rhs" in src
    assert "    else:\n        _lorenz_rhs(state, p, out)" in src
    assert "    else:\n        _lorenz_jac(state, p, out)" in src
    assert system_id(Extra) is None  # not registered
