"""Waypoint streams: NDJSON, SSE, WebSocket, resume, several clients, restart, coverage."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from starlette.websockets import WebSocketDisconnect

from service.build import build_inputs
from service.runner import checkpoint_version
from service.schemas import MissionCreate
from tests._service_fixtures import (
    ORIGIN,
    client,
    create,
    ndjson,
    ndjson_text,
    patrol_mission,
    small_mission,
    wait_finished,
)
from uavchaos.planning.coverage import coverage_curve

KEYS = {"seq", "t_s", "north_m", "east_m", "down_m"}
DYN = {"vn_mps", "ve_mps", "an_mps2", "ae_mps2"}


def _sse_events(text: str) -> list[dict[str, str]]:
    events = []
    for chunk in text.strip().split("\n\n"):
        ev: dict[str, str] = {}
        for line in chunk.splitlines():
            k, _, v = line.partition(": ")
            ev[k] = v
        events.append(ev)
    return events


def test_ndjson_default_and_fields(tmp_path):
    with client(tmp_path) as c:
        m = create(c, small_mission(origin=ORIGIN))
        wps = ndjson(c, m["id"], limit=50)
        assert [w["seq"] for w in wps] == list(range(50))
        assert set(wps[0]) == KEYS | {"lat", "lon", "alt_m"} | DYN
        assert all(w["down_m"] == -15.0 for w in wps)
        assert np.all(np.diff([w["t_s"] for w in wps]) > 0)
        # the default multicopter starts at rest and keeps within its limits
        assert wps[0]["vn_mps"] == wps[0]["ve_mps"] == 0.0
        assert max(math.hypot(w["vn_mps"], w["ve_mps"]) for w in wps) <= 2.0 + 1e-9
        assert max(math.hypot(w["an_mps2"], w["ae_mps2"]) for w in wps) <= 3.0 + 1e-9
        local = create(c, small_mission())
        assert set(ndjson(c, local["id"], limit=3)[0]) == KEYS | DYN
        thesis = create(c, small_mission(vehicle={"speed_mps": 2.0, "model": "unicycle"}))
        assert set(ndjson(c, thesis["id"], limit=3)[0]) == KEYS


def test_finite_stream_ends_with_plan(tmp_path):
    with client(tmp_path) as c:
        m = create(c, small_mission())
        wps = ndjson(c, m["id"])
        done = wait_finished(c, m["id"])
        assert len(wps) == done["total_samples"]
        assert wps[-1]["seq"] == done["total_samples"] - 1


def test_sse_and_last_event_id_resume(tmp_path):
    with client(tmp_path) as c:
        m = create(c, small_mission())
        url = f"/v1/missions/{m['id']}/waypoints"
        r = c.get(url, params={"limit": 10}, headers={"Accept": "text/event-stream"})
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/event-stream")
        events = _sse_events(r.text)
        assert [e["id"] for e in events[:-1]] == [str(i) for i in range(10)]
        assert all(e["event"] == "waypoint" for e in events[:-1])
        assert events[-1]["event"] == "end"
        assert json.loads(events[-1]["data"]) == {"reason": "limit", "next_seq": 10}
        first = [json.loads(e["data"]) for e in events[:-1]]
        # the client dropped after id 9: resume with Last-Event-ID, lose nothing
        r2 = c.get(
            url, params={"limit": 5}, headers={"Accept": "text/event-stream", "Last-Event-ID": "9"}
        )
        resumed = [json.loads(e["data"]) for e in _sse_events(r2.text)[:-1]]
        assert [w["seq"] for w in resumed] == list(range(10, 15))
        whole = ndjson(c, m["id"], limit=15)
        assert first + resumed == whole
        bad = c.get(url, headers={"Accept": "text/event-stream", "Last-Event-ID": "abc"})
        assert bad.status_code == 422


def test_from_seq_resume_is_exact(tmp_path):
    with client(tmp_path) as c:
        m = create(c, small_mission())
        whole = ndjson_text(c, m["id"], limit=3000)
        parts = []
        for start in range(0, 3000, 700):
            parts += ndjson_text(c, m["id"], from_seq=start, limit=min(700, 3000 - start))
        assert parts == whole


def test_resume_behind_the_memory_window(tmp_path):
    """A reader older than the in-memory window regenerates from the seed: same bytes."""
    with client(tmp_path, buffer_samples=300) as c:
        m = create(c, small_mission())
        wait_finished(c, m["id"])
        late = ndjson_text(c, m["id"], from_seq=100, limit=500)
    with client(tmp_path, db_name="other.sqlite3") as c2:
        m2 = create(c2, small_mission())
        assert m2["seed"] == m["seed"]
        assert ndjson_text(c2, m2["id"], from_seq=100, limit=500) == late


def test_websocket_stream_and_resume(tmp_path):
    with client(tmp_path) as c:
        m = create(c, patrol_mission(origin=ORIGIN))
        url = f"/v1/missions/{m['id']}/ws"
        with c.websocket_connect(f"{url}?limit=20") as ws:
            got = [json.loads(ws.receive_text()) for _ in range(20)]
            end = json.loads(ws.receive_text())
        assert [w["seq"] for w in got] == list(range(20))
        assert end == {"event": "end", "reason": "limit", "next_seq": 20}
        with c.websocket_connect(f"{url}?from_seq=15&limit=10") as ws:
            again = [json.loads(ws.receive_text()) for _ in range(10)]
        assert again[:5] == got[15:]
        assert again == ndjson(c, m["id"], from_seq=15, limit=10)


def test_websocket_errors(tmp_path):
    with client(tmp_path) as c:
        with c.websocket_connect(f"/v1/missions/{'0' * 32}/ws") as ws:
            msg = json.loads(ws.receive_text())
            assert msg["event"] == "error" and msg["status"] == 404
            with pytest.raises(WebSocketDisconnect) as exc:
                ws.receive_text()
            assert exc.value.code == 4404
        m = create(c, small_mission())
        with c.websocket_connect(f"/v1/missions/{m['id']}/ws?from_seq=-1") as ws:
            assert json.loads(ws.receive_text())["status"] == 422


def test_websocket_client_disconnect_frees_slot(tmp_path):
    with client(tmp_path) as c:
        m = create(c, patrol_mission())
        with c.websocket_connect(f"/v1/missions/{m['id']}/ws") as ws:
            for _ in range(5):
                ws.receive_text()
        # endless stream, client left: the slot comes back (bounded polling)
        import time

        for _ in range(200):
            if c.get("/healthz").json()["open_streams"] == 0:
                break
            time.sleep(0.01)
        assert c.get("/healthz").json()["open_streams"] == 0


def test_patrol_is_lazy_and_endless(tmp_path):
    with client(tmp_path, lookahead_samples=500) as c:
        m = create(c, patrol_mission())
        wps = ndjson(c, m["id"], limit=2000)
        assert len(wps) == 2000
        status = c.get(f"/v1/missions/{m['id']}").json()
        assert status["status"] == "running" and status["endless"]
        # generation follows the readers (lookahead), it does not run away
        assert status["progress"]["samples"] <= 2000 + 500 + 2 * 200
        more = ndjson(c, m["id"], from_seq=20_000, limit=10)
        assert [w["seq"] for w in more] == list(range(20_000, 20_010))
        # coverage is re-armed as the patrol goes: laps are counted
        assert c.get(f"/v1/missions/{m['id']}").json()["progress"]["laps"] >= 1


def test_several_clients_get_the_same_waypoints(tmp_path):
    with client(tmp_path) as c:
        m = create(c, patrol_mission())
        a = ndjson_text(c, m["id"], limit=1500)
        with c.websocket_connect(f"/v1/missions/{m['id']}/ws?limit=1500") as ws:
            b = [ws.receive_text() for _ in range(1500)]
        r = c.get(
            f"/v1/missions/{m['id']}/waypoints",
            params={"limit": 1500},
            headers={"Accept": "text/event-stream"},
        )
        sse = [e["data"] for e in _sse_events(r.text) if e.get("event") == "waypoint"]
        assert a == b == sse


def test_restart_keeps_missions_and_resumes_same_waypoints(tmp_path):
    with client(tmp_path) as c:
        fin = create(c, small_mission())
        pat = create(c, patrol_mission())
        fin_head = ndjson_text(c, fin["id"], limit=400)
        pat_head = ndjson_text(c, pat["id"], limit=400)
        wait_finished(c, fin["id"])
        before = c.get(f"/v1/missions/{fin['id']}").json()
    # a new process on the same SQLite file
    with client(tmp_path) as c:
        ids = {m["id"] for m in c.get("/v1/missions").json()["items"]}
        assert ids == {fin["id"], pat["id"]}
        after = c.get(f"/v1/missions/{fin['id']}").json()
        assert after["status"] == "completed"
        assert after["progress"] == before["progress"]
        assert after["total_samples"] == before["total_samples"]
        assert c.get(f"/v1/missions/{pat['id']}").json()["status"] == "running"
        assert ndjson_text(c, fin["id"], from_seq=200, limit=200) == fin_head[200:]
        assert ndjson_text(c, pat["id"], from_seq=200, limit=200) == pat_head[200:]
        last = json.loads(pat_head[-1])
        nxt = ndjson(c, pat["id"], from_seq=last["seq"] + 1, limit=1)[0]
        assert nxt["seq"] == 400 and nxt["t_s"] > last["t_s"]


def test_cancel_ends_open_and_new_streams(tmp_path):
    with client(tmp_path) as c:
        m = create(c, patrol_mission())
        ndjson(c, m["id"], limit=100)
        total = c.post(f"/v1/missions/{m['id']}/cancel").json()["total_samples"]
        wps = ndjson(c, m["id"], from_seq=max(0, total - 5))
        assert wps[-1]["seq"] == total - 1
        assert ndjson(c, m["id"], from_seq=total) == []


def test_stream_limits_429(tmp_path):
    with client(tmp_path, max_open_streams=1, max_stream_rate_wps=1000.0) as c:
        m = create(c, patrol_mission())
        url = f"/v1/missions/{m['id']}/waypoints"
        assert c.get(url, params={"rate_wps": 5000}).status_code == 429
        with c.websocket_connect(f"/v1/missions/{m['id']}/ws?rate_wps=1000") as ws:
            ws.receive_text()
            r = c.get(url, params={"limit": 1})
            assert r.status_code == 429
            assert "streams open" in r.json()["detail"][0]["msg"]
        paced = ndjson(c, m["id"], limit=30, rate_wps=500)
        assert len(paced) == 30


def test_streamed_coverage_matches_reported(tmp_path):
    """Coverage recomputed independently from the streamed waypoints (the objective in
    uavchaos.planning.coverage) equals what the service reports, within 1 %."""
    body = small_mission(
        area={"kind": "preset", "name": "50m-1obs"},
        sensor={"range_m": 2.0},
        stop={"target_coverage": 0.7},
    )
    with client(tmp_path) as c:
        m = create(c, body)
        wps = ndjson(c, m["id"])
        done = wait_finished(c, m["id"])
    assert len(wps) == done["total_samples"]
    inputs = build_inputs(MissionCreate.model_validate(done["request"]), done["seed"])
    north = np.array([w["north_m"] for w in wps])
    east = np.array([w["east_m"] for w in wps])
    independent = float(coverage_curve(inputs.env, inputs.sensor, north, east)[-1])
    reported = done["progress"]["coverage"]
    assert reported >= 0.7
    assert abs(independent - reported) <= 0.01


@pytest.mark.parametrize(
    "planner",
    [
        {"seed": 11},
        {"seed": 12, "transit": "logistic", "techniques": ["orientation", "zoning"], "c": 1.0},
        {"seed": 13, "system": "henon", "index": 1},
    ],
)
def test_planner_copy_generates_the_same_samples(planner):
    """Private readers use copies of a pristine planner: they must equal a fresh one."""
    from service.runner import clone_planner, default_planner_factory

    body = MissionCreate.model_validate(
        small_mission(
            area={"kind": "preset", "name": "50m-5obs"}, planner=planner, stop={"patrol": True}
        )
    )
    inputs = build_inputs(body, planner["seed"])
    template = default_planner_factory(inputs)

    def take(p, n_blocks=40):
        out = []
        for k, b in enumerate(p.blocks()):
            out.append(np.column_stack([b.t_s, b.north_m, b.east_m, b.coverage]))
            if k >= n_blocks:
                break
        return np.concatenate(out)

    a = take(clone_planner(template))
    b = take(clone_planner(template))
    fresh = take(default_planner_factory(inputs))
    assert a.tobytes() == b.tobytes() == fresh.tobytes()


# ------------------------------------------------------------------------ checkpoints
def test_reader_behind_the_window_starts_at_a_checkpoint(tmp_path):
    """Behind the memory window a reader regenerates from the nearest planner
    checkpoint, not from seq 0: same bytes as the live stream."""
    with client(tmp_path, buffer_samples=300, checkpoint_samples=500) as c:
        m = create(c, patrol_mission())
        whole = ndjson_text(c, m["id"], limit=6000)
        runner = c.app.state.registry.peek(m["id"])
        seqs = [s for s, _ in runner._ckpts]
        assert len(seqs) >= 5 and seqs == sorted(seqs) and seqs[0] >= 500
        start, _ = runner.checkpoint_at(3200)
        assert 2000 < start <= 3200
        assert runner.private_reader(3200).start_seq == start
        assert ndjson_text(c, m["id"], from_seq=3200, limit=400) == whole[3200:3600]
        assert ndjson_text(c, m["id"], from_seq=10, limit=50) == whole[10:60]  # before any


def test_checkpoints_thin_out_when_full(tmp_path):
    with client(tmp_path, buffer_samples=300, checkpoint_samples=200, max_checkpoints=4) as c:
        m = create(c, patrol_mission())
        whole = ndjson_text(c, m["id"], limit=8000)
        runner = c.app.state.registry.peek(m["id"])
        seqs = [s for s, _ in runner._ckpts]
        assert 2 <= len(seqs) <= 4
        assert runner._ckpt_every > 200  # spaced wider after thinning
        s0 = max(s for s in seqs if s < 7800)
        assert ndjson_text(c, m["id"], from_seq=s0 + 7, limit=100) == whole[s0 + 7 : s0 + 107]


def test_restarted_patrol_continues_from_its_stored_checkpoint(tmp_path):
    settings = dict(
        checkpoint_samples=500, progress_interval_s=0.0, buffer_samples=400, lookahead_samples=200
    )
    with client(tmp_path, **settings) as c:
        m = create(c, patrol_mission())
        whole = ndjson_text(c, m["id"], limit=5000)
        stored = c.app.state.store.checkpoints(m["id"], checkpoint_version())
        assert 1 <= len(stored) <= 4  # the latest ones only (stored_checkpoints)
    with client(tmp_path, **settings) as c:
        runner = c.app.state.registry.peek(m["id"])
        assert runner is not None and runner.status == "running"
        # generation resumed at a stored checkpoint, not at 0
        latest = max(s for s, _ in stored)
        assert 3000 < latest < 5000
        n = 5000 - latest
        assert ndjson_text(c, m["id"], from_seq=latest, limit=n) == whole[latest:]
        assert min(b.start for b in runner.window) >= min(s for s, _ in stored)
        # older seqs: regenerated (from the seed or an older checkpoint), same bytes
        assert ndjson_text(c, m["id"], from_seq=1000, limit=200) == whole[1000:1200]
        nxt = ndjson(c, m["id"], from_seq=5000, limit=1)[0]
        assert nxt["seq"] == 5000 and nxt["t_s"] > json.loads(whole[-1])["t_s"]


def test_stored_checkpoints_of_another_version_are_ignored(tmp_path):
    settings = dict(checkpoint_samples=500, progress_interval_s=0.0)
    with client(tmp_path, **settings) as c:
        m = create(c, patrol_mission())
        whole = ndjson_text(c, m["id"], limit=3000)
        store = c.app.state.store
        stored = store.checkpoints(m["id"], checkpoint_version())
        assert stored
        for k, (seq, _blob) in enumerate(stored):  # another version's, or unreadable
            version = "other-version" if k % 2 else checkpoint_version()
            store.put_checkpoint(m["id"], seq, version, b"not a pickle", 4)
    with client(tmp_path, **settings) as c:
        assert ndjson_text(c, m["id"], from_seq=2500, limit=300) == whole[2500:2800]


def test_checkpoint_memory_is_bounded_by_the_budget(tmp_path):
    # a 20 m x 20 m area at 2 m cells is tiny: a budget of 0.2 MiB still allows a few
    settings = dict(buffer_samples=300, checkpoint_samples=200, checkpoint_budget_mib=0.2)
    with client(tmp_path, **settings) as c:
        m = create(c, patrol_mission())
        whole = ndjson_text(c, m["id"], limit=6000)
        runner = c.app.state.registry.peek(m["id"])
        cap = runner._max_checkpoints(runner._ckpts[-1][1])
        assert 2 <= cap < 32  # (64 KiB + the map) per checkpoint: 3 fit in 0.2 MiB
        assert 2 <= len(runner._ckpts) <= cap
        s0 = max(s for s, _ in runner._ckpts if s < 5800)
        assert ndjson_text(c, m["id"], from_seq=s0 + 3, limit=100) == whole[s0 + 3 : s0 + 103]
