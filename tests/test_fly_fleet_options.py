"""``uavchaos fly --vehicles/--fleet`` takes the fleet options of ``uavchaos plan``
(issue 12): ``--strategy``, ``--goal-radius-m``, ``--goal-rule``, ``--lane-windows`` and
the deconfliction flags, added and read by the same helpers as ``plan``'s
(``uavchaos.cli.plan.add_fleet_flags`` / ``fleet_planner_options``). Bad values and fleet
flags without a fleet are one-line errors (exit 2) before anything connects; the plan
the CLI flies is built with them (``fly_fleet.plan_fleet``, called here without a link);
and one short flight on the mock flies the shared strategy and reports it."""

from __future__ import annotations

import asyncio
import json
import sys
from typing import Any

import pytest

from uavchaos.cli import build_parser, fly_fleet, main
from uavchaos.cli.plan import fleet_planner_options
from uavchaos.planning.options import FleetOptions, cli_flag

CONNECT = ["--connect", "udpin://127.0.0.1:14999", "--heartbeat-timeout", "0.5"]
FLY = ["--preset", "50m-1obs", "--speed", "5", "--altitude", "4", "--rate", "20"]
HOMES = [(3.0, 3.0), (47.0, 47.0)]  # opposite corners of 50m-1obs


def _run(argv: list[str], capsys) -> tuple[int, str]:  # noqa: ANN001
    """Exit code and stderr of ``uavchaos ARGV`` (argparse's own errors included)."""
    try:
        rc = main(argv)
    except SystemExit as done:  # argparse: invalid choice
        rc = int(done.code or 0)
    return rc, capsys.readouterr().err.strip()


def _fly_args(*flags: str) -> Any:
    return build_parser("fly").parse_args(["fly", *CONNECT, *FLY, *flags])


# ------------------------------------------------------------------ flags and errors
@pytest.mark.parametrize(
    ("flags", "names"),
    [
        (["--vehicles", "2", "--strategy", "grid"], "--strategy (fleet.strategy)"),
        (["--vehicles", "2", "--goal-radius-m", "-1"], "--goal-radius-m (fleet.goal_radius_m)"),
        (["--vehicles", "2", "--goal-radius-m", "near"], "--goal-radius-m"),
        (["--vehicles", "2", "--goal-rule", "any"], "--goal-rule (fleet.goal_rule)"),
        (["--vehicles", "2", "--lane-windows", "part"], "--lane-windows (fleet.lane_windows)"),
        (["--vehicles", "2", "--deconfliction", "stack"], "argument --deconfliction"),
        (["--vehicles", "2", "--vertical-separation", "nan"], "--vertical-separation"),
        (
            ["--vehicles", "2", "--strategy", "shared", "--deconfliction", "horizontal"],
            "--deconfliction: 'horizontal' is not available with --strategy shared",
        ),
        (["--strategy", "shared"], "--strategy is a fleet option: it needs --vehicles"),
        (["--lane-windows", "fixed"], "--lane-windows is a fleet option"),
        (["--separation", "3"], "--separation is a fleet option"),
    ],
)
@pytest.mark.parametrize("command", ["fly", "plan"])
def test_bad_fleet_flags_are_one_line_naming_the_flag(capsys, command, flags, names) -> None:
    """The same refusals from ``fly`` (before connecting: the heartbeat timeout is never
    reached) and ``plan`` (before planning); a fleet flag without a fleet is refused by
    both instead of ignored."""
    argv = [*CONNECT, *FLY] if command == "fly" else ["--preset", "50m-1obs", "--max-time", "5"]
    rc, err = _run([command, *argv, *flags, "--quiet"], capsys)
    assert rc == 2 and "\n" not in err and names in err, err


