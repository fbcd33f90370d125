"""Fleet flights over real MAVLink (issue 12, closed loop): four vehicles on the mock
(``python -m sitl_mock --count 4`` in its own process: system ids 1-4, one port each,
homes at the fleet's starts, PX4 cascade, 4 m/s² airframe) fly a FleetPlanner mission
at drone speed through
:class:`~uavchaos.mavlink.fleet.FleetFlight`; their *reported* positions keep the
separation (checked here independently on a common time grid) and the fence (each its
own part, hence the area: <= 0.3 m outside, never in an obstacle). Both deconfliction
policies fly at once; a third scenario flies two hand-made plans straight at each other
and the separation watch brakes and holds both before they come within the separation.
The pure parts (watch, demux, duplicate system ids) are tested without a link.

All flights of the file run at the same time, ~30 s wall.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from shapely.geometry import box

from sitl_mock import MockAutopilot, MockConfig, MockRunner, VehicleLimits
from tests._mavlink_helpers import ConcurrentScenarios, straight_dynamic
from uavchaos.errors import InvalidInputError
from uavchaos.mavlink import Drone, Fence, FlightConfig, flown_limits
from uavchaos.mavlink.fleet import (
    FleetFlight,
    FleetPlan,
    SeparationConfig,
    SeparationWatch,
    check_distinct_sysids,
    connect_fleet,
    vehicle_streams,
)
from uavchaos.planning.environment import Environment
from uavchaos.planning.fleet import Deconfliction, FleetPlanner, VehicleSpec, spread_starts_ne
from uavchaos.planning.planner import PlannerConfig
from uavchaos.planning.types import Sample, Sensor, StopCondition, Vehicle

PLAN_S = 10.0
EXCURSION_MAX_M = 0.3
AIRFRAME = VehicleLimits(
    max_speed_mps=20.0, max_accel_mps2=4.0, max_climb_mps=8.0, max_descent_mps=6.0
)
FLIGHT = FlightConfig(rate_hz=20.0, prestream_s=0.3, end_action="none", wait_landed=False)


def field_env() -> Environment:
    """60 m square with a 10 m no-fly square in the middle (x = east_m, y = north_m)."""
    return Environment(box(0, 0, 60, 60), (box(25, 25, 35, 35),), (4.0, 4.0), name="60m-1obs")


def fleet_planner(
    policy: str, speed_mps: float, seed: int = 3, count: int = 4, plan_s: float = PLAN_S
) -> FleetPlanner:
    env = field_env()
    vehicle = Vehicle(speed_mps=speed_mps, altitude_m=5.0, model="multicopter")
    specs = [VehicleSpec(vehicle, Sensor(2.0), s) for s in spread_starts_ne(env, count, 3.0)]
    return FleetPlanner(
        env,
        specs,
        PlannerConfig(seed=seed),
        StopCondition(None, plan_s),
        deconfliction=Deconfliction(policy),
    )


def consecutive_udp_ports(n: int) -> int:
    """A base port with ``n`` free consecutive UDP ports after it (checked, then freed)."""
    import random
    import socket

    rng = random.Random()
    for _ in range(50):
        base = rng.randint(20000, 60000 - n)
        socks = []
        try:
            for k in range(n):
                sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(sk)
                sk.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
        finally:
            for sk in socks:
                sk.close()
    raise RuntimeError("no consecutive free UDP ports")


@dataclasses.dataclass
class MockProcess:
    """``python -m sitl_mock --count N ...`` running in its own process."""

    proc: Any
    record: Path
    sysids: list[int]

    async def stop(self) -> dict[int, int]:
        """Stop it (SIGTERM); each system id's count of setpoints received."""
        import json

        if self.proc.returncode is None:
            self.proc.terminate()
            await asyncio.wait_for(self.proc.wait(), 10)
        try:
            rec = json.loads(self.record.read_text())
        except (OSError, ValueError):
            return {}
        return {int(k): len(v["kernel_rx_s"]) for k, v in rec.items()}


async def start_mock_process(
    homes: list[tuple[float, float]], sysid_base: int = 1, shared: bool = False
) -> tuple[MockProcess, int]:
    """``python -m sitl_mock --count N --sysid-base B --start N,E ...`` in a subprocess
    (its own process, as it would run: the flights here do not share its GIL), vehicle k
    sending to port base + k (``shared``: all to one port); the mock and the base port."""
    import sys
    import tempfile

    n = len(homes)
    base = consecutive_udp_ports(1 if shared else n)
    record = Path(tempfile.mkstemp(prefix="fleet-mock-", suffix=".json")[1])
    argv = [sys.executable, "-m", "sitl_mock", "--count", str(n), "--sysid-base", str(sysid_base)]
    argv += ["--port", "0", "--remote", f"127.0.0.1:{base}", "--max-accel", "4"]
    argv += ["--max-speed", "20", "--max-climb", "8", "--telemetry-hz", "20", "--status-hz", "4"]
    argv += ["--record-setpoints", str(record), "--duration", "150"]
    argv += ["--shared-link"] if shared else []
    for hn, he in homes:
        argv += ["--start", f"{hn},{he}"]
    proc = await asyncio.create_subprocess_exec(
        *argv, stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.PIPE
    )
    return MockProcess(proc, record, [sysid_base + k for k in range(n)]), base


