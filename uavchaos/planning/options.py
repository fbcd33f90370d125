"""The declaration of every planning option: type, unit, bounds, default and doc, once.

Each option is a field of one pydantic model below (:class:`PlannerOptions`,
:class:`VehicleOptions`, :class:`SensorOptions`, :class:`StopOptions`) or of a technique's
option model (a :class:`TechniqueOptions` subclass next to the technique, e.g.
:class:`uavchaos.planning.techniques.zoning.ZoningOptions`). Everything else is derived:

- the library: :class:`~uavchaos.planning.planner.PlannerConfig`,
  :class:`~uavchaos.planning.types.Vehicle`, ``Sensor`` and ``StopCondition`` take their
  defaults from these models and validate through them (:func:`validate`), raising
  :class:`InvalidInputError` naming ``planner.<name>``, ``vehicle.<name>`` ... and, for a
  technique option given in ``extra``, ``planner.extra.<key>``; checks that involve more
  than one option (``index`` against the system's dimension, ``h_min_s <= dt_s``,
  ``speed_mps <= max_speed_mps``) stay in the value types;
- the REST request models (``service/schemas.py``) are these models;
- the ``uavchaos plan`` flags (``uavchaos/cli/plan.py``): one flag per option, named by
  :data:`CLI_FLAGS` where the README's short names differ from the field name.

Types are strict: a number is an int or a float (never a bool or a string), an integer
also accepts a float with an integral value (``30.0``), a choice is one of its values.
"""

from __future__ import annotations

import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Literal, Union

import annotated_types as at
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    create_model,
)
from pydantic.fields import FieldInfo

from uavchaos.errors import InvalidInputError

#: ``unicycle``: the thesis' robot (constant speed, instant turns); ``multicopter``: a
#: point mass with speed, acceleration and jerk limits (see docs/flight.md).
VEHICLE_MODELS: tuple[str, ...] = ("unicycle", "multicopter")
COVERAGE_MODELS: tuple[str, ...] = ("thesis", "footprint")
REGULAR_POLICIES: tuple[str, ...] = ("redraw", "keep", "error")
INTEGRATORS: tuple[str, ...] = ("adaptive", "rk4")

#: PX4 defaults (src/modules/mc_pos_control/multicopter_*_params.c): MPC_ACC_HOR and
#: MPC_JERK_AUTO, the AUTO trajectory generator's horizontal acceleration and jerk.
PX4_MPC_ACC_HOR_MPS2 = 3.0
PX4_MPC_JERK_AUTO_MPS3 = 4.0

#: The ``unpredictability`` levels (uavchaos.planning.levels; ``none``: no level).
UNPREDICTABILITY_LEVELS: tuple[str, ...] = ("none", "fast", "balanced", "high")
#: The product default of ``unpredictability`` (docs/unpredictability.md, "The shipped
#: default"): what a mission and ``uavchaos fly`` plan with when they name no planner
#: option, chosen from ``bench flight`` (flown at drone speed) and ``bench
#: unpredictability`` (the learned intruder). The library and ``uavchaos plan`` keep
#: null, the thesis' planner, for the reproduction.
PRODUCT_UNPREDICTABILITY = "high"

#: The largest state dimension of a registered system (``index`` is checked against the
#: chosen system's own dimension by PlannerConfig).
MAX_SYSTEM_DIM = 3


# ------------------------------------------------------------------- building blocks
def _integral(v: Any) -> Any:
    return int(v) if isinstance(v, float) and math.isfinite(v) and v.is_integer() else v


def _no_bool(v: Any) -> Any:
    if isinstance(v, bool):
        raise ValueError("a boolean is not a choice")
    return v


#: An integer (an integral float such as ``30.0`` is accepted; a bool is not).
Int = Annotated[int, Strict(), BeforeValidator(_integral)]
#: A finite number (int or float; not a bool, not a string).
Float = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Str = Annotated[str, Strict()]
Bool = Annotated[bool, Strict()]


def Choice(*values: Any) -> Any:  # noqa: N802 (a type constructor)
    """One of ``values`` (compared with ==, so 1.0 is the choice 1; a bool never is)."""
    return Annotated[Literal[values], BeforeValidator(_no_bool)]


_NO_PRODUCT_DEFAULT = object()


