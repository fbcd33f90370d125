"""Compiled (numba) kernels against independent references.

1. ``freespace.point_in_free`` (bucketed ray casting) against shapely's
   ``contains_xy`` / ``intersects_xy`` on presets and random star-shaped areas.
2. ``zoning.rank_regions(goal="nearest")``: the compiled ``nearest_regions`` pass against
   the scipy labelling + numpy ranking reference (``compiled=False``), bit for bit.
3. ``transit.plan_transit`` / ``transit.retime`` (one compiled kernel each) against the
   numpy/shapely implementation they replaced, ported here (``_reference_plan_transit``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from functools import cache

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import LineString, Polygon, box

from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import Environment, get_preset
from uavchaos.planning.freespace import (
    FreeSpace,
    build_free_space,
    first_crossing,
    point_in_free,
    segment_is_free,
)
from uavchaos.planning.planner import Planner, PlannerConfig
from uavchaos.planning.techniques.transit import (
    PUSH_OUT_M,
    MapWalker,
    TransitLeg,
    make_walker,
    map_walk,
    plan_transit,
    retime,
)
from uavchaos.planning.techniques.zoning import Candidate, rank_regions
from uavchaos.planning.types import StopCondition
from uavchaos.systems.dispatch import map_id

# ------------------------------------------------------------------ 1. point_in_free


@cache
def _preset_free_space(name: str, max_step_m: float = 0.1) -> FreeSpace:
    return build_free_space(get_preset(name), max_step_m=max_step_m)


def _codes(fs: FreeSpace, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    arrays = fs.arrays
    return np.array(
        [point_in_free(float(x), float(y), *arrays) for x, y in zip(xs, ys, strict=True)],
        dtype=np.int64,
    )


def _assert_point_in_free_matches_shapely(
    fs: FreeSpace, xs: np.ndarray, ys: np.ndarray, band_m: float = 0.0
) -> int:
    """point_in_free against shapely at every point farther than ``band_m`` from the
    boundary (0: at every point). Returns how many points were compared."""
    xs = np.ascontiguousarray(xs, dtype=np.float64).ravel()
    ys = np.ascontiguousarray(ys, dtype=np.float64).ravel()
    if band_m > 0:
        far = shapely.distance(fs.geometry.boundary, shapely.points(xs, ys)) > band_m
        xs, ys = xs[far], ys[far]
    got = _codes(fs, xs, ys)
    assert np.isin(got, (-1, 0, 1)).all()
    contains = shapely.contains_xy(fs.geometry, xs, ys)
    touches = shapely.intersects_xy(fs.geometry, xs, ys)
    bad = np.flatnonzero(((got == 1) != contains) | ((got != 0) != touches))
    if bad.size:
        q = int(bad[0])
        raise AssertionError(
            f"{bad.size}/{xs.size} points disagree; first: x={xs[q]!r}, y={ys[q]!r}: "
            f"point_in_free={got[q]}, shapely contains={contains[q]}, intersects={touches[q]}"
        )
    return int(xs.size)


def _probe_points(fs: FreeSpace, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random points in and around the bounds, plus the adversarial ones for a bucketed
    ray cast: vertices, rays through vertices, points on bucket boundaries."""
    minx, miny, maxx, maxy = fs.geometry.bounds
    wx, wy = maxx - minx, maxy - miny
    e = fs.edges
    x0, y0, size, nbx, nby = fs.bucket_meta
    k = rng.integers(0, e.shape[0], n)
    rx = rng.uniform(minx - 0.1 * wx, maxx + 0.1 * wx, n)
    ry = rng.uniform(miny - 0.1 * wy, maxy + 0.1 * wy, n)
    bi = rng.integers(0, int(nbx) + 1, n)
    bj = rng.integers(0, int(nby) + 1, n)
    jitter = rng.choice([-1e-7, 1e-7, -1e-3, 1e-3], n)
    xs = [
        rx,  # uniform in and around the bounds
        e[:, 0],  # every vertex (edge start and end)
        e[:, 2],
        rx,  # horizontal rays through a vertex
        e[k, 0],  # vertical lines through a vertex
        e[k, 0] + jitter,  # just beside a vertex
        x0 + bi * size,  # on a vertical bucket boundary
        rx,  # on a horizontal bucket boundary
    ]
    ys = [ry, e[:, 1], e[:, 3], e[k, 1], ry, e[k, 1] - jitter, ry, y0 + bj * size]
    return np.concatenate(xs), np.concatenate(ys)


