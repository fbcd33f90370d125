"""``/v1/missions/{id}/artifacts/{name}``: coverage.png, plan.geojson, waypoints.csv, a
QGroundControl mission.plan and metrics.json (coverage, path and how predictable the
path is: heading Lyapunov exponent and the three observers' 30 s prediction errors;
for a patrol, idleness and intruder detection probability, docs/patrol.md).

Artifacts are built from the plan as generated so far (the whole plan once a finite
mission completed; for a patrol, the samples generated up to now), regenerated from the
stored seed, optionally cut at ``max_samples``.
"""

from __future__ import annotations

import functools
import io
import json
import logging
import threading
from collections import OrderedDict
from collections.abc import Awaitable, Callable, Iterator
from enum import StrEnum
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, HTTPException, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import StreamingResponse

from service.build import MissionInputs
from service.coverage import samples_grid
from service.db import ACTIVE
from service.deps import MissionRowDep, RegistryDep, SettingsDep
from service.errors import responses
from service.intruder import fleet_learned_intruder_section, learned_intruder_section
from service.routers.flights import latest_flight
from service.routers.waypoints import VehiclePath, check_vehicle
from service.runner import fleet_size
from uavchaos import artifacts as export
from uavchaos.errors import InvalidInputError
from uavchaos.planning.coverage import path_length_m
from uavchaos.planning.patrol import score_patrol
from uavchaos.plotting import GridGeometry, plot_coverage, track_colours

router = APIRouter(prefix="/v1/missions", tags=["artifacts"])
log = logging.getLogger("uavchaos.service")


class ArtifactName(StrEnum):
    coverage_png = "coverage.png"
    plan_geojson = "plan.geojson"
    waypoints_csv = "waypoints.csv"
    mission_plan = "mission.plan"
    metrics_json = "metrics.json"


MEDIA = {
    ArtifactName.coverage_png: "image/png",
    ArtifactName.plan_geojson: "application/geo+json",
    ArtifactName.waypoints_csv: "text/csv",
    ArtifactName.mission_plan: "application/json",
    ArtifactName.metrics_json: "application/json",
}

_cache: OrderedDict[tuple[str, int, str], bytes] = OrderedDict()
_cache_lock = threading.Lock()
_CACHE_SIZE = 16


def regenerate(make_planner: Callable[[], Any], upto: int) -> tuple[list[np.ndarray], Any]:
    """The first ``upto`` samples of the plan (columns t_s, north_m, east_m, down_m) and
    the coverage grid of exactly those samples (:func:`service.coverage.samples_grid`:
    never the planner's live grid, which runs ahead of them)."""
    cols, planner = regenerate_plan(make_planner, upto)
    return cols[:4], plan_grid(planner, cols)


def regenerate_plan(make_planner: Callable[[], Any], upto: int) -> tuple[list[np.ndarray], Any]:
    """As :func:`regenerate`, and the planner itself; the columns go on with ``coverage``
    (after each sample) and, for a fleet, ``vehicle`` (int), ``coverage`` (combined) and
    ``part_coverage`` (of the sample's vehicle's part). The planner's grids may hold
    more than these samples (a cut block's remainder, a multicopter's path horizon):
    :func:`plan_grid` is the samples' own."""
    planner = make_planner()
    names = ["t_s", "north_m", "east_m", "down_m"]
    if fleet_size(planner) is not None:
        names += ["vehicle", "coverage", "part_coverage"]
    else:
        names += ["coverage"]
    parts: list[list[np.ndarray]] = [[] for _ in names]
    count = 0
    for b in planner.blocks():
        take = min(len(b), upto - count)
        for k, name in enumerate(names):
            parts[k].append(np.asarray(getattr(b, name)[:take]))
        count += take
        if count >= upto:
            break
    cols = [np.concatenate(p) if p else np.empty(0) for p in parts]
    cols = [
        c.astype(np.int64 if name == "vehicle" else float)
        for c, name in zip(cols, names, strict=True)
    ]
    return cols, planner


