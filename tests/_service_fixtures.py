"""Shared helpers of the service tests (``tests/test_service_*.py``)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from service.config import Settings
from service.main import create_app

RECT = {"kind": "rectangle", "width_east_m": 20.0, "height_north_m": 20.0}
ORIGIN = {"lat_deg": 47.3769, "lon_deg": 8.5417, "alt_m": 400.0}


def small_mission(**over: Any) -> dict[str, Any]:
    """A quick finite mission: 20 m x 20 m, 2 m sensor, fixed seed."""
    body: dict[str, Any] = {
        "name": "test",
        "area": dict(RECT),
        "sensor": {"range_m": 2.0},
        "vehicle": {"speed_mps": 2.0, "altitude_m": 15.0},
        "planner": {"seed": 7, "block_steps": 200},
        "stop": {"target_coverage": 0.8},
    }
    body.update(over)
    return body


def patrol_mission(**over: Any) -> dict[str, Any]:
    return small_mission(stop={"patrol": True, "rearm_coverage": 0.5}, **over)


@contextmanager
def client(
    tmp_path: Path, db_name: str = "missions.sqlite3", **settings: Any
) -> Iterator[TestClient]:
    s = Settings(db_path=tmp_path / db_name, **settings)
    with TestClient(create_app(s, warm=False)) as c:
        yield c


def create(
    c: TestClient, body: dict[str, Any], headers: dict[str, str] | None = None
) -> dict[str, Any]:
    r = c.post("/v1/missions", json=body, headers=headers or {})
    assert r.status_code == 201, r.text
    return r.json()


def ndjson(
    c: TestClient, mission_id: str, headers: dict[str, str] | None = None, **params: Any
) -> list[dict[str, Any]]:
    with c.stream(
        "GET", f"/v1/missions/{mission_id}/waypoints", params=params, headers=headers or {}
    ) as r:
        assert r.status_code == 200, r.read()
        assert r.headers["content-type"].startswith("application/x-ndjson")
        return [json.loads(line) for line in r.iter_lines() if line]


def ndjson_text(c: TestClient, mission_id: str, **params: Any) -> list[str]:
    with c.stream("GET", f"/v1/missions/{mission_id}/waypoints", params=params) as r:
        assert r.status_code == 200
        return [line for line in r.iter_lines() if line]


def wait_finished(
    c: TestClient, mission_id: str, headers: dict[str, str] | None = None, tries: int = 400
) -> dict[str, Any]:
    """Poll until the mission leaves 'running' (bounded; no wall-time assertion)."""
    import time

    m: dict[str, Any] = {}
    for _ in range(tries):
        m = c.get(f"/v1/missions/{mission_id}", headers=headers or {}).json()
        if m["status"] != "running":
            return m
        time.sleep(0.025)
    raise AssertionError(f"mission still running: {m}")


def finished_metrics(c: TestClient, mission_id: str) -> dict[str, Any]:
    """The mission's metrics.json once it has finished."""
    wait_finished(c, mission_id)
    r = c.get(f"/v1/missions/{mission_id}/artifacts/metrics.json")
    assert r.status_code == 200, r.text
    return r.json()