@pytest.mark.parametrize("max_step_m", [0.1, 2.0])
@pytest.mark.parametrize(
    "preset", ["50m-0obs", "50m-1obs", "50m-5obs", "100m-1obs", "200m-4obs", "200m-5obs"]
)
def test_point_in_free_matches_shapely_on_presets(preset: str, max_step_m: float) -> None:
    fs = _preset_free_space(preset, max_step_m)
    rng = np.random.default_rng(list(preset.encode()))
    xs, ys = _probe_points(fs, rng, 1500)
    # the presets' edges are axis-aligned: their midpoints lie exactly on them
    mx = 0.5 * (fs.edges[:, 0] + fs.edges[:, 2])
    my = 0.5 * (fs.edges[:, 1] + fs.edges[:, 3])
    xs, ys = np.concatenate([xs, mx]), np.concatenate([ys, my])
    _assert_point_in_free_matches_shapely(fs, xs, ys)
    codes = _codes(fs, xs, ys)
    # the probe set really exercises all three answers
    assert (codes == 1).any() and (codes == 0).any() and (codes == -1).any()
    # every vertex is on an edge
    assert (_codes(fs, fs.edges[:, 0], fs.edges[:, 1]) == -1).all()


def test_point_in_free_far_outside_the_bucket_grid() -> None:
    fs = _preset_free_space("50m-5obs")
    xs = np.array([-1e6, 1e6, 25.0, 25.0, -0.0, 50.0, np.nextafter(0.5, 0)])
    ys = np.array([25.0, 25.0, -1e6, 1e6, -0.0, 50.0, 25.0])
    _assert_point_in_free_matches_shapely(fs, xs, ys)
    assert (_codes(fs, xs, ys) == 0).all()


def _star(
    n: int, radii: np.ndarray, cx: float, cy: float, rot: float
) -> Polygon:  # a star-shaped simple polygon: one vertex per angle
    ang = rot + 2 * math.pi * np.arange(n) / n
    return Polygon(np.column_stack([cx + radii * np.cos(ang), cy + radii * np.sin(ang)]))


@st.composite
def _random_free_space(draw: st.DrawFn) -> FreeSpace:
    """A random star-shaped area (3 to 200 vertices) with random boxes (some rotated) and
    small stars as obstacles, as the planner's safety property test builds them."""
    n = draw(st.one_of(st.integers(3, 12), st.integers(40, 200)))
    rough = draw(st.floats(0.0, 1.0))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    base = draw(st.floats(15.0, 40.0))
    radii = base * (1.0 - 0.6 * rough * rng.random(n))
    cx, cy = draw(st.floats(-20, 20)), draw(st.floats(-20, 20))
    area = _star(n, radii, cx, cy, draw(st.floats(0, 2 * math.pi)))
    obstacles = []
    for ox, oy, w, h, angle, star in draw(
        st.lists(
            st.tuples(
                st.floats(-1, 1),
                st.floats(-1, 1),
                st.floats(0.5, 8),
                st.floats(0.5, 8),
                st.sampled_from([0.0, 17.0, 45.0, 71.5]),
                st.booleans(),
            ),
            max_size=4,
        )
    ):
        px, py = cx + ox * base, cy + oy * base
        if star:
            m = int(rng.integers(5, 30))
            obstacles.append(_star(m, w * (0.5 + 0.5 * rng.random(m)), px, py, angle))
        else:
            obstacles.append(affinity.rotate(box(px, py, px + w, py + h), angle))
    c = area.centroid
    max_step = draw(st.sampled_from([0.1, 0.5, 3.0]))
    try:
        env = Environment(area, tuple(obstacles), (c.y, c.x))
        return build_free_space(env, max_step_m=max_step)
    except InvalidInputError:
        assume(False)
        raise  # unreachable


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(fs=_random_free_space(), seed=st.integers(0, 2**32 - 1))
def test_point_in_free_matches_shapely_on_random_areas(fs: FreeSpace, seed: int) -> None:
    """Slanted edges: exact at the vertices, and at every probe point more than 1e-9 m
    from the boundary (closer, the float orientation test and shapely's exact predicates
    may disagree; see the xfail test below)."""
    rng = np.random.default_rng(seed)
    xs, ys = _probe_points(fs, rng, 400)
    assert _assert_point_in_free_matches_shapely(fs, xs, ys, band_m=1e-9) > 0.5 * xs.size
    e = fs.edges
    vx, vy = np.concatenate([e[:, 0], e[:, 2]]), np.concatenate([e[:, 1], e[:, 3]])
    _assert_point_in_free_matches_shapely(fs, vx, vy)
    assert (_codes(fs, vx, vy) == -1).all()


