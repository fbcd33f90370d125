"""Multicopter trajectories: every plan the multicopter model produces can be tracked
(speed, acceleration, braking envelope), keeps the path and its coverage, stays lazy and
reproducible, and refuses limits that cannot be flown."""

from __future__ import annotations

import itertools
import pickle

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString

from tests._strategies import box_obstacles, star_polygons
from uavchaos.errors import InvalidInputError
from uavchaos.planning.baselines import make_baseline
from uavchaos.planning.dynamics import (
    max_speed_for_distance,
    stopping_distance_m,
)
from uavchaos.planning.environment import Environment, get_preset
from uavchaos.planning.planner import Planner, PlannerConfig, make_planner
from uavchaos.planning.techniques import technique_names
from uavchaos.planning.types import Sensor, StopCondition, Vehicle
from uavchaos.systems import SYSTEMS

TOL = 1e-6


def check_trackable(res, vehicle: Vehicle, free_geometry) -> None:
    """The multicopter contract, checked on a finished plan."""
    assert res.vn_mps is not None, "a multicopter plan carries velocity and acceleration"
    v = np.hypot(res.vn_mps, res.ve_mps)
    a = np.hypot(res.an_mps2, res.ae_mps2)
    dt = np.diff(res.t_s)
    assert np.all(dt > 0), "time stamps increase"
    assert v.max() <= vehicle.speed_mps + TOL
    assert a.max() <= vehicle.max_accel_mps2 + TOL
    # the interval accelerations integrate the sampled velocities exactly
    np.testing.assert_allclose(res.vn_mps[1:], res.vn_mps[:-1] + res.an_mps2[:-1] * dt, atol=1e-7)
    np.testing.assert_allclose(res.ve_mps[1:], res.ve_mps[:-1] + res.ae_mps2[:-1] * dt, atol=1e-7)
    # mean speed over each interval (chord / time) within the bound too
    chord = np.hypot(np.diff(res.north_m), np.diff(res.east_m))
    assert np.max(chord / dt) <= vehicle.speed_mps + TOL
    # the plan starts and (having reached its target) ends at rest
    assert v[0] == 0.0
    # braking envelope: the straight stopping segment along the velocity stays free (from
    # every sample in the free region: an approach leg from a start inside the margins
    # begins outside it, at rest)
    grown = free_geometry.buffer(1e-6)
    inside = shapely.contains_xy(grown, res.east_m, res.north_m)
    for i in np.flatnonzero((v > 1e-9) & inside):
        d = stopping_distance_m(
            v[i], vehicle.max_accel_mps2, vehicle.max_jerk_mps3, vehicle.brake_delay_s
        )
        ux, uy = res.ve_mps[i] / v[i], res.vn_mps[i] / v[i]
        seg = LineString(
            [(res.east_m[i], res.north_m[i]), (res.east_m[i] + d * ux, res.north_m[i] + d * uy)]
        )
        assert grown.contains(seg), f"stopping segment at sample {i} leaves the free region"


def unicycle_twin(vehicle: Vehicle) -> Vehicle:
    return Vehicle(speed_mps=vehicle.speed_mps, altitude_m=vehicle.altitude_m)


def test_stopping_distance_matches_the_reference_numbers():
    # shared/reference: about 6 m at 5 m/s, 3 m/s^2, 4 m/s^3; about 27 m at 12 m/s
    assert stopping_distance_m(5.0, 3.0, 4.0) == pytest.approx(6.04, abs=0.01)
    assert stopping_distance_m(12.0, 3.0, 4.0) == pytest.approx(28.5, abs=0.01)
    assert stopping_distance_m(12.0, 3.0) == pytest.approx(24.0)
    for v in (0.0, 0.3, 4.0, 15.0):
        d = stopping_distance_m(v, 2.0, 5.0)
        assert max_speed_for_distance(d, 2.0, 5.0) == pytest.approx(v, abs=1e-9)
        d = stopping_distance_m(v, 2.0, None, 0.2)
        assert d == pytest.approx(v * v / 4.0 + 0.2 * v)
        assert max_speed_for_distance(d, 2.0, None, 0.2) == pytest.approx(v, abs=1e-9)


star_polygon = star_polygons(15.0, 60.0)