async def mock_fleet(
    homes: list[tuple[float, float]], sysid_base: int = 1, shared: bool = False
) -> tuple[MockProcess, list[Drone]]:
    """:func:`start_mock_process` and the connected Drones (one link each, or one)."""
    n = len(homes)
    mock, base = await start_mock_process(homes, sysid_base, shared)
    conns = [f"udpin://127.0.0.1:{base}" if shared else f"udpin://127.0.0.1:{base + k}"
             for k in range(n)]  # fmt: skip
    try:
        drones = await connect_fleet(
            conns[:1] if shared else conns, sysids=mock.sysids, shared=shared
        )
    except BaseException:
        await mock.stop()
        raise
    return mock, drones


async def close_fleet(mock: MockProcess, drones: list[Drone]) -> dict[str, Any]:
    """Close the links and stop the mock; what the vehicles last reported (mode, armed)
    and the setpoints each received."""
    seen = {
        "modes": [d.telemetry.mode for d in drones],
        "armed": [d.telemetry.armed for d in drones],
    }
    for d in drones:
        await d.close()
    seen["setpoints"] = await mock.stop()
    return seen


def planned(*args: Any) -> tuple[FleetPlanner, FleetPlan]:
    """A fleet planner and its plan with the merged stream computed up front: the flights
    of this file share one process (and its GIL) with the mocks, so no planning runs
    while they fly (a real flight plans as it goes, in its own process)."""
    fp = fleet_planner(*args)
    return fp, FleetPlan.from_planner(fp, blocks=list(fp.blocks()))


async def fly_planned(fp: FleetPlanner, plan: FleetPlan) -> dict[str, Any]:
    mock, drones = await mock_fleet(plan.starts_ne)
    try:
        limits = [flown_limits(3.0, 4.0, None, await d.read_limits()) for d in drones]
        assert [lim.max_accel_mps2 for lim in limits] == [3.0] * 4  # MPC_ACC_HOR read
        cfgs = [
            dataclasses.replace(
                c, max_accel_mps2=lim.max_accel_mps2, max_jerk_mps3=lim.max_jerk_mps3
            )
            for c, lim in zip(plan.configs(FLIGHT), limits, strict=True)
        ]
        flight = FleetFlight(
            drones,
            plan.streams,
            cfgs,
            separation=plan.separation,
            area_fence=plan.area_fence,
            demux=plan.demux,
        )
        report = await asyncio.wait_for(flight.run(), 60)
    finally:
        seen = await close_fleet(mock, drones)
    return {"report": report, "plan": plan, "fp": fp, "seen": seen}


async def fly_two(
    plans: list[list[Sample]], sysid_base: int, timeout_s: float, **fleet_kw: Any
) -> dict[str, Any]:
    """Two hand-made plans on the mock, each vehicle at home where its plan starts, in a
    40 x 60 m area fence, 5 m / 5 m separation: the report, the last reported modes and
    arming, and where each vehicle stood at the end."""
    homes = [(p[0].north_m, p[0].east_m) for p in plans]
    area = Fence(box(0, 0, 40, 60), (), 0.0)
    mock, drones = await mock_fleet(homes, sysid_base=sysid_base)
    try:
        cfg = dataclasses.replace(FLIGHT, max_accel_mps2=3.0, max_jerk_mps3=4.0)
        flight = FleetFlight(
            drones, plans, cfg, separation=SeparationConfig(5.0, 5.0), area_fence=area,
            **fleet_kw,
        )  # fmt: skip
        report = await asyncio.wait_for(flight.run(), timeout_s)
        ends = [(d.telemetry.north_m, d.telemetry.east_m) for d in drones]
    finally:
        seen = await close_fleet(mock, drones)
    return {"report": report, "seen": seen, "ends": ends, "homes": homes}


async def fly_head_on() -> dict[str, Any]:
    """Two vehicles at one altitude, 40 m apart, plans flying straight at each other at
    8 m/s (they would meet in the middle): the watch must brake both and hold."""
    east = straight_dynamic(speed_mps=8.0, accel_mps2=2.0, cruise_s=3.0, start_ne=(2.0, 20.0))
    # vehicle 1 mirrors vehicle 0's northward leg, flying south from north 42 m
    west = [
        Sample(s.t_s, 44.0 - s.north_m, s.east_m, s.down_m, -s.vn_mps, 0.0, -s.an_mps2, 0.0)
        for s in east
    ]
    return await fly_two([east, west], 21, 60)


