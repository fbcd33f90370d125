"""DARP: divide a free grid into N connected parts with prescribed area shares.

A reimplementation, written from the paper's description, of the Divide Areas Algorithm
for optimal multi-robot coverage path Planning (A. C. Kapoutsis, S. A. Chatzichristofis and
E. B. Kosmatopoulos, "DARP: Divide Areas Algorithm for Optimal Multi-Robot Coverage Path
Planning", J. Intell. Robot. Syst. 86 (2017) 663-680). The public code of the paper is
licensed CC BY-NC and was not used.

Every vehicle ``i`` has an evaluation matrix over the free cells::

    E_i = m_i * C_i * D_i * R_i

``D_i`` is the geodesic distance from the vehicle's start through free cells (8-connected
moves of cost 1 and sqrt 2, no corner cutting past an obstacle cell), normalised by its
largest finite value, so obstacles are respected; ``m_i`` is a scalar that grows while the
vehicle holds more cells than its target and shrinks while it holds fewer; ``C_i`` is the
connectivity correction (below) and ``R_i`` a fixed, seeded, tiny perturbation
(``1 +- 5e-5``) that breaks ties deterministically. Every free cell goes to
``argmin_i E_i`` (its start always goes to the vehicle, where ``D_i = 0``).

After each assignment (one cyclic-coordinate-descent step of the paper):

* ``k_i`` = cells held by vehicle ``i``, ``t_i = f_i * n_free`` its target; then
  ``m_i <- m_i + c * (k_i - t_i) / n_free`` with ``c = step``, and the ``m`` are rescaled to
  mean 1 (the argmin does not depend on a common factor);
* when vehicle ``i``'s cells are not 4-connected, ``R`` is the component that holds its
  start and ``Q`` the other components; with ``d_R``, ``d_Q`` the geodesic distances to
  them, ``C_i`` is multiplied (the correction accumulates, as in the paper) by
  ``d_R - d_Q`` min-max normalised into ``[1 - cc, 1 + cc]``: cells near the stray
  components become dearer for ``i``, cells near its own component cheaper.

The loop stops when every part is 4-connected and every ``|k_i - t_i| <= max(tolerance *
n_free, 1)`` (one cell always allowed: targets are not whole numbers), or after
``max_iter`` assignments; then ``converged`` is False and the last assignment is returned
as it is (every free cell still assigned exactly once; ``connected`` and
``max_imbalance`` say what is wrong). Nothing is raised for a non-convergence. With
``repair=True`` (ours, not the paper's) a non-converged assignment is then made connected:
each vehicle keeps the component of its part that holds its start, and the stray cells go
to the parts that reach them first through stray cells (a multi-source breadth-first
growth, 4-connected), so every part is connected and ``repaired`` says the balance may be
off by more than the tolerance.

``fixed`` (ours, not the paper's) gives cells that always belong to a vehicle, like its
start cell: the fleet fixes a disc around each start so that no other part comes within
the separation of it (the take-off and landing rule, docs/fleet.md).

Cost: two multi-source Dijkstra runs (scipy, C code) per disconnected vehicle and
iteration, plus N connected-component labellings per iteration; see docs/fleet.md for
measured times.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from uavchaos.errors import InvalidInputError

#: Largest fleet a partition accepts (the issue's range is 1..64).
MAX_VEHICLES = 64

_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


@dataclass(frozen=True)
class Partition:
    """The result of :func:`darp_partition`.

    ``labels`` has the grid's shape: -1 for a non-free cell, else the vehicle index.
    ``areas_cells[i]`` is the number of cells of vehicle ``i`` and ``target_cells[i]`` its
    share times the number of free cells; ``connected[i]`` tells whether vehicle ``i``'s
    cells are 4-connected; ``max_imbalance`` is ``max_i |k_i - t_i| / n_free``.
    """

    labels: np.ndarray
    areas_cells: tuple[int, ...]
    target_cells: tuple[float, ...]
    connected: tuple[bool, ...]
    iterations: int
    converged: bool
    max_imbalance: float
    #: a non-converged assignment made connected afterwards (``repair=True``)
    repaired: bool = False

    @property
    def n_vehicles(self) -> int:
        return len(self.areas_cells)


def _check_inputs(
    free: np.ndarray, starts: Sequence[tuple[int, int]], shares: Sequence[float]
) -> tuple[np.ndarray, list[tuple[int, int]], np.ndarray]:
    grid = np.asarray(free)
    if grid.ndim != 2 or grid.size == 0:
        raise InvalidInputError("free", f"must be a non-empty 2-D grid, got shape {grid.shape}")
    if grid.dtype != bool:
        raise InvalidInputError("free", f"must be a bool grid, got dtype {grid.dtype}")
    n = len(starts)
    if not 1 <= n <= MAX_VEHICLES:
        raise InvalidInputError("vehicles", f"need 1 to {MAX_VEHICLES} vehicles, got {n}")
    n_free = int(grid.sum())
    if n > n_free:
        raise InvalidInputError(
            "vehicles", f"{n} vehicles but only {n_free} free cells: at most one vehicle a cell"
        )
    cells: list[tuple[int, int]] = []
    seen: dict[tuple[int, int], int] = {}
    for k, s in enumerate(starts):
        field_name = f"vehicles[{k}].start"
        try:
            i, j = (int(s[0]), int(s[1]))
        except (TypeError, ValueError, IndexError):
            raise InvalidInputError(field_name, "must be a cell (i, j) of two integers") from None
        if not (0 <= i < grid.shape[0] and 0 <= j < grid.shape[1]):
            raise InvalidInputError(field_name, f"cell ({i}, {j}) is outside the grid")
        if not grid[i, j]:
            raise InvalidInputError(field_name, f"cell ({i}, {j}) is not free")
        if (i, j) in seen:
            raise InvalidInputError(
                field_name, f"cell ({i}, {j}) is also vehicles[{seen[(i, j)]}].start"
            )
        seen[(i, j)] = k
        cells.append((i, j))
    if len(shares) != n:
        raise InvalidInputError("shares", f"need one share per vehicle ({n}), got {len(shares)}")
    f = np.asarray([float(x) for x in shares], dtype=float)
    for k, x in enumerate(f):
        if not (math.isfinite(x) and x > 0.0):
            raise InvalidInputError(f"vehicles[{k}].share", f"must be a finite number > 0, got {x}")
    if abs(float(f.sum()) - 1.0) > 1e-6:
        raise InvalidInputError("shares", f"must sum to 1, got {float(f.sum()):.6g}")
    return grid, cells, f / f.sum()


def free_graph(free: np.ndarray) -> tuple[csr_matrix, np.ndarray]:
    """The 8-connected graph of the free cells (no corner cutting) and the cell index map.

    Returns ``(graph, index)`` where ``index[i, j]`` is the node of cell ``(i, j)`` (-1 for a
    non-free cell) and ``graph`` is a symmetric sparse matrix of move lengths in cells.
    """
    nx, ny = free.shape
    index = np.full(free.shape, -1, dtype=np.int64)
    index[free] = np.arange(int(free.sum()))
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    pad = np.zeros((nx + 2, ny + 2), dtype=bool)
    pad[1:-1, 1:-1] = free
    ipad = np.full((nx + 2, ny + 2), -1, dtype=np.int64)
    ipad[1:-1, 1:-1] = index

    def shifted(a: np.ndarray, di: int, dj: int) -> np.ndarray:
        return a[1 + di : nx + 1 + di, 1 + dj : ny + 1 + dj]

    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        ok = free & shifted(pad, di, dj)
        length = 1.0
        if di != 0 and dj != 0:
            ok &= shifted(pad, di, 0) & shifted(pad, 0, dj)
            length = math.sqrt(2.0)
        a = index[ok]
        b = shifted(ipad, di, dj)[ok]
        rows += [a, b]
        cols += [b, a]
        vals += [np.full(a.size, length), np.full(a.size, length)]
    n = int(free.sum())
    graph = csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    return graph, index


def _connectivity_factor(
    graph: csr_matrix, own: np.ndarray, start_node: int, index: np.ndarray, geodesic: bool
) -> tuple[bool, np.ndarray | None]:
    """(connected, raw ``d_R - d_Q`` over the free nodes, or None when connected)."""
    comp, count = ndimage.label(own, structure=_FOUR)
    if count <= 1:
        return True, None
    start_comp = comp[index == start_node][0]
    r_mask = comp == start_comp
    q_mask = (comp > 0) & ~r_mask
    if geodesic:
        d_r = dijkstra(graph, indices=index[r_mask], min_only=True)
        d_q = dijkstra(graph, indices=index[q_mask], min_only=True)
        raw = d_r - d_q
    else:
        free = index >= 0
        raw_grid = ndimage.distance_transform_edt(~r_mask) - ndimage.distance_transform_edt(~q_mask)
        raw = raw_grid[free][np.argsort(index[free])]
    raw[~np.isfinite(raw)] = 0.0
    return False, raw


def darp_partition(
    free: np.ndarray,
    starts: Sequence[tuple[int, int]],
    shares: Sequence[float],
    *,
    max_iter: int = 400,
    tolerance: float = 0.01,
    step: float = 1.0,
    connectivity_gain: float = 0.01,
    geodesic_correction: bool = True,
    seed: int | None = None,
    fixed: Sequence[np.ndarray] | None = None,
    repair: bool = False,
) -> Partition:
    """Split the free cells of ``free`` (shape (nx, ny), True = free) among the vehicles.

    ``starts[k]`` is vehicle ``k``'s cell ``(i, j)``; ``shares[k]`` its fraction of the free
    cells (positive, summing to 1; the caller derives it from speed x swath).
    ``tolerance`` is the allowed ``|k_i - t_i| / n_free`` (at least one cell is always
    allowed); ``step`` is the paper's ``c`` (times ``n_free``); ``connectivity_gain`` the
    half-width ``cc`` of the connectivity factor's range; ``geodesic_correction`` False
    measures its distances ``d_R``, ``d_Q`` in straight lines (Euclidean distance
    transform, several times faster, blind to obstacles; the assignment distance ``D_i``
    stays geodesic and connectivity is still checked through free cells); ``seed`` seeds
    the tie-breaking perturbation (None = 0: the result is always deterministic);
    ``fixed[k]`` (grid-shaped bool masks, optional) cells always given to vehicle ``k``
    (free cells only; no cell fixed twice); ``repair`` makes a non-converged assignment
    connected (module doc).

    Raises :class:`InvalidInputError` for a start outside the grid, on a non-free cell or
    shared by two vehicles (field ``vehicles[k].start``), for more vehicles than free
    cells, bad shares, or free cells that no start can reach (field ``free``).
    """
    grid, cells, f = _check_inputs(free, starts, shares)
    if not (isinstance(max_iter, int) and max_iter >= 1):
        raise InvalidInputError("max_iter", f"must be an integer >= 1, got {max_iter!r}")
    if not (math.isfinite(tolerance) and 0.0 <= tolerance < 1.0):
        raise InvalidInputError("tolerance", f"must be in [0, 1), got {tolerance!r}")
    n = len(cells)
    n_free = int(grid.sum())
    target = f * n_free
    graph, index = free_graph(grid)
    start_nodes = np.array([index[c] for c in cells], dtype=np.int64)
    labels = np.full(grid.shape, -1, dtype=np.int64)
    fixed_nodes = _fixed_nodes(fixed, grid, cells, index)

    dist = dijkstra(graph, indices=start_nodes)  # (n, n_free), inf when unreachable
    reachable = np.isfinite(dist).any(axis=0)
    if not reachable.all():
        bad = int((~reachable).sum())
        raise InvalidInputError(
            "free", f"{bad} free cells cannot be reached from any start through free cells"
        )
    scale = float(dist[np.isfinite(dist)].max()) or 1.0
    dist = dist / scale
    allowed_cells = max(tolerance * n_free, 1.0)

    if n == 1:
        labels[grid] = 0
        return Partition(labels, (n_free,), (float(n_free),), (True,), 0, True, 0.0)

    rng = np.random.default_rng(0 if seed is None else seed)
    noise = 1.0 + 1e-4 * (rng.random(dist.shape) - 0.5)
    m = np.ones(n)
    corr = np.ones_like(dist)
    eta = np.full(n, float(step))
    prev_sign = np.zeros(n)
    connected = [False] * n
    k = np.zeros(n)
    it = 0
    converged = False
    for it in range(1, max_iter + 1):  # noqa: B007 (it is reported)
        e = (m[:, None] * corr) * dist * noise
        owner = np.argmin(e, axis=0)
        for i, nodes in fixed_nodes:
            owner[nodes] = i
        owner[start_nodes] = np.arange(n)
        labels[grid] = owner[index[grid]]
        k = np.bincount(owner, minlength=n).astype(float)
        raws: list[tuple[int, np.ndarray]] = []
        for i in range(n):
            ok, raw = _connectivity_factor(
                graph, labels == i, int(start_nodes[i]), index, geodesic_correction
            )
            connected[i] = ok
            if raw is not None:
                raws.append((i, raw))
        balanced = bool(np.all(np.abs(k - target) <= allowed_cells))
        if balanced and all(connected):
            converged = True
            break
        if it == max_iter:
            break
        err = k - target
        sign = np.sign(err)
        eta = np.where(sign * prev_sign < 0, 0.5 * eta, np.minimum(1.2 * eta, 4.0 * step))
        prev_sign = sign
        m = m + eta * err / n_free
        m = np.maximum(m, 1e-6)
        m = m / m.mean()
        cc = connectivity_gain
        for i, raw in raws:
            lo, hi = float(raw.min()), float(raw.max())
            norm = (raw - lo) / (hi - lo) if hi > lo else np.zeros_like(raw)
            corr[i] *= (1.0 - cc) + 2.0 * cc * norm
    repaired = False
    if repair and not converged:
        labels = _repair(labels, cells)
        k = np.array([np.count_nonzero(labels == i) for i in range(n)], dtype=float)
        connected = [True] * n
        repaired = True
    imbalance = float(np.max(np.abs(k - target)) / n_free)
    return Partition(
        labels=labels,
        areas_cells=tuple(int(x) for x in k),
        target_cells=tuple(float(x) for x in target),
        connected=tuple(connected),
        iterations=it,
        converged=converged,
        max_imbalance=imbalance,
        repaired=repaired,
    )


def _fixed_nodes(
    fixed: Sequence[np.ndarray] | None, grid: np.ndarray, cells: Sequence[tuple[int, int]],
    index: np.ndarray,
) -> list[tuple[int, np.ndarray]]:  # fmt: skip
    """(vehicle, graph nodes) of the ``fixed`` masks, checked."""
    if fixed is None:
        return []
    if len(fixed) != len(cells):
        raise InvalidInputError(
            "fixed", f"need one mask per vehicle ({len(cells)}), got {len(fixed)}"
        )
    taken = np.full(grid.shape, -1, dtype=np.int64)
    out = []
    for k, mask in enumerate(fixed):
        m = np.asarray(mask, dtype=bool)
        if m.shape != grid.shape:
            raise InvalidInputError("fixed", f"mask {k} has shape {m.shape}, not {grid.shape}")
        m = m & grid
        clash = m & (taken >= 0)
        if clash.any():
            j = int(taken[clash][0])
            raise InvalidInputError(
                f"vehicles[{k}].start", f"its fixed cells overlap vehicles[{j}]'s"
            )
        taken[m] = k
        out.append((k, index[m]))
    for k, (i, j) in enumerate(cells):
        if taken[i, j] >= 0 and taken[i, j] != k:
            raise InvalidInputError(
                f"vehicles[{k}].start", f"its cell is fixed to vehicles[{int(taken[i, j])}]"
            )
    return out


def _repair(labels: np.ndarray, cells: Sequence[tuple[int, int]]) -> np.ndarray:
    """``labels`` with every part connected (module doc): each vehicle keeps the
    4-connected component of its part holding its start; the other cells are grown into
    from the kept parts, one 4-neighbour ring at a time (lower vehicle first on a tie)."""
    out = labels.copy()
    for k, (i, j) in enumerate(cells):
        comp, _ = ndimage.label(labels == k, structure=_FOUR)
        out[(labels == k) & (comp != comp[i, j])] = -2
    nx, ny = out.shape
    while True:
        todo = out == -2
        if not todo.any():
            return out
        grown = np.full(out.shape, -1, dtype=np.int64)
        # neighbours' labels, the lowest non-negative one per cell
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nb = np.full(out.shape, -1, dtype=np.int64)
            src = out[max(di, 0) : nx + min(di, 0), max(dj, 0) : ny + min(dj, 0)]
            nb[max(-di, 0) : nx + min(-di, 0), max(-dj, 0) : ny + min(-dj, 0)] = src
            better = (nb >= 0) & ((grown < 0) | (nb < grown))
            grown[better] = nb[better]
        take = todo & (grown >= 0)
        if not take.any():  # cells no part reaches (cannot happen on a start's component)
            out[todo] = -1
            return out
        out[take] = grown[take]
