"""Plans with dynamics: interpolation, feed-forward setpoints, limits from parameters and
the predictive fence, closed loop on the mock's PX4 cascade.

The fence scenario: a hand-made plan flies north at 8 m/s straight at the area's edge and
brakes late, at 3 m/s^2, as if the vehicle could; the mock airframe can do 1.5 m/s^2 and
reports MPC_ACC_HOR = 1.5. The limits read from the autopilot make the fence predict with
1.5 m/s^2; it must brake the vehicle before the edge.
"""

from __future__ import annotations

import asyncio
import math
import struct
from typing import Any

import pytest
from shapely.geometry import box

from sitl_mock import VehicleLimits
from tests._mavlink_helpers import ConcurrentScenarios, connected, straight_dynamic
from uavchaos.mavlink import (
    Fence,
    FlightConfig,
    OffboardFlight,
    ParamTimeoutError,
    PlanCursor,
    flown_limits,
)
from uavchaos.mavlink.vehicle import (
    POSITION_VELOCITY_ACCEL_MASK,
    VELOCITY_ONLY_MASK,
    decode_param_value,
)
from uavchaos.planning.types import Sample

FAST_CFG = {"prestream_s": 0.3, "wait_landed": False}
WEAK = VehicleLimits(
    max_speed_mps=15.0,
    max_accel_mps2=1.5,
    max_climb_mps=8.0,
    max_descent_mps=6.0,
    land_speed_mps=4.0,
)
WALL_PLAN = straight_dynamic(speed_mps=8.0, accel_mps2=1.2, cruise_s=2.0, brake_mps2=3.0)
WALL_N = WALL_PLAN[-1].north_m + 0.5  # the plan stops 0.5 m short of the edge
WALL_AREA = box(-10.0, -5.0, 10.0, WALL_N)  # x = east_m, y = north_m


# ---------------------------------------------------------------------- PlanCursor
def test_cursor_with_dynamics_is_exact_at_samples_and_per_interval() -> None:
    plan = straight_dynamic(speed_mps=4.0, accel_mps2=2.0, cruise_s=0.5, brake_mps2=2.0)
    cur = PlanCursor(plan)
    assert cur.first_t_s() == 0.0
    for s in plan[:-1]:
        st = cur.state(s.t_s)
        assert st.position[:2] == pytest.approx((s.north_m, s.east_m), abs=1e-9)
        assert st.velocity[:2] == pytest.approx((s.vn_mps, s.ve_mps), abs=1e-9)
        assert st.acceleration is not None
        assert st.acceleration[:2] == pytest.approx((s.an_mps2, s.ae_mps2))
    # inside interval i: v = V_i + A_i tau, a = A_i, and the position of the constant
    # acceleration trajectory (the Hermite reduces to it on a consistent interval)
    for a, b in zip(plan, plan[1:], strict=False):
        for frac in (0.25, 0.5, 0.9):
            tau = frac * (b.t_s - a.t_s)
            st = cur.state(a.t_s + tau)
            assert st.velocity[0] == pytest.approx(a.vn_mps + a.an_mps2 * tau)
            assert st.acceleration[0] == pytest.approx(a.an_mps2)
            assert st.position[0] == pytest.approx(
                a.north_m + a.vn_mps * tau + 0.5 * a.an_mps2 * tau * tau, abs=1e-9
            )
    end = cur.state(plan[-1].t_s + 5.0)
    assert end.velocity == (0.0, 0.0, 0.0) and end.acceleration == (0.0, 0.0, 0.0)


def test_cursor_hermite_is_c1_for_inconsistent_samples() -> None:
    # samples whose velocities do not match the positions: still through the samples,
    # and the position's slope at each end of an interval is the sample velocity
    plan = [
        Sample(0.0, 0.0, 0.0, -5.0, 1.0, 0.0, 0.5, 0.0),
        Sample(1.0, 2.0, 0.0, -5.0, 3.0, 1.0, -1.0, 0.0),
        Sample(2.0, 4.0, 1.0, -5.0, 0.0, 0.0, 0.0, 0.0),
    ]
    cur = PlanCursor(plan)
    h = 1e-6
    for s in plan:
        assert cur.state(s.t_s).position[:2] == pytest.approx((s.north_m, s.east_m))
    for s in plan[1:2]:
        left = (cur.state(s.t_s).position[0] - cur.state(s.t_s - h).position[0]) / h
        right = (cur.state(s.t_s + h).position[0] - cur.state(s.t_s).position[0]) / h
        assert left == pytest.approx(s.vn_mps, rel=1e-3) and right == pytest.approx(
            s.vn_mps, rel=1e-3
        )


def test_cursor_unicycle_stays_linear_and_mixed_columns_are_refused() -> None:
    from uavchaos.errors import InvalidInputError

    cur = PlanCursor([Sample(0.0, 0.0, 0.0, -1.0), Sample(2.0, 4.0, 2.0, -1.0)])
    st = cur.state(0.5)
    assert st.position == pytest.approx((1.0, 0.5, -1.0))
    assert st.velocity == pytest.approx((2.0, 1.0, 0.0)) and st.acceleration is None
    mixed = PlanCursor(
        [Sample(0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0), Sample(1.0, 1.0, 0.0, -1.0)]
    )
    with pytest.raises(InvalidInputError, match="samples"):
        mixed.state(0.5)