async def fly_land_above() -> dict[str, Any]:
    """Two vehicles, layers 4 m and 10 m: vehicle 0 flies 2 m north and stops; vehicle 1
    flies south from 30 m and ends 2 m from where vehicle 0 stopped, above it. Landing
    lowest first, vehicle 1 may not descend there: it flies to its landing spot (its
    start) at its layer, then lands."""
    low = straight_dynamic(speed_mps=1.0, accel_mps2=1.0, cruise_s=1.0, brake_mps2=1.0,
                           start_ne=(10.0, 20.0), altitude_m=4.0)  # fmt: skip
    north = straight_dynamic(speed_mps=3.0, accel_mps2=1.5, cruise_s=3.0, brake_mps2=1.5,
                             start_ne=(0.0, 20.0), altitude_m=10.0)  # fmt: skip
    length = north[-1].north_m  # vehicle 1 flies it southwards, ending 2 m past vehicle 0
    top = [Sample(s.t_s, low[-1].north_m + 2.0 + length - s.north_m, s.east_m, s.down_m,
                  -s.vn_mps, 0.0, -s.an_mps2, 0.0) for s in north]  # fmt: skip
    homes = [(low[0].north_m, 20.0), (top[0].north_m, 20.0)]
    out = await fly_two([low, top], 41, 90, end="land", landing_spots_ne=homes)
    return {**out, "low": low}


async def fly_shared(fp: FleetPlanner, plan: FleetPlan) -> dict[str, Any]:
    """Two vehicles on one link (``sitl_mock --shared-link``: both send to one port; the
    Drones are told apart by system id): a 6 s fleet plan, horizontal policy, 6 m/s."""
    from uavchaos.mavlink.fleet import fly_fleet

    mock, drones = await mock_fleet(plan.starts_ne, sysid_base=31, shared=True)
    try:
        await asyncio.sleep(0.3)  # a few reports each
        first = [(d.target_system, d.telemetry.north_m, d.telemetry.east_m) for d in drones]
        report = await asyncio.wait_for(
            fly_fleet(drones, plan, FLIGHT, limits=[(3.0, 4.0)] * 2), 60
        )
    finally:
        seen = await close_fleet(mock, drones)
    return {"report": report, "first": first, "plan": plan, "seen": seen}


@pytest.fixture(scope="module")
def scenarios() -> ConcurrentScenarios:
    return ConcurrentScenarios(
        {
            "layers": lambda p=planned("layers", 6.0): fly_planned(*p),
            "horizontal": lambda p=planned("horizontal", 8.0): fly_planned(*p),
            "head-on": fly_head_on,
            "shared": lambda p=planned("horizontal", 6.0, 3, 2, 6.0): fly_shared(*p),
            "land-above": fly_land_above,
        },
        overall_timeout_s=120.0,
    )


def _tracks(report: Any) -> list[np.ndarray]:
    return [np.array(r.reported) for r in report.reports]


def _worst_pair(tracks: list[np.ndarray], sep_m: float, vsep_m: float) -> tuple[float, float]:
    """Independently of the watch: every vehicle's reported track linearly interpolated on
    a common 20 Hz grid over the time they all report; (smallest horizontal distance of
    a pair less than ``vsep_m`` apart vertically, smallest of any pair)."""
    t0 = max(t[0, 0] for t in tracks)
    t1 = min(t[-1, 0] for t in tracks)
    grid = np.arange(t0, t1, 0.05)
    pos = [np.stack([np.interp(grid, t[:, 0], t[:, c]) for c in (1, 2, 3)], 1) for t in tracks]
    co_alt, anyh = math.inf, math.inf
    for i in range(len(pos)):
        for j in range(i):
            h = np.hypot(pos[i][:, 0] - pos[j][:, 0], pos[i][:, 1] - pos[j][:, 1])
            v = np.abs(pos[i][:, 2] - pos[j][:, 2])
            anyh = min(anyh, float(h.min()))
            if np.any(v < vsep_m):
                co_alt = min(co_alt, float(h[v < vsep_m].min()))
    return co_alt, anyh


