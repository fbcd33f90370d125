"""DARP partition (uavchaos.planning.fleet): balance, connectivity, obstacles, inputs."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from shapely.ops import unary_union

from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import get_preset
from uavchaos.planning.fleet import darp_partition, partition_environment

FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)
CORNERS_30 = [(0, 0), (29, 29), (0, 29), (29, 0)]


def four_connected(mask: np.ndarray) -> bool:
    return ndimage.label(mask, structure=FOUR)[1] == 1


def check_partition(free: np.ndarray, starts: list[tuple[int, int]], p, tolerance: float) -> None:
    labels = p.labels
    assert labels.shape == free.shape
    assert np.all(labels[~free] == -1)
    assert np.all((labels[free] >= 0) & (labels[free] < len(starts)))  # each cell exactly once
    for k, s in enumerate(starts):
        assert labels[s] == k
    assert sum(p.areas_cells) == int(free.sum())
    if p.converged:
        for k in range(len(starts)):
            assert four_connected(labels == k)
        assert all(p.connected)
        n = int(free.sum())
        assert p.max_imbalance <= max(tolerance, 1.0 / n) + 1e-12


@pytest.mark.parametrize("n", [2, 3, 4])
def test_equal_shares_on_empty_grid(n: int) -> None:
    free = np.ones((30, 30), dtype=bool)
    starts = CORNERS_30[:n]
    p = darp_partition(free, starts, [1.0 / n] * n, tolerance=0.01)
    assert p.converged
    check_partition(free, starts, p, 0.01)
    assert p.target_cells == pytest.approx([900.0 / n] * n)


def test_unequal_shares_are_honoured() -> None:
    free = np.ones((30, 30), dtype=bool)
    starts = CORNERS_30[:3]
    p = darp_partition(free, starts, [0.5, 0.3, 0.2], tolerance=0.01)
    assert p.converged
    check_partition(free, starts, p, 0.01)
    for k, want in zip(p.areas_cells, (450, 270, 180), strict=True):
        assert abs(k - want) <= 9


def test_wall_with_a_gap_is_crossed_through_the_gap_only() -> None:
    free = np.ones((30, 30), dtype=bool)
    free[15, 3:] = False  # a wall across the grid, gap at j = 0..2
    starts = [(2, 5), (2, 27), (27, 15)]
    p = darp_partition(free, starts, [0.2, 0.2, 0.6])
    assert p.converged
    check_partition(free, starts, p, 0.01)
    right = p.labels[16:] == 2
    assert p.areas_cells[2] > right.sum()  # vehicle 2 had to reach to the left side ...
    assert four_connected(p.labels == 2)  # ... and did it through the gap


def test_single_vehicle_takes_everything() -> None:
    free = np.ones((10, 12), dtype=bool)
    free[3:6, 4:8] = False
    p = darp_partition(free, [(0, 0)], [1.0])
    assert p.converged and p.connected == (True,)
    assert p.areas_cells == (int(free.sum()),)
    assert np.all(p.labels[free] == 0) and np.all(p.labels[~free] == -1)


def test_deterministic() -> None:
    free = np.ones((25, 25), dtype=bool)
    free[8:14, 5:20] = False
    starts = [(0, 0), (24, 24), (0, 24), (12, 2), (20, 10)]
    shares = [0.3, 0.2, 0.2, 0.15, 0.15]
    a = darp_partition(free, starts, shares, seed=3)
    b = darp_partition(free, starts, shares, seed=3)
    assert np.array_equal(a.labels, b.labels) and a.iterations == b.iterations


@pytest.mark.parametrize(
    ("starts", "shares", "field"),
    [
        ([(0, 0), (2, 2)], [0.5, 0.5], "vehicles[1].start"),  # (2, 2) is an obstacle
        ([(0, 0), (0, 0)], [0.5, 0.5], "vehicles[1].start"),  # two vehicles on one cell
        ([(0, 0), (9, 9)], [0.5, 0.5], "vehicles[1].start"),  # outside the grid
        ([(0, 0), (1, 0)], [0.7, 0.7], "shares"),
        ([(0, 0), (1, 0)], [1.0, 0.0], "vehicles[1].share"),
        ([(0, 0)], [0.5, 0.5], "shares"),
    ],
)
def test_invalid_inputs_name_the_field(starts, shares, field: str) -> None:
    free = np.ones((4, 4), dtype=bool)
    free[2, 2] = False
    with pytest.raises(InvalidInputError) as err:
        darp_partition(free, starts, shares)
    assert err.value.field == field


def test_more_vehicles_than_free_cells() -> None:
    free = np.zeros((3, 3), dtype=bool)
    free[0, :2] = True
    with pytest.raises(InvalidInputError) as err:
        darp_partition(free, [(0, 0), (0, 1), (1, 1)], [0.4, 0.3, 0.3])
    assert err.value.field == "vehicles"


def test_unreachable_free_cells_are_an_input_error() -> None:
    free = np.ones((6, 6), dtype=bool)
    free[3, :] = False
    with pytest.raises(InvalidInputError) as err:
        darp_partition(free, [(0, 0), (1, 1)], [0.5, 0.5])
    assert err.value.field == "free"


def test_partition_environment_on_a_preset() -> None:
    env = get_preset("50m-4obs")
    starts_ne = [env.start_ne, (45.0, 25.0), (25.0, 5.0), (25.0, 45.0)]
    ep = partition_environment(env, starts_ne, [0.4, 0.3, 0.2, 0.1], cell_m=1.0)
    assert ep.partition.converged
    assert len(ep.parts) == 4 and all(ep.single)
    free = env.free_geometry
    union = unary_union(ep.parts)
    assert union.symmetric_difference(free).area == pytest.approx(0.0, abs=1e-6)
    assert ep.unassigned_m2 == 0.0
    for a in range(4):
        for b in range(a + 1, 4):
            assert ep.parts[a].intersection(ep.parts[b]).area == pytest.approx(0.0, abs=1e-9)
    for k, (north, east) in enumerate(starts_ne):
        assert ep.parts[k].covers(shapely.Point(east, north))
        sub = ep.vehicle_environment(k)
        assert sub.free_area_m2 == pytest.approx(ep.parts[k].area)
    shares = np.array(ep.areas_m2) / free.area
    assert shares == pytest.approx([0.4, 0.3, 0.2, 0.1], abs=0.011)


def test_partition_environment_rejects_a_start_in_an_obstacle() -> None:
    env = get_preset("50m-4obs")
    with pytest.raises(InvalidInputError) as err:
        partition_environment(env, [env.start_ne, (2.0, 2.0)], [0.5, 0.5], cell_m=1.0)
    assert err.value.field == "vehicles[1].start"


@st.composite
def grids(draw):
    nx = draw(st.integers(8, 22))
    ny = draw(st.integers(8, 22))
    free = np.ones((nx, ny), dtype=bool)
    for _ in range(draw(st.integers(0, 3))):
        i = draw(st.integers(0, nx - 2))
        j = draw(st.integers(0, ny - 2))
        w = draw(st.integers(1, max(1, nx // 3)))
        h = draw(st.integers(1, max(1, ny // 3)))
        free[i : i + w, j : j + h] = False
    comp, count = ndimage.label(free, structure=FOUR)
    if count == 0:
        free[0, 0] = True
        comp, count = ndimage.label(free, structure=FOUR)
    biggest = 1 + int(np.argmax(np.bincount(comp.ravel())[1:]))
    free = comp == biggest
    cells = [tuple(int(v) for v in c) for c in np.argwhere(free)]
    n = draw(st.integers(1, min(5, len(cells))))
    picks = draw(st.lists(st.integers(0, len(cells) - 1), min_size=n, max_size=n, unique=True))
    weights = draw(st.lists(st.floats(0.5, 2.0), min_size=n, max_size=n))
    shares = [w / sum(weights) for w in weights]
    return free, [cells[p] for p in picks], shares


@settings(max_examples=15, deadline=None)
@given(grids())
def test_property_random_grids(case) -> None:
    free, starts, shares = case
    p = darp_partition(free, starts, shares, tolerance=0.02, max_iter=200)
    check_partition(free, starts, p, 0.02)
