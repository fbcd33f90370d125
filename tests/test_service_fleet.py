"""Fleet missions in the service (issue 12, item 4): request, streams, resume, restart,
per-key visibility, artifacts and bad input."""

from __future__ import annotations

import io
import json
import pickle
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image
from starlette.websockets import WebSocketDisconnect

from service.build import build_inputs
from service.fleet import make_fleet_planner
from service.runner import checkpoint_version
from service.schemas import MissionCreate
from tests._service_fixtures import ORIGIN, client, create, ndjson, ndjson_text, wait_finished
from uavchaos.planning.coverage import CoverageGrid
from uavchaos.planning.fleet import FleetPlanner
from uavchaos.plotting import track_colours

FIELD = {"kind": "rectangle", "width_east_m": 30.0, "height_north_m": 30.0}
A = {"X-API-Key": "key-a"}
B = {"X-API-Key": "key-b"}


def fleet_mission(vehicles=None, **over):
    """Three vehicles over a 30 m field (vehicle 2 faster), finite, fixed seed."""
    body = {
        "name": "fleet",
        "area": dict(FIELD),
        "sensor": {"range_m": 2.0},
        "vehicle": {"speed_mps": 2.0, "altitude_m": 15.0},
        "planner": {"seed": 7, "block_steps": 200},
        "stop": {"target_coverage": 0.8},
        "vehicles": [{}, {}, {"speed_mps": 3.0}] if vehicles is None else vehicles,
    }
    body.update(over)
    return body


def fleet_patrol(**over):
    return fleet_mission(stop={"patrol": True, "rearm_coverage": 0.5}, **over)


def vehicle_lines(c, mid, k, headers=None, **params):
    with c.stream(
        "GET", f"/v1/missions/{mid}/vehicles/{k}/waypoints", params=params, headers=headers or {}
    ) as r:
        assert r.status_code == 200, r.read()
        return [line for line in r.iter_lines() if line]


def test_fleet_mission_streams_every_vehicle(tmp_path):
    with client(tmp_path) as c:
        m = create(c, fleet_mission())
        assert len(m["links"]["vehicles"]) == 3
        assert "mission.plan" not in m["links"]["artifacts"]
        wps = ndjson(c, m["id"])
        done = wait_finished(c, m["id"])
        assert done["status"] == "completed" and len(wps) == done["total_samples"]
        assert [w["seq"] for w in wps] == list(range(len(wps)))
        t = np.array([w["t_s"] for w in wps])
        assert np.all(np.diff(t) >= 0)  # one time-ordered stream
        assert list(wps[0])[:3] == ["seq", "vehicle", "t_s"]
        prog = done["progress"]
        assert prog["coverage"] == pytest.approx(0.8, abs=1e-9)
        assert [v["vehicle"] for v in prog["vehicles"]] == [0, 1, 2]
        assert sum(v["samples"] for v in prog["vehicles"]) == len(wps)
        # layers: vehicle k flies at 15 + 5 k m
        assert [v["altitude_m"] for v in prog["vehicles"]] == [15.0, 20.0, 25.0]
        for k in range(3):
            mine = [w for w in wps if w["vehicle"] == k]
            assert {w["down_m"] for w in mine} == {-(15.0 + 5 * k)}
            own = [json.loads(line) for line in vehicle_lines(c, m["id"], k)]
            assert [w["seq"] for w in own] == list(range(len(mine)))
            assert [{**w, "seq": 0} for w in own] == [{**w, "seq": 0} for w in mine]
            assert len(own) == prog["vehicles"][k]["samples"]
            # resume a vehicle's stream: exactly the rest
            tail = vehicle_lines(c, m["id"], k, from_seq=100, limit=50)
            assert [json.loads(x)["seq"] for x in tail] == list(range(100, 150))
            assert [json.loads(x) for x in tail] == own[100:150]
        # the combined coverage, recounted independently from the streamed waypoints
        inputs = build_inputs(MissionCreate.model_validate(m["request"]), m["seed"])
        grid = CoverageGrid(inputs.env, inputs.sensor)
        for k in range(3):
            mine = [w for w in wps if w["vehicle"] == k]
            grid.add_path(np.array([w["north_m"] for w in mine]), [w["east_m"] for w in mine])
        assert grid.fraction == pytest.approx(prog["coverage"], abs=0.01)


