"""Unpredictability of a coverage path, measured (docs/hybrid.md, "Unpredictability").

A surveillance path an intruder can predict is worthless, so every planner is scored on
two figures next to its coverage time:

1. **Largest Lyapunov exponent of the heading signal** (Rosenstein, Collins & De Luca,
   "A practical method for calculating largest Lyapunov exponents from small data sets",
   Physica D 65, 1993). The path is resampled every ``dt_s`` (1 s), the heading psi of
   each 1 s displacement is embedded as ``(cos psi, sin psi)`` with ``emb_dim`` delays of
   ``lag`` samples, every point's nearest neighbour (at least ``theiler_s`` apart in
   time) is followed for ``horizon_s``, and the exponent is the slope of the mean log
   distance over the first ``fit_s`` seconds (1/s). Positive: nearby heading histories
   diverge (chaotic or random); about zero: regular (a sweep). A random walk's heading is
   noise, so its value mostly says "no structure" rather than measuring chaos.
2. **30 s prediction error**: an observer who has watched the last ``window_s`` (30 s)
   predicts the position ``horizon_s`` (30 s) ahead with (a) a constant-velocity model
   (least-squares velocity over the window) and (b) a best-fit circle (Kasa's algebraic
   fit, I. Kasa, IEEE Trans. Instrum. Meas. 25(1), 1976; constant angular speed from a
   least-squares fit of the unwrapped angle; falls back to (a) when the circle is
   degenerate). The figure is the median error over the run, sampled every
   ``stride_s`` (5 s). Larger is better for surveillance.
3. **Pattern-aware observer** (ours; the *method of analogues*, E. N. Lorenz,
   "Atmospheric predictability as revealed by naturally occurring analogues", J. Atmos.
   Sci. 26, 1969): an observer who has watched the whole path so far looks for the past
   30 s stretch whose shape best matches the last 30 s, up to a rotation and a mirror
   image (closed-form 2-D Procrustes fit), and predicts that the robot now does what it
   did after that stretch, rotated and mirrored the same way. It sees through any
   pattern that repeats in shape, wherever and in whatever direction it recurs: sweep
   lanes and their turns, repeated loops, a chase that has settled into a sweep, which
   the two generic observers above over-rate (a lawnmower turns at every lane end).
   Bounded cost: at most ``max_queries`` query times, spread over the run, each against
   the last ``memory_s`` of history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.lib.stride_tricks import sliding_window_view
from scipy.spatial import cKDTree


def resample(
    t_s: np.ndarray, north_m: np.ndarray, east_m: np.ndarray, dt_s: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions every ``dt_s`` by linear interpolation (time stamps made unique)."""
    t = np.asarray(t_s, dtype=float)
    t_u, idx = np.unique(t, return_index=True)
    n = np.asarray(north_m, dtype=float)[idx]
    e = np.asarray(east_m, dtype=float)[idx]
    if t_u.size < 2:
        return t_u, n, e
    grid = np.arange(t_u[0], t_u[-1] + 1e-9, dt_s)
    return grid, np.interp(grid, t_u, n), np.interp(grid, t_u, e)


def heading_signal(
    t_s: np.ndarray, north_m: np.ndarray, east_m: np.ndarray, dt_s: float = 1.0
) -> np.ndarray:
    """Heading (rad, from east towards north) of every ``dt_s`` displacement."""
    _, n, e = resample(t_s, north_m, east_m, dt_s)
    return np.arctan2(np.diff(n), np.diff(e))