def option(
    default: Any = ...,
    *,
    doc: str,
    unit: str | None = None,
    accepts: str | None = None,
    product: Any = _NO_PRODUCT_DEFAULT,
    **constraints: Any,
) -> Any:
    """A field: ``doc`` (description), ``unit`` (SI, in the JSON schema as ``unit``),
    ``accepts`` (how to say the allowed values in an error when the type alone cannot
    say it), ``product`` (the *product default*: what the product's surfaces, the
    service and ``uavchaos fly``, use where the library keeps ``default``; in the JSON
    schema as ``product_default``, read back by :func:`product_defaults`), and pydantic
    constraints (``ge``, ``gt``, ``le``, ``lt``, ``max_length``)."""
    extra: dict[str, Any] = {}
    if unit is not None:
        extra["unit"] = unit
    if accepts is not None:
        extra["accepts"] = accepts
    if product is not _NO_PRODUCT_DEFAULT:
        extra["product_default"] = product
    if "default_factory" not in constraints:
        constraints["default"] = default
    return Field(description=doc, json_schema_extra=extra or None, **constraints)


class Options(BaseModel):
    """Base of the option models: unknown fields are refused, instances are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    #: the error-field prefix (``planner``, ``vehicle`` ...)
    section: ClassVar[str] = ""


def with_defaults(base: type[Options], name: str, module: str, /, **new: Any) -> Any:
    """A subclass of ``base`` whose fields ``new`` have other defaults (same type,
    bounds and doc: one declaration, several defaults)."""
    fields: dict[str, Any] = {
        k: (
            base.model_fields[k].annotation,
            FieldInfo.merge_field_infos(base.model_fields[k], default=v),
        )
        for k, v in new.items()
    }
    return create_model(name, __base__=base, __module__=module, **fields)


def defaults(model: type[BaseModel]) -> dict[str, Any]:
    """Each field's declared default (the value types take theirs from here)."""
    return {
        name: info.get_default(call_default_factory=True)
        for name, info in model.model_fields.items()
    }


def product_defaults(model: type[BaseModel]) -> dict[str, Any]:
    """The fields of ``model`` declared with a product default (``option(product=...)``)
    and that default: the service's request models and ``uavchaos fly`` take these where
    the library (and ``uavchaos plan``, the thesis reproduction) keeps ``defaults``."""
    out: dict[str, Any] = {}
    for name, info in model.model_fields.items():
        extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
        if "product_default" in extra:
            out[name] = extra["product_default"]
    return out


