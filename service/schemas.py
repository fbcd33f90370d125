"""Request and response models of the mission API (pydantic v2).

Units are in the field names. Geometry: ``rectangle`` is in local NED metres,
``geo_rectangle`` in WGS84 degrees, ``polygon`` is GeoJSON whose coordinates are in the
request's ``frame`` (``ned``: x = east_m, y = north_m; ``wgs84``: lon, lat). WGS84 input
needs an ``origin`` and is converted to local NED once, at creation (pymap3d).

The sensor, vehicle, planner and stop models are the library's option declarations
(:mod:`uavchaos.planning.options`), not copies of them.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    create_model,
    model_validator,
)
from pydantic.fields import FieldInfo

from uavchaos.planning.fleet import MAX_VEHICLES, Deconfliction
from uavchaos.planning.fleet.specs import SENSOR_KEYS
from uavchaos.planning.options import (
    FleetOptions,
    Float,
    Options,
    PlannerOptions,
    SensorOptions,
    StopOptions,
    VehicleOptions,
    option_spec,
    product_defaults,
    with_defaults,
)
from uavchaos.tuning.profile import NAME_PATTERN as PROFILE_NAME_PATTERN

#: Coordinates in metres are bounded (absurd sizes are refused before geometry is built).
Metres = Annotated[float, Field(ge=-1.0e6, le=1.0e6, allow_inf_nan=False)]

_strict = ConfigDict(extra="forbid")


class Origin(BaseModel):
    """Origin of the local NED frame (WGS84 degrees; altitude above the ellipsoid)."""

    model_config = _strict
    lat_deg: Annotated[float, Field(ge=-89, le=89, allow_inf_nan=False)]
    lon_deg: Annotated[float, Field(ge=-180, le=180, allow_inf_nan=False)]
    alt_m: Annotated[float, Field(ge=-1.0e4, le=1.0e5, allow_inf_nan=False)] = 0.0


class RectangleArea(BaseModel):
    """An axis-aligned rectangle in local metres: south-west corner plus size."""

    model_config = _strict
    kind: Literal["rectangle"] = "rectangle"
    width_east_m: Annotated[float, Field(gt=0, le=50_000, allow_inf_nan=False)]
    height_north_m: Annotated[float, Field(gt=0, le=50_000, allow_inf_nan=False)]
    north_min_m: Metres = 0.0
    east_min_m: Metres = 0.0


class GeoRectangleArea(BaseModel):
    """A longitude/latitude box (WGS84 degrees); needs ``origin``."""

    model_config = _strict
    kind: Literal["geo_rectangle"] = "geo_rectangle"
    lon_min: Annotated[float, Field(ge=-180, le=180, allow_inf_nan=False)]
    lat_min: Annotated[float, Field(ge=-89, le=89, allow_inf_nan=False)]
    lon_max: Annotated[float, Field(ge=-180, le=180, allow_inf_nan=False)]
    lat_max: Annotated[float, Field(ge=-89, le=89, allow_inf_nan=False)]


class PolygonArea(BaseModel):
    """A GeoJSON Polygon / MultiPolygon / Feature / FeatureCollection in the request frame."""

    model_config = _strict
    kind: Literal["polygon"] = "polygon"
    geojson: dict[str, Any] = Field(
        description="GeoJSON object; coordinates are (east_m, north_m) for frame 'ned' and "
        "(lon, lat) for frame 'wgs84'",
        examples=[{"type": "Polygon", "coordinates": [[[0, 0], [100, 0], [100, 80], [0, 0]]]}],
    )


class PresetArea(BaseModel):
    """One of the thesis layouts (``50m-0obs`` ... ``200m-5obs``) with its obstacles/start."""

    model_config = _strict
    kind: Literal["preset"] = "preset"
    name: Annotated[str, Field(max_length=32, examples=["200m-0obs"])]


AreaSpec = Annotated[
    RectangleArea | GeoRectangleArea | PolygonArea | PresetArea, Field(discriminator="kind")
]
ObstacleSpec = Annotated[
    RectangleArea | GeoRectangleArea | PolygonArea, Field(discriminator="kind")
]


class StartPoint(BaseModel):
    """Start point: ``north_m``/``east_m`` (frame ned) or ``lon``/``lat`` (frame wgs84)."""

    model_config = _strict
    north_m: Metres | None = None
    east_m: Metres | None = None
    lon: Annotated[float, Field(ge=-180, le=180, allow_inf_nan=False)] | None = None
    lat: Annotated[float, Field(ge=-89, le=89, allow_inf_nan=False)] | None = None

    @model_validator(mode="after")
    def _one_pair(self) -> StartPoint:
        local = self.north_m is not None and self.east_m is not None
        geo = self.lon is not None and self.lat is not None
        if local == geo:
            raise ValueError("give exactly one of (north_m, east_m) or (lon, lat)")
        return self


class _NullIsDefault(BaseModel):
    """REST spelling: ``null`` for an option whose default is not null means the default
    (older clients sent ``"eps": null``; stored requests are re-read with these models).
    Options in ``_null_is_value`` keep their null: a product default (below) stands in
    for a library default of null, which stays a value of its own."""

    _null_is_value: ClassVar[frozenset[str]] = frozenset()

    @model_validator(mode="before")
    @classmethod
    def _null_is_default(cls, data: Any) -> Any:
        if isinstance(data, dict):
            fields = cls.model_fields
            return {
                k: v
                for k, v in data.items()
                if not (
                    v is None
                    and k in fields
                    and k not in cls._null_is_value
                    and fields[k].get_default(call_default_factory=True) is not None
                )
            }
        return data


# The option models are the declaration (uavchaos/planning/options.py): the request
# models below are those models, field for field (JSON names, types, bounds, defaults,
# docs), plus the null-is-default spelling. One default differs on purpose: a mission
# flies the multicopter model unless it asks for the thesis' unicycle.
class SensorSpec(_NullIsDefault, SensorOptions):
    """The sensor (declared by ``uavchaos.planning.options.SensorOptions``)."""


class _VehicleSpec(_NullIsDefault, VehicleOptions):
    """The vehicle (declared by ``uavchaos.planning.options.VehicleOptions``). Missions
    fly the multicopter model unless they ask for the thesis' unicycle: every waypoint
    then carries velocity and acceleration (docs/flight.md)."""


VehicleSpec = with_defaults(_VehicleSpec, "VehicleSpec", __name__, model="multicopter")


#: planner keys that name no planner: a request with only these gets the product default
_NOT_A_PLANNER = frozenset({"seed", "profile", "unpredictability"})


class _PlannerSpec(_NullIsDefault, PlannerOptions):
    """Planner options (declared by ``uavchaos.planning.options.PlannerOptions``), passed
    to ``PlannerConfig``; ``extra`` holds technique options, validated by the techniques'
    option models (an unknown key is a 422 naming ``planner.extra.<key>``).

    ``unpredictability`` has the declaration's product default
    (``options.PRODUCT_UNPREDICTABILITY``, docs/unpredictability.md) for a request that
    names no planner option (``seed`` and ``profile`` aside); a request that names some
    and no level gets exactly them (``unpredictability`` null, as before). ``null`` and
    ``"none"``: no level. The stored request holds the resolved value."""

    _null_is_value: ClassVar[frozenset[str]] = frozenset(
        k
        for k in product_defaults(PlannerOptions)
        if PlannerOptions.model_fields[k].default is None
    )

    profile: Annotated[str, Field(pattern=PROFILE_NAME_PATTERN)] | None = Field(
        None,
        description="a tuned profile's name (a file of the service's profiles directory, "
        "docs/tuning.md): its options are the base, the options given here override them",
    )

    @model_validator(mode="before")
    @classmethod
    def _named_planner_has_no_level(cls, data: Any) -> Any:
        if isinstance(data, dict) and "unpredictability" not in data:
            if any(k not in _NOT_A_PLANNER and v is not None for k, v in data.items()):
                return {**data, "unpredictability": None}
        return data


PlannerSpec = with_defaults(
    _PlannerSpec, "PlannerSpec", __name__, **product_defaults(PlannerOptions)
)


class StopSpec(_NullIsDefault, StopOptions):
    """Coverage target and/or duration, or an endless patrol (coverage re-armed)."""


# -- fleets (issue 12; docs/fleet.md, "Service") -----------------------------------------
#: per-vehicle key -> (option model, field): the keys of ``uavchaos plan --fleet`` files
#: (:mod:`uavchaos.planning.fleet.specs`): every vehicle option under its own name, the
#: sensor's as ``sensing_range_m``, ``sensor_model``, ``cell_m``
FLEET_VEHICLE_KEYS: dict[str, tuple[type[Options], str]] = {
    **{name: (VehicleOptions, name) for name in VehicleOptions.model_fields},
    **{key: (SensorOptions, name) for key, name in SENSOR_KEYS.items()},
}


def _fleet_vehicle_field(model: type[Options], name: str) -> tuple[Any, FieldInfo]:
    """The option's declaration (type, bounds, unit, doc), optional: unset means the
    mission's ``vehicle`` / ``sensor`` value."""
    info = model.model_fields[name]
    nullable = option_spec(model, name).nullable
    doc = f"{info.description} (unset: the mission's {model.section}.{name}"
    doc += ")" if nullable else "; null: the same)"
    merged = FieldInfo.merge_field_infos(info, default=None, description=doc)
    return (info.annotation | None, merged)