def lyapunov_heading(
    t_s: np.ndarray,
    north_m: np.ndarray,
    east_m: np.ndarray,
    dt_s: float = 1.0,
    emb_dim: int = 4,
    lag: int = 2,
    theiler_s: float = 30.0,
    horizon_s: float = 20.0,
    fit_s: float = 8.0,
    max_points: int = 6000,
) -> float:
    """Rosenstein's largest Lyapunov exponent (1/s) of the heading signal (see above)."""
    psi = heading_signal(t_s, north_m, east_m, dt_s)
    psi = psi[-max_points:]  # the latest part of the run (bounded cost)
    sig = np.column_stack([np.cos(psi), np.sin(psi)])
    span = (emb_dim - 1) * lag
    K = int(round(horizon_s / dt_s))
    n = sig.shape[0] - span - K
    if n < 50:
        return math.nan
    emb = np.hstack([sig[i * lag : i * lag + n + K] for i in range(emb_dim)])
    pts = emb[:n]
    tree = cKDTree(pts)
    kq = min(n, 40)
    dist, nbr = tree.query(pts, k=kq)
    theiler = int(round(theiler_s / dt_s))
    idx = np.arange(n)
    ok = (np.abs(nbr - idx[:, None]) > theiler) & (dist > 1e-9)
    has = ok.any(axis=1)
    if has.sum() < 20:
        return math.nan
    first = np.argmax(ok, axis=1)
    j = nbr[idx, first][has]
    i = idx[has]
    curve = np.empty(K + 1)
    for k in range(K + 1):
        d = np.linalg.norm(emb[i + k] - emb[j + k], axis=1)
        d = d[d > 1e-12]
        curve[k] = np.mean(np.log(d)) if d.size else np.nan
    nfit = max(2, int(round(fit_s / dt_s)) + 1)
    ks = np.arange(nfit) * dt_s
    slope = np.polyfit(ks, curve[:nfit], 1)[0]
    return float(slope)


@dataclass(frozen=True)
class PredictionError:
    """Median error (m) of each observer over the run; ``best_m``: the better of the
    constant-velocity and circle observers (the bar of docs/hybrid.md); ``analog_m``: the
    pattern-aware observer (NaN when not computed or the run is too short)."""

    cv_m: float
    circle_m: float
    analog_m: float = math.nan

    @property
    def best_m(self) -> float:
        return float(min(self.cv_m, self.circle_m))


def _observer_steps(t_s, north_m, east_m, window_s, horizon_s, stride_s, dt_s):
    """The path every ``dt_s`` (north, east) and the observers' window length (points),
    horizon and stride (steps)."""
    _, n, e = resample(t_s, north_m, east_m, dt_s)
    w = int(round(window_s / dt_s)) + 1
    h = int(round(horizon_s / dt_s))
    s = max(1, int(round(stride_s / dt_s)))
    return n, e, w, h, s


@njit(cache=True)
def _analog_errors(P, w, h, queries, memory):
    """Error of the analogue prediction at each query index q (see module doc, 3):
    P (N, 2) positions every dt; windows of w points; horizon h steps."""
    out = np.full(queries.shape[0], np.nan)
    Q = np.empty((w, 2))
    for k in range(queries.shape[0]):
        q = queries[k]
        sq = 0.0
        for i in range(w):
            Q[i, 0] = P[q - w + 1 + i, 0] - P[q, 0]
            Q[i, 1] = P[q - w + 1 + i, 1] - P[q, 1]
            sq += Q[i, 0] * Q[i, 0] + Q[i, 1] * Q[i, 1]
        best = np.inf
        bj = -1
        ba = 0.0
        bb = 0.0
        bmirror = False
        for j in range(max(w - 1, q - memory), q - h + 1):  # its future is already seen
            a = 0.0
            b = 0.0
            am = 0.0
            bm = 0.0
            sc = 0.0
            for i in range(w):
                cx = P[j - w + 1 + i, 0] - P[j, 0]
                cy = P[j - w + 1 + i, 1] - P[j, 1]
                qx = Q[i, 0]
                qy = Q[i, 1]
                a += qx * cx + qy * cy
                b += qy * cx - qx * cy
                am += qx * cx - qy * cy  # the stretch mirrored (y -> -y) first
                bm += qy * cx + qx * cy
                sc += cx * cx + cy * cy
            r = sq + sc - 2.0 * math.sqrt(a * a + b * b)
            rm = sq + sc - 2.0 * math.sqrt(am * am + bm * bm)
            if r < best:
                best, bj, ba, bb, bmirror = r, j, a, b, False
            if rm < best:
                best, bj, ba, bb, bmirror = rm, j, am, bm, True
        if bj < 0:
            continue
        fx = P[bj + h, 0] - P[bj, 0]
        fy = P[bj + h, 1] - P[bj, 1]
        if bmirror:
            fy = -fy
        th = math.atan2(bb, ba)
        c = math.cos(th)
        sn = math.sin(th)
        px = P[q, 0] + fx * c - fy * sn
        py = P[q, 1] + fx * sn + fy * c
        out[k] = math.hypot(px - P[q + h, 0], py - P[q + h, 1])
    return out


