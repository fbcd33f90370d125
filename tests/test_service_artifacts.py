"""Artifacts: coverage.png, plan.geojson, waypoints.csv, QGroundControl mission.plan."""

from __future__ import annotations

import csv
import io
import json

import numpy as np

from service.build import build_inputs
from service.schemas import MissionCreate
from tests._service_fixtures import (
    ORIGIN,
    client,
    create,
    ndjson,
    patrol_mission,
    small_mission,
    wait_finished,
)
from uavchaos.artifacts import decimate

OBST = {
    "kind": "rectangle",
    "width_east_m": 6,
    "height_north_m": 6,
    "north_min_m": 7,
    "east_min_m": 7,
}


def _art(c, mid, name, **params):
    r = c.get(f"/v1/missions/{mid}/artifacts/{name}", params=params)
    assert r.status_code == 200, r.text
    return r


def test_all_artifacts_of_a_finished_mission(tmp_path):
    with client(tmp_path) as c:
        m = create(c, small_mission(origin=ORIGIN, obstacles=[OBST]))
        done = wait_finished(c, m["id"])
        total = done["total_samples"]

        png = _art(c, m["id"], "coverage.png")
        assert png.headers["content-type"] == "image/png"
        assert png.content[:8] == b"\x89PNG\r\n\x1a\n"

        gj = _art(c, m["id"], "plan.geojson").json()
        assert gj["type"] == "FeatureCollection" and gj["properties"]["frame"] == "wgs84"
        roles = [f["properties"]["role"] for f in gj["features"]]
        assert roles == ["area", "obstacle", "path"]
        lon, lat = gj["features"][2]["geometry"]["coordinates"][0]
        assert abs(lat - ORIGIN["lat_deg"]) < 0.01 and abs(lon - ORIGIN["lon_deg"]) < 0.01

        text = _art(c, m["id"], "waypoints.csv").text
        rows = list(csv.DictReader(io.StringIO(text)))
        assert len(rows) == total
        assert list(rows[0]) == ["seq", "t_s", "north_m", "east_m", "down_m", "lat", "lon", "alt_m"]
        streamed = ndjson(c, m["id"], limit=5)
        for w, row in zip(streamed, rows, strict=False):
            assert float(row["north_m"]) == w["north_m"] and int(row["seq"]) == w["seq"]

        plan = _art(c, m["id"], "mission.plan", max_items=50).json()
        assert plan["fileType"] == "Plan" and plan["version"] == 1
        mission = plan["mission"]
        assert mission["version"] == 2 and mission["plannedHomePosition"][:2] == [
            ORIGIN["lat_deg"],
            ORIGIN["lon_deg"],
        ]
        items = mission["items"]
        assert items[0]["command"] == 22 and all(i["command"] == 16 for i in items[1:])
        assert all(i["type"] == "SimpleItem" and i["frame"] == 3 for i in items)
        assert all(len(i["params"]) == 7 and i["params"][6] == 15.0 for i in items)
        assert 2 <= len(items) - 1 <= 50 * 4  # decimated (refined legs may add a few)
        fence = plan["geoFence"]["polygons"]
        assert [f["inclusion"] for f in fence] == [True, False]
        assert plan["rallyPoints"]["points"] == []


def test_local_mission_artifacts_and_plan_needs_origin(tmp_path):
    with client(tmp_path) as c:
        m = create(c, patrol_mission())
        ndjson(c, m["id"], limit=500)
        gj = _art(c, m["id"], "plan.geojson", max_samples=300).json()
        assert gj["properties"]["frame"] == "local_ned_m"
        assert gj["features"][-1]["properties"]["samples"] == 300
        csv_text = _art(c, m["id"], "waypoints.csv", max_samples=300).text
        assert len(csv_text.strip().splitlines()) == 301
        assert _art(c, m["id"], "coverage.png").content[:4] == b"\x89PNG"
        r = c.get(f"/v1/missions/{m['id']}/artifacts/mission.plan")
        assert r.status_code == 409
        assert c.get(f"/v1/missions/{m['id']}/artifacts/other.txt").status_code == 422


def test_decimated_legs_stay_in_the_geofence(tmp_path):
    body = small_mission(
        area={"kind": "preset", "name": "50m-5obs"},
        sensor={"range_m": 2.0},
        stop={"max_time_s": 400.0},
    )
    with client(tmp_path) as c:
        m = create(c, body)
        wps = ndjson(c, m["id"])
    inputs = build_inputs(MissionCreate.model_validate(m["request"]), m["seed"])
    n = np.array([w["north_m"] for w in wps])
    e = np.array([w["east_m"] for w in wps])
    idx = decimate(inputs.env, n, e, tolerance_m=5.0, max_points=60)
    assert idx[0] == 0 and idx[-1] == len(wps) - 1 and np.all(np.diff(idx) > 0)
    assert len(idx) < len(wps) / 10
    from shapely.geometry import LineString

    for a, b in zip(idx[:-1], idx[1:], strict=True):
        leg = LineString([(e[a], n[a]), (e[b], n[b])])
        assert inputs.env.area.covers(leg)
        assert not any(o.intersects(leg) for o in inputs.env.obstacles)


