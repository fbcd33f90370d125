"""Connection strings, transports (UDP in/out, TCP, serial) and MAVLink 2 signing."""

from __future__ import annotations

import asyncio
import os
import socket
import threading
import time

import pytest
from pymavlink import mavutil

from sitl_mock import MockAutopilot, MockConfig
from tests._mavlink_helpers import start_mock
from uavchaos.errors import InvalidInputError
from uavchaos.mavlink import Drone, HeartbeatTimeoutError, parse_connection
from uavchaos.mavlink.transport import Endpoint

KEY = bytes(range(32))


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("udpin:0.0.0.0:14540", Endpoint("udpin", "0.0.0.0", 14540)),
        ("udpin://127.0.0.1:14540", Endpoint("udpin", "127.0.0.1", 14540)),
        ("udp://:14540", Endpoint("udpin", "0.0.0.0", 14540)),
        ("udpout:127.0.0.1:14580", Endpoint("udpout", "127.0.0.1", 14580)),
        ("udpout://10.0.0.2:14555", Endpoint("udpout", "10.0.0.2", 14555)),
        ("tcp:127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760)),
        ("tcp://localhost:5760", Endpoint("tcp", "localhost", 5760)),
        ("serial:/dev/ttyACM0:115200", Endpoint("serial", device="/dev/ttyACM0", baud=115200)),
        ("serial:///dev/ttyUSB0:921600", Endpoint("serial", device="/dev/ttyUSB0", baud=921600)),
        ("/dev/ttyUSB0", Endpoint("serial", device="/dev/ttyUSB0", baud=57600)),
        ("/dev/ttyUSB0,115200", Endpoint("serial", device="/dev/ttyUSB0", baud=115200)),
    ],
)
def test_parse_connection(text: str, expected: Endpoint) -> None:
    assert parse_connection(text) == expected


@pytest.mark.parametrize(
    "text", ["", "bogus", "ftp://x:1", "udpout::14550", "udpin:host:notaport", "tcp:h:70000"]
)
def test_parse_connection_rejects(text: str) -> None:
    with pytest.raises(InvalidInputError, match="connection"):
        parse_connection(text)


@pytest.mark.timeout(30)
async def test_udpout_recognises_ardupilot_and_arms() -> None:
    ap = MockAutopilot(MockConfig(flavour="ardupilot", sysid=7)).start()  # replies to sender
    try:
        drone = await Drone.connect(f"udpout://127.0.0.1:{ap.port}", heartbeat_timeout_s=5)
        assert drone.flavour == "ardupilot" and drone.target_system == 7
        await drone.set_mode("GUIDED")
        await drone.arm()
        assert drone.telemetry.armed and drone.telemetry.mode == "GUIDED"
        await drone.close()
    finally:
        ap.close()
    # the vehicle heard our 1 Hz heartbeat as a GCS
    hbs = ap.received_of("HEARTBEAT")
    assert hbs and hbs[0].msg.type == mavutil.mavlink.MAV_TYPE_GCS


@pytest.mark.timeout(30)
async def test_heartbeat_timeout_is_typed() -> None:
    with pytest.raises(HeartbeatTimeoutError):
        await Drone.connect("udpin://127.0.0.1:0", heartbeat_timeout_s=0.3)