_FleetVehicleFields = create_model(  # type: ignore[call-overload]
    "_FleetVehicleFields",
    __config__=_strict,
    __module__=__name__,
    **{key: _fleet_vehicle_field(m, n) for key, (m, n) in FLEET_VEHICLE_KEYS.items()},
)


class FleetVehicle(_FleetVehicleFields):  # type: ignore[misc, valid-type]
    """One vehicle of a fleet mission: the keys of a ``uavchaos plan --fleet`` entry (the
    vehicle options, ``sensing_range_m``, ``sensor_model``, ``cell_m``), each defaulting
    to the mission's ``vehicle`` / ``sensor``, and a start: ``start_ne`` ``[north_m,
    east_m]`` or ``start`` (a point in the request's frame). Without a start, vehicle 0
    starts at the mission's start and the others are spread along the free region's
    inset boundary."""

    start_ne: tuple[Metres, Metres] | None = Field(
        None, description="[north_m, east_m] of the start (local NED metres)"
    )
    start: StartPoint | None = Field(
        None, description="the start as north_m/east_m or lon/lat (needs origin)"
    )

    @model_validator(mode="after")
    def _one_start(self) -> FleetVehicle:
        if self.start_ne is not None and self.start is not None:
            raise ValueError("give start_ne or start, not both")
        return self

    def given(self) -> dict[str, Any]:
        """The option keys the client set (null counts as unset, except for options
        whose null means something: ``max_jerk_mps3``, ``max_speed_mps``, ``cell_m``)."""
        out: dict[str, Any] = {}
        for key in self.model_fields_set & set(FLEET_VEHICLE_KEYS):
            value = getattr(self, key)
            model, name = FLEET_VEHICLE_KEYS[key]
            if value is None and not option_spec(model, name).nullable:
                continue
            out[key] = value
        return out