@pytest.mark.timeout(150)
@pytest.mark.parametrize("policy", ["layers", "horizontal"])
def test_four_vehicles_keep_separation_and_fence_on_the_mock(scenarios, policy: str) -> None:
    r = scenarios.result(policy, timeout_s=140.0)
    rep, plan, fp = r["report"], r["plan"], r["fp"]
    assert rep.errors == [None] * 4, rep.errors
    assert rep.outcomes == ["completed"] * 4, rep.outcomes
    assert rep.outcome == "completed"
    assert rep.separation_events == [] and rep.separation_losses == 0
    for k, fr in enumerate(rep.reports):
        assert fr.feedforward == "velocity+acceleration" and fr.predictive_fence
        assert fr.fence_events == [], (k, fr.fence_events[:2])
        assert len(fr.reported) > 20 * PLAN_S * 0.8  # 20 Hz over the plan
        assert fr.max_excursion_m <= EXCURSION_MAX_M  # its own part
    env = fp.env
    area = Fence(env.area, (), 0.0)
    obstacles = Fence(box(-1e4, -1e4, 1e4, 1e4), tuple(env.obstacles), 0.0)
    for k, track in enumerate(_tracks(rep)):
        # from take-off on (every report): never out of the area, never in an obstacle
        out = max(area.excursion_m(n, e) for _, n, e, _ in track)
        depth = max(obstacles.excursion_m(n, e) for _, n, e, _ in track)
        assert out <= EXCURSION_MAX_M and depth == 0.0, (k, out, depth)
        # and inside its own flown part (the fence it flew), to the tolerance
        part = plan.fences[k]
        assert max(part.excursion_m(n, e) for _, n, e, _ in track) <= EXCURSION_MAX_M
    assert rep.max_area_excursion_m <= EXCURSION_MAX_M
    sep = plan.separation
    co_alt, anyh = _worst_pair(_tracks(rep), sep.separation_m, sep.vertical_separation_m - 0.5)
    assert co_alt >= sep.separation_m, co_alt  # vehicles sharing an altitude band
    if policy == "horizontal":  # one altitude: every pair is horizontally separated
        assert anyh >= sep.separation_m and rep.min_separation_m >= sep.separation_m
        assert [v.altitude_m for v in fp.vehicles_flown] == [5.0] * 4
    else:  # layers: they cruise 5 m apart; only take-off shares an altitude band
        alts = sorted(-float(np.median(t[len(t) // 2 :, 3])) for t in _tracks(rep))
        assert alts == pytest.approx([5.0, 10.0, 15.0, 20.0], abs=0.3)
    assert rep.min_separation_m is None or rep.min_separation_m >= sep.separation_m
    # they flew at drone speed (the plans' 6 / 8 m/s): the fastest 2 s average (40 reports;
    # the reports carry receive times, which jitter when the loop is busy)
    fastest = max(
        math.hypot(t[i + 40, 1] - t[i, 1], t[i + 40, 2] - t[i, 2]) / (t[i + 40, 0] - t[i, 0])
        for t in _tracks(rep)
        for i in range(len(t) - 40)
    )
    assert fastest >= 0.8 * fp.vehicles[0].vehicle.speed_mps >= 4.8, fastest
    print(
        f"{policy}: min separation {rep.min_separation_m}, any pair {anyh:.2f} m, area "
        f"excursion {rep.max_area_excursion_m:.3f} m, fastest {fastest:.1f} m/s"
    )


@pytest.mark.timeout(150)
def test_the_watch_brakes_and_holds_two_vehicles_flying_at_each_other(scenarios) -> None:
    r = scenarios.result("head-on", timeout_s=140.0)
    rep = r["report"]
    assert rep.errors == [None, None], rep.errors
    assert rep.outcomes == ["separation_loss_predicted"] * 2, rep.outcomes
    kinds = [e.kind for e in rep.separation_events]
    assert kinds[0] == "predicted" and "loss" not in kinds, rep.separation_events
    first = rep.separation_events[0]
    assert first.vehicles == (0, 1) and first.acted
    assert first.predicted_horizontal_m < 5.0 <= first.horizontal_m
    for fr in rep.reports:
        assert "separation_predicted" in fr.kinds() and "separation_hold" in fr.kinds()
    assert r["seen"]["modes"] == ["AUTO.LOITER"] * 2
    co_alt, _ = _worst_pair(_tracks(rep), 5.0, 4.5)
    assert co_alt >= 5.0, co_alt  # the reported positions never came closer
    assert rep.min_separation_m >= 5.0
    print(f"head-on: stopped {co_alt:.2f} m apart; tripped at {first.horizontal_m:.1f} m")


@pytest.mark.timeout(150)
def test_a_vehicle_above_a_landed_one_flies_to_its_start_and_lands(scenarios) -> None:
    r = scenarios.result("land-above", timeout_s=140.0)
    rep = r["report"]
    assert rep.errors == [None, None], rep.errors
    assert rep.landed == [True, True] and rep.relocated == [False, True]
    assert r["seen"]["armed"] == [False, False]
    # vehicle 1 landed at its start, clear of vehicle 0 (which landed where it stopped)
    assert math.dist(r["ends"][1], r["homes"][1]) < 1.5, r["ends"]
    assert math.dist(r["ends"][0], (r["low"][-1].north_m, 20.0)) < 1.5, r["ends"]
    assert math.dist(r["ends"][0], r["ends"][1]) >= 5.0
    assert rep.max_excursion_m == 0.0 and rep.max_area_excursion_m == 0.0


@pytest.mark.timeout(150)
def test_one_shared_link_carries_two_vehicles_told_apart_by_system_id(scenarios) -> None:
    r = scenarios.result("shared", timeout_s=140.0)
    rep, plan = r["report"], r["plan"]
    for (sysid, n, e), (hn, he) in zip(r["first"], plan.starts_ne, strict=True):
        assert math.hypot(n - hn, e - he) < 0.1, (sysid, n, e)  # its own vehicle's reports
    assert rep.errors == [None, None] and rep.outcomes == ["completed"] * 2, rep.errors
    assert rep.separation_events == [] and rep.max_excursion_m <= EXCURSION_MAX_M
    seen = r["seen"]
    assert seen["modes"] == ["AUTO.LOITER"] * 2 and seen["armed"] == [True, True]  # Hold
    for k, fr in enumerate(rep.reports):
        # each vehicle took (about) every setpoint its Drone sent, and no other's: a vehicle
        # ignores setpoints for another system id, so misrouting would show here
        got = seen["setpoints"][31 + k]
        assert fr.setpoints_sent > 20 * 5 and 0.9 * fr.setpoints_sent <= got <= fr.setpoints_sent
    for fr, (hn, he) in zip(rep.reports, plan.starts_ne, strict=True):
        assert math.hypot(fr.reported[0][1] - hn, fr.reported[0][2] - he) < 0.5


# ---------------------------------------------------------------------- pure parts
def test_watch_rule_loss_and_layers() -> None:
    w = SeparationWatch(2, SeparationConfig(5.0, 5.0), [(3.0, 4.0)] * 2)
    w.update(0, 0.0, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0))
    assert w.update(1, 0.0, (3.0, 0.0, -10.0), (0.0, 0.0, 0.0)) == []  # a layer apart
    assert w.losses == 0 and w.min_separation_m == math.inf and w.min_horizontal_m == 3.0
    w.update(1, 0.1, (3.0, 0.0, -9.0), (0.0, 0.0, 0.0))  # 4 m: under 5 - 0.5
    assert w.losses == 1 and w.events[0].kind == "loss" and w.min_separation_m == 3.0
    w.update(1, 0.2, (3.0, 0.0, -9.2), (0.0, 0.0, 0.0))
    assert w.losses == 1  # one event per episode


def test_watch_does_not_compare_with_a_silent_vehicle() -> None:
    w = SeparationWatch(
        2, SeparationConfig(5.0, 5.0, predictive=False, stale_s=1.0), [(3.0, None)] * 2
    )
    w.update(1, 0.0, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0))
    w.update(0, 0.5, (2.0, 0.0, -5.0), (0.0, 0.0, 0.0))
    assert w.losses == 1  # 2 m apart, one altitude
    w.update(0, 2.0, (1.0, 0.0, -5.0), (0.0, 0.0, 0.0))  # vehicle 1 silent for 2 s
    w.update(0, 2.1, (1.0, 0.0, -5.0), (0.0, 0.0, 0.0))
    assert [e.kind for e in w.events] == ["loss", "stale"] and w.stale_checks == 2
    assert w.events[1].vehicles == (0, 1) and w.min_separation_m == 2.0
    w.update(1, 2.2, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0))  # heard again: compared again
    assert w.min_separation_m == 1.0


def test_watch_predicts_from_braking_paths_and_extrapolates_stale_reports() -> None:
    w = SeparationWatch(2, SeparationConfig(5.0, 5.0), [(3.0, None)] * 2)
    w.update(0, 0.0, (0.0, 0.0, -5.0), (8.0, 0.0, 0.0))  # 8 m/s north: stops 10.7 m on
    out = w.update(1, 0.0, (20.0, 0.0, -5.0), (0.0, 0.0, 0.0))
    assert out == []  # 20 - 10.67 = 9.3 m: clear
    out = w.update(1, 0.25, (16.0, 0.0, -5.0), (0.0, 0.0, 0.0))  # vehicle 0 now at ~2 m
    assert [(i, j, ev.kind) for i, j, ev in out] == [(0, 1, "predicted")]
    assert out[0][2].predicted_horizontal_m < 5.0 and out[0][2].horizontal_m > 13.0
    # climbing towards the other's layer counts; predictions only where both fly the plan
    w2 = SeparationWatch(2, SeparationConfig(5.0, 5.0), [(3.0, None)] * 2)
    w2.update(0, 0.0, (0.0, 0.0, -10.0), (0.0, 0.0, 0.0))
    assert w2.update(1, 0.0, (3.0, 0.0, -4.0), (0.0, 0.0, -4.0), [True, False]) == []
    out = w2.update(1, 0.0, (3.0, 0.0, -4.0), (0.0, 0.0, -4.0), [True, True])
    assert len(out) == 1  # 6 m below, climbing at 4 m/s: 2.7 m more before it stops


def test_vehicle_streams_split_a_merged_stream_lazily() -> None:
    fp = fleet_planner("layers", 6.0)
    merged = list(fleet_planner("layers", 6.0).blocks())
    streams = vehicle_streams(fp.blocks(), fp.size)
    first = next(streams[2])
    assert fp.samples_emitted > 0 and first.down_m == -15.0  # vehicle 2's layer
    got = [[first, *streams[2]] if k == 2 else list(streams[k]) for k in range(4)]
    for k in range(4):
        want = np.concatenate([b.north_m[b.vehicle == k] for b in merged])
        assert np.array_equal([s.north_m for s in got[k]], want)
        assert got[k][0].vn_mps is not None  # multicopter columns carried
        assert math.dist((got[k][0].north_m, got[k][0].east_m), fp.vehicles[k].start_ne) < 1e-9


class _FakeDrone:
    def __init__(self, sysid: int) -> None:
        self.target_system = sysid


def test_duplicate_system_ids_name_the_vehicle() -> None:
    check_distinct_sysids([_FakeDrone(1), _FakeDrone(2)])  # type: ignore[list-item]
    with pytest.raises(InvalidInputError) as e:
        check_distinct_sysids([_FakeDrone(1), _FakeDrone(2), _FakeDrone(1)])  # type: ignore[list-item]
    assert e.value.field == "vehicles[2].sysid"
    with pytest.raises(InvalidInputError) as e:
        asyncio.run(connect_fleet(["udpin://127.0.0.1:0"] * 2, sysids=[3, 3]))
    assert e.value.field == "vehicles[1].sysid"


def test_fleet_plan_fences_are_the_flown_parts() -> None:
    fp = fleet_planner("horizontal", 8.0)
    plan = FleetPlan.from_planner(fp)
    for k, f in enumerate(plan.fences):
        assert f.area.equals(fp.parts[k]) and f.margin_m == pytest.approx(0.25)
        sn, se = fp.vehicles[k].start_ne
        assert f.contains(sn, se) and plan.area_fence.contains(sn, se)
    assert not plan.fences[0].contains(*fp.vehicles[1].start_ne)
    assert plan.separation == SeparationConfig(5.0, 5.0, reaction_s=0.2)
    assert plan.area_fence.excursion_m(30.0, 30.0) > 0  # the obstacle


# ---------------------------------------------------------------------- the command line
def _mocks_sending_to(homes: list[tuple[float, float]], sysids: list[int]) -> tuple[Any, list[str]]:
    """Started mocks (one runner), vehicle k sending to a fresh port; the --connect strings."""
    from tests._mavlink_helpers import free_udp_port

    ports = [free_udp_port() for _ in homes]
    aps = [
        MockAutopilot(
            MockConfig(
                sysid=s,
                home_ne=h,
                remote=("127.0.0.1", p),
                limits=AIRFRAME,
                dynamics="cascade",
                telemetry_hz=20.0,
                status_hz=4.0,
            )
        )
        for h, s, p in zip(homes, sysids, ports, strict=True)
    ]
    return (MockRunner(aps).start(), aps), [f"udpin://127.0.0.1:{p}" for p in ports]


def _stop(mocks: Any) -> None:
    runner, aps = mocks
    runner.stop()
    for ap in aps:
        ap.sock.close()


CLI_FLY = ["--preset", "50m-1obs", "--speed", "5", "--altitude", "4", "--rate", "20"]


async def fly_cli() -> dict[str, Any]:
    """``uavchaos fly --vehicles 2`` (a subprocess, one base ``--connect``: vehicle k on
    port + k) against ``python -m sitl_mock --count 2`` standing in opposite corners of
    50m-1obs; horizontal policy, 4 s of plan, ends in Hold."""
    import json
    import sys

    mock, base = await start_mock_process([(3.0, 3.0), (47.0, 47.0)], sysid_base=5)
    argv = [sys.executable, "-m", "uavchaos", "fly", "--vehicles", "2", "--sysid-base", "5"]
    argv += ["--connect", f"udpin://127.0.0.1:{base}", *CLI_FLY, "--max-time", "4"]
    argv += ["--deconfliction", "horizontal", "--end", "none", "--json", "--quiet"]
    try:
        proc = await asyncio.create_subprocess_exec(
            *argv, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
        )
        out, err = await asyncio.wait_for(proc.communicate(), 90)
    finally:
        await mock.stop()
    lines = out.decode().strip().splitlines()
    return {
        "rc": proc.returncode,
        "summary": json.loads(lines[-1]) if lines else None,
        "stderr": err.decode(),
    }


@pytest.fixture(scope="module")
def cli_run(scenarios: ConcurrentScenarios) -> ConcurrentScenarios:
    """After the flights above (their results were awaited by the tests before): the CLI
    plans in its own process, and that CPU should not land on the real-time flights."""
    for name in ("layers", "horizontal", "head-on", "shared", "land-above"):
        with contextlib.suppress(Exception):
            scenarios.result(name, timeout_s=140.0)
    return ConcurrentScenarios({"cli": fly_cli}, overall_timeout_s=120.0)


@pytest.mark.timeout(250)
def test_cli_flies_a_fleet_and_reports_each_vehicle(cli_run) -> None:
    r = cli_run.result("cli", timeout_s=140.0)
    assert r["rc"] == 0, r["stderr"][-2000:]
    s = r["summary"]
    assert s["outcome"] == "completed" and len(s["vehicles"]) == 2
    assert s["deconfliction"]["policy"] == "horizontal"
    assert s["min_separation_m"] >= 5.0 and s["separation_events"] == []
    assert s["max_excursion_m"] <= EXCURSION_MAX_M and s["max_area_excursion_m"] <= 0.3
    for k, v in enumerate(s["vehicles"]):
        assert v["sysid"] == 5 + k and v["outcome"] == "completed" and v["error"] is None
        assert v["start_ne"] == pytest.approx([3.0, 3.0] if k == 0 else [47.0, 47.0], abs=0.05)
        assert v["fence_events"] == [] and v["max_excursion_m"] <= EXCURSION_MAX_M
        assert v["max_accel_mps2"] == 3.0 and v["limits_from"] == "request+autopilot"
        assert v["plan_t_s"] == pytest.approx(4.0, abs=0.5)
        assert v["min_separation_m"] >= 5.0
    ports = [int(v["connection"].rsplit(":", 1)[1]) for v in s["vehicles"]]
    assert ports[1] == ports[0] + 1  # one base --connect: vehicle k on port + k


def _cli(argv: list[str], capsys) -> tuple[int, str]:  # noqa: ANN001
    from uavchaos.cli import main

    rc = main(["fly", *argv, "--quiet"])
    return rc, capsys.readouterr().err.strip()


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["--vehicles", "2", "--sysid", "3", "--sysid", "3"], "--sysid vehicles[1].sysid"),
        (["--vehicles", "3", "--connect", "udpin://:1"], "--connect: give one per vehicle"),
        (["--vehicles", "2", "--sysid-base", "255"], "--sysid-base"),
        (["--vehicles", "0"], "--vehicles"),
        (["--vehicles", "2", "--separation", "0"], "--separation"),
        (["--vehicles", "2", "--end", "rtl"], "--end rtl"),
        (["--vehicles", "2", "--mode", "mission"], "--mode mission"),
        (["--vehicles", "2", "--samples", "x.ndjson"], "--samples"),
        (["--vehicles", "2", "--c", "-1"], "--c"),
        (["--vehicles", "2", "--techniques", "nope"], "--techniques"),
    ],
)
def test_cli_bad_fleet_flags_exit_2_naming_the_field(capsys, argv: list[str], names: str) -> None:
    rc, err = _cli(["--connect", "udpin://127.0.0.1:14999", *CLI_FLY, *argv], capsys)
    assert rc == 2 and "\n" not in err and names in err, err


