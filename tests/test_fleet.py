"""Fleet planner, Partition strategy (uavchaos.planning.fleet.planner, ``plan --vehicles``)."""

from __future__ import annotations

import csv
import inspect
import json
from itertools import islice

import numpy as np
import pytest
import shapely

from uavchaos.cli import main
from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import get_preset
from uavchaos.planning.fleet import FleetPlanner, VehicleSpec, spread_starts_ne, vehicle_seed
from uavchaos.planning.fleet.specs import vehicle_specs
from uavchaos.planning.planner import PlannerConfig, make_planner
from uavchaos.planning.types import Sensor, StopCondition, Vehicle


def fleet(preset: str, count: int, stop: StopCondition, seed: int = 1, **kw) -> FleetPlanner:
    env = get_preset(preset)
    starts = spread_starts_ne(env, count, 2.0)
    specs = [VehicleSpec(Vehicle(), Sensor(), s) for s in starts]
    return FleetPlanner(env, specs, PlannerConfig(seed=seed), stop, **kw)


def collect(fp: FleetPlanner) -> dict[str, np.ndarray]:
    blocks = list(fp.blocks())
    return {
        k: np.concatenate([getattr(b, k) for b in blocks])
        for k in ("t_s", "north_m", "east_m", "vehicle", "coverage", "part_coverage")
    }


def test_samples_stay_in_own_part_and_free_region_and_reach_target():
    fp = fleet("50m-1obs", 3, StopCondition(target_coverage=0.6))
    cols = collect(fp)
    assert np.all(np.diff(cols["t_s"]) >= 0)  # time order
    assert set(np.unique(cols["vehicle"]).tolist()) == {0, 1, 2}
    free = fp.env.free_geometry.buffer(1e-6)
    assert shapely.contains_xy(free, cols["east_m"], cols["north_m"]).all()
    for k, part in enumerate(fp.partition.parts):
        mine = cols["vehicle"] == k
        assert shapely.contains_xy(
            part.buffer(1e-6), cols["east_m"][mine], cols["north_m"][mine]
        ).all()
    assert cols["coverage"][-1] >= 0.6 - 1e-12
    assert np.all(np.diff(cols["coverage"]) >= -1e-12)  # no patrol: never falls
    assert fp.times_to_target[0.6] == pytest.approx(float(cols["t_s"][-1]))
    assert sum(fp.vehicle_samples) == len(cols["t_s"])
    assert all(0 < c <= 1 for c in fp.part_coverage)


def test_fleet_beats_single_vehicle_to_90():
    env = get_preset("50m-0obs")
    stop = StopCondition(target_coverage=0.9)
    single = make_planner(env, Vehicle(), Sensor(), PlannerConfig(seed=1), stop)
    for _ in single.blocks():
        pass
    fp = fleet("50m-0obs", 3, stop)
    for _ in fp.blocks():
        pass
    assert fp.times_to_target[0.9] < single.times_to_target[0.9]


def test_deterministic_and_seeds_per_vehicle():
    a = collect(fleet("50m-0obs", 2, StopCondition(target_coverage=0.4), seed=3))
    b = collect(fleet("50m-0obs", 2, StopCondition(target_coverage=0.4), seed=3))
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert vehicle_seed(3, 0) != vehicle_seed(3, 1)
    assert vehicle_seed(3, 1) == vehicle_seed(3, 1) != vehicle_seed(4, 1)
    assert vehicle_seed(None, 2) == vehicle_seed(0, 2)


def test_patrol_stream_is_lazy():
    fp = fleet("50m-0obs", 4, StopCondition(patrol=True))
    gen = fp.blocks()
    assert inspect.isgenerator(gen)
    got = list(islice(gen, 3))
    assert len(got) == 3 and all(len(b) for b in got)
    assert not fp.done


def test_max_time_bounds_the_fleet():
    fp = fleet("50m-0obs", 2, StopCondition(max_time_s=50.0))
    cols = collect(fp)
    assert cols["t_s"][-1] <= 50.0 + 1e-9
    assert fp.done


def test_spread_starts_are_free_and_distinct():
    env = get_preset("50m-5obs")
    starts = spread_starts_ne(env, 8, 3.0)
    assert starts[0] == env.start_ne
    assert len(set(starts)) == 8
    assert all(env.contains(n, e) for n, e in starts)


