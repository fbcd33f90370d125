"""The compiled re-timing of :mod:`uavchaos.planning.trajectory` against the algorithm
written out plainly: its shortcuts (no envelope ray where the nearest edge is out of
reach, no square root where a speed sits at its limit) must not change a single bit, and
its buffers (preallocated, grown on demand, phases as ids) must keep every sample, its
coverage and its phase."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from uavchaos.planning.dynamics import _speed_for_distance, stopping_distance_kernel
from uavchaos.planning.environment import Environment, get_preset
from uavchaos.planning.freespace import build_free_space, first_crossing
from uavchaos.planning.planner import PlannerConfig, make_planner
from uavchaos.planning.trajectory import (
    _SLACK,
    TrajectoryShaper,
    _tangents,
    _up,
    _up_reaches,
    profile_kernel,
)
from uavchaos.planning.types import SampleBlock, Sensor, StopCondition, Vehicle


def reference_speeds(x, y, tx, ty, rev, v0, vehicle: Vehicle, free_space) -> np.ndarray:
    """The profile of ``profile_kernel``'s docstring, every step spelled out: an
    envelope ray from every interior sample, then the forward and backward passes."""
    vmax, amax, delay = vehicle.speed_mps, vehicle.max_accel_mps2, vehicle.brake_delay_s
    jmax = -1.0 if vehicle.max_jerk_mps3 is None else vehicle.max_jerk_mps3
    reach = stopping_distance_kernel(vmax, amax, jmax, delay) + 1.0
    n = len(x)
    blim, kk, qq = [0.0] * n, [0.0] * n, [0.0] * n
    for i in range(n):
        lim = 0.0 if rev[i] else vmax
        if lim > 0.0 and 0 < i < n - 1:
            k, t = first_crossing(x[i], y[i], x[i] + tx[i] * reach, y[i] + ty[i] * reach,
                                  *free_space.arrays, -1)  # fmt: skip
            if k >= 0:
                room = t * reach * (1.0 - 1e-9) - 1e-9
                lim = min(lim, _speed_for_distance(room, amax, jmax, delay))
        blim[i] = lim * lim
        if i + 1 < n:
            c = tx[i] * tx[i + 1] + ty[i] * ty[i + 1]
            # numpy's hypot is libm's, as numba's (Python's math.hypot may differ by an ulp)
            chord = float(np.hypot(x[i + 1] - x[i], y[i + 1] - y[i]))
            kk[i] = 2.0 * chord * amax * _SLACK
            qq[i] = max(8.0 * (1.0 - c), 0.0)
    for i in range(n - 1):
        if qq[i] > 0.0:
            cap = kk[i] / math.sqrt(qq[i])
            blim[i], blim[i + 1] = min(blim[i], cap), min(blim[i + 1], cap)
    b = [v0 * v0] + [0.0] * (n - 1)
    blim[n - 1] = 0.0
    for i in range(n - 1):
        b[i + 1] = min(blim[i + 1], _up(b[i], kk[i], qq[i]))
    for i in range(n - 2, 0, -1):
        b[i] = min(b[i], _up(b[i + 1], kk[i], qq[i]))
    return np.array([v0] + [math.sqrt(v) for v in b[1:]])


def compiled_speeds(x, y, v0, vehicle: Vehicle, free_space):
    n = len(x)
    seg = np.hypot(np.diff(x), np.diff(y))
    tx, ty, rev = np.empty(n), np.empty(n), np.empty(n, dtype=np.bool_)
    _tangents(x, y, seg, n, tx, ty, rev)
    jmax = -1.0 if vehicle.max_jerk_mps3 is None else vehicle.max_jerk_mps3
    scratch = [np.empty(n) for _ in range(5)]
    profile_kernel(x, y, seg, tx, ty, rev, n, v0, vehicle.speed_mps, vehicle.max_accel_mps2,
                   jmax, vehicle.brake_delay_s, *free_space.arrays, *scratch)  # fmt: skip
    return scratch[-1], tx, ty, rev


def wavy_disc() -> Environment:
    """A field of 400 edges with rounded obstacles (the envelope tests many edges)."""
    ang = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    r = 100 + 8 * np.sin(7 * ang)
    area = Polygon(np.c_[100 + r * np.cos(ang), 100 + r * np.sin(ang)])
    obs = [box(60 + 30 * i, 90, 70 + 30 * i, 100).buffer(2, quad_segs=16) for i in range(3)]
    return Environment(area, obs, (50.0, 100.0))


def path_windows(preset, speed: float, seed: int, length: int, count: int):
    """Windows of a real multicopter path (walls, obstacles, transit legs, reversals)."""
    env = get_preset(preset) if isinstance(preset, str) else preset
    p = make_planner(env, Vehicle(speed_mps=speed, model="multicopter"),
                     Sensor(1.0), PlannerConfig(seed=seed, transit="logistic",
                                                techniques=("orientation", "zoning")),
                     StopCondition(0.3, max_time_s=600))  # fmt: skip
    blocks = list(p._path_blocks())
    x = np.concatenate([b.east_m for b in blocks])
    y = np.concatenate([b.north_m for b in blocks])
    keep = np.r_[True, np.hypot(np.diff(x), np.diff(y)) > 1e-9]
    x, y = x[keep], y[keep]
    starts = np.linspace(0, len(x) - length, count).astype(int)
    return p, [(x[s : s + length].copy(), y[s : s + length].copy()) for s in starts]


@pytest.mark.parametrize(("preset", "speed"), [("50m-5obs", 5.0), ("50m-5obs", 12.0),
                                               ("200m-4obs", 1.0), ("wavy", 12.0)])  # fmt: skip
def test_the_compiled_profile_is_the_plain_two_pass_profile_bit_for_bit(preset, speed):
    env = wavy_disc() if preset == "wavy" else preset
    p, windows = path_windows(env, speed, seed=3, length=400, count=6)
    cast = 0
    for x, y in windows:
        for v0 in (0.0, 0.4 * speed):
            got, tx, ty, rev = compiled_speeds(x, y, v0, p.vehicle, p.free_space)
            want = reference_speeds(x, y, tx, ty, rev, v0, p.vehicle, p.free_space)
            np.testing.assert_array_equal(got, want)
            cast += int(np.count_nonzero(got[1:-1] < 0.999 * speed))
    assert cast > 0, "the windows include braked stretches (walls, turns)"


def test_the_profile_is_exact_at_reversals_and_wall_approaches():
    """Head-on at a wall and straight back (a reversal, speed 0), then diagonally at
    another: rays that meet the wall within the stopping distance, rays that just do not,
    samples on both sides of the distance test's threshold."""
    env = Environment.rectangle(40.0, 40.0, start_ne=(20.0, 20.0))
    fs = build_free_space(env, 0.5, 0.5, 1.0)
    vehicle = Vehicle(speed_mps=6.0, model="multicopter")
    up = np.linspace(5.0, 38.0, 200)
    down = np.linspace(37.8, 10.0, 150)
    diag = np.linspace(0.0, 18.5, 120)[1:]
    east = np.r_[np.full(200, 20.0), np.full(150, 20.0), 20.0 + diag]
    north = np.r_[up, down, 10.0 + diag]
    got, tx, ty, rev = compiled_speeds(east, north, 0.0, vehicle, fs)
    assert rev.sum() == 1 and got[199] == 0.0
    assert got[100] > 5.99 and got[190] < 3.0  # cruise, then braking for the wall
    np.testing.assert_array_equal(got, reference_speeds(east, north, tx, ty, rev, 0.0, vehicle, fs))