def test_fly_and_plan_derive_the_same_fleet_flags() -> None:
    """Both commands have every FleetOptions field as a flag and the deconfliction
    flags, from one helper: same choices, same values read back."""
    from uavchaos.planning.fleet.deconfliction import (
        DEFAULT_SEPARATION_M,
        DEFAULT_VERTICAL_SEPARATION_M,
        POLICIES,
    )

    flags = [cli_flag(FleetOptions, n) for n in FleetOptions.model_fields]
    flags += ["--deconfliction", "--separation", "--vertical-separation"]
    actions = {}
    for command in ("fly", "plan"):
        sub = build_parser(command)._subparsers._group_actions[0].choices[command]
        actions[command] = {
            f: (a.choices, a.default, a.metavar, a.help)
            for a in sub._actions
            for f in a.option_strings
            if f in flags
        }
    assert set(actions["fly"]) == set(flags) and actions["fly"] == actions["plan"]
    assert tuple(actions["fly"]["--deconfliction"][0]) == POLICIES
    given = ["--strategy", "shared", "--goal-radius-m", "7", "--goal-rule", "heading+sooner"]
    given += ["--lane-windows", "fixed", "--vertical-separation", "6"]
    plan_args = build_parser("plan").parse_args(["plan", "--preset", "50m-1obs", *given])
    fly_kw = fleet_planner_options(_fly_args(*given))
    assert fly_kw == fleet_planner_options(plan_args)
    assert fly_kw["strategy"] == "shared" and fly_kw["goal_radius_m"] == 7
    assert fly_kw["goal_rule"] == "heading+sooner" and fly_kw["lane_windows"] == "fixed"
    dc = fly_kw["deconfliction"]
    assert (dc.policy, dc.separation_m, dc.vertical_separation_m) == ("layers", 5.0, 6.0)
    defaults = fleet_planner_options(_fly_args())
    assert {
        k: v for k, v in defaults.items() if k != "deconfliction"
    } == FleetOptions().model_dump()
    dc = defaults["deconfliction"]
    assert (dc.policy, dc.separation_m, dc.vertical_separation_m) == (
        POLICIES[0],
        DEFAULT_SEPARATION_M,
        DEFAULT_VERTICAL_SEPARATION_M,
    )


# --------------------------------------------------------- the options reach the plan
def _flown_plan(*flags: str) -> tuple[Any, Any]:
    """The FleetPlanner and FleetPlan ``uavchaos fly --vehicles 2 FLAGS`` would fly for
    two vehicles standing at HOMES (no link: the request's limits, not an autopilot's)."""
    args = _fly_args("--vehicles", "2", "--max-time", "3", *flags)
    flag, items, env, sensor, _, _, fleet_kw, _, _, config = fly_fleet._prepare(args)
    specs = fly_fleet.standing_specs(args, flag, items, sensor, HOMES)
    return fly_fleet.plan_fleet(args, flag, env, specs, config, fleet_kw)


def test_shared_strategy_and_goal_rule_reach_the_flown_plan() -> None:
    fp, plan = _flown_plan(
        "--strategy", "shared", "--goal-radius-m", "7", "--goal-rule", "heading+sooner"
    )
    assert fp.strategy.name == "shared" and fp.shared_map and fp.partition is None
    board = fp.goal_board
    assert board is not None and board.goal_radius_m == 7.0 and board.sooner
    free_m2 = fp.env.free_geometry.area
    for k, fence in enumerate(plan.fences):  # each flies the whole region but the discs
        assert fence.area.equals(fp.parts[k]) and fp.parts[k].area > 0.9 * free_m2
        assert fence.contains(*HOMES[k]) and not fence.contains(*HOMES[1 - k])
    assert [v.altitude_m for v in fp.vehicles_flown] == [4.0, 9.0]  # layers
    samples = [list(s) for s in plan.streams]  # 3 s of plan, both vehicles
    for k, track in enumerate(samples):
        assert track and 2.0 < track[-1].t_s <= 3.0 + 1e-9
        assert all(plan.fences[k].contains(s.north_m, s.east_m) for s in track)


def test_lane_windows_and_deconfliction_reach_the_flown_plan() -> None:
    """Partition (the default): ``--lane-windows fixed`` keeps ``--block-steps`` for
    every vehicle, the default scales it to the part; ``--deconfliction horizontal``
    gives parts the separation apart and one altitude."""
    steps = ["--techniques", "orientation,zoning", "--block-steps", "301"]
    fixed, _ = _flown_plan(*steps, "--lane-windows", "fixed")
    assert fixed.strategy.name == "partition" and fixed.lane_windows == "fixed"
    assert [p.config.block_steps for p in fixed.planners] == [301, 301]
    scaled, plan = _flown_plan(*steps, "--deconfliction", "horizontal", "--separation", "4")
    assert scaled.lane_windows == "scaled"
    assert all(p.config.block_steps < 301 for p in scaled.planners)
    assert scaled.deconfliction.policy == "horizontal"
    assert plan.separation.separation_m == 4.0
    assert scaled.parts[0].distance(scaled.parts[1]) >= 4.0 - 1e-6
    assert len({v.altitude_m for v in scaled.vehicles_flown}) == 1