TECHNIQUE_SETS = [()] + [
    ("orientation", name) for name in sorted(technique_names()) if name != "orientation"
]


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    area=star_polygon,
    obstacles=box_obstacles(0.5, 12.0, 4),
    system=st.sampled_from(sorted(SYSTEMS)),
    seed=st.integers(0, 2**31),
    speed=st.floats(2.0, 15.0),
    accel=st.floats(1.0, 6.0),
    jerk=st.one_of(st.none(), st.floats(1.0, 20.0)),
    techniques=st.sampled_from(TECHNIQUE_SETS),
)
def test_multicopter_plans_are_trackable_over_random_areas(
    area, obstacles, system, seed, speed, accel, jerk, techniques
):
    obs = obstacles
    c = area.centroid
    vehicle = Vehicle(speed_mps=speed, model="multicopter", max_accel_mps2=accel,
                      max_jerk_mps3=jerk)  # fmt: skip
    transit = "logistic" if techniques else None
    try:
        env = Environment(area, obs, (c.y, c.x))
        cfg = PlannerConfig(system=system, index=1, seed=seed, transit=transit,
                            techniques=techniques, c=1.0)  # fmt: skip
        stop = StopCondition(0.5, max_time_s=400.0)
        planner = make_planner(env, vehicle, Sensor(2.0), cfg, stop)
        # the unicycle twin flies the multicopter's transit line (steps of v^2/a)
        step = max(speed * cfg.dt_s, speed * speed / accel)
        extra = {"transit_step_m": step} if transit and step > speed * cfg.dt_s else {}
        if "rays" in techniques:  # and the multicopter's leg-time model
            extra |= {"ray_accel_mps2": accel, "ray_turn_s": accel / jerk if jerk else 0.0}
        twin_cfg = PlannerConfig(system=system, index=1, seed=seed, transit=transit,
                                 techniques=techniques, c=1.0, extra=extra)  # fmt: skip
        twin = make_planner(env, unicycle_twin(vehicle), Sensor(2.0), twin_cfg, stop)
    except InvalidInputError:
        assume(False)
        return
    res = planner.run()
    check_trackable(res, vehicle, planner.free_space.geometry)
    # the same path (positions) as the unicycle plan, re-timed
    assert_same_path(res, twin.run())
    assert res.t_s[-1] <= 400.0 + 1e-9


def assert_same_path(res, ref) -> None:
    """``res`` visits the unicycle plan's samples in order (duplicates dropped) with the
    same coverage; any other sample is the midpoint of the chord between its neighbours
    (added between two samples at rest)."""
    keep = np.r_[True, np.hypot(np.diff(ref.north_m), np.diff(ref.east_m)) > 1e-9]
    rn, re, rc = ref.north_m[keep], ref.east_m[keep], ref.coverage[keep]
    j = 0
    for i in range(len(res.t_s)):
        if j < len(rn) and res.north_m[i] == rn[j] and res.east_m[i] == re[j]:
            assert res.coverage[i] == rc[j]
            j += 1
            continue
        assert 0 < i < len(res.t_s) - 1, f"sample {i} is not on the unicycle path"
        assert res.north_m[i] == pytest.approx(0.5 * (res.north_m[i - 1] + res.north_m[i + 1]))
        assert res.east_m[i] == pytest.approx(0.5 * (res.east_m[i - 1] + res.east_m[i + 1]))
    # all of it, unless the trajectory's own time limit (400 s) cut it
    assert j >= len(rn) - 1 or res.t_s[-1] + np.diff(res.t_s).max() >= 400.0


@pytest.mark.parametrize("name", ["boustrophedon", "random", "levy"])
def test_baselines_fly_under_the_same_limits(name):
    env = get_preset("50m-4obs")
    vehicle = Vehicle(speed_mps=8.0, model="multicopter")
    bl = make_baseline(name, env, vehicle, Sensor(1.0), StopCondition(0.6, max_time_s=3000), 3)
    res = bl.run()
    check_trackable(res, vehicle, bl.free_space.geometry)
    assert np.hypot(res.vn_mps[-1], res.ve_mps[-1]) == 0.0  # ends at rest
    assert bl.times_to_target.get(0.6) == pytest.approx(res.t_s[-1])


