"""Plan exporters: GeoJSON, CSV and QGroundControl ``.plan`` (pure: values in, text out).

* :func:`plan_geojson` - a FeatureCollection with the area, the obstacles and the path.
  With an origin the coordinates are WGS84 ``[lon, lat]`` (RFC 7946); without one they are
  local ``[east_m, north_m]`` and the collection says so in ``properties.frame``.
* :func:`waypoints_csv` - one row per sample: ``seq,t_s,north_m,east_m,down_m`` plus
  ``lat,lon,alt_m`` with an origin.
* :func:`decimate` - indices of a geofence-safe subset of the path (Douglas-Peucker via
  shapely, refined wherever a straight leg between kept samples would leave the area or
  touch an obstacle), capped at ``max_points``.
* :func:`qgc_plan` - a QGroundControl Plan file (``fileType: "Plan"``, version 1, mission
  version 2): a takeoff item, then ``MAV_CMD_NAV_WAYPOINT`` items in
  ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` at the decimated samples; the area as an inclusion
  and each obstacle as an exclusion geofence polygon. Needs an origin (lat/lon).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from uavchaos.planning.environment import Environment
from uavchaos.planning.geodesy import Origin

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_TAKEOFF = 22
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_QUADROTOR = 2


def _poly_coords(poly: Polygon, origin: Origin | None) -> list[list[list[float]]]:
    rings = [poly.exterior, *poly.interiors]
    out = []
    for ring in rings:
        xy = np.asarray(ring.coords)
        out.append(_to_positions(xy[:, 1], xy[:, 0], origin))
    return out


def _to_positions(
    north_m: np.ndarray, east_m: np.ndarray, origin: Origin | None
) -> list[list[float]]:
    if origin is None:
        return np.column_stack([east_m, north_m]).tolist()
    lat, lon, _ = origin.to_geodetic(north_m, east_m, np.zeros_like(north_m))
    return np.column_stack([np.atleast_1d(lon), np.atleast_1d(lat)]).tolist()


def plan_geojson(
    env: Environment,
    north_m: np.ndarray,
    east_m: np.ndarray,
    origin: Origin | None = None,
    properties: Mapping[str, Any] | None = None,
    max_path_points: int = 100_000,
) -> dict[str, Any]:
    """Area, obstacles and path as a GeoJSON FeatureCollection (see module docstring).

    The path is thinned to at most ``max_path_points`` by keeping every k-th sample (and
    the last one); the CSV has every sample.
    """
    north_m, east_m = np.asarray(north_m, float), np.asarray(east_m, float)
    n = north_m.shape[0]
    idx = np.arange(n)
    if n > max_path_points:
        idx = np.unique(np.r_[np.arange(0, n, math.ceil(n / max_path_points)), n - 1])
    feats: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "properties": {"role": "area", "name": env.name},
            "geometry": {"type": "Polygon", "coordinates": _poly_coords(env.area, origin)},
        },
    ]
    for i, obs in enumerate(env.obstacles):
        feats.append(
            {
                "type": "Feature",
                "properties": {"role": "obstacle", "index": i},
                "geometry": {"type": "Polygon", "coordinates": _poly_coords(obs, origin)},
            }
        )
    if n:
        feats.append(
            {
                "type": "Feature",
                "properties": {"role": "path", "samples": int(n), "points": int(idx.size)},
                "geometry": {
                    "type": "LineString" if idx.size > 1 else "Point",
                    "coordinates": _to_positions(north_m[idx], east_m[idx], origin)
                    if idx.size > 1
                    else _to_positions(north_m[idx], east_m[idx], origin)[0],
                },
            }
        )
    props: dict[str, Any] = {
        "frame": "wgs84" if origin is not None else "local_ned_m",
        "axes": "[lon, lat]" if origin is not None else "[east_m, north_m]",
    }
    if origin is not None:
        props["origin"] = {
            "lat_deg": origin.lat_deg,
            "lon_deg": origin.lon_deg,
            "alt_m": origin.alt_m,
        }
    props.update(properties or {})
    return {"type": "FeatureCollection", "properties": props, "features": feats}


def iter_waypoints_csv(
    t_s: np.ndarray,
    north_m: np.ndarray,
    east_m: np.ndarray,
    down_m: np.ndarray,
    origin: Origin | None = None,
    chunk_rows: int = 20_000,
) -> Iterator[str]:
    """:func:`waypoints_csv` in chunks of ``chunk_rows`` rows (for streaming big plans)."""
    cols = [np.asarray(c, float) for c in (t_s, north_m, east_m, down_m)]
    header = ["seq", "t_s", "north_m", "east_m", "down_m"]
    if origin is not None:
        lat, lon, alt = origin.to_geodetic(cols[1], cols[2], cols[3])
        cols += [np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)]
        header += ["lat", "lon", "alt_m"]
    yield ",".join(header) + "\n"
    n = cols[0].shape[0]
    for start in range(0, n, chunk_rows):
        lists = [c[start : start + chunk_rows].tolist() for c in cols]
        yield "".join(
            f"{start + i}," + ",".join(map(repr, row)) + "\n"
            for i, row in enumerate(zip(*lists, strict=True))
        )


def waypoints_csv(
    t_s: np.ndarray,
    north_m: np.ndarray,
    east_m: np.ndarray,
    down_m: np.ndarray,
    origin: Origin | None = None,
) -> str:
    """Every sample as CSV (floats written losslessly with ``repr``)."""
    return "".join(iter_waypoints_csv(t_s, north_m, east_m, down_m, origin))


def _leg_ok(env: Environment, a: tuple[float, float], b: tuple[float, float]) -> bool:
    seg = LineString([(a[1], a[0]), (b[1], b[0])]) if a != b else None
    if seg is None:
        return env.contains(a[0], a[1])
    if not env.area.covers(seg):
        return False
    return not any(obs.intersects(seg) for obs in env.obstacles)


def decimate(
    env: Environment,
    north_m: np.ndarray,
    east_m: np.ndarray,
    tolerance_m: float,
    max_points: int = 500,
    max_rounds: int = 40,
) -> np.ndarray:
    """Indices (increasing, first and last included) of a decimated, geofence-safe path.

    Douglas-Peucker with ``tolerance_m`` (doubled until at most ``max_points`` remain),
    then every leg that would leave the area or touch an obstacle gets the original
    sample halfway between its ends inserted, until every leg is safe (bounded rounds).
    """
    north_m, east_m = np.asarray(north_m, float), np.asarray(east_m, float)
    n = north_m.shape[0]
    if n <= 2:
        return np.arange(n)
    xy = np.column_stack([east_m, north_m])
    lookup = {(float(x), float(y)): i for i, (x, y) in enumerate(xy.tolist())}
    tol = max(float(tolerance_m), 1e-6)
    idx = np.arange(n)
    for _ in range(60):
        simple = shapely.simplify(LineString(xy), tol, preserve_topology=False)
        pts = shapely.get_coordinates(simple).tolist()
        cand = sorted(
            {lookup[(float(x), float(y))] for x, y in pts if (float(x), float(y)) in lookup}
            | {0, n - 1}
        )
        idx = np.asarray(cand)
        if idx.size <= max_points:
            break
        tol *= 2.0
    if idx.size > max_points:
        idx = np.unique(np.linspace(0, n - 1, max_points).round().astype(int))
    keep = idx.tolist()
    for _ in range(max_rounds):
        out = [keep[0]]
        changed = False
        for a, b in zip(keep[:-1], keep[1:], strict=True):
            if b - a > 1 and not _leg_ok(env, (north_m[a], east_m[a]), (north_m[b], east_m[b])):
                out.append((a + b) // 2)
                changed = True
            out.append(b)
        keep = out
        if not changed:
            break
    return np.asarray(keep)


def qgc_plan(
    env: Environment,
    north_m: np.ndarray,
    east_m: np.ndarray,
    altitude_m: float,
    origin: Origin,
    cruise_speed_mps: float = 5.0,
    firmware_type: int = MAV_AUTOPILOT_PX4,
    vehicle_type: int = MAV_TYPE_QUADROTOR,
) -> dict[str, Any]:
    """A QGroundControl Plan (JSON) flying the given (already decimated) samples."""
    lat, lon, _ = origin.to_geodetic(
        np.asarray(north_m, float), np.asarray(east_m, float), np.zeros(len(north_m))
    )
    lat, lon = np.atleast_1d(lat).tolist(), np.atleast_1d(lon).tolist()
    alt = float(altitude_m)

    def item(seq: int, command: int, params: Sequence[float | None]) -> dict[str, Any]:
        return {
            "AMSLAltAboveTerrain": None,
            "Altitude": alt,
            "AltitudeMode": 1,
            "autoContinue": True,
            "command": command,
            "doJumpId": seq,
            "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
            "params": list(params),
            "type": "SimpleItem",
        }

    items = [item(1, MAV_CMD_NAV_TAKEOFF, [0, 0, 0, None, lat[0], lon[0], alt])]
    for k, (la, lo) in enumerate(zip(lat, lon, strict=True)):
        items.append(item(k + 2, MAV_CMD_NAV_WAYPOINT, [0, 0, 0, None, la, lo, alt]))

    def fence(poly: Polygon, inclusion: bool) -> dict[str, Any]:
        ring = np.asarray(poly.exterior.coords)[:-1]
        la, lo, _ = origin.to_geodetic(ring[:, 1], ring[:, 0], np.zeros(len(ring)))
        return {"inclusion": inclusion, "version": 1, "polygon": np.column_stack([la, lo]).tolist()}

    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "uavchaos",
        "mission": {
            "version": 2,
            "firmwareType": firmware_type,
            "vehicleType": vehicle_type,
            "globalPlanAltitudeMode": 1,
            "cruiseSpeed": float(cruise_speed_mps),
            "hoverSpeed": float(cruise_speed_mps),
            "plannedHomePosition": [origin.lat_deg, origin.lon_deg, float(origin.alt_m)],
            "items": items,
        },
        "geoFence": {
            "version": 2,
            "circles": [],
            "polygons": [fence(env.area, True)] + [fence(o, False) for o in env.obstacles],
        },
        "rallyPoints": {"version": 2, "points": []},
    }