# --------------------------------------------------------------- one flight, shared
async def _fly_shared() -> dict[str, Any]:
    from tests.test_fleet_flight import start_mock_process

    mock, base = await start_mock_process(HOMES, sysid_base=5)
    argv = [sys.executable, "-m", "uavchaos", "fly", "--vehicles", "2", "--sysid-base", "5"]
    argv += ["--connect", f"udpin://127.0.0.1:{base}", *FLY, "--max-time", "3"]
    argv += ["--strategy", "shared", "--lane-windows", "fixed", "--end", "none"]
    argv += ["--json", "--quiet"]
    try:
        proc = await asyncio.create_subprocess_exec(
            *argv, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
        )
        out, err = await asyncio.wait_for(proc.communicate(), 90)
    finally:
        received = await mock.stop()
    lines = out.decode().strip().splitlines()
    return {
        "rc": proc.returncode,
        "summary": json.loads(lines[-1]) if lines else None,
        "stderr": err.decode(),
        "received": received,
    }


@pytest.mark.timeout(120)
def test_cli_flies_the_shared_strategy_on_the_mock() -> None:
    """``uavchaos fly --vehicles 2 --strategy shared`` against ``python -m sitl_mock
    --count 2``: both fly 3 s of the shared plan on their layers, inside the area, and
    the summary reports the strategy and lane windows flown."""
    r = asyncio.run(_fly_shared())
    assert r["rc"] == 0, r["stderr"][-2000:]
    s = r["summary"]
    assert s["strategy"] == "shared" and s["lane_windows"] == "fixed"
    assert s["deconfliction"]["policy"] == "layers" and s["outcome"] == "completed"
    assert s["separation_events"] == [] and s["max_area_excursion_m"] <= 0.3
    assert [v["altitude_m"] for v in s["vehicles"]] == [4.0, 9.0]
    for k, v in enumerate(s["vehicles"]):
        assert v["sysid"] == 5 + k and v["outcome"] == "completed" and v["error"] is None
        # its plan's last sample up to 3 s (the samples are irregular in time)
        assert 1.0 < v["plan_t_s"] <= 3.05 and v["fence_events"] == []
        assert v["start_ne"] == pytest.approx(list(HOMES[k]), abs=0.05)
        assert r["received"].get(5 + k, 0) > 20  # its setpoints reached its mock


# ------------------------------------------------ landing in layer order, shared region
def test_landing_blocker_names_the_nearest_vehicle_below_within_the_separation() -> None:
    from uavchaos.mavlink.fleet import landing_blocker

    below = [(0, (10.0, 10.0)), (2, (13.0, 10.0))]
    assert landing_blocker((40.0, 40.0), below, 5.0) is None
    assert landing_blocker((10.0, 10.0), [], 5.0) is None
    assert landing_blocker((12.0, 10.0), below, 5.0) == (2, pytest.approx(1.0))
    assert landing_blocker((10.0, 14.0), below, 5.0) == (0, pytest.approx(4.0))
    assert landing_blocker((10.0, 15.0), below, 5.0) is None  # exactly the separation
    j, d = landing_blocker(None, below, 5.0)  # position unknown: not landed
    assert j == -1 and d != d


def test_a_vehicle_above_a_landed_one_is_held_not_landed() -> None:
    """With the shared strategy a vehicle's plan can end right above another vehicle's
    landing spot: landing lowest layer first, the one 2.2 m from the vehicle below stays
    in Hold with an error; the one far from both lands."""
    from types import SimpleNamespace

    from uavchaos.mavlink.fleet import FleetFlight, FleetReport, SeparationConfig

    landed: list[int] = []

    class FakeDrone:
        def __init__(self, k: int, alt_m: float) -> None:
            self.k = k
            self.telemetry = SimpleNamespace(armed=True, relative_alt_m=alt_m, down_m=-alt_m)

        async def land(self) -> None:
            landed.append(self.k)
            self.telemetry.armed = False

        async def wait_until(self, pred, timeout_s):  # noqa: ANN001, ANN201
            return pred()

    # vehicle k's position and layer: 0 on top, far away; 2 is 2.2 m from 1, above it
    where = [(40.0, 40.0, -14.0), (10.0, 10.0, -4.0), (12.0, 11.0, -9.0)]
    ff = FleetFlight.__new__(FleetFlight)  # the landing step alone, no links
    ff.drones = [FakeDrone(k, -p[2]) for k, p in enumerate(where)]
    ff.flights = [SimpleNamespace(vehicle_position=lambda p=p: p) for p in where]
    ff.report = FleetReport(errors=[None] * 3, landed=[False] * 3)
    ff.separation = SeparationConfig(5.0, 5.0)
    ff.land_timeout_s = 1.0
    ff.landing_spots_ne = None  # no spot to go to: held where it is
    asyncio.run(ff._land_in_layer_order())
    assert landed == [1, 0]  # lowest layer first; vehicle 2 held
    assert ff.report.landed == [True, True, False]
    err = ff.report.errors[2]
    assert err is not None and "held at its layer" in err and "2.2 m from vehicle 1" in err