@pytest.mark.xfail(
    reason="within rounding distance (~1e-15 m) of a slanted edge the float ray cast and "
    "orientation test of point_in_free can disagree with shapely's exact predicates",
    strict=False,
)
def test_point_in_free_at_rounding_distance_of_a_slanted_edge() -> None:
    area = _star(3, np.full(3, 15.0), 0.0, 0.0, 0.0)
    fs = build_free_space(Environment(area, (), (0.0, 0.0)))
    # the eroded triangle's "vertical" edge runs from x = -6.9999999999999964 (top)
    # to x = -7.000000000000007 (bottom); (14, 0) is 2e-16 below the vertex (14, 2.2e-16)
    xs = np.array([-6.9999999999999964, 14.0])
    ys = np.array([12.07930974023003, 0.0])
    _assert_point_in_free_matches_shapely(fs, xs, ys)


# ------------------------------------------------------------- 2. nearest regions


@cache
def _planner(preset: str, seed: int, blocks: int) -> Planner:
    p = Planner(
        get_preset(preset),
        config=PlannerConfig(seed=seed, system="arnold", index=3, block_steps=301),
        stop=StopCondition(0.9, max_time_s=5000.0),
    )
    it = p.blocks()
    for _ in range(blocks + 1):  # the approach block, then ``blocks`` flow blocks
        next(it, None)
    return p


