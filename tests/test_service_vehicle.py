"""Mission vehicles: limits that cannot be flown are a 422 naming the field; the default
mission flies the multicopter model."""

from __future__ import annotations

import pytest

from tests._service_fixtures import client, create, small_mission


@pytest.mark.parametrize(
    ("vehicle", "field", "words"),
    [
        ({"speed_mps": 5.0, "max_accel_mps2": 0}, "max_accel_mps2", "greater than 0"),
        ({"speed_mps": 5.0, "max_jerk_mps3": -1}, "max_jerk_mps3", "greater than 0"),
        ({"speed_mps": 15.0, "max_speed_mps": 12.0}, "speed_mps", "above the vehicle's maximum"),
        ({"speed_mps": 15.0}, "speed_mps", "too small to brake in"),
        ({"speed_mps": 5.0, "model": "blimp"}, "model", ""),
        ({"speed_mps": 5.0, "max_acel_mps2": 2}, "max_acel_mps2", ""),
    ],
)
def test_unflyable_vehicles_are_422_naming_the_field(tmp_path, vehicle, field, words):
    with client(tmp_path) as c:
        r = c.post("/v1/missions", json=small_mission(vehicle=vehicle))
        assert r.status_code == 422, r.text
        detail = r.json()["detail"][0]
        assert detail["loc"][-1] == field
        assert words in detail["msg"]
        assert c.get("/v1/missions").json()["total"] == 0  # nothing was created


def test_the_default_mission_flies_the_multicopter_model(tmp_path):
    with client(tmp_path) as c:
        m = create(c, small_mission())
        assert m["request"]["vehicle"]["model"] == "multicopter"
        assert m["request"]["vehicle"]["max_accel_mps2"] == 3.0