# --------------------------------------------------------------- the option models
class PlannerOptions(Options):
    """What to plan with (:class:`~uavchaos.planning.planner.PlannerConfig`)."""

    section: ClassVar[str] = "planner"

    system: Annotated[Str, Field(min_length=1, max_length=64)] = option(
        "arnold", doc="the chaotic flow or map driving the heading (registry name)"
    )
    index: Int = option(
        3, ge=1, le=MAX_SYSTEM_DIM,
        doc="state coordinate (1-based) that steers the heading; at most the system's dimension",
    )  # fmt: skip
    params: dict[Annotated[Str, Field(max_length=32)], Float] | None = option(
        None, max_length=32, doc='parameter overrides of the system, e.g. {"A": 1.0}'
    )
    seed: Int | None = option(
        None, ge=0, le=2**63 - 1,
        doc="null: the thesis' initial state; an integer perturbs it reproducibly "
        "(the service draws one when none is given and stores it)",
    )  # fmt: skip
    ic_spread: Float | None = option(
        None, ge=0, le=10,
        doc="a seed's perturbation per coordinate (null: 0.1 for flows, 0.02 for maps)",
    )  # fmt: skip
    regular_policy: Choice(*REGULAR_POLICIES) = option(
        "redraw", doc="a seeded start judged regular (not chaotic): redraw, keep or error"
    )
    integrator: Choice(*INTEGRATORS) = option(
        "adaptive",
        doc="adaptive: the thesis' step-doubling RK4; rk4: fixed steps (two RK4 half-steps "
        "per sample of dt_s)",
    )
    dt_s: Float = option(0.1, gt=0, le=10, unit="s", doc="sample period (thesis dt0)")
    eps: Float = option(1e-4, gt=0, le=1, doc="adaptive RK4 error tolerance")
    h_min_s: Float = option(
        1e-3, gt=0, le=10, unit="s", doc="adaptive RK4 smallest step (at most dt_s)"
    )
    block_steps: Int = option(
        1001, ge=1, le=100_000,
        doc="samples per block; techniques act between blocks (thesis ni = 1001)",
    )  # fmt: skip
    boundary_offset_m: Float = option(
        0.5, gt=0, le=1000, unit="m", doc="margin kept from the area boundary (fo, eq. 5.1)"
    )
    obstacle_clearance_m: Float = option(
        0.5, gt=0, le=1000, unit="m", doc="margin kept from every obstacle (eq. 5.2)"
    )
    map_sign: Choice(-1, 1) = option(1, doc="sign of the pi/2 term of eq. 2.4 (maps)")
    transit: Annotated[Str, Field(max_length=64)] | None = option(
        None, doc="the map drawing the chaotic transit line (zoning, frontier, chase)"
    )
    techniques: tuple[Annotated[Str, Field(max_length=64)], ...] = option(
        (), max_length=16, doc="control techniques, e.g. orientation, zoning, scaling"
    )
    c: Float = option(0.65, gt=0, le=1000, doc="zoning criterion c (eq. 4.1)")
    f: Float = option(1.0, gt=0, le=1000, doc="system scaling factor f (Sec. 4.3)")
    zones: tuple[Annotated[Int, Field(ge=1, le=64)], Annotated[Int, Field(ge=1, le=64)]] = option(
        (4, 4), doc="zoning grid (north x east zones)"
    )
    hit_threshold: Int = option(
        10, ge=1, le=1_000_000, doc="transit hits before a zone is given up (th, Sec. 5.2.2)"
    )
    extra: dict[Annotated[Str, Field(max_length=64)], Any] = option(
        default_factory=dict,
        max_length=32,
        doc="technique options by name (each declared by its technique's option model; "
        "an unknown key is an error)",
    )
    unpredictability: Choice(*UNPREDICTABILITY_LEVELS) | None = option(
        None,
        product=PRODUCT_UNPREDICTABILITY,
        doc="a point on the measured speed / learnability frontier "
        "(docs/unpredictability.md): sets the planner options left at their defaults "
        "(fast: rays; balanced: rays, legs <= 8 s; high: rays, legs <= 10 s, picks 90 deg "
        "apart); none or null: the options as given (the thesis' planner by default). "
        f"Library and `uavchaos plan`: null; missions and `uavchaos fly`: "
        f"{PRODUCT_UNPREDICTABILITY} when the request names no planner option",
    )


class VehicleOptions(Options):
    """The flying platform (:class:`~uavchaos.planning.types.Vehicle`)."""

    section: ClassVar[str] = "vehicle"

    speed_mps: Float = option(1.0, gt=0, le=200, unit="m/s", doc="cruise speed")
    altitude_m: Float = option(
        10.0, ge=-1000, le=10_000, unit="m", doc="constant altitude above the origin"
    )
    model: Choice(*VEHICLE_MODELS) = option(
        "unicycle",
        doc="unicycle: the thesis' robot; multicopter: re-timed to be trackable "
        "(the service's default, see docs/flight.md)",
    )
    max_accel_mps2: Float = option(
        PX4_MPC_ACC_HOR_MPS2, gt=0, le=100, unit="m/s^2",
        doc="horizontal acceleration limit (PX4 MPC_ACC_HOR)",
    )  # fmt: skip
    max_jerk_mps3: Float | None = option(
        PX4_MPC_JERK_AUTO_MPS3, gt=0, le=1000, unit="m/s^3",
        doc="jerk limit in the braking distance (PX4 MPC_JERK_AUTO); null: none",
    )  # fmt: skip
    max_speed_mps: Float | None = option(
        None, gt=0, le=200, unit="m/s",
        doc="the vehicle's top speed (e.g. MPC_XY_VEL_MAX); speed_mps must not exceed it",
    )  # fmt: skip
    brake_delay_s: Float = option(
        0.2, ge=0, le=10, unit="s",
        doc="extra room kept for speed * delay (setpoint period, link latency, lag)",
    )  # fmt: skip


class SensorOptions(Options):
    """The sensor (:class:`~uavchaos.planning.types.Sensor`)."""

    section: ClassVar[str] = "sensor"

    range_m: Float = option(1.0, gt=0, le=10_000, unit="m", doc="sensing range")
    model: Choice(*COVERAGE_MODELS) = option(
        "thesis",
        doc="thesis: cell = range, covered when crossed; footprint: covered within range_m",
    )
    cell_m: Float | None = option(
        None, gt=0, le=10_000, unit="m",
        doc="grid cell size (null: range_m for thesis, range_m / 2 for footprint)",
    )  # fmt: skip


