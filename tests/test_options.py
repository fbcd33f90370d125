"""One declaration per option: the library, the CLI and the REST API accept and reject
exactly the same values.

Every option is read back from its declaration (uavchaos/planning/options.py and the
techniques' option models); its probes (bounds, just outside, wrong type, choices) are
derived from the declared type and bounds, so a newly declared option is covered here
without editing this file (an option kind the probes do not know fails the test).
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import pytest
from pydantic import ValidationError

from service.build import build_inputs
from service.schemas import MissionCreate
from uavchaos.cli import CLIError, build_parser
from uavchaos.cli.plan import value_types
from uavchaos.errors import InvalidInputError
from uavchaos.planning.options import (
    VALUE_MODELS,
    Options,
    OptionSpec,
    PlannerOptions,
    SensorOptions,
    StopOptions,
    VehicleOptions,
    cli_flag,
    defaults,
    option_spec,
    product_defaults,
)
from uavchaos.planning.planner import PlannerConfig
from uavchaos.planning.techniques import TECHNIQUES, check_extra, extra_keys, option_models
from uavchaos.planning.types import Sensor, StopCondition, Vehicle

VALUE_TYPES: dict[str, type] = {
    "vehicle": Vehicle,
    "sensor": Sensor,
    "planner": PlannerConfig,
    "stop": StopCondition,
}

#: Other options an option's probes need (checks across options: h_min_s <= dt_s,
#: speed_mps <= max_speed_mps).
CONTEXT: dict[tuple[str, str], dict[str, Any]] = {
    ("planner", "dt_s"): {"h_min_s": 1e-9},
    ("planner", "h_min_s"): {"dt_s": 10.0},
    ("vehicle", "max_speed_mps"): {"speed_mps": 1e-9},
}

#: Probes of the free-form options (registry names, dictionaries): (value, accepted).
SPECIAL: dict[tuple[str, str], list[tuple[Any, bool]]] = {
    ("planner", "system"): [("lorenz", True), ("x" * 65, False), ("", False), (5, False)],
    ("planner", "transit"): [("logistic", True), ("lorenz", False), (None, True), (3, False)],
    ("planner", "techniques"): [(("orientation",), True), (("warp",), False), ((), True)],
    ("planner", "params"): [({"A": 1.5}, True), ({"zz": 1.0}, False), (None, True)],
    ("planner", "extra"): [({}, True), ({"no_such_option": 1}, False)],
}


def _delta(x: float, integer: bool) -> float:
    return 1 if integer else max(abs(x) * 1e-9, 1e-9)


def probes(spec: OptionSpec) -> list[tuple[Any, bool]]:
    """Values derived from the declaration, each with whether it must be accepted."""
    if spec.kind == "tuple":
        assert spec.item is not None
        inner = probes(spec.item)
        if spec.name == "zones":  # a pair
            return [((v, v), ok) for v, ok in inner if v is not None]
        return [((v,), ok) for v, ok in inner if v is not None]
    out: list[tuple[Any, bool]] = []
    if spec.kind in ("int", "float"):
        integer = spec.kind == "int"
        if spec.lo is not None:
            d = _delta(spec.lo, integer)
            out += [(spec.lo, not spec.lo_open), (spec.lo - d, False)]
            if spec.lo_open:
                out.append((spec.lo + d, True))
        if spec.hi is not None and math.isfinite(spec.hi):
            d = _delta(spec.hi, integer)
            out += [(spec.hi, not spec.hi_open), (spec.hi + d, False)]
        if integer:
            base = spec.lo if spec.lo is not None else 0
            out.append((base + 0.5, False))
        out += [("abc", False), (True, False), (math.nan, False)]
        out += [(w, True) for w in spec.words]
    elif spec.kind == "choice":
        out += [(c, True) for c in spec.choices] + [("no-such-choice", False), (True, False)]
    elif spec.kind == "bool":
        out += [(True, True), (False, True), ("yes", False)]
    else:
        raise AssertionError(f"no probes for option kind {spec.kind!r} ({spec.name})")
    if spec.nullable:
        out.append((None, True))
    return out


def _value_cases() -> list[Any]:
    cases = []
    for model in VALUE_MODELS:
        for name in model.model_fields:
            key = (model.section, name)
            values = SPECIAL.get(key) or probes(option_spec(model, name))
            for value, ok in values:
                cases.append(pytest.param(model, name, value, ok, id=f"{key[0]}.{name}={value!r}"))
    return cases


def _extra_cases() -> list[Any]:
    cases = []
    for key, techs in sorted(extra_keys().items()):
        model = option_models()[techs[0]]
        for value, ok in probes(option_spec(model, key)):
            cases.append(pytest.param(techs[0], key, value, ok, id=f"extra.{key}={value!r}"))
    return cases


# ------------------------------------------------------------------- the surfaces
def _accepts(fn: Any) -> bool:
    try:
        fn()
    except (InvalidInputError, ValidationError, CLIError):
        return False
    return True


def _lib(section: str, values: dict[str, Any]) -> bool:
    return _accepts(lambda: VALUE_TYPES[section](**values))


def _rest(section: str, values: dict[str, Any]) -> bool:
    body = {"area": {"kind": "preset", "name": "50m-0obs"}, section: values}
    body = json.loads(json.dumps(body))  # as it arrives: tuples are lists
    return _accepts(lambda: build_inputs(MissionCreate.model_validate(body), 1))


def _text(value: Any) -> str:
    if value is None:
        return "none"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _cli_args(model: type[Options], name: str, value: Any) -> list[str] | None:
    flag = cli_flag(model, name)
    spec = option_spec(model, name)
    if spec.kind == "bool":
        if not isinstance(value, bool):
            return None  # a switch cannot carry a wrong type
        return [flag if value else flag.replace("--", "--no-", 1)]
    if spec.kind == "dict":
        if value is None:
            return []
        return [a for k, v in value.items() for a in (flag, f"{k}={_text(v)}")]
    if spec.kind == "tuple":
        sep = "x" if name == "zones" else ","
        return [f"{flag}={sep.join(_text(v) for v in value)}"]
    return [f"{flag}={_text(value)}"]


def _cli(argv: list[str]) -> bool:
    args = build_parser().parse_args(["plan", "--preset", "50m-0obs", *argv])
    return _accepts(lambda: value_types(args))


def _context_args(model: type[Options], context: dict[str, Any]) -> list[str]:
    out: list[str] = []
    for k, v in context.items():
        out += _cli_args(model, k, v) or []
    return out


# ----------------------------------------------------------------------- the tests
@pytest.mark.parametrize(("model", "name", "value", "ok"), _value_cases())
def test_library_cli_and_rest_agree_on_every_option(model, name, value, ok) -> None:
    section = model.section
    context = CONTEXT.get((section, name), {})
    values = {**context, name: value}
    lib = _lib(section, values)
    rest = _rest(section, values)
    assert lib == ok, f"library {'refuses' if ok else 'accepts'} {name}={value!r}"
    assert rest == lib, f"REST and library disagree on {name}={value!r}"
    argv = _cli_args(model, name, value)
    if argv is not None:
        cli = _cli(_context_args(model, context) + argv)
        assert cli == lib, f"CLI and library disagree on {name}={value!r} ({argv})"


@pytest.mark.parametrize(("technique", "key", "value", "ok"), _extra_cases())
def test_library_cli_and_rest_agree_on_every_technique_option(technique, key, value, ok) -> None:
    planner = {"transit": "logistic", "techniques": (technique,), "extra": {key: value}}
    lib = _lib("planner", planner)
    rest = _rest("planner", planner)
    assert lib == ok, f"library {'refuses' if ok else 'accepts'} {key}={value!r}"
    assert rest == lib
    argv = ["--transit", "logistic", "--techniques", technique, "--extra", f"{key}={_text(value)}"]
    assert _cli(argv) == lib


def test_every_value_type_field_is_declared_with_the_same_default() -> None:
    pairs = [
        (PlannerConfig, PlannerOptions),
        (Vehicle, VehicleOptions),
        (Sensor, SensorOptions),
        (StopCondition, StopOptions),
    ]
    for cls, model in pairs:
        fields = {f.name: f for f in dataclasses.fields(cls)}
        assert list(fields) == list(model.model_fields), cls.__name__
        declared = defaults(model)
        made = cls()
        for name in fields:
            assert getattr(made, name) == declared[name], (cls.__name__, name)


def test_every_option_is_documented_with_its_bounds() -> None:
    for model in [*VALUE_MODELS, *option_models().values()]:
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name} has no doc"


def test_every_registered_technique_declares_its_options() -> None:
    assert set(option_models()) == set(TECHNIQUES)


def test_an_unknown_option_is_named_everywhere(capsys) -> None:
    from uavchaos.cli import main

    with pytest.raises(InvalidInputError) as err:
        check_extra({"no_such_option": 1})
    assert err.value.field == "planner.extra.no_such_option"
    assert main(["plan", "--preset", "50m-0obs", "--extra", "no_such_option=1", "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "no_such_option" in lines[0]


def test_an_option_of_a_technique_not_enabled_is_checked_then_ignored() -> None:
    PlannerConfig(extra={"zone_policy": "frontier"})  # no zoning: accepted, ignored
    with pytest.raises(InvalidInputError) as err:
        PlannerConfig(extra={"zone_policy": "nowhere"})
    assert err.value.field == "planner.extra.zone_policy"


def test_the_mission_default_vehicle_is_the_only_default_that_differs() -> None:
    from service.schemas import PlannerSpec, SensorSpec, StopSpec, VehicleSpec

    assert defaults(VehicleSpec) == {**defaults(VehicleOptions), "model": "multicopter"}
    for spec, model in ((PlannerSpec, PlannerOptions), (SensorSpec, SensorOptions),
                        (StopSpec, StopOptions)):  # fmt: skip
        # the planner's one field of its own: a tuned profile's name (docs/tuning.md), and
        # the declared product default of unpredictability (docs/unpredictability.md)
        own = {"profile": None, **product_defaults(model)} if spec is PlannerSpec else {}
        assert defaults(spec) == {**defaults(model), **own}
    # null means the default over REST (older requests were stored so)
    assert PlannerSpec.model_validate({"eps": None}).eps == defaults(PlannerOptions)["eps"]
