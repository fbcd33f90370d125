"""Vehicle dynamics shared by the planner and the on-vehicle geofence (pure functions).

The braking model is the one in ``shared/reference/flight-and-patrol-facts.md``: a
vehicle at speed ``v`` with acceleration limit ``a`` and jerk limit ``j`` stops in about
``v^2 / (2 a) + v a / (2 j)`` (the second term is the distance flown while the braking
acceleration builds up at the jerk limit). The planner keeps this stopping distance,
measured along the velocity and with ``speed * brake_delay_s`` more (the vehicle's
reaction: setpoint period, link latency, tracking lag), inside the free region at every
sample; the streamer's predictive fence uses the same function on the vehicle's reported
state without the delay, so the two agree about what "can stop in time" means and a
vehicle that tracks a little late does not trip the fence on a nominal plan.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def stopping_distance_kernel(
    speed_mps: float, accel_mps2: float, jerk_mps3: float, delay_s: float = 0.0
) -> float:
    """Straight-line stopping distance; ``jerk_mps3 <= 0`` means no jerk limit."""
    v = abs(speed_mps)
    d = v * v / (2.0 * accel_mps2) + v * delay_s
    if jerk_mps3 > 0.0:
        d += v * accel_mps2 / (2.0 * jerk_mps3)
    return d


def stopping_distance_m(
    speed_mps: float,
    max_accel_mps2: float,
    max_jerk_mps3: float | None = None,
    delay_s: float = 0.0,
) -> float:
    """Distance to stop from ``speed_mps`` braking at ``max_accel_mps2`` (jerk-limited
    build-up when ``max_jerk_mps3`` is given) after ``delay_s`` at speed:
    ``v delay + v^2/(2a) + v a/(2j)``."""
    if not (math.isfinite(max_accel_mps2) and max_accel_mps2 > 0):
        raise ValueError("max_accel_mps2 must be a finite number > 0")
    j = -1.0 if max_jerk_mps3 is None else float(max_jerk_mps3)
    return float(
        stopping_distance_kernel(float(speed_mps), float(max_accel_mps2), j, float(delay_s))
    )


def max_speed_for_distance(
    distance_m: float,
    max_accel_mps2: float,
    max_jerk_mps3: float | None = None,
    delay_s: float = 0.0,
) -> float:
    """The largest speed whose :func:`stopping_distance_m` is at most ``distance_m``."""
    j = -1.0 if max_jerk_mps3 is None else float(max_jerk_mps3)
    return float(_speed_for_distance(float(distance_m), float(max_accel_mps2), j, float(delay_s)))


@njit(cache=True)
def _speed_for_distance(d: float, a: float, j: float, delay_s: float = 0.0) -> float:
    if d <= 0.0:
        return 0.0
    # v^2/(2a) + v*c = d with c = delay + a/(2j): v = a * (-c + sqrt(c^2 + 2 d / a))
    c = delay_s + (a / (2.0 * j) if j > 0.0 else 0.0)
    return a * (-c + math.sqrt(c * c + 2.0 * d / a))
