"""``/v1/missions/{id}/artifacts/{name}``: coverage.png, plan.geojson, waypoints.csv, a
QGroundControl mission.plan and metrics.json (coverage, path and how predictable the
path is: heading Lyapunov exponent and the three observers' 30 s prediction errors).

Artifacts are built from the plan as generated so far (the whole plan once a finite
mission completed; for a patrol, the samples generated up to now), regenerated from the
stored seed, optionally cut at ``max_samples``.
"""

from __future__ import annotations

import io
import json
import logging
import threading
from collections import OrderedDict
from collections.abc import Awaitable, Callable
from enum import StrEnum
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, HTTPException, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import StreamingResponse

from service.build import MissionInputs
from service.db import ACTIVE
from service.deps import MissionRowDep, RegistryDep, SettingsDep
from service.errors import responses
from service.routers.flights import latest_flight
from uavchaos import artifacts as export
from uavchaos.errors import InvalidInputError
from uavchaos.planning.coverage import path_length_m
from uavchaos.plotting import GridGeometry, plot_coverage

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
    the planner's coverage grid after them."""
    planner = make_planner()
    parts: list[list[np.ndarray]] = [[], [], [], []]
    count = 0
    for b in planner.blocks():
        take = min(len(b), upto - count)
        for k, col in enumerate((b.t_s, b.north_m, b.east_m, b.down_m)):
            parts[k].append(np.asarray(col[:take], float))
        count += take
        if count >= upto:
            break
    cols = [np.concatenate(p) if p else np.empty(0) for p in parts]
    return cols, planner.grid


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
) -> bytes:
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
        return json.dumps(plan_metrics(t, n, e, grid, inputs.vehicle.speed_mps)).encode()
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
    return {
        "samples": int(t.size),
        "duration_s": float(t[-1] - t[0]) if t.size else 0.0,
        "coverage": float(grid.fraction),
        "covered_cells": int(grid.covered_count),
        "free_cells": int(grid.free_total),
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
        raise HTTPException(
            409,
            detail=[
                {
                    "loc": ["path", "mission_id"],
                    "type": "unbuildable",
                    "msg": "the stored request no longer builds with this planner",
                }
            ],
        )
    inputs = runner.inputs
    samples = max(row.samples, runner.head)
    if row.status != ACTIVE and row.total_samples is not None:
        samples = row.total_samples
    upto = max(1, min(samples, settings.max_artifact_samples, max_samples or samples))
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
        (t, n, e, d), _ = await _guarded(run_in_threadpool(regenerate, runner.new_planner, upto))
        rows = export.iter_waypoints_csv(t, n, e, d, inputs.origin)
        return StreamingResponse(rows, media_type=MEDIA[name], headers=headers)
    key = (row.id, upto, f"{name.value}:{max_items}")
    with _cache_lock:
        data = _cache.get(key)
        if data is not None:
            _cache.move_to_end(key)
    if data is None:
        title = f"{row.name or row.id[:8]}: {upto} samples"
        data = await _guarded(
            run_in_threadpool(
                build_artifact, name, inputs, runner.new_planner, upto, title, max_items
            )
        )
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
    }