@settings(max_examples=150, deadline=None)
@given(
    b=st.floats(0.0, 400.0),
    k=st.floats(1e-6, 200.0),
    q=st.one_of(st.just(0.0), st.floats(0.0, 16.0), st.floats(0.0, 1e-9)),
    rel=st.floats(-1e-6, 1e-6),
)
def test_the_square_root_is_skipped_only_where_min_would_give_the_limit(b, k, q, rel):
    up = _up(b, k, q)
    for B in (up, np.nextafter(up, 0.0), np.nextafter(up, np.inf), up * (1 + rel), b):
        B = float(B)
        if _up_reaches(b, k, q, B):
            assert min(B, up) == B
    assert _up_reaches(b, k, q, 0.0)  # at rest: the limit, 0, is always reached


def shaped(blocks, vehicle, fs):
    shaper = TrajectoryShaper(fs, vehicle)
    return shaper, list(shaper.shape(blocks))


def test_long_blocks_duplicates_and_phase_runs_are_kept():
    """Blocks longer than the buffer's first capacity, phase changes inside a commit,
    repeated samples inside a block and at a block's start (dropped, their coverage kept
    by the sample before)."""
    env = Environment.rectangle(120.0, 120.0, start_ne=(60.0, 60.0))
    fs = build_free_space(env, 0.5, 0.5, 1.0)
    vehicle = Vehicle(speed_mps=4.0, model="multicopter")
    s = np.linspace(0.0, 1.0, 9000)
    east = 60.0 + 45.0 * np.sin(2 * np.pi * 3 * s)
    north = 60.0 + 45.0 * np.sin(2 * np.pi * 2 * s + 0.3)
    cov = np.linspace(0.0, 0.8, 9000)
    cuts = [0, 5000, 5003, 7000, 9000]  # a 5000-sample block, a 3-sample one, ...
    phases = ["flow", "transit", "flow", "transit"]
    blocks = []
    for (lo, hi), ph in zip(zip(cuts[:-1], cuts[1:], strict=True), phases, strict=True):
        e, n, c = east[lo:hi].copy(), north[lo:hi].copy(), cov[lo:hi].copy()
        blocks.append([e, n, c, ph])
    # a repeat inside the first block and one at the start of the last block
    e, n, c, _ = blocks[0]
    blocks[0][:3] = np.insert(e, 100, e[99]), np.insert(n, 100, n[99]), np.insert(c, 100, 0.9)
    e, n, c, _ = blocks[3]
    prev = blocks[2]
    blocks[3][:3] = (np.r_[prev[0][-1], e], np.r_[prev[1][-1], n], np.r_[0.95, c])
    sblocks = [SampleBlock(np.arange(len(e)) * 0.1, n, e, np.full(len(e), -10.0), c, ph)
               for e, n, c, ph in blocks]  # fmt: skip
    shaper, out = shaped(sblocks, vehicle, fs)
    got_e = np.concatenate([b.east_m for b in out])
    got_c = np.concatenate([b.coverage for b in out])
    got_ph = np.concatenate([[b.phase] * len(b) for b in out])
    np.testing.assert_array_equal(got_e, east)
    np.testing.assert_array_equal(np.concatenate([b.north_m for b in out]), north)
    want_c = cov.copy()
    want_c[99] = 0.9  # the repeat's coverage went to the sample it repeats
    want_c[7000 - 1] = 0.95
    np.testing.assert_array_equal(got_c, want_c)
    want_ph = np.repeat(phases, np.diff(cuts))
    np.testing.assert_array_equal(got_ph, want_ph)
    assert shaper.emitted == 9000
    t = np.concatenate([b.t_s for b in out])
    assert np.all(np.diff(t) > 0)
    v = np.hypot(np.concatenate([b.vn_mps for b in out]), np.concatenate([b.ve_mps for b in out]))
    a = np.hypot(np.concatenate([b.an_mps2 for b in out]), np.concatenate([b.ae_mps2 for b in out]))
    assert v.max() <= 4.0 + 1e-6 and a.max() <= vehicle.max_accel_mps2 + 1e-6
    assert v[0] == 0.0 and v[-1] == 0.0
    assert v.max() > 3.9  # it does cruise


