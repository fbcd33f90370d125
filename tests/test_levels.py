"""The ``unpredictability`` setting: named points on the measured frontier."""

from __future__ import annotations

import numpy as np
import pytest

from tests._service_fixtures import client, create, small_mission, wait_finished
from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import Environment
from uavchaos.planning.levels import LEVELS
from uavchaos.planning.planner import PlannerConfig, make_planner
from uavchaos.planning.types import Sensor, StopCondition, Vehicle


@pytest.mark.parametrize("level", sorted(set(LEVELS) - {"none"}))
def test_a_level_plans_exactly_as_its_options_spelt_out(level):
    env = Environment.rectangle(30.0, 25.0, start_ne=(1.0, 1.0))
    stop = StopCondition(0.8, max_time_s=2000.0)
    spelt = {k: v for k, v in LEVELS[level].items()}
    a = make_planner(env, Vehicle(), Sensor(), PlannerConfig(unpredictability=level, seed=4),
                     stop).run()  # fmt: skip
    b = make_planner(env, Vehicle(), Sensor(), PlannerConfig(seed=4, **spelt), stop).run()
    assert np.array_equal(a.t_s, b.t_s) and np.array_equal(a.north_m, b.north_m)
    assert "rays" in PlannerConfig(unpredictability=level).techniques


def test_explicit_options_win_and_extra_merges():
    c = PlannerConfig(unpredictability="high", c=2.0, extra={"ray_max_s": 5.0})
    assert c.c == 2.0 and c.transit == "logistic"
    assert c.extra == {"ray_max_s": 5.0, "ray_spread_deg": 90.0}
    assert PlannerConfig().techniques == () and PlannerConfig().unpredictability is None
    # none: the options as given
    none = PlannerConfig(unpredictability="none", c=2.0)
    assert none.techniques == () and none.c == 2.0 and none.transit is None


def test_an_unknown_level_names_the_field():
    with pytest.raises(InvalidInputError) as err:
        PlannerConfig(unpredictability="extreme")
    assert err.value.field == "planner.unpredictability"


def test_the_service_takes_a_level_and_refuses_a_bad_one(tmp_path):
    with client(tmp_path) as c:
        r = c.post("/v1/missions", json=small_mission(planner={"unpredictability": "nope"}))
        assert r.status_code == 422
        assert any("unpredictability" in d["loc"] for d in r.json()["detail"]), r.text
        m = create(c, small_mission(planner={"seed": 7, "unpredictability": "high"}))
        done = wait_finished(c, m["id"])
        assert done["status"] == "completed", done
        assert done["request"]["planner"]["unpredictability"] == "high"
