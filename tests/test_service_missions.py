"""/v1/missions: create (every area form), list, get, cancel, validation and limits."""

from __future__ import annotations

import pytest

from service.deps import get_settings
from tests._service_fixtures import (
    ORIGIN,
    client,
    create,
    patrol_mission,
    small_mission,
    wait_finished,
)


def test_healthz_and_docs(tmp_path):
    with client(tmp_path) as c:
        h = c.get("/healthz")
        assert h.status_code == 200 and h.json()["status"] == "ok"
        assert c.get("/docs").status_code == 200
        spec = c.get("/openapi.json").json()
        assert "/v1/missions" in spec["paths"]
        assert "/v1/missions/{mission_id}/waypoints" in spec["paths"]


def test_create_get_list_complete(tmp_path):
    with client(tmp_path) as c:
        m = create(c, small_mission())
        assert m["status"] == "running" and m["seed"] == 7
        assert m["progress"]["samples"] >= 1
        assert m["links"]["waypoints"] == f"/v1/missions/{m['id']}/waypoints"
        done = wait_finished(c, m["id"])
        assert done["status"] == "completed"
        assert done["total_samples"] == done["progress"]["samples"] > 1
        assert done["progress"]["coverage"] >= 0.8
        times = done["progress"]["times_to_target_s"]
        assert set(times) >= {"0.1", "0.5", "0.8"}
        assert times["0.1"] <= times["0.5"] <= times["0.8"] <= done["progress"]["t_s"]
        listed = c.get("/v1/missions").json()
        assert listed["total"] == 1 and listed["items"][0]["id"] == m["id"]
        assert c.get("/v1/missions", params={"status": "running"}).json()["total"] == 0
        assert c.get("/v1/missions", params={"limit": 1, "offset": 1}).json()["items"] == []


def test_seed_drawn_and_stored(tmp_path):
    body = small_mission()
    body["planner"] = {"block_steps": 200}
    with client(tmp_path) as c:
        m = create(c, body)
        assert isinstance(m["seed"], int)
        assert m["request"]["planner"]["seed"] == m["seed"]


@pytest.mark.parametrize(
    "area",
    [
        {"kind": "preset", "name": "50m-4obs"},
        {
            "kind": "polygon",
            "geojson": {"type": "Polygon", "coordinates": [[[0, 0], [30, 0], [15, 25], [0, 0]]]},
        },
        {
            "kind": "polygon",
            "geojson": {
                "type": "Feature",
                "properties": {},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [[[0, 0], [20, 0], [20, 20], [0, 20], [0, 0]]],
                },
            },
        },
        {
            "kind": "rectangle",
            "width_east_m": 30,
            "height_north_m": 10,
            "north_min_m": -5,
            "east_min_m": 100,
        },
    ],
)
def test_area_forms_local(tmp_path, area):
    with client(tmp_path) as c:
        m = create(c, small_mission(area=area, stop={"max_time_s": 20.0}))
        assert wait_finished(c, m["id"])["status"] == "completed"


def test_wgs84_polygon_obstacle_and_start(tmp_path):
    lon0, lat0 = ORIGIN["lon_deg"], ORIGIN["lat_deg"]
    d = 0.0003  # ~ 33 m north, 22 m east
    ring = [[lon0, lat0], [lon0 + d, lat0], [lon0 + d, lat0 + d], [lon0, lat0 + d], [lon0, lat0]]
    obs = {
        "kind": "polygon",
        "geojson": {
            "type": "Polygon",
            "coordinates": [
                [
                    [lon0 + d / 3, lat0 + d / 3],
                    [lon0 + d / 2, lat0 + d / 3],
                    [lon0 + d / 2, lat0 + d / 2],
                    [lon0 + d / 3, lat0 + d / 3],
                ]
            ],
        },
    }
    body = small_mission(
        frame="wgs84",
        origin=ORIGIN,
        area={"kind": "polygon", "geojson": {"type": "Polygon", "coordinates": [ring]}},
        obstacles=[obs],
        start={"lon": lon0 + d / 10, "lat": lat0 + d / 10},
        stop={"max_time_s": 10.0},
    )
    with client(tmp_path) as c:
        m = create(c, body)
        assert wait_finished(c, m["id"])["status"] == "completed"
        wp = c.get(f"/v1/missions/{m['id']}/waypoints", params={"limit": 1}).json()
        assert wp["seq"] == 0
        assert wp["lat"] == pytest.approx(lat0 + d / 10, abs=1e-7)
        assert wp["lon"] == pytest.approx(lon0 + d / 10, abs=1e-7)
        assert wp["alt_m"] == pytest.approx(ORIGIN["alt_m"] + 15.0, abs=1e-3)
        assert wp["north_m"] == pytest.approx(3.34, abs=0.05)


