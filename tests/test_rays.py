"""The "rays" technique: exact gains along a ray, the best cut, straight legs, speed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavchaos.errors import InvalidInputError
from uavchaos.planning.coverage import CoverageGrid, mark_segment
from uavchaos.planning.environment import Environment, get_preset
from uavchaos.planning.planner import PlannerConfig, make_planner
from uavchaos.planning.techniques.rays import best_cut, fillet_arc, leg_time, ray_entries
from uavchaos.planning.types import Sensor, StopCondition, Vehicle


def _grid(model: str, rng: np.random.Generator) -> CoverageGrid:
    env = Environment.rectangle(60.0, 40.0, start_ne=(1.0, 1.0))
    sensor = Sensor(range_m=4.0 if model == "footprint" else 2.0, model=model)  # type: ignore[arg-type]
    grid = CoverageGrid(env, sensor)
    grid.covered[:] = rng.random(grid.covered.shape) < 0.4
    grid.covered &= grid.free
    return grid


@settings(max_examples=60, deadline=None)
@given(
    model=st.sampled_from(["footprint", "thesis"]),
    seed=st.integers(0, 2**31),
    theta=st.floats(0.0, 2 * math.pi),
    length=st.floats(0.5, 70.0),
)
def test_ray_entries_count_what_the_coverage_grid_would_mark(model, seed, theta, length):
    """Cells with entry length <= L are exactly the cells the grid marks for the segment
    [0, L] (the same sensor rule, footprint or thesis), for every prefix L."""
    rng = np.random.default_rng(seed)
    grid = _grid(model, rng)
    x0, y0 = rng.uniform(1, 59), rng.uniform(1, 39)
    ux, uy = math.cos(theta), math.sin(theta)
    out = np.empty(grid.free.size)
    stamp = np.zeros(grid.free.size, dtype=np.int64)
    n = ray_entries(x0, y0, ux, uy, length, grid.covered, grid.free, grid.meta, stamp, 1, out)
    entries = np.sort(out[:n])
    assert np.all(entries >= 0) and np.all(entries <= length)
    for cut in [length, 0.5 * length, 0.1 * length, *entries[:: max(1, n // 5)] + 1e-9]:
        cut = min(float(cut), length)
        covered = grid.covered.copy()
        x1, y1 = x0 + cut * ux, y0 + cut * uy
        marked = mark_segment(x0, y0, x1, y1, covered, grid.free, grid.meta)
        assert int(np.sum(entries <= cut)) == marked


def test_best_cut_maximises_gain_per_second():
    e = np.array([30.0, 1.0, 1.5, 2.0, 31.0, 32.0, 33.0, 34.0, 35.0, 36.0])
    # straight on (turn < 0): L / v; 3 cells in 2 m beat 10 cells in 36 m
    score, cut, k = best_cut(e, e.size, 100.0, 0.5, 1.0, -1.0, 0.0, 0.0)
    assert (k, cut) == (3, 2.0) and score == pytest.approx(1.5)
    # a turn of 20 s makes the long cut worth it: 10 / 56 > 3 / 23
    score, cut, k = best_cut(e, e.size, 100.0, 0.5, 1.0, 20.0, 0.0, 0.0)
    assert (k, cut) == (10, 36.0) and score == pytest.approx(10 / 56)
    # the shortest leg: cells before min_m come with the cut at min_m
    score, cut, k = best_cut(e, e.size, 100.0, 5.0, 1.0, -1.0, 0.0, 0.0)
    assert (k, cut) == (3, 5.0) and score == pytest.approx(0.6)
    # nothing to gain, or a ray shorter than min_m
    assert best_cut(e, 0, 100.0, 0.5, 1.0, -1.0, 0.0, 0.0)[2] == 0
    assert best_cut(e, e.size, 4.0, 5.0, 1.0, -1.0, 0.0, 0.0)[2] == 0


def test_leg_time_is_a_rest_to_rest_profile_after_a_turn():
    assert leg_time(100.0, 10.0, -1.0, 3.0) == pytest.approx(10.0)  # straight on
    assert leg_time(100.0, 10.0, 0.75, 3.0) == pytest.approx(10.0 + 10 / 3 + 0.75)
    assert leg_time(12.0, 10.0, 0.0, 3.0) == pytest.approx(4.0)  # 2 sqrt(12/3)
    assert leg_time(100.0, 10.0, 2.0, 0.0) == pytest.approx(12.0)  # unicycle + turn_s


def _rays_planner(model: str, seed: int, techniques=("orientation", "rays"), extra=None):
    env = Environment.rectangle(150.0, 120.0, start_ne=(3.0, 3.0))
    vehicle = Vehicle(speed_mps=8.0, model=model)  # type: ignore[arg-type]
    cfg = PlannerConfig(
        system="arnold", index=3, transit="logistic", c=1.0, block_steps=301, seed=seed,
        techniques=techniques, extra=extra or {},
    )  # fmt: skip
    return make_planner(env, vehicle, Sensor(range_m=10.0, model="footprint"), cfg,
                        StopCondition(0.9, max_time_s=3000.0))  # fmt: skip


def _rays_plan(model: str, seed: int, techniques=("orientation", "rays"), extra=None):
    p = _rays_planner(model, seed, techniques, extra)
    return p, p.run()


@pytest.mark.parametrize("model", ["unicycle", "multicopter"])
def test_ray_legs_are_straight_and_free(model):
    p, res = _rays_plan(model, 1)
    rays = next(t for t in p.techniques if t.name == "rays")
    assert rays.rays >= 2
    assert res.times_to_target.get(0.9) is not None
    # every transit leg is one straight segment (the multicopter re-times it)
    blocks = list(_rays_planner(model, 1).blocks())
    legs = [b for b in blocks if b.phase == "transit"]
    assert legs
    for b in legs:
        n, e = b.north_m, b.east_m
        if len(b) < 3:
            continue
        d = np.stack([np.diff(n), np.diff(e)], axis=1)
        d = d[np.hypot(d[:, 0], d[:, 1]) > 1e-9]
        cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
        dots = (d[:-1] * d[1:]).sum(axis=1)
        # a block may hold the end of one leg and the start of the next: few corners
        corners = np.sum((np.abs(cross) > 1e-6 * np.hypot(*d[:-1].T) * np.hypot(*d[1:].T))
                         | (dots < 0))  # fmt: skip
        assert corners <= 2


def test_rays_are_seeded_and_deterministic():
    a = _rays_plan("multicopter", 3)[1]
    b = _rays_plan("multicopter", 3)[1]
    c = _rays_plan("multicopter", 4)[1]
    assert np.array_equal(a.north_m, b.north_m) and np.array_equal(a.t_s, b.t_s)
    assert not (a.north_m.shape == c.north_m.shape and np.array_equal(a.north_m, c.north_m))


def test_rays_cover_faster_than_the_chase_for_a_multicopter():
    """The reason the technique exists (docs/flight.md): planned time to 90 % on a field
    with a camera footprint, median of three seeds, against the 1000-leg chase."""
    chase = {"frontier_chain": 1000, "frontier_goal": "nearest", "frontier_min_m": 1.35,
             "frontier_size_power": 0.0, "frontier_min_cells": 1}  # fmt: skip
    t_rays, t_chase = [], []
    for seed in (1, 2, 3):
        t_rays.append(_rays_plan("multicopter", seed)[1].times_to_target[0.9])
        res = _rays_plan("multicopter", seed, ("orientation", "frontier"), chase)[1]
        t_chase.append(res.times_to_target.get(0.9, math.inf))
    assert np.median(t_rays) < 0.9 * np.median(t_chase)


def test_logistic_headings_are_uniform():
    p, _ = _rays_plan("unicycle", 5)
    rays = next(t for t in p.techniques if t.name == "rays")
    u = np.array([rays._u() for _ in range(20_000)])
    hist, _ = np.histogram(u, bins=10, range=(0.0, 1.0))
    assert hist.min() > 0.8 * 2000 and hist.max() < 1.2 * 2000


@pytest.mark.parametrize(
    "key,value", [("ray_min_m", 0.0), ("ray_candidates", 0), ("ray_accel_mps2", -1.0)]
)
def test_bad_ray_options_name_the_field(key, value):
    with pytest.raises(InvalidInputError) as err:
        make_planner(get_preset("50m-0obs"), Vehicle(), Sensor(),
                     PlannerConfig(techniques=("rays",), transit="logistic",
                                   extra={key: value}), StopCondition(0.9))  # fmt: skip
    assert f"planner.extra.{key}" in str(err.value)


def test_ray_max_s_bounds_every_leg():
    """No ray leg is longer than ray_max_s at the vehicle's speed (unicycle: exact)."""
    p = _rays_planner("unicycle", 2, extra={"ray_max_s": 2.0, "ray_spread_deg": 60.0})
    blocks = list(p.blocks())
    rays = next(t for t in p.techniques if t.name == "rays")
    assert rays.rays >= 5
    n = np.concatenate([b.north_m for b in blocks if b.phase == "transit"])
    e = np.concatenate([b.east_m for b in blocks if b.phase == "transit"])
    t = np.concatenate([b.t_s for b in blocks if b.phase == "transit"])
    # the unicycle flies a leg at constant speed: a leg is a run of samples on one line,
    # and at 8 m/s for at most 2 s it spans at most 16 m (plus one sample step)
    d = np.stack([np.diff(n), np.diff(e)], axis=1)
    heading = np.arctan2(d[:, 0], d[:, 1])
    turns = np.flatnonzero(np.abs(np.diff(np.unwrap(heading))) > 1e-6) + 1
    for seg in np.split(np.arange(len(d)), turns):
        if len(seg) == 0 or np.any(np.diff(t[seg[0] : seg[-1] + 2]) > 1.0):
            continue  # a gap: two blocks of different legs
        length = np.hypot(*d[seg].sum(axis=0))
        assert length <= 16.0 + 8.0 * 0.1 + 1e-6


