"""Waypoint streams of a mission: NDJSON (default), Server-Sent Events, WebSocket.

``GET /v1/missions/{id}/waypoints`` answers ``application/x-ndjson`` (one waypoint object
per line) unless the client accepts ``text/event-stream``, then SSE (``id:`` = ``seq``,
``event: waypoint``; a final ``event: end``). ``WS /v1/missions/{id}/ws`` sends one JSON
text message per waypoint and a final ``{"event": "end", ...}``. Resume with
``?from_seq=N`` (first seq to send) or, for SSE, the ``Last-Event-ID`` header (last seq
received). ``limit`` bounds the number of waypoints; without it a patrol never ends.
"""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import (
    APIRouter,
    Header,
    HTTPException,
    Path,
    Query,
    WebSocket,
    WebSocketDisconnect,
)
from fastapi.responses import StreamingResponse
from starlette.background import BackgroundTask

from service.config import Settings
from service.db import ACTIVE, MissionRow
from service.deps import MissionRowDep, RegistryDep, SettingsDep, ws_owner
from service.errors import LimitExceeded, responses
from service.runner import MissionRegistry, MissionRunner, StreamLimitError
from service.schemas import Waypoint
from uavchaos.errors import InvalidInputError
from uavchaos.planning.fleet import MAX_VEHICLES

router = APIRouter(prefix="/v1/missions", tags=["waypoints"])

NDJSON = "application/x-ndjson"
SSE = "text/event-stream"

#: slowest pace: one waypoint per 1000 s (a smaller positive rate would wait for ever)
MIN_RATE_WPS = 1.0e-3

FromSeq = Annotated[int | None, Query(ge=0, le=2**53, description="first seq to send")]
Limit = Annotated[int | None, Query(ge=1, le=10**9, description="at most this many")]
RateWps = Annotated[
    float | None,
    Query(
        ge=MIN_RATE_WPS,
        le=1.0e7,
        description="pace the stream (waypoints/s, at least 0.001); default: the limit",
    ),
]


class _Slot:
    """An open-stream slot, released exactly once (stream end, disconnect or never run)."""

    def __init__(self, registry: MissionRegistry) -> None:
        registry.acquire_stream()
        self.registry = registry
        self.held = True

    def release(self) -> None:
        if self.held:
            self.held = False
            self.registry.release_stream()


def _rate(settings: Settings, rate_wps: float | None) -> float:
    if rate_wps is None:
        return settings.max_stream_rate_wps
    if rate_wps > settings.max_stream_rate_wps:
        raise LimitExceeded(
            429,
            "rate_wps",
            f"rate_wps {rate_wps:g} is above the limit of {settings.max_stream_rate_wps:g}",
        )
    return rate_wps


def _runner(registry: MissionRegistry, row: MissionRow) -> MissionRunner | None:
    return registry.get(row)


def _start_seq(from_seq: int | None, last_event_id: str | None) -> int:
    if from_seq is not None:
        return from_seq
    if last_event_id is not None and last_event_id.strip():
        try:
            last = int(last_event_id.strip())
        except ValueError:
            last = -2
        if last < -1 or last > 2**53:
            raise InvalidInputError("Last-Event-ID", "must be the integer seq last received")
        return last + 1
    return 0


_STREAM_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "the waypoint stream",
        "content": {
            NDJSON: {"schema": Waypoint.model_json_schema()},
            SSE: {"schema": {"type": "string"}},
        },
    },
    **responses(401, 404, 422, 429),
}

VehiclePath = Annotated[
    int, Path(ge=0, le=MAX_VEHICLES - 1, description="vehicle index of a fleet mission")
]


def vehicle_count(row: MissionRow) -> int:
    """Vehicles of a fleet mission (0: a one-vehicle mission)."""
    return len(row.request.get("vehicles") or ())


def check_vehicle(row: MissionRow, vehicle: int) -> None:
    """404 unless the mission is a fleet with that vehicle."""
    count = vehicle_count(row)
    if vehicle >= count:
        what = f"has {count} vehicles" if count else "is not a fleet mission"
        raise HTTPException(
            404,
            detail=[
                {
                    "loc": ["path", "vehicle"],
                    "msg": f"no vehicle {vehicle}: the mission {what}",
                    "type": "not_found",
                }
            ],
        )


@router.get(
    "/{mission_id}/waypoints",
    summary="Stream waypoints (NDJSON, or SSE with Accept: text/event-stream); a fleet "
    "mission's carry a vehicle field",
    response_class=StreamingResponse,
    responses=_STREAM_RESPONSES,
)
async def stream_waypoints(
    row: MissionRowDep,
    registry: RegistryDep,
    settings: SettingsDep,
    from_seq: FromSeq = None,
    limit: Limit = None,
    rate_wps: RateWps = None,
    accept: Annotated[str | None, Header()] = None,
    last_event_id: Annotated[str | None, Header(alias="Last-Event-ID")] = None,
) -> StreamingResponse:
    return _http_stream(
        row, registry, settings, None, from_seq, limit, rate_wps, accept, last_event_id
    )


@router.get(
    "/{mission_id}/vehicles/{vehicle}/waypoints",
    summary="Stream one vehicle's waypoints of a fleet mission (its own seq; NDJSON or SSE)",
    response_class=StreamingResponse,
    responses=_STREAM_RESPONSES,
)
async def stream_vehicle_waypoints(
    row: MissionRowDep,
    vehicle: VehiclePath,
    registry: RegistryDep,
    settings: SettingsDep,
    from_seq: FromSeq = None,
    limit: Limit = None,
    rate_wps: RateWps = None,
    accept: Annotated[str | None, Header()] = None,
    last_event_id: Annotated[str | None, Header(alias="Last-Event-ID")] = None,
) -> StreamingResponse:
    check_vehicle(row, vehicle)
    return _http_stream(
        row, registry, settings, vehicle, from_seq, limit, rate_wps, accept, last_event_id
    )


