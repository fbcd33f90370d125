"""``make demo``: the whole product on embedded defaults, on one laptop.

1. Plans the thesis' 50 m empty area with standard Arnold (thesis start), writes
   ``out/plan.ndjson`` and ``out/plan.png`` and prints the time to 90 % coverage.
2. Starts the bundled mock autopilot (PX4 flavour, UDP on loopback) and the mission
   service (uvicorn on a free loopback port, SQLite file ``out/demo.sqlite3``), creates a
   surveillance mission over a 150 m x 100 m field with a no-fly zone (no planner named:
   the product default, ``unpredictability`` high, docs/unpredictability.md; 10 m/s,
   multicopter model: 3 m/s^2, 4 m/s^3, 6 m camera footprint), flies it through
   ``POST /v1/missions/{id}/flights`` (arm, take-off, OFFBOARD,
   position+velocity+acceleration setpoints at 20 Hz, predictive fence, land) on the
   mock's PX4 cascade (airframe 4 m/s^2, MPC_XY_VEL_MAX 15), shows the live
   coverage measured from the vehicle's reported positions with a progress bar, prints
   the largest excursion outside the fence and the fence events, and writes
   ``out/flight.png``: the fence (area, no-fly zone, margin), the plan and the flown track.

``python -m uavchaos.demo --plan-only`` does step 1 only; ``--flight-s`` bounds step 2.
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import threading
import time
from pathlib import Path

from uavchaos.cli import main as cli_main

OUT = Path("out")
ORIGIN = {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0}


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def plan_step() -> int:
    print("== 1/2 plan: standard Arnold on the thesis' 50 m empty area (the thesis)", flush=True)
    return cli_main(
        [
            "plan",
            "--preset",
            "50m-0obs",
            "--system",
            "arnold",
            "--index",
            "3",
            "--out",
            str(OUT / "plan.ndjson"),
            "--plot",
            str(OUT / "plan.png"),
        ]
    )


def mission_body(flight_s: float) -> dict:
    return {
        "area": {"kind": "rectangle", "width_east_m": 150.0, "height_north_m": 100.0},
        "obstacles": [
            {
                "kind": "rectangle",
                "width_east_m": 30.0,
                "height_north_m": 25.0,
                "north_min_m": 40.0,
                "east_min_m": 60.0,
            }
        ],
        "start": {"north_m": 5.0, "east_m": 5.0},
        "origin": ORIGIN,
        "vehicle": {
            "speed_mps": 10.0,
            "altitude_m": 15.0,
            "model": "multicopter",
            "max_accel_mps2": 3.0,
            "max_jerk_mps3": 4.0,
        },
        "sensor": {"range_m": 6.0, "model": "footprint"},
        # no planner option named: the service plans with the product default
        # (options.PRODUCT_UNPREDICTABILITY, docs/unpredictability.md)
        "planner": {"seed": 7},
        "stop": {"target_coverage": 0.9, "max_time_s": flight_s},
    }


def flight_step(flight_s: float) -> int:
    import httpx
    import numpy as np
    import uvicorn
    from tqdm import tqdm

    from service.config import Settings
    from service.main import create_app
    from sitl_mock import MockAutopilot, MockConfig, VehicleLimits
    from uavchaos.planning.environment import Environment
    from uavchaos.plotting import plot_flight

    print("== 2/2 fly: mock PX4 autopilot + mission service + MAVLink streamer", flush=True)
    OUT.mkdir(exist_ok=True)
    db = OUT / "demo.sqlite3"
    db.unlink(missing_ok=True)
    mav_port = _free_udp_port()
    airframe = VehicleLimits(max_speed_mps=15.0, max_accel_mps2=4.0, max_climb_mps=4.0)
    autopilot = MockAutopilot(
        MockConfig(
            remote=("127.0.0.1", mav_port),
            limits=airframe,
            dynamics="cascade",
            params={"MPC_XY_VEL_MAX": 15.0},
            telemetry_hz=20.0,
        )
    ).start()
    http_port = _free_tcp_port()
    settings = Settings(host="127.0.0.1", port=http_port, db_path=db, log_level="warning")
    server = uvicorn.Server(
        uvicorn.Config(create_app(settings), host="127.0.0.1", port=http_port, log_level="warning")
    )
    thread = threading.Thread(target=server.run, name="uvicorn", daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{http_port}"
    track_n: list[float] = []
    track_e: list[float] = []
    try:
        with httpx.Client(base_url=base, timeout=10.0) as client:
            for _ in range(200):
                try:
                    if client.get("/healthz").status_code == 200:
                        break
                except httpx.TransportError:
                    time.sleep(0.05)
            body = mission_body(flight_s)
            r = client.post("/v1/missions", json=body)
            r.raise_for_status()
            mission = r.json()
            level = mission["request"]["planner"]["unpredictability"]
            print(
                f"mission {mission['id']}: 150 m x 100 m field, no-fly zone, the product's "
                f"default planner (unpredictability {level}), seed 7 (service at {base}/docs)"
            )
            r = client.post(
                f"/v1/missions/{mission['id']}/flights",
                json={"connection": f"udpin://127.0.0.1:{mav_port}", "rate_hz": 20},
            )
            r.raise_for_status()
            furl = f"/v1/missions/{mission['id']}/flights/{r.json()['id']}"
            tty = sys.stdout.isatty()
            bar = tqdm(
                total=100.0,
                unit="%",
                desc="coverage (reported)",
                file=sys.stdout,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}",
                disable=not tty,
            )
            deadline = time.monotonic() + flight_s + 90.0
            flight: dict = {}
            last_line = 0.0
            while time.monotonic() < deadline:
                flight = client.get(furl).json()
                pos = flight.get("position")
                if pos and flight.get("phase") == "mission":
                    track_n.append(pos["north_m"])
                    track_e.append(pos["east_m"])
                state = (
                    f"{flight['phase']}, {flight['mode'] or '-'}, plan t={flight['plan_t_s']:.0f} s"
                )
                bar.n = 100.0 * flight["coverage"]
                bar.set_postfix_str(state, refresh=True)
                if not tty and time.monotonic() - last_line >= 5.0:
                    last_line = time.monotonic()
                    print(
                        f"coverage (reported) {100 * flight['coverage']:5.1f} %  {state}",
                        flush=True,
                    )
                if flight["status"] in ("completed", "failed", "cancelled"):
                    break
                time.sleep(0.05)
            bar.close()
            status = client.get(f"/v1/missions/{mission['id']}").json()
            flown = max(1, int(status.get("total_samples") or status.get("samples") or 1))
            plan = [
                json.loads(line)
                for line in client.get(
                    f"/v1/missions/{mission['id']}/waypoints", params={"limit": flown}
                ).text.splitlines()
                if line.strip()
            ]
    finally:
        server.should_exit = True
        thread.join(10.0)
        autopilot.close()
    events = flight.get("fence_events") or []
    excursion = float(flight.get("max_excursion_m") or 0.0)
    print(
        f"flight {flight.get('status')} ({flight.get('outcome')}): "
        f"{flight.get('setpoints_sent')} setpoints sent "
        f"({flight.get('feedforward')} feed-forward), {flight.get('setpoints_blocked')} "
        f"blocked by the geofence; coverage from reported positions "
        f"{100 * flight.get('coverage', 0):.1f} %, plan "
        f"{100 * status['progress']['coverage']:.1f} % at the end of the generated plan"
    )
    print(
        f"fence: max excursion {excursion:.2f} m outside (reported positions), "
        f"{len(events)} fence events, predictive fence "
        f"{'on' if flight.get('predictive_fence') else 'off'}, margin "
        f"{flight.get('fence_margin_m')} m"
    )
    for ev in events[:5]:
        print(f"  {ev['kind']} at ({ev['north_m']:.1f} N, {ev['east_m']:.1f} E)")
    if len(track_n) > 1:
        from shapely.geometry import box

        env = Environment.rectangle(
            150.0,
            100.0,
            obstacles=[box(60, 40, 90, 65)],
            start_ne=(5.0, 5.0),
            name="demo field",
        )
        plot_flight(
            env,
            np.asarray([w["north_m"] for w in plan]),
            np.asarray([w["east_m"] for w in plan]),
            np.asarray(track_n),
            np.asarray(track_e),
            OUT / "flight.png",
            fence_margin_m=flight.get("fence_margin_m"),
            fence_events_ne=[(ev["north_m"], ev["east_m"]) for ev in events],
            title=(
                "10 m/s multicopter plan flown on the mock PX4 cascade\nmax excursion "
                f"{excursion:.2f} m, {len(events)} fence events, coverage "
                f"{100 * flight.get('coverage', 0):.1f} %"
            ),
        )
        print(f"fence, plan and flown track: {OUT / 'flight.png'}")
    return 0 if flight.get("status") == "completed" else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m uavchaos.demo", description=__doc__)
    ap.add_argument("--plan-only", action="store_true")
    ap.add_argument("--flight-s", type=float, default=90.0, help="mission time limit (s)")
    args = ap.parse_args(argv)
    rc = plan_step()
    if rc or args.plan_only:
        return rc
    return flight_step(args.flight_s)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
