"""Mission-upload mode: decimate a plan to waypoints, upload them, fly them in AUTO.

Upload follows the MAVLink mission protocol (client side): MISSION_COUNT, then answer each
MISSION_REQUEST_INT (or legacy MISSION_REQUEST) with MISSION_ITEM_INT, until MISSION_ACK.
A lost packet is covered by re-sending MISSION_COUNT / the last item on a timeout.
Waypoints use MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (lat/lon 1e7, altitude above home) and
need the plan's origin. ArduPilot keeps item 0 for home, so a placeholder goes there.
Every waypoint passes the geofence check; waypoints outside are dropped and counted.

With a :class:`~uavchaos.mavlink.fence.Fence` (``MissionConfig.fence``) the decimation
respects the fence and the flown limits (:func:`fence_waypoints`): every leg between kept
waypoints lies in the fence shrunk by its margin; every corner's cut (the triangle of the
waypoint and the points one acceptance radius along each leg, where the autopilot's own
turn - PX4's arc tangent to both legs, ArduPilot's S-curve, the mock's switch to the next
target - stays) lies there too; each leg is flown at the plan's own top speed on it
(DO_CHANGE_SPEED when it changes), and is split until the straight stop at that speed
(:func:`~uavchaos.planning.dynamics.stopping_distance_m` with the flown limits) from the
point where the autopilot switches to the next leg stays inside, so a vehicle that does
not slow down for the corner at all still stops inside.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from pymavlink.dialects.v20 import common as mavlink
from shapely.geometry import LineString, MultiPoint

from uavchaos.errors import InvalidInputError
from uavchaos.mavlink.errors import (
    CommandError,
    MissionUploadError,
    ModeChangedError,
    ParamTimeoutError,
    VehicleStateError,
)
from uavchaos.mavlink.fence import Fence
from uavchaos.mavlink.geo import GeoOrigin, ned_to_geodetic
from uavchaos.mavlink.profiles import AutopilotProfile, Flavour, profile_of
from uavchaos.mavlink.streamer import FlightEvent, SampleLike
from uavchaos.mavlink.vehicle import Drone
from uavchaos.planning.dynamics import stopping_distance_m

M = mavlink


def decimate(points: Sequence[tuple[float, float, float]], tolerance_m: float) -> list[int]:
    """Indices kept by Ramer-Douglas-Peucker (3-D, iterative): the path through the kept
    points stays within ``tolerance_m`` of every dropped point."""
    n = len(points)
    if n <= 2:
        return list(range(n))
    keep = [False] * n
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        pa, pb = points[a], points[b]
        ab = [pb[k] - pa[k] for k in range(3)]
        ab2 = sum(c * c for c in ab)
        worst, worst_i = -1.0, -1
        for i in range(a + 1, b):
            p = points[i]
            ap = [p[k] - pa[k] for k in range(3)]
            if ab2 == 0:
                d = math.sqrt(sum(c * c for c in ap))
            else:
                w = max(0.0, min(1.0, sum(ap[k] * ab[k] for k in range(3)) / ab2))
                d = math.sqrt(sum((ap[k] - w * ab[k]) ** 2 for k in range(3)))
            if d > worst:
                worst, worst_i = d, i
        if worst > tolerance_m and worst_i > 0:
            keep[worst_i] = True
            stack.append((a, worst_i))
            stack.append((worst_i, b))
    return [i for i in range(n) if keep[i]]


Vec2 = tuple[float, float]


def _sub(a: Vec2, b: Vec2) -> Vec2:
    return a[0] - b[0], a[1] - b[1]


def _along(p: Vec2, u: Vec2, s_m: float) -> Vec2:
    return p[0] + s_m * u[0], p[1] + s_m * u[1]


def _unit(a: Vec2, b: Vec2) -> tuple[Vec2, float]:
    """Unit vector from a to b and the distance (east, north)."""
    d = math.dist(a, b)
    if d < 1e-9:
        return (0.0, 0.0), 0.0
    dx, dy = _sub(b, a)
    return (dx / d, dy / d), d


@dataclass
class FenceWaypoints:
    """The fence-aware decimation of a plan (:func:`fence_waypoints`)."""

    indices: list[int]  # kept plan samples
    leg_speeds_mps: list[float]  # speed of the leg into each kept point (first: its approach)
    acceptance_m: list[float]  # NAV_WAYPOINT param2 of each kept point
    unsafe: list[str]  # what could not be made to fit (empty: every check holds)


def fence_waypoints(
    points_ne: Sequence[Vec2],
    speeds_mps: Sequence[float],
    fence: Fence,
    *,
    tolerance_m: float = 1.0,
    acceptance_m: float = 1.0,
    autopilot_acceptance_m: float | None = None,
    max_accel_mps2: float = 3.0,
    max_jerk_mps3: float | None = 4.0,
    max_speed_mps: float | None = None,
    approach_from_ne: Vec2 | None = None,
) -> FenceWaypoints:
    """Decimate a plan into waypoints an autopilot can fly between inside ``fence``.

    Start from Ramer-Douglas-Peucker at ``tolerance_m``; then split legs (insert the plan
    sample half-way between their ends; a leg between consecutive samples is not split)
    until, for every leg ``a -> b`` flown at ``v`` = the plan's top speed on it (capped
    by ``max_speed_mps``):

    - the chord ``a b`` lies in the fence shrunk by its margin;
    - the straight stop from the switch point (``b`` minus the acceptance radius along
      the leg), ``stopping_distance_m(v, max_accel, max_jerk)`` long, lies there (the
      autopilot might not slow down for the corner);
    - the corner cut at ``b`` (the hull of ``b`` and the points one acceptance radius
      back along the leg and on along the next) lies there.

    The acceptance radius of a waypoint is ``acceptance_m`` capped at half of each
    adjacent leg; ``autopilot_acceptance_m`` (the autopilot's NAV_ACC_RAD / WPNAV_RADIUS,
    if it uses its own) is checked too: the larger radius for the corner cut, the smaller
    for the stop. A leg of consecutive samples whose stop does not fit gets the largest
    speed that does (bisection); what cannot be fitted at all is listed in ``unsafe``.
    Points are (north_m, east_m)."""
    n = len(points_ne)
    if n == 0:
        return FenceWaypoints([], [], [], [])
    pts: list[Vec2] = [(float(e), float(nn)) for nn, e in points_ne]  # shapely x = east
    if n == 1:
        return FenceWaypoints([0], [0.0], [acceptance_m], [])
    a_mps2, j_mps3 = float(max_accel_mps2), max_jerk_mps3
    start_strip = not fence.inside_margin(pts[0][1], pts[0][0])

    def covers(geom: Any, first_leg: bool = False) -> bool:
        # a plan may start in the margin strip (on the area's edge): its first leg only
        # has to stay inside the fence itself
        return fence.covers(geom) or (
            first_leg and start_strip and fence.covers(geom, shrunk=False)
        )

    keep = decimate([(p[1], p[0], 0.0) for p in pts], tolerance_m)

    def top_speed(i: int, j: int) -> float:
        v = max(speeds_mps[i : j + 1])
        return min(v, max_speed_mps) if max_speed_mps is not None else v

    def radius(k: int) -> float:
        r = acceptance_m
        if k > 0:
            r = min(r, 0.5 * math.dist(pts[keep[k - 1]], pts[keep[k]]))
        if k + 1 < len(keep):
            r = min(r, 0.5 * math.dist(pts[keep[k]], pts[keep[k + 1]]))
        return max(r, 0.05)

    def stop_fits(k: int, v: float) -> bool:
        a, b = keep[k - 1], keep[k]
        u, length = _unit(pts[a], pts[b])
        if length == 0.0 or v <= 0.0:
            return True
        r_ap = autopilot_acceptance_m
        r_lo = radius(k) if r_ap is None else min(radius(k), r_ap)
        switch = _along(pts[b], u, -min(r_lo, length))
        d = stopping_distance_m(v, a_mps2, j_mps3)
        return covers(LineString([switch, _along(switch, u, d)]), first_leg=k == 1)

    def corner_fits(k: int) -> bool:
        if k + 1 >= len(keep):
            return True
        a, b, c = keep[k - 1], keep[k], keep[k + 1]
        u_in, l_in = _unit(pts[a], pts[b])
        u_out, l_out = _unit(pts[b], pts[c])
        r_hi = (
            radius(k) if autopilot_acceptance_m is None else max(radius(k), autopilot_acceptance_m)
        )
        hull = MultiPoint(
            [
                _along(pts[b], u_in, -min(r_hi, l_in)),
                pts[b],
                _along(pts[b], u_out, min(r_hi, l_out)),
            ]
        ).convex_hull
        return covers(hull, first_leg=k == 1)

    unsafe: list[str] = []
    for _ in range(64):  # each pass at least halves some leg; 64 passes cover any plan
        split: set[int] = set()
        for k in range(1, len(keep)):
            a, b = keep[k - 1], keep[k]
            if b - a < 2:
                continue
            chord = LineString([pts[a], pts[b]])
            if not covers(chord, first_leg=k == 1) or not stop_fits(k, top_speed(a, b)):
                split.add(k)
            elif not corner_fits(k):
                split.add(k)
                if k + 1 < len(keep) and keep[k + 1] - b >= 2:
                    split.add(k + 1)
        for k in range(1, len(keep)):
            if not corner_fits(k) and keep[k] - keep[k - 1] < 2:
                if k + 1 < len(keep) and keep[k + 1] - keep[k] >= 2:
                    split.add(k + 1)
        if not split:
            break
        new = [keep[0]]
        for k in range(1, len(keep)):
            if k in split:
                new.append((keep[k - 1] + keep[k]) // 2)
            new.append(keep[k])
        keep = new
    speeds: list[float] = [0.0]
    radii = [radius(0)]
    for k in range(1, len(keep)):
        a, b = keep[k - 1], keep[k]
        v = top_speed(a, b)
        if not covers(LineString([pts[a], pts[b]]), first_leg=k == 1):
            unsafe.append(f"leg {k - 1}->{k} leaves the fence")
        if not stop_fits(k, v):
            lo, hi = 0.0, v
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if stop_fits(k, mid) else (lo, mid)
            if lo < 0.2:
                unsafe.append(f"leg {k - 1}->{k}: no stop fits")
            v = max(lo, 0.2)
        if not corner_fits(k):
            unsafe.append(f"corner {k} leaves the fence")
        speeds.append(v)
        radii.append(radius(k))
    # the approach to the first waypoint (from the takeoff point, when known)
    first = speeds[1] if len(speeds) > 1 else top_speed(0, 0)
    if approach_from_ne is not None:
        home = (float(approach_from_ne[1]), float(approach_from_ne[0]))
        u, length = _unit(home, pts[keep[0]])
        lo, hi = 0.0, max(first, 0.2)
        if length > 0.0:
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                seg = LineString(
                    [
                        pts[keep[0]],
                        _along(pts[keep[0]], u, stopping_distance_m(mid, a_mps2, j_mps3)),
                    ]
                )
                lo, hi = (mid, hi) if fence.covers(seg, shrunk=False) else (lo, mid)
            first = max(lo, 0.2)
    speeds[0] = first
    return FenceWaypoints(list(keep), speeds, radii, unsafe)


def _plan_speeds(
    t: Sequence[float], pts: Sequence[tuple[float, float, float]], vel: list[float | None]
) -> list[float]:
    """The plan's horizontal speed at each sample: its velocity when it carries one, else
    the speed of the interval on either side (the larger)."""
    seg = [
        math.dist(pts[i][:2], pts[i + 1][:2]) / (t[i + 1] - t[i]) if t[i + 1] > t[i] else 0.0
        for i in range(len(pts) - 1)
    ]
    out = []
    for i in range(len(pts)):
        v = vel[i]
        if v is None:
            v = max(seg[i - 1] if i > 0 else 0.0, seg[i] if i < len(seg) else 0.0)
        out.append(float(v))
    return out


@dataclass
class MissionItem:
    command: int
    frame: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = math.nan
    x: int = 0
    y: int = 0
    z: float = 0.0


@dataclass
class MissionConfig:
    origin: GeoOrigin
    tolerance_m: float = 1.0
    max_items: int = 500
    speed_mps: float | None = None  # None: the plan's mean speed (with a fence: its top speed)
    acceptance_m: float = 1.0  # NAV_WAYPOINT param2 (with a fence: at most half of each leg)
    # With a fence: fence-aware decimation, per-leg speeds and braking checks (see module
    # docstring); the flown limits; the autopilot's own acceptance radius when it uses
    # one instead of param2 (fly_mission reads NAV_ACC_RAD / WPNAV_RADIUS when None)
    fence: Fence | None = None
    max_accel_mps2: float = 3.0
    max_jerk_mps3: float | None = 4.0
    autopilot_acceptance_m: float | None = None
    end_action: Literal["land", "rtl", "none"] = "land"
    geofence: Callable[[float, float], bool] | None = None
    upload_timeout_s: float = 10.0
    item_timeout_s: float = 0.5
    flight_timeout_s: float = 3600.0
    command_retries: int = 3
    command_backoff_s: float = 0.5

    def __post_init__(self) -> None:
        if self.tolerance_m <= 0 or not math.isfinite(self.tolerance_m):
            raise InvalidInputError("tolerance_m", "must be a finite number > 0")
        if self.max_items < 3:
            raise InvalidInputError("max_items", "must be >= 3")
        if self.end_action not in ("land", "rtl", "none"):
            raise InvalidInputError("end_action", f"must be land, rtl or none: {self.end_action!r}")
        if not (math.isfinite(self.acceptance_m) and self.acceptance_m > 0):
            raise InvalidInputError("acceptance_m", "must be a finite number > 0")
        if not (math.isfinite(self.max_accel_mps2) and self.max_accel_mps2 > 0):
            raise InvalidInputError("max_accel_mps2", "must be a finite number > 0")


@dataclass
class MissionReport:
    outcome: str = "running"
    waypoints: list[tuple[float, float, float]] = field(default_factory=list)  # plan NED
    items_uploaded: int = 0
    waypoints_blocked: int = 0
    reached: list[int] = field(default_factory=list)  # MISSION_ITEM_REACHED seqs
    events: list[FlightEvent] = field(default_factory=list)
    # with a fence: the speed of the leg into each waypoint, each waypoint's acceptance
    # radius (param2), and the legs / corners / stops that could not be made to fit
    leg_speeds_mps: list[float] = field(default_factory=list)
    acceptance_m: list[float] = field(default_factory=list)
    unsafe: list[str] = field(default_factory=list)
    # LOCAL_POSITION_NED as reported (t monotonic, n, e, d) and, with a fence, the largest
    # excursion outside it once the mission started (takeoff climbs over home)
    reported: list[tuple[float, float, float, float]] = field(default_factory=list)
    max_excursion_m: float = 0.0


def build_mission(
    samples: Iterable[SampleLike], cfg: MissionConfig, flavour: Flavour | AutopilotProfile
) -> tuple[list[MissionItem], MissionReport]:
    """Mission items for a plan: [home placeholder (ArduPilot: the profile's
    ``mission_home_item``)], DO_CHANGE_SPEED,
    NAV_TAKEOFF, decimated NAV_WAYPOINTs (inside the geofence), LAND/RTL. With
    ``cfg.fence``: :func:`fence_waypoints` (a DO_CHANGE_SPEED before every waypoint
    whose leg speed differs from the one before, param2 its acceptance radius)."""
    rep = MissionReport()
    t: list[float] = []
    pts: list[tuple[float, float, float]] = []
    vel: list[float | None] = []
    for s in samples:
        t.append(float(s.t_s))
        pts.append((float(s.north_m), float(s.east_m), float(s.down_m)))
        vn, ve = getattr(s, "vn_mps", None), getattr(s, "ve_mps", None)
        vel.append(None if vn is None or ve is None else math.hypot(float(vn), float(ve)))
    if len(pts) < 1:
        raise InvalidInputError("samples", "the plan has no samples")
    speeds: list[float] | None = None
    radii: list[float] | None = None
    if cfg.fence is not None:
        fw = fence_waypoints(
            [(p[0], p[1]) for p in pts],
            _plan_speeds(t, pts, vel),
            cfg.fence,
            tolerance_m=cfg.tolerance_m,
            acceptance_m=cfg.acceptance_m,
            autopilot_acceptance_m=cfg.autopilot_acceptance_m,
            max_accel_mps2=cfg.max_accel_mps2,
            max_jerk_mps3=cfg.max_jerk_mps3,
            max_speed_mps=cfg.speed_mps,
            approach_from_ne=(0.0, 0.0),
        )
        keep, speeds, radii = fw.indices, fw.leg_speeds_mps, fw.acceptance_m
        rep.unsafe = fw.unsafe
        changes = sum(
            1 for a, b in zip(speeds, speeds[1:], strict=False) if round(a, 1) != round(b, 1)
        )
        if len(keep) + changes > cfg.max_items - 4:
            raise InvalidInputError(
                "max_items",
                f"the plan needs {len(keep) + changes + 4} mission items inside the fence "
                f"(more than {cfg.max_items}): fly a shorter plan",
            )
    else:
        tol = cfg.tolerance_m
        keep = decimate(pts, tol)
        for _ in range(20):
            if len(keep) <= cfg.max_items - 4:
                break
            tol *= 1.5
            keep = decimate(pts, tol)
    wps: list[tuple[float, float, float]] = []
    wp_speed: list[float] = []
    wp_radius: list[float] = []
    for k, i in enumerate(keep):
        n, e, d = pts[i]
        if cfg.geofence is not None and not cfg.geofence(n, e):
            rep.waypoints_blocked += 1
            continue
        wps.append((n, e, d))
        if speeds is not None and radii is not None:
            wp_speed.append(speeds[k])
            wp_radius.append(radii[k])
    if not wps:
        raise InvalidInputError("samples", "no waypoint of the plan lies inside the geofence")
    rep.waypoints = wps
    rep.leg_speeds_mps = wp_speed
    rep.acceptance_m = wp_radius
    length = sum(math.dist(a[:2], b[:2]) for a, b in zip(pts, pts[1:], strict=False))
    duration = t[-1] - t[0]
    speed = cfg.speed_mps or (length / duration if duration > 0 else 5.0)
    if wp_speed:
        speed = wp_speed[0]
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items: list[MissionItem] = []
    o = cfg.origin
    prof = flavour if isinstance(flavour, AutopilotProfile) else profile_of(flavour)
    if prof.mission_home_item:
        items.append(
            MissionItem(
                M.MAV_CMD_NAV_WAYPOINT,
                M.MAV_FRAME_GLOBAL,
                x=int(o.lat_deg * 1e7),
                y=int(o.lon_deg * 1e7),
                z=o.alt_m,
            )
        )

    def change_speed(v: float) -> MissionItem:
        return MissionItem(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, 1.0, v, -1.0, 0.0)

    items.append(change_speed(round(speed, 1) if wp_speed else speed))
    items.append(MissionItem(M.MAV_CMD_NAV_TAKEOFF, rel, z=-wps[0][2]))
    current = round(speed, 1)
    for k, (n, e, d) in enumerate(wps):
        if wp_speed and k > 0 and round(wp_speed[k], 1) != current:
            current = round(wp_speed[k], 1)
            items.append(change_speed(current))
        lat, lon, _ = ned_to_geodetic(o, n, e, d)
        items.append(
            MissionItem(
                M.MAV_CMD_NAV_WAYPOINT,
                rel,
                0.0,
                wp_radius[k] if wp_radius else cfg.acceptance_m,
                0.0,
                math.nan,
                int(round(lat * 1e7)),
                int(round(lon * 1e7)),
                -d,
            )
        )
    if cfg.end_action == "land":
        n, e, d = wps[-1]
        lat, lon, _ = ned_to_geodetic(o, n, e, d)
        items.append(
            MissionItem(
                M.MAV_CMD_NAV_LAND, rel, x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=0.0
            )
        )
    elif cfg.end_action == "rtl":
        items.append(MissionItem(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_FRAME_MISSION))
    return items, rep


async def upload_mission(
    drone: Drone, items: Sequence[MissionItem], timeout_s: float = 10.0, item_timeout_s: float = 0.5
) -> None:
    """Upload ``items``; raises :class:`MissionUploadError` unless MISSION_ACK ACCEPTED."""
    loop = asyncio.get_running_loop()
    queue: asyncio.Queue[Any] = asyncio.Queue()

    def cb(msg: Any) -> None:
        if msg.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"):
            if getattr(msg, "mission_type", 0) == 0:
                queue.put_nowait(msg)

    ts, tc = drone.target_system or 1, drone.target_component
    drone.add_listener(cb)
    try:
        drone.mav.mission_count_send(ts, tc, len(items), 0)
        end = loop.time() + timeout_s
        last_sent: int | None = None
        while loop.time() < end:
            try:
                msg = await asyncio.wait_for(queue.get(), item_timeout_s)
            except TimeoutError:
                if last_sent is None:
                    drone.mav.mission_count_send(ts, tc, len(items), 0)
                else:
                    _send_item(drone, items, last_sent)
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == M.MAV_MISSION_ACCEPTED:
                    return
                raise MissionUploadError(f"mission refused: MAV_MISSION_RESULT {msg.type}")
            seq = msg.seq
            if not 0 <= seq < len(items):
                continue
            _send_item(drone, items, seq)
            last_sent = seq
        raise MissionUploadError(f"no MISSION_ACK within {timeout_s:g} s")
    finally:
        drone.remove_listener(cb)


def _send_item(drone: Drone, items: Sequence[MissionItem], seq: int) -> None:
    it = items[seq]
    drone.mav.mission_item_int_send(
        drone.target_system or 1,
        drone.target_component,
        seq,
        it.frame,
        it.command,
        0,
        1,
        it.param1,
        it.param2,
        it.param3,
        it.param4,
        it.x,
        it.y,
        it.z,
        0,
    )


async def fly_mission(
    drone: Drone, samples: Iterable[SampleLike], cfg: MissionConfig
) -> MissionReport:
    """Upload the decimated plan and fly it in AUTO; returns when the last item is done."""
    assert drone.flavour is not None, "connect first"
    prof = drone.profile
    radius_read: float | None = None
    if cfg.fence is not None and cfg.autopilot_acceptance_m is None:
        # the autopilot's own acceptance radius (PX4 NAV_ACC_RAD, ArduPilot WPNAV_RADIUS
        # in cm) is checked with the items' param2: autopilots use it for waypoints
        param = prof.acceptance_radius
        try:
            radius_read = param.to_si(await drone.get_param(param.name, timeout_s=1.0))
        except ParamTimeoutError:
            radius_read = None
        if radius_read is not None:
            cfg = dataclasses.replace(cfg, autopilot_acceptance_m=radius_read)
    items, rep = build_mission(samples, cfg, prof)

    def event(kind: str, detail: str = "") -> None:
        rep.events.append(FlightEvent(time.monotonic(), kind, detail))

    current = [-1]
    started = [False]

    def on_msg(msg: Any) -> None:
        t = msg.get_type()
        if t == "LOCAL_POSITION_NED":
            if len(rep.reported) < 500_000:
                rep.reported.append((time.monotonic(), msg.x, msg.y, msg.z))
            if cfg.fence is not None and started[0]:
                rep.max_excursion_m = max(rep.max_excursion_m, cfg.fence.excursion_m(msg.x, msg.y))
        elif t == "MISSION_ITEM_REACHED":
            if msg.seq not in rep.reached:
                rep.reached.append(msg.seq)
        elif t == "MISSION_CURRENT":
            current[0] = max(current[0], int(msg.seq))

    def progress() -> int:
        """Last item known done: from MISSION_ITEM_REACHED, or from MISSION_CURRENT (sent
        periodically, so a lost ITEM_REACHED does not hide the progress)."""
        return max(max(rep.reached, default=-1), current[0] - 1)

    drone.add_listener(on_msg)
    tel = drone.telemetry
    kw: dict[str, Any] = {"retries": cfg.command_retries, "backoff_s": cfg.command_backoff_s}
    try:
        try:  # faster heartbeats: mode and armed state are read from them
            await drone.set_message_interval(M.MAVLINK_MSG_ID_HEARTBEAT, 4.0, retries=0)
        except CommandError as exc:
            event("stream_request_refused", str(exc))
        await upload_mission(drone, items, cfg.upload_timeout_s, cfg.item_timeout_s)
        rep.items_uploaded = len(items)
        event("uploaded", f"{len(items)} items, {len(rep.waypoints)} waypoints")
        if radius_read is not None:
            event("acceptance_radius", f"autopilot {radius_read:g} m, items {cfg.acceptance_m:g} m")
        for problem in rep.unsafe:
            event("fence_unsafe", problem)
        mode = prof.mission_mode
        arm_in = prof.takeoff.mode_first
        if arm_in is not None and tel.mode != arm_in:
            await drone.set_mode(arm_in, **kw)
        if not tel.armed:
            await drone.arm(**kw)
        first = prof.mission_first_item
        await drone.command(M.MAV_CMD_MISSION_START, (float(first), 0.0), **kw)
        if not await drone.wait_until(lambda: tel.mode == mode, 5.0):
            raise VehicleStateError(f"vehicle did not enter {mode} (mode {tel.mode})")
        started[0] = True
        event("started", mode)
        last_wp_seq = len(items) - (1 if cfg.end_action != "none" else 0) - 1
        loop = asyncio.get_running_loop()
        end = loop.time() + cfg.flight_timeout_s
        allowed = prof.mission_flight_modes
        while loop.time() < end:
            await asyncio.sleep(0.05)
            if tel.mode and tel.mode not in allowed:
                raise ModeChangedError(tel.mode, mode)
            if progress() >= last_wp_seq and (cfg.end_action == "none" or not tel.armed):
                break
        else:
            raise VehicleStateError(f"mission not finished within {cfg.flight_timeout_s:g} s")
        rep.outcome = "completed"
        event("completed")
        return rep
    finally:
        drone.remove_listener(on_msg)