def plan_grid(planner: Any, cols: list[np.ndarray]) -> Any:
    """The coverage grid of the samples in ``cols`` (:func:`regenerate_plan`'s)."""
    if fleet_size(planner) is not None:
        _, n, e, _, veh, cov, _ = cols
        return samples_grid(planner.grid, n, e, cov, veh)
    _, n, e, _, cov = cols
    return samples_grid(planner.grid, n, e, cov)


async def _guarded(job: Awaitable[Any]) -> Any:
    """Run an artifact job; a planner failure becomes a 409 naming it (never a 500)."""
    try:
        return await job
    except InvalidInputError as exc:
        raise HTTPException(409, detail=f"cannot build the artifact: {exc}") from None
    except Exception as exc:
        log.exception("artifact failed")
        raise HTTPException(
            409, detail=f"cannot build the artifact: {type(exc).__name__}: {exc}"
        ) from None


def build_artifact(
    name: ArtifactName,
    inputs: MissionInputs,
    make_planner: Callable[[], Any],
    upto: int,
    title: str,
    max_qgc_items: int,
    learned_intruder: Callable[..., dict[str, Any]] | None = None,
) -> bytes:
    """``learned_intruder``: metrics.json's section of that name from the plan's (t, n, e)
    (service/intruder.py), when the mission asked for it."""
    if inputs.fleet is not None:
        return build_fleet_artifact(
            name, inputs, make_planner, upto, title, max_qgc_items, None, learned_intruder
        )
    (t, n, e, d), grid = regenerate(make_planner, upto)
    env, origin = inputs.env, inputs.origin
    if name is ArtifactName.coverage_png:
        buf = io.BytesIO()
        plot_coverage(
            env, n, e, grid.covered, GridGeometry.of(grid), buf, free_mask=grid.free, title=title
        )
        return buf.getvalue()
    if name is ArtifactName.plan_geojson:
        props = {"samples": int(t.size), "duration_s": float(t[-1]) if t.size else 0.0}
        return json.dumps(export.plan_geojson(env, n, e, origin, props)).encode()
    if name is ArtifactName.waypoints_csv:
        return export.waypoints_csv(t, n, e, d, origin).encode()  # (the route streams it)
    if name is ArtifactName.metrics_json:
        metrics = plan_metrics(t, n, e, grid, inputs.vehicle.speed_mps)
        if inputs.stop.patrol:  # docs/patrol.md
            metrics["patrol"] = score_patrol(inputs.env, inputs.sensor, t, n, e).as_dict()
        if learned_intruder is not None:  # docs/unpredictability.md
            metrics["learned_intruder"] = learned_intruder(t, n, e)
        return json.dumps(metrics).encode()
    assert origin is not None
    idx = export.decimate(
        env, n, e, tolerance_m=inputs.sensor.range_m / 2.0, max_points=max_qgc_items
    )
    plan = export.qgc_plan(
        env,
        n[idx],
        e[idx],
        inputs.vehicle.altitude_m,
        origin,
        cruise_speed_mps=inputs.vehicle.speed_mps,
    )
    return json.dumps(plan, indent=2).encode()