Fraction = Annotated[Float, Field(gt=0, le=1)]


class StopOptions(Options):
    """When a plan ends (:class:`~uavchaos.planning.types.StopCondition`)."""

    section: ClassVar[str] = "stop"

    target_coverage: Fraction | None = option(
        0.9, doc="stop at this covered fraction (null: never on coverage)"
    )
    max_time_s: Float | None = option(None, gt=0, le=1.0e9, unit="s", doc="time limit (null: none)")
    patrol: Bool = option(False, doc="endless patrol: coverage re-armed at rearm_coverage")
    rearm_coverage: Fraction = option(0.9, doc="a patrol starts a new lap at this fraction")
    targets: tuple[Fraction, ...] = option(
        (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9),
        max_length=100,
        doc="coverage fractions whose times are recorded",
    )


class PatrolScoreOptions(Options):
    """How an endless patrol is scored (:mod:`uavchaos.planning.patrol`, docs/patrol.md)."""

    section: ClassVar[str] = "patrol"

    taus_s: tuple[Annotated[Float, Field(gt=0, le=1.0e7)], ...] = option(
        (60.0, 300.0, 900.0),
        min_length=1,
        max_length=16,
        unit="s",
        doc="intruder attack durations tau for the detection probability P_D(tau)",
    )
    first_lap_coverage: Fraction = option(
        0.9,
        doc="the scored window starts when this fraction of the free cells has been seen "
        "at least once (1: every cell, patrolling_sim's first complete patrol cycle)",
    )
    window_start_s: Float | None = option(
        None, ge=0, le=1.0e9, unit="s", doc="start the scored window here instead (null: first lap)"
    )
    window_s: Float | None = option(
        None, gt=0, le=1.0e9, unit="s", doc="score at most this long (null: up to the last sample)"
    )


#: Fleet strategies (issue 12, docs/fleet.md): ``partition`` (one DARP part per vehicle)
#: or ``shared`` (one coverage map, transit goals claimed). The fleet's registry
#: (``uavchaos.planning.fleet.strategies.STRATEGIES``) holds exactly these names.
FLEET_STRATEGIES: tuple[str, ...] = ("partition", "shared")
#: How a vehicle's planner window follows its region (``FleetOptions.lane_windows``).
LANE_WINDOWS: tuple[str, ...] = ("scaled", "fixed")
#: the scaled windows' exponent of a planner whose techniques declare none
#: (``TechniqueOptions.fleet_window_exponent``): the square root, the first form of the
#: scaling (docs/fleet.md)
LANE_WINDOW_EXPONENT = 0.5


class FleetOptions(Options):
    """How a fleet shares the area (:class:`~uavchaos.planning.fleet.FleetPlanner`)."""

    section: ClassVar[str] = "fleet"

    strategy: Choice(*FLEET_STRATEGIES) = option(
        "partition",
        doc="partition: each vehicle patrols its own DARP part; shared: one coverage map "
        "for all, a transit goal another vehicle claims or reaches sooner is skipped",
    )
    goal_radius_m: Literal["auto"] | Annotated[Float, Field(gt=0, le=1e5)] = option(
        "auto", unit="m",
        accepts='"auto" or a number of metres in (0, 100000]',
        doc="shared: a candidate goal within this of another vehicle's goal is skipped "
        "(auto: half the smaller zone side, from planner.zones)",
    )  # fmt: skip
    goal_rule: Choice("heading", "heading+sooner") = option(
        "heading",
        doc="shared: a candidate goal is claimed when another vehicle is heading to it "
        "(its goal within goal_radius_m, not reached yet); heading+sooner: also when "
        "another vehicle could reach it sooner in straight-line time",
    )
    lane_windows: Choice(*LANE_WINDOWS) = option(
        "scaled",
        doc="partition: scaled gives each vehicle the planner window block_steps x "
        "(part area / free area) ^ lane_window_exponent (docs/fleet.md); fixed: every "
        "vehicle keeps planner.block_steps",
    )
    lane_window_exponent: Literal["auto"] | Annotated[Float, Field(ge=0, le=4)] = option(
        "auto", accepts='"auto" or a number in [0, 4]',
        doc="partition, scaled windows: the exponent p of block_steps x (part area / free "
        "area) ^ p; 0.5 keeps a window the same multiple of the region's linear size, 1 "
        "the same share of its lap, larger hands a small part's chaotic flow over to the "
        "techniques sooner; auto: the smallest the planner's techniques declare (rays 3, "
        "the choice of uavchaos bench fleet --window-exponents; the map-zoning family "
        "0.5), else 0.5 (docs/fleet.md)",
    )  # fmt: skip