@cache
def _cached_inputs(
    preset: str, seed: int, blocks: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(inside, east, north) of the cell centres, as MapZoning caches them."""
    p = _planner(preset, seed, blocks)
    north, east = p.grid.cell_centres_ne()
    ex, ny = east.ravel(), north.ravel()
    return shapely.contains_xy(p.free_space.geometry, ex, ny), ex, ny


@contextmanager
def _scenario(
    p: Planner, covered: np.ndarray | None, pos: tuple[float, float] | None
) -> Iterator[None]:
    """Temporarily set the planner's coverage map and robot position."""
    saved_cov = p.grid.covered.copy()
    saved_pos = p.pos.copy()
    try:
        if covered is not None:
            p.grid.covered[:] = covered
        if pos is not None:
            p.pos[0], p.pos[1] = pos
        yield
    finally:
        p.grid.covered[:] = saved_cov
        p.pos[:] = saved_pos


def _random_free_point(fs: FreeSpace, rng: np.random.Generator) -> tuple[float, float]:
    minx, miny, maxx, maxy = fs.geometry.bounds
    while True:
        x, y = rng.uniform(minx, maxx), rng.uniform(miny, maxy)
        if shapely.contains_xy(fs.geometry, x, y):
            return float(x), float(y)


def _key(c: Candidate) -> tuple:
    return (c.zone, c.goal_xy, c.distance_m, c.score)


def _rank_both(p: Planner, **kw: object) -> Sequence[Candidate]:
    """rank_regions compiled and reference; assert they agree exactly; return the list."""
    fast = rank_regions(p, goal="nearest", compiled=True, **kw)
    ref = rank_regions(p, goal="nearest", compiled=False, **kw)
    assert [_key(c) for c in fast] == [_key(c) for c in ref], (
        f"compiled {[_key(c) for c in fast][:4]} != reference {[_key(c) for c in ref][:4]} "
        f"(pos={tuple(p.pos[:2])}, {kw})"
    )
    return fast


def _check_candidates(p: Planner, cands: Sequence[Candidate], limit: int) -> None:
    """Properties any correct ranking has (independent of both implementations)."""
    grid = p.grid
    gx0, gy0 = grid.origin_xy
    x, y = float(p.pos[0]), float(p.pos[1])
    assert len(cands) <= limit
    assert len({c.zone for c in cands}) == len(cands)
    scores = [c.score for c in cands]
    assert scores == sorted(scores)
    for c in cands:
        i = int((c.goal_xy[0] - gx0) // grid.cell_m)
        j = int((c.goal_xy[1] - gy0) // grid.cell_m)
        assert grid.free[i, j] and not grid.covered[i, j]
        assert shapely.contains_xy(p.free_space.geometry, *c.goal_xy)
        assert c.distance_m == pytest.approx(math.hypot(c.goal_xy[0] - x, c.goal_xy[1] - y))


_PRESETS_ZONING = ["50m-0obs", "50m-5obs", "100m-1obs", "200m-4obs"]


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    preset=st.sampled_from(_PRESETS_ZONING),
    seed=st.integers(0, 3),
    blocks=st.sampled_from([0, 3, 12]),
    coverage=st.one_of(st.none(), st.floats(0.0, 1.0)),
    rng_seed=st.integers(0, 2**32 - 1),
    min_cells=st.sampled_from([1, 4, 50]),
    size_power=st.sampled_from([0.0, 0.5, 0.7, 2.0]),
    limit=st.sampled_from([1, 16]),
    min_goal_m=st.sampled_from([0.0, 2.0, 1000.0]),
    window_m=st.sampled_from([None, 5.0, 25.0]),
    cached=st.booleans(),
)
def test_nearest_regions_compiled_equals_reference(
    preset: str,
    seed: int,
    blocks: int,
    coverage: float | None,
    rng_seed: int,
    min_cells: int,
    size_power: float,
    limit: int,
    min_goal_m: float,
    window_m: float | None,
    cached: bool,
) -> None:
    p = _planner(preset, seed, blocks)
    rng = np.random.default_rng(rng_seed)
    covered = None if coverage is None else rng.random(p.grid.covered.shape) < coverage
    pos = _random_free_point(p.free_space, rng) if rng.random() < 0.8 else None
    kw: dict[str, object] = dict(
        min_cells=min_cells,
        size_power=size_power,
        limit=limit,
        min_goal_m=min_goal_m,
        window_m=window_m,
    )
    if cached:
        inside, ex, ny = _cached_inputs(preset, seed, blocks)
        kw.update(inside=inside, centres=(ex, ny))
    with _scenario(p, covered, pos):
        cands = _rank_both(p, **kw)
        _check_candidates(p, cands, limit)
        inside = _cached_inputs(preset, seed, blocks)[0]
        has_goal = (inside & (p.grid.free & ~p.grid.covered).ravel()).any()
        assert bool(cands) == bool(has_goal)


@pytest.mark.parametrize("size_power", [0.7, 0.3, 1.5])
@pytest.mark.parametrize("preset", ["50m-5obs", "100m-1obs"])
def test_nearest_regions_generic_size_power_same_ranking(preset: str, size_power: float) -> None:
    """Exponents without a numpy fast path (scored with numpy's ``**``): identical."""
    p = _planner(preset, 1, 3)
    rng = np.random.default_rng(7)
    compared = 0
    for q in (0.3, 0.75, 0.9):
        covered = rng.random(p.grid.covered.shape) < q
        with _scenario(p, covered, _random_free_point(p.free_space, rng)):
            kw = dict(min_cells=1, size_power=size_power, limit=10_000, min_goal_m=2.0)
            fast = rank_regions(p, goal="nearest", compiled=True, **kw)
            ref = rank_regions(p, goal="nearest", compiled=False, **kw)
            assert len(fast) == len(ref) > 0
            compared += len(fast)
            assert [(c.zone, c.goal_xy, c.distance_m) for c in fast] == [
                (c.zone, c.goal_xy, c.distance_m) for c in ref
            ]
            assert [c.score for c in fast] == [c.score for c in ref]
    assert compared > 20


def test_nearest_regions_generic_size_power_bit_identical() -> None:
    """numpy's array ``**`` (SIMD pow on AVX-512 builds) can differ from libm's pow in
    the last bit (e.g. 13.0 ** 0.7): rank_regions scores such exponents with numpy."""
    p = _planner("50m-0obs", 0, 0)
    covered = np.ones(p.grid.covered.shape, dtype=bool)
    covered[10:23, 20] = False  # one region of 13 cells
    with _scenario(p, covered, (30.0, 30.0)):
        _rank_both(p, min_cells=1, size_power=0.7, limit=16, min_goal_m=2.0)


@pytest.mark.parametrize("preset", ["50m-0obs", "50m-5obs", "200m-4obs"])
@pytest.mark.parametrize("cached", [False, True])
def test_nearest_regions_window_without_uncovered_cells_falls_back(
    preset: str, cached: bool
) -> None:
    p = _planner(preset, 2, 3)
    grid = p.grid
    rng = np.random.default_rng(11)
    inside, ex, ny = _cached_inputs(preset, 2, 3)
    kw: dict[str, object] = dict(inside=inside, centres=(ex, ny)) if cached else {}
    for window_m in (5.0, 12.0):
        pos = _random_free_point(p.free_space, rng)
        gx0, gy0 = grid.origin_xy
        ci, cj = int((pos[0] - gx0) / grid.cell_m), int((pos[1] - gy0) / grid.cell_m)
        w = int(math.ceil(window_m / grid.cell_m))
        covered = rng.random(grid.shape) < 0.7
        covered[max(ci - w, 0) : ci + w + 1, max(cj - w, 0) : cj + w + 1] = True
        with _scenario(p, covered, pos):
            for min_cells, size_power in ((1, 0.5), (4, 0.0), (50, 2.0)):
                cands = _rank_both(
                    p,
                    window_m=window_m,
                    min_cells=min_cells,
                    size_power=size_power,
                    limit=16,
                    min_goal_m=2.0,
                    **kw,
                )
                assert cands, "the whole map still has uncovered cells"
                _check_candidates(p, cands, 16)
                for c in cands:  # every goal lies outside the (covered) window
                    i = int((c.goal_xy[0] - gx0) // grid.cell_m)
                    j = int((c.goal_xy[1] - gy0) // grid.cell_m)
                    assert abs(i - ci) > w or abs(j - cj) > w
                # and the windowed call ranks like the whole-map call
                whole = _rank_both(
                    p, min_cells=min_cells, size_power=size_power, limit=16, min_goal_m=2.0
                )
                assert [_key(c) for c in cands] == [_key(c) for c in whole]


@pytest.mark.parametrize("preset", ["50m-5obs", "100m-1obs"])
@pytest.mark.parametrize("window_m", [None, 5.0])
def test_nearest_regions_nothing_left(preset: str, window_m: float | None) -> None:
    p = _planner(preset, 0, 0)
    inside = _cached_inputs(preset, 0, 0)[0].reshape(p.grid.shape)
    all_covered = np.ones(p.grid.shape, dtype=bool)
    # uncovered cells remain, but none has its centre in the (eroded) free region
    only_margin = inside | ~p.grid.free
    assert not only_margin.all()
    for covered in (all_covered, only_margin):
        with _scenario(p, covered, None):
            for min_cells in (1, 4):
                kw = dict(min_cells=min_cells, window_m=window_m, min_goal_m=0.0)
                assert len(rank_regions(p, goal="nearest", compiled=True, **kw)) == 0
                assert len(rank_regions(p, goal="nearest", compiled=False, **kw)) == 0


def test_nearest_regions_small_regions_only_when_no_large_one() -> None:
    p = _planner("50m-0obs", 0, 0)
    covered = np.ones(p.grid.shape, dtype=bool)
    covered[5:12, 40:47] = False  # a 49-cell region (label 1: first in raster order)
    covered[20, 20] = False  # a single cell under the robot (label 2)
    with _scenario(p, covered, (20.5, 20.5)):
        big = _rank_both(p, min_cells=10, size_power=0.0, limit=16, min_goal_m=0.0)
        assert [(c.zone, c.goal_xy) for c in big] == [(1, (11.5, 40.5))]
        both = _rank_both(p, min_cells=1, size_power=0.0, limit=16, min_goal_m=0.0)
        assert [(c.zone, c.goal_xy) for c in both] == [(2, (20.5, 20.5)), (1, (11.5, 40.5))]
        assert [c.score for c in both] == [1.0, math.hypot(9.0, 20.0)]
        only_small = _rank_both(p, min_cells=50, size_power=0.0, limit=16, min_goal_m=0.0)
        assert [c.zone for c in only_small] == [2, 1]
        # size ** 2 beats the distance: the big region first
        sized = _rank_both(p, min_cells=1, size_power=2.0, limit=1, min_goal_m=0.0)
        assert [c.zone for c in sized] == [1]
        assert sized[0].score == math.hypot(9.0, 20.0) / 49.0**2


def test_nearest_regions_min_goal_distance_within_a_region() -> None:
    p = _planner("50m-0obs", 0, 0)
    covered = np.ones(p.grid.shape, dtype=bool)
    covered[20:30, 20] = False  # cells east 20.5 .. 29.5 at north 20.5
    with _scenario(p, covered, (20.5, 20.5)):
        for min_goal_m, goal in ((0.0, (20.5, 20.5)), (5.0, (25.5, 20.5)), (1000.0, (20.5, 20.5))):
            cands = _rank_both(p, min_cells=4, size_power=0.5, limit=16, min_goal_m=min_goal_m)
            assert [c.goal_xy for c in cands] == [goal]
            assert cands[0].distance_m == goal[0] - 20.5
            assert cands[0].score == max(goal[0] - 20.5, 1.0) / math.sqrt(10.0)


# -------------------------------------------------------------------- 3. transit


def _ref_walk(
    walker: MapWalker, x0: float, y0: float, m: int, toward_east: bool
) -> tuple[np.ndarray, np.ndarray]:
    """The old ``MapWalker.walk``: eq. 2.4 steps, restart the orbit if it diverged."""
    if walker.sign == "toward":
        sign = -1.0 if toward_east else 1.0
    else:
        sign = float(walker.sign)
    sid = map_id(walker.system)
    out_x = np.empty(m)
    out_y = np.empty(m)
    args = (walker._p, walker.index, sign, walker.step_m, x0, y0, m, out_x, out_y)
    if not map_walk(sid, walker.state, *args):
        walker.state[:] = walker._initial
        map_walk(sid, walker.state, *args)
    return out_x, out_y


def _ref_chaotic_line(
    walker: MapWalker, start_xy: tuple[float, float], goal_xy: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    x0, y0 = start_xy
    gx, gy = goal_xy
    d = math.hypot(gx - x0, gy - y0)
    m = max(1, int(math.ceil(d / walker.step_m - 1e-9)))
    wx, wy = _ref_walk(walker, x0, y0, m, toward_east=gx >= x0)
    frac = np.arange(1, m + 1) / m  # linspace correction (eq. 4.2)
    xs = wx + frac * (gx - wx[-1])
    ys = wy + frac * (gy - wy[-1])
    xs[-1], ys[-1] = gx, gy
    return xs, ys


def _ref_first_blocked(fs: FreeSpace, xs: np.ndarray, ys: np.ndarray) -> tuple[int, int, float]:
    arrays = fs.arrays
    for k in range(1, xs.shape[0]):
        e, t = first_crossing(xs[k - 1], ys[k - 1], xs[k], ys[k], *arrays, -1)
        if e >= 0:
            return k, int(e), float(t)
    return -1, -1, 0.0


def _ref_push_out(
    fs: FreeSpace, edge: int, cx: float, cy: float, fo_m: float
) -> tuple[float, float]:
    ax, ay, bx, by = fs.edges[edge]
    ex, ey = bx - ax, by - ay
    L = math.hypot(ex, ey)
    return cx - fo_m * ey / L, cy + fo_m * ex / L


def _reference_plan_transit(
    fs: FreeSpace,
    walker: MapWalker,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    hit_threshold: int,
    fo_m: float = PUSH_OUT_M,
    max_points: int | None = None,
) -> TransitLeg:
    """The numpy/shapely ``plan_transit`` that the compiled kernel replaced."""
    cur = (float(start_xy[0]), float(start_xy[1]))
    out_x: list[np.ndarray] = []
    out_y: list[np.ndarray] = []
    n_pts = 0
    hits = 0
    if max_points is None:
        minx, miny, maxx, maxy = fs.geometry.bounds
        max_points = int(20 * math.hypot(maxx - minx, maxy - miny) / walker.step_m) + 100
    while True:
        xs, ys = _ref_chaotic_line(walker, cur, goal_xy)
        px = np.concatenate(([cur[0]], xs))
        py = np.concatenate(([cur[1]], ys))
        k, e, t = _ref_first_blocked(fs, px, py)
        if k < 0:
            inside = shapely.contains_xy(fs.geometry, xs, ys)
            if inside.all():
                out_x.append(xs)
                out_y.append(ys)
                return _ref_leg(out_x, out_y, True, hits)
            k = int(np.argmin(inside)) + 1
            e = -1
        hits += 1
        keep_x, keep_y = px[1:k], py[1:k]
        lx, ly = px[k - 1], py[k - 1]
        if e >= 0:
            cx = lx + t * (px[k] - lx)
            cy = ly + t * (py[k] - ly)
            qx, qy = _ref_push_out(fs, e, cx, cy, fo_m)
            if segment_is_free(fs, lx, ly, qx, qy):
                keep_x = np.append(keep_x, qx)
                keep_y = np.append(keep_y, qy)
        out_x.append(keep_x)
        out_y.append(keep_y)
        n_pts += keep_x.shape[0]
        if keep_x.shape[0]:
            cur = (float(keep_x[-1]), float(keep_y[-1]))
        if hits >= hit_threshold or n_pts >= max_points:
            return _ref_leg(out_x, out_y, False, hits)


def _ref_leg(
    out_x: list[np.ndarray], out_y: list[np.ndarray], reached: bool, hits: int
) -> TransitLeg:
    xs = np.concatenate(out_x) if out_x else np.empty(0)
    ys = np.concatenate(out_y) if out_y else np.empty(0)
    return TransitLeg(xs, ys, reached, hits)


def _reference_retime(
    xs: np.ndarray, ys: np.ndarray, start_xy: tuple[float, float], t0_s: float, speed_mps: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    px = np.concatenate(([start_xy[0]], xs))
    py = np.concatenate(([start_xy[1]], ys))
    seg = np.hypot(np.diff(px), np.diff(py))
    keep = seg > 1e-9
    seg = seg[keep]
    t = t0_s + np.cumsum(seg) / speed_mps
    return xs[keep], ys[keep], t


def _assert_leg_is_safe(fs: FreeSpace, start: tuple[float, float], leg: TransitLeg) -> None:
    assert leg.xs.shape == leg.ys.shape
    if leg.xs.size == 0:
        return
    assert shapely.contains_xy(fs.geometry, leg.xs, leg.ys).all()
    px = np.concatenate(([start[0]], leg.xs))
    py = np.concatenate(([start[1]], leg.ys))
    for k in range(1, px.shape[0]):
        assert segment_is_free(fs, px[k - 1], py[k - 1], px[k], py[k]), f"segment {k} leaves"
    assert fs.geometry.covers(LineString(np.column_stack([px, py])))


Pair = tuple[tuple[float, float], tuple[float, float]]


def _pairs(fs: FreeSpace, rng: np.random.Generator, n: int, kinds: str = "rba") -> list[Pair]:
    """``n`` free (start, goal) pairs, cycling through the kinds: ``r`` random, ``b`` goal
    behind an obstacle (the straight segment is blocked), ``a`` a short leg along an edge
    of the free region, 0.2 to 2 m inside it (the chaotic line grazes the edge)."""
    e = fs.edges
    out: list[Pair] = []
    while len(out) < n:
        kind = kinds[len(out) % len(kinds)]
        if kind == "a":
            ax, ay, bx, by = e[rng.integers(e.shape[0])]
            L = math.hypot(bx - ax, by - ay)
            nx, ny = -(by - ay) / L, (bx - ax) / L  # inward normal (free side is left)
            u, o = rng.random(2), rng.uniform(0.2, 2.0, 2)
            s = (float(ax + u[0] * (bx - ax) + o[0] * nx), float(ay + u[0] * (by - ay) + o[0] * ny))
            g = (float(ax + u[1] * (bx - ax) + o[1] * nx), float(ay + u[1] * (by - ay) + o[1] * ny))
            if not shapely.contains_xy(fs.geometry, [s[0], g[0]], [s[1], g[1]]).all():
                continue
        else:
            s, g = _random_free_point(fs, rng), _random_free_point(fs, rng)
            if kind == "b" and segment_is_free(fs, *s, *g):
                continue
        out.append((s, g))
    return out


def _compare_transit(
    fs: FreeSpace,
    map_name: str,
    seed: int | None,
    start: tuple[float, float],
    goal: tuple[float, float],
    th: int,
    sign: str | int = "toward",
    max_points: int | None = None,
    diverge: bool = False,
) -> TransitLeg:
    """Compiled and reference transit from two identical walkers: bit-identical legs
    and final map states; the compiled leg is safe. Returns the compiled leg."""
    walkers = [make_walker(map_name, seed, 1.0, 0.1, sign) for _ in range(2)]
    if diverge:  # an orbit that diverges at once: both restart it from the initial state
        for w in walkers:
            w.state[:] = 5.0
    fast = plan_transit(fs, walkers[0], start, goal, th, max_points=max_points)
    ref = _reference_plan_transit(fs, walkers[1], start, goal, th, max_points=max_points)
    case = (
        f"{map_name} seed={seed} start={start} goal={goal} th={th} sign={sign} "
        f"max_points={max_points} diverge={diverge}"
    )
    assert fast.xs.dtype == np.float64 and fast.ys.dtype == np.float64
    assert fast.xs.shape == ref.xs.shape, f"{case}: {fast.xs.shape} vs {ref.xs.shape} points"
    assert np.array_equal(fast.xs, ref.xs) and np.array_equal(fast.ys, ref.ys), case
    assert (fast.reached, fast.hits) == (ref.reached, ref.hits), case
    assert np.array_equal(walkers[0].state, walkers[1].state), case
    assert np.isfinite(walkers[0].state).all()
    assert 0 <= fast.hits <= th
    if fast.reached:
        assert (fast.xs[-1], fast.ys[-1]) == goal
    else:
        assert fast.hits == th or max_points is not None
    _assert_leg_is_safe(fs, start, fast)
    return fast


@pytest.mark.parametrize("map_name", ["logistic", "henon"])
@pytest.mark.parametrize("preset", ["50m-5obs", "50m-4obs", "100m-1obs"])
def test_plan_transit_matches_the_numpy_reference(preset: str, map_name: str) -> None:
    fs = _preset_free_space(preset)
    rng = np.random.default_rng([len(preset), len(map_name), 3])
    legs = []
    for seed in (None, 0, 17):
        for start, goal in _pairs(fs, rng, 6):
            for th in (1, 3, 10):
                legs.append(_compare_transit(fs, map_name, seed, start, goal, th))
    # the cases met obstacles, reached goals and gave some up
    assert any(leg.hits for leg in legs)
    assert any(leg.reached for leg in legs)
    assert any(not leg.reached and leg.hits == 10 for leg in legs)


def test_plan_transit_recovers_after_hits() -> None:
    """Legs grazing an edge: some are pushed out and still reach the goal."""
    recovered = 0
    for preset in ("50m-4obs", "100m-1obs"):
        fs = _preset_free_space(preset)
        rng = np.random.default_rng(9)
        for start, goal in _pairs(fs, rng, 25, kinds="a"):
            leg = _compare_transit(fs, "logistic", 0, start, goal, 10)
            recovered += leg.reached and leg.hits > 0
    assert recovered > 0


@pytest.mark.parametrize("map_name", ["logistic", "henon"])
def test_plan_transit_signs_budget_and_restart(map_name: str) -> None:
    fs = _preset_free_space("50m-5obs")
    rng = np.random.default_rng(5)
    budget_spent = 0
    for start, goal in _pairs(fs, rng, 6):
        for sign in (1, -1):
            _compare_transit(fs, map_name, 3, start, goal, 3, sign=sign)
        for max_points in (1, 40):  # the point budget can end the leg before th hits
            leg = _compare_transit(fs, map_name, 4, start, goal, 10, max_points=max_points)
            budget_spent += not leg.reached and leg.hits < 10
        _compare_transit(fs, map_name, 5, start, goal, 3, diverge=True)
    assert budget_spent > 0


@cache
def _slanted_free_space(seed: int) -> FreeSpace:
    """A random star-shaped area with rotated box obstacles (no axis-aligned edges)."""
    rng = np.random.default_rng([seed, 0x51A])
    while True:
        n = int(rng.integers(5, 60))
        area = _star(n, 30.0 * (1.0 - 0.3 * rng.random(n)), 0.0, 0.0, rng.uniform(0, 6))
        corners = rng.uniform(-15, 15, (3, 2))
        obstacles = tuple(
            affinity.rotate(box(x, y, x + 6, y + 4), rng.uniform(5, 85)) for x, y in corners
        )
        try:
            return build_free_space(Environment(area, obstacles, (0.0, 0.0)))
        except InvalidInputError:
            continue


@pytest.mark.parametrize("env_seed", [0, 1, 2])
def test_plan_transit_matches_the_numpy_reference_on_slanted_edges(env_seed: int) -> None:
    fs = _slanted_free_space(env_seed)
    rng = np.random.default_rng(env_seed)
    legs = [
        _compare_transit(fs, map_name, 1, start, goal, th)
        for start, goal in _pairs(fs, rng, 6)
        for map_name in ("logistic", "henon")
        for th in (3, 10)
    ]
    assert any(leg.hits for leg in legs)


_coord = st.sampled_from([0.0, 1.0, -2.5, 3.25]) | st.floats(-50, 50)


@settings(max_examples=150, deadline=None)
@given(
    pts=st.lists(
        st.tuples(_coord, _coord, st.sampled_from(["new", "repeat", "tiny", "same-as-start"])),
        max_size=40,
    ),
    start=st.tuples(_coord, _coord),
    t0=st.floats(0, 1e5),
    speed=st.floats(0.1, 20.0),
)
def test_retime_matches_the_numpy_reference(
    pts: list[tuple[float, float, str]],
    start: tuple[float, float],
    t0: float,
    speed: float,
) -> None:
    xs, ys = [], []
    for x, y, kind in pts:
        if kind == "repeat" and xs:
            x, y = xs[-1], ys[-1]
        elif kind == "tiny" and xs:
            x, y = xs[-1] + 1e-10, ys[-1] - 1e-10
        elif kind == "same-as-start":
            x, y = start
        xs.append(x)
        ys.append(y)
    ax, ay = np.array(xs, dtype=np.float64), np.array(ys, dtype=np.float64)
    got = retime(ax, ay, start, t0, speed)
    ref = _reference_retime(ax, ay, start, t0, speed)
    for g, r in zip(got, ref, strict=True):
        assert g.dtype == np.float64 and np.array_equal(g, r), (got, ref)
    t = got[2]
    assert (np.diff(t) > 0).all() and (t.size == 0 or t[0] >= t0)


def test_retime_drops_repeated_points_and_keeps_the_speed() -> None:
    xs = np.array([0.0, 3.0, 3.0, 3.0, 3.0, 0.0, 0.0])
    ys = np.array([0.0, 4.0, 4.0, 4.0 + 1e-12, 0.0, 0.0, 0.0])
    gx, gy, t = retime(xs, ys, (0.0, 0.0), 10.0, 2.0)
    rx, ry, rt = _reference_retime(xs, ys, (0.0, 0.0), 10.0, 2.0)
    assert np.array_equal(gx, rx) and np.array_equal(gy, ry) and np.array_equal(t, rt)
    assert gx.tolist() == [3.0, 3.0, 0.0] and gy.tolist() == [4.0, 0.0, 0.0]
    assert t.tolist() == [
        12.5,
        10.0 + (5.0 + (4.0 + 1e-12)) / 2.0,
        10.0 + (9.0 + 1e-12 + 3.0) / 2.0,
    ]
    empty = retime(np.empty(0), np.empty(0), (1.0, 2.0), 0.0, 1.0)
    assert all(a.shape == (0,) for a in empty)