def test_geo_rectangle_with_local_obstacle(tmp_path):
    area = {
        "kind": "geo_rectangle",
        "lon_min": 8.5417,
        "lat_min": 47.3769,
        "lon_max": 8.5420,
        "lat_max": 47.3772,
    }
    obs = {
        "kind": "rectangle",
        "width_east_m": 4,
        "height_north_m": 4,
        "north_min_m": 10,
        "east_min_m": 10,
    }
    with client(tmp_path) as c:
        m = create(
            c, small_mission(origin=ORIGIN, area=area, obstacles=[obs], stop={"max_time_s": 10.0})
        )
        assert wait_finished(c, m["id"])["status"] == "completed"


def test_cancel_patrol_and_idempotent(tmp_path):
    with client(tmp_path) as c:
        m = create(c, patrol_mission())
        assert m["endless"] is True
        r = c.post(f"/v1/missions/{m['id']}/cancel")
        assert r.status_code == 200 and r.json()["status"] == "cancelled"
        total = r.json()["total_samples"]
        assert total is not None and total >= 1
        again = c.post(f"/v1/missions/{m['id']}/cancel").json()
        assert again["status"] == "cancelled" and again["total_samples"] == total
        assert c.get(f"/v1/missions/{m['id']}").json()["status"] == "cancelled"


def test_not_found(tmp_path):
    with client(tmp_path) as c:
        missing = "0" * 32
        for method, url in [
            ("GET", f"/v1/missions/{missing}"),
            ("POST", f"/v1/missions/{missing}/cancel"),
            ("GET", f"/v1/missions/{missing}/waypoints"),
            ("GET", f"/v1/missions/{missing}/artifacts/coverage.png"),
        ]:
            r = c.request(method, url)
            assert r.status_code == 404, (url, r.text)
            assert r.json()["detail"][0]["loc"] == ["path", "mission_id"]
        assert c.get("/v1/missions/not-an-id").status_code == 422


OBST_ALL = {"kind": "rectangle", "width_east_m": 20, "height_north_m": 20}
HOLE = {
    "kind": "rectangle",
    "width_east_m": 4,
    "height_north_m": 4,
    "north_min_m": 8,
    "east_min_m": 8,
}
BOWTIE = {
    "kind": "polygon",
    "geojson": {"type": "Polygon", "coordinates": [[[0, 0], [10, 10], [10, 0], [0, 10], [0, 0]]]},
}