def _http_stream(
    row: MissionRow,
    registry: MissionRegistry,
    settings: Settings,
    channel: int | None,
    from_seq: int | None,
    limit: int | None,
    rate_wps: float | None,
    accept: str | None,
    last_event_id: str | None,
) -> StreamingResponse:
    rate = _rate(settings, rate_wps)
    start = _start_seq(from_seq, last_event_id)
    sse = accept is not None and SSE in accept.lower()
    runner = _runner(registry, row)
    try:
        slot = _Slot(registry)
    except StreamLimitError as exc:
        raise LimitExceeded(429, "", str(exc)) from None

    async def body() -> AsyncIterator[str]:
        try:
            if runner is None:
                if sse:
                    yield _sse_end("failed", start)
                return
            nxt = start
            async for seq, texts in runner.stream(start, limit, rate, channel=channel):
                if sse:
                    yield "".join(
                        f"id: {seq + k}\nevent: waypoint\ndata: {t}\n\n"
                        for k, t in enumerate(texts)
                    )
                else:
                    yield "\n".join(texts) + "\n"
                nxt = seq + len(texts)
            if sse:
                reason = (
                    "limit"
                    if limit is not None and nxt - start >= limit
                    else (runner.status if runner.status != ACTIVE else "end")
                )
                yield _sse_end(reason, nxt)
        finally:
            slot.release()

    headers = {
        "Cache-Control": "no-cache",
        "X-Accel-Buffering": "no",
        "X-Mission-Status": row.status,
    }
    return StreamingResponse(
        body(),
        media_type=SSE if sse else NDJSON,
        headers=headers,
        background=BackgroundTask(slot.release),
    )


def _sse_end(reason: str, next_seq: int) -> str:
    data = json.dumps({"reason": reason, "next_seq": next_seq})
    return f"event: end\ndata: {data}\n\n"


@router.websocket("/{mission_id}/ws")
async def waypoints_ws(
    websocket: WebSocket,
    mission_id: str,
    from_seq: int = 0,
    limit: int | None = None,
    rate_wps: float | None = None,
) -> None:
    """One JSON text message per waypoint, then ``{"event": "end", ...}`` and close 1000.
    Errors: a JSON ``{"event": "error", "status": ..., "detail": ...}`` message, then
    close 4000 + HTTP status (4401, 4404, 4422, 4429). API key: ``X-API-Key`` header or
    ``?api_key=``."""
    await _ws_stream(websocket, mission_id, None, from_seq, limit, rate_wps)


@router.websocket("/{mission_id}/vehicles/{vehicle}/ws")
async def vehicle_waypoints_ws(
    websocket: WebSocket,
    mission_id: str,
    vehicle: int,
    from_seq: int = 0,
    limit: int | None = None,
    rate_wps: float | None = None,
) -> None:
    """One vehicle's waypoints of a fleet mission (its own seq), as ``/ws``."""
    await _ws_stream(websocket, mission_id, vehicle, from_seq, limit, rate_wps)


#: the query parameters of the WebSocket streams
_WS_QUERY = frozenset({"from_seq", "limit", "rate_wps", "api_key"})


async def _ws_stream(
    websocket: WebSocket,
    mission_id: str,
    channel: int | None,
    from_seq: int,
    limit: int | None,
    rate_wps: float | None,
) -> None:
    await websocket.accept()
    app = websocket.app
    registry: MissionRegistry = app.state.registry
    settings: Settings = app.state.settings

    async def fail(status: int, detail: str) -> None:
        await websocket.send_text(
            json.dumps({"event": "error", "status": status, "detail": detail})
        )
        await websocket.close(code=4000 + status)

    owner = ws_owner(websocket)
    if owner is None:
        return await fail(401, "missing or unknown API key")
    unknown = sorted(set(websocket.query_params) - _WS_QUERY)
    if unknown:  # as on the HTTP routes (service/query.py): ?from=5 is not from_seq
        known = ", ".join(sorted(_WS_QUERY))
        return await fail(422, f"unknown query parameter {unknown[0]!r}; known: {known}")
    row = app.state.store.get(mission_id) if len(mission_id) == 32 else None
    if row is None or row.owner != owner:
        return await fail(404, f"no mission {mission_id}")
    if channel is not None and not 0 <= channel < vehicle_count(row):
        return await fail(404, f"no vehicle {channel} in mission {mission_id}")
    if (
        from_seq < 0
        or (limit is not None and limit < 1)
        or (rate_wps is not None and not rate_wps >= MIN_RATE_WPS)
    ):
        return await fail(422, f"from_seq must be >= 0, limit >= 1, rate_wps >= {MIN_RATE_WPS:g}")
    try:
        rate = _rate(settings, rate_wps)
        slot = _Slot(registry)
    except (LimitExceeded, StreamLimitError) as exc:
        return await fail(429, str(exc))
    try:
        runner = _runner(registry, row)
        if runner is None:
            return await fail(422, "the stored mission request no longer builds")
        nxt = from_seq
        async for seq, texts in runner.stream(from_seq, limit, rate, channel=channel):
            for t in texts:
                await websocket.send_text(t)
            nxt = seq + len(texts)
        reason = "limit" if limit is not None and nxt - from_seq >= limit else runner.status
        await websocket.send_text(json.dumps({"event": "end", "reason": reason, "next_seq": nxt}))
        await websocket.close(code=1000)
    except WebSocketDisconnect:
        pass
    except RuntimeError:  # sending on a socket the client already closed
        pass
    finally:
        slot.release()
