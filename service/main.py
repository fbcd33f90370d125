"""The FastAPI application factory of the mission service.

``create_app(settings)`` wires settings, the SQLite store and the mission registry into
``app.state`` (dependencies read them from there, so tests can pass their own settings or
override :func:`service.deps.get_settings` and friends). ``uavchaos serve`` runs it with
uvicorn; ``uvicorn service.main:app`` works too (settings from ``UAVCHAOS_*``).
"""

from __future__ import annotations

import logging
import sys
import threading
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Any

from fastapi import Depends, FastAPI

from service.build import MissionInputs
from service.config import Settings
from service.db import MissionStore
from service.errors import BodySizeLimit, install_handlers
from service.query import reject_unknown_query
from service.routers import artifacts, console, flights, health, missions, waypoints
from service.runner import MissionRegistry, default_planner_factory, warm_up

log = logging.getLogger("uavchaos.service")


class ConfigurationError(RuntimeError):
    """The settings are unsafe or inconsistent (e.g. a public bind without API keys)."""


def create_app(
    settings: Settings | None = None,
    planner_factory: Callable[[MissionInputs], Any] = default_planner_factory,
    warm: bool = True,
) -> FastAPI:
    settings = settings or Settings()
    if settings.require_api_key and not settings.api_keys:
        raise ConfigurationError(
            f"binding {settings.host} (not loopback) needs API keys: set UAVCHAOS_API_KEYS"
        )

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = MissionStore(settings.db_path)
        registry = MissionRegistry(store, settings, planner_factory)
        app.state.store = store
        app.state.registry = registry
        if warm:
            threading.Thread(target=warm_up, name="numba-warmup", daemon=True).start()
        # Producer threads run numba kernels and numpy; a short GIL switch interval keeps
        # the event loop (streams, first-waypoint latency) from waiting 5 ms per hand-over.
        switch = sys.getswitchinterval()
        if settings.gil_switch_interval_s is not None:
            sys.setswitchinterval(settings.gil_switch_interval_s)
        registry.resume_all()
        # a flight's MAVLink link lives in its process: the ones an earlier process left
        # flying are over (the vehicle's own failsafe took it once the setpoints stopped)
        store.interrupt_flights("the service stopped during the flight")
        try:
            yield
        finally:
            registry.shutdown()
            store.close()
            sys.setswitchinterval(switch)

    app = FastAPI(
        title="uavchaos mission service",
        version="1.0.0",
        summary="Unpredictable chaotic UAV surveillance coverage paths, planned and streamed.",
        description=(
            "Create a mission (`POST /v1/missions`), then follow its waypoints: "
            "`GET /v1/missions/{id}/waypoints` (NDJSON, or Server-Sent Events with "
            "`Accept: text/event-stream`; resume with `?from_seq=` or `Last-Event-ID`) or "
            "the WebSocket `/v1/missions/{id}/ws` (not listed below: OpenAPI has no "
            "WebSockets; same `from_seq`/`limit`/`rate_wps` query, `api_key` for "
            "browsers). Errors are `{detail: [{loc, msg, type}]}`. API key header "
            "`X-API-Key` when the service is not bound to loopback. See docs/service.md."
        ),
        lifespan=lifespan,
        # an unknown query parameter is a 422 naming it (service/query.py)
        dependencies=[Depends(reject_unknown_query)],
    )
    # bodies over the limit get a JSON 413 like every other limit (Starlette's own
    # limit answers in plain text)
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_request_bytes)
    app.state.settings = settings
    install_handlers(app)
    app.include_router(health.router)
    app.include_router(missions.router)
    app.include_router(waypoints.router)
    app.include_router(artifacts.router)
    app.include_router(flights.router)  # MAVLink flights (uavchaos.mavlink)
    app.include_router(console.router)  # the operator console (GET /), docs/console.md
    return app


def __getattr__(name: str) -> Any:
    if name == "app":  # ``uvicorn service.main:app``: settings from the environment
        return create_app()
    raise AttributeError(name)
