"""The learned intruder in a fleet mission's metrics.json, per vehicle and for the fleet
(service/intruder.py; issue 14), and the bound of the intruder cache."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

import service.intruder as si
from service.build import build_inputs
from service.config import Settings
from service.fleet import make_fleet_planner
from service.routers.artifacts import regenerate_plan
from service.schemas import MissionCreate
from tests._service_fixtures import client, create, finished_metrics
from uavchaos.planning.fleet import vehicle_seed
from uavchaos.planning.intruder import Track
from uavchaos.planning.planner import make_planner

SEEDS = [3, 4, 8]  # training fleet seeds (settings); the missions use 8 (held out)


def _fleet(seed: int = 8, **over):
    # two vehicles splitting a 24 m x 16 m field, 200 s of plan at 1 m/s (the 60 s
    # horizon has targets); training flights of 200 s (the fleet's own stop)
    body = {
        "name": "fleet",
        "area": {"kind": "rectangle", "width_east_m": 24.0, "height_north_m": 16.0},
        "sensor": {"range_m": 1.0},
        "vehicle": {"speed_mps": 1.0, "altitude_m": 10.0, "model": "unicycle"},
        "planner": {"seed": seed, "block_steps": 200},
        "stop": {"target_coverage": None, "max_time_s": 200.0},
        "vehicles": [{}, {}],
        "metrics": {"learned_intruder": True},
    }
    body.update(over)
    return body


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fleet-intruder")
    cache = tmp / "models"
    before = si.TRAININGS
    with client(tmp, intruder_cache_dir=cache, intruder_train_seeds=SEEDS) as c:
        first = finished_metrics(c, create(c, _fleet())["id"])
        after_first = si.TRAININGS
        files = {f: (f.stat().st_ino, f.stat().st_size) for f in cache.glob("*.pkl")}
        second = finished_metrics(c, create(c, _fleet(name="again"))["id"])
        after_second = si.TRAININGS
        files2 = {f: (f.stat().st_ino, f.stat().st_size) for f in cache.glob("*.pkl")}
        plain = finished_metrics(c, create(c, _fleet(metrics={}))["id"])
        yield {
            "first": first,
            "second": second["learned_intruder"],
            "plain": plain,
            "trainings": (after_first - before, after_second - after_first),
            "files": (files, files2),
        }


def test_every_vehicle_has_its_section(runs):
    sec = runs["first"]["learned_intruder"]
    assert sec["trained_on"] == "part"
    assert [v["vehicle"] for v in sec["vehicles"]] == [0, 1]
    per = runs["first"]["vehicles"]
    for v in sec["vehicles"]:
        assert [h["horizon_s"] for h in v["horizons"]] == [10.0, 30.0, 60.0]
        for h in v["horizons"]:
            assert h["error_m"] >= 0 and h["stay_m"] > 0
            assert h["error_over_stay"] == pytest.approx(h["error_m"] / h["stay_m"])
            assert h["error_m"] == min(h["errors_m"].values())
        assert v["train_rows"] > 100 and v["cached"] is False
        assert per[v["vehicle"]]["samples"] > 0  # the fleet's own per-vehicle metrics
    # one model per vehicle: each part is its own configuration
    assert sec["vehicles"][0]["configuration"] != sec["vehicles"][1]["configuration"]


def test_the_seed_split_per_vehicle(runs):
    sec = runs["first"]["learned_intruder"]
    assert sec["train_fleet_seeds"] == [3, 4] and sec["test_fleet_seed"] == 8
    for v in sec["vehicles"]:
        k = v["vehicle"]
        assert v["test_seed"] == vehicle_seed(8, k)  # the seed vehicle k flies here
        assert v["train_seeds"] == [vehicle_seed(3, k), vehicle_seed(4, k)]
        assert v["test_seed"] not in v["train_seeds"]


def test_a_mission_seed_among_the_training_seeds_is_held_out():
    s = Settings(intruder_train_seeds=SEEDS)
    for k in range(3):
        train, test = si.vehicle_training_seeds(s, 4, k)
        assert test == vehicle_seed(4, k)
        assert train == (vehicle_seed(3, k), vehicle_seed(8, k))
        assert test not in train
    z = np.zeros(1)
    with pytest.raises(ValueError, match="training seed"):  # refused before any training
        si.score_track(build_inputs(MissionCreate(**_fleet()), 2), (1, 2), 2, z, z, z, s)


def test_the_summary_is_the_median_and_the_worst_vehicle(runs):
    sec = runs["first"]["learned_intruder"]
    for i, h in enumerate(sec["summary"]["horizons"]):
        rows = [v["horizons"][i] for v in sec["vehicles"]]
        assert h["horizon_s"] == rows[0]["horizon_s"] and h["vehicles_scored"] == 2
        for key in ("error_m", "stay_m", "error_over_stay"):
            assert h["median"][key] == pytest.approx(float(np.median([r[key] for r in rows])))
        ratios = [r["error_over_stay"] for r in rows]
        w = h["worst"]
        assert w["error_over_stay"] == min(ratios)
        assert w["vehicle"] == int(np.argmin(ratios))
        assert w["error_m"] == rows[w["vehicle"]]["error_m"]


def test_not_there_unless_asked(runs):
    assert "learned_intruder" not in runs["plain"]
    assert "vehicles" in runs["plain"] and "unpredictability" in runs["plain"]


def test_the_same_fleet_reads_the_cache(runs):
    assert runs["trainings"] == (2, 0)  # one training per vehicle, then none
    files, files2 = runs["files"]
    assert len(files) == 2 and files == files2  # not rewritten (same inode and size)
    first = runs["first"]["learned_intruder"]
    sec = runs["second"]
    assert [v["cached"] for v in sec["vehicles"]] == [True, True]
    for a, b in zip(first["vehicles"], sec["vehicles"], strict=True):
        assert a["configuration"] == b["configuration"] and a["horizons"] == b["horizons"]
    assert sec["summary"] == first["summary"]


def test_a_vehicles_configuration_flies_its_track_in_the_fleet():
    """What the intruder trains on is what the vehicle flies: vehicle k's configuration
    (its part, layer, planner window, patrol stop) with its seed gives its fleet track."""
    inputs = build_inputs(MissionCreate(**_fleet()), 8)
    (t, n, e, _, veh, _, _), fm = regenerate_plan(lambda: make_fleet_planner(inputs), 10**9)
    for k in range(2):
        lane = si.lane_inputs(fm.fp, k)
        assert lane.config.seed == vehicle_seed(8, k)
        assert lane.env.area.equals(fm.fp.parts[k])
        p = make_planner(lane.env, lane.vehicle, lane.sensor, lane.config, lane.stop)
        track = Track.from_blocks(p.blocks())
        m = veh == k
        assert m.sum() > 1000
        np.testing.assert_array_equal(track.t_s[: m.sum()], t[m])
        np.testing.assert_array_equal(track.north_m[: m.sum()], n[m])
        np.testing.assert_array_equal(track.east_m[: m.sum()], e[m])
    # another seed is another track (what the training flights are)
    other = si.lane_inputs(fm.fp, 0)
    cfg = dataclasses.replace(other.config, seed=vehicle_seed(3, 0))
    p = make_planner(other.env, other.vehicle, other.sensor, cfg, other.stop)
    assert not np.array_equal(Track.from_blocks(p.blocks()).north_m[:500], n[veh == 0][:500])


def test_the_shared_strategy_is_a_422_naming_the_field(tmp_path):
    with client(tmp_path) as c:
        r = c.post("/v1/missions", json=_fleet(fleet={"strategy": "shared"}))
        assert r.status_code == 422, r.text
        assert "metrics.learned_intruder" in r.text and "partition" in r.text
        r = c.post("/v1/missions", json=_fleet(fleet={"strategy": "shared"}, metrics={}))
        assert r.status_code == 201, r.text
        r = c.post("/v1/missions", json=_fleet(fleet={"strategy": "partition"}))
        assert r.status_code == 201, r.text


def test_the_cache_evicts_the_least_recently_used(tmp_path):
    mib = 2**20
    files = []
    for i, size in enumerate([3, 2, 2, 1]):  # MiB, oldest first
        f = tmp_path / f"{i}.pkl"
        f.write_bytes(b"\0" * (size * mib))
        os.utime(f, ns=(10**18 + i * 10**9, 10**18 + i * 10**9))
        files.append(f)
    (tmp_path / "other.txt").write_bytes(b"\0" * (5 * mib))  # not a model: not counted
    si._touch(files[0])  # the oldest is read again: now the most recently used
    gone = si.evict(tmp_path, 4.0, keep=files[3])
    assert gone == [files[1], files[2]]
    assert [f.exists() for f in files] == [True, False, False, True]
    # the file just written stays even when it alone is over the bound
    assert si.evict(tmp_path, 0.5, keep=files[3]) == [files[0]]
    assert files[3].exists() and (tmp_path / "other.txt").exists()


def test_the_cache_bound_is_a_setting():
    from pydantic import ValidationError

    assert Settings().intruder_cache_max_mib == 2048.0
    assert Settings(intruder_cache_max_mib=10).intruder_cache_max_mib == 10.0
    with pytest.raises(ValidationError):
        Settings(intruder_cache_max_mib=0)