def test_cli_bad_fleet_file_entries_exit_2_before_connecting(tmp_path, capsys) -> None:
    path = tmp_path / "fleet.json"
    path.write_text('[{"speed_mps": 5}, {"speed_mps": -1}]')
    rc, err = _cli(["--connect", "udpin://127.0.0.1:14999", *CLI_FLY, "--fleet", str(path)], capsys)
    assert rc == 2 and "--fleet vehicles[1].speed_mps" in err and "\n" not in err, err


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    ("homes", "sysids", "names"),
    [
        # two links answering with one system id
        ([(3.0, 3.0), (47.0, 47.0)], [9, 9], "vehicles[1].sysid"),
        # standing 2 m apart: the layers' take-off needs 5 m
        ([(3.0, 3.0), (3.0, 5.0)], [1, 2], "--vehicles vehicles[0].start_ne"),
        # one stands in the no-fly square
        ([(3.0, 3.0), (25.0, 25.0)], [1, 2], "--vehicles vehicles[1].start"),
    ],
)
def test_cli_refuses_a_fleet_it_cannot_fly_with_one_line(
    capsys, homes: list[tuple[float, float]], sysids: list[int], names: str
) -> None:
    mocks, conns = _mocks_sending_to(homes, sysids)
    try:
        argv = ["--vehicles", "2", *CLI_FLY, "--max-time", "5"]
        for c in conns:
            argv += ["--connect", c]
        rc, err = _cli(argv, capsys)
    finally:
        _stop(mocks)
    assert rc == 2 and "\n" not in err and names in err, err
    assert not any(ap.armed for ap in mocks[1])  # nothing flew


