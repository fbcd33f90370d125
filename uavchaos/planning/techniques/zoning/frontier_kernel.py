"""The compiled frontier ranking (``goal="nearest"``) and its numba helpers.

:func:`nearest_regions` is one compiled pass over the coverage grid; the reference it
must agree with, bit for bit, is the scipy/numpy path of
:func:`uavchaos.planning.techniques.zoning.frontier.rank_regions` (``compiled=False``),
which also uses :func:`_best_cell_per_label` (tests/test_compiled_kernels.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _best_cell_per_label(flat_l, key, valid, n_labels):
    """For each label (ascending) with a valid cell, the valid cell of smallest ``key``
    (ties: the smallest cell index), in one pass; what a stable lexsort by (label, key)
    followed by taking each label's first cell gives, without the sort."""
    best = np.full(n_labels + 1, -1, dtype=np.int64)
    for c in range(flat_l.shape[0]):
        if valid[c]:
            lab = flat_l[c]
            b = best[lab]
            if b < 0 or key[c] < key[b]:
                best[lab] = c
    count = 0
    for lab in range(n_labels + 1):
        if best[lab] >= 0:
            count += 1
    out = np.empty(count, dtype=np.int64)
    i = 0
    for lab in range(n_labels + 1):
        if best[lab] >= 0:
            out[i] = best[lab]
            i += 1
    return out


@njit(cache=True)
def _pow_like_numpy(x, p):
    """``x ** p`` as numpy computes it for a float array and a scalar exponent (numpy
    takes a fast path for these exponents), so the compiled ranking is bit-identical."""
    if p == 0.0:
        return 1.0
    if p == 0.5:
        return math.sqrt(x)
    if p == 1.0:
        return x
    if p == 2.0:
        return x * x
    if p == -1.0:
        return 1.0 / x
    return x**p


@njit(cache=True, inline="always")
def _surely_farther(d2, best_d, far):
    """True when a cell at squared distance ``d2`` certainly has a larger key than the
    region's best so far (distance ``best_d``; ``far``: best_d >= min_goal_m), so its
    exact ``hypot`` need not be computed. The 1e-12 margins dominate every rounding
    (hypot and the squares are within a few 1e-16), so the choice is unchanged."""
    if far:
        return d2 > best_d * best_d * (1.0 + 1e-12)
    return False


@njit(cache=True)
def nearest_regions(
    free, covered, inside, ex, ny, x, y, i0, i1, j0, j1, min_cells, size_power, limit,
    min_goal_m, ranked=True,
):  # fmt: skip
    """The ``goal="nearest"`` ranking of :func:`rank_regions` in one compiled pass over
    the cells ``[i0, i1) x [j0, j1)`` of the grid (the window, or the whole map).

    ``free``/``covered``: the grid's (nx, ny) masks; ``inside``, ``ex``, ``ny``: flat
    per-cell arrays (in the free region, east and north of the centre). Connected regions
    of uncovered free cells (8-neighbour) are numbered in raster order of their first
    cell, as ``scipy.ndimage.label`` numbers them; each region's goal is its valid cell
    nearest the robot among those at least ``min_goal_m`` away (else the nearest), ties
    by raster order; regions are ranked by ``max(d, 1) / size ** size_power`` (stable),
    regions under ``min_cells`` only when no larger one has a goal. Returns the top
    ``limit`` as a (k, 5) array of rows (label, goal east, goal north, distance, score);
    ``ranked=False``: every region in label order, with its size in place of the score
    (so that the caller can score with numpy's own ``**``, see :func:`rank_regions`).
    """
    nyg = free.shape[1]
    ff = free.ravel()
    cf = covered.ravel()
    wi = i1 - i0
    wj = j1 - j0
    W = wj + 2  # the window with a border of blocked cells, flat: no bounds checks
    todo = np.zeros((wi + 2) * W, dtype=np.uint8)  # 1 = uncovered free, not yet labelled
    for a in range(wi):
        row = (i0 + a) * nyg + j0
        base = (a + 1) * W + 1
        for b in range(wj):
            if ff[row + b] and not cf[row + b]:
                todo[base + b] = 1
    nbr = np.array([-W - 1, -W, -W + 1, -1, 1, W - 1, W, W + 1])
    nbr_g = np.array([-nyg - 1, -nyg, -nyg + 1, -1, 1, nyg - 1, nyg, nyg + 1])
    stack = np.empty(max(wi * wj, 1), dtype=np.int64)  # padded window index
    stack_g = np.empty(max(wi * wj, 1), dtype=np.int64)  # the same cell in the grid
    sizes = np.empty(wi * wj + 1, dtype=np.int64)
    best_g = np.empty(wi * wj + 1, dtype=np.int64)  # grid index of the goal, or -1
    n = 0
    for a in range(wi):
        for b in range(wj):
            w = (a + 1) * W + b + 1  # raster order, as scipy numbers the regions
            if todo[w] == 0:
                continue
            n += 1
            size = 0
            bc = -1  # best cell (padded index), its grid index and key
            bg = -1
            bk = 0.0
            bd = 0.0
            far = False
            todo[w] = 0
            stack[0] = w
            stack_g[0] = (i0 + a) * nyg + j0 + b
            top = 1
            while top > 0:
                top -= 1
                c = stack[top]
                g = stack_g[top]
                size += 1
                if inside[g]:
                    dx = ex[g] - x
                    dy = ny[g] - y
                    if bc < 0 or not _surely_farther(dx * dx + dy * dy, bd, far):
                        d = math.hypot(dx, dy)
                        key = d if d >= min_goal_m else d + 1e6
                        if bc < 0 or key < bk or (key == bk and c < bc):
                            bc = c
                            bg = g
                            bk = key
                            bd = d
                            far = d >= min_goal_m
                for k in range(8):
                    q = c + nbr[k]
                    if todo[q]:
                        todo[q] = 0
                        stack[top] = q
                        stack_g[top] = g + nbr_g[k]
                        top += 1
            sizes[n] = size
            best_g[n] = bg
    any_big = False
    for lab in range(1, n + 1):
        if best_g[lab] >= 0 and sizes[lab] >= min_cells:
            any_big = True
            break
    labs = np.empty(n, dtype=np.int64)
    k = 0
    for lab in range(1, n + 1):
        if best_g[lab] >= 0 and (not any_big or sizes[lab] >= min_cells):
            labs[k] = lab
            k += 1
    rows = np.empty((k, 5))
    for r in range(k):
        g = best_g[labs[r]]
        d = math.hypot(ex[g] - x, ny[g] - y)
        rows[r, 0] = labs[r]
        rows[r, 1] = ex[g]
        rows[r, 2] = ny[g]
        rows[r, 3] = d
        if ranked:
            rows[r, 4] = max(d, 1.0) / _pow_like_numpy(float(sizes[labs[r]]), size_power)
        else:
            rows[r, 4] = sizes[labs[r]]
    if not ranked:
        return rows
    order = np.argsort(rows[:, 4], kind="mergesort")[:limit]
    return rows[order]
