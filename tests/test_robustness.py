"""Bad input and unusual input (the robustness pass, docs/planning.md "Areas"):
every bad input is an InvalidInputError naming the field, a one-line CLI error with exit
code 2 or an HTTP 422 naming the field (never a traceback or a 500); unusual but valid
input plans and keeps the fence. Each test is a regression of a case that broke."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from hypothesis import HealthCheck, given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from tests._service_fixtures import client, small_mission, wait_finished
from uavchaos.cli import main
from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import (
    PRESETS,
    Environment,
    area_polygon,
    check_local_frame,
    get_preset,
    polygons_from_geojson,
)
from uavchaos.planning.freespace import build_free_space
from uavchaos.planning.planner import PlannerConfig, make_planner
from uavchaos.planning.reach import check_target_reachable, reachable_cells
from uavchaos.planning.types import Sensor, StopCondition, Vehicle


def sq(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]


def polygon(*rings: list[list[float]]) -> dict[str, Any]:
    return {"type": "Polygon", "coordinates": list(rings)}


def feature(geom: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "properties": {}, "geometry": geom}


SQUARE = polygon(sq(0, 0, 50, 50))
#: an obstacle strip across the whole square: two free parts of 25 m x 50 m
SPLIT = polygon(sq(24, -5, 26, 55))
#: the thesis' 50 m area drawn in lon/lat degrees (Zurich)
LONLAT = polygon(sq(8.54, 47.39, 8.545, 47.393))


def cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(rc: int, err: str, *words: str) -> None:
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], lines[0]


def write(tmp_path: Path, name: str, obj: Any) -> str:
    path = tmp_path / name
    if isinstance(obj, bytes):
        path.write_bytes(obj)
    elif isinstance(obj, str):
        path.write_text(obj)
    else:
        path.write_text(json.dumps(obj))
    return str(path)


def fence_kept(env: Environment, planner: Any) -> int:
    """Samples of ``planner`` (already bounded) outside the fence."""
    return sum(not env.contains(s.north_m, s.east_m) for s in planner.samples())


# -------------------------------------------------------------- unusual valid areas
@pytest.mark.parametrize(
    "area",
    [
        feature(polygon(sq(0, 0, 60, 40))),
        {"type": "FeatureCollection", "features": [feature(polygon(sq(0, 0, 60, 40)))]},
        polygon(sq(0, 0, 60, 60), sq(20, 20, 40, 40)),  # a hole
        {"type": "MultiPolygon", "coordinates": [[sq(0, 0, 30, 30)]]},  # one part
        # two pieces that touch along an edge: joined into one 60 m x 30 m area
        {
            "type": "FeatureCollection",
            "features": [feature(polygon(sq(0, 0, 30, 30))), feature(polygon(sq(30, 0, 60, 30)))],
        },
        polygon(sq(0, 0, 2, 500)),  # 2 m x 500 m
        polygon([[0, 0], [60, 0], [60, 60], [40, 60], [40, 20], [20, 20], [20, 60], [0, 60]]),
        polygon([[0, 0, 5], [50, 0, 5], [50, 50, 5], [0, 50, 5], [0, 0, 5]]),  # with z
        polygon(sq(1000, 2000, 1050, 2050)),  # far from the origin
    ],
    ids=["feature", "collection", "hole", "multi-one", "touching", "thin", "U", "3d", "far"],
)
def test_unusual_areas_plan_inside_the_fence(area: dict[str, Any]) -> None:
    env = Environment.from_geojson(area)
    stop = StopCondition(max_time_s=60.0)
    planner = make_planner(env, Vehicle(speed_mps=2.0), Sensor(range_m=1.0), None, stop)
    assert fence_kept(env, planner) == 0


def test_touching_pieces_are_one_area() -> None:
    pieces = [polygons_from_geojson(polygon(sq(0, 0, 30, 30)), "area")[0]]
    pieces += polygons_from_geojson(polygon(sq(20, 10, 60, 40)), "area")  # overlapping
    joined = area_polygon(pieces)
    assert joined.area == pytest.approx(900 + 1200 - 200)
    single = pieces[0]
    assert area_polygon([single]) is single  # one polygon: used as it is


def test_multicopter_in_a_thin_area_keeps_the_fence() -> None:
    env = Environment.from_geojson(polygon(sq(0, 0, 2, 500)))
    vehicle = Vehicle(speed_mps=12.0, model="multicopter")
    planner = make_planner(env, vehicle, Sensor(range_m=1.0), None, StopCondition(max_time_s=30))
    assert fence_kept(env, planner) == 0


def test_islands_are_refused_naming_the_count() -> None:
    islands = {"type": "MultiPolygon", "coordinates": [[sq(0, 0, 30, 30)], [sq(50, 0, 80, 30)]]}
    with pytest.raises(InvalidInputError) as exc:
        Environment.from_geojson(islands)
    assert exc.value.field == "area" and "2 separate polygons" in exc.value.reason
    with pytest.raises(InvalidInputError, match="holds no polygon"):
        Environment.from_geojson({"type": "FeatureCollection", "features": []})


# ------------------------------------------------------------ lon/lat vs local metres
def test_lonlat_given_as_metres_is_refused() -> None:
    with pytest.raises(InvalidInputError) as exc:
        Environment.from_geojson(LONLAT)
    assert exc.value.field == "area" and "WGS84" in exc.value.reason


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_are_not_taken_for_degrees(name: str) -> None:
    check_local_frame(get_preset(name).area)


@pytest.mark.parametrize(
    "ring",
    [sq(0, 0, 1.5, 1.5), sq(0, 0, 0.3, 0.3), sq(-90, 10, 90, 20), sq(8, 47, 9, 48)],
    ids=["1.5m", "0.3m-at-origin", "wide", "one-degree"],
)
def test_small_or_wide_metre_areas_pass_the_degree_check(ring: list[list[float]]) -> None:
    check_local_frame(polygons_from_geojson(polygon(ring), "area")[0])


# ------------------------------------------------------------------- bad positions
@pytest.mark.parametrize(
    ("coords", "words"),
    [
        ([[["0", "0"], ["50", "0"], ["50", "50"], ["0", "0"]]], "must be numbers"),
        ([[[True, 0], [50, 0], [50, 50], [0, 0]]], "must be numbers"),
        ([[[0, 0], [math.nan, 0], [50, 50], [0, 0]]], "finite"),
        ([[[0, 0], [math.inf, 0], [50, 50], [0, 0]]], "finite"),
        ([[[0, 0, 0, 0], [50, 0], [50, 50], [0, 0]]], "a position must be"),
        ([[0, 0], [50, 0], [50, 50], [0, 0]], "expected a list"),  # one level short
        (5, "expected a list"),
        ([[[0, 0], [50, 0]]], "malformed"),
    ],
    ids=["strings", "bool", "nan", "inf", "4-values", "flat", "number", "2-points"],
)
def test_bad_positions_name_the_area(coords: Any, words: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # NaN no longer reaches shapely's RuntimeWarning
        with pytest.raises(InvalidInputError) as exc:
            Environment.from_geojson({"type": "Polygon", "coordinates": coords})
    assert exc.value.field == "area" and words in exc.value.reason


_json = st.recursive(
    st.none() | st.booleans() | st.integers(-100, 100) | st.floats() | st.text(max_size=3),
    lambda inner: st.lists(inner, max_size=5),
    max_leaves=30,
)


@hsettings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["Polygon", "MultiPolygon", "Feature", "Point", None]),
    coords=_json,
)
def test_any_json_is_polygons_or_invalid_input(kind: Any, coords: Any) -> None:
    obj = {"type": kind, "coordinates": coords, "geometry": {"coordinates": coords}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            Environment.from_geojson(obj)
        except InvalidInputError:
            pass


# -------------------------------------------------------------- obstacles and start
def test_obstacles_covering_a_geojson_area_are_one_error() -> None:
    with pytest.raises(InvalidInputError) as exc:  # was shapely's ValueError
        Environment.from_geojson(SQUARE, polygon(sq(-10, -10, 60, 60)))
    assert exc.value.field == "obstacles"


def test_area_too_small_for_the_offset_names_the_area() -> None:
    env = Environment.from_geojson(polygon(sq(0, 0, 0.5, 0.5)))
    with pytest.raises(InvalidInputError) as exc:
        make_planner(env)
    assert exc.value.field == "area" and "too small" in exc.value.reason


def test_overlapping_obstacles_and_boundary_start_keep_the_fence() -> None:
    obstacles = {
        "type": "FeatureCollection",
        "features": [feature(polygon(sq(10, 10, 30, 30))), feature(polygon(sq(20, 20, 40, 40)))],
    }
    env = Environment.from_geojson(SQUARE, obstacles, start_ne=(0.0, 25.0))  # on the edge
    planner = make_planner(env, None, None, None, StopCondition(max_time_s=120.0))
    assert fence_kept(env, planner) == 0


# ------------------------------------------------------------ unreachable targets
def _split_planner(stop: StopCondition, sensor: Sensor | None = None) -> Any:
    env = Environment.from_geojson(SQUARE, SPLIT)
    return make_planner(env, None, sensor, PlannerConfig(), stop)


def test_target_beyond_the_starts_part_is_refused() -> None:
    planner = _split_planner(StopCondition(target_coverage=0.9))
    with pytest.raises(InvalidInputError) as exc:
        check_target_reachable(planner)
    assert exc.value.field == "stop.target_coverage" and "0.500" in exc.value.reason
    check_target_reachable(_split_planner(StopCondition(target_coverage=0.45)))
    check_target_reachable(_split_planner(StopCondition(target_coverage=0.9, max_time_s=10)))
    check_target_reachable(_split_planner(StopCondition(patrol=True)))


def test_reachable_bound_is_above_what_a_long_plan_covers() -> None:
    for sensor in (Sensor(range_m=1.0), Sensor(range_m=3.0, model="footprint")):
        planner = _split_planner(StopCondition(target_coverage=None, max_time_s=3000.0), sensor)
        bound = reachable_cells(planner)
        for _ in planner.blocks():
            pass
        assert planner.grid.covered_count <= bound < planner.grid.free_total


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_have_one_free_part(name: str) -> None:
    assert build_free_space(get_preset(name), 0.5, 0.5).parts == 1  # never refused


# ---------------------------------------------------------------------------- CLI
def test_cli_files_that_are_not_geojson(tmp_path: Path, capsys: Any) -> None:
    for name, content in [
        ("empty.geojson", ""),
        ("text.geojson", "hello {"),
        ("binary.geojson", b"\xff\xfe\x00garbage"),
    ]:
        rc, _, err = cli(capsys, "plan", "--quiet", "--area", write(tmp_path, name, content))
        one_line_error(rc, err, "--area", name)
    rc, _, err = cli(
        capsys,
        "plan",
        "--preset",
        "50m-0obs",
        "--profile",
        write(tmp_path, "p.json", b"\xff\xfe"),
    )
    one_line_error(rc, err, "--profile", "UTF-8")


@pytest.mark.parametrize(
    ("area", "obstacles", "words"),
    [
        (LONLAT, None, ("area", "WGS84")),
        ({"type": "MultiPolygon", "coordinates": [[sq(0, 0, 9, 9)], [sq(20, 0, 29, 9)]]}, None,
         ("area", "islands")),
        (SQUARE, polygon(sq(-10, -10, 60, 60)), ("obstacles", "no free space")),
        (SQUARE, SPLIT, ("--target", "out of reach")),
    ],
    ids=["lonlat", "islands", "all-covered", "split"],
)  # fmt: skip
def test_cli_bad_areas_one_line(
    tmp_path: Path, capsys: Any, area: Any, obstacles: Any, words: tuple[str, ...]
) -> None:
    argv = ["plan", "--quiet", "--area", write(tmp_path, "a.geojson", area)]
    if obstacles is not None:
        argv += ["--obstacles", write(tmp_path, "o.geojson", obstacles)]
    rc, _, err = cli(capsys, *argv)
    one_line_error(rc, err, *words)


def test_cli_split_area_plans_with_a_time_limit(tmp_path: Path, capsys: Any) -> None:
    argv = ["plan", "--quiet", "--json", "--area", write(tmp_path, "a.geojson", SQUARE)]
    argv += ["--obstacles", write(tmp_path, "o.geojson", SPLIT), "--max-time", "20"]
    rc, out, _ = cli(capsys, *argv)
    assert rc == 0 and json.loads(out)["t_end_s"] == pytest.approx(20.0, abs=0.2)


def test_cli_analyze_unwritable_out_fails_before_computing(tmp_path: Path, capsys: Any) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    argv = ["analyze", "bifurcation", "--system", "logistic", "--param", "r"]
    rc, _, err = cli(capsys, *argv, "--range", "3", "4", "--steps", "3", "--out", f"{blocker}/x")
    one_line_error(rc, err, "--out")


def test_fly_samples_not_utf8(tmp_path: Path) -> None:
    from uavchaos.cli.fly import _read_samples

    path = tmp_path / "s.ndjson"
    path.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InvalidInputError, match="UTF-8"):
        list(_read_samples(path))


def test_tune_pick_with_tied_single_objective_trials() -> None:
    from uavchaos.tuning.study import _pick

    tied = [SimpleNamespace(values=[120.0], number=n) for n in (3, 1)]
    assert _pick(tied, "balanced").number == 1


# --------------------------------------------------------------------------- REST
P_LONLAT = {"kind": "polygon", "geojson": LONLAT}
BAD_BODIES: list[tuple[str, Any, list[Any]]] = [
    ("list", [1, 2], ["body"]),
    ("string", "hello", ["body"]),
    ("lonlat-as-ned", small_mission(area=P_LONLAT), ["body", "area"]),
    (
        "islands",
        small_mission(
            area={
                "kind": "polygon",
                "geojson": {
                    "type": "MultiPolygon",
                    "coordinates": [[sq(0, 0, 9, 9)], [sq(20, 0, 29, 9)]],
                },
            }
        ),
        ["body", "area"],
    ),
    (
        "bool-coordinates",
        small_mission(area={"kind": "polygon", "geojson": polygon([[True, 0], [9, 0], [9, 9]])}),
        ["body", "area"],
    ),
    (
        "split-target",
        small_mission(
            obstacles=[{"kind": "polygon", "geojson": polygon(sq(9, -5, 11, 25))}],
            stop={"target_coverage": 0.8},
        ),
        ["body", "stop", "target_coverage"],
    ),
    ("intruder-yes", small_mission(metrics={"learned_intruder": "yes"}), None),
    ("huge-number", small_mission(vehicle={"speed_mps": 1e308}), None),
]


def test_rest_bad_bodies_are_422_naming_the_field(tmp_path: Path) -> None:
    with client(tmp_path) as c:
        for name, body, loc in BAD_BODIES:
            r = c.post("/v1/missions", json=body)
            assert r.status_code == 422, (name, r.text)
            detail = r.json()["detail"][0]
            if loc is not None:
                assert detail["loc"] == loc, (name, detail)
        # the split area with a time limit is a mission
        body = small_mission(
            obstacles=[{"kind": "polygon", "geojson": polygon(sq(9, -5, 11, 25))}],
            stop={"max_time_s": 5.0},
        )
        r = c.post("/v1/missions", json=body)
        assert r.status_code == 201, r.text


def test_rest_unknown_query_and_slow_rates(tmp_path: Path) -> None:
    with client(tmp_path) as c:
        r = c.post("/v1/missions", json=small_mission(stop={"max_time_s": 5.0}))
        mid = r.json()["id"]
        wait_finished(c, mid)
        url = f"/v1/missions/{mid}/waypoints"
        for query, name in [("from=5", "from"), ("format=csv&limit=2", "format")]:
            r = c.get(f"{url}?{query}")
            assert r.status_code == 422
            assert r.json()["detail"][0]["loc"] == ["query", name]
        r = c.get("/v1/missions?foo=1")
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "foo"]
        assert c.get(f"{url}?rate_wps=1e-300&limit=1").status_code == 422
        # the slowest allowed pace does not wait after the last waypoint asked for
        r = c.get(f"{url}?rate_wps=0.001&limit=1")
        assert r.status_code == 200 and json.loads(r.text)["seq"] == 0
        with c.websocket_connect(f"/v1/missions/{mid}/ws?limit=1&rate_wps=1e-9") as ws:
            assert json.loads(ws.receive_text())["status"] == 422
        assert c.get(f"{url}?from_seq=2&limit=1").status_code == 200  # declared ones pass


def test_analyze_run_length_is_bounded(capsys: Any) -> None:
    rc, _, err = cli(capsys, "analyze", "lyapunov", "--system", "lorenz", "--t-s", "1e12")
    one_line_error(rc, err, "--t-s", "at most")  # it ran for ever


def test_invalid_input_errors_survive_a_process_pool() -> None:
    import pickle

    from uavchaos.errors import UnknownSystemError

    for exc in (InvalidInputError("planner.index", "bad"), UnknownSystemError("x", ["lorenz"])):
        back = pickle.loads(pickle.dumps(exc))  # broke analyze race --jobs 2 before
        assert type(back) is type(exc) and (back.field, back.reason) == (exc.field, exc.reason)
        assert str(back) == str(exc)


def test_serve_unusable_db_is_one_line(tmp_path: Path, capsys: Any) -> None:
    not_db = tmp_path / "plan.sqlite3"
    not_db.write_text("not a database")
    under_file = tmp_path / "file"
    under_file.write_text("")
    for db in (not_db, tmp_path, under_file / "x.sqlite3"):  # each was a traceback
        rc, _, err = cli(capsys, "serve", "--db", str(db), "--port", "0")
        one_line_error(rc, err, "--db")


def test_websocket_unknown_query_is_an_error_event(tmp_path: Path) -> None:
    with client(tmp_path) as c:
        mid = c.post("/v1/missions", json=small_mission(stop={"max_time_s": 5.0})).json()["id"]
        with c.websocket_connect(f"/v1/missions/{mid}/ws?from=3&limit=1") as ws:
            msg = json.loads(ws.receive_text())
        assert msg["event"] == "error" and msg["status"] == 422 and "'from'" in msg["detail"]
        with c.websocket_connect(f"/v1/missions/{mid}/ws?from_seq=0&limit=1") as ws:
            assert json.loads(ws.receive_text())["seq"] == 0


def test_flight_switches_are_json_booleans(tmp_path: Path) -> None:
    with client(tmp_path) as c:
        mid = c.post("/v1/missions", json=small_mission(stop={"max_time_s": 5.0})).json()["id"]
        for key in ("velocity_feedforward", "autopilot_limits", "shared_link"):
            body = {"connection": "udpin://127.0.0.1:1", key: "yes"}
            r = c.post(f"/v1/missions/{mid}/flights", json=body)  # refused before any link
            assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", key]


def test_metres_sent_as_wgs84_hint_at_the_frame(tmp_path: Path) -> None:
    from tests._service_fixtures import ORIGIN

    body = small_mission(frame="wgs84", origin=ORIGIN, area={"kind": "polygon", "geojson": SQUARE})
    with client(tmp_path) as c:
        r = c.post("/v1/missions", json=body)
    assert r.status_code == 422
    detail = r.json()["detail"][0]
    assert detail["loc"] == ["body", "area"] and "frame 'ned'" in detail["msg"]


def test_fly_samples_must_be_finite(tmp_path: Path) -> None:
    from uavchaos.cli.fly import _read_samples

    good = tmp_path / "good.ndjson"
    good.write_text(
        '{"t_s": 0, "north_m": 1, "east_m": 2, "down_m": -5}\n'
        '{"t_s": 0.1, "north_m": 1, "east_m": 2, "down_m": -5, "vn_mps": 1, "ve_mps": 0,'
        ' "an_mps2": 0, "ae_mps2": 0}\n'
    )
    plain, dynamic = list(_read_samples(good))
    assert (plain.north_m, plain.east_m) == (1.0, 2.0) and dynamic.vn_mps == 1.0
    bad = tmp_path / "bad.ndjson"
    bad.write_text('{"t_s": 0, "north_m": NaN, "east_m": 2, "down_m": -5}\n')
    with pytest.raises(InvalidInputError, match="record 1: values must be finite"):
        list(_read_samples(bad))
