"""The hybrid planner: safety invariant for every technique combination, determinism,
continuity, and (slow) reproduction of the thesis' headline numbers."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tests.test_planner import star_polygon
from uavchaos.planning.environment import PRESETS, get_preset
from uavchaos.planning.planner import Planner, PlannerConfig
from uavchaos.planning.techniques import technique_names
from uavchaos.planning.techniques.zoning import POLICIES
from uavchaos.planning.types import StopCondition

# Every registered technique alone, with orientation, with scaling and with both (and
# the thesis' combinations): a technique is covered by registering it.
TECHNIQUE_SETS = list(
    dict.fromkeys(
        [
            combo
            for r in range(1, 4)
            for combo in itertools.combinations(("orientation", "zoning", "scaling"), r)
        ]
        + [
            tuple(dict.fromkeys(n for n in ("orientation", t, "scaling") if n in keep))
            for t in technique_names()
            for keep in ({t}, {"orientation", t}, {t, "scaling"}, {"orientation", t, "scaling"})
        ]
    )
)


def check_safe(env, res, v: float = 1.0) -> None:
    """No sample outside the area or in an obstacle; speed <= 1.05 v; continuous path."""
    assert all(env.contains(n, e) for n, e in zip(res.north_m, res.east_m, strict=True))
    dt = np.diff(res.t_s)
    assert (dt > 0).all()
    step = np.hypot(np.diff(res.north_m), np.diff(res.east_m))
    assert (step / dt).max() <= 1.05 * v
    # no jump between consecutive samples (beyond the speed check: a sample every <= 1 s)
    assert step.max() < max(1.0, 1.05 * v * 1.0)


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    preset=st.sampled_from(list(PRESETS)),
    techniques=st.sampled_from(TECHNIQUE_SETS),
    seed=st.one_of(st.none(), st.integers(0, 10_000)),
    system=st.sampled_from([("arnold", "logistic"), ("lorenz", "henon"), ("arnold", "henon")]),
    c=st.sampled_from([0.1, 0.65, 1.0, 2.0]),
    f=st.sampled_from([1.0, 2.0, 4.0]),
    policy=st.sampled_from(sorted(POLICIES)),
)
def test_safety_invariant_every_combination(preset, techniques, seed, system, c, f, policy):
    env = get_preset(preset)
    flow, transit = system
    cfg = PlannerConfig(
        system=flow,
        transit=transit,
        techniques=techniques,
        seed=seed,
        c=c,
        f=f,
        block_steps=301,
        extra={"zone_policy": policy, "frontier_chain": 3},
    )
    hits = 10 if preset.startswith("50m") else 100
    cfg = PlannerConfig(**{**cfg.__dict__, "hit_threshold": hits})
    res = Planner(env, config=cfg, stop=StopCondition(max_time_s=400.0)).run()
    check_safe(env, res)


def test_every_200m_and_100m_preset_safe_for_the_full_hybrid() -> None:
    for preset in [p for p in PRESETS if not p.startswith("50m")]:
        env = get_preset(preset)
        cfg = PlannerConfig(
            techniques=("orientation", "zoning", "scaling"), f=2.0, c=1.0, block_steps=201
        )
        res = Planner(env, config=cfg, stop=StopCondition(max_time_s=600.0)).run()
        check_safe(env, res)


def test_transits_happen_and_are_continuous() -> None:
    env = get_preset("50m-5obs")
    cfg = PlannerConfig(techniques=("orientation", "zoning"), c=1.0, seed=4)
    planner = Planner(env, config=cfg, stop=StopCondition(max_time_s=3000.0))
    res = planner.run()
    zoning = planner.techniques[1]
    assert zoning.transits > 0
    assert (res.phase == "transit").any()
    check_safe(env, res)
    # every reached goal is in the free region (never a midpoint in an obstacle)
    for x, y in zoning.goals:
        assert env.contains(y, x)


def test_same_seed_same_samples() -> None:
    env = get_preset("50m-4obs")
    cfg = PlannerConfig(techniques=("orientation", "frontier", "scaling"), f=2.0, seed=11, c=1.0)
    a = Planner(env, config=cfg, stop=StopCondition(max_time_s=1500.0)).run()
    b = Planner(env, config=cfg, stop=StopCondition(max_time_s=1500.0)).run()
    for name in ("t_s", "north_m", "east_m", "coverage"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    c = Planner(
        env,
        config=PlannerConfig(techniques=("orientation", "frontier"), seed=12, c=1.0),
        stop=StopCondition(max_time_s=1500.0),
    ).run()
    assert not np.array_equal(a.east_m[:2000], c.east_m[:2000])


def test_hybrid_reaches_target_and_stops_there() -> None:
    env = get_preset("50m-0obs")
    cfg = PlannerConfig(techniques=("orientation", "zoning"), c=0.65)
    res = Planner(env, config=cfg, stop=StopCondition(target_coverage=0.5)).run()
    assert res.final_coverage >= 0.5
    t50 = res.time_to(0.5)
    assert t50 is not None and t50 <= res.t_s[-1]


@pytest.mark.slow
def test_hybrid_beats_standard_in_50m_presets_over_seeds() -> None:
    from uavchaos.bench.thesis import hybrid_50m_summary

    summary = hybrid_50m_summary(n_seeds=20)
    assert all(row["improvement_pct"] > 0 for row in summary)
    assert np.mean([row["improvement_pct"] for row in summary]) >= 25.0


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    area=star_polygon,
    obstacles=st.lists(
        st.tuples(
            st.floats(-30, 30), st.floats(-30, 30), st.floats(0.5, 10), st.floats(0.5, 10),
            st.floats(0, 90),
        ),
        max_size=4,
    ),
    techniques=st.sampled_from(TECHNIQUE_SETS),
    transit=st.sampled_from(["logistic", "henon"]),
    seed=st.one_of(st.none(), st.integers(0, 2**31)),
    speed=st.floats(0.5, 8.0),
    chain=st.sampled_from([1, 5, 200]),
    goal=st.sampled_from(["deepest", "nearest"]),
    window=st.sampled_from(["auto", "none", 6.0]),
)  # fmt: skip
def test_safety_invariant_hybrids_over_random_areas(
    area, obstacles, techniques, transit, seed, speed, chain, goal, window
):
    """Every technique combination on random star areas with rotated obstacles: no
    sample outside the area or in an obstacle, no segment through one, speed <= 1.05 v."""
    from shapely import affinity
    from shapely.geometry import LineString, box

    from uavchaos.errors import InvalidInputError
    from uavchaos.planning.environment import Environment
    from uavchaos.planning.types import Vehicle

    obs = tuple(affinity.rotate(box(x, y, x + w, y + h), a) for x, y, w, h, a in obstacles)
    c = area.centroid
    try:
        env = Environment(area, obs, (c.y, c.x))
        cfg = PlannerConfig(
            transit=transit, techniques=techniques, seed=seed, c=1.0, block_steps=201,
            extra={"frontier_chain": chain, "frontier_goal": goal, "frontier_window_m": window},
        )  # fmt: skip
        stop = StopCondition(max_time_s=300.0)
        planner = Planner(env, Vehicle(speed_mps=speed), config=cfg, stop=stop)
    except InvalidInputError:
        assume(False)
        return
    res = planner.run()
    check_safe(env, res, speed)
    if len(res.t_s) > 1:
        line = LineString(np.column_stack([res.east_m, res.north_m]))
        for o in env.obstacles:
            assert not line.intersects(o.buffer(-1e-6))
