"""The environment: a survey area, obstacles / no-fly zones and a start point.

Geometry lives in shapely polygons with ``x = east_m`` and ``y = north_m`` (GeoJSON
order), in local NED metres about a stated origin. Every constructor validates its input
and raises :class:`~uavchaos.errors.InvalidInputError` naming the field that is wrong.

The thesis' layouts are named presets (``50m-0obs`` ... ``200m-5obs``, see
:data:`PRESETS`): square areas of 50/100/200 m; 1 obstacle = a centre square of 0.4 L,
4 = corner squares of 0.2 L, 5 = both; the thesis' start points (X = east, Y = north).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import shapely
from shapely.geometry import MultiPolygon, Point, Polygon, box, shape
from shapely.ops import nearest_points, unary_union
from shapely.validation import explain_validity

from uavchaos.errors import InvalidInputError

#: Largest extent (metres) of an area we accept; beyond that local NED is not flat enough.
MAX_EXTENT_M = 50_000.0


def _finite_coords(poly: Polygon, field_name: str) -> None:
    coords = shapely.get_coordinates(poly)
    if coords.size == 0:
        raise InvalidInputError(field_name, "polygon has no coordinates")
    if not bool(shapely.is_valid(poly)) and not all(map(math.isfinite, coords.ravel())):
        raise InvalidInputError(field_name, "coordinates must be finite numbers (no NaN/inf)")
    for v in coords.ravel():
        if not math.isfinite(float(v)):
            raise InvalidInputError(field_name, "coordinates must be finite numbers (no NaN/inf)")


def validate_polygon(poly: Any, field_name: str) -> Polygon:
    """Check that ``poly`` is a simple, non-degenerate polygon with finite coordinates."""
    if not isinstance(poly, Polygon):
        raise InvalidInputError(field_name, f"must be a Polygon, got {type(poly).__name__}")
    _finite_coords(poly, field_name)
    if poly.is_empty:
        raise InvalidInputError(field_name, "polygon is empty")
    if not poly.is_valid:
        raise InvalidInputError(field_name, f"invalid polygon: {explain_validity(poly)}")
    if poly.area <= 0.0:
        raise InvalidInputError(field_name, "polygon has zero area")
    minx, miny, maxx, maxy = poly.bounds
    if max(maxx - minx, maxy - miny) > MAX_EXTENT_M:
        raise InvalidInputError(
            field_name, f"polygon spans more than {MAX_EXTENT_M:.0f} m; split the area"
        )
    return shapely.normalize(poly)


@dataclass(frozen=True)
class Environment:
    """A validated survey area with obstacles and a start point (local metres)."""

    area: Polygon
    obstacles: tuple[Polygon, ...] = ()
    start_ne: tuple[float, float] = (0.0, 0.0)
    name: str = "custom"
    _free: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        area = validate_polygon(self.area, "area")
        obstacles = tuple(
            validate_polygon(o, f"obstacles[{i}]") for i, o in enumerate(self.obstacles)
        )
        object.__setattr__(self, "area", area)
        object.__setattr__(self, "obstacles", obstacles)
        try:
            north, east = (float(self.start_ne[0]), float(self.start_ne[1]))
        except (TypeError, ValueError, IndexError):
            raise InvalidInputError("start", "must be two numbers (north_m, east_m)") from None
        if not (math.isfinite(north) and math.isfinite(east)):
            raise InvalidInputError("start", "coordinates must be finite numbers")
        object.__setattr__(self, "start_ne", (north, east))
        pt = Point(east, north)
        if not area.covers(pt):
            raise InvalidInputError(
                "start", f"start (north_m={north:g}, east_m={east:g}) is outside the area"
            )
        for i, obs in enumerate(obstacles):
            if obs.intersects(pt):
                raise InvalidInputError(
                    "start",
                    f"start (north_m={north:g}, east_m={east:g}) is inside obstacles[{i}]",
                )
        free = area.difference(unary_union(obstacles)) if obstacles else area
        if free.is_empty or free.area <= 1e-9 * area.area:
            raise InvalidInputError("obstacles", "obstacles cover the whole area: no free space")
        object.__setattr__(self, "_free", free)
        shapely.prepare(free)
        shapely.prepare(area)
        for o in obstacles:
            shapely.prepare(o)

    # -- queries -------------------------------------------------------------------
    @property
    def free_geometry(self) -> Polygon | MultiPolygon:
        """Area minus obstacles (raw, without safety margins)."""
        return self._free

    @property
    def free_area_m2(self) -> float:
        return float(self._free.area)

    @property
    def bounds_ne(self) -> tuple[float, float, float, float]:
        """(north_min, east_min, north_max, east_max) of the area."""
        minx, miny, maxx, maxy = self.area.bounds
        return (miny, minx, maxy, maxx)

    def contains(self, north_m: float, east_m: float) -> bool:
        """True when the point is inside the area (boundary included) and outside every
        obstacle (obstacle boundary excluded). This is the geofence of the safety invariant.
        """
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            return False
        return bool(shapely.intersects_xy(self.area, east_m, north_m)) and not any(
            bool(shapely.intersects_xy(o, east_m, north_m)) for o in self.obstacles
        )

    # -- constructors --------------------------------------------------------------
    @classmethod
    def rectangle(
        cls,
        width_east_m: float,
        height_north_m: float,
        obstacles: Iterable[Polygon] = (),
        start_ne: tuple[float, float] = (0.0, 0.0),
        name: str = "custom",
    ) -> Environment:
        for fname, v in (
            ("area.width_east_m", width_east_m),
            ("area.height_north_m", height_north_m),
        ):
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InvalidInputError(fname, f"must be a finite number > 0, got {v!r}")
        return cls(
            box(0.0, 0.0, float(width_east_m), float(height_north_m)),
            tuple(obstacles),
            start_ne,
            name,
        )

    @classmethod
    def from_geojson(
        cls,
        area: Mapping[str, Any],
        obstacles: Mapping[str, Any] | Sequence[Mapping[str, Any]] | None = None,
        start_ne: tuple[float, float] | None = None,
        name: str = "custom",
    ) -> Environment:
        """Build from GeoJSON in local metres (x = east_m, y = north_m).

        ``area`` is a Polygon, a Feature or a FeatureCollection holding one polygon (or
        several that join into one, :func:`area_polygon`); ``obstacles`` any of those (or
        a list of them) holding any number of polygons. Coordinates that look like WGS84
        lon/lat degrees are refused (:func:`check_local_frame`).
        Without ``start_ne`` the start is a point inside the free space near the
        area's south-west corner.
        """
        area_poly = area_polygon(polygons_from_geojson(area, "area"), "area")
        check_local_frame(area_poly, "area")
        obs: list[Polygon] = []
        if obstacles is not None:
            items = obstacles if isinstance(obstacles, Sequence) else [obstacles]
            for i, item in enumerate(items):
                obs.extend(polygons_from_geojson(item, f"obstacles[{i}]"))
        if start_ne is None:
            start_ne = default_start(area_poly, obs)
        return cls(area_poly, tuple(obs), start_ne, name)


def default_start(area: Polygon, obstacles: Sequence[Polygon]) -> tuple[float, float]:
    """A free point near the south-west corner of the area (used when no start is given)."""
    area = validate_polygon(area, "area")
    free = area.difference(unary_union(obstacles)) if obstacles else area
    if free.is_empty or free.area <= 1e-9 * area.area:
        raise InvalidInputError("obstacles", "obstacles cover the whole area: no free space")
    inner = free.buffer(-0.5)
    target = free if inner.is_empty else inner
    minx, miny, _, _ = area.bounds

    p = nearest_points(target, Point(minx, miny))[0]
    if not target.covers(p):
        p = target.representative_point()
    return (float(p.y), float(p.x))


def polygons_from_geojson(obj: Any, field_name: str) -> list[Polygon]:
    """Every polygon in a GeoJSON Polygon/MultiPolygon, Feature or FeatureCollection."""
    if not isinstance(obj, Mapping):
        raise InvalidInputError(field_name, "must be a GeoJSON object")
    kind = obj.get("type")
    if kind == "FeatureCollection":
        feats = obj.get("features")
        if not isinstance(feats, list):
            raise InvalidInputError(field_name, "FeatureCollection needs a 'features' list")
        out: list[Polygon] = []
        for i, f in enumerate(feats):
            out.extend(polygons_from_geojson(f, f"{field_name}.features[{i}]"))
        return out
    if kind == "Feature":
        geom = obj.get("geometry")
        if geom is None:
            raise InvalidInputError(field_name, "Feature has no geometry")
        return polygons_from_geojson(geom, f"{field_name}.geometry")
    if kind not in ("Polygon", "MultiPolygon"):
        raise InvalidInputError(
            field_name, f"geometry type must be Polygon or MultiPolygon, got {kind!r}"
        )
    _check_positions(obj.get("coordinates"), 2 if kind == "Polygon" else 3, field_name)
    try:
        geom = shape(obj)
    except Exception as exc:  # shapely raises several types for malformed coordinates
        raise InvalidInputError(field_name, f"malformed coordinates: {exc}") from None
    polys = list(geom.geoms) if isinstance(geom, MultiPolygon) else [geom]
    return [validate_polygon(p, field_name) for p in polys]


def _check_positions(coords: Any, depth: int, field_name: str) -> None:
    """GeoJSON nesting of ``coords`` (``depth`` list levels above the positions) and every
    position ``[x, y]`` (a third value, an altitude, is allowed and ignored) made of
    finite numbers: no strings, no booleans, no NaN/inf (RFC 7946, section 3.1.1)."""
    if hasattr(coords, "tolist") and not isinstance(coords, numbers.Real):
        coords = coords.tolist()  # a numpy array from a program, as shapely takes
    if coords is None or (isinstance(coords, list | tuple) and not coords):
        return  # validate_polygon says "no coordinates"
    if not isinstance(coords, list | tuple):
        raise InvalidInputError(
            field_name, f"malformed coordinates: expected a list, got {type(coords).__name__}"
        )
    if depth > 0:
        for c in coords:
            _check_positions(c, depth - 1, field_name)
        return
    if not 2 <= len(coords) <= 3:
        raise InvalidInputError(
            field_name, f"a position must be [x, y] (or [x, y, z]), got {coords!r:.60}"
        )
    for v in coords:
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise InvalidInputError(
                field_name, f"coordinates must be numbers, got {v!r:.30} in {coords!r:.60}"
            )
        if not math.isfinite(v):
            raise InvalidInputError(field_name, "coordinates must be finite numbers (no NaN/inf)")


def area_polygon(polys: Sequence[Polygon], field_name: str = "area") -> Polygon:
    """The one survey polygon of an area given as ``polys`` (the polygons of a GeoJSON
    Polygon, MultiPolygon, Feature or FeatureCollection).

    One polygon is used as it is. Several are joined (an area drawn in pieces that touch
    or overlap); if they do not join into one polygon the area has islands, which one
    vehicle cannot fly between without leaving the area: refused, naming the count."""
    if not polys:
        raise InvalidInputError(field_name, "holds no polygon")
    if len(polys) == 1:
        return polys[0]
    joined = unary_union(list(polys))
    if isinstance(joined, Polygon):
        return validate_polygon(joined, field_name)
    parts = len(joined.geoms) if hasattr(joined, "geoms") else len(polys)
    raise InvalidInputError(
        field_name,
        f"holds {parts} separate polygons (islands): a vehicle cannot fly between them "
        "without leaving the area; give one polygon (or pieces that touch), or plan each "
        "island as its own area",
    )


#: An area whose two extents are both below this (metres, or degrees if it is lon/lat)
#: and which lies further than :data:`_DEGREES_AWAY` times its size from the origin is
#: read as WGS84 degrees given where local metres are expected.
_DEGREES_EXTENT = 0.5
_DEGREES_AWAY = 10.0


def check_local_frame(poly: Polygon, field_name: str = "area") -> None:
    """Refuse an area in local metres that is really WGS84 lon/lat degrees.

    GeoJSON files (RFC 7946) usually hold lon/lat; read as metres such an area is a
    patch of a few millimetres to centimetres some 10-180 m from the origin. An area
    below 0.5 m x 0.5 m leaves no room for the planner's 0.5 m boundary offset anyway,
    so the check refuses nothing that could be flown with the defaults: every
    coordinate within lon/lat ranges (x in [-180, 180], y in [-90, 90]), both extents
    below 0.5 and the area further than 10 times its size from (0, 0)."""
    minx, miny, maxx, maxy = poly.bounds
    size = max(maxx - minx, maxy - miny)
    in_range = -180.0 <= minx <= maxx <= 180.0 and -90.0 <= miny <= maxy <= 90.0
    away = max(abs(minx), abs(maxx), abs(miny), abs(maxy))
    if in_range and size < _DEGREES_EXTENT and away > _DEGREES_AWAY * size:
        raise InvalidInputError(
            field_name,
            f"coordinates look like WGS84 lon/lat degrees (x {minx:g}..{maxx:g}, "
            f"y {miny:g}..{maxy:g}: {size:.3g} m across as metres), but this input is local "
            "metres (x = east_m, y = north_m); convert to local metres about an origin, or "
            'use the service\'s frame "wgs84" with an origin',
        )


# -- thesis presets ------------------------------------------------------------------
AREA_SIZES_M = (50, 100, 200)
OBSTACLE_COUNTS = (0, 1, 4, 5)


def thesis_obstacles(size_m: float, count: int) -> list[Polygon]:
    """The thesis' square obstacles, scaled with the area (50 m: 10 m corners, 20 m centre)."""
    if count not in OBSTACLE_COUNTS:
        raise InvalidInputError(
            "obstacles", f"thesis layouts have 0, 1, 4 or 5 obstacles, not {count}"
        )
    corner, centre = 0.2 * size_m, 0.4 * size_m
    corners = [
        box(0, 0, corner, corner),
        box(size_m - corner, 0, size_m, corner),
        box(0, size_m - corner, corner, size_m),
        box(size_m - corner, size_m - corner, size_m, size_m),
    ]
    mid = box(
        (size_m - centre) / 2, (size_m - centre) / 2, (size_m + centre) / 2, (size_m + centre) / 2
    )
    return {0: [], 1: [mid], 4: corners, 5: corners + [mid]}[count]


def thesis_start_ne(size_m: float, count: int) -> tuple[float, float]:
    """Thesis Ch. 3: (0, 0) with 0/1 obstacles; (X, Y) = (0.3 L, 0.1 L) with 4/5."""
    if count in (0, 1):
        return (0.0, 0.0)
    return (0.1 * size_m, 0.3 * size_m)  # (north = Y, east = X)


def make_preset(size_m: int, count: int) -> Environment:
    return Environment(
        box(0, 0, size_m, size_m),
        tuple(thesis_obstacles(size_m, count)),
        thesis_start_ne(size_m, count),
        name=f"{size_m}m-{count}obs",
    )


PRESETS: dict[str, tuple[int, int]] = {
    f"{s}m-{n}obs": (s, n) for s in AREA_SIZES_M for n in OBSTACLE_COUNTS
}


def get_preset(name: str) -> Environment:
    """A thesis layout by name, e.g. ``"50m-0obs"`` or ``"200m-5obs"``."""
    try:
        size_m, count = PRESETS[name]
    except KeyError:
        raise InvalidInputError(
            "preset", f"unknown preset {name!r}; known: {', '.join(PRESETS)}"
        ) from None
    return make_preset(size_m, count)
