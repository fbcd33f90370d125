"""Mission-upload mode against the mock: decimation, upload protocol, AUTO execution."""

from __future__ import annotations

import asyncio

import pytest

from sitl_mock import FaultConfig
from tests._mavlink_helpers import ConcurrentScenarios, connected, lawnmower, min_dist_to_track
from uavchaos.mavlink import Flavour
from uavchaos.mavlink.mission import MissionConfig, build_mission, decimate, fly_mission


def test_decimate_keeps_corners_and_bounds_the_error() -> None:
    plan = lawnmower(rows=3, width_m=30.0, spacing_m=6.0, dt_s=0.05)
    pts = [(s.north_m, s.east_m, s.down_m) for s in plan]
    keep = decimate(pts, 0.5)
    assert len(keep) < len(pts) / 10
    kept = [pts[i] for i in keep]
    corners = {(0.0, 0.0), (0.0, 30.0), (6.0, 30.0), (6.0, 0.0), (12.0, 0.0), (12.0, 30.0)}
    for c in corners:
        assert any(abs(p[0] - c[0]) < 0.5 and abs(p[1] - c[1]) < 0.5 for p in kept)


def test_build_mission_items_and_geofence() -> None:
    plan = lawnmower(rows=2, width_m=20.0)
    from uavchaos.mavlink.geo import GeoOrigin

    cfg = MissionConfig(origin=GeoOrigin(47.0, 8.0, 400.0), geofence=lambda n, e: e < 15.0)
    items, rep = build_mission(plan, cfg, Flavour.ARDUPILOT)
    cmds = [it.command for it in items]
    assert cmds[0] == 16 and cmds[1] == 178 and cmds[2] == 22 and cmds[-1] == 21
    assert rep.waypoints_blocked > 0
    assert all(e < 15.0 for _, e, _ in rep.waypoints)


async def _fly_mission(flavour: str, loss: float) -> tuple:
    plan = lawnmower(rows=2, width_m=12.0, spacing_m=5.0, altitude_m=3.0)
    ap, drone = await connected(flavour, faults=FaultConfig(loss_pct=loss, seed=3))
    try:
        cfg = MissionConfig(origin=ap.origin, speed_mps=10.0, acceptance_m=1.0)
        report = await asyncio.wait_for(fly_mission(drone, plan, cfg), 45)
    finally:
        await drone.close()
        ap.close()
    return ap, report


CASES = [("px4", 0.0), ("ardupilot", 15.0)]


@pytest.fixture(scope="module")
def flights() -> ConcurrentScenarios:
    return ConcurrentScenarios(
        {f"{fl}-{loss:g}": (lambda fl=fl, loss=loss: _fly_mission(fl, loss)) for fl, loss in CASES}
    )


@pytest.mark.timeout(90)
@pytest.mark.parametrize(("flavour", "loss"), CASES)
def test_mission_upload_and_auto_flight(flights, flavour: str, loss: float) -> None:
    ap, report = flights.result(f"{flavour}-{loss:g}")
    assert report.outcome == "completed"
    n_items = report.items_uploaded
    assert len(ap.mission) == n_items
    assert [it.seq for it in ap.mission] == list(range(n_items))
    assert not ap.armed
    corners = [(0.0, 0.0), (0.0, 12.0), (5.0, 12.0), (5.0, 0.0)]
    assert max(min_dist_to_track(corners, ap.track)) < 1.5


def test_fence_aware_mission_keeps_legs_corners_and_stops_inside() -> None:
    """A multicopter plan with obstacles, decimated with the fence: every uploaded leg,
    its corner cut with the acceptance radius (the items' and the autopilot's) and the
    straight stop at the leg's speed from the switch point lie inside the fence (checked
    here with shapely directly), and the items carry the speeds and radii."""
    import math

    from shapely.geometry import LineString, MultiPoint, box
    from shapely.ops import unary_union

    from uavchaos.mavlink.fence import Fence
    from uavchaos.mavlink.geo import GeoOrigin
    from uavchaos.planning.dynamics import stopping_distance_m
    from uavchaos.planning.environment import Environment
    from uavchaos.planning.planner import PlannerConfig, make_planner
    from uavchaos.planning.types import Sensor, StopCondition, Vehicle

    obstacles = (box(12, 12, 20, 20), box(35, 10, 43, 18), box(22, 38, 30, 46))
    env = Environment(box(0, 0, 60, 60), obstacles, (5.0, 5.0))
    p = make_planner(
        env,
        Vehicle(speed_mps=10.0, altitude_m=5.0, model="multicopter"),
        Sensor(2.0),
        PlannerConfig(seed=3),
        StopCondition(None, 60.0),
    )
    plan = [s for b in p.blocks() for s in b.samples()]
    fence = Fence.from_environment(env)
    grown = unary_union(obstacles).buffer(fence.margin_m, join_style="mitre")
    inner = env.area.buffer(-fence.margin_m, join_style="mitre").difference(grown).buffer(1e-7)
    for r_ap in (0.5, 2.0):
        cfg = MissionConfig(
            origin=GeoOrigin(47.0, 8.0, 400.0), fence=fence, acceptance_m=0.5,
            autopilot_acceptance_m=r_ap,
        )  # fmt: skip
        items, rep = build_mission(plan, cfg, Flavour.PX4)
        assert rep.unsafe == []
        wps = [(e, n) for n, e, _ in rep.waypoints]  # x = east
        assert 10 < len(wps) < len(plan)
        wp_items = [it for it in items if it.command == 16]
        assert [it.param2 for it in wp_items] == rep.acceptance_m
        assert all(0 < r <= 0.5 for r in rep.acceptance_m)
        speeds = [it.param2 for it in items if it.command == 178]
        assert max(speeds) > 5.0 and min(speeds) >= 0.2
        for k in range(1, len(wps)):
            a, b = wps[k - 1], wps[k]
            length = math.dist(a, b)
            assert inner.covers(LineString([a, b])), f"leg {k}"
            u = ((b[0] - a[0]) / length, (b[1] - a[1]) / length)
            r_lo = min(rep.acceptance_m[k], r_ap)
            sw = (b[0] - min(r_lo, length) * u[0], b[1] - min(r_lo, length) * u[1])
            d = stopping_distance_m(rep.leg_speeds_mps[k], 3.0, 4.0)
            assert inner.covers(LineString([sw, (sw[0] + d * u[0], sw[1] + d * u[1])])), k
            if k + 1 < len(wps):
                c = wps[k + 1]
                lo = math.dist(b, c)
                r_hi = max(rep.acceptance_m[k], r_ap)
                pin = (b[0] - min(r_hi, length) * u[0], b[1] - min(r_hi, length) * u[1])
                w = min(r_hi, lo) / lo
                pout = (b[0] + w * (c[0] - b[0]), b[1] + w * (c[1] - b[1]))
                assert inner.covers(MultiPoint([pin, b, pout]).convex_hull), f"corner {k}"