def test_vehicle_stream_sse_and_websocket(tmp_path):
    with client(tmp_path) as c:
        m = create(c, fleet_patrol())
        url = f"/v1/missions/{m['id']}/vehicles/1"
        ref = vehicle_lines(c, m["id"], 1, limit=30)
        r = c.get(f"{url}/waypoints", params={"limit": 10}, headers={"Accept": "text/event-stream"})
        events = [e for e in r.text.strip().split("\n\n")]
        assert events[0].startswith("id: 0\nevent: waypoint\ndata: ")
        assert [e.split("data: ", 1)[1] for e in events[:-1]] == ref[:10]
        assert json.loads(events[-1].split("data: ", 1)[1]) == {"reason": "limit", "next_seq": 10}
        r = c.get(
            f"{url}/waypoints",
            params={"limit": 5},
            headers={"Accept": "text/event-stream", "Last-Event-ID": "9"},
        )
        assert [e.split("data: ", 1)[1] for e in r.text.strip().split("\n\n")[:-1]] == ref[10:15]
        with c.websocket_connect(f"{url}/ws?from_seq=15&limit=15") as ws:
            got = [ws.receive_text() for _ in range(15)]
            assert json.loads(ws.receive_text()) == {
                "event": "end",
                "reason": "limit",
                "next_seq": 30,
            }
        assert got == ref[15:30]
        with c.websocket_connect(f"/v1/missions/{m['id']}/vehicles/3/ws") as ws:
            assert json.loads(ws.receive_text())["status"] == 404
            with pytest.raises(WebSocketDisconnect) as exc:
                ws.receive_text()
            assert exc.value.code == 4404


def test_one_vehicle_missions_unchanged(tmp_path):
    with client(tmp_path) as c:
        body = fleet_mission()
        del body["vehicles"]
        m = create(c, body)
        assert not {"vehicles", "deconfliction", "fleet"} & set(m["request"])
        assert m["progress"]["vehicles"] is None and m["links"]["vehicles"] is None
        assert "vehicle" not in ndjson(c, m["id"], limit=1)[0]
        r = c.get(f"/v1/missions/{m['id']}/vehicles/0/waypoints")
        assert r.status_code == 404 and r.json()["detail"][0]["loc"] == ["path", "vehicle"]


def test_fleet_semantics_of_the_cli(tmp_path):
    """Unset keys take the mission's vehicle / sensor; vehicle 0 starts at the mission's
    start, the others spread (as ``uavchaos plan --fleet``); given starts are kept."""
    body = fleet_mission(
        start={"north_m": 2.0, "east_m": 2.0},
        vehicles=[{}, {"sensing_range_m": 3.0, "start_ne": [28.0, 28.0]}, {"speed_mps": 3.0}],
    )
    inputs = build_inputs(MissionCreate.model_validate(body), 7)
    specs = inputs.fleet.specs
    assert [s.start_ne for s in specs][:2] == [(2.0, 2.0), (28.0, 28.0)]
    assert [s.vehicle.speed_mps for s in specs] == [2.0, 2.0, 3.0]
    assert [s.sensor.range_m for s in specs] == [2.0, 3.0, 2.0]
    assert {s.vehicle.model for s in specs} == {"multicopter"}
    assert inputs.fleet.deconfliction.policy == "layers"
    with client(tmp_path) as c:
        m = create(c, body)
        # stored as given (unset keys stay unset), and it builds again the same way
        assert m["request"]["vehicles"][1] == {"sensing_range_m": 3.0, "start_ne": [28.0, 28.0]}
        again = build_inputs(MissionCreate.model_validate(m["request"]), m["seed"])
        assert again.fleet.specs == specs


def test_checkpoints_resume_same_bytes(tmp_path):
    """Readers behind the window regenerate from fleet checkpoints: same bytes, for the
    mission's stream and every vehicle's."""
    settings = dict(checkpoint_samples=600, buffer_samples=400, progress_interval_s=0.0)
    with client(tmp_path, **settings) as c:
        m = create(c, fleet_mission())
        whole = ndjson_text(c, m["id"])
        wait_finished(c, m["id"])
        runner = c.app.state.registry.peek(m["id"])
        assert len(runner._ckpts) >= 3
        for seq in (700, 1500, 2500):
            assert ndjson_text(c, m["id"], from_seq=seq, limit=300) == whole[seq : seq + 300]
        own = [[x for x in map(json.loads, whole) if x["vehicle"] == k] for k in range(3)]
        for k in range(3):
            got = [json.loads(x) for x in vehicle_lines(c, m["id"], k, from_seq=400, limit=200)]
            assert [{**w, "seq": 0} for w in got] == [{**w, "seq": 0} for w in own[k][400:600]]
            assert [w["seq"] for w in got] == list(range(400, 600))