# ---------------------------------------------------------------------- simulated time
@pytest.mark.parametrize("seed", [1, 2])
def test_simulated_time_fleet_keeps_separation_and_fences_for_90_s(seed: int) -> None:
    """Longer than the real-time flights: 4 vehicles at 10 m/s for 90 s of plan on an
    80 m square with a 15 m no-fly square, horizontal policy, each vehicle's stream flown
    by the mock's PX4 cascade in simulated time (``uavchaos.bench.flight.simulate_flight``:
    the streamer's interpolation at 20 Hz, 4 m/s² airframe, positions reported at
    10 Hz, its part's predictive fence); the reported positions of every pair stay at
    least the separation apart and inside their parts."""
    from uavchaos.bench.flight import simulate_flight

    env = Environment(box(0, 0, 80, 80), (box(30, 30, 45, 45),), (4.0, 4.0), name="80m-1obs")
    vehicle = Vehicle(speed_mps=10.0, altitude_m=5.0, model="multicopter")
    specs = [VehicleSpec(vehicle, Sensor(2.0), s) for s in spread_starts_ne(env, 4, 3.0)]
    fp = FleetPlanner(
        env,
        specs,
        PlannerConfig(seed=seed),
        StopCondition(None, 90.0),
        deconfliction=Deconfliction("horizontal"),
    )
    plan = FleetPlan.from_planner(fp)
    firsts: list[float] = []

    def first_time(stream):  # noqa: ANN001, ANN202
        for i, s in enumerate(stream):
            if i == 0:
                firsts.append(s.t_s)
            yield s

    flown = []
    for k in range(4):
        obstacles = tuple(o for o in env.obstacles if o.intersects(fp.parts[k]))
        part_env = Environment(fp.parts[k], obstacles, fp.vehicles[k].start_ne)
        flown.append(
            simulate_flight(
                first_time(plan.streams[k]), part_env, Sensor(2.0), target=2.0, settle_s=0.5
            )
        )
    assert firsts == [firsts[0]] * 4  # one time base: the tracks' samples line up
    n = min(len(f.t_s) for f in flown)
    assert n > 10 * 85  # 10 Hz reports over the 90 s plan
    pos = [np.stack([f.north_m[:n], f.east_m[:n]], 1) for f in flown]
    closest = min(float(np.hypot(*(pos[i] - pos[j]).T).min()) for i in range(4) for j in range(i))
    assert closest >= plan.separation.separation_m, closest
    area = Fence(env.area, tuple(env.obstacles), 0.0)
    for f in flown:
        assert f.fence_events == 0 and f.max_excursion_m == 0.0  # its part
        assert max(area.excursion_m(a, b) for a, b in zip(f.north_m, f.east_m, strict=True)) == 0
        assert f.mean_speed_mps > 3.0  # 10 m/s legs, braking at every wall of a 40 m part
    print(f"seed {seed}: closest pair {closest:.2f} m, mean speeds "
          f"{[round(f.mean_speed_mps, 1) for f in flown]}")  # fmt: skip


