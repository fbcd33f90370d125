"""Service integration: POST/GET/DELETE /v1/missions/{id}/flights against the mock."""

from __future__ import annotations

import time

import pytest

from tests._mavlink_helpers import free_udp_port, start_mock
from tests._service_fixtures import ORIGIN, client, create, small_mission


def _mission(max_time_s: float) -> dict:
    return small_mission(
        origin=ORIGIN,
        vehicle={"speed_mps": 5.0, "altitude_m": 4.0},
        sensor={"range_m": 2.0},
        stop={"target_coverage": None, "max_time_s": max_time_s},
    )


def _poll(c, url: str, pred, tries: int = 600) -> dict:
    f: dict = {}
    for _ in range(tries):
        f = c.get(url).json()
        if pred(f):
            return f
        time.sleep(0.05)
    raise AssertionError(f"condition not met; last state {f}")


@pytest.mark.timeout(120)
def test_fly_a_mission_and_end_another_from_the_service(tmp_path) -> None:
    """Two flights at once: one flies its mission to the end and lands, the other is
    ended early with DELETE and returns to launch."""
    px4, px4_url = start_mock("px4", port=free_udp_port())
    ardu, ardu_url = start_mock("ardupilot", params={"RTL_ALT": 500.0})
    try:
        with client(tmp_path) as c:
            m1 = create(c, _mission(4.0))
            m2 = create(c, _mission(60.0))
            r = c.post(
                f"/v1/missions/{m1['id']}/flights", json={"connection": px4_url, "rate_hz": 20}
            )
            assert r.status_code == 201, r.text
            f1 = r.json()
            r = c.post(
                f"/v1/missions/{m2['id']}/flights",
                json={"connection": ardu_url, "end_action": "rtl"},
            )
            assert r.status_code == 201, r.text
            f2 = r.json()
            url1 = f"/v1/missions/{m1['id']}/flights/{f1['id']}"
            url2 = f"/v1/missions/{m2['id']}/flights/{f2['id']}"
            # flight 2: wait until it flies the plan, then end it
            _poll(c, url2, lambda f: f["phase"] == "mission" and f["plan_t_s"] > 0.5)
            assert c.delete(url2).status_code == 202
            # flight 1: live state while flying, then the end
            flying = _poll(c, url1, lambda f: f["phase"] == "mission" and f["mode"] == "OFFBOARD")
            assert flying["link_up"] and flying["armed"]
            assert flying["autopilot"] == "px4" and flying["position"] is not None
            done = _poll(c, url1, lambda f: f["status"] in ("completed", "failed"))
            assert done["status"] == "completed", done
            assert done["coverage"] > 0.05
            assert done["setpoints_sent"] > 20 and done["setpoints_blocked"] == 0
            assert abs(done["position"]["lat_deg"] - px4.origin.lat_deg) < 1e-3
            # limits: the mission's (3 m/s^2) and the autopilot's MPC_ACC_HOR, the stricter
            assert done["limits"]["max_accel_mps2"] == min(3.0, px4.params["MPC_ACC_HOR"])
            assert done["limits"]["autopilot"]["max_speed_mps"] == px4.params["MPC_XY_VEL_MAX"]
            assert done["outcome"] == "completed" and done["fence_margin_m"] == 0.25
            assert done["max_excursion_m"] == 0.0 and done["fence_events"] == []
            ended = _poll(c, url2, lambda f: f["status"] != "flying")
            assert ended["status"] == "cancelled", ended
            listed = c.get(f"/v1/missions/{m1['id']}/flights").json()["items"]
            assert [x["id"] for x in listed] == [f1["id"]]
            assert c.get(f"/v1/missions/{m1['id']}/flights/{f2['id']}").status_code == 404
    finally:
        px4.close()
        ardu.close()
    assert any(e.detail == "AUTO.LAND by command" for e in px4.events)
    assert any(e.detail == "RTL by command" for e in ardu.events)


def test_flight_input_errors(tmp_path) -> None:
    with client(tmp_path) as c:
        m = create(c, _mission(5.0))
        base = f"/v1/missions/{m['id']}/flights"
        assert c.post(base, json={"connection": "bogus"}).status_code == 422
        assert (
            c.post(base, json={"connection": "udpin://127.0.0.1:1", "rate_hz": 99}).status_code
            == 422
        )
        assert (
            c.post(
                "/v1/missions/" + "0" * 32 + "/flights", json={"connection": "udpin://127.0.0.1:1"}
            ).status_code
            == 404
        )
        for bad, field in (
            ({"fence_margin_m": 2.0}, "fence_margin_m"),  # not below the 0.5 m edge offset
            ({"max_accel_mps2": 0}, "max_accel_mps2"),
            ({"max_jerk_mps3": -1}, "max_jerk_mps3"),
            ({"fence_action": "crash"}, "fence_action"),
        ):
            r = c.post(base, json={"connection": "udpin://127.0.0.1:1", **bad})
            assert r.status_code == 422 and field in r.text, (bad, r.text)
        patrol = create(c, small_mission(stop={"patrol": True}))
        r = c.post(f"/v1/missions/{patrol['id']}/flights", json={"connection": "udp://:1"})
        assert r.status_code == 422 and "endless" in r.text


