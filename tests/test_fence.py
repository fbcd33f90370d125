"""The vehicle geofence (uavchaos.mavlink.fence): excursion, predicted stop, margin rules."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, box

from uavchaos.errors import InvalidInputError
from uavchaos.mavlink.fence import Fence
from uavchaos.planning.dynamics import stopping_distance_m
from uavchaos.planning.environment import Environment

# area: east 0..50, north 0..40; one obstacle east 20..30, north 10..20 (x = east, y = north)
AREA = box(0.0, 0.0, 50.0, 40.0)
OBSTACLE = box(20.0, 10.0, 30.0, 20.0)
FENCE = Fence(AREA, (OBSTACLE,), margin_m=0.25)


def test_excursion_inside_outside_and_in_an_obstacle() -> None:
    assert FENCE.excursion_m(5.0, 5.0) == 0.0
    assert FENCE.excursion_m(0.0, 0.0) == 0.0  # the edge counts as inside
    assert FENCE.excursion_m(-3.0, 10.0) == pytest.approx(3.0)  # south of the area
    assert FENCE.excursion_m(44.0, 53.0) == pytest.approx(5.0)  # beyond the NE corner
    assert FENCE.excursion_m(15.0, 25.0) == pytest.approx(5.0)  # obstacle centre
    assert FENCE.excursion_m(11.0, 25.0) == pytest.approx(1.0)  # 1 m into the obstacle
    assert math.isinf(FENCE.excursion_m(math.nan, 0.0))
    assert FENCE.contains(5.0, 5.0) and not FENCE.contains(15.0, 25.0)


def test_predicted_stop_follows_the_velocity() -> None:
    # 5 m/s east at 3 m/s^2, 4 m/s^3: stops 6.04 m on (the planner's function)
    d = stopping_distance_m(5.0, 3.0, 4.0)
    pred = FENCE.predict(30.0, 5.0, 0.0, 5.0, 3.0, 4.0)
    assert pred.stopping_distance_m == pytest.approx(d)
    assert (pred.stop_north_m, pred.stop_east_m) == pytest.approx((30.0, 5.0 + d))
    assert not pred.breach
    # the same speed towards the east edge from 45 m: the stop (51 m) is outside
    assert FENCE.predict(30.0, 45.0, 0.0, 5.0, 3.0, 4.0).breach
    # 1 m/s east: stops 0.54 m on; from 49.3 m that leaves the 0.25 m margin
    assert FENCE.predict(30.0, 49.3, 0.0, 1.0, 3.0, 4.0).breach
    assert not FENCE.predict(30.0, 49.0, 0.0, 1.0, 3.0, 4.0).breach
    # inside the margin strip (a plan starting on the edge): only leaving the fence counts
    assert not FENCE.predict(30.0, 49.9, 0.0, 0.0, 3.0, 4.0).breach
    assert not FENCE.predict(30.0, 49.9, 0.0, -1.0, 3.0, 4.0).breach  # moving inwards
    assert FENCE.predict(30.0, 49.9, 0.0, 1.0, 3.0, 4.0).breach  # moving out
    # the stop is inside, but the way there crosses the obstacle (north through it)
    through = FENCE.predict(8.0, 25.0, 12.0, 0.0, 4.0, None)  # 18 m
    assert 20.0 < through.stop_north_m < 39.0 and through.breach
    # a lower acceleration limit stops later
    assert FENCE.predict(30.0, 30.0, 0.0, 5.0, 1.5, 4.0).stopping_distance_m > d


def test_margin_default_is_half_the_plan_edge_offset_and_explicit_ones_are_checked() -> None:
    env = Environment(AREA, (OBSTACLE,), start_ne=(5.0, 5.0))
    assert Fence.from_environment(env).margin_m == pytest.approx(0.25)
    assert Fence.from_environment(
        env, boundary_offset_m=2.0, obstacle_clearance_m=1.0
    ).margin_m == pytest.approx(0.5)
    assert Fence.from_environment(env, 0.0).margin_m == 0.0
    assert Fence.from_environment(env, 0.4).margin_m == pytest.approx(0.4)
    for bad in (2.0, 0.5, -1.0, math.inf):  # 2 m is ArduPilot's FENCE_MARGIN default
        with pytest.raises(InvalidInputError, match="fence_margin_m"):
            Fence.from_environment(env, bad)
    # without obstacles only the boundary offset counts
    open_env = Environment(AREA, (), start_ne=(5.0, 5.0))
    assert Fence.from_environment(open_env, 0.9, obstacle_clearance_m=0.1, boundary_offset_m=1.0)
    with pytest.raises(InvalidInputError, match="fence_margin_m"):
        Fence(box(0, 0, 1, 1), (), margin_m=0.6)  # nothing left inside


@settings(max_examples=200, deadline=None)
@given(
    north_m=st.floats(-10.0, 50.0).map(lambda v: round(v, 6)),
    east_m=st.floats(-10.0, 60.0).map(lambda v: round(v, 6)),
    vn_mps=st.floats(-12.0, 12.0),
    ve_mps=st.floats(-12.0, 12.0),
    accel_mps2=st.floats(0.5, 6.0),
    jerk_mps3=st.one_of(st.none(), st.floats(1.0, 10.0)),
)
def test_property_prediction_agrees_with_the_geometry(
    north_m: float,
    east_m: float,
    vn_mps: float,
    ve_mps: float,
    accel_mps2: float,
    jerk_mps3: float | None,
) -> None:
    pred = FENCE.predict(north_m, east_m, vn_mps, ve_mps, accel_mps2, jerk_mps3)
    speed = math.hypot(vn_mps, ve_mps)
    d = stopping_distance_m(speed, accel_mps2, jerk_mps3)
    assert pred.stopping_distance_m == pytest.approx(d, abs=1e-9)
    assert math.hypot(pred.stop_north_m - north_m, pred.stop_east_m - east_m) == pytest.approx(
        d, abs=1e-6
    )
    exc = FENCE.excursion_m(north_m, east_m)
    assert exc >= 0.0
    free = AREA.difference(OBSTACLE)
    assert (exc == 0.0) == free.covers(Point(east_m, north_m))
    if exc > 0.0:  # outside the fence: the stop is a breach too (you are already out)
        assert pred.breach
    stop_exc = FENCE.excursion_m(pred.stop_north_m, pred.stop_east_m)
    if stop_exc > 0.0:  # a stop outside the raw fence is always a predicted breach
        assert pred.breach
    stop = Point(pred.stop_east_m, pred.stop_north_m)
    if not pred.breach:  # no breach: the stop is inside the fence ...
        assert free.covers(stop)
        if FENCE.inside_margin(north_m, east_m):  # ... and keeps the margin when it had it
            assert free.boundary.distance(stop) >= 0.25 - 1e-6
