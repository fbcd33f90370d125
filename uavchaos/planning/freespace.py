"""Free space and mirror-mapping avoidance (thesis Ch. 5, eqs. 5.1 and 5.2).

The thesis mirrors a point that has left the area back inside about a line offset
``fo = 0.5 m`` inside the wall (eq. 5.1), and pushes a point found inside an obstacle out
to the obstacle edge plus a clearance (eq. 5.2). Both are jumps: applied to a point that
is already past the wall they can move the robot much further than ``v * dt`` in one step.

uavchaos keeps the thesis' geometry and makes it flyable and general (decision recorded
in docs/planning.md):

* the *free region* is the area eroded by ``boundary_offset_m`` (the thesis' fo) minus
  every obstacle inflated by ``obstacle_clearance_m`` (the thesis' push-out clearance),
  computed once with shapely for any simple polygon with any polygonal obstacles;
* a step whose segment would leave the free region is mirrored about the edge it crosses
  (exactly eq. 5.1 for the offset wall of a rectangle), and the reflection is kept in a
  2 x 2 orthogonal matrix that transforms every later heading, so the chaotic pattern
  continues mirrored, as in the thesis' mirror mapping. The reflected step is never
  longer than the original one, so the speed never exceeds ``v``;
* the same mirror is used at obstacle edges, which replaces the push-out jump.

Every sample therefore stays in the free region, which lies strictly inside the area and
strictly outside every obstacle (the safety invariant). Kernels work in ``x = east_m``,
``y = north_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from numba import njit
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.ops import nearest_points, unary_union

from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import Environment

#: Reflections tried within one step before the step is given up (robot stays, turns back).
MAX_REFLECTIONS = 8
_NUDGE = 1e-9


@dataclass(frozen=True)
class FreeSpace:
    """The free region as numba-friendly arrays plus its shapely geometry."""

    geometry: Polygon  # the connected component of the free region the robot flies in
    edges: np.ndarray  # (E, 4) float64: ax, ay, bx, by; free side on the left of a->b
    bucket_start: np.ndarray  # (nbx * nby + 1,) int64 CSR offsets
    bucket_edges: np.ndarray  # (K,) int64 edge indices
    bucket_meta: np.ndarray  # (5,) float64: x0, y0, size, nbx, nby
    max_step_m: float
    start_xy: tuple[float, float]  # nearest point of the free region to the start
    parts: int = 1  # connected parts of the free region (the robot flies in one)

    @cached_property
    def bounds(self) -> tuple[float, float, float, float]:
        """(minx, miny, maxx, maxy) of the free region (x = east_m, y = north_m)."""
        return tuple(float(v) for v in self.geometry.bounds)  # type: ignore[return-value]

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return (self.edges, self.bucket_start, self.bucket_edges, self.bucket_meta)


def build_free_space(
    env: Environment,
    boundary_offset_m: float = 0.5,
    obstacle_clearance_m: float = 0.5,
    max_step_m: float = 0.1,
) -> FreeSpace:
    """Erode the area, inflate the obstacles, keep the component nearest the start."""
    for name, v in (
        ("boundary_offset_m", boundary_offset_m),
        ("obstacle_clearance_m", obstacle_clearance_m),
    ):
        if not (math.isfinite(v) and v > 0):
            raise InvalidInputError(f"planner.{name}", "must be a finite number > 0")
    if not (math.isfinite(max_step_m) and max_step_m > 0):
        raise InvalidInputError("planner.max_step_m", "must be a finite number > 0")
    region = env.area.buffer(-boundary_offset_m, join_style="mitre")
    if env.obstacles:
        inflated = unary_union(
            [
                o.buffer(obstacle_clearance_m, join_style="mitre", mitre_limit=2.0)
                for o in env.obstacles
            ]
        )
        region = region.difference(inflated)
    if region.is_empty or region.area <= 0:
        if not env.obstacles:  # nothing but the area itself to blame
            raise InvalidInputError(
                "area",
                f"too small or too narrow: no free space remains {boundary_offset_m:g} m "
                "(the boundary offset) inside its edges",
            )
        raise InvalidInputError(
            "obstacles",
            "no free space remains once the boundary offset and obstacle clearance are kept",
        )
    start = Point(env.start_ne[1], env.start_ne[0])
    parts = list(region.geoms) if isinstance(region, MultiPolygon) else [region]
    parts = [p for p in parts if isinstance(p, Polygon) and p.area > 0]
    comp = min(parts, key=lambda p: p.distance(start))
    comp = orient(comp, sign=1.0)  # exterior CCW, holes CW: free side is left of each edge
    if comp.covers(start):
        sxy = (start.x, start.y)
    else:
        q = nearest_points(comp, start)[0]
        # nudge into the interior so that the first step starts strictly inside
        c = comp.representative_point()
        v = np.array([c.x - q.x, c.y - q.y])
        nv = float(np.hypot(*v))
        sxy = (q.x + 1e-6 * v[0] / nv, q.y + 1e-6 * v[1] / nv) if nv > 0 else (q.x, q.y)
        if not comp.covers(Point(*sxy)):
            sxy = (q.x, q.y)
    edges = _ring_edges(comp)
    bstart, bidx, bmeta = _buckets(edges, comp.bounds, max_step_m)
    return FreeSpace(comp, edges, bstart, bidx, bmeta, float(max_step_m), sxy, len(parts))


def _ring_edges(poly: Polygon) -> np.ndarray:
    rings = [poly.exterior, *poly.interiors]
    out = []
    for ring in rings:
        c = np.asarray(ring.coords, dtype=np.float64)
        seg = np.hstack([c[:-1], c[1:]])
        keep = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]) > 0
        out.append(seg[keep])
    return np.ascontiguousarray(np.vstack(out))


def _buckets(edges: np.ndarray, bounds, margin: float):
    minx, miny, maxx, maxy = bounds
    extent = max(maxx - minx, maxy - miny, 1e-6)
    size = max(extent / 128.0, 2.0 * margin, 1e-3)
    nbx = int(math.ceil((maxx - minx) / size)) + 1
    nby = int(math.ceil((maxy - miny) / size)) + 1
    x0, y0 = minx - 0.5 * size, miny - 0.5 * size
    lists: list[list[int]] = [[] for _ in range(nbx * nby)]
    for k, (ax, ay, bx, by) in enumerate(edges):
        i0 = max(int((min(ax, bx) - margin - x0) // size), 0)
        i1 = min(int((max(ax, bx) + margin - x0) // size), nbx - 1)
        j0 = max(int((min(ay, by) - margin - y0) // size), 0)
        j1 = min(int((max(ay, by) + margin - y0) // size), nby - 1)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                lists[i * nby + j].append(k)
    bstart = np.zeros(nbx * nby + 1, dtype=np.int64)
    bstart[1:] = np.cumsum([len(b) for b in lists])
    bidx = np.array([k for b in lists for k in b], dtype=np.int64)
    meta = np.array([x0, y0, size, nbx, nby], dtype=np.float64)
    return bstart, bidx, meta


@njit(cache=True, inline="always")
def _side(ax, ay, bx, by, px, py):
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@njit(cache=True)
def _check_edge(k, edges, x0, y0, x1, y1, skip, best_t, best_k):
    if k == skip:
        return best_t, best_k
    ax = edges[k, 0]
    ay = edges[k, 1]
    bx = edges[k, 2]
    by = edges[k, 3]
    s0 = _side(ax, ay, bx, by, x0, y0)
    s1 = _side(ax, ay, bx, by, x1, y1)
    if s0 < 0.0 or s1 >= 0.0:
        return best_t, best_k  # not an outward crossing of this edge's line
    t = s0 / (s0 - s1)
    cx = x0 + t * (x1 - x0)
    cy = y0 + t * (y1 - y0)
    ex = bx - ax
    ey = by - ay
    L2 = ex * ex + ey * ey
    u = ((cx - ax) * ex + (cy - ay) * ey) / L2
    if u < -1e-12 or u > 1.0 + 1e-12:
        return best_t, best_k
    if t < best_t:
        return t, k
    return best_t, best_k


@njit(cache=True)
def first_crossing(x0, y0, x1, y1, edges, bstart, bidx, bmeta, skip):
    """First edge the segment crosses outwards: (edge index or -1, parameter t in [0, 1])."""
    best_t = 2.0
    best_k = -1
    L = math.hypot(x1 - x0, y1 - y0)
    bsize = bmeta[2]
    nbx = int(bmeta[3])
    nby = int(bmeta[4])
    i = int((x0 - bmeta[0]) // bsize)
    j = int((y0 - bmeta[1]) // bsize)
    if L <= 0.5 * bsize and 0 <= i < nbx and 0 <= j < nby:
        b = i * nby + j
        for q in range(bstart[b], bstart[b + 1]):
            best_t, best_k = _check_edge(bidx[q], edges, x0, y0, x1, y1, skip, best_t, best_k)
    else:
        for k in range(edges.shape[0]):
            best_t, best_k = _check_edge(k, edges, x0, y0, x1, y1, skip, best_t, best_k)
    return best_k, best_t


@njit(cache=True)
def mirror_move(x0, y0, dx, dy, M, edges, bstart, bidx, bmeta):
    """Move from (x0, y0) by (dx, dy), mirroring off free-region edges (eq. 5.1).

    Updates the 2 x 2 reflection matrix ``M`` in place and returns the new point. If the
    step cannot be resolved in :data:`MAX_REFLECTIONS` reflections (a sharp corner), the
    robot stays where it is and turns back (``M`` negated).
    """
    px = x0
    py = y0
    skip = -1
    for _ in range(MAX_REFLECTIONS):
        k, t = first_crossing(px, py, px + dx, py + dy, edges, bstart, bidx, bmeta, skip)
        if k < 0:
            return px + dx, py + dy
        cx = px + t * dx
        cy = py + t * dy
        ex = edges[k, 2] - edges[k, 0]
        ey = edges[k, 3] - edges[k, 1]
        L = math.hypot(ex, ey)
        # inward (left) unit normal of the edge
        nx = -ey / L
        ny = ex / L
        rx = (1.0 - t) * dx
        ry = (1.0 - t) * dy
        dot = rx * nx + ry * ny
        rx -= 2.0 * dot * nx
        ry -= 2.0 * dot * ny
        # reflection matrix R = I - 2 n n^T applied on the left of M
        m00 = M[0, 0]
        m01 = M[0, 1]
        m10 = M[1, 0]
        m11 = M[1, 1]
        r00 = 1.0 - 2.0 * nx * nx
        r01 = -2.0 * nx * ny
        r11 = 1.0 - 2.0 * ny * ny
        M[0, 0] = r00 * m00 + r01 * m10
        M[0, 1] = r00 * m01 + r01 * m11
        M[1, 0] = r01 * m00 + r11 * m10
        M[1, 1] = r01 * m01 + r11 * m11
        px = cx + _NUDGE * nx
        py = cy + _NUDGE * ny
        dx = rx
        dy = ry
        skip = k
    M[0, 0] = -M[0, 0]
    M[0, 1] = -M[0, 1]
    M[1, 0] = -M[1, 0]
    M[1, 1] = -M[1, 1]
    return x0, y0


@njit(cache=True)
def point_in_free(x, y, edges, bstart, bidx, bmeta):
    """Where a point lies with respect to the free region: 1 strictly inside, 0 outside,
    -1 on an edge (shapely's ``contains_xy`` is ``== 1``, ``intersects_xy`` is ``!= 0``).

    Even-odd ray casting along the point's bucket row, towards the nearer end of the
    row; each crossing is counted in the one bucket whose x-range holds it, so an edge
    listed in several buckets counts once. Buckets list every edge whose bounding box
    (plus a margin) meets them, so the point's own bucket holds every edge through it.
    """
    bsize = bmeta[2]
    nbx = int(bmeta[3])
    nby = int(bmeta[4])
    i = int((x - bmeta[0]) // bsize)
    j = int((y - bmeta[1]) // bsize)
    if i < 0 or j < 0 or i >= nbx or j >= nby:
        return 0
    b = i * nby + j
    for q in range(bstart[b], bstart[b + 1]):
        k = bidx[q]
        ax = edges[k, 0]
        ay = edges[k, 1]
        bx = edges[k, 2]
        by = edges[k, 3]
        if (
            _side(ax, ay, bx, by, x, y) == 0.0
            and min(ax, bx) <= x <= max(ax, bx)
            and min(ay, by) <= y <= max(ay, by)
        ):
            return -1
    right = nbx - 1 - i <= i
    step = 1 if right else -1
    end = nbx if right else -1
    crossings = 0
    for ib in range(i, end, step):
        b = ib * nby + j
        for q in range(bstart[b], bstart[b + 1]):
            k = bidx[q]
            ay = edges[k, 1]
            by = edges[k, 3]
            if (ay > y) == (by > y):
                continue
            ax = edges[k, 0]
            bx = edges[k, 2]
            xc = ax + (y - ay) * (bx - ax) / (by - ay)
            if (xc <= x) if right else (xc >= x):
                continue
            home = min(max(int((xc - bmeta[0]) // bsize), 0), nbx - 1)
            if home == ib:  # count each crossing once, in the bucket that holds it
                crossings += 1
    return 1 if crossings % 2 == 1 else 0


def segment_is_free(fs: FreeSpace, x0: float, y0: float, x1: float, y1: float) -> bool:
    """True when the straight segment stays in the free region (used by transit planning)."""
    k, _ = first_crossing(x0, y0, x1, y1, *fs.arrays, -1)
    return bool(k < 0) and bool(shapely.intersects_xy(fs.geometry, x1, y1))
