"""Point-mass multicopter models (local NED metres): a PX4/ArduPilot-style position/velocity
cascade (the default) and the older kinematic follower.

See docs/mock.md for the equations, the parameters and what is not modelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

GRAVITY_MPS2 = 9.80665

Dynamics = Literal["cascade", "kinematic"]
DYNAMICS: tuple[str, ...] = ("cascade", "kinematic")

Vec3 = tuple[float, float, float]


@dataclass
class VehicleLimits:
    """Physical limits of the simulated airframe (not the autopilot's reported parameters).

    ``max_accel_mps2`` is what the airframe can do horizontally (cascade) or the 3-D norm of
    the commanded acceleration (kinematic); the autopilot's MPC_ACC_HOR / WPNAV_ACCEL are
    separate, reported parameters. The default 5 m/s^2 is PX4's MPC_ACC_HOR_MAX default.
    """

    max_speed_mps: float = 12.0  # horizontal; the default of MPC_XY_VEL_MAX / WPNAV_SPEED
    max_accel_mps2: float = 5.0  # airframe horizontal acceleration limit
    max_climb_mps: float = 4.0
    max_descent_mps: float = 3.0
    land_speed_mps: float = 1.5
    position_gain_per_s: float = 2.0  # kinematic model only: position error -> velocity
    max_vert_accel_mps2: float = 4.0  # cascade only (PX4 MPC_ACC_UP_MAX default 4)


@dataclass
class CascadeGains:
    """Gains and limits of the position/velocity cascade, read from the autopilot's
    parameter table each physics tick (so PARAM_SET changes the behaviour)."""

    pos_xy_p_per_s: float = 0.95  # PX4 MPC_XY_P / ArduPilot PSC_POSXY_P
    vel_xy_p_per_s: float = 1.8  # PX4 MPC_XY_VEL_P_ACC / ArduPilot PSC_VELXY_P
    xy_speed_max_mps: float = 12.0  # PX4 MPC_XY_VEL_MAX / ArduPilot WPNAV_SPEED
    tilt_max_deg: float = 45.0  # PX4 MPC_TILTMAX_AIR / ArduPilot ANGLE_MAX
    # None: linear P position loop (PX4 offboard). A value: square-root controller with
    # this deceleration (ArduPilot AC_PosControl; PX4 AUTO modes, standing in for the
    # trajectory generator)
    pos_shaping_accel_mps2: float | None = None
    pos_z_p_per_s: float = 1.0  # PX4 MPC_Z_P / ArduPilot PSC_POSZ_P
    vel_z_p_per_s: float = 4.0  # PX4 MPC_Z_VEL_P_ACC / ArduPilot PSC_VELZ_P

    @staticmethod
    def px4() -> CascadeGains:
        return CascadeGains()

    @staticmethod
    def ardupilot() -> CascadeGains:
        return CascadeGains(1.0, 2.0, 10.0, 30.0, 2.5, 1.0, 5.0)


def sqrt_controller(error: float, p: float, accel_max: float | None, dt_s: float) -> float:
    """ArduPilot's ``sqrt_controller`` (AP_Math/control.cpp): linear ``p * error`` near the
    target, ``sqrt(2 a (|e| - a / (2 p^2)))`` further away, so the velocity demand can be
    braked away at ``accel_max``; never more than ``error / dt``."""
    if accel_max is None or accel_max <= 0.0:
        out = p * error
    elif p <= 0.0:
        out = math.copysign(math.sqrt(2.0 * accel_max * abs(error)), error)
    else:
        linear_m = accel_max / (p * p)
        if abs(error) > linear_m:
            out = math.copysign(math.sqrt(2.0 * accel_max * (abs(error) - linear_m / 2.0)), error)
        else:
            out = p * error
    if dt_s > 0.0 and abs(out) > abs(error) / dt_s:
        out = error / dt_s
    return out


class _PointMass:
    """State shared by the models. ``down_m`` is clamped at the ground (home altitude)."""

    def __init__(self, limits: VehicleLimits, north_m: float = 0.0, east_m: float = 0.0) -> None:
        self.limits = limits
        self.north_m = north_m
        self.east_m = east_m
        self.down_m = 0.0
        self.vn_mps = 0.0
        self.ve_mps = 0.0
        self.vd_mps = 0.0
        self.an_mps2 = 0.0
        self.ae_mps2 = 0.0
        self.ad_mps2 = 0.0
        self.yaw_rad = 0.0
        self.yaw_rate_rps = 0.0

    @property
    def on_ground(self) -> bool:
        return self.down_m >= -0.05

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.vn_mps, self.ve_mps)

    def position(self) -> Vec3:
        return self.north_m, self.east_m, self.down_m

    def velocity(self) -> Vec3:
        return self.vn_mps, self.ve_mps, self.vd_mps

    def stop(self) -> None:
        self.vn_mps = self.ve_mps = self.vd_mps = 0.0
        self.an_mps2 = self.ae_mps2 = self.ad_mps2 = 0.0

    def _ground_and_yaw(self, dt_s: float) -> None:
        if self.down_m > 0.0:
            self.down_m = 0.0
            self.vd_mps = min(self.vd_mps, 0.0)
        if self.speed_mps > 0.5:
            new_yaw = math.atan2(self.ve_mps, self.vn_mps)
            diff = (new_yaw - self.yaw_rad + math.pi) % (2 * math.pi) - math.pi
            self.yaw_rate_rps = diff / dt_s if dt_s > 0 else 0.0
            self.yaw_rad = new_yaw
        else:
            self.yaw_rate_rps = 0.0

    def attitude(self) -> Vec3:
        """(roll, pitch, yaw) in radians implied by the horizontal acceleration."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        a_fwd = c * self.an_mps2 + s * self.ae_mps2
        a_right = -s * self.an_mps2 + c * self.ae_mps2
        pitch = -math.atan2(a_fwd, GRAVITY_MPS2)
        roll = math.atan2(a_right, GRAVITY_MPS2)
        return roll, pitch, self.yaw_rad


class VehicleModel(_PointMass):
    """The kinematic follower (``dynamics="kinematic"``): tracks a position target with a
    P gain (``limits.position_gain_per_s``) plus velocity feed-forward, with the velocity
    change limited by ``limits.max_accel_mps2`` (3-D norm). Acceleration feed-forward and
    the cascade gains are ignored."""

    kind = "kinematic"

    def step(
        self,
        dt_s: float,
        target: Vec3 | None,
        velocity_ff: Vec3 | None = None,
        speed_limit_mps: float | None = None,
        descent_limit_mps: float | None = None,
        accel_ff: Vec3 | None = None,
    ) -> None:
        """Advance ``dt_s`` seconds towards ``target`` (``None``: hold velocity command/zero)."""
        del accel_ff  # not modelled by the kinematic follower
        lim = self.limits
        k = lim.position_gain_per_s
        ffn, ffe, ffd = velocity_ff if velocity_ff is not None else (0.0, 0.0, 0.0)
        if target is not None:
            en = target[0] - self.north_m
            ee = target[1] - self.east_m
            ed = target[2] - self.down_m
            err = math.sqrt(en * en + ee * ee + ed * ed)
            gain = k
            if err > 1e-9:
                # never ask for more speed than can be braked away within the error
                v_brake = math.sqrt(1.6 * lim.max_accel_mps2 * err)
                gain = min(k, v_brake / err)
            dn = ffn + gain * en
            de = ffe + gain * ee
            dd = ffd + gain * ed
        else:
            dn, de, dd = ffn, ffe, ffd
        vmax = min(lim.max_speed_mps, speed_limit_mps or lim.max_speed_mps)
        h = math.hypot(dn, de)
        if h > vmax:
            dn, de = dn * vmax / h, de * vmax / h
        dmax = min(lim.max_descent_mps, descent_limit_mps or lim.max_descent_mps)
        dd = max(-lim.max_climb_mps, min(dmax, dd))
        # acceleration limit on the velocity change
        cn, ce, cd = dn - self.vn_mps, de - self.ve_mps, dd - self.vd_mps
        c = math.sqrt(cn * cn + ce * ce + cd * cd)
        amax_dt = lim.max_accel_mps2 * dt_s
        if c > amax_dt > 0.0:
            cn, ce, cd = cn * amax_dt / c, ce * amax_dt / c, cd * amax_dt / c
        self.an_mps2 = cn / dt_s if dt_s > 0 else 0.0
        self.ae_mps2 = ce / dt_s if dt_s > 0 else 0.0
        self.ad_mps2 = cd / dt_s if dt_s > 0 else 0.0
        self.vn_mps += cn
        self.ve_mps += ce
        self.vd_mps += cd
        self.north_m += self.vn_mps * dt_s
        self.east_m += self.ve_mps * dt_s
        self.down_m += self.vd_mps * dt_s
        self._ground_and_yaw(dt_s)


KinematicModel = VehicleModel


class CascadeModel(_PointMass):
    """A multicopter under a PX4 / ArduPilot position-velocity cascade (``"cascade"``).

    Horizontal::

        v_sp = v_ff + P_pos(e_pos)                |v_sp| <= min(speed max, speed_limit)
        a_sp = a_ff + K_vel (v_sp - v)            |a_sp| <= min(airframe, g tan(tilt max))
        v <- v + a_sp dt;  p <- p + v dt          (semi-implicit Euler)

    ``P_pos`` is ``K_pos * e`` or, with ``gains.pos_shaping_accel_mps2``, the square-root
    controller. Vertical is the same with ``pos_z_p`` / ``vel_z_p``, the velocity demand
    clamped to the climb/descent limits and the acceleration to
    ``limits.max_vert_accel_mps2``. No jerk limit, no attitude dynamics, no wind.
    """

    kind = "cascade"

    def __init__(
        self,
        limits: VehicleLimits,
        gains: CascadeGains | None = None,
        north_m: float = 0.0,
        east_m: float = 0.0,
    ) -> None:
        super().__init__(limits, north_m, east_m)
        self.gains = gains or CascadeGains()
        # last velocity set-point (for tests / introspection)
        self.vsp: Vec3 = (0.0, 0.0, 0.0)

    @property
    def accel_limit_mps2(self) -> float:
        """min(airframe limit, g tan(tilt max)): the largest horizontal acceleration."""
        tilt = math.radians(min(max(self.gains.tilt_max_deg, 0.0), 89.0))
        return min(self.limits.max_accel_mps2, GRAVITY_MPS2 * math.tan(tilt))

    def step(
        self,
        dt_s: float,
        target: Vec3 | None,
        velocity_ff: Vec3 | None = None,
        speed_limit_mps: float | None = None,
        descent_limit_mps: float | None = None,
        accel_ff: Vec3 | None = None,
    ) -> None:
        """Advance ``dt_s`` seconds. ``target`` ``None``: velocity control on ``velocity_ff``
        (zero when that is ``None`` too)."""
        g = self.gains
        lim = self.limits
        vfn, vfe, vfd = velocity_ff if velocity_ff is not None else (0.0, 0.0, 0.0)
        afn, afe, afd = accel_ff if accel_ff is not None else (0.0, 0.0, 0.0)
        # position loop -> velocity set-point
        vn_sp, ve_sp, vd_sp = vfn, vfe, vfd
        if target is not None:
            en = target[0] - self.north_m
            ee = target[1] - self.east_m
            e_h = math.hypot(en, ee)
            if e_h > 1e-12:
                c = sqrt_controller(e_h, g.pos_xy_p_per_s, g.pos_shaping_accel_mps2, dt_s) / e_h
                vn_sp += c * en
                ve_sp += c * ee
            vd_sp += g.pos_z_p_per_s * (target[2] - self.down_m)
        vmax = g.xy_speed_max_mps
        if speed_limit_mps:
            vmax = min(vmax, speed_limit_mps)
        vmax = max(vmax, 0.0)
        h = math.hypot(vn_sp, ve_sp)
        if h > vmax:
            vn_sp, ve_sp = vn_sp * vmax / h, ve_sp * vmax / h
        dmax = lim.max_descent_mps
        if descent_limit_mps:
            dmax = min(dmax, descent_limit_mps)
        vd_sp = max(-lim.max_climb_mps, min(dmax, vd_sp))
        self.vsp = (vn_sp, ve_sp, vd_sp)
        # velocity loop -> acceleration set-point
        an = afn + g.vel_xy_p_per_s * (vn_sp - self.vn_mps)
        ae = afe + g.vel_xy_p_per_s * (ve_sp - self.ve_mps)
        ad = afd + g.vel_z_p_per_s * (vd_sp - self.vd_mps)
        amax = self.accel_limit_mps2
        a_h = math.hypot(an, ae)
        if a_h > amax:
            an, ae = an * amax / a_h, ae * amax / a_h
        az = lim.max_vert_accel_mps2
        ad = max(-az, min(az, ad))
        # semi-implicit Euler: velocity first, then position with the new velocity
        self.an_mps2, self.ae_mps2, self.ad_mps2 = an, ae, ad
        self.vn_mps += an * dt_s
        self.ve_mps += ae * dt_s
        self.vd_mps += ad * dt_s
        self.north_m += self.vn_mps * dt_s
        self.east_m += self.ve_mps * dt_s
        self.down_m += self.vd_mps * dt_s
        self._ground_and_yaw(dt_s)


def make_model(
    dynamics: str, limits: VehicleLimits, gains: CascadeGains | None = None
) -> VehicleModel | CascadeModel:
    """The vehicle model for ``dynamics`` (``"cascade"`` or ``"kinematic"``)."""
    if dynamics == "cascade":
        return CascadeModel(limits, gains)
    if dynamics == "kinematic":
        return VehicleModel(limits)
    raise ValueError(f"dynamics must be one of {DYNAMICS}, got {dynamics!r}")