@pytest.mark.parametrize(
    ("policy", "model", "stop"),
    [
        ("layers", "multicopter", {"target_coverage": 0.8}),
        ("horizontal", "unicycle", {"patrol": True, "rearm_coverage": 0.4, "max_time_s": 150.0}),
    ],
)
def test_fleet_checkpoint_continues_identically(policy, model, stop):
    """The library-level contract the service relies on (FleetPlanner's merge state):
    a checkpoint, pickled or not, continues with the same samples and coverage to the
    same end; the template copy generates the same plan as the original."""
    body = fleet_mission(
        deconfliction={"policy": policy},
        vehicle={"speed_mps": 2.0, "altitude_m": 15.0, "model": model},
        stop=stop,
    )
    inputs = build_inputs(MissionCreate.model_validate(body), 7)
    fm = make_fleet_planner(inputs)
    assert isinstance(fm.fp, FleetPlanner)
    template = fm.checkpoint()
    ckpts = []
    fm.checkpoint_every_samples, fm.checkpoint_sink = 500, lambda s, ck: ckpts.append((s, ck))

    def rows(planner):
        return [
            (t, v, n, e, cov)
            for b in planner.blocks()
            for t, v, n, e, cov in zip(
                b.t_s.tolist(), b.vehicle.tolist(), b.north_m.tolist(), b.east_m.tolist(),
                b.coverage.tolist(), strict=True,
            )
        ]  # fmt: skip

    full = rows(fm)
    assert rows(template) == full
    assert len(ckpts) >= 4
    for seq, ck in ckpts:
        assert sum(ck.vehicle_counts) == seq
        assert rows(pickle.loads(pickle.dumps(ck)).checkpoint()) == full[seq:]


def test_restarted_fleet_patrol_continues(tmp_path):
    settings = dict(
        checkpoint_samples=500, progress_interval_s=0.0, buffer_samples=400, lookahead_samples=200
    )
    with client(tmp_path, **settings) as c:
        m = create(c, fleet_patrol())
        whole = ndjson_text(c, m["id"], limit=3000)
        v2 = vehicle_lines(c, m["id"], 2, limit=600)
        stored = c.app.state.store.checkpoints(m["id"], checkpoint_version())
        assert stored
        latest = max(s for s, _ in stored)
        if len(whole) < latest + 300:  # (the patrol ran ahead of its reader)
            whole += ndjson_text(c, m["id"], from_seq=len(whole), limit=latest + 300 - len(whole))
        before = c.get(f"/v1/missions/{m['id']}").json()["progress"]["vehicles"]
    with client(tmp_path, **settings) as c:
        runner = c.app.state.registry.peek(m["id"])
        assert runner is not None and runner.status == "running"
        for _ in range(400):  # the producer thread starts: its first head
            if runner.head:
                break
            time.sleep(0.01)
        assert runner.head >= latest > 0  # resumed at a stored checkpoint, not at 0
        prog = c.get(f"/v1/missions/{m['id']}").json()["progress"]
        after = prog["vehicles"]  # persisted per vehicle (the database's until caught up)
        assert all(a["samples"] >= b["samples"] for a, b in zip(after, before, strict=True))
        assert sum(v["samples"] for v in after) == prog["samples"]
        n = len(whole)
        assert ndjson_text(c, m["id"], from_seq=latest, limit=n - latest) == whole[latest:]
        assert ndjson_text(c, m["id"], from_seq=100, limit=100) == whole[100:200]
        assert vehicle_lines(c, m["id"], 2, from_seq=300, limit=300) == v2[300:]
        nxt = ndjson(c, m["id"], from_seq=n, limit=1)[0]
        assert nxt["seq"] == n and nxt["t_s"] >= json.loads(whole[-1])["t_s"]


