"""The standard planner's hot loop in plain Python (no numpy, no numba), for comparison.

Same algorithm as ``uavchaos.planning.kernels.flow_block_for``: step-doubling RK4 of the
Arnold flow, Simpson quadrature of the heading (eq. 2.3), mirror mapping off the free
region's edges (eq. 5.1) and thesis-model coverage of the cells crossed. Run by
``uavchaos bench planning`` to report the speed-up of the compiled loop; kept out of the
package on purpose (it is a measuring stick, not a product).
"""

from __future__ import annotations

import math


def arnold(s, a=0.5, b=0.25, c=0.25):
    x, y, z = s
    return (
        a * math.sin(z) + c * math.cos(y),
        b * math.sin(x) + a * math.cos(z),
        c * math.sin(y) + b * math.cos(x),
    )


def rk4(f, s, h, k1=None):
    k1 = k1 or f(s)
    k2 = f([s[i] + 0.5 * h * k1[i] for i in range(3)])
    k3 = f([s[i] + 0.5 * h * k2[i] for i in range(3)])
    k4 = f([s[i] + h * k3[i] for i in range(3)])
    return [s[i] + h / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(3)]


def mirror(x, y, dx, dy, M, edges):
    skip = -1
    for _ in range(8):
        best_t, best_k = 2.0, -1
        for k, (ax, ay, bx, by) in enumerate(edges):
            if k == skip:
                continue
            s0 = (bx - ax) * (y - ay) - (by - ay) * (x - ax)
            s1 = (bx - ax) * (y + dy - ay) - (by - ay) * (x + dx - ax)
            if s0 < 0 or s1 >= 0:
                continue
            t = s0 / (s0 - s1)
            cx, cy = x + t * dx, y + t * dy
            ex, ey = bx - ax, by - ay
            u = ((cx - ax) * ex + (cy - ay) * ey) / (ex * ex + ey * ey)
            if -1e-12 <= u <= 1 + 1e-12 and t < best_t:
                best_t, best_k = t, k
        if best_k < 0:
            return x + dx, y + dy
        ax, ay, bx, by = edges[best_k]
        L = math.hypot(bx - ax, by - ay)
        nx, ny = -(by - ay) / L, (bx - ax) / L
        rx, ry = (1 - best_t) * dx, (1 - best_t) * dy
        dot = rx * nx + ry * ny
        rx, ry = rx - 2 * dot * nx, ry - 2 * dot * ny
        r = [[1 - 2 * nx * nx, -2 * nx * ny], [-2 * nx * ny, 1 - 2 * ny * ny]]
        M[:] = [
            [r[0][0] * M[0][0] + r[0][1] * M[1][0], r[0][0] * M[0][1] + r[0][1] * M[1][1]],
            [r[1][0] * M[0][0] + r[1][1] * M[1][0], r[1][0] * M[0][1] + r[1][1] * M[1][1]],
        ]
        x, y = x + best_t * dx + 1e-9 * nx, y + best_t * dy + 1e-9 * ny
        dx, dy, skip = rx, ry, best_k
    M[:] = [[-M[0][0], -M[0][1]], [-M[1][0], -M[1][1]]]
    return x, y


def mark(x0, y0, x1, y1, covered, cell, nx, ny):
    """Cells crossed by a short segment (sampled finely; enough for 0.1 m steps)."""
    new = 0
    for q in range(5):
        u = q / 4
        i = int((x0 + u * (x1 - x0)) // cell)
        j = int((y0 + u * (y1 - y0)) // cell)
        if 0 <= i < nx and 0 <= j < ny and not covered[i][j]:
            covered[i][j] = True
            new += 1
    return new


def plan(size_m=200.0, t_end_s=2000.0, index=2, eps=1e-4, dt0=0.1, fo=0.5):
    """Plan ``t_end_s`` simulated seconds of standard Arnold in an empty square."""
    lo, hi = fo, size_m - fo
    edges = [(lo, lo, hi, lo), (hi, lo, hi, hi), (hi, hi, lo, hi), (lo, hi, lo, lo)]
    n = int(size_m)
    covered = [[False] * n for _ in range(n)]
    s, x, y, t, h = [0.0, 1.0, 0.0], fo, fo, 0.0, dt0
    M = [[1.0, 0.0], [0.0, 1.0]]
    count = mark(x, y, x, y, covered, 1.0, n, n)
    while t < t_end_s:
        k1 = arnold(s)
        while True:
            full = rk4(arnold, s, h, k1)
            half = rk4(arnold, s, 0.5 * h, k1)
            fine = rk4(arnold, half, 0.5 * h)
            err = max(abs(fine[i] - full[i]) for i in range(3))
            if err <= eps or h <= 1e-3:
                break
            h = max(0.5 * h, 1e-3)
        q0, qm, q1 = s[index], half[index], fine[index]
        cx = (math.cos(q0) + 4 * math.cos(qm) + math.cos(q1)) / 6
        cy = (math.sin(q0) + 4 * math.sin(qm) + math.sin(q1)) / 6
        s = fine
        ux, uy = M[0][0] * cx + M[0][1] * cy, M[1][0] * cx + M[1][1] * cy
        nx_, ny_ = mirror(x, y, h * ux, h * uy, M, edges)
        count += mark(x, y, nx_, ny_, covered, 1.0, n, n)
        x, y, t = nx_, ny_, t + h
        if err < eps / 32:
            h = min(2 * h, dt0)
    return t, count / (n * n)


if __name__ == "__main__":
    import time

    t0 = time.perf_counter()
    print(plan(), time.perf_counter() - t0)