def test_plot_coverage_api(tmp_path):
    from uavchaos.planning.environment import get_preset
    from uavchaos.planning.planner import PlannerConfig, make_planner
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle
    from uavchaos.plotting import GridGeometry, plot_coverage

    env = get_preset("50m-1obs")
    p = make_planner(
        env,
        Vehicle(),
        Sensor(2.0),
        PlannerConfig(seed=1, block_steps=200),
        StopCondition(max_time_s=200.0),
    )
    blocks = list(p.blocks())
    n = np.concatenate([b.north_m for b in blocks])
    e = np.concatenate([b.east_m for b in blocks])
    out = tmp_path / "cov.png"
    plot_coverage(env, n, e, p.grid.covered, GridGeometry.of(p.grid), out, title="t")
    assert out.read_bytes()[:4] == b"\x89PNG"
    plot_coverage(env, n, e, p.grid.covered, p.grid, tmp_path / "b.png", free_mask=p.grid.free)
    geom = GridGeometry.of((0.0, 0.0, 2.0))
    assert geom.cell_m == 2.0
    assert json.dumps({"ok": True})


def test_exporters_edge_cases():
    from uavchaos.artifacts import plan_geojson, qgc_plan, waypoints_csv
    from uavchaos.planning.environment import get_preset
    from uavchaos.planning.geodesy import Origin

    env = get_preset("50m-1obs")
    one = np.array([1.0])
    assert decimate(env, one, one, 1.0).tolist() == [0]
    assert decimate(env, np.array([1.0, 2.0]), np.array([1.0, 2.0]), 1.0).tolist() == [0, 1]
    gj = plan_geojson(env, one, one)
    assert gj["features"][-1]["geometry"] == {"type": "Point", "coordinates": [1.0, 1.0]}
    assert waypoints_csv(one, one, one, -one).splitlines() == [
        "seq,t_s,north_m,east_m,down_m",
        "0,1.0,1.0,1.0,-1.0",
    ]
    origin = Origin(47.0, 8.0, 500.0)
    plan = qgc_plan(env, np.array([1.0, 10.0]), np.array([1.0, 1.0]), 20.0, origin)
    wp = plan["mission"]["items"][2]["params"]
    assert wp[4] > 47.0 and abs(wp[5] - 8.0) < 1e-3 and wp[6] == 20.0
    # a straight cut through the centre obstacle is refined, never flown as one leg
    n = np.linspace(5.0, 45.0, 401)
    e = np.concatenate([np.linspace(5.0, 45.0, 201), np.full(200, 45.0)])
    e = e[: n.size]
    idx = decimate(env, n, e, tolerance_m=100.0, max_points=3)
    from shapely.geometry import LineString

    for a, b in zip(idx[:-1], idx[1:], strict=True):
        leg = LineString([(e[a], n[a]), (e[b], n[b])])
        if not any(o.intersects(leg) for o in env.obstacles):
            continue
        assert b - a == 1  # only adjacent samples may remain (the path itself crosses)


def test_planner_failures_are_not_500(tmp_path):
    """A planner that breaks when regenerating (a library bug) gives 409 / an ended
    stream, never a 500: the factory is injected through create_app."""
    from fastapi.testclient import TestClient

    from service.config import Settings
    from service.main import create_app
    from service.runner import default_planner_factory

    calls = {"n": 0}

    def flaky(inputs):
        calls["n"] += 1
        if calls["n"] > 1:
            raise RuntimeError("boom")
        return default_planner_factory(inputs)

    app = create_app(
        Settings(db_path=tmp_path / "f.sqlite3", buffer_samples=100),
        planner_factory=flaky,
        warm=False,
    )
    with TestClient(app) as c:
        m = create(c, small_mission())
        wait_finished(c, m["id"])
        r = c.get(f"/v1/missions/{m['id']}/artifacts/plan.geojson")
        assert r.status_code == 409 and "boom" in r.json()["detail"]
        assert c.get(f"/v1/missions/{m['id']}/artifacts/waypoints.csv").status_code == 409
        assert ndjson(c, m["id"], from_seq=0, limit=10) == []  # behind the window: ends


def test_metrics_artifact_reports_coverage_and_unpredictability(tmp_path):
    from uavchaos.planning.unpredictability import prediction_error

    body = small_mission(stop={"target_coverage": None, "max_time_s": 600.0})
    with client(tmp_path) as c:
        m = create(c, body)
        done = wait_finished(c, m["id"])
        r = _art(c, m["id"], "metrics.json")
        assert r.headers["content-type"] == "application/json"
        got = r.json()
        assert got["samples"] == done["total_samples"]
        assert got["coverage"] == done["progress"]["coverage"]
        assert 0 < got["covered_cells"] <= got["free_cells"]
        assert got["max_speed_ratio"] <= 1.05
        wps = ndjson(c, m["id"])
        t, n, e = (np.array([w[k] for w in wps]) for k in ("t_s", "north_m", "east_m"))
        path = float(np.hypot(np.diff(n), np.diff(e)).sum())
        assert abs(got["path_length_m"] - path) < 1e-6 * path
        pe = prediction_error(t, n, e, analog=True)
        err = got["unpredictability"]["prediction_error_30s_m"]
        assert err["constant_velocity"] == pe.cv_m and err["circle"] == pe.circle_m
        assert err["pattern_aware"] == pe.analog_m > 0
        assert got["unpredictability"]["heading_lyapunov_per_s"] is not None
        short = _art(c, m["id"], "metrics.json", max_samples=50).json()  # 5 s of plan
        assert short["samples"] == 50
        assert short["unpredictability"]["prediction_error_30s_m"]["pattern_aware"] is None
