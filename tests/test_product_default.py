"""The product default of ``unpredictability`` (docs/unpredictability.md, "The shipped
default"): missions and ``uavchaos fly`` that name no planner option plan with it; the
library and ``uavchaos plan`` keep the thesis' planner; ``none`` / null is the thesis'
planner everywhere."""

from __future__ import annotations

import json

import pytest

from service.build import build_inputs
from service.schemas import MissionCreate, PlannerSpec
from tests._service_fixtures import client, create, small_mission, wait_finished
from uavchaos.cli import build_parser
from uavchaos.cli.fly import planner_config
from uavchaos.planning.levels import LEVELS
from uavchaos.planning.options import (
    PRODUCT_UNPREDICTABILITY,
    UNPREDICTABILITY_LEVELS,
    PlannerOptions,
    product_defaults,
)
from uavchaos.planning.planner import PlannerConfig

PRODUCT = PRODUCT_UNPREDICTABILITY
AREA = {"kind": "rectangle", "width_east_m": 20.0, "height_north_m": 16.0}


def _config(planner: dict | None, seed: int = 7) -> PlannerConfig:
    body: dict = {"area": AREA, "stop": {"target_coverage": 0.5}}
    if planner is not None:
        body["planner"] = planner
    return build_inputs(MissionCreate.model_validate(body), seed).config


def test_the_declaration_names_the_product_default_and_the_library_keeps_the_thesis():
    assert product_defaults(PlannerOptions) == {"unpredictability": PRODUCT}
    assert PRODUCT in LEVELS and PRODUCT != "none"
    assert set(LEVELS) == set(UNPREDICTABILITY_LEVELS)
    # the library (and uavchaos plan, the thesis reproduction): no level by default
    lib = PlannerConfig()
    assert lib.unpredictability is None and lib.techniques == () and lib.transit is None
    # the request model takes its default from the declaration, not a second constant
    schema = PlannerSpec.model_json_schema()["properties"]["unpredictability"]
    assert schema["default"] == PRODUCT and schema["product_default"] == PRODUCT
    assert "none" in schema["anyOf"][0]["enum"]


@pytest.mark.parametrize("planner", [None, {}, {"seed": 7}])
def test_a_mission_naming_no_planner_gets_the_product_level(planner):
    got = _config(planner)
    assert got == PlannerConfig(unpredictability=PRODUCT, seed=7)
    assert "rays" in got.techniques and got.transit == "logistic"


@pytest.mark.parametrize("planner", [{"unpredictability": "none"}, {"unpredictability": None}])
def test_none_or_null_is_the_thesis_planner(planner):
    got = _config({**planner, "seed": 7})
    assert got.techniques == () and got.transit is None and got.c == 0.65
    assert (got.system, got.index, got.block_steps) == ("arnold", 3, 1001)


def test_a_mission_naming_planner_options_gets_exactly_them():
    got = _config({"seed": 7, "block_steps": 200})
    assert got == PlannerConfig(seed=7, block_steps=200)
    thesis_hybrid = {"transit": "logistic", "techniques": ["orientation", "zoning"], "c": 0.65}
    got = _config({"seed": 7, **thesis_hybrid})
    assert got.techniques == ("orientation", "zoning") and got.block_steps == 1001
    # "eps": null is the default eps (older clients), not a planner choice
    assert _config({"seed": 7, "eps": None}).unpredictability == PRODUCT
    # a level named with options: the level fills the rest, the options win
    got = _config({"unpredictability": "high", "c": 2.0})
    assert got.c == 2.0 and "rays" in got.techniques


def test_the_stored_request_rebuilds_the_same_planner():
    for planner in ({}, {"block_steps": 200}, {"unpredictability": "none"}):
        body = MissionCreate.model_validate({"area": AREA, "planner": planner})
        stored = json.loads(json.dumps(body.model_dump(mode="json")))
        again = MissionCreate.model_validate(stored)
        assert build_inputs(again, 3).config == build_inputs(body, 3).config
    # a mission stored before the product default (unpredictability null) keeps none
    old = MissionCreate.model_validate({"area": AREA}).model_dump(mode="json")
    old["planner"]["unpredictability"] = None
    assert build_inputs(MissionCreate.model_validate(old), 3).config.techniques == ()


def test_the_service_plans_and_stores_the_product_level(tmp_path):
    with client(tmp_path) as c:
        m = create(c, small_mission(planner={"seed": 7}))
        done = wait_finished(c, m["id"])
        assert done["status"] == "completed", done
        assert done["request"]["planner"]["unpredictability"] == PRODUCT
        m = create(c, small_mission(planner={"seed": 7, "unpredictability": "none"}))
        assert wait_finished(c, m["id"])["request"]["planner"]["unpredictability"] == "none"
        r = c.post("/v1/missions", json=small_mission(planner={"unpredictability": "max"}))
        assert r.status_code == 422 and "unpredictability" in r.text


def _fly(*flags: str) -> PlannerConfig:
    args = build_parser().parse_args(
        ["fly", "--connect", "udpin://127.0.0.1:14540", "--preset", "50m-0obs", *flags]
    )
    return planner_config(args)


def test_fly_without_planner_flags_gets_the_product_level():
    assert _fly() == PlannerConfig(unpredictability=PRODUCT)
    assert _fly("--seed", "4") == PlannerConfig(unpredictability=PRODUCT, seed=4)
    assert _fly("--unpredictability", "none") == PlannerConfig(unpredictability="none")
    assert _fly("--unpredictability", "none").techniques == ()
    # naming a planner option plans exactly it (the library's defaults for the rest)
    assert _fly("--system", "lorenz") == PlannerConfig(system="lorenz")
    assert _fly("--c", "0.9") == PlannerConfig(c=0.9)
    assert _fly("--unpredictability", "fast", "--c", "2") == PlannerConfig(
        unpredictability="fast", c=2.0
    )


def test_plan_keeps_the_thesis_default():
    from uavchaos.cli.plan import value_types

    args = build_parser().parse_args(["plan", "--preset", "50m-0obs"])
    assert value_types(args)[2] == PlannerConfig()


def test_the_demo_mission_names_no_planner():
    from uavchaos.demo import mission_body

    planner = mission_body(60.0)["planner"]
    assert set(planner) == {"seed"}
    body = MissionCreate.model_validate(mission_body(60.0))
    assert build_inputs(body, 7).config.unpredictability == PRODUCT


def test_a_fleet_mission_naming_no_planner_flies_the_product_level(tmp_path):
    with client(tmp_path) as c:
        for strategy in ("partition", "shared"):
            body = small_mission(
                planner={"seed": 7}, vehicles=[{}, {}], fleet={"strategy": strategy}
            )
            done = wait_finished(c, create(c, body)["id"])
            assert done["status"] == "completed", done
            assert done["request"]["planner"]["unpredictability"] == PRODUCT
