"""Shared helpers for the MAVLink / mock-autopilot tests (free ports, fast vehicles)."""

from __future__ import annotations

import socket

from sitl_mock import VehicleLimits

FAST = VehicleLimits(
    max_speed_mps=15.0,
    max_accel_mps2=15.0,
    max_climb_mps=8.0,
    max_descent_mps=6.0,
    land_speed_mps=4.0,
    position_gain_per_s=3.0,
)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def lawnmower(
    width_m: float = 30.0,
    rows: int = 4,
    spacing_m: float = 6.0,
    speed_mps: float = 10.0,
    altitude_m: float = 5.0,
    dt_s: float = 0.1,
    start_ne: tuple[float, float] = (0.0, 0.0),
) -> list:
    """A synthetic boustrophedon plan (Sample list) at constant speed."""
    from uavchaos.planning.types import Sample

    pts: list[tuple[float, float]] = []
    n0, e0 = start_ne
    for r in range(rows):
        a, b = (0.0, width_m) if r % 2 == 0 else (width_m, 0.0)
        pts.append((n0 + r * spacing_m, e0 + a))
        pts.append((n0 + r * spacing_m, e0 + b))
    out = []
    t = 0.0
    for (na, ea), (nb, eb) in zip(pts, pts[1:], strict=False):
        seg = ((nb - na) ** 2 + (eb - ea) ** 2) ** 0.5
        steps = max(1, int(seg / (speed_mps * dt_s)))
        for k in range(steps):
            w = k / steps
            out.append(Sample(t, na + w * (nb - na), ea + w * (eb - ea), -altitude_m))
            t += seg / steps / speed_mps
    out.append(Sample(t, pts[-1][0], pts[-1][1], -altitude_m))
    return out


async def connected(flavour: str = "px4", **kwargs):  # -> (MockAutopilot, Drone)
    """A Drone listening on a fresh port, then a mock sending to it (no heartbeat is lost,
    so no wait for the next one), connected."""
    from uavchaos.mavlink import Drone

    signing_key = kwargs.pop("drone_signing_key", None)
    drone = Drone("udpin://127.0.0.1:0", signing_key=signing_key)
    await drone.open()
    port = drone.transport.local_port  # type: ignore[attr-defined]
    ap, _ = start_mock(flavour, port=port, **kwargs)
    try:
        await drone.wait_heartbeat(5.0)
    except BaseException:
        ap.close()
        await drone.close()
        raise
    return ap, drone


def start_mock(flavour: str = "px4", port: int | None = None, **kwargs):
    """A started mock sending to ``port`` (default: a fresh one) and the ``udpin://``
    string to listen there."""
    from sitl_mock import MockAutopilot, MockConfig

    port = port or free_udp_port()
    params = kwargs.pop("params", {})
    if flavour == "px4":
        params = {"COM_DISARM_LAND": 0.3, "MPC_LAND_SPEED": 4.0, **params}
    else:
        params = {"LAND_SPEED": 400.0, **params}
    kwargs.setdefault("limits", FAST)
    # The position-only plans of the older tests fly at 10 m/s on the kinematic follower;
    # plans with velocity/acceleration feed-forward ask for dynamics="cascade" (PX4-like).
    kwargs.setdefault("dynamics", "kinematic")
    kwargs.setdefault("status_hz", 4.0)  # faster status streams: shorter tests
    ap = MockAutopilot(
        MockConfig(flavour=flavour, remote=("127.0.0.1", port), params=params, **kwargs)
    ).start()
    return ap, f"udpin://127.0.0.1:{port}"


def min_dist_to_track(points, track) -> list[float]:
    """For each (n, e) point, the distance to the nearest (t, n, e, d) track point."""
    import numpy as np

    tr = np.array([(n, e) for _, n, e, _ in track])
    out = []
    for n, e in points:
        out.append(float(np.min(np.hypot(tr[:, 0] - n, tr[:, 1] - e))))
    return out


class ConcurrentScenarios:
    """Runs independent closed-loop scenarios (each with its own mock and Drone) at the
    same time on one background event loop; tests then assert on their results.

    The flights are real-time and mostly idle, so running them side by side keeps the
    test files short in wall time without scaling the vehicle's clock.
    """

    def __init__(self, scenarios, overall_timeout_s: float = 150.0) -> None:  # noqa: ANN001
        import asyncio
        import concurrent.futures
        import threading

        self._futures = {name: concurrent.futures.Future() for name in scenarios}

        async def main() -> None:
            async def one(name: str, fn) -> None:  # noqa: ANN001
                try:
                    self._futures[name].set_result(await fn())
                except BaseException as exc:  # noqa: BLE001 - handed to the test
                    self._futures[name].set_exception(exc)

            await asyncio.wait_for(
                asyncio.gather(*(one(n, f) for n, f in scenarios.items())), overall_timeout_s
            )

        def run() -> None:
            try:
                asyncio.run(main())
            except BaseException as exc:  # noqa: BLE001
                for fut in self._futures.values():
                    if not fut.done():
                        fut.set_exception(exc)

        self._thread = threading.Thread(target=run, name="scenarios", daemon=True)
        self._thread.start()

    def result(self, name: str, timeout_s: float = 120.0):  # noqa: ANN201
        return self._futures[name].result(timeout_s)


def straight_dynamic(
    speed_mps: float = 8.0,
    accel_mps2: float = 1.2,
    cruise_s: float = 2.0,
    brake_mps2: float = 3.0,
    start_ne: tuple[float, float] = (2.0, 0.0),
    altitude_m: float = 4.0,
    dt_s: float = 0.1,
) -> list:
    """A hand-made plan with dynamics (Sample vn/ve/an/ae): north from ``start_ne``,
    speeding up at ``accel_mps2`` to ``speed_mps``, cruising ``cruise_s``, braking at
    ``brake_mps2`` to a stop; piecewise-constant acceleration integrated exactly."""
    from uavchaos.planning.types import Sample

    def steps(duration_s: float) -> int:
        return max(1, round(duration_s / dt_s))

    n1, n3 = steps(speed_mps / accel_mps2), steps(speed_mps / brake_mps2)
    phases = [
        (n1, speed_mps / (n1 * dt_s)),
        (steps(cruise_s), 0.0),
        (n3, -speed_mps / (n3 * dt_s)),
    ]
    out = []
    t, n, v = 0.0, float(start_ne[0]), 0.0
    k = 0
    for count, a in phases:
        for _ in range(count):
            out.append(Sample(t, n, start_ne[1], -altitude_m, v, 0.0, a, 0.0))
            n += v * dt_s + 0.5 * a * dt_s * dt_s
            v += a * dt_s
            k += 1
            t = k * dt_s
    out.append(Sample(t, n, start_ne[1], -altitude_m, 0.0, 0.0, 0.0, 0.0))
    return out