# -- fleet missions (docs/fleet.md, "Service") --------------------------------------------
def build_fleet_artifact(
    name: ArtifactName,
    inputs: MissionInputs,
    make_planner: Callable[[], Any],
    upto: int,
    title: str,
    max_qgc_items: int,
    vehicle: int | None = None,
    learned_intruder: Callable[..., dict[str, Any]] | None = None,
) -> bytes:
    """A fleet mission's artifacts: every vehicle's track in its colour (coverage.png,
    plan.geojson), metrics combined and per vehicle; ``mission.plan`` is per vehicle
    (``vehicle``), a QGroundControl plan holding one vehicle's mission.
    ``learned_intruder``: metrics.json's section from ``(fp, t, n, e, veh)``."""
    cols, planner = regenerate_plan(make_planner, upto)
    t, n, e, d, veh, cov, part_cov = cols
    grid = plan_grid(planner, cols)
    fp = planner.fp
    env, origin = inputs.env, inputs.origin
    mine = [veh == k for k in range(fp.size)]
    if name is ArtifactName.coverage_png:
        buf = io.BytesIO()
        plot_coverage(
            env,
            np.empty(0),
            np.empty(0),
            grid.covered,
            GridGeometry.of(grid),
            buf,
            free_mask=grid.free,
            title=title,
            tracks=[(n[m], e[m]) for m in mine],
            parts=list(fp.parts),
        )
        return buf.getvalue()
    if name is ArtifactName.plan_geojson:
        return json.dumps(fleet_geojson(fp, t, n, e, veh, origin)).encode()
    if name is ArtifactName.metrics_json:
        metrics = fleet_metrics(fp, grid, t, n, e, veh, part_cov)
        if inputs.stop.patrol:  # docs/patrol.md
            sensors = [s.sensor for s in fp.vehicles]
            metrics["patrol"] = score_patrol(env, sensors, t, n, e, veh).as_dict()
        if learned_intruder is not None:  # docs/unpredictability.md
            metrics["learned_intruder"] = learned_intruder(fp, t, n, e, veh)
        return json.dumps(metrics).encode()
    if name is ArtifactName.waypoints_csv:
        return "".join(fleet_csv(t, n, e, d, veh, origin)).encode()
    assert origin is not None and vehicle is not None
    k, m = vehicle, mine[vehicle]
    part_env = fp.planners[k].env  # its part: the plan's geofence
    idx = export.decimate(
        part_env, n[m], e[m], tolerance_m=fp.vehicles[k].sensor.range_m / 2.0,
        max_points=max_qgc_items,
    )  # fmt: skip
    plan = export.qgc_plan(
        part_env,
        n[m][idx],
        e[m][idx],
        fp.vehicles_flown[k].altitude_m,
        origin,
        cruise_speed_mps=fp.vehicles_flown[k].speed_mps,
    )
    return json.dumps(plan, indent=2).encode()


def fleet_geojson(
    fp: Any, t: np.ndarray, n: np.ndarray, e: np.ndarray, veh: np.ndarray, origin: Any
) -> dict[str, Any]:
    """Area and obstacles, then per vehicle its part (``role: "part"``) and its path
    (``role: "path"``), with ``vehicle``, ``altitude_m`` and the simplestyle ``stroke`` /
    ``fill`` of its colour (the PNG's)."""
    colours = track_colours(fp.size)
    props = {"samples": int(t.size), "duration_s": float(t[-1]) if t.size else 0.0}
    out = export.plan_geojson(fp.env, np.empty(0), np.empty(0), origin, props)
    for k in range(fp.size):
        m = veh == k
        own = export.plan_geojson(fp.planners[k].env, n[m], e[m], origin)
        style = {"vehicle": k, "altitude_m": fp.vehicles_flown[k].altitude_m}
        for f in own["features"]:
            role = f["properties"]["role"]
            if role == "area":
                f["properties"] = {
                    "role": "part",
                    **style,
                    "fill": colours[k],
                    "stroke": colours[k],
                }
                f["properties"]["area_m2"] = float(fp.parts[k].area)
            elif role == "path":
                f["properties"].update(style, stroke=colours[k])
            else:
                continue
            out["features"].append(f)
    return out


def fleet_csv(
    t: np.ndarray, n: np.ndarray, e: np.ndarray, d: np.ndarray, veh: np.ndarray, origin: Any
) -> Iterator[str]:
    """:func:`uavchaos.artifacts.iter_waypoints_csv` with a ``vehicle`` column after
    ``seq`` (the mission stream's seq: samples in time order)."""
    vehicles = veh.tolist()
    pos = 0
    for i, chunk in enumerate(export.iter_waypoints_csv(t, n, e, d, origin)):
        if i == 0:
            yield chunk.replace("seq,", "seq,vehicle,", 1)
            continue
        rows = []
        for row in chunk.splitlines():
            seq, _, rest = row.partition(",")
            rows.append(f"{seq},{vehicles[pos]},{rest}\n")
            pos += 1
        yield "".join(rows)