def test_fleet_missions_are_private_to_their_key(tmp_path):
    with client(tmp_path, api_keys=["key-a", "key-b"]) as c:
        m = create(c, fleet_mission(), headers=A)
        mid = m["id"]
        assert len(vehicle_lines(c, mid, 0, headers=A, limit=3)) == 3
        for url in (
            f"/v1/missions/{mid}/vehicles/0/waypoints",
            f"/v1/missions/{mid}/vehicles/0/artifacts/mission.plan",
        ):
            assert c.get(url, headers=B).status_code == 404
            assert c.get(url).status_code == 401
        with c.websocket_connect(f"/v1/missions/{mid}/vehicles/0/ws?api_key=key-b") as ws:
            assert json.loads(ws.receive_text())["status"] == 404


def test_fleet_artifacts(tmp_path):
    with client(tmp_path) as c:
        m = create(c, fleet_mission(origin=ORIGIN))
        wps = ndjson(c, m["id"])
        wait_finished(c, m["id"])
        base = f"/v1/missions/{m['id']}"
        csv = c.get(f"{base}/artifacts/waypoints.csv").text.splitlines()
        assert csv[0] == "seq,vehicle,t_s,north_m,east_m,down_m,lat,lon,alt_m"
        assert len(csv) == len(wps) + 1
        for line, w in zip(csv[1:], wps, strict=True):
            seq, veh, t = line.split(",")[:3]
            assert (int(seq), int(veh), float(t)) == (w["seq"], w["vehicle"], w["t_s"])
        gj = c.get(f"{base}/artifacts/plan.geojson").json()
        colours = track_colours(3)
        paths = [f for f in gj["features"] if f["properties"]["role"] == "path"]
        parts = [f for f in gj["features"] if f["properties"]["role"] == "part"]
        assert [p["properties"]["vehicle"] for p in paths] == [0, 1, 2]
        assert [p["properties"]["stroke"] for p in paths] == colours
        assert [p["properties"]["samples"] for p in paths] == [
            sum(w["vehicle"] == k for w in wps) for k in range(3)
        ]
        assert len(parts) == 3 and len(set(colours)) == 3
        png = Image.open(io.BytesIO(c.get(f"{base}/artifacts/coverage.png").content)).convert("RGB")
        pixels = set(png.getdata())
        for hx in colours:  # every track is drawn in its own colour
            rgb = tuple(int(hx[i : i + 2], 16) for i in (1, 3, 5))
            assert any(max(abs(a - b) for a, b in zip(p, rgb, strict=True)) < 8 for p in pixels)
        met = c.get(f"{base}/artifacts/metrics.json").json()
        assert met["coverage"] == pytest.approx(0.8) and met["samples"] == len(wps)
        assert [v["samples"] for v in met["vehicles"]] == [
            sum(w["vehicle"] == k for w in wps) for k in range(3)
        ]
        assert met["deconfliction"]["policy"] == "layers"
        r = c.get(f"{base}/artifacts/mission.plan")
        assert r.status_code == 409 and "per vehicle" in r.json()["detail"][0]["msg"]
        plan = c.get(f"{base}/vehicles/2/artifacts/mission.plan").json()
        items = plan["mission"]["items"]
        assert {i["Altitude"] for i in items} == {25.0}  # its layer
        assert plan["mission"]["cruiseSpeed"] == 3.0
        assert plan["geoFence"]["polygons"][0]["inclusion"] is True
        assert c.get(f"{base}/vehicles/3/artifacts/mission.plan").status_code == 404


def _error(c, body):
    r = c.post("/v1/missions", json=body)
    assert r.status_code == 422, r.text
    return r.json()["detail"][0]