@pytest.mark.parametrize(
    ("patch", "loc"),
    [
        ({"area": BOWTIE}, ["body", "area"]),
        ({"obstacles": [BOWTIE]}, ["body", "obstacles", 0]),
        ({"obstacles": [OBST_ALL]}, ["body", "obstacles"]),
        ({"obstacles": [HOLE], "start": {"north_m": 10, "east_m": 10}}, ["body", "start"]),
        ({"start": {"north_m": 50, "east_m": 5}}, ["body", "start"]),
        ({"start": {"north_m": 5}}, ["body", "start"]),
        ({"vehicle": {"speed_mps": 0}}, ["body", "vehicle", "speed_mps"]),
        ({"vehicle": {"speed_mps": -3}}, ["body", "vehicle", "speed_mps"]),
        ({"sensor": {"range_m": 0}}, ["body", "sensor", "range_m"]),
        ({"sensor": {"model": "lidar"}}, ["body", "sensor", "model"]),
        ({"planner": {"system": "nope"}}, ["body", "planner", "system"]),
        ({"planner": {"index": 9}}, ["body", "planner", "index"]),
        ({"planner": {"params": {"zzz": 1.0}}}, ["body", "planner"]),
        ({"planner": {"techniques": ["bogus"]}}, ["body", "planner", "techniques"]),
        ({"planner": {"transit": "lorenz"}}, ["body", "planner", "transit"]),
        ({"stop": {"target_coverage": 1.5}}, ["body", "stop", "target_coverage"]),
        ({"stop": {"max_time_s": -1}}, ["body", "stop", "max_time_s"]),
        (
            {"area": {"kind": "rectangle", "width_east_m": 1e9, "height_north_m": 5}},
            ["body", "area", "rectangle", "width_east_m"],
        ),
        ({"area": {"kind": "preset", "name": "1km"}}, ["body", "area", "name"]),
        (
            {"area": {"kind": "polygon", "geojson": {"type": "Point", "coordinates": [0, 0]}}},
            ["body", "area"],
        ),
        (
            {"area": {"kind": "polygon", "geojson": {"type": "Polygon", "coordinates": "x"}}},
            ["body", "area"],
        ),
        ({"frame": "wgs84", "area": BOWTIE}, ["body", "origin"]),
        (
            {
                "area": {
                    "kind": "geo_rectangle",
                    "lon_min": 8,
                    "lat_min": 47,
                    "lon_max": 8.1,
                    "lat_max": 47.1,
                }
            },
            ["body", "origin"],
        ),
        ({"unknown_field": 1}, ["body", "unknown_field"]),
    ],
)
def test_validation_errors_name_the_field(tmp_path, patch, loc):
    with client(tmp_path) as c:
        r = c.post("/v1/missions", json=small_mission(**patch))
        assert r.status_code == 422, r.text
        detail = r.json()["detail"]
        assert any(d["loc"][: len(loc)] == loc for d in detail), detail
        assert all(d["msg"] for d in detail)


def test_nan_and_malformed_json(tmp_path):
    with client(tmp_path) as c:
        raw = '{"area": {"kind": "rectangle", "width_east_m": NaN, "height_north_m": 5}}'
        r = c.post("/v1/missions", content=raw, headers={"content-type": "application/json"})
        assert r.status_code == 422
        assert r.json()["detail"][0]["loc"][:2] == ["body", "area"]
        raw = (
            '{"area": {"kind": "polygon", "geojson": {"type": "Polygon", "coordinates":'
            " [[[0, 0], [NaN, 0], [5, 5], [0, 0]]]}}}"
        )
        r = c.post("/v1/missions", content=raw, headers={"content-type": "application/json"})
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "area"]
        r = c.post(
            "/v1/missions", content="{not json", headers={"content-type": "application/json"}
        )
        assert r.status_code == 422
        r = c.post(
            "/v1/missions", content=b"\x1c\xff\x0e", headers={"content-type": "application/json"}
        )
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body"]


def test_area_cells_limit_413(tmp_path):
    with client(tmp_path, max_area_cells=1000) as c:
        r = c.post(
            "/v1/missions",
            json=small_mission(
                area={"kind": "rectangle", "width_east_m": 200, "height_north_m": 200}
            ),
        )
        assert r.status_code == 413
        assert r.json()["detail"][0]["loc"] == ["body", "area"]