# ---------------------------------------------------------------------- parameters
def test_param_value_decoding() -> None:
    as_float = struct.unpack("<f", struct.pack("<i", 5))[0]  # PX4 byte-wise INT32 5
    assert decode_param_value(as_float, 6, bytewise=True) == 5.0
    assert decode_param_value(5.0, 6, bytewise=False) == 5.0  # ArduPilot C cast
    assert decode_param_value(2.5, 9, bytewise=True) == 2.5  # REAL32 is the float


@pytest.mark.timeout(60)
@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
async def test_get_param_and_limits_from_the_mock(flavour: str) -> None:
    params = {"MPC_ACC_HOR": 1.5} if flavour == "px4" else {"WPNAV_ACCEL": 150.0}
    ap, drone = await connected(flavour, params=params)
    try:
        if flavour == "px4":
            assert await drone.get_param("MPC_ACC_HOR") == pytest.approx(1.5)
        with pytest.raises(ParamTimeoutError, match="NO_SUCH_PARAM"):
            await drone.get_param("NO_SUCH_PARAM", timeout_s=0.3)
        limits = await drone.read_limits()
    finally:
        await drone.close()
        ap.close()
    assert limits.max_accel_mps2 == pytest.approx(1.5)
    if flavour == "px4":
        assert limits.max_speed_mps == pytest.approx(15.0)  # MPC_XY_VEL_MAX from limits
        assert limits.max_jerk_mps3 == pytest.approx(4.0)
    else:  # cm/s and cm/s^2 converted
        assert limits.max_speed_mps == pytest.approx(ap.params["WPNAV_SPEED"] / 100.0)
        assert limits.max_jerk_mps3 == pytest.approx(ap.params["PSC_JERK_XY"])
    flown = flown_limits(3.0, 4.0, 8.0, limits)
    assert flown.max_accel_mps2 == pytest.approx(1.5)  # the stricter one
    assert flown.requested["max_accel_mps2"] == 3.0 and flown.autopilot is not None


# ---------------------------------------------------------------------- closed loop
async def fly_at_the_wall() -> tuple[Any, Any, OffboardFlight, Any]:
    ap, drone = await connected("px4", limits=WEAK, dynamics="cascade", params={"MPC_ACC_HOR": 1.5})
    try:
        limits = await drone.read_limits()
        flown = flown_limits(3.0, 4.0, None, limits)
        cfg = FlightConfig(
            **FAST_CFG,
            fence=Fence(WALL_AREA, (), margin_m=0.25),
            fence_action="hold",
            max_accel_mps2=flown.max_accel_mps2,
            max_jerk_mps3=flown.max_jerk_mps3,
        )
        flight = OffboardFlight(drone, WALL_PLAN, cfg)
        try:
            result: Any = await asyncio.wait_for(flight.run(), 60)
        except Exception as exc:  # noqa: BLE001 - handed to the test
            result = exc
        await asyncio.sleep(0.5)  # the hold settles; later setpoints would arrive now
    finally:
        await drone.close()
        ap.close()
    return ap, result, flight, flown


@pytest.fixture(scope="module")
def scenarios() -> ConcurrentScenarios:
    return ConcurrentScenarios({"wall": fly_at_the_wall})


@pytest.mark.timeout(120)
def test_predictive_fence_brakes_before_the_edge(scenarios) -> None:
    ap, result, flight, flown = scenarios.result("wall")
    events = [(e.kind, e.detail) for e in flight.report.events if e.kind != "statustext"]
    assert not isinstance(result, Exception), f"{result!r}; events {events}"
    report = result
    assert flown.max_accel_mps2 == pytest.approx(1.5)
    assert report.outcome == "fence_breach_predicted", events
    assert report.predictive_fence and report.feedforward == "velocity+acceleration"
    kinds = [e.kind for e in report.fence_events]
    assert kinds[0] == "predicted"
    first = report.fence_events[0]
    assert first.speed_mps is not None and first.speed_mps > 6.0
    assert first.stop_north_m is not None and first.stop_north_m > WALL_N - 0.25
    assert "fence_braked" in report.kinds() and "fence_hold" in report.kinds()
    assert ap.mode == "AUTO.LOITER"
    # the plan was cut: its planned stop point was never reached
    assert report.reached_t_s < WALL_PLAN[-1].t_s - 2.0
    # never outside the area: reported positions and the mock's ground truth
    assert report.max_excursion_m == 0.0 and "breach" not in kinds
    assert all(n < WALL_N for _, n, _, _ in report.reported)
    assert max(n for _, n, _, _ in ap.track) < WALL_N
    # setpoints: position + velocity + acceleration while flying the plan (type mask
    # 0x0C00), then velocity-only zero (0x0DC7) once the fence tripped
    sps = ap.received_of("SET_POSITION_TARGET_LOCAL_NED")
    masks = [r.msg.type_mask for r in sps]
    assert POSITION_VELOCITY_ACCEL_MASK in masks and VELOCITY_ONLY_MASK in masks
    first_brake = masks.index(VELOCITY_ONLY_MASK)
    assert POSITION_VELOCITY_ACCEL_MASK not in masks[first_brake:]
    ff = [r.msg for r in sps if r.msg.type_mask == POSITION_VELOCITY_ACCEL_MASK]
    # the speed-up phase of the plan (1.2 m/s^2 north) is in the acceleration field
    speeding = [m for m in ff if 2.0 < m.vx < 6.0]
    assert speeding and all(m.afx == pytest.approx(1.2, abs=0.05) for m in speeding)
    assert max(m.vx for m in ff) == pytest.approx(8.0, abs=0.1)
    brakes = [r.msg for r in sps[first_brake:]]
    assert all(math.hypot(m.vx, m.vy) == 0.0 for m in brakes)
