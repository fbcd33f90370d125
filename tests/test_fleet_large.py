"""Large fleets (issue 12: N up to 64): starts spread inside a crowded area, DARP's start
discs and its repair of a non-converged assignment (docs/fleet.md, "Large fleets")."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from scipy import ndimage
from shapely.geometry import Point

from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import get_preset
from uavchaos.planning.fleet import (
    FleetPlanner,
    VehicleSpec,
    darp_partition,
    default_partition_cell_m,
    fleet_starts_ne,
    partition_environment,
    spread_starts_ne,
)
from uavchaos.planning.fleet.deconfliction import check_layer_starts, layer_starts_ok
from uavchaos.planning.planner import PlannerConfig
from uavchaos.planning.types import Sensor, StopCondition, Vehicle

SEPARATION_M = 5.0
FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def _fleet(preset: str, count: int, range_m: float) -> FleetPlanner:
    env = get_preset(preset)
    sensor = Sensor(range_m=range_m)
    cfg = PlannerConfig(seed=1)
    starts = fleet_starts_ne(env, count, cfg, [sensor], SEPARATION_M)
    vehicle = Vehicle(speed_mps=5.0, model="multicopter")
    specs = [VehicleSpec(vehicle, sensor, s) for s in starts]
    return FleetPlanner(env, specs, cfg, StopCondition(max_time_s=3.0))


def _starts(preset: str, count: int, range_m: float):
    """(env, the fleet's starts, the partition cell) of ``count`` vehicles on ``preset``."""
    env = get_preset(preset)
    sensor = Sensor(range_m=range_m)
    starts = fleet_starts_ne(env, count, PlannerConfig(seed=1), [sensor], SEPARATION_M)
    return env, starts, default_partition_cell_m(env, [sensor])


def test_a_roomy_ring_keeps_the_ring_starts():
    # the bench's fleets (N <= 8 on the 200 m presets) keep their boundary starts
    env = get_preset("200m-0obs")
    sensor = Sensor(range_m=4.0)
    cfg = PlannerConfig(seed=1)
    margin_m = max(cfg.boundary_offset_m, 1.5 * default_partition_cell_m(env, [sensor]))
    for n in (1, 2, 4, 8):
        assert fleet_starts_ne(env, n, cfg, [sensor], SEPARATION_M) == spread_starts_ne(
            env, n, margin_m
        )


@pytest.mark.parametrize(("preset", "count", "range_m"), [("200m-0obs", 64, 4.0),
                                                           ("200m-5obs", 48, 4.0)])  # fmt: skip
def test_a_crowded_area_gets_interior_starts_and_a_flyable_partition(preset, count, range_m):
    fp = _fleet(preset, count, range_m)
    env = fp.env
    starts = [s.start_ne for s in fp.vehicles]
    assert starts[0] == env.start_ne
    assert len(set(starts)) == count and all(env.contains(n, e) for n, e in starts)
    closest = min(math.dist(a, b) for a, b in itertools.combinations(starts, 2))
    assert closest >= 2 * SEPARATION_M
    # every part one polygon holding its start, and the take-off / landing rule
    for k, part in enumerate(fp.parts):
        assert part.geom_type == "Polygon"
        assert part.buffer(1e-6).contains(Point(starts[k][1], starts[k][0]))
    check_layer_starts(fp.parts, starts, SEPARATION_M)
    blocks = list(fp.blocks())
    assert {int(v) for b in blocks for v in np.unique(b.vehicle)} == set(range(count))


def test_start_discs_fix_a_partition_that_comes_too_close_to_a_start():
    env, starts, cell_m = _starts("100m-5obs", 32, 1.0)
    plain = partition_environment(env, starts, [1 / 32] * 32, cell_m, seed=1)
    assert not layer_starts_ok(plain.parts, starts, SEPARATION_M)  # DARP alone: too close
    discs = partition_environment(
        env, starts, [1 / 32] * 32, cell_m, seed=1, start_discs_m=SEPARATION_M
    )
    check_layer_starts(discs.parts, starts, SEPARATION_M)
    fp = _fleet("100m-5obs", 32, 1.0)  # the fleet retries with the discs by itself
    check_layer_starts(fp.parts, starts, SEPARATION_M)


def test_start_discs_that_share_a_cell_are_refused_naming_the_start():
    env = get_preset("50m-0obs")
    starts = [(10.0, 10.0), (10.0, 18.0)]  # 8 m apart: 5 m discs overlap
    with pytest.raises(InvalidInputError) as e:
        partition_environment(env, starts, [0.5, 0.5], 1.0, start_discs_m=SEPARATION_M)
    assert e.value.field == "vehicles[1].start_ne" and "8 m from vehicle 0" in e.value.reason


def test_darp_repair_makes_every_part_connected_and_keeps_every_cell():
    env, starts, cell_m = _starts("100m-0obs", 32, 4.0)
    kw = dict(seed=1, start_discs_m=SEPARATION_M)
    raw = partition_environment(env, starts, [1 / 32] * 32, cell_m, repair=False, **kw)
    fixed = partition_environment(env, starts, [1 / 32] * 32, cell_m, repair=True, **kw)
    assert not raw.partition.converged and not all(raw.partition.connected)
    p = fixed.partition
    assert not p.converged and p.repaired and all(p.connected)
    assert np.array_equal(p.labels >= 0, raw.partition.labels >= 0)  # the same free cells
    assert sum(p.areas_cells) == int((p.labels >= 0).sum())
    for k, cell in enumerate(fixed.start_cells):
        mask = p.labels == k
        assert mask[cell]
        assert ndimage.label(mask, structure=FOUR)[1] == 1
    assert all(part.geom_type == "Polygon" for part in fixed.parts)


def test_darp_fixed_cells_stay_with_their_vehicle():
    free = np.ones((12, 6), dtype=bool)
    starts = [(0, 0), (11, 5)]
    near_one = np.zeros_like(free)
    near_one[8:11, 3:6] = True  # cells by vehicle 1's start, fixed to vehicle 0
    near_one[1:8, 0] = True  # a corridor that keeps them connected to vehicle 0
    p = darp_partition(free, starts, [0.5, 0.5], fixed=[near_one, np.zeros_like(free)])
    assert np.all(p.labels[near_one] == 0)
    clash = np.zeros_like(free)
    clash[9, 4] = True
    with pytest.raises(InvalidInputError) as e:
        darp_partition(free, starts, [0.5, 0.5], fixed=[clash, clash])
    assert e.value.field == "vehicles[1].start"


def test_cli_plans_64_vehicles_and_refuses_a_fleet_the_area_cannot_separate(capsys):
    from uavchaos.cli import main

    argv = ["plan", "--preset", "200m-0obs", "--vehicles", "64", "--model", "multicopter",
            "--speed", "5", "--sensing-range", "4", "--max-time", "2", "--json",
            "--quiet"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fleet_size"] == 64 and len(out["vehicles"]) == 64
    assert main(["plan", "--preset", "50m-0obs", "--vehicles", "48", "--max-time", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--vehicles vehicles[" in err and "start_ne" in err