def test_a_block_split_anywhere_gives_a_trackable_plan_with_the_same_samples():
    """The same path fed in blocks of 1, 7 and 3000 samples: every split keeps every
    sample and the limits (commit windows differ, so the clocks may differ slightly)."""
    env = get_preset("50m-5obs")
    p, windows = path_windows("50m-5obs", 8.0, seed=2, length=3000, count=1)
    x, y = windows[0]
    for size in (1, 7, 3000):
        blocks = [SampleBlock(np.zeros(len(x[i : i + size])), y[i : i + size], x[i : i + size],
                              np.full(len(x[i : i + size]), -10.0), np.zeros(len(x[i : i + size])))
                  for i in range(0, len(x), size)]  # fmt: skip
        _, out = shaped(blocks, p.vehicle, p.free_space)
        np.testing.assert_array_equal(np.concatenate([b.east_m for b in out]), x)
        assert {b.phase for b in out} == {"flow"}
        vn = np.concatenate([b.vn_mps for b in out])
        ve = np.concatenate([b.ve_mps for b in out])
        an = np.concatenate([b.an_mps2 for b in out])
        ae = np.concatenate([b.ae_mps2 for b in out])
        assert np.hypot(vn, ve).max() <= 8.0 + 1e-6
        assert np.hypot(an, ae).max() <= p.vehicle.max_accel_mps2 + 1e-6
    assert env.obstacles


def test_the_speed_check_times_the_shaper_in_place_without_changing_the_plan():
    """bench flight's planning-speed table splits out the re-timing by wrapping the
    shaper's methods on the instance: the wrapped calls are seen (a positive share, below
    the total) and the plan is the one an unwrapped planner makes."""
    from uavchaos.bench.flight import _plan_wall

    env = Environment.rectangle(25.0, 25.0, start_ne=(12.5, 12.5))
    cfg = {"system": "arnold", "index": 3}
    cpu, sim, shaping = _plan_wall(env, Vehicle(speed_mps=5.0, model="multicopter"), cfg, 4)
    assert 0.0 < shaping < cpu
    plain = make_planner(env, Vehicle(speed_mps=5.0, model="multicopter"), Sensor(1.0),
                         PlannerConfig(seed=4, **cfg), StopCondition(0.9)).run()  # fmt: skip
    assert sim == float(plain.t_s[-1])
    assert _plan_wall(env, Vehicle(speed_mps=5.0), cfg, 4)[2] == 0.0
