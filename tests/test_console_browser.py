"""The operator console in a real headless Chromium (Debian's ``chromium``, driven by
Playwright for Python): draw a mission on the map, see its path and coverage appear,
fly it against the bundled mock autopilot, see the vehicle move and the flown coverage
climb; a self-intersecting polygon shows the server's 422 next to the field; with API
keys the console asks for one. Every request goes to the service only (any other is
aborted and fails the test), and no page raises a JavaScript error or gets a 5xx.

``UAVCHAOS_SCREENSHOTS=1`` also writes the screenshots of docs/console.md.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from typing import Any

import pytest

from tests._console_browser import Watch, chromium_or_skip, serve, shot
from tests._mavlink_helpers import free_udp_port, start_mock

pytestmark = pytest.mark.timeout(120)

#: Chromium logs a console error for every 4xx answer; those the test provokes are fine.
REFUSED = ("status of 422", "status of 401")


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    path = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, headless=True, args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with serve(tmp_path_factory.mktemp("console")) as base:
        yield base


def open_console(browser: Any, base: str) -> tuple[Any, Any, Watch]:
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    context.set_default_timeout(15_000)
    page = context.new_page()
    watch = Watch(base)
    watch.attach(context, page)
    page.goto(base + "/")
    try:
        page.wait_for_selector("body[data-ready='1']", state="attached", timeout=15_000)
    except Exception as exc:
        context.close()
        raise AssertionError(f"the console did not start: {watch.errors} {watch.outside}") from exc
    return context, page, watch


def expect(locator: Any) -> Any:
    from playwright.sync_api import expect as pw_expect

    return pw_expect(locator)


def click_map(page: Any, points_ne: list[tuple[float, float]]) -> None:
    """Click the map at local (north_m, east_m) points (the console starts at zoom 1
    about (0, 0): 2 px per metre, north up)."""
    box = page.locator("#map").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    for n, e in points_ne:
        page.mouse.click(cx + 2 * e, cy - 2 * n)


def dd(page: Any, key: str, scope: str = "#mission-summary") -> str:
    return page.locator(f'{scope} dd[data-key="{key}"]').first.inner_text()


def test_draw_create_watch_and_fly_a_mission(browser: Any, service: str) -> None:
    # PX4's position/velocity cascade: the multicopter plan's feed-forward is flown
    ap, url = start_mock("px4", port=free_udp_port(), dynamics="cascade")
    context, page, watch = open_console(browser, service)
    try:
        shot(page, "01-console")
        # the area by clicking four vertices on the map, a no-fly zone typed by keyboard
        page.get_by_role("button", name="Draw area").click()
        click_map(page, [(-10, -10), (-10, 30), (20, 30), (20, -10)])  # home inside
        assert "4 vertices" in page.locator("#draw-hint").inner_text()
        page.get_by_role("button", name="Finish polygon").click()
        page.get_by_role("button", name="Draw no-fly zone").click()
        for v in ("12, 16", "12, 24", "18, 24", "18, 16"):
            page.get_by_label("Vertex (north_m, east_m)").fill(v)
            page.get_by_role("button", name="Add vertex").click()
        page.get_by_role("button", name="Finish polygon").click()
        page.get_by_role("button", name="Pick start on map").click()
        click_map(page, [(0, 0)])  # the start at the vehicle's home: no approach leg
        assert page.get_by_label("Start (north_m, east_m; optional)").input_value() != ""
        page.get_by_label("Start (north_m, east_m; optional)").fill("0, 0")
        shapes = page.locator("#shape-list li")
        assert shapes.count() == 2
        assert "No-fly zone 1: 4 vertices" in shapes.nth(1).inner_text()
        # vehicle, sensor, planner and stop: fields generated from the OpenAPI schema
        page.get_by_label("Name", exact=True).fill("console drawn")
        page.get_by_label("speed_mps (m/s)", exact=True).fill("5")
        page.get_by_label("altitude_m (m)", exact=True).fill("4")
        page.locator("#f-sensor-range_m").fill("2")
        page.locator("#f-planner-system").select_option(label="rossler")
        page.locator("#f-planner-seed").fill("11")
        page.locator("#f-stop-target_coverage").fill("")
        page.locator("#f-stop-max_time_s").fill("7")
        shot(page, "02-drawn")
        with page.expect_response(
            lambda r: r.url.endswith("/v1/missions") and r.request.method == "POST"
        ) as created:
            page.get_by_role("button", name="Create mission").click()
        assert created.value.status == 201
        body = created.value.request.post_data_json
        ring = body["area"]["geojson"]["coordinates"][0]  # [east_m, north_m], closed
        assert len(ring) == 5 and ring[0] == ring[-1]
        for (e, n), want in zip(ring, [(-10, -10), (30, -10), (30, 20), (-10, 20)], strict=False):
            assert abs(e - want[0]) < 0.6 and abs(n - want[1]) < 0.6, ring  # 2 px per metre
        assert body["obstacles"][0]["geojson"]["coordinates"][0][0] == [16, 12]
        assert body["planner"] == {"system": "rossler", "seed": 11}
        assert body["start"] == {"north_m": 0, "east_m": 0}
        assert body["vehicle"] == {"speed_mps": 5, "altitude_m": 4}
        mission_id = created.value.json()["id"]
        # the mission opens: listed, path drawn from the stream, cells and curve appear
        page.wait_for_function(
            "() => document.querySelector('#mission-summary dd[data-key=\"status\"]')"
            "?.textContent.includes('completed')",
            timeout=30_000,
        )
        total = page.evaluate("() => fetch(location.origin + '/v1/missions').then(r => r.json())")
        total = total["items"][0]["total_samples"]
        assert total > 50
        page.wait_for_function(
            "(n) => Number(document.querySelector('#mission-summary "
            'dd[data-key="drawn waypoints"]\')?.textContent) === n',
            arg=total,
        )
        row = page.locator(f'#mission-table tr[data-id="{mission_id}"]')
        expect(row).to_contain_text("completed")
        assert page.locator("#map img.cells").count() >= 1
        assert page.locator("#map path.leaflet-interactive").count() >= 3  # area, zone, path
        page.wait_for_function(
            "() => document.querySelector('#chart-text').textContent.includes('plan')"
        )
        plan_text = page.locator("#chart-text").inner_text()
        assert re.search(r"plan \(generated\): \d+\.\d %", plan_text), plan_text
        page.wait_for_selector("#metrics table")
        assert "prediction error" in page.locator("#metrics").inner_text()
        shot(page, "03-mission")
        # fly it against the mock: the marker moves, the flown coverage climbs
        page.get_by_label("connection", exact=True).fill(url)
        page.locator("#f-flight-rate_hz").fill("20")
        page.get_by_role("button", name="Start flight").click()
        panel = page.locator("#flights section.flight").first
        panel.wait_for(timeout=10_000)
        page.wait_for_function(
            "() => document.querySelector('#flights dd[data-key=\"phase\"]')"
            "?.textContent === 'mission' && document.querySelector("
            "'#flights dd[data-key=\"mode\"]')?.textContent === 'OFFBOARD'",
            timeout=30_000,
        )
        marker = page.locator("#map .vehicle-icon").first
        first = marker.bounding_box()
        cov0 = float(dd(page, "coverage flown", "#flights").split()[0])
        assert dd(page, "link", "#flights").endswith("up")
        assert dd(page, "mode", "#flights") == "OFFBOARD"
        page.wait_for_timeout(2500)
        later = marker.bounding_box()
        moved = abs(later["x"] - first["x"]) + abs(later["y"] - first["y"])
        assert moved > 4, (first, later)
        cov1 = float(dd(page, "coverage flown", "#flights").split()[0])
        assert cov1 > cov0, (cov0, cov1)
        shot(page, "04-flying")
        page.wait_for_function(
            "() => ['completed', 'failed', 'cancelled'].includes("
            "document.querySelector('#flights dd[data-key=\"status\"]')?.textContent)",
            timeout=40_000,
        )
        assert dd(page, "status", "#flights") == "completed"
        assert dd(page, "setpoints blocked", "#flights") == "0"
        assert dd(page, "max excursion", "#flights") == "0.00 m"
        assert "flown, vehicle 0" in page.locator("#chart-text").inner_text()
        page.wait_for_function(
            "() => document.querySelector('#metrics').textContent.includes('flight outcome')"
        )
        shot(page, "05-flown")
        # a second flight on the same vehicle, stopped by the operator
        page.get_by_role("button", name="Start flight").click()
        second = page.locator("#flights section.flight").nth(1)
        second.wait_for()
        expect(second.locator('dd[data-key="phase"]')).to_have_text("mission", timeout=20_000)
        page.get_by_role("button", name="Stop flight").click()
        expect(second.locator('dd[data-key="status"]').first).to_have_text(
            "cancelled", timeout=20_000
        )
        expect(page.get_by_role("button", name="Stop flight")).to_be_disabled()
        # every API call carried no key (none required) and went to the service
        assert any("/events" in r.url for r in watch.requests)
        watch.check()
    except BaseException:
        page.screenshot(path="/tmp/console-fail.png")
        print("page errors:", watch.errors, watch.outside, watch.server_errors)
        raise
    finally:
        context.close()
        ap.close()


def test_self_intersecting_polygon_shows_the_servers_422(browser: Any, service: str) -> None:
    context, page, watch = open_console(browser, service)
    try:
        page.get_by_role("button", name="Draw area").click()
        for v in ("0, 0", "20, 20", "0, 20", "20, 0"):  # a bow tie
            page.get_by_label("Vertex (north_m, east_m)").fill(v)
            page.keyboard.press("Tab")
            page.keyboard.press("Enter")  # "Add vertex", by keyboard
        page.get_by_role("button", name="Finish polygon").click()
        page.locator("#f-vehicle-speed_mps").fill("-3")
        with page.expect_response(lambda r: r.url.endswith("/v1/missions")) as resp:
            page.get_by_role("button", name="Create mission").click()
        assert resp.value.status == 422
        err = page.locator("#err-vehicle\\.speed_mps")
        err.wait_for()
        assert "greater than 0" in err.inner_text()
        assert page.locator("#f-vehicle-speed_mps").get_attribute("aria-invalid") == "true"
        page.locator("#f-vehicle-speed_mps").fill("2")
        with page.expect_response(lambda r: r.url.endswith("/v1/missions")) as resp:
            page.get_by_role("button", name="Create mission").click()
        assert resp.value.status == 422
        area_err = page.locator("#err-area")
        area_err.wait_for()
        assert "Self-intersection" in area_err.inner_text()
        assert page.locator("#err-vehicle\\.speed_mps").inner_text() == ""
        assert area_err.is_visible() and area_err.bounding_box()["y"] > 0  # scrolled to it
        # every control has an accessible name (label, aria-label or text)
        unnamed = page.evaluate(
            """() => [...document.querySelectorAll('input, select, textarea, button')]
                .filter(e => !(e.labels?.length || e.getAttribute('aria-label')
                               || e.getAttribute('aria-labelledby') || e.textContent.trim()))
                .map(e => e.id || e.outerHTML.slice(0, 80))"""
        )
        assert unnamed == [], unnamed
        shot(page, "06-invalid-polygon")
        watch.check(allowed_console=REFUSED)
    finally:
        context.close()


def test_api_key_is_asked_sent_as_header_and_kept_for_the_session(
    browser: Any, tmp_path: Any
) -> None:
    with serve(tmp_path, api_keys=["k-console-1"]) as base:
        context = browser.new_context()
        page = context.new_page()
        watch = Watch(base)
        watch.attach(context, page)
        try:
            page.goto(base + "/")
            page.get_by_role("dialog").wait_for()
            shot(page, "07-api-key")
            page.get_by_label("API key", exact=True).fill("wrong")
            page.get_by_role("button", name="Use this key").click()
            page.get_by_role("dialog").wait_for()  # a 401 asks again
            page.get_by_label("API key", exact=True).fill("k-console-1")
            with page.expect_response(lambda r: "/v1/missions" in r.url) as listed:
                page.get_by_role("button", name="Use this key").click()
            assert listed.value.status == 200
            assert listed.value.request.headers["x-api-key"] == "k-console-1"
            kept = page.evaluate("() => [sessionStorage.length, localStorage.length]")
            assert kept == [1, 0]
            assert page.evaluate("() => document.cookie") == ""
            watch.check(allowed_console=REFUSED)
        finally:
            context.close()


def test_upload_a_qgc_plan_tiles_patrol_cancel_and_download(browser: Any, tmp_path: Any) -> None:
    """A QGroundControl .plan (the mission.plan artifact of another mission) gives the
    area, the no-fly zone and the origin; with an origin and a tile URL a map is drawn
    underneath (here tiles served by the service itself); a patrol is cancelled; an
    artifact is downloaded with the key-less API."""
    import httpx

    tiles = "/console/leaflet/images/layers.png?z={z}&x={x}&y={y}"
    with serve(tmp_path, tile_url=tiles) as base:
        origin = {"lat_deg": 47.3769, "lon_deg": 8.5417, "alt_m": 400.0}
        obstacle = {"kind": "rectangle", "width_east_m": 6.0, "height_north_m": 6.0}
        src = {
            "area": {"kind": "rectangle", "width_east_m": 40.0, "height_north_m": 30.0},
            "obstacles": [obstacle | {"north_min_m": 10.0, "east_min_m": 10.0}],
            "origin": origin,
            "sensor": {"range_m": 2.0},
            "stop": {"max_time_s": 5.0},
        }
        m = httpx.post(base + "/v1/missions", json=src).json()
        plan = httpx.get(f"{base}/v1/missions/{m['id']}/artifacts/mission.plan").content
        context, page, watch = open_console(browser, base)
        try:
            page.get_by_label("Or load GeoJSON / QGroundControl .plan").set_input_files(
                {"name": "field.plan", "mimeType": "application/json", "buffer": plan}
            )
            expect(page.locator("#shape-list li")).to_have_count(2)
            assert page.locator("#f-origin-lat").input_value() == "47.3769"
            page.get_by_label("Name", exact=True).fill("from a .plan")
            page.locator("#f-stop-patrol").check()
            with page.expect_response(lambda r: r.url.endswith("/v1/missions")) as created:
                page.get_by_role("button", name="Create mission").click()
            assert created.value.status == 201, created.value.text()
            body = created.value.request.post_data_json
            assert body["frame"] == "wgs84" and body["origin"]["lat_deg"] == 47.3769
            assert len(body["obstacles"]) == 1 and body["stop"] == {"patrol": True}
            lon, lat = body["area"]["geojson"]["coordinates"][0][0]
            assert abs(lat - 47.3769) < 1e-3 and abs(lon - 8.5417) < 1e-3
            # the tile layer (only with an origin and a tile URL), from the service
            tile = page.locator("#map img.leaflet-tile").first
            tile.wait_for(state="attached")
            assert tile.get_attribute("src").startswith("/console/leaflet/images/layers.png?z=")
            assert any("layers.png?z=" in r.url for r in watch.requests)
            expect(page.locator('#mission-summary dd[data-key="status"]')).to_contain_text(
                "running"
            )
            page.wait_for_function(
                "() => Number(document.querySelector('#mission-summary "
                'dd[data-key="drawn waypoints"]\')?.textContent) > 100'
            )
            page.wait_for_function(
                "() => parseInt(document.querySelector('#mission-summary "
                'dd[data-key="waypoints"]\')?.textContent) > 1000'
            )
            expect(page.locator("#metrics")).to_contain_text("patrol")
            shot(page, "08-plan-upload-tiles")
            # a patrol cannot be flown: the flight's 422 shows in the flight form
            page.get_by_label("connection", exact=True).fill("bogus")
            page.get_by_role("button", name="Start flight").click()
            expect(page.locator("#err-flight\\.connection")).to_contain_text("connection")
            page.get_by_label("connection", exact=True).fill("udpin://127.0.0.1:9")
            page.get_by_role("button", name="Start flight").click()
            expect(page.locator("#err-flight")).to_contain_text("endless")
            page.get_by_role("button", name="Cancel mission").click()
            expect(page.locator('#mission-summary dd[data-key="status"]')).to_contain_text(
                "cancelled"
            )
            page.locator("#f-artifact").select_option("plan.geojson")
            with page.expect_download() as dl:
                page.get_by_role("button", name="Download").click()
            assert dl.value.suggested_filename == "plan.geojson"
            saved = tmp_path / "plan.geojson"
            dl.value.save_as(saved)
            roles = [f["properties"]["role"] for f in json.loads(saved.read_text())["features"]]
            assert roles[:2] == ["area", "obstacle"] and "path" in roles
            # and GeoJSON (that file) is read back as the area and its no-fly zone
            page.locator("#draw-clear").click()
            expect(page.locator("#shape-list li")).to_have_count(0)
            page.get_by_label("Or load GeoJSON / QGroundControl .plan").set_input_files(str(saved))
            expect(page.locator("#shape-list li")).to_have_count(2)
            expect(page.locator("#shape-list")).to_contain_text("area")
            watch.check(allowed_console=REFUSED)
        except BaseException:
            page.screenshot(path="/tmp/console-fail.png")
            print("page errors:", watch.errors, watch.outside, watch.server_errors)
            raise
        finally:
            context.close()


def test_a_fleet_mission_draws_one_styled_path_per_vehicle(browser: Any, service: str) -> None:
    context, page, watch = open_console(browser, service)
    try:
        page.get_by_label("Area from").select_option("preset")
        page.get_by_label("Preset").select_option("50m-0obs")
        page.locator("#f-stop-target_coverage").fill("")
        page.locator("#f-stop-max_time_s").fill("30")
        page.get_by_text("Fleet (several vehicles)").click()
        page.get_by_label("Number of vehicles (empty: one)").fill("3")
        with page.expect_response(lambda r: r.url.endswith("/v1/missions")) as created:
            page.get_by_role("button", name="Create mission").click()
        assert created.value.status == 201, created.value.text()
        assert created.value.request.post_data_json["vehicles"] == [{}, {}, {}]
        legend = page.locator("#legend")
        for k in range(3):
            expect(legend).to_contain_text(f"planned path, vehicle {k}")
        styles = page.evaluate(
            """() => [...document.querySelectorAll('#map path.leaflet-interactive')]
                .filter(p => p.getAttribute('stroke-width') === '1.5')
                .map(p => [p.getAttribute('stroke'), p.getAttribute('stroke-dasharray')])"""
        )
        assert len(styles) == 3 and len(set(map(tuple, styles))) == 3, styles
        assert len({dash for _, dash in styles}) == 3  # not colour alone
        expect(page.locator('#mission-summary dd[data-key="status"]')).to_contain_text("completed")
        page.wait_for_function(  # the curve refreshed to the plan's end (30 s)
            "() => /at (29|30)\\.\\d s/.test(document.querySelector('#chart-text').textContent)"
        )
        shot(page, "09-fleet")
        watch.check()
    finally:
        context.close()


def test_a_fleet_flight_shows_one_styled_marker_and_block_per_vehicle(
    browser: Any, service: str
) -> None:
    """Two vehicles of a fleet mission made in the console fly it on in-process mocks
    (the layout of ``sitl_mock --count 2``, as tests/test_service_fleet_flight.py): one
    marker per vehicle, each with its own colour and a shape and ``V<k>`` label, a state
    block per vehicle (mode, link, excursion), the markers move, the coverage climbs."""
    from tests.test_service_fleet_flight import _mocks

    context, page, watch = open_console(browser, service)
    mocks = None
    try:
        page.get_by_label("Area from").select_option("preset")
        page.get_by_label("Preset").select_option("50m-0obs")
        page.get_by_label("speed_mps (m/s)", exact=True).fill("6")
        page.get_by_label("altitude_m (m)", exact=True).fill("5")
        page.locator("#f-stop-target_coverage").fill("")
        page.locator("#f-stop-max_time_s").fill("5")
        page.get_by_text("Fleet (several vehicles)").click()
        page.get_by_label("Number of vehicles (empty: one)").fill("2")
        with page.expect_response(lambda r: r.url.endswith("/v1/missions")) as created:
            page.get_by_role("button", name="Create mission").click()
        assert created.value.status == 201, created.value.text()
        mission_id = created.value.json()["id"]
        expect(page.locator('#mission-summary dd[data-key="status"]')).to_contain_text(
            "completed", timeout=30_000
        )
        m = page.evaluate(f"() => fetch('/v1/missions/{mission_id}').then(r => r.json())")
        starts = [v["start_ne"] for v in m["progress"]["vehicles"]]
        assert len(starts) == 2
        mocks, conns = _mocks(starts, [21, 22])
        # the fleet fields of the flight form are under "More flight options"
        page.get_by_text("More flight options").click()
        page.get_by_label("connections", exact=True).fill(", ".join(conns))
        page.get_by_label("sysid_base", exact=True).fill("21")
        page.locator("#f-flight-rate_hz").fill("20")
        page.locator("#f-flight-end_action").select_option(label="hold")
        with page.expect_response(lambda r: r.url.endswith("/flights")) as started:
            page.get_by_role("button", name="Start flight").click()
        assert started.value.status == 201, started.value.text()
        assert started.value.request.post_data_json["connections"] == conns
        page.get_by_text("More flight options").click()  # folded again: the blocks in view
        blocks = page.locator("#flights section.flight").first.locator("section.vehicle")
        expect(blocks).to_have_count(2, timeout=10_000)
        page.wait_for_function(
            "() => [...document.querySelectorAll('#flights section.vehicle "
            "dd[data-key=\"phase\"]')].filter(d => d.textContent === 'mission').length === 2",
            timeout=30_000,
        )
        markers = page.locator("#map .vehicle-icon")
        expect(markers).to_have_count(2)
        # each marker: its own colour, and a shape and a label (colour is not the only cue)
        cues = page.evaluate(
            """() => [...document.querySelectorAll('#map .vehicle-icon')].map(m => [
                m.querySelector('span').style.color, m.querySelector('span').textContent,
                m.querySelector('b').textContent, m.getAttribute('title')])"""
        )
        assert sorted(c[2] for c in cues) == ["V0", "V1"], cues
        assert len({c[0] for c in cues}) == 2 and len({c[1] for c in cues}) == 2, cues
        assert sorted(c[3] for c in cues) == ["vehicle 0", "vehicle 1"], cues
        # one flown track per vehicle, in the marker's colour and its own dash pattern
        tracks = page.evaluate(
            """() => [...document.querySelectorAll('#map path.leaflet-interactive')]
                .filter(p => p.getAttribute('stroke-width') === '3')
                .map(p => [p.getAttribute('stroke'), p.getAttribute('stroke-dasharray')])"""
        )
        assert len(tracks) == 2 and len({t[1] for t in tracks}) == 2, tracks
        for k in range(2):
            block = blocks.nth(k)
            assert block.get_attribute("aria-label") == f"vehicle {k}"
            expect(block.locator("h5")).to_contain_text(f"V{k}: vehicle {k}")
            assert block.locator('dd[data-key="link"]').inner_text().endswith("up")
            expect(block.locator('dd[data-key="mode"]')).to_have_text("OFFBOARD")
            assert block.locator('dd[data-key="connection"]').inner_text() == conns[k]
            assert block.locator('dd[data-key="system id"]').inner_text() == str(21 + k)
            assert block.locator('dd[data-key="fence events"]').inner_text() == "0"
            assert block.locator('dd[data-key="excursion (max)"]').inner_text().endswith(" m")
        expect(page.locator("#legend")).to_contain_text("flown track, vehicle 1")
        first = [markers.nth(k).bounding_box() for k in range(2)]
        cov0 = float(dd(page, "coverage flown", "#flights").split()[0])
        # every marker moves (polled: a multicopter stops for a second or two at a turn,
        # so one fixed 2 s sample can catch a vehicle nearly still)
        moved = [False, False]
        for _ in range(40):
            page.wait_for_timeout(500)
            later = [markers.nth(k).bounding_box() for k in range(2)]
            for k, (a, b) in enumerate(zip(first, later, strict=True)):
                moved[k] |= abs(b["x"] - a["x"]) + abs(b["y"] - a["y"]) > 4
            if all(moved):
                break
        assert all(moved), (first, later)
        cov1 = float(dd(page, "coverage flown", "#flights").split()[0])
        assert cov1 > cov0, (cov0, cov1)
        page.locator("#flights section.flight").first.scroll_into_view_if_needed()
        shot(page, "10-fleet-flying")
        expect(page.locator('#flights dd[data-key="status"]').first).to_have_text(
            "completed", timeout=30_000
        )
        assert dd(page, "separation losses", "#flights") == "0"
        head = page.locator("#flights section.flight h4").first.inner_text()
        assert head.endswith("(2 vehicles)"), head
        for k in range(2):
            assert blocks.nth(k).locator('dd[data-key="setpoints blocked"]').inner_text() == "0"
        watch.check()
    except BaseException:
        page.screenshot(path="/tmp/console-fleet-fail.png")
        print("page errors:", watch.errors, watch.outside, watch.server_errors)
        raise
    finally:
        context.close()
        if mocks is not None:
            runner, aps = mocks
            runner.stop()
            for ap in aps:
                ap.sock.close()