def fleet_metrics(
    fp: Any,
    grid: Any,
    t: np.ndarray,
    n: np.ndarray,
    e: np.ndarray,
    veh: np.ndarray,
    part_cov: np.ndarray,
) -> dict[str, Any]:
    """:func:`plan_metrics` of each vehicle's track (coverage: of its own part), and the
    fleet's: combined coverage, total path length, the worst speed ratio, and the
    unpredictability of the most predictable vehicle (the smallest heading Lyapunov
    exponent and prediction errors: an observer picks the easiest vehicle to follow).
    Coverage is that of the samples (``grid``: :func:`plan_grid`, current lap), as the
    mission reports it; a vehicle's is its part's column after its last sample."""
    per = []
    for k in range(fp.size):
        m = veh == k
        part_grid = fp.planners[k].grid  # the part's grid: its free-cell count
        v = plan_metrics(t[m], n[m], e[m], None, fp.vehicles_flown[k].speed_mps)
        fraction = float(part_cov[m][-1]) if m.any() else 0.0
        v.update(
            coverage=fraction,
            covered_cells=round(fraction * part_grid.free_total),
            free_cells=int(part_grid.free_total),
        )
        per.append({"vehicle": k, **v, "part_area_m2": float(fp.parts[k].area)})

    def lowest(get: Callable[[dict[str, Any]], Any]) -> float | None:
        vals = [x for x in (get(p["unpredictability"]) for p in per) if x is not None]
        return min(vals) if vals else None

    ratios = [p["max_speed_ratio"] for p in per if p["max_speed_ratio"] is not None]
    return {
        "samples": int(t.size),
        "duration_s": float(t[-1] - t[0]) if t.size else 0.0,
        "coverage": float(grid.fraction),
        "covered_cells": int(grid.covered_count),
        "free_cells": int(grid.free_total),
        "path_length_m": float(sum(p["path_length_m"] for p in per)),
        "max_speed_ratio": max(ratios) if ratios else None,
        "unpredictability": {
            "heading_lyapunov_per_s": lowest(lambda u: u["heading_lyapunov_per_s"]),
            "prediction_error_30s_m": {
                key: lowest(lambda u, key=key: u["prediction_error_30s_m"][key])
                for key in ("constant_velocity", "circle", "pattern_aware")
            },
        },
        "deconfliction": {
            "policy": fp.deconfliction.policy,
            "separation_m": fp.deconfliction.separation_m,
            "vertical_separation_m": fp.deconfliction.vertical_separation_m,
        },
        "reachable_coverage": float(fp.reachable_coverage),
        "vehicles": per,
    }


def plan_metrics(
    t: np.ndarray, n: np.ndarray, e: np.ndarray, grid: Any, speed_mps: float
) -> dict[str, Any]:
    """What the plan so far achieves (uavchaos.planning.coverage) and how hard it is to
    predict (uavchaos.planning.unpredictability); NaN (too short a plan) becomes null."""
    # in-function: unpredictability loads scipy.spatial (~0.5 s of service start-up)
    from uavchaos.planning.unpredictability import lyapunov_heading, prediction_error

    pe = prediction_error(t, n, e, analog=True)

    def num(x: float) -> float | None:
        return float(x) if np.isfinite(x) else None

    dt = np.diff(t)
    step = np.hypot(np.diff(n), np.diff(e))
    top = float((step / dt).max()) if dt.size and (dt > 0).all() else 0.0
    covered = (
        {}
        if grid is None
        else {
            "coverage": float(grid.fraction),
            "covered_cells": int(grid.covered_count),
            "free_cells": int(grid.free_total),
        }
    )
    return {
        "samples": int(t.size),
        "duration_s": float(t[-1] - t[0]) if t.size else 0.0,
        **covered,
        "path_length_m": float(path_length_m(n, e)) if t.size > 1 else 0.0,
        "max_speed_ratio": top / speed_mps if speed_mps > 0 else None,
        "unpredictability": {
            "heading_lyapunov_per_s": num(lyapunov_heading(t, n, e)),
            "prediction_error_30s_m": {
                "constant_velocity": num(pe.cv_m),
                "circle": num(pe.circle_m),
                "pattern_aware": num(pe.analog_m),
            },
        },
    }