def test_bad_fleet_input_names_the_field(tmp_path):
    obstacle = {"kind": "rectangle", "width_east_m": 6, "height_north_m": 6, "north_min_m": 12,
                "east_min_m": 12}  # fmt: skip
    cases = [
        ([], ["body", "vehicles"]),
        ([{}] * 65, ["body", "vehicles"]),
        ([{}] * 40, ["body", "vehicles"]),  # more than the area can separate
        ([{"start_ne": [15.0, 15.0]}, {}], ["body", "vehicles", 0, "start_ne"]),  # obstacle
        ([{"start": {"north_m": 14.0, "east_m": 14.0}}], ["body", "vehicles", 0, "start"]),
        ([{"start_ne": [2.0, 2.0]}, {"start_ne": [2.2, 2.2]}], ["body", "vehicles", 1, "start_ne"]),
        ([{}, {"speed_mps": -1}], ["body", "vehicles", 1, "speed_mps"]),
        ([{}, {"model": "unicycle"}], ["body", "vehicles", 1, "model"]),
        ([{}, {"wings": 2}], ["body", "vehicles", 1, "wings"]),
        ([{"start_ne": [1, 1], "start": {"north_m": 1, "east_m": 1}}], ["body", "vehicles", 0]),
        ([{"start": {"lat": 47.0, "lon": 8.0}}], ["body", "vehicles", 0, "start"]),  # no origin
    ]
    with client(tmp_path) as c:
        for vehicles, loc in cases:
            err = _error(c, fleet_mission(vehicles=vehicles, obstacles=[obstacle]))
            assert err["loc"] == loc, (vehicles[:2], err)
        err = _error(c, fleet_mission(deconfliction={"policy": "random"}))
        assert err["loc"] == ["body", "deconfliction", "policy"]
        err = _error(c, fleet_mission(deconfliction={"separation_m": 0}))
        assert err["loc"] == ["body", "deconfliction", "separation_m"]
        err = _error(c, fleet_mission(deconfliction={"separation_m": 1e6}))
        assert err["loc"][:3] == ["body", "vehicles", 0] or err["loc"] == ["body", "vehicles"]
        body = fleet_mission(deconfliction={"policy": "layers"})
        del body["vehicles"]
        assert _error(c, body)["msg"].endswith("needs vehicles (a fleet mission)")
        err = _error(c, fleet_mission(fleet={"strategy": "shared-map"}))
        assert err["loc"] == ["body", "fleet", "strategy"]
        shared = fleet_mission(fleet={"strategy": "shared"})
        err = _error(c, {**shared, "deconfliction": {"policy": "horizontal"}})
        assert err["loc"] == ["body", "deconfliction", "policy"]
        err = _error(c, fleet_mission(fleet={"lane_windows": "part"}))
        assert err["loc"] == ["body", "fleet", "lane_windows"]
        err = _error(c, fleet_mission(fleet={"goal_radius_m": -1}))
        assert err["loc"][:3] == ["body", "fleet", "goal_radius_m"]
        for bad in (5, -0.1, "steep"):
            err = _error(c, fleet_mission(fleet={"lane_window_exponent": bad}))
            assert err["loc"][:3] == ["body", "fleet", "lane_window_exponent"], err
        assert c.get("/v1/missions").json()["total"] == 0


def test_shared_strategy_mission(tmp_path):
    """The shared-map strategy: one coverage map, no fleet checkpoints (its planners share
    the map and a goal board); resume behind the window and restart regenerate from the
    request: same bytes."""
    settings = dict(checkpoint_samples=500, buffer_samples=300, progress_interval_s=0.0)
    with client(tmp_path, **settings) as c:
        m = create(c, fleet_mission(fleet={"strategy": "shared"}))
        assert m["request"]["fleet"] == {
            "strategy": "shared",
            "goal_radius_m": "auto",
            "goal_rule": "heading",
            "lane_windows": "scaled",
            "lane_window_exponent": "auto",
        }
        whole = ndjson_text(c, m["id"])
        done = wait_finished(c, m["id"])
        assert done["progress"]["coverage"] == pytest.approx(0.8)
        assert c.app.state.registry.peek(m["id"])._ckpts == []
        assert ndjson_text(c, m["id"], from_seq=200, limit=300) == whole[200:500]
        v1 = vehicle_lines(c, m["id"], 1)
        assert [json.loads(x)["vehicle"] for x in v1] == [1] * len(v1)
        assert len(v1) == done["progress"]["vehicles"][1]["samples"]
    with client(tmp_path, **settings) as c:
        assert ndjson_text(c, m["id"], from_seq=100, limit=200) == whole[100:300]
        assert vehicle_lines(c, m["id"], 1, from_seq=50, limit=50) == v1[50:100]


def test_openapi_lists_the_vehicle_resources(tmp_path):
    with client(tmp_path) as c:
        spec = c.get("/openapi.json").json()
    paths = set(spec["paths"])
    assert {
        "/v1/missions/{mission_id}/vehicles/{vehicle}/waypoints",
        "/v1/missions/{mission_id}/vehicles/{vehicle}/artifacts/{name}",
    } <= paths
    body = spec["components"]["schemas"]["MissionCreate"]["properties"]
    assert {"vehicles", "deconfliction", "fleet"} <= set(body)
    entry = spec["components"]["schemas"]["FleetVehicle"]["properties"]
    # the option declarations, under the --fleet file's keys
    assert {"speed_mps", "altitude_m", "model", "sensing_range_m", "sensor_model", "cell_m"} <= set(
        entry
    )
    assert entry["speed_mps"]["anyOf"][0]["exclusiveMinimum"] == 0
    assert entry["speed_mps"]["unit"] == "m/s"