def test_ray_spread_picks_among_distinct_headings():
    from uavchaos.planning.techniques.rays import _angle, best_spread

    rays = [(9.0, 0.00, 5.0), (8.0, 0.10, 5.0), (7.0, 3.00, 5.0), (6.0, 6.20, 5.0),
            (5.0, 1.60, 5.0), (4.0, 4.70, 5.0)]  # fmt: skip
    assert [r[1] for r in best_spread(rays, 3, 0.0)] == [0.0, 0.1, 3.0]
    # 90 degrees apart: 0.1 and 6.2 (= -0.08) are too close to 0.0, 1.6 to 3.0
    assert [r[1] for r in best_spread(rays, 3, math.pi / 2)] == [0.0, 3.0, 4.7]
    assert [r[1] for r in best_spread(rays, 2, math.pi / 2)] == [0.0, 3.0]
    assert _angle(0.1, 2 * math.pi - 0.1) == pytest.approx(0.2)
    assert _angle(0.0, math.pi) == pytest.approx(math.pi)


@settings(max_examples=80, deadline=None)
@given(
    theta_in=st.floats(-math.pi, math.pi),
    turn=st.floats(0.05, 3.0) | st.floats(-3.0, -0.05),
    r=st.floats(0.3, 40.0),
)
def test_fillet_arc_is_tangent_to_both_legs(theta_in, turn, r):
    """The rounded corner: on one circle of radius r, from the tangent point on the first
    leg to the one on the second, each t = r tan(phi / 2) from the corner, points at most
    one step apart, and tangent to both legs at its ends."""
    ex, ey, step = 10.0, -5.0, 1.0
    theta_out = theta_in + turn
    phi = abs(turn)
    t = r * math.tan(0.5 * phi)
    xs, ys = fillet_arc(ex, ey, theta_in, theta_out, t, r, step)
    ui = np.array([math.cos(theta_in), math.sin(theta_in)])
    uo = np.array([math.cos(theta_out), math.sin(theta_out)])
    np.testing.assert_allclose([xs[0], ys[0]], np.array([ex, ey]) - t * ui, atol=1e-9)
    np.testing.assert_allclose([xs[-1], ys[-1]], np.array([ex, ey]) + t * uo, atol=1e-6 * (1 + t))
    side = math.copysign(1.0, turn)
    centre = np.array([xs[0], ys[0]]) + side * r * np.array([-ui[1], ui[0]])
    np.testing.assert_allclose(np.hypot(xs - centre[0], ys - centre[1]), r, rtol=1e-6)
    assert np.hypot(np.diff(xs), np.diff(ys)).max() <= step + 1e-9
    # tangent at the ends: the first and last chords point along the legs
    first = np.array([xs[1] - xs[0], ys[1] - ys[0]])
    last = np.array([xs[-1] - xs[-2], ys[-1] - ys[-2]])
    if len(xs) > 3:
        assert first @ ui > 0.9 * np.linalg.norm(first) * math.cos(0.5 * step / r)
        assert last @ uo > 0.9 * np.linalg.norm(last) * math.cos(0.5 * step / r)