@router.get(
    "/{mission_id}/artifacts/{name}",
    summary="Download an artifact of the plan so far",
    response_class=Response,
    responses={
        200: {
            "description": "the artifact",
            "content": {
                "image/png": {"schema": {"type": "string", "format": "binary"}},
                "application/geo+json": {"schema": {"type": "object"}},
                "text/csv": {"schema": {"type": "string"}},
                "application/json": {"schema": {"type": "object"}},
            },
        },
        **responses(401, 404, 409, 422),
    },
)
async def get_artifact(
    request: Request,
    row: MissionRowDep,
    name: ArtifactName,
    registry: RegistryDep,
    settings: SettingsDep,
    max_samples: Annotated[
        int | None, Query(ge=1, le=10**9, description="cut the plan here")
    ] = None,
    max_items: Annotated[
        int, Query(ge=2, le=10_000, description="mission.plan: most waypoints")
    ] = 500,
) -> Response:
    runner = registry.get(row)
    if runner is None:
        raise _unbuildable()
    inputs = runner.inputs
    upto = _samples_upto(row, runner, settings, max_samples)
    if name is ArtifactName.mission_plan and inputs.fleet is not None:
        raise HTTPException(
            409,
            detail=[
                {
                    "loc": ["path", "name"],
                    "type": "per_vehicle",
                    "msg": "a fleet mission has one QGroundControl plan per vehicle: "
                    f"/v1/missions/{row.id}/vehicles/{{k}}/artifacts/mission.plan",
                }
            ],
        )
    return await _artifact(request, row, runner, name, upto, max_items, None)


def _samples_upto(row: Any, runner: Any, settings: Any, max_samples: int | None) -> int:
    samples = max(row.samples, runner.head)
    if row.status != ACTIVE and row.total_samples is not None:
        samples = row.total_samples
    return max(1, min(samples, settings.max_artifact_samples, max_samples or samples))


def _unbuildable() -> HTTPException:
    return HTTPException(
        409,
        detail=[
            {
                "loc": ["path", "mission_id"],
                "type": "unbuildable",
                "msg": "the stored request no longer builds with this planner",
            }
        ],
    )