def _deconfliction_fields() -> dict[str, Any]:
    """The fields of :class:`uavchaos.planning.fleet.Deconfliction` (its declaration:
    names, types, defaults; numbers strict as the option models'); the library checks
    the values (``> 0`` metres), a 422 on ``deconfliction.<field>``."""
    hints = typing.get_type_hints(Deconfliction)
    strict = {float: Float}  # the options' number: finite, never a bool or a string
    return {
        f.name: (
            strict.get(hints[f.name], hints[f.name]),
            Field(f.default, description=f"Deconfliction.{f.name} (docs/fleet.md)"),
        )
        for f in dataclasses.fields(Deconfliction)
    }


DeconflictionSpec = create_model(  # type: ignore[call-overload]
    "DeconflictionSpec",
    __config__=_strict,
    __module__=__name__,
    __doc__="How the fleet's planned positions are kept apart "
    "(``uavchaos.planning.fleet.Deconfliction``, docs/fleet.md): ``layers`` (vehicle k at "
    "``vehicles[0]``'s altitude + k x ``vertical_separation_m``, starts ``separation_m`` "
    "from the other parts) or ``horizontal`` (one altitude, parts shrunk by "
    "``separation_m`` strips).",
    **_deconfliction_fields(),
)


class FleetSpec(_NullIsDefault, FleetOptions):
    """How the vehicles share the area (declared by
    ``uavchaos.planning.options.FleetOptions``): ``partition`` (DARP parts) or
    ``shared`` (one coverage map; ``layers`` deconfliction only)."""


class MetricsSpec(BaseModel):
    """What metrics.json adds beyond the built-in figures (docs/service.md)."""

    model_config = _strict
    learned_intruder: StrictBool = Field(
        False,
        description="add the learned intruder's 10/30/60 s errors on this mission's plan, "
        "trained on other seeds of the same configuration (cached per configuration; "
        "docs/unpredictability.md); a fleet mission: per vehicle, on its own part "
        "(partition strategy only)",
    )


