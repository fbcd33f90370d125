"""``/healthz``: liveness plus a few gauges."""

from __future__ import annotations

from fastapi import APIRouter

import uavchaos
from service.deps import RegistryDep
from service.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health, summary="Liveness")
async def healthz(registry: RegistryDep) -> Health:
    return Health(
        status="ok",
        version=getattr(uavchaos, "__version__", "0"),
        missions_running=registry.running_count(),
        open_streams=registry.open_streams,
    )