class TechniqueOptions(Options):
    """Base of a technique's option model: its fields are keys of ``PlannerConfig.extra``
    (``--extra KEY=VALUE`` on the command line, ``planner.extra`` in the REST API)."""

    section: ClassVar[str] = "planner.extra"
    #: the exponent of a fleet's scaled planner windows this technique wants
    #: (``FleetOptions.lane_window_exponent`` auto takes the smallest the planner's
    #: techniques declare); None: no preference (docs/fleet.md, "the window exponent")
    fleet_window_exponent: ClassVar[float | None] = None

    @classmethod
    def from_extra(cls, extra: Mapping[str, Any]) -> TechniqueOptions:
        """The options this model declares, read from ``extra`` (other keys are left
        to the other techniques), validated; errors name ``planner.extra.<key>``."""
        mine = {k: v for k, v in extra.items() if k in cls.model_fields}
        return validate(cls, mine)


# ------------------------------------------------------------------- introspection
@dataclass(frozen=True)
class OptionSpec:
    """What a declaration allows, read back from the model (for errors, CLI, tests)."""

    name: str
    kind: str  # "int", "float", "str", "bool", "choice", "tuple", "dict", "any"
    nullable: bool
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[Any, ...] = ()
    words: tuple[str, ...] = ()  # literal spellings next to a number ("auto", "none")
    accepts: str | None = None
    item: OptionSpec | None = None  # tuple items


def _strip(ann: Any) -> tuple[Any, list[Any]]:
    meta: list[Any] = []
    while typing.get_origin(ann) is Annotated:
        args = typing.get_args(ann)
        ann, meta = args[0], [*meta, *args[1:]]
    flat: list[Any] = []
    for m in meta:
        flat.extend(m.metadata if isinstance(m, FieldInfo) else [m])
    return ann, flat


def _spec(name: str, ann: Any, meta: list[Any], accepts: str | None = None) -> OptionSpec:
    ann, more = _strip(ann)
    meta = [*meta, *more]
    args = typing.get_args(ann)
    origin = typing.get_origin(ann)
    if origin in (Union, types.UnionType):
        members = [a for a in args if a is not type(None)]
        nullable = len(members) < len(args)
        number = None
        words: list[str] = []
        for a in members:
            base, _ = _strip(a)
            if typing.get_origin(base) is Literal:
                words.extend(typing.get_args(base))
            else:
                number = _spec(name, a, meta, accepts)
        if number is None:
            inner = _spec(name, Literal[tuple(words)], meta, accepts)
            return OptionSpec(**{**inner.__dict__, "nullable": nullable})
        return OptionSpec(**{**number.__dict__, "nullable": nullable, "words": tuple(words)})
    lo = hi = None
    lo_open = hi_open = False
    for m in meta:
        if isinstance(m, at.Ge):
            lo = m.ge
        elif isinstance(m, at.Gt):
            lo, lo_open = m.gt, True
        elif isinstance(m, at.Le):
            hi = m.le
        elif isinstance(m, at.Lt):
            hi, hi_open = m.lt, True
    if origin is Literal:
        return OptionSpec(name, "choice", False, choices=args, accepts=accepts)
    if origin is tuple:
        item = _spec(name, args[0], []) if args else None
        return OptionSpec(name, "tuple", False, item=item, accepts=accepts)
    if origin is dict:
        return OptionSpec(name, "dict", False, accepts=accepts)
    kind = {int: "int", float: "float", str: "str", bool: "bool"}.get(ann, "any")
    return OptionSpec(name, kind, False, lo, hi, lo_open, hi_open, accepts=accepts)


def option_spec(model: type[BaseModel], name: str) -> OptionSpec:
    info = model.model_fields[name]
    extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
    accepts = extra.get("accepts")
    ann = info.annotation
    return _spec(name, ann, list(info.metadata), accepts if isinstance(accepts, str) else None)