def test_finished_fleet_mission_after_a_restart(tmp_path):
    with client(tmp_path) as c:
        m = create(c, fleet_mission())
        whole = ndjson_text(c, m["id"])
        v1 = vehicle_lines(c, m["id"], 1)
        before = wait_finished(c, m["id"])
    with client(tmp_path) as c:  # a new process on the same SQLite file
        after = c.get(f"/v1/missions/{m['id']}").json()
        assert after["status"] == "completed" and after["progress"] == before["progress"]
        assert vehicle_lines(c, m["id"], 1) == v1  # regenerated, ends at its last sample
        assert vehicle_lines(c, m["id"], 1, from_seq=len(v1)) == []
        assert ndjson_text(c, m["id"], from_seq=len(whole) - 5) == whole[-5:]


_num = st.floats(-5, 40, allow_nan=False) | st.sampled_from([0.0, 1e-9, 1e9, -1.0])
_entry = st.fixed_dictionaries(
    {},
    optional={
        "speed_mps": st.floats(0.1, 20) | st.sampled_from([0, -1, 500, None, True, "2"]),
        "sensing_range_m": st.floats(0.5, 30) | st.sampled_from([0, 1e6, None]),
        "sensor_model": st.sampled_from(["thesis", "footprint", "x"]),
        "model": st.sampled_from(["multicopter", "unicycle"]),
        "altitude_m": st.floats(-5, 100) | st.sampled_from([9999.0, 1e6]),
        "max_accel_mps2": st.floats(0.1, 10),
        "cell_m": st.sampled_from([None, 0.5, 1e-4, 50.0]),
        "start_ne": st.lists(_num, min_size=2, max_size=2) | st.sampled_from([[1], "x"]),
        "start": st.sampled_from(
            [{"north_m": 3, "east_m": 3}, {"lat": 47.0, "lon": 8.0}, {"north_m": 1}]
        ),
    },
)


@pytest.fixture(scope="module")
def fuzz_client(tmp_path_factory):
    with client(tmp_path_factory.mktemp("fuzz")) as c:
        yield c


FUZZ_STATUS: list[int] = []


@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(
    vehicles=st.lists(_entry, min_size=0, max_size=6),
    policy=st.sampled_from(["layers", "horizontal"]),
    strategy=st.sampled_from(["partition", "shared"]),
    separation_m=st.floats(0.5, 30),
    patrol=st.booleans(),
)
def test_fuzzed_fleet_requests_never_fail_the_service(
    fuzz_client, vehicles, policy, strategy, separation_m, patrol
):
    """Random fleets (bad and good): a 201, 413 or 422 naming a field, never a 500."""
    body = fleet_mission(
        vehicles=vehicles,
        obstacles=[
            {
                "kind": "rectangle",
                "width_east_m": 6,
                "height_north_m": 6,
                "north_min_m": 12,
                "east_min_m": 12,
            }
        ],  # fmt: skip
        deconfliction={"policy": policy, "separation_m": separation_m},
        fleet={"strategy": strategy},
        stop={"patrol": True} if patrol else {"target_coverage": 0.5},
    )
    c = fuzz_client
    r = c.post("/v1/missions", json=body)
    assert r.status_code in (201, 413, 422), r.text
    FUZZ_STATUS.append(r.status_code)
    if r.status_code == 201:
        mid = r.json()["id"]
        k = len(vehicles) - 1
        assert len(vehicle_lines(c, mid, k, limit=20)) == 20
        assert c.get(f"/v1/missions/{mid}/artifacts/metrics.json").status_code == 200
        c.post(f"/v1/missions/{mid}/cancel")
    else:
        assert r.json()["detail"][0]["loc"][0] == "body"


def test_the_fuzz_reached_the_planner():
    """Some fuzzed fleets were planned (the fuzz is not only schema errors)."""
    if not FUZZ_STATUS:
        pytest.skip("the fuzz test did not run")
    assert FUZZ_STATUS.count(201) >= 3, FUZZ_STATUS