def test_turns_brake_and_walls_are_approached_slowly():
    """A sweep must slow down for its lane ends: flown time > unicycle time, and the speed
    at the lane ends is well below the cruise speed."""
    env = Environment.rectangle(120.0, 80.0, start_ne=(1.0, 1.0))
    vehicle = Vehicle(speed_mps=10.0, model="multicopter")
    fly = make_baseline("boustrophedon", env, vehicle, Sensor(5.0), StopCondition(0.9)).run()
    ideal = make_baseline("boustrophedon", env, unicycle_twin(vehicle), Sensor(5.0),
                          StopCondition(0.9)).run()  # fmt: skip
    assert fly.t_s[-1] > ideal.t_s[-1] * 1.05
    v = np.hypot(fly.vn_mps, fly.ve_mps)
    near_wall = (fly.east_m < 1.0) | (fly.east_m > 119.0)
    assert v[near_wall].max() < 0.5 * vehicle.speed_mps
    assert v.max() == pytest.approx(vehicle.speed_mps)


def test_thesis_unicycle_unchanged_and_multicopter_slower_at_speed():
    env = get_preset("50m-0obs")
    stop = StopCondition(0.5)
    uni = make_planner(env, Vehicle(speed_mps=6.0), config=PlannerConfig(seed=1), stop=stop)
    res_u = uni.run()
    assert res_u.vn_mps is None  # the thesis' robot carries no dynamics
    dt = np.diff(res_u.t_s)
    speed = np.hypot(np.diff(res_u.north_m), np.diff(res_u.east_m)) / dt
    assert np.median(speed) == pytest.approx(6.0, rel=1e-3) and speed.max() <= 6.0 * 1.01
    mc = make_planner(env, Vehicle(speed_mps=6.0, model="multicopter"),
                      config=PlannerConfig(seed=1), stop=stop)  # fmt: skip
    res_m = mc.run()
    assert mc.times_to_target[0.5] > uni.times_to_target[0.5]
    assert mc.times_to_target[0.5] == pytest.approx(res_m.t_s[-1])


@pytest.mark.parametrize("patrol", [False, True])
def test_a_multicopter_checkpoint_continues_with_the_same_samples(patrol):
    stop = StopCondition(patrol=True, rearm_coverage=0.3) if patrol else StopCondition(0.9)
    cfg = PlannerConfig(seed=5, transit="logistic", techniques=("orientation", "zoning"))
    vehicle = Vehicle(speed_mps=7.0, model="multicopter")
    p = Planner(get_preset("50m-5obs"), vehicle, config=cfg, stop=stop)
    made: list = []
    p.checkpoint_every_samples = 1500
    p.checkpoint_sink = lambda seq, c: made.append((seq, c))
    cols = []
    for b in p.blocks():
        cols.append(np.c_[b.t_s, b.north_m, b.east_m, b.coverage, b.vn_mps, b.ae_mps2])
        if sum(len(x) for x in cols) > 9000:
            break
    full = np.concatenate(cols)
    assert len(made) >= 2
    for seq, ckpt in made[:3]:
        src = pickle.loads(pickle.dumps(ckpt))
        rest, n = [], 0
        for b in src.blocks():
            rest.append(np.c_[b.t_s, b.north_m, b.east_m, b.coverage, b.vn_mps, b.ae_mps2])
            n += len(b)
            if seq + n >= len(full):
                break
        got = np.concatenate(rest)[: len(full) - seq]
        np.testing.assert_array_equal(got, full[seq : seq + len(got)])


def test_a_multicopter_patrol_is_lazy_and_endless():
    stop = StopCondition(patrol=True, rearm_coverage=0.2)
    vehicle = Vehicle(speed_mps=5.0, model="multicopter")
    p = make_planner(get_preset("50m-1obs"), vehicle, config=PlannerConfig(seed=2), stop=stop)
    blocks = list(itertools.islice(p.blocks(), 40))
    t = np.concatenate([b.t_s for b in blocks])
    assert np.all(np.diff(t) > 0)
    assert p.times_to_target.get(0.2) is not None
    assert any(np.any(np.diff(b.coverage) < 0) for b in blocks) or len(p.lap_times_s) >= 1


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"max_accel_mps2": 0.0}, "vehicle.max_accel_mps2"),
        ({"max_accel_mps2": -1.0}, "vehicle.max_accel_mps2"),
        ({"max_jerk_mps3": 0.0}, "vehicle.max_jerk_mps3"),
        ({"speed_mps": 15.0, "max_speed_mps": 12.0}, "vehicle.speed_mps"),
        ({"model": "helicopter"}, "vehicle.model"),
        ({"brake_delay_s": -0.1}, "vehicle.brake_delay_s"),
    ],
)
def test_limits_that_cannot_be_flown_name_the_field(kwargs, field):
    with pytest.raises(InvalidInputError) as exc:
        Vehicle(**{"model": "multicopter", **kwargs})
    assert exc.value.field == field