@pytest.mark.timeout(90)
def test_signing_key_from_settings_flies_a_signed_vehicle(tmp_path) -> None:
    key = bytes(range(32))
    ap, url = start_mock("px4", signing_key=key)
    try:
        with client(tmp_path, mavlink_signing_key_hex=key.hex()) as c:
            m = create(c, _mission(3.0))
            f = c.post(f"/v1/missions/{m['id']}/flights", json={"connection": url}).json()
            furl = f"/v1/missions/{m['id']}/flights/{f['id']}"
            done = _poll(c, furl, lambda f: f["status"] in ("completed", "failed"))
            assert done["status"] == "completed", done
            assert done["setpoints_sent"] > 0
    finally:
        ap.close()
    # every message the signed mock accepted was signed by the service's key
    assert ap.received and all(r.msg.get_signed() for r in ap.received)


def test_bad_signing_key_in_settings_is_refused(tmp_path) -> None:
    from pydantic import ValidationError

    from service.config import Settings

    with pytest.raises(ValidationError):
        Settings(db_path=tmp_path / "x.sqlite3", mavlink_signing_key_hex="zz")


@pytest.mark.timeout(120)
def test_flights_are_kept_in_the_database_across_a_restart(tmp_path) -> None:
    px4, px4_url = start_mock("px4", port=free_udp_port())
    try:
        with client(tmp_path) as c:
            m = create(c, _mission(3.0))
            r = c.post(f"/v1/missions/{m['id']}/flights", json={"connection": px4_url})
            assert r.status_code == 201, r.text
            f = r.json()
            url = f"/v1/missions/{m['id']}/flights/{f['id']}"
            done = _poll(c, url, lambda x: x["status"] in ("completed", "failed"))
            assert done["status"] == "completed", done
            # a flight an earlier process left in the air (it died mid-flight)
            c.app.state.store.put_flight(
                "00000000000000aa", m["id"], "flying", {**done, "id": "00000000000000aa",
                                                        "status": "flying", "error": None},
            )  # fmt: skip
    finally:
        px4.close()
    with client(tmp_path) as c:  # a new process on the same SQLite file
        items = c.get(f"/v1/missions/{m['id']}/flights").json()["items"]
        assert [x["id"] for x in items] == [f["id"], "00000000000000aa"]
        again = c.get(url).json()
        assert again["status"] == "completed"
        assert again["coverage"] == done["coverage"]
        assert again["setpoints_sent"] == done["setpoints_sent"]
        lost = c.get(f"/v1/missions/{m['id']}/flights/00000000000000aa").json()
        assert lost["status"] == "failed"
        assert lost["error"] == "the service stopped during the flight"
        assert c.delete(url).json()["status"] == "completed"  # over: nothing to end
        assert c.get(f"/v1/missions/{m['id']}/flights/00000000000000bb").status_code == 404


@pytest.mark.timeout(120)
def test_default_mission_flies_multicopter_with_feedforward_and_fence_metrics(tmp_path) -> None:
    """A default service mission (vehicle.model multicopter) at 10 m/s flown by the mock's
    PX4 cascade: position+velocity+acceleration setpoints (0x0C00), the predictive fence
    on, no fence events; metrics.json carries the latest flight's excursion and fence
    events (null before any flight)."""
    from sitl_mock import VehicleLimits
    from uavchaos.mavlink.vehicle import POSITION_VELOCITY_ACCEL_MASK

    airframe = VehicleLimits(
        max_speed_mps=15.0, max_accel_mps2=4.0, max_climb_mps=8.0, max_descent_mps=6.0
    )
    ap, url = start_mock(
        "px4", limits=airframe, dynamics="cascade", params={"MPC_XY_VEL_MAX": 15.0}
    )
    body = small_mission(
        origin=ORIGIN,
        area={"kind": "rectangle", "width_east_m": 50.0, "height_north_m": 40.0},
        vehicle={"speed_mps": 10.0, "altitude_m": 4.0},
        sensor={"range_m": 2.0},
        stop={"target_coverage": None, "max_time_s": 8.0},
    )
    try:
        with client(tmp_path) as c:
            m = create(c, body)
            assert m["request"]["vehicle"]["model"] == "multicopter"
            metrics_url = f"/v1/missions/{m['id']}/artifacts/metrics.json"
            assert c.get(metrics_url).json()["flight"] is None
            r = c.post(f"/v1/missions/{m['id']}/flights", json={"connection": url, "rate_hz": 20})
            assert r.status_code == 201, r.text
            furl = f"/v1/missions/{m['id']}/flights/{r.json()['id']}"
            done = _poll(c, furl, lambda f: f["status"] in ("completed", "failed"), tries=1600)
            assert done["status"] == "completed", done
            assert done["feedforward"] == "velocity+acceleration" and done["predictive_fence"]
            assert done["fence_events"] == [] and done["max_excursion_m"] <= 0.3
            flight = c.get(metrics_url).json()["flight"]
    finally:
        ap.close()
    masks = {r.msg.type_mask for r in ap.received_of("SET_POSITION_TARGET_LOCAL_NED")}
    assert POSITION_VELOCITY_ACCEL_MASK in masks
    assert flight["id"] == done["id"] and flight["status"] == "completed"
    assert flight["max_excursion_m"] == done["max_excursion_m"]
    assert flight["fence_events_count"] == 0 and flight["fence_events"] == []
    assert flight["predictive_fence"] and flight["feedforward"] == "velocity+acceleration"
