"""Closed loop in simulated time: multicopter plans flown by the mock's PX4 cascade stay
inside the fence (reported positions), at 5, 10 and 15 m/s, over random areas; the
unicycle plan does not (the issue's finding, kept as a regression check of the harness)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import box

from tests._strategies import box_obstacles, star_polygons
from uavchaos.bench.flight import run_one, simulate_flight
from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import Environment
from uavchaos.planning.planner import PlannerConfig, make_planner
from uavchaos.planning.types import Sensor, StopCondition, Vehicle

EXCURSION_MAX_M = 0.3


def _samples(planner):
    for block in planner.blocks():
        yield from block.samples()


def _field() -> Environment:
    """60 m square with three no-fly squares (the issue's test layout)."""
    obstacles = (box(12, 12, 20, 20), box(35, 10, 43, 18), box(22, 38, 30, 46))
    return Environment(box(0, 0, 60, 60), obstacles, (5.0, 5.0), name="60m-3obs")


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("speed", [5.0, 10.0, 15.0])
def test_multicopter_plan_flown_by_the_cascade_stays_inside(speed, flavour):
    """PX4's offboard cascade, and ArduPilot's PSC gains with its square-root position
    controller (braking at WPNAV_ACCEL 2.5 m/s^2), planned with ArduPilot's limits there."""
    env = _field()
    sensor = Sensor(2.0)
    accel, jerk = (3.0, 4.0) if flavour == "px4" else (2.5, 5.0)  # MPC_* / WPNAV, PSC_JERK
    vehicle = Vehicle(speed_mps=speed, model="multicopter", max_accel_mps2=accel,
                      max_jerk_mps3=jerk)  # fmt: skip
    p = make_planner(env, vehicle, sensor, PlannerConfig(seed=3), StopCondition(None, 240.0))
    flown = simulate_flight(_samples(p), env, sensor, accel_mps2=accel, jerk_mps3=jerk,
                            flavour=flavour, max_time_s=240.0, target=1.01)  # fmt: skip
    assert flown.t_s[-1] > 200.0
    assert flown.max_excursion_m <= EXCURSION_MAX_M
    assert flown.fence_events == 0
    assert flown.coverage[-1] > 0.3
    assert flown.mean_speed_mps > 0.25 * speed


def test_the_unicycle_plan_leaves_the_area_at_speed():
    """What the issue saw: instant turns at 12 m/s carry a real vehicle out."""
    env = _field()
    sensor = Sensor(2.0)
    p = make_planner(env, Vehicle(speed_mps=12.0), sensor, PlannerConfig(seed=3),
                     StopCondition(None, 120.0))  # fmt: skip
    flown = simulate_flight(_samples(p), env, sensor, max_time_s=120.0, target=1.01)
    assert flown.max_excursion_m > 2.0


star_polygon = star_polygons(25.0, 70.0, max_vertices=9, centre_m=0.0)


@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    area=star_polygon,
    obstacles=box_obstacles(1.0, 10.0, 3),
    speed=st.sampled_from([5.0, 10.0, 15.0]),
    accel=st.floats(1.5, 4.0),
    seed=st.integers(0, 1000),
    techniques=st.sampled_from([(), ("orientation", "zoning"), ("orientation", "frontier")]),
)
def test_closed_loop_over_random_areas(area, obstacles, speed, accel, seed, techniques):
    obs = obstacles
    c = area.centroid
    sensor = Sensor(3.0)
    vehicle = Vehicle(speed_mps=speed, model="multicopter", max_accel_mps2=accel)
    cfg = PlannerConfig(seed=seed, transit="logistic" if techniques else None,
                        techniques=techniques, c=1.0)  # fmt: skip
    try:
        env = Environment(area, obs, (c.y, c.x))
        p = make_planner(env, vehicle, sensor, cfg, StopCondition(None, 90.0))
    except InvalidInputError:
        assume(False)
        return
    # the airframe keeps a third more than the plan uses, as PX4's defaults do (MPC_ACC_HOR
    # 3 m/s^2 under a 4-5 m/s^2 airframe): the cascade needs headroom for its feedback
    flown = simulate_flight(_samples(p), env, sensor, accel_mps2=accel, max_time_s=90.0,
                            target=1.01, airframe_accel_mps2=accel * 4.0 / 3.0)  # fmt: skip
    assert flown.max_excursion_m <= EXCURSION_MAX_M
    assert flown.fence_events == 0


def test_the_bench_row_reports_flown_planned_and_ideal():
    run = run_one(("50m-5obs", "boustrophedon sweep", 5.0, 1, True))
    assert run.ideal_t90_s is not None and run.planned_t90_s is not None
    assert run.flown_t90_s is not None
    # the sweep's lane ends brake: slower than the unicycle ideal, flown ~ planned
    assert run.planned_t90_s > run.ideal_t90_s
    assert abs(run.flown_t90_s - run.planned_t90_s) < 0.1 * run.planned_t90_s
    assert run.max_excursion_m <= EXCURSION_MAX_M
    assert run.track is not None and np.all(np.isfinite(run.track["north_m"]))