def _num(x: float, integer: bool) -> str:
    return str(int(x)) if integer and math.isfinite(x) else f"{x:g}"


def interval(spec: OptionSpec) -> str:
    integer = spec.kind == "int"
    lo = "-inf" if spec.lo is None else _num(spec.lo, integer)
    hi = "inf" if spec.hi is None else _num(spec.hi, integer)
    return f"{'(' if spec.lo_open else '['}{lo}, {hi}{')' if spec.hi_open else ']'}"


def describe(spec: OptionSpec) -> str:
    """The allowed values in words: "an integer in [1, 100]", "one of a, b" ..."""
    if spec.accepts:
        return spec.accepts
    if spec.kind == "choice":
        text = "one of " + ", ".join(str(c) for c in spec.choices)
    elif spec.kind == "bool":
        text = "true or false"
    elif spec.kind in ("int", "float"):
        text = "an integer" if spec.kind == "int" else "a finite number"
        if spec.lo is not None or spec.hi is not None:
            text += f" in {interval(spec)}"
        if spec.words:
            text = " or ".join([*(f'"{w}"' for w in spec.words), text])
    elif spec.kind == "str":
        text = "a string"
    elif spec.kind == "tuple" and spec.item is not None:
        text = f"a list of {describe(spec.item)}"
    else:
        text = "valid"
    return text + (" or null" if spec.nullable else "")


_RANGE_ERRORS = ("greater_than", "greater_than_equal", "less_than", "less_than_equal")


def _reason(model: type[BaseModel], err: Mapping[str, Any], values: Mapping[str, Any]) -> str:
    name = str(err["loc"][0])
    if err["type"] == "extra_forbidden":
        return "unknown option; known: " + ", ".join(model.model_fields)
    spec = option_spec(model, name)
    value = values.get(name)
    if spec.kind == "tuple" or spec.kind == "dict":
        return f"must be {describe(spec)} ({err['msg']})"
    if err["type"] in _RANGE_ERRORS and spec.kind in ("int", "float") and not spec.words:
        return f"must be in {interval(spec)}, got {value!r}"
    return f"must be {describe(spec)}, got {value!r}"


def validate(model: type[Options], values: Mapping[str, Any]) -> Any:
    """``model`` validated from ``values``; the first problem becomes an
    :class:`InvalidInputError` naming ``<section>.<field>``."""
    try:
        return model.model_validate(dict(values))
    except ValidationError as exc:
        err = exc.errors()[0]
        name = str(err["loc"][0]) if err["loc"] else ""
        field = f"{model.section}.{name}" if name else model.section
        raise InvalidInputError(field, _reason(model, err, values)) from None


def check_fields(obj: Any, model: type[Options]) -> None:
    """Validate the dataclass ``obj`` (a frozen value type whose fields are ``model``'s)
    and store the validated values back (a list becomes a tuple, 30.0 becomes 30)."""
    names = model.model_fields
    got = validate(model, {n: getattr(obj, n) for n in names})
    for n in names:
        new, old = getattr(got, n), getattr(obj, n)
        if type(new) is not type(old) or new != old:
            object.__setattr__(obj, n, new)


#: ``uavchaos plan`` flag of an option where it is not ``--<name with dashes>``
#: (the README's names). Options without a flag here get the derived name.
CLI_FLAGS: dict[tuple[str, str], str] = {
    ("vehicle", "speed_mps"): "--speed",
    ("vehicle", "altitude_m"): "--altitude",
    ("vehicle", "model"): "--model",
    ("vehicle", "max_accel_mps2"): "--max-accel",
    ("vehicle", "max_jerk_mps3"): "--max-jerk",
    ("vehicle", "max_speed_mps"): "--max-speed",
    ("sensor", "range_m"): "--sensing-range",
    ("sensor", "model"): "--coverage-model",
    ("sensor", "cell_m"): "--cell",
    ("stop", "target_coverage"): "--target",
    ("stop", "max_time_s"): "--max-time",
    ("planner", "params"): "--param",
}

#: The option models of the value types, in the order the CLI lists them.
VALUE_MODELS: tuple[type[Options], ...] = (
    VehicleOptions,
    SensorOptions,
    PlannerOptions,
    StopOptions,
)


def cli_flag(model: type[Options], name: str) -> str:
    return CLI_FLAGS.get((model.section, name), "--" + name.replace("_", "-"))