def _slow_share(res, vehicle) -> float:
    v = np.hypot(res.vn_mps, res.ve_mps)
    dt = np.diff(res.t_s)
    return float(dt[v[:-1] < 0.5 * vehicle.speed_mps].sum() / dt.sum())


def test_rounded_turns_fly_faster_and_stay_trackable():
    """``ray_fillet_m``: a multicopter rounds the corners between legs (arcs flown at
    sqrt(a r)) instead of stopping at each; the plan keeps the multicopter contract (speed,
    acceleration, braking envelope in the free region: obstacles included) and spends less
    of its time below half speed; the unicycle ignores the option (turns are free)."""
    from tests.test_trajectory import check_trackable

    env = Environment.rectangle(150.0, 120.0, start_ne=(3.0, 3.0))
    env = Environment(env.area, [env.area.centroid.buffer(15.0)], (3.0, 3.0), name="ring")
    vehicle = Vehicle(speed_mps=8.0, model="multicopter")
    slow = {}
    for fillet in ("none", "auto"):
        shares, fillets = [], 0
        for seed in (1, 2, 4):
            cfg = PlannerConfig(
                system="arnold", index=3, transit="logistic", c=1.0, block_steps=301,
                seed=seed, techniques=("orientation", "rays"), extra={"ray_fillet_m": fillet},
            )  # fmt: skip
            p = make_planner(env, vehicle, Sensor(range_m=4.0, model="footprint"), cfg,
                             StopCondition(0.9, max_time_s=3000.0))  # fmt: skip
            res = p.run()
            fillets += next(t for t in p.techniques if t.name == "rays").fillets
            check_trackable(res, vehicle, env.free_geometry)
            assert res.times_to_target.get(0.9) is not None
            shares.append(_slow_share(res, vehicle))
        assert (fillets > 0) == (fillet == "auto")
        slow[fillet] = float(np.median(shares))
    assert slow["auto"] < slow["none"]
    uni = [
        _rays_plan("unicycle", 2, extra={"ray_fillet_m": f})[1].north_m for f in ("none", "auto")
    ]
    assert np.array_equal(uni[0], uni[1])