def test_input_errors_name_the_field():
    v, s = Vehicle(), Sensor()
    with pytest.raises(InvalidInputError, match=r"vehicles\[1\]\.speed_mps"):
        vehicle_specs([{"start_ne": [1, 1]}, {"speed_mps": -1, "start_ne": [2, 2]}], v, s)
    with pytest.raises(InvalidInputError, match=r"vehicles\[0\]\.start_ne"):
        vehicle_specs([{"start_ne": [1]}], v, s)
    with pytest.raises(InvalidInputError, match=r"vehicles\[0\]\.colour"):
        vehicle_specs([{"colour": "red", "start_ne": [1, 1]}], v, s)
    with pytest.raises(InvalidInputError, match=r"vehicles\[0\]\.sensing_range_m"):
        vehicle_specs([{"sensing_range_m": 0, "start_ne": [1, 1]}], v, s)
    env = get_preset("50m-0obs")
    mixed = [
        VehicleSpec(Vehicle(), s, (1.0, 1.0)),
        VehicleSpec(Vehicle(model="multicopter"), s, (40.0, 40.0)),
    ]
    with pytest.raises(InvalidInputError, match=r"vehicles\[1\]\.model"):
        FleetPlanner(env, mixed)
    with pytest.raises(InvalidInputError, match=r"^vehicles"):
        FleetPlanner(env, [])


def test_cli_vehicles_out_and_json(tmp_path, capsys):
    out = tmp_path / "x.ndjson"
    argv = ["plan", "--preset", "50m-0obs", "--seed", "2", "--target", "0.5", "--quiet"]
    assert main([*argv, "--vehicles", "3", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert {r["vehicle"] for r in rows} == {0, 1, 2}
    assert summary["fleet_size"] == 3 and summary["samples"] == len(rows)
    assert summary["coverage"] >= 0.5 and summary["time_to_90_s"] is None
    assert summary["times_to_target_s"]["0.5"] == pytest.approx(rows[-1]["t_s"], abs=1e-3)
    assert [v["vehicle"] for v in summary["vehicles"]] == [0, 1, 2]
    assert sum(v["samples"] for v in summary["vehicles"]) == len(rows)
    assert all({"time_to_90_s", "coverage", "samples"} <= set(v) for v in summary["vehicles"])
    # without a fleet: no vehicle field, no per-vehicle summary (single path untouched)
    single = tmp_path / "s.ndjson"
    assert main([*argv, "--max-time", "20", "--out", str(single), "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert "vehicles" not in plain and "vehicle" not in json.loads(
        single.read_text().split("\n")[0]
    )


def test_cli_fleet_file_with_differing_speeds(tmp_path, capsys):
    spec = tmp_path / "fleet.json"
    spec.write_text(
        json.dumps(
            [
                {"speed_mps": 2.0, "start_ne": [1, 1]},
                {"speed_mps": 1.0, "start_ne": [48, 48], "sensing_range_m": 1.0},
            ]
        )
    )
    out = tmp_path / "x.csv"
    argv = ["plan", "--preset", "50m-0obs", "--fleet", str(spec), "--target", "0.5"]
    assert main([*argv, "--seed", "1", "--quiet", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    v0, v1 = summary["vehicles"]
    assert v0["speed_mps"] == 2.0 and v1["speed_mps"] == 1.0
    assert v0["share"] == pytest.approx(2 / 3, abs=1e-6)
    assert v0["part_area_m2"] > 1.5 * v1["part_area_m2"]
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0].keys() >= {"t_s", "vehicle", "north_m", "east_m", "down_m"}
    assert {r["vehicle"] for r in rows} == {"0", "1"}


@pytest.mark.parametrize(
    ("content", "field"),
    [
        ([{"speed_mps": "fast", "start_ne": [1, 1]}], "vehicles[0].speed_mps"),
        ([{"start_ne": [1, 1]}, {"start_ne": [60, 1]}], "vehicles[1].start"),
        ([{"start_ne": [1, 1]}, {"start_ne": "north"}], "vehicles[1].start_ne"),
        ({"speed_mps": 1}, "--fleet vehicles"),
    ],
)
def test_cli_bad_fleet_file_exits_2_naming_the_field(tmp_path, capsys, content, field):
    spec = tmp_path / "fleet.json"
    spec.write_text(json.dumps(content))
    argv = ["plan", "--preset", "50m-0obs", "--fleet", str(spec), "--target", "0.5", "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert field in err and len(err.strip().splitlines()) == 1
    assert main(["plan", "--preset", "50m-0obs", "--vehicles", "0", "--target", "0.5"]) == 2
