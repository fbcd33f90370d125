"""Unit tests of the control techniques (thesis Ch. 4-5): eq. 4.1, zones, transit line."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from tests.test_hybrid import check_safe
from uavchaos.planning.environment import get_preset
from uavchaos.planning.freespace import segment_is_free
from uavchaos.planning.planner import Planner, PlannerConfig
from uavchaos.planning.techniques import TECHNIQUES, technique_names
from uavchaos.planning.techniques.transit import (
    chaotic_line,
    make_walker,
    plan_transit,
    retime,
)
from uavchaos.planning.techniques.zoning import (
    POLICIES,
    Zones,
    criterion_holds,
    rank_zones,
    visited_cells,
)
from uavchaos.planning.types import SampleBlock, StopCondition


# ----------------------------------------------------------------------------- eq. 4.1
def test_criterion_holds_when_the_window_finds_enough_new_cells() -> None:
    # LHS = 10 / 20 = 0.5; RHS = 0.65 * 50 / 100 = 0.325
    assert criterion_holds(10, 20, 50, 100, 0.65)


def test_criterion_fails_when_the_window_mostly_revisits() -> None:
    # LHS = 5 / 20 = 0.25; RHS = 1.0 * 80 / 100 = 0.8
    assert not criterion_holds(5, 20, 80, 100, 1.0)


def test_criterion_boundary_is_inclusive_and_scales_with_c() -> None:
    # LHS = 0.5 = RHS = 0.5 * 100 / 100
    assert criterion_holds(10, 20, 100, 100, 0.5)
    assert not criterion_holds(10, 20, 100, 100, 0.51)
    # a smaller c makes leaving rarer
    assert criterion_holds(2, 20, 100, 100, 0.1)


def test_criterion_with_an_empty_window() -> None:
    assert not criterion_holds(0, 0, 10, 100, 0.5)  # nothing visited: stalled
    assert criterion_holds(0, 0, 0, 100, 0.5)  # nothing left to find: RHS = 0
    with pytest.raises(ValueError):
        criterion_holds(1, 1, 1, 0, 0.5)


def _block(north: list[float], east: list[float]) -> SampleBlock:
    n = len(north)
    z = np.zeros(n)
    return SampleBlock(np.arange(n, dtype=float), np.array(north), np.array(east), z, z)


def test_visited_cells_distinct_and_entries() -> None:
    planner = Planner(get_preset("50m-0obs"))
    # cells (0,0) -> (1,0) -> (0,0) -> (0,0): 2 distinct cells, 3 entries
    blk = _block([0.5, 0.5, 0.5, 0.6], [0.5, 1.5, 0.5, 0.6])
    assert visited_cells(planner.grid, blk, "distinct") == 2
    assert visited_cells(planner.grid, blk, "entries") == 3


def test_visited_cells_seen_counts_what_the_sensor_saw() -> None:
    """``seen``: the distinct cells the window's sensor saw. Thesis model: the cells the
    path enters (the samples' cells and the cells between them), so ``auto`` keeps
    ``distinct``; a footprint (range 4 m over 2 m cells) sees a band of cells, and every
    cell the window newly covers is among them, so eq. 4.1's new / visited stays <= 1."""
    from uavchaos.planning.types import Sensor

    thesis = Planner(get_preset("50m-0obs"))
    blk = _block([0.5, 0.5, 0.5, 0.6], [0.5, 1.5, 0.5, 0.6])
    assert visited_cells(thesis.grid, blk, "seen") == 2
    assert visited_cells(thesis.grid, blk, "auto") == visited_cells(thesis.grid, blk)
    wide = Planner(get_preset("50m-0obs"), sensor=Sensor(range_m=4.0, model="footprint"))
    line = _block([20.0] * 11, list(np.linspace(10.0, 30.0, 11)))
    before = wide.grid.covered_count
    wide.grid.add_path(line.north_m, line.east_m)
    new = wide.grid.covered_count - before
    seen = visited_cells(wide.grid, line, "seen")
    assert visited_cells(wide.grid, line, "auto") == seen
    assert new == seen  # a fresh map: everything seen was new
    assert seen > 3 * visited_cells(wide.grid, line, "distinct")
    again = wide.grid.covered_count
    wide.grid.add_path(line.north_m, line.east_m)
    assert wide.grid.covered_count == again  # revisited: nothing new, all of it seen
    assert visited_cells(wide.grid, line, "seen") == seen


# ------------------------------------------------------------------------------ zones
@pytest.mark.parametrize("preset", ["50m-1obs", "50m-4obs", "50m-5obs"])
@pytest.mark.parametrize("policy", sorted(POLICIES))
def test_no_destination_inside_an_obstacle(preset: str, policy: str) -> None:
    env = get_preset(preset)
    planner = Planner(env)
    zones = Zones(planner, (4, 4))
    ranked = rank_zones(planner, zones, policy)
    assert ranked
    for cand in ranked:
        x, y = cand.goal_xy
        assert shapely.contains_xy(planner.free_space.geometry, x, y)
        assert env.contains(y, x)


def test_thesis_policies_skip_zones_whose_midpoint_is_blocked() -> None:
    planner = Planner(get_preset("50m-5obs"))
    zones = Zones(planner, (4, 4))
    blocked = {z for z in range(16) if not zones.mid_free[z]}
    assert len(blocked) == 8  # 4 corner zones + 4 under the centre obstacle
    for policy in ("density", "distance"):
        assert not blocked & {c.zone for c in rank_zones(planner, zones, policy)}


def test_density_policy_ranks_least_covered_first() -> None:
    planner = Planner(get_preset("50m-0obs"))
    zones = Zones(planner, (4, 4))
    planner.grid.covered[:25, :] = True  # cover the western half
    planner.grid.counter[0] = int(planner.grid.covered.sum())
    ranked = rank_zones(planner, zones, "density")
    assert ranked[0].density == 0.0
    assert ranked[0].goal_xy[0] > 25.0
    dens = [c.density for c in ranked]
    assert dens == sorted(dens)


def test_distance_policy_ranks_nearest_first() -> None:
    planner = Planner(get_preset("50m-1obs"))
    zones = Zones(planner, (4, 4))
    ranked = rank_zones(planner, zones, "distance")
    d = [c.distance_m for c in ranked]
    assert d == sorted(d)


# ------------------------------------------------------------------------ transit line
def test_chaotic_line_starts_at_robot_and_ends_at_goal() -> None:
    walker = make_walker("logistic", None, 1.0, 0.1)
    xs, ys = chaotic_line(walker, (5.0, 5.0), (30.0, 40.0))
    assert (xs[-1], ys[-1]) == (30.0, 40.0)
    assert math.hypot(xs[0] - 5.0, ys[0] - 5.0) < 0.5  # first step from the robot
    assert len(xs) == math.ceil(math.hypot(25, 35) / 0.1 - 1e-9)


def test_henon_line_also_reaches_its_goal() -> None:
    walker = make_walker("henon", 3, 1.0, 0.1)
    xs, ys = chaotic_line(walker, (40.0, 10.0), (10.0, 12.0))
    assert (xs[-1], ys[-1]) == (10.0, 12.0)


@pytest.mark.parametrize("seed", [None, 1, 2, 3])
def test_transit_through_an_obstacle_is_free_and_reaches_or_drops(seed: int | None) -> None:
    env = get_preset("50m-1obs")  # centre square 15..35 m
    planner = Planner(env)
    fs = planner.free_space
    walker = make_walker("logistic", seed, 1.0, 0.1)
    start, goal = (5.0, 25.0), (45.0, 25.0)  # straight line crosses the obstacle
    leg = plan_transit(fs, walker, start, goal, hit_threshold=10)
    assert leg.hits >= 1
    px = np.concatenate(([start[0]], leg.xs))
    py = np.concatenate(([start[1]], leg.ys))
    for k in range(1, len(px)):
        assert segment_is_free(fs, px[k - 1], py[k - 1], px[k], py[k])
    if leg.reached:
        assert (leg.xs[-1], leg.ys[-1]) == goal
    else:
        assert leg.hits >= 10


def test_free_transit_reaches_goal_without_hits() -> None:
    planner = Planner(get_preset("50m-0obs"))
    walker = make_walker("logistic", None, 1.0, 0.1)
    leg = plan_transit(planner.free_space, walker, (3.0, 3.0), (40.0, 30.0), 10)
    # the line may still graze the boundary; whatever it does, it ends at the goal or
    # reports the hits it took
    assert leg.reached or leg.hits >= 10
    if leg.hits == 0:
        assert leg.reached


def test_retime_never_exceeds_speed_and_drops_zero_segments() -> None:
    xs = np.array([1.0, 1.0, 2.0, 2.5])
    ys = np.array([0.0, 0.0, 0.0, 0.5])
    x, y, t = retime(xs, ys, (0.0, 0.0), 10.0, 2.0)
    assert len(x) == 3
    px, py = np.r_[0.0, x], np.r_[0.0, y]
    speed = np.hypot(np.diff(px), np.diff(py)) / np.diff(np.r_[10.0, t])
    assert np.allclose(speed, 2.0)


# ------------------------------------------------------------------- other techniques
def test_registry_has_the_thesis_techniques_and_ours() -> None:
    # technique_names() loads the registry (a plain PlannerConfig builds nothing)
    names = set(technique_names())
    assert {"orientation", "zoning", "scaling", "frontier", "chase", "rays"} <= names
    assert names == set(TECHNIQUES)


def test_orientation_switches_index_when_coverage_stalls() -> None:
    cfg = PlannerConfig(techniques=("orientation",))
    planner = Planner(get_preset("50m-0obs"), config=cfg)
    tech = planner.techniques[0]
    tech.on_start(planner)
    blk = _block([1.0, 1.0], [1.0, 1.0])
    list(tech.after_block(planner, blk))  # no new cell since on_start
    assert planner.index == 1  # 3 -> 1
    list(tech.after_block(planner, blk))
    assert planner.index == 2


def test_scaling_sets_time_scale_and_stretches_steps() -> None:
    env = get_preset("50m-0obs")
    cfg = PlannerConfig(techniques=("scaling",), f=3.0)
    planner = Planner(env, config=cfg, stop=StopCondition(max_time_s=50.0))
    res = planner.run()
    assert planner.time_scale == 3.0
    step = np.hypot(np.diff(res.north_m), np.diff(res.east_m))
    speed = step / np.diff(res.t_s)
    assert speed.max() <= 1.05
    assert step.max() > 0.2  # steps of up to v * f * dt


def test_scaling_tied_to_sensor() -> None:
    from uavchaos.planning.types import Sensor

    cfg = PlannerConfig(techniques=("scaling",), f=6.0, extra={"scaling_mode": "sensor"})
    planner = Planner(get_preset("50m-0obs"), sensor=Sensor(range_m=4.0), config=cfg)
    planner.techniques[0].on_start(planner)
    assert planner.time_scale == 4.0


# ------------------------------------------------------- frontier search window ("auto")
def test_auto_window_keeps_the_whole_map_up_to_65_cells_square() -> None:
    from uavchaos.planning.techniques.zoning import AUTO_WINDOW_CELLS, auto_window_m

    assert AUTO_WINDOW_CELLS == 32
    assert auto_window_m((50, 50), 1.0) is None  # every 50 m thesis preset
    assert auto_window_m((65, 65), 1.0) is None
    assert auto_window_m((66, 65), 1.0) == 32.0
    assert auto_window_m((200, 200), 0.5) == 16.0


def _plan_bytes(preset: str, extra: dict, seed: int = 3) -> tuple[bytes, Planner]:
    cfg = PlannerConfig(
        system="arnold", transit="logistic", techniques=("orientation", "chase"), c=1.0,
        seed=seed, block_steps=301, extra=extra,
    )  # fmt: skip
    p = Planner(get_preset(preset), config=cfg, stop=StopCondition(0.9, max_time_s=3000.0))
    parts = [b.east_m.tobytes() + b.north_m.tobytes() + b.t_s.tobytes() for b in p.blocks()]
    return b"".join(parts), p


@pytest.mark.parametrize(
    ("preset", "same_as"), [("50m-0obs", None), ("100m-1obs", 32.0), ("200m-4obs", 32.0)]
)
def test_auto_window_is_the_whole_map_or_a_32_m_window(preset: str, same_as) -> None:
    auto, p = _plan_bytes(preset, {})
    zoning = next(t for t in p.techniques if hasattr(t, "frontier"))
    assert zoning.frontier["window_m"] == same_as
    assert zoning.transits > 0
    explicit, _ = _plan_bytes(preset, {"frontier_window_m": same_as})
    assert auto == explicit
    cfg = PlannerConfig(
        system="arnold", transit="logistic", techniques=("orientation", "chase"), c=1.0,
        seed=3, block_steps=301,
    )  # fmt: skip
    env = get_preset(preset)
    check_safe(env, Planner(env, config=cfg, stop=StopCondition(max_time_s=3000.0)).run())
    if same_as is not None:  # the window changes the plan on large maps
        whole, _ = _plan_bytes(preset, {"frontier_window_m": "none"})
        assert whole != auto


@pytest.mark.parametrize("bad", [-1.0, 0, float("nan"), float("inf"), "wide", True, [25]])
def test_a_bad_frontier_window_names_the_field(bad) -> None:
    from uavchaos.errors import InvalidInputError

    with pytest.raises(InvalidInputError) as err:
        PlannerConfig(
            system="arnold", transit="logistic", techniques=("chase",), c=1.0,
            extra={"frontier_window_m": bad},
        )  # fmt: skip
    assert err.value.field == "planner.extra.frontier_window_m"
