"""Fleet planner: each vehicle's planner window follows its part (``lane_windows``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import get_preset
from uavchaos.planning.fleet import FleetPlanner, VehicleSpec, spread_starts_ne
from uavchaos.planning.fleet.planner import lane_block_steps, window_exponent
from uavchaos.planning.options import FleetOptions, defaults
from uavchaos.planning.planner import PlannerConfig
from uavchaos.planning.techniques import option_models, technique_names
from uavchaos.planning.types import Sensor, StopCondition, Vehicle

#: the fastest chaotic planner at drone speed (bench flight's "rays (1000 legs, 64 chaotic
#: headings)"), spelled out so this test does not depend on the bench's table
RAYS = {
    "system": "arnold",
    "index": 3,
    "transit": "logistic",
    "c": 1.0,
    "block_steps": 301,
    "techniques": ("orientation", "rays"),
}


def _fleet(count: int, seed: int = 1, *, config: dict | None = None, **kw) -> FleetPlanner:
    env = get_preset("50m-0obs")
    vehicle = Vehicle(speed_mps=5.0, model="multicopter")
    specs = [
        VehicleSpec(vehicle, Sensor(range_m=1.0), s) for s in spread_starts_ne(env, count, 3.0)
    ]
    cfg = PlannerConfig(seed=seed, **(config if config is not None else RAYS))
    return FleetPlanner(env, specs, cfg, StopCondition(target_coverage=0.9), **kw)


def test_lane_block_steps_follow_the_part_s_share_to_the_exponent():
    assert lane_block_steps(301, 100.0, 100.0) == 301  # the whole area: the config's
    assert lane_block_steps(301, 120.0, 100.0) == 301  # never longer
    # 0.5: the same multiple of the linear size (a quarter of the area: half)
    assert lane_block_steps(1000, 25.0, 100.0, 0.5) == 500
    assert lane_block_steps(301, 100.0 / 8, 100.0, 0.5) == round(301 / math.sqrt(8))
    assert lane_block_steps(1000, 25.0, 100.0, 1.0) == 250  # 1: the same share of the lap
    assert lane_block_steps(1000, 25.0, 100.0, 0.0) == 1000  # 0: the whole area's window
    assert lane_block_steps(1000, 50.0, 100.0, 3.0) == 125
    assert lane_block_steps(5, 1e-6, 100.0) == 1  # at least one sample
    # without an exponent: the square root, what a planner whose techniques declare none gets
    assert lane_block_steps(1000, 50.0, 100.0) == lane_block_steps(1000, 50.0, 100.0, 0.5)


@pytest.mark.parametrize("name", technique_names())
def test_every_technique_declares_no_exponent_or_one_the_option_allows(name):
    declared = option_models()[name].fleet_window_exponent
    assert declared is None or 0.0 <= declared <= 4.0
    auto = window_exponent("auto", (name,))
    assert auto == (0.5 if declared is None else declared)


def test_auto_exponent_is_the_smallest_the_techniques_declare():
    assert defaults(FleetOptions)["lane_window_exponent"] == "auto"
    assert window_exponent("auto", ("orientation", "rays")) == 3.0  # the bench's choice
    for family in ("zoning", "frontier", "chase"):  # the flow covers between transits
        assert window_exponent("auto", ("orientation", family)) == 0.5
    assert window_exponent("auto", ("rays", "zoning")) == 0.5  # the safer of the two
    assert window_exponent("auto", ()) == 0.5  # no technique: blocks only cut samples
    assert window_exponent(1.5, ("rays",)) == 1.5  # a number is the number


def test_partition_vehicles_get_their_part_s_window_shared_and_fixed_keep_it():
    p = window_exponent("auto", RAYS["techniques"])
    for exponent, kw in (
        (p, {}),
        (0.5, {"lane_window_exponent": 0.5}),
        (1.0, {"lane_window_exponent": 1.0}),
    ):
        fp = _fleet(4, **kw)
        assert fp.lane_window_exponent == exponent
        area = fp.env.free_geometry.area
        for lane, part in zip(fp.planners, fp.parts, strict=True):
            share = part.area / area
            assert 0.2 < share < 0.3  # about a quarter each
            assert lane.config.block_steps == lane_block_steps(
                301, lane.env.free_geometry.area, area, exponent
            )
            assert abs(lane.config.block_steps - max(1.0, 301 * share**exponent)) <= 1
    assert [p.config.block_steps for p in _fleet(4, lane_windows="fixed").planners] == [301] * 4
    assert [p.config.block_steps for p in _fleet(3, strategy="shared").planners] == [301] * 3
    assert [p.config.block_steps for p in _fleet(1).planners] == [301]  # one vehicle: unchanged
    with pytest.raises(InvalidInputError) as e:
        _fleet(2, lane_windows="part")
    assert e.value.field == "fleet.lane_windows"
    assert _fleet(2, lane_window_exponent="auto").lane_window_exponent == 3.0
    for bad in (-0.5, 4.5, "steep", math.nan):
        with pytest.raises(InvalidInputError) as e:
            _fleet(2, lane_window_exponent=bad)
        assert e.value.field == "fleet.lane_window_exponent"


def test_scaled_windows_reach_90_sooner_at_drone_speed():
    # docs/fleet.md "Where the fleet's time goes": with the whole area's window a vehicle
    # flies the chaotic flow in its small part far longer (and slower) than it would in
    # the whole area; seeds 1..3, every one faster, and the median
    times = {}
    for windows in ("scaled", "fixed"):
        times[windows] = []
        for seed in (1, 2, 3):
            fp = _fleet(4, seed, lane_windows=windows)
            for _ in fp.blocks():
                pass
            times[windows].append(fp.times_to_target[0.9])
    assert all(s < f for s, f in zip(times["scaled"], times["fixed"], strict=True))
    assert np.median(times["scaled"]) < 0.95 * np.median(times["fixed"])


def test_the_default_exponent_hands_a_part_s_flow_over_sooner_and_reaches_90_sooner():
    # docs/fleet.md "Where the fleet's time goes", docs/results/fleet_windows.md: at drone
    # speed the chaotic flow in a small part is a slow coverer; with the bench's exponent
    # (windows shrinking faster than the part) its vehicles hand over to the rays legs
    # sooner than with the square root (p = 0.5), and the fleet reaches 90 % sooner, on
    # every seed of 1..3 (4 vehicles, 50m-4obs, 5 m/s, the rays planner)
    p = window_exponent("auto", RAYS["techniques"])
    assert p > 1.0
    env = get_preset("50m-4obs")
    vehicle = Vehicle(speed_mps=5.0, model="multicopter")
    times: dict[float, list[float]] = {}
    for exponent in (0.5, p):
        times[exponent] = []
        for seed in (1, 2, 3):
            specs = [VehicleSpec(vehicle, Sensor(range_m=1.0), s)
                     for s in spread_starts_ne(env, 4, 3.0)]  # fmt: skip
            cfg = PlannerConfig(seed=seed, **RAYS)
            fp = FleetPlanner(env, specs, cfg, StopCondition(target_coverage=0.9),
                              lane_window_exponent=exponent)  # fmt: skip
            for _ in fp.blocks():
                pass
            times[exponent].append(fp.times_to_target[0.9])
    assert all(a < b for a, b in zip(times[p], times[0.5], strict=True)), times


def test_a_map_zoning_fleet_keeps_the_square_root_and_reaches_90():
    # docs/fleet.md "the window exponent": the thesis' hybrid (orientation, zoning) hands
    # the vehicle back to the flow after every transit, so its fleets keep the square root
    # (a window of a few samples sends the vehicle from zone to zone without covering)
    hybrid = {**RAYS, "techniques": ("orientation", "zoning")}
    fp = _fleet(4, config=hybrid)
    assert fp.lane_window_exponent == 0.5
    area = fp.env.free_geometry.area
    for lane in fp.planners:
        assert lane.config.block_steps == lane_block_steps(
            301, lane.env.free_geometry.area, area, 0.5
        )
    for _ in fp.blocks():
        pass
    assert 0.9 in fp.times_to_target


def test_cli_lane_windows_flag(capsys):
    """``--lane-windows`` is the declared fleet option: the summary reports each vehicle's
    window; a wrong value is a one-line error naming the flag (exit 2)."""
    from uavchaos.cli import main

    argv = ["plan", "--preset", "50m-0obs", "--vehicles", "4", "--max-time", "20", "--quiet"]
    argv += ["--techniques", "orientation,zoning", "--block-steps", "301", "--json"]
    assert main(argv) == 0
    scaled = json.loads(capsys.readouterr().out)
    assert scaled["lane_windows"] == "scaled"
    assert all(v["block_steps"] < 301 for v in scaled["vehicles"])
    assert main([*argv, "--lane-windows", "fixed"]) == 0
    fixed = json.loads(capsys.readouterr().out)
    assert fixed["lane_windows"] == "fixed"
    assert [v["block_steps"] for v in fixed["vehicles"]] == [301] * 4
    assert main([*argv, "--lane-windows", "part"]) == 2
    err = capsys.readouterr().err
    assert "--lane-windows" in err and len(err.strip().splitlines()) == 1
    # --lane-window-exponent: the declared option; auto is the zoning technique's 0.5
    # here; reported, and a number sets the windows
    assert scaled["lane_window_exponent"] == 0.5
    assert main([*argv, "--lane-window-exponent", "3"]) == 0
    steep = json.loads(capsys.readouterr().out)
    assert steep["lane_window_exponent"] == 3.0
    assert all(
        v["block_steps"] < w["block_steps"]
        for v, w in zip(steep["vehicles"], scaled["vehicles"], strict=True)
    )
    for bad in ("5", "-1", "steep"):
        assert main([*argv, "--lane-window-exponent", bad]) == 2
        err = capsys.readouterr().err
        assert "--lane-window-exponent" in err and len(err.strip().splitlines()) == 1
