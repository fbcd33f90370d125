"""``/v1/missions``: create, list, get, cancel."""

from __future__ import annotations

import json
import secrets
from typing import Annotated, Any

import shapely.errors
from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool

from service.build import MissionInputs, build_inputs
from service.config import Settings
from service.db import ACTIVE, MissionRow, now_iso
from service.deps import MissionRowDep, OwnerDep, RegistryDep, SettingsDep, StoreDep
from service.errors import LimitExceeded, responses
from service.profiles import resolve_profile
from service.runner import MissionRunner
from service.schemas import MissionCreate, MissionList, MissionOut, MissionStatus, Progress
from uavchaos.errors import InvalidInputError
from uavchaos.planning.planner import Planner
from uavchaos.planning.reach import check_target_reachable

router = APIRouter(prefix="/v1/missions", tags=["missions"])

ARTIFACTS = ("coverage.png", "plan.geojson", "waypoints.csv", "mission.plan")


def mission_out(row: MissionRow, runner: MissionRunner | None, request: Request) -> MissionOut:
    samples, t_s, coverage, times = row.samples, row.t_s, row.coverage, row.times_to_target_s
    laps, vehicles = row.laps, row.vehicles
    status, total = row.status, row.total_samples
    if runner is not None:
        with runner.cond:  # head and the vehicles' progress change together
            head, vprogress = runner.head, runner.vprogress
        if head >= samples:
            samples, t_s, coverage, times = head, runner.t_s, runner.coverage, runner.times
            laps, vehicles = runner.laps, vprogress or vehicles
        if runner.status != ACTIVE and status == ACTIVE:
            status, total = runner.status, runner.final
    base = f"/v1/missions/{row.id}"
    count = len(row.request.get("vehicles") or ())
    vehicle_links = None
    if count:
        vehicle_links = [
            {
                "waypoints": f"{base}/vehicles/{k}/waypoints",
                "ws": f"{base}/vehicles/{k}/ws",
                "mission.plan": f"{base}/vehicles/{k}/artifacts/mission.plan",
            }
            for k in range(count)
        ]
    return MissionOut(
        id=row.id,
        name=row.name,
        status=status,  # type: ignore[arg-type]
        created_at=row.created_at,
        updated_at=row.updated_at,
        endless=row.endless,
        seed=row.seed,
        progress=Progress(
            samples=samples,
            t_s=t_s,
            coverage=coverage,
            times_to_target_s=dict(times),
            laps=laps,
            vehicles=vehicles if count else None,
        ),
        total_samples=total,
        error=row.error,
        request=row.request,
        links={
            "self": base,
            "waypoints": f"{base}/waypoints",
            "ws": f"{base}/ws",
            "artifacts": {
                a: f"{base}/artifacts/{a}" for a in ARTIFACTS if not (count and a == "mission.plan")
            },
            "vehicles": vehicle_links,
        },
    )


def _request_json(body: MissionCreate, seed: int) -> dict[str, Any]:
    """The request as stored (seed resolved); refuses NaN/inf hidden in free-form GeoJSON."""
    data = body.model_dump(mode="json")
    data["planner"]["seed"] = seed
    if body.vehicles is None:  # a one-vehicle request is stored as it always was
        for key in ("vehicles", "deconfliction", "fleet"):
            del data[key]
    else:  # a fleet entry keeps the keys the client gave (unset: the mission's values)
        data["vehicles"] = [v.model_dump(mode="json", exclude_unset=True) for v in body.vehicles]
    for key, value in data.items():
        try:
            json.dumps(value, allow_nan=False)
        except (ValueError, TypeError):
            raise InvalidInputError(key, "holds a non-finite number (NaN/inf)") from None
    return data


def prepare(
    body: MissionCreate, seed: int, settings: Settings, factory: Any
) -> tuple[MissionInputs, Any, Any]:
    """Validate against the library and start the planner (its first block is computed
    here, so every input problem is a 422 now, not a failed mission later)."""
    try:
        inputs = build_inputs(body, seed)
    except InvalidInputError:
        raise
    except (ValueError, TypeError, ArithmeticError, shapely.errors.ShapelyError) as exc:
        raise InvalidInputError("area", f"unusable geometry: {exc}") from None
    cells = inputs.grid_cells
    if cells > settings.max_area_cells:
        raise LimitExceeded(
            413,
            "area",
            f"coverage grid of {cells} cells exceeds the limit of {settings.max_area_cells}; "
            "use a smaller area or a larger sensor range / cell",
        )
    try:
        planner = factory(inputs)
        if isinstance(planner, Planner):  # a target the start's part cannot reach: 422
            check_target_reachable(planner)
        it = planner.blocks()
        first = next(it)
    except InvalidInputError:
        raise
    except (ValueError, ArithmeticError, shapely.errors.ShapelyError) as exc:
        raise InvalidInputError("planner", f"cannot plan this input: {exc}") from None
    return inputs, planner, (first, it)


@router.post(
    "",
    status_code=201,
    response_model=MissionOut,
    summary="Create a mission (planning starts at once; stream it from links.waypoints)",
    responses=responses(401, 413, 422, 429),
)
async def create_mission(
    body: MissionCreate,
    request: Request,
    owner: OwnerDep,
    store: StoreDep,
    registry: RegistryDep,
    settings: SettingsDep,
) -> MissionOut:
    if store.count_active(owner) >= settings.max_active_missions:
        raise LimitExceeded(
            429,
            "",
            f"{settings.max_active_missions} missions are running for this key; "
            "cancel one or wait for one to complete",
        )
    body = resolve_profile(body, settings)  # planner: {"profile": NAME} (docs/tuning.md)
    seed = body.planner.seed if body.planner.seed is not None else secrets.randbelow(2**31)
    data = _request_json(body, seed)
    inputs, planner, (first, it) = await run_in_threadpool(
        prepare, body, seed, settings, registry.factory
    )
    now = now_iso()
    row = MissionRow(
        id=secrets.token_hex(16),
        owner=owner,
        name=body.name,
        created_at=now,
        updated_at=now,
        status=ACTIVE,
        endless=inputs.stop.endless,
        request=data,
        seed=seed,
    )
    store.insert(row)

    def blocks():
        yield first
        yield from it

    runner = registry.create(row, inputs, planner, blocks())
    return mission_out(row, runner, request)


@router.get(
    "", response_model=MissionList, summary="List your missions", responses=responses(401, 422)
)
async def list_missions(
    request: Request,
    owner: OwnerDep,
    store: StoreDep,
    registry: RegistryDep,
    status: MissionStatus | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> MissionList:
    rows, total = store.list(owner, status, limit, offset)
    items = [mission_out(r, registry.peek(r.id), request) for r in rows]
    return MissionList(items=items, total=total, limit=limit, offset=offset)


@router.get(
    "/{mission_id}",
    response_model=MissionOut,
    summary="Status, coverage so far and time to each reached target",
    responses=responses(401, 404, 422),
)
async def get_mission(row: MissionRowDep, request: Request, registry: RegistryDep) -> MissionOut:
    return mission_out(row, registry.peek(row.id), request)


@router.post(
    "/{mission_id}/cancel",
    response_model=MissionOut,
    summary="Cancel a running mission (a finished one is returned unchanged)",
    responses=responses(401, 404, 422),
)
async def cancel_mission(
    row: MissionRowDep, request: Request, store: StoreDep, registry: RegistryDep
) -> MissionOut:
    if row.status == ACTIVE:
        runner = registry.get(row)
        if runner is not None:
            await run_in_threadpool(runner.cancel)
    fresh = store.get(row.id) or row
    return mission_out(fresh, registry.peek(row.id), request)
