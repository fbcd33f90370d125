"""Request and response models of the mission API (pydantic v2).

Units are in the field names. Geometry: ``rectangle`` is in local NED metres,
``geo_rectangle`` in WGS84 degrees, ``polygon`` is GeoJSON whose coordinates are in the
request's ``frame`` (``ned``: x = east_m, y = north_m; ``wgs84``: lon, lat). WGS84 input
needs an ``origin`` and is converted to local NED once, at creation (pymap3d).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Fraction = Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)]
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


class SensorSpec(BaseModel):
    model_config = _strict
    range_m: Annotated[float, Field(gt=0, le=10_000, allow_inf_nan=False)] = 1.0
    model: Literal["thesis", "footprint"] = "thesis"
    cell_m: Annotated[float, Field(gt=0, le=10_000, allow_inf_nan=False)] | None = None


class VehicleSpec(BaseModel):
    """The vehicle. Missions fly the multicopter model unless they ask for the thesis'
    unicycle: every waypoint then carries velocity and acceleration (docs/flight.md)."""

    model_config = _strict
    speed_mps: Annotated[float, Field(gt=0, le=200, allow_inf_nan=False)] = 1.0
    altitude_m: Annotated[float, Field(ge=-1000, le=10_000, allow_inf_nan=False)] = 10.0
    model: Literal["unicycle", "multicopter"] = Field(
        "multicopter", description="multicopter (default: trackable) or the thesis' unicycle"
    )
    max_accel_mps2: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)] = Field(
        3.0, description="horizontal acceleration limit (PX4 MPC_ACC_HOR, 3 m/s^2)"
    )
    max_jerk_mps3: Annotated[float, Field(gt=0, le=1000, allow_inf_nan=False)] | None = Field(
        4.0, description="jerk limit in the braking distance (PX4 MPC_JERK_AUTO); null: none"
    )
    max_speed_mps: Annotated[float, Field(gt=0, le=200, allow_inf_nan=False)] | None = Field(
        None, description="the vehicle's top speed (e.g. MPC_XY_VEL_MAX); speed_mps <= it"
    )


class PlannerSpec(BaseModel):
    """Planner options, passed through to ``uavchaos.planning.planner.PlannerConfig``."""

    model_config = _strict
    system: Annotated[str, Field(min_length=1, max_length=64)] = "arnold"
    index: Annotated[int, Field(ge=0, le=1000)] = 3
    params: dict[Annotated[str, Field(max_length=32)], Finite] | None = Field(None, max_length=32)
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] | None = Field(
        None, description="None: the service draws one and stores it (determinism)"
    )
    dt_s: Annotated[float, Field(gt=0, le=10, allow_inf_nan=False)] = 0.1
    eps: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] | None = None
    block_steps: Annotated[int, Field(ge=2, le=100_000)] = 1001
    boundary_offset_m: Annotated[float, Field(ge=0, le=1000, allow_inf_nan=False)] = 0.5
    obstacle_clearance_m: Annotated[float, Field(ge=0, le=1000, allow_inf_nan=False)] = 0.5
    transit: Annotated[str, Field(max_length=64)] | None = None
    techniques: list[Annotated[str, Field(max_length=64)]] = Field(
        default_factory=list, max_length=16
    )
    c: Annotated[float, Field(ge=-1000, le=1000, allow_inf_nan=False)] = 0.65
    f: Annotated[float, Field(ge=-1000, le=1000, allow_inf_nan=False)] = 1.0
    hit_threshold: Annotated[int, Field(ge=1, le=1_000_000)] | None = None
    ic_spread: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)] | None = None
    h_min_s: Annotated[float, Field(gt=0, le=10, allow_inf_nan=False)] | None = None
    map_sign: Literal[-1, 1] = 1
    regular_policy: Literal["redraw", "keep", "error"] | None = None
    extra: (
        dict[
            Annotated[str, Field(max_length=64)],
            Annotated[str, Field(max_length=64)] | bool | int | Finite,
        ]
        | None
    ) = Field(None, max_length=32, description="technique options, e.g. zone_policy")
    zones: tuple[Annotated[int, Field(ge=1, le=256)], Annotated[int, Field(ge=1, le=256)]] = (
        4,
        4,
    )


class StopSpec(BaseModel):
    """Coverage target and/or duration, or an endless patrol (coverage re-armed)."""

    model_config = _strict
    target_coverage: Fraction | None = 0.9
    max_time_s: Annotated[float, Field(gt=0, le=1.0e9, allow_inf_nan=False)] | None = None
    patrol: bool = False
    rearm_coverage: Fraction = 0.9
    targets: list[Fraction] = Field(
        default_factory=lambda: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9], max_length=100
    )


class MissionCreate(BaseModel):
    """A mission request: where to survey, with what, how to plan and when to stop."""

    model_config = _strict
    name: Annotated[str, Field(max_length=200)] | None = None
    frame: Literal["ned", "wgs84"] = "ned"
    origin: Origin | None = None
    area: AreaSpec
    obstacles: list[ObstacleSpec] = Field(default_factory=list, max_length=200)
    start: StartPoint | None = None
    sensor: SensorSpec = Field(default_factory=SensorSpec)
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    planner: PlannerSpec = Field(default_factory=PlannerSpec)
    stop: StopSpec = Field(default_factory=StopSpec)


MissionStatus = Literal["running", "completed", "cancelled", "failed"]


class Progress(BaseModel):
    samples: int = Field(description="waypoints generated so far (next seq)")
    t_s: float = Field(description="mission time of the last generated waypoint")
    coverage: float = Field(description="covered fraction of free cells (current lap)")
    times_to_target_s: dict[str, float] = Field(
        description="coverage target (as a string, e.g. '0.5') -> mission time it was "
        "reached (first lap)"
    )
    laps: int = Field(0, description="patrol laps completed (coverage re-armed each time)")


class MissionLinks(BaseModel):
    self: str
    waypoints: str
    ws: str
    artifacts: dict[str, str]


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
