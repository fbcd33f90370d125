"""The learned intruder in a mission's metrics.json, with its per-configuration cache
(service/intruder.py; issue 14)."""

from __future__ import annotations

import pytest

import service.intruder as si
from tests._service_fixtures import (
    client,
    create,
    finished_metrics,
    small_mission,
)

SEEDS = [3, 4, 5, 6]  # training seeds (settings); missions use 5 (among them) and 8


def _body(seed: int, **over):
    # a tiny area, short flights: 200 s of plan at 1 m/s (the 60 s horizon has targets)
    body = {
        "area": {"kind": "rectangle", "width_east_m": 16.0, "height_north_m": 16.0},
        "sensor": {"range_m": 1.0},
        "vehicle": {"speed_mps": 1.0, "altitude_m": 10.0, "model": "unicycle"},
        "planner": {"seed": seed, "block_steps": 200},
        "stop": {"target_coverage": None, "max_time_s": 200.0},
        "metrics": {"learned_intruder": True},
    }
    return small_mission(**{**body, **over})


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("intruder")
    cache = tmp / "models"
    before = si.TRAININGS
    with client(tmp, intruder_cache_dir=cache, intruder_train_seeds=SEEDS) as c:
        first = finished_metrics(c, create(c, _body(8))["id"])
        after_first = si.TRAININGS
        files = sorted(cache.glob("*.pkl"))
        stats = [(f.stat().st_ino, f.stat().st_size, f.stat().st_mtime_ns) for f in files]
        second = finished_metrics(c, create(c, _body(8, name="again"))["id"])
        after_second = si.TRAININGS
        stats2 = [(f.stat().st_ino, f.stat().st_size, f.stat().st_mtime_ns) for f in files]
        own = finished_metrics(c, create(c, _body(5))["id"])  # its seed is a configured one
        plain = finished_metrics(c, create(c, _body(8, metrics={}))["id"])
        yield {
            "first": first["learned_intruder"],
            "second": second["learned_intruder"],
            "own": own["learned_intruder"],
            "plain": plain,
            "trainings": (after_first - before, after_second - after_first),
            "files": files,
            "stats": (stats, stats2),
            "cache": cache,
        }


def test_section_per_horizon_on_the_missions_own_track(runs):
    sec = runs["first"]
    assert sec["train_seeds"] == SEEDS and sec["test_seed"] == 8
    assert [h["horizon_s"] for h in sec["horizons"]] == [10.0, 30.0, 60.0]
    for h in sec["horizons"]:
        assert h["error_m"] >= 0 and h["stay_m"] > 0
        assert h["error_over_stay"] == pytest.approx(h["error_m"] / h["stay_m"])
        assert h["learner"] in h["errors_m"]
        assert h["error_m"] == min(h["errors_m"].values())
    assert sec["train_rows"] > 100 and sec["cached"] is False


def test_not_there_unless_asked(runs):
    assert "learned_intruder" not in runs["plain"]
    assert "unpredictability" in runs["plain"]


def test_same_configuration_hits_the_cache(runs):
    assert runs["trainings"] == (1, 0)
    assert len(runs["files"]) == 1
    (before,), (after,) = runs["stats"]
    assert before[:2] == after[:2]  # not rewritten: same inode and size
    assert after[2] >= before[2]  # read: marked used (the cache's LRU order)
    sec = runs["second"]
    assert sec["cached"] is True
    assert sec["configuration"] == runs["first"]["configuration"]
    assert sec["horizons"] == runs["first"]["horizons"]  # same model, same plan


def test_the_missions_seed_is_never_a_training_seed(runs):
    own = runs["own"]
    assert own["test_seed"] == 5 and 5 not in own["train_seeds"]
    assert own["train_seeds"] == [3, 4, 6]
    assert own["configuration"] != runs["first"]["configuration"]  # its own model
    assert len(list(runs["cache"].glob("*.pkl"))) == 2


def test_key_ignores_the_seed_and_follows_the_configuration(tmp_path):
    from service.build import build_inputs
    from service.schemas import MissionCreate

    def key(body, seed):
        return si.configuration_key(build_inputs(MissionCreate(**body), seed), SEEDS, 3000.0)

    base = _body(8)
    assert key(base, 8) == key(base, 9)
    faster = _body(8, vehicle={"speed_mps": 2.0, "altitude_m": 10.0, "model": "unicycle"})
    assert key(faster, 8) != key(base, 8)
    other = _body(8, planner={"seed": 8, "block_steps": 200, "system": "lorenz"})
    assert key(other, 8) != key(base, 8)
    inputs = build_inputs(MissionCreate(**base), 8)
    # the cap counts when it shortens the training flights (the mission stops at 200 s)
    assert si.configuration_key(inputs, SEEDS, 1000.0) == key(base, 8)
    assert si.configuration_key(inputs, SEEDS, 100.0) != key(base, 8)
    assert si.training_stop(inputs, 100.0).max_time_s == 100.0
    assert si.configuration_key(inputs, SEEDS[:3], 3000.0) != key(base, 8)


@pytest.mark.parametrize(
    "metrics, loc",
    [
        ({"learned_intruder": "maybe"}, ["body", "metrics", "learned_intruder"]),
        ({"learned": True}, ["body", "metrics", "learned"]),
        ("yes", ["body", "metrics"]),
    ],
)
def test_bad_metrics_values_are_422s_naming_the_field(tmp_path, metrics, loc):
    with client(tmp_path) as c:
        r = c.post("/v1/missions", json=_body(8, metrics=metrics))
        assert r.status_code == 422, r.text
        assert any(d["loc"] == loc for d in r.json()["detail"]), r.text


def test_a_shared_fleet_mission_cannot_ask_for_it(tmp_path):
    # a partition fleet can: tests/test_service_fleet_intruder.py
    with client(tmp_path) as c:
        r = c.post("/v1/missions", json=_body(8, vehicles=[{}, {}], fleet={"strategy": "shared"}))
        assert r.status_code == 422, r.text
        assert "metrics.learned_intruder" in r.text


def test_settings_bound_the_training():
    from pydantic import ValidationError

    from service.config import Settings

    with pytest.raises(ValidationError):
        Settings(intruder_train_seeds=[])
    with pytest.raises(ValidationError):
        Settings(intruder_max_train_s=10.0)