@pytest.mark.timeout(60)
def test_cli_fleet_file_start_must_be_where_the_vehicle_stands(tmp_path, capsys) -> None:
    path = tmp_path / "fleet.json"
    path.write_text('[{"start_ne": [3.0, 3.0]}, {"start_ne": [40.0, 47.0], "speed_mps": 4}]')
    mocks, conns = _mocks_sending_to([(3.0, 3.0), (47.0, 47.0)], [1, 2])
    try:
        argv = ["--fleet", str(path), *CLI_FLY, "--max-time", "5", "--sysid-base", "1"]
        for c in conns:
            argv += ["--connect", c]
        rc, err = _cli(argv, capsys)
    finally:
        _stop(mocks)
    assert rc == 2 and "\n" not in err, err
    assert "--fleet vehicles[1].start_ne" in err and "7.0 m from" in err, err


@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        ([], {"unpredictability": "product"}),
        (["--seed", "3"], {"unpredictability": "product", "seed": 3}),
        (["--techniques", "orientation,rays", "--c", "1.5"],
         {"techniques": ("orientation", "rays"), "c": 1.5}),
        (["--unpredictability", "none"], {"unpredictability": "none"}),
    ],
)  # fmt: skip
def test_cli_fleet_plans_with_every_planner_flag(monkeypatch, capsys, flags, expected) -> None:
    """A fleet flight plans with the same planner options as one vehicle: every planner
    flag, and the product default when none is given (docs/unpredictability.md)."""
    from uavchaos.cli import fly_fleet
    from uavchaos.planning.options import PRODUCT_UNPREDICTABILITY
    from uavchaos.planning.planner import PlannerConfig

    seen = []

    async def fake_fly(*args):  # noqa: ANN002, ANN202
        seen.append(args[-1])
        return {"outcome": "completed", "vehicles": []}

    monkeypatch.setattr(fly_fleet, "_fly", fake_fly)
    want = {k: PRODUCT_UNPREDICTABILITY if v == "product" else v for k, v in expected.items()}
    rc, err = _cli(["--connect", "udpin://127.0.0.1:14999", *CLI_FLY, "--vehicles", "2",
                    "--json", *flags], capsys)  # fmt: skip
    assert rc == 0, err
    assert seen == [PlannerConfig(**want)]