def test_request_size_limit_413(tmp_path):
    with client(tmp_path, max_request_bytes=2048) as c:
        body = small_mission(name="x" * 150)
        body["obstacles"] = [dict(HOLE) for _ in range(60)]
        r = c.post("/v1/missions", json=body)
        assert r.status_code == 413
        assert r.json()["detail"][0]["loc"] == ["body"]
        assert "2048 bytes" in r.json()["detail"][0]["msg"]

        def chunks():  # no Content-Length: counted as it arrives
            yield b'{"name": "'
            for _ in range(10):
                yield b"x" * 500

        r = c.post("/v1/missions", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413
        assert r.headers["content-type"] == "application/json"
        assert r.json()["detail"][0]["type"] == "too_large"
        assert c.post("/v1/missions", json=small_mission()).status_code == 201  # still serving


def test_active_missions_limit_429(tmp_path):
    with client(tmp_path, max_active_missions=2) as c:
        a = create(c, patrol_mission())
        create(c, patrol_mission())
        r = c.post("/v1/missions", json=patrol_mission())
        assert r.status_code == 429 and r.headers["retry-after"] == "1"
        c.post(f"/v1/missions/{a['id']}/cancel")
        create(c, patrol_mission())


def test_limits_via_dependency_override(tmp_path):
    """Route-level limits read the settings dependency, which tests may override."""
    with client(tmp_path) as c:
        from service.config import Settings

        strict = Settings(
            db_path=tmp_path / "x.sqlite3", max_active_missions=1, max_stream_rate_wps=10.0
        )
        c.app.dependency_overrides[get_settings] = lambda: strict
        try:
            m = create(c, patrol_mission())
            assert c.post("/v1/missions", json=patrol_mission()).status_code == 429
            r = c.get(f"/v1/missions/{m['id']}/waypoints", params={"rate_wps": 100})
            assert r.status_code == 429
            assert r.json()["detail"][0]["loc"] == ["body", "rate_wps"]
        finally:
            c.app.dependency_overrides.clear()


def test_hybrid_options_pass_through(tmp_path):
    body = small_mission(
        planner={
            "seed": 3,
            "block_steps": 200,
            "transit": "henon",
            "techniques": ["zoning"],
            "c": 0.5,
            "f": 1.2,
            "zones": [2, 2],
        },
        stop={"max_time_s": 30.0},
    )
    with client(tmp_path) as c:
        r = c.post("/v1/missions", json=body)
        assert r.status_code in (201, 422), r.text
        if r.status_code == 201:
            assert r.json()["request"]["planner"]["techniques"] == ["zoning"]
            assert wait_finished(c, r.json()["id"])["status"] in ("completed", "failed")


def test_technique_options_pass_through(tmp_path):
    body = small_mission(
        planner={
            "seed": 4,
            "block_steps": 200,
            "transit": "logistic",
            "techniques": ["orientation", "zoning"],
            "c": 1.0,
            "hit_threshold": 5,
            "extra": {"zone_policy": "free-centroid"},
        },
        stop={"max_time_s": 30.0},
    )
    with client(tmp_path) as c:
        m = create(c, body)
        assert m["request"]["planner"]["extra"] == {"zone_policy": "free-centroid"}
        assert wait_finished(c, m["id"])["status"] == "completed"
        bad = small_mission(
            planner={
                "techniques": ["zoning"],
                "transit": "logistic",
                "extra": {"zone_policy": "nowhere"},
            }
        )
        r = c.post("/v1/missions", json=bad)
        assert r.status_code == 422
        assert r.json()["detail"][0]["loc"] == ["body", "planner", "extra", "zone_policy"]
        for key, value in (("hit_rounds", 10**9), ("frontier_window_m", "wide")):
            bad["planner"] = {
                "techniques": ["chase"], "transit": "logistic", "extra": {key: value}
            }  # fmt: skip
            r = c.post("/v1/missions", json=bad)
            assert r.status_code == 422
            assert r.json()["detail"][0]["loc"] == ["body", "planner", "extra", key]