async def _artifact(
    request: Request,
    row: Any,
    runner: Any,
    name: ArtifactName,
    upto: int,
    max_items: int,
    vehicle: int | None,
) -> Response:
    inputs = runner.inputs
    if name is ArtifactName.mission_plan and inputs.origin is None:
        raise HTTPException(
            409,
            detail=[
                {
                    "loc": ["body", "origin"],
                    "type": "origin_required",
                    "msg": "mission.plan needs lat/lon: create the mission with an origin",
                }
            ],
        )
    headers = {
        "Content-Disposition": f'attachment; filename="{name.value}"',
        "X-Plan-Samples": str(upto),
    }
    if name is ArtifactName.waypoints_csv:  # can be large: streamed, not cached
        (t, n, e, d, *more), _ = await _guarded(
            run_in_threadpool(regenerate_plan, runner.new_planner, upto)
        )
        rows = (
            fleet_csv(t, n, e, d, more[0], inputs.origin)
            if inputs.fleet is not None
            else export.iter_waypoints_csv(t, n, e, d, inputs.origin)
        )
        return StreamingResponse(rows, media_type=MEDIA[name], headers=headers)
    key = (row.id, upto, f"{name.value}:{max_items}:{vehicle}")
    with _cache_lock:
        data = _cache.get(key)
        if data is not None:
            _cache.move_to_end(key)
    if data is None:
        title = f"{row.name or row.id[:8]}: {upto} samples"
        if inputs.fleet is not None:
            title = f"{row.name or row.id[:8]}: {inputs.fleet.size} vehicles, {upto} samples"
        intruder = None
        if name is ArtifactName.metrics_json and (row.request.get("metrics") or {}).get(
            "learned_intruder"
        ):
            settings = request.app.state.settings
            section = (
                learned_intruder_section if inputs.fleet is None else fleet_learned_intruder_section
            )
            intruder = functools.partial(section, inputs, row.seed, settings=settings)
        job = (
            run_in_threadpool(
                build_artifact, name, inputs, runner.new_planner, upto, title, max_items, intruder
            )
            if vehicle is None
            else run_in_threadpool(
                build_fleet_artifact,
                name,
                inputs,
                runner.new_planner,
                upto,
                title,
                max_items,
                vehicle,
            )
        )
        data = await _guarded(job)
        with _cache_lock:
            _cache[key] = data
            while len(_cache) > _CACHE_SIZE:
                _cache.popitem(last=False)
    if name is ArtifactName.metrics_json:  # the flight part is live: not cached
        data = json.dumps({**json.loads(data), "flight": flight_metrics(request, row.id)}).encode()
    return Response(content=data, media_type=MEDIA[name], headers=headers)


def flight_metrics(request: Request, mission_id: str) -> dict[str, Any] | None:
    """The mission's latest flight as flown (reported positions): status, outcome,
    max_excursion_m, fence events (count and list); None when it has no flight."""
    f = latest_flight(request, mission_id)
    if f is None:
        return None
    return {
        "id": f.id,
        "status": f.status,
        "outcome": f.outcome,
        "predictive_fence": f.predictive_fence,
        "feedforward": f.feedforward,
        "max_excursion_m": f.max_excursion_m,
        "fence_events_count": len(f.fence_events),
        "fence_events": [e.model_dump() for e in f.fence_events],
        **(
            {}
            if f.vehicles is None
            else {  # a fleet flight: separation and each vehicle
                "separation": f.separation,
                "vehicles": [
                    {
                        "vehicle": v.vehicle,
                        "outcome": v.outcome,
                        "max_excursion_m": v.max_excursion_m,
                        "max_area_excursion_m": v.max_area_excursion_m,
                        "min_separation_m": v.min_separation_m,
                        "fence_events_count": len(v.fence_events),
                    }
                    for v in f.vehicles
                ],
            }
        ),
    }


class VehicleArtifactName(StrEnum):
    mission_plan = "mission.plan"


@router.get(
    "/{mission_id}/vehicles/{vehicle}/artifacts/{name}",
    summary="Download one vehicle's artifact of a fleet mission (its QGroundControl plan)",
    response_class=Response,
    responses={
        200: {
            "description": "the artifact",
            "content": {"application/json": {"schema": {"type": "object"}}},
        },
        **responses(401, 404, 409, 422),
    },
)
async def get_vehicle_artifact(
    request: Request,
    row: MissionRowDep,
    vehicle: VehiclePath,
    name: VehicleArtifactName,
    registry: RegistryDep,
    settings: SettingsDep,
    max_samples: Annotated[
        int | None, Query(ge=1, le=10**9, description="cut the plan here")
    ] = None,
    max_items: Annotated[
        int, Query(ge=2, le=10_000, description="mission.plan: most waypoints")
    ] = 500,
) -> Response:
    """``mission.plan``: vehicle k's waypoints (decimated, geofence-safe in its own part)
    at its layer's altitude; the geofence is its part (inclusion) and the obstacles."""
    check_vehicle(row, vehicle)
    runner = registry.get(row)
    if runner is None:
        raise _unbuildable()
    upto = _samples_upto(row, runner, settings, max_samples)
    return await _artifact(request, row, runner, ArtifactName(name.value), upto, max_items, vehicle)
