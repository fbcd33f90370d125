"""Turn a :class:`~service.schemas.MissionCreate` into library value types.

Everything here raises :class:`~uavchaos.errors.InvalidInputError` naming the request
field (``area``, ``obstacles[2]``, ``start``, ``planner.system`` ...) so the API can answer
422. WGS84 input is converted to local NED once, here, with pymap3d (via
:class:`uavchaos.planning.geodesy.Origin`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel
from shapely.geometry import Polygon, box

from service.schemas import (
    GeoRectangleArea,
    MissionCreate,
    PolygonArea,
    PresetArea,
    RectangleArea,
    StartPoint,
)
from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import (
    Environment,
    area_polygon,
    check_local_frame,
    default_start,
    get_preset,
    polygons_from_geojson,
    validate_polygon,
)
from uavchaos.planning.fleet import (
    Deconfliction,
    VehicleSpec,
    fleet_starts_ne,
)
from uavchaos.planning.fleet.specs import vehicle_specs
from uavchaos.planning.geodesy import Origin
from uavchaos.planning.options import (
    FleetOptions,
    PlannerOptions,
    SensorOptions,
    StopOptions,
    VehicleOptions,
    validate,
)
from uavchaos.planning.planner import PlannerConfig
from uavchaos.planning.types import Sensor, StopCondition, Vehicle

#: Top-level request fields; library errors naming one of them are passed on unchanged.
_REQUEST_FIELDS = (
    "name",
    "frame",
    "origin",
    "area",
    "obstacles",
    "start",
    "sensor",
    "vehicle",
    "planner",
    "stop",
    "vehicles",
    "deconfliction",
    "fleet",
)


@dataclass(frozen=True)
class FleetInputs:
    """A fleet mission's vehicles (validated specs, starts resolved) and policy.
    ``start_fields[k]`` names vehicle k's start in the request (for error messages;
    None: a start the service spread along the boundary)."""

    specs: tuple[VehicleSpec, ...]
    deconfliction: Deconfliction
    options: FleetOptions
    start_fields: tuple[str | None, ...]

    @property
    def size(self) -> int:
        return len(self.specs)


@dataclass(frozen=True)
class MissionInputs:
    """Everything :func:`uavchaos.planning.planner.make_planner` needs, plus the origin;
    ``fleet`` for a fleet mission (the FleetPlanner's vehicles and deconfliction)."""

    env: Environment
    vehicle: Vehicle
    sensor: Sensor
    config: PlannerConfig
    stop: StopCondition
    origin: Origin | None
    fleet: FleetInputs | None = None

    @property
    def grid_cells(self) -> int:
        """Cells of the finest coverage grid over the area's bounds (fleet: the finest
        of the vehicles' sensors)."""
        minx, miny, maxx, maxy = self.env.area.bounds
        cell = self.sensor.cell_size_m
        if self.fleet is not None:
            cell = min([cell, *(s.sensor.cell_size_m for s in self.fleet.specs)])
        nx = max(math.ceil((maxx - minx) / cell - 1e-9), 1)
        ny = max(math.ceil((maxy - miny) / cell - 1e-9), 1)
        return int(nx * ny)


def _lonlat_to_en(origin: Origin, field: str) -> Callable[[Any], list[float]]:
    def conv(pt: Any) -> list[float]:
        if not isinstance(pt, list | tuple) or len(pt) < 2:
            raise InvalidInputError(field, "every position must be [lon, lat]")
        lon, lat = pt[0], pt[1]
        for name, v, lim in (("lon", lon, 180.0), ("lat", lat, 89.0)):
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise InvalidInputError(field, f"{name} must be a number")
            if not (math.isfinite(v) and -lim <= v <= lim):
                raise InvalidInputError(field, f"{name} must be finite and within ±{lim:g}")
        n, e, _ = origin.to_ned(float(lat), float(lon))
        return [float(e), float(n)]

    return conv


def _map_positions(coords: Any, conv: Callable[[Any], list[float]], depth: int, field: str) -> Any:
    if depth == 0:
        return conv(coords)
    if not isinstance(coords, list):
        raise InvalidInputError(field, "malformed GeoJSON coordinates")
    return [_map_positions(c, conv, depth - 1, field) for c in coords]


def geojson_to_local(obj: Any, origin: Origin, field: str, _level: int = 0) -> Any:
    """A copy of a GeoJSON Polygon/MultiPolygon/Feature/FeatureCollection with every
    (lon, lat) position replaced by local (east_m, north_m)."""
    if _level > 4:
        raise InvalidInputError(field, "GeoJSON nested too deeply")
    if not isinstance(obj, dict):
        raise InvalidInputError(field, "must be a GeoJSON object")
    kind = obj.get("type")
    conv = _lonlat_to_en(origin, field)
    if kind == "FeatureCollection":
        feats = obj.get("features")
        if not isinstance(feats, list):
            raise InvalidInputError(field, "FeatureCollection needs a 'features' list")
        return {
            "type": kind,
            "features": [
                geojson_to_local(f, origin, f"{field}.features[{i}]", _level + 1)
                for i, f in enumerate(feats)
            ],
        }
    if kind == "Feature":
        return {
            "type": kind,
            "geometry": geojson_to_local(
                obj.get("geometry"), origin, f"{field}.geometry", _level + 1
            ),
        }
    depth = {"Polygon": 2, "MultiPolygon": 3}.get(kind)  # type: ignore[arg-type]
    if depth is None:
        raise InvalidInputError(
            field, f"geometry type must be Polygon or MultiPolygon, got {kind!r}"
        )
    return {"type": kind, "coordinates": _map_positions(obj.get("coordinates"), conv, depth, field)}


def _spec_polygons(
    spec: Any, req: MissionCreate, origin: Origin | None, field: str
) -> list[Polygon]:
    if isinstance(spec, RectangleArea):
        poly = box(
            spec.east_min_m,
            spec.north_min_m,
            spec.east_min_m + spec.width_east_m,
            spec.north_min_m + spec.height_north_m,
        )
        return [validate_polygon(poly, field)]
    if isinstance(spec, GeoRectangleArea):
        if origin is None:
            raise InvalidInputError("origin", "a geo_rectangle needs an origin")
        if spec.lon_max <= spec.lon_min or spec.lat_max <= spec.lat_min:
            raise InvalidInputError(field, "needs lon_min < lon_max and lat_min < lat_max")
        ring = [
            [spec.lon_min, spec.lat_min],
            [spec.lon_max, spec.lat_min],
            [spec.lon_max, spec.lat_max],
            [spec.lon_min, spec.lat_max],
            [spec.lon_min, spec.lat_min],
        ]
        gj = geojson_to_local({"type": "Polygon", "coordinates": [ring]}, origin, field)
        return polygons_from_geojson(gj, field)
    if isinstance(spec, PolygonArea):
        gj: Any = spec.geojson
        if req.frame == "wgs84":
            if origin is None:
                raise InvalidInputError("origin", "frame 'wgs84' needs an origin")
            gj = geojson_to_local(gj, origin, field)
            try:
                return polygons_from_geojson(gj, field)
            except InvalidInputError as exc:
                if "spans more than" not in exc.reason:
                    raise
                raise InvalidInputError(  # most often local metres sent as wgs84
                    exc.field,
                    f"{exc.reason} (frame 'wgs84' reads [lon, lat] degrees: local metres "
                    "need frame 'ned')",
                ) from None
        return polygons_from_geojson(gj, field)
    raise InvalidInputError(field, f"unsupported geometry kind {type(spec).__name__}")


def _planner_config(req: MissionCreate, seed: int) -> PlannerConfig:
    """The request's planner options (the same fields as PlannerConfig: both are
    declared by ``PlannerOptions``) with the resolved seed."""
    spec = req.planner
    values: dict[str, Any] = {name: getattr(spec, name) for name in PlannerOptions.model_fields}
    values["seed"] = seed
    try:
        return PlannerConfig(**values)
    except InvalidInputError as exc:
        field = exc.field
        if not field.startswith("planner."):
            field = f"planner.{field}"
        raise InvalidInputError(field, exc.reason) from None


def _fields(spec: BaseModel, model: type[BaseModel]) -> dict[str, Any]:
    return {name: getattr(spec, name) for name in model.model_fields}


def _index_obstacle_error(exc: InvalidInputError, offset: int) -> InvalidInputError:
    """Environment names obstacles by their index in the combined list; map it back."""
    f = exc.field
    if offset and f.startswith("obstacles["):
        try:
            i = int(f[len("obstacles[") : f.index("]")])
        except ValueError:
            return exc
        name = f"area (preset obstacle {i})" if i < offset else f"obstacles[{i - offset}]"
        return InvalidInputError(name, exc.reason)
    return exc


def build_inputs(req: MissionCreate, seed: int) -> MissionInputs:
    """Validate a request against the library and build its value types."""
    origin: Origin | None = None
    if req.origin is not None:
        origin = Origin(req.origin.lat_deg, req.origin.lon_deg, req.origin.alt_m)
    elif req.frame == "wgs84":
        raise InvalidInputError("origin", "frame 'wgs84' needs an origin")

    extra: list[Polygon] = []
    for i, spec in enumerate(req.obstacles):
        extra.extend(_spec_polygons(spec, req, origin, f"obstacles[{i}]"))

    start = None if req.start is None else _start_point(req.start, origin, "start")

    offset = 0
    if isinstance(req.area, PresetArea):
        try:
            base = get_preset(req.area.name)
        except InvalidInputError as exc:
            raise InvalidInputError("area.name", exc.reason) from None
        offset = len(base.obstacles)
        area_poly, obstacles = base.area, [*base.obstacles, *extra]
        if start is None:
            start = base.start_ne
        name = base.name
    else:
        area_poly = area_polygon(_spec_polygons(req.area, req, origin, "area"), "area")
        if isinstance(req.area, PolygonArea) and req.frame == "ned":
            check_local_frame(area_poly, "area")
        obstacles, name = extra, req.name or "custom"
        if start is None:
            try:
                start = default_start(area_poly, obstacles)
            except InvalidInputError:
                raise
            except Exception:  # shapely: empty free space
                raise InvalidInputError(
                    "obstacles", "obstacles cover the whole area: no free space"
                ) from None
    try:
        env = Environment(area_poly, tuple(obstacles), start, name=name)
    except InvalidInputError as exc:
        raise _index_obstacle_error(exc, offset) from None

    vehicle = Vehicle(**_fields(req.vehicle, VehicleOptions))
    sensor = Sensor(**_fields(req.sensor, SensorOptions))
    stop = StopCondition(**_fields(req.stop, StopOptions))
    config = _planner_config(req, seed)
    fleet = (
        None if req.vehicles is None else _fleet_inputs(req, env, vehicle, sensor, config, origin)
    )
    return MissionInputs(env, vehicle, sensor, config, stop, origin, fleet)


def _start_point(point: StartPoint, origin: Origin | None, field: str) -> tuple[float, float]:
    """(north_m, east_m) of a request start point."""
    if point.north_m is not None and point.east_m is not None:
        return (point.north_m, point.east_m)
    if origin is None:
        raise InvalidInputError(field, "a lon/lat start needs an origin")
    n, e, _ = origin.to_ned(float(point.lat or 0.0), float(point.lon or 0.0))
    return (float(n), float(e))


def _fleet_inputs(
    req: MissionCreate,
    env: Environment,
    vehicle: Vehicle,
    sensor: Sensor,
    config: PlannerConfig,
    origin: Origin | None,
) -> FleetInputs:
    """The fleet of a request, with ``uavchaos plan --fleet``'s semantics (unset keys from
    the mission's ``vehicle`` / ``sensor``; vehicle 0 without a start at the mission's
    start, the others spread along the inset boundary). Errors name
    ``vehicles[k].<key>``."""
    assert req.vehicles is not None
    items: list[dict[str, Any]] = []
    fields: list[str | None] = []
    for k, v in enumerate(req.vehicles):
        item = v.given()
        if v.start_ne is not None:
            item["start_ne"] = list(v.start_ne)
            fields.append(f"vehicles[{k}].start_ne")
        elif v.start is not None:
            item["start_ne"] = list(_start_point(v.start, origin, f"vehicles[{k}].start"))
            fields.append(f"vehicles[{k}].start")
        else:
            at_start = k == 0 and req.start is not None  # the mission's start
            fields.append("start" if at_start else None)
        items.append(item)
    dc = req.deconfliction
    deconfliction = (
        Deconfliction()
        if dc is None
        else Deconfliction(dc.policy, dc.separation_m, dc.vertical_separation_m)
    )
    starts = None
    if not all("start_ne" in i for i in items):
        # the CLI's rule (uavchaos/cli/plan.py build_fleet, fleet_starts_ne)
        starts = fleet_starts_ne(env, len(items), config, [sensor], deconfliction.separation_m)
    specs = vehicle_specs(items, vehicle, sensor, starts)
    options = validate(FleetOptions, _fields(req.fleet, FleetOptions) if req.fleet else {})
    return FleetInputs(tuple(specs), deconfliction, options, tuple(fields))


def target_key(target: float) -> str:
    """The JSON key of a coverage target (``0.5`` -> ``"0.5"``)."""
    return f"{float(target):g}"


def times_dict(times: dict[float, float]) -> dict[str, float]:
    return {target_key(k): float(v) for k, v in sorted(times.items())}