def test_an_area_too_small_to_brake_in_is_refused():
    env = Environment.rectangle(20.0, 20.0, start_ne=(10.0, 10.0))
    with pytest.raises(InvalidInputError) as exc:
        make_planner(env, Vehicle(speed_mps=15.0, model="multicopter"))
    assert exc.value.field == "vehicle.speed_mps"
    assert "too small to brake" in str(exc.value)
    make_planner(env, Vehicle(speed_mps=15.0))  # the unicycle does not brake
    make_planner(env, Vehicle(speed_mps=4.0, model="multicopter"))


def test_a_multicopter_transit_line_turns_only_every_turn_radius():
    """The chaotic transit line of a multicopter takes steps of v^2/a (one map iterate
    each), flown as straight pieces of v dt: far fewer turns than the thesis' line."""
    env = Environment.rectangle(300.0, 300.0, start_ne=(5.0, 5.0))
    cfg = PlannerConfig(seed=4, transit="logistic", techniques=("orientation", "chase"), c=3.0,
                        block_steps=101)  # fmt: skip

    def turns(vehicle: Vehicle) -> tuple[int, float]:
        res = make_planner(env, vehicle, Sensor(10.0, "footprint"), cfg,
                           StopCondition(0.5, max_time_s=3000.0)).run()  # fmt: skip
        m = res.phase == "transit"
        dn, de = np.diff(res.north_m), np.diff(res.east_m)
        h = np.arctan2(dn, de)
        bend = np.abs(np.angle(np.exp(1j * np.diff(h))))
        both = m[1:-1] & m[2:]
        return int(np.count_nonzero(bend[both] > 0.05)), float(np.sum(np.hypot(dn, de)[m[1:]]))

    uni_turns, uni_len = turns(Vehicle(speed_mps=8.0))
    mc_turns, mc_len = turns(Vehicle(speed_mps=8.0, model="multicopter"))
    assert uni_turns / uni_len > 0.5  # the thesis' line turns at almost every 0.8 m step
    assert mc_turns / mc_len < 1.5 / (8.0**2 / 3.0)  # about one turn per v^2/a = 21 m


@pytest.mark.parametrize("value", [0, -2.0, "fast", True])
def test_bad_transit_step_names_the_option(value):
    with pytest.raises(InvalidInputError) as exc:
        PlannerConfig(transit="logistic", techniques=("zoning",),
                      extra={"transit_step_m": value})  # fmt: skip
    assert exc.value.field == "planner.extra.transit_step_m"


def test_two_stops_in_a_row_get_a_midpoint_and_stay_finite():
    """A path that reverses twice in a row (back and forth along an edge, as a transit
    push-out can) has two samples at rest next to each other: the shaper adds the chord's
    midpoint so the interval between them can be flown."""
    from uavchaos.planning.freespace import build_free_space
    from uavchaos.planning.trajectory import TrajectoryShaper
    from uavchaos.planning.types import SampleBlock

    env = Environment.rectangle(60.0, 60.0, start_ne=(30.0, 10.0))
    fs = build_free_space(env, 0.5, 0.5, 1.0)
    north = np.array([30.0, 30.0, 30.0, 30.0, 30.0, 30.0, 30.0])
    east = np.array([10.0, 11.0, 12.0, 11.5, 12.2, 13.0, 14.0])  # reversals at 2 and 3
    blk = SampleBlock(np.arange(7.0), north, east, np.full(7, -10.0), np.linspace(0, 0.1, 7))
    vehicle = Vehicle(speed_mps=5.0, model="multicopter")
    shaper = TrajectoryShaper(fs, vehicle)
    out = list(shaper.shape([blk]))
    t = np.concatenate([b.t_s for b in out])
    assert np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)
    assert shaper.midpoints == 1
    e = np.concatenate([b.east_m for b in out])
    assert len(e) == 8 and e[3] == pytest.approx(11.75)
    a = np.hypot(np.concatenate([b.an_mps2 for b in out]), np.concatenate([b.ae_mps2 for b in out]))
    assert a.max() <= vehicle.max_accel_mps2 + TOL