def analog_prediction_error(
    t_s: np.ndarray,
    north_m: np.ndarray,
    east_m: np.ndarray,
    window_s: float = 30.0,
    horizon_s: float = 30.0,
    stride_s: float = 5.0,
    dt_s: float = 1.0,
    min_history_s: float = 120.0,
    memory_s: float = 3600.0,
    max_queries: int = 400,
) -> float:
    """Median 30 s-ahead error (m) of the pattern-aware observer (module doc, 3)."""
    n, e, w, h, s = _observer_steps(t_s, north_m, east_m, window_s, horizon_s, stride_s, dt_s)
    first = max(w - 1 + h, int(round(min_history_s / dt_s)))
    queries = np.arange(first, n.size - h, s, dtype=np.int64)
    if queries.size == 0:
        return math.nan
    if queries.size > max_queries:
        queries = queries[np.linspace(0, queries.size - 1, max_queries).round().astype(np.int64)]
    P = np.ascontiguousarray(np.column_stack([e, n]), dtype=np.float64)
    errs = _analog_errors(P, w, h, queries, int(round(memory_s / dt_s)))
    errs = errs[np.isfinite(errs)]
    return float(np.median(errs)) if errs.size else math.nan


def prediction_error(
    t_s: np.ndarray,
    north_m: np.ndarray,
    east_m: np.ndarray,
    window_s: float = 30.0,
    horizon_s: float = 30.0,
    stride_s: float = 5.0,
    dt_s: float = 1.0,
    analog: bool = False,
) -> PredictionError:
    """Median 30 s-ahead error of the constant-velocity and best-fit-circle observers
    (and, with ``analog``, of the pattern-aware one)."""
    pe_analog = (
        analog_prediction_error(t_s, north_m, east_m, window_s, horizon_s, stride_s, dt_s)
        if analog
        else math.nan
    )
    n, e, w, h, s = _observer_steps(t_s, north_m, east_m, window_s, horizon_s, stride_s, dt_s)
    if n.size < w + h + 1:
        return PredictionError(math.nan, math.nan, pe_analog)
    P = np.column_stack([e, n])
    starts = np.arange(0, n.size - w - h + 1, s)
    win = sliding_window_view(P, (w, 2))[:, 0][starts]  # (k, w, 2)
    actual = P[starts + w - 1 + h]
    tau = (np.arange(w) - (w - 1) / 2.0) * dt_s
    # (a) constant velocity: least-squares slope of each coordinate over the window
    vel = np.einsum("j,kjc->kc", tau, win) / np.sum(tau**2)
    centre = win.mean(axis=1)
    cv_pred = centre + vel * (tau[-1] + horizon_s)
    cv_err = np.linalg.norm(cv_pred - actual, axis=1)
    # (b) Kasa circle: x^2 + y^2 + a x + b y + c = 0 in least squares, per window
    x = win[:, :, 0] - centre[:, None, 0]
    y = win[:, :, 1] - centre[:, None, 1]
    A = np.stack([x, y, np.ones_like(x)], axis=2)  # (k, w, 3)
    rhs = -(x**2 + y**2)
    AtA = np.einsum("kwi,kwj->kij", A, A)
    Atb = np.einsum("kwi,kw->ki", A, rhs)
    det = np.linalg.det(AtA)
    good = np.abs(det) > 1e-9 * (np.einsum("kii->k", AtA) ** 3 + 1e-30)
    sol = np.zeros((len(starts), 3))
    sol[good] = np.linalg.solve(AtA[good], Atb[good][..., None])[..., 0]
    cx, cy = -sol[:, 0] / 2.0, -sol[:, 1] / 2.0
    r2 = cx**2 + cy**2 - sol[:, 2]
    r = np.sqrt(np.where(r2 > 0, r2, np.nan))
    ang = np.unwrap(np.arctan2(y - cy[:, None], x - cx[:, None]), axis=1)
    omega = np.einsum("j,kj->k", tau, ang) / np.sum(tau**2)
    ang_fit_end = ang.mean(axis=1) + omega * tau[-1]
    ang_pred = ang_fit_end + omega * horizon_s
    c_pred = np.column_stack([cx + r * np.cos(ang_pred), cy + r * np.sin(ang_pred)])
    c_pred += centre
    path_len = np.sum(np.linalg.norm(np.diff(win, axis=1), axis=2), axis=1)
    degenerate = ~good | ~np.isfinite(r) | (r > 20.0 * np.maximum(path_len, 1e-6))
    c_pred[degenerate] = cv_pred[degenerate]
    c_err = np.linalg.norm(c_pred - actual, axis=1)
    return PredictionError(float(np.median(cv_err)), float(np.median(c_err)), pe_analog)