async def _relay_tcp_to_udp(udp_port: int) -> tuple[asyncio.Server, int]:
    """A TCP server that bridges each client to the mock's UDP port (like a telemetry radio)."""
    loop = asyncio.get_running_loop()

    async def handle(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        class P(asyncio.DatagramProtocol):
            def datagram_received(self, data: bytes, addr: object) -> None:
                writer.write(data)

        tr, _ = await loop.create_datagram_endpoint(P, remote_addr=("127.0.0.1", udp_port))
        try:
            while data := await reader.read(4096):
                tr.sendto(data)
        finally:
            tr.close()
            writer.close()

    server = await asyncio.start_server(handle, "127.0.0.1", 0)
    return server, server.sockets[0].getsockname()[1]


@pytest.mark.timeout(30)
async def test_tcp_link() -> None:
    ap = MockAutopilot(MockConfig(flavour="px4")).start()
    server, port = await _relay_tcp_to_udp(ap.port)
    try:
        drone = await Drone.connect(f"tcp://127.0.0.1:{port}", heartbeat_timeout_s=5)
        assert drone.flavour == "px4"
        await drone.arm()
        assert await drone.wait_until(lambda: drone.telemetry.local_t_s > 0, 3.0)
        await drone.close()
    finally:
        server.close()
        ap.close()
    assert ap.armed


@pytest.mark.timeout(30)
async def test_serial_link_over_a_pty() -> None:
    pytest.importorskip("serial")
    ap = MockAutopilot(MockConfig(flavour="px4")).start()
    master, slave = os.openpty()
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.connect(("127.0.0.1", ap.port))
    udp.settimeout(0.05)
    stop = threading.Event()

    def bridge() -> None:
        import select

        while not stop.is_set():
            r, _, _ = select.select([master, udp], [], [], 0.05)
            if master in r:
                udp.send(os.read(master, 4096))
            if udp in r:
                try:
                    os.write(master, udp.recv(4096))
                except OSError:
                    pass

    th = threading.Thread(target=bridge, daemon=True)
    th.start()
    try:
        drone = await Drone.connect(f"serial:{os.ttyname(slave)}:115200", heartbeat_timeout_s=5)
        assert drone.flavour == "px4"
        await drone.arm()
        await drone.close()
    finally:
        stop.set()
        th.join(2)
        udp.close()
        os.close(master)
        os.close(slave)
        ap.close()
    assert ap.armed


@pytest.mark.timeout(30)
async def test_signing_refuses_unsigned_sender_and_accepts_signed() -> None:
    ap, url = start_mock("px4", signing_key=KEY)
    try:
        # an unsigned pymavlink client: its ARM command is dropped by the vehicle
        port = ap.remote[1] if ap.remote else 0
        ap.remote = None  # let the vehicle answer whoever talks (we test its parser)
        raw = mavutil.mavlink_connection(f"udpout:127.0.0.1:{ap.port}", source_system=200)
        for _ in range(3):
            raw.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            time.sleep(0.05)
        time.sleep(0.2)
        assert not ap.armed
        assert ap.rejected_unsigned >= 3
        assert ap.received_of("COMMAND_LONG") == []
        raw.close()
        ap.remote = ("127.0.0.1", port)
        # a signed client flies it; it also refuses unsigned traffic itself
        drone = await Drone.connect(url, heartbeat_timeout_s=5, signing_key=KEY)
        await drone.arm()
        assert drone.telemetry.armed
        assert drone.mav.signing.goodsig_count > 0
        await drone.close()
    finally:
        ap.close()
    assert ap.armed


@pytest.mark.timeout(30)
async def test_signed_client_ignores_unsigned_vehicle() -> None:
    ap, url = start_mock("px4")  # no signing
    try:
        with pytest.raises(HeartbeatTimeoutError):
            await Drone.connect(url, heartbeat_timeout_s=1.5, signing_key=KEY)
    finally:
        ap.close()
    assert ap.sent_counts.get("HEARTBEAT", 0) >= 1


@pytest.mark.timeout(60)
async def test_tcp_link_drop_reconnects_and_resumes() -> None:
    """The TCP peer (a telemetry bridge) drops the connection mid-plan: the streamer
    pauses, reconnects, and resumes the plan."""
    from tests._mavlink_helpers import FAST, lawnmower
    from uavchaos.mavlink import FlightConfig, OffboardFlight

    ap = MockAutopilot(
        MockConfig(flavour="px4", limits=FAST, status_hz=4.0, dynamics="kinematic")
    ).start()
    writers: list[asyncio.StreamWriter] = []
    loop = asyncio.get_running_loop()

    async def handle(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        writers.append(writer)

        class P(asyncio.DatagramProtocol):
            def datagram_received(self, data: bytes, addr: object) -> None:
                if not writer.is_closing():
                    writer.write(data)

        tr, _ = await loop.create_datagram_endpoint(P, remote_addr=("127.0.0.1", ap.port))
        try:
            while data := await reader.read(4096):
                tr.sendto(data)
        except (ConnectionError, OSError):
            pass
        finally:
            tr.close()
            writer.close()

    server = await asyncio.start_server(handle, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    plan = lawnmower(rows=1, width_m=25.0, altitude_m=4.0)
    try:
        drone = await Drone.connect(f"tcp://127.0.0.1:{port}", heartbeat_timeout_s=5)
        cfg = FlightConfig(prestream_s=0.3, link_timeout_s=1.0, wait_landed=False)
        flight = OffboardFlight(drone, plan, cfg)
        task = asyncio.create_task(flight.run())
        for _ in range(3000):
            if flight.phase == "mission" and flight.report.reached_t_s > 1.0:
                break
            await asyncio.sleep(0.01)
        # the bridge drops the TCP connection and is down for 2.5 s (refusing)
        server.close()
        writers[-1].transport.abort()
        await server.wait_closed()
        await asyncio.sleep(2.5)
        server = await asyncio.start_server(handle, "127.0.0.1", port)
        report = await asyncio.wait_for(task, 40)
        await drone.close()
    finally:
        server.close()
        ap.close()
    assert report.outcome == "completed"
    assert len(writers) >= 2  # the streamer connected again
    assert report.pauses == 1 and "resume" in report.kinds()