class MissionCreate(BaseModel):
    """A mission request: where to survey, with what, how to plan and when to stop.

    With ``vehicles`` it is a fleet mission (docs/fleet.md, "Service"): the area is
    shared among the vehicles (``fleet.strategy``), deconflicted by ``deconfliction``."""

    model_config = _strict
    name: Annotated[str, Field(max_length=200)] | None = None
    frame: Literal["ned", "wgs84"] = "ned"
    origin: Origin | None = None
    area: AreaSpec
    obstacles: list[ObstacleSpec] = Field(default_factory=list, max_length=200)
    start: StartPoint | None = None
    sensor: SensorSpec = Field(default_factory=SensorSpec)
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)  # type: ignore[valid-type]
    planner: PlannerSpec = Field(default_factory=PlannerSpec)  # type: ignore[valid-type]
    stop: StopSpec = Field(default_factory=StopSpec)
    vehicles: list[FleetVehicle] | None = Field(
        None,
        min_length=1,
        max_length=MAX_VEHICLES,
        description=f"a fleet of 1 to {MAX_VEHICLES} vehicles (null: one vehicle)",
    )
    deconfliction: DeconflictionSpec | None = Field(  # type: ignore[valid-type]
        None, description="fleet missions only (null: layers, 5 m / 5 m)"
    )
    fleet: FleetSpec | None = Field(
        None, description="fleet missions only: the strategy (null: partition)"
    )
    metrics: MetricsSpec = Field(default_factory=MetricsSpec)

    @model_validator(mode="after")
    def _fleet_fields(self) -> MissionCreate:
        if self.vehicles is None:
            for name in ("deconfliction", "fleet"):
                if getattr(self, name) is not None:
                    raise ValueError(f"{name} needs vehicles (a fleet mission)")
        elif (
            self.metrics.learned_intruder
            and self.fleet is not None
            and self.fleet.strategy == "shared"
        ):  # service/intruder.py: one vehicle's flights do not reproduce a shared map
            raise ValueError(
                "metrics.learned_intruder needs the partition strategy: the shared "
                "strategy's vehicles read one coverage map, which the intruder's "
                "training flights of one vehicle do not reproduce"
            )
        return self


MissionStatus = Literal["running", "completed", "cancelled", "failed"]


class VehicleProgress(BaseModel):
    vehicle: int
    samples: int = Field(description="this vehicle's waypoints so far (next seq of its stream)")
    coverage: float = Field(description="covered fraction of this vehicle's part (current lap)")
    times_to_target_s: dict[str, float] = Field(
        description="coverage target of its part -> mission time it was reached (first lap)"
    )
    altitude_m: float = Field(description="the altitude it flies (its layer)")
    part_area_m2: float = Field(description="area of the part it flies")
    start_ne: tuple[float, float] = Field(description="[north_m, east_m] of its start")


class Progress(BaseModel):
    samples: int = Field(description="waypoints generated so far (next seq)")
    t_s: float = Field(description="mission time of the last generated waypoint")
    coverage: float = Field(description="covered fraction of free cells (current lap)")
    times_to_target_s: dict[str, float] = Field(
        description="coverage target (as a string, e.g. '0.5') -> mission time it was "
        "reached (first lap)"
    )
    laps: int = Field(0, description="patrol laps completed (coverage re-armed each time)")
    vehicles: list[VehicleProgress] | None = Field(
        None, description="fleet missions: each vehicle's progress on its own part"
    )


class MissionLinks(BaseModel):
    self: str
    waypoints: str
    ws: str
    artifacts: dict[str, str]
    vehicles: list[dict[str, str]] | None = Field(
        None, description="fleet missions: each vehicle's waypoints / ws / mission.plan"
    )


class MissionOut(BaseModel):
    id: str
    name: str | None
    status: MissionStatus
    created_at: str
    updated_at: str
    endless: bool
    seed: int
    progress: Progress
    total_samples: int | None = Field(
        description="number of waypoints of the whole plan once it ended"
    )
    error: str | None = None
    request: dict[str, Any]
    links: MissionLinks


class MissionList(BaseModel):
    items: list[MissionOut]
    total: int
    limit: int
    offset: int


class Waypoint(BaseModel):
    """One streamed setpoint. ``lat``/``lon``/``alt_m`` are present when an origin is known."""

    seq: int
    t_s: float
    north_m: float
    east_m: float
    down_m: float
    lat: float | None = None
    lon: float | None = None
    alt_m: float | None = None


class ErrorItem(BaseModel):
    loc: list[str | int]
    msg: str
    type: str


class ErrorOut(BaseModel):
    detail: list[ErrorItem] | str


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    missions_running: int
    open_streams: int
