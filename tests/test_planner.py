"""The standard planner: safety invariant, consistency with an independent coverage count,
determinism, laziness and stop conditions."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon, box

from uavchaos.bench.reference_coverage import coverage_by_sample
from uavchaos.cli import main
from uavchaos.errors import InvalidInputError
from uavchaos.planning.environment import Environment, get_preset
from uavchaos.planning.planner import Planner, PlannerConfig, make_planner
from uavchaos.planning.types import Sensor, StopCondition, Vehicle
from uavchaos.systems import FLOWS, MAPS, SYSTEMS

ALL_SYSTEMS = sorted(SYSTEMS)


def _index_for(name: str) -> int:
    return 1


def assert_safe(env: Environment, res, speed_mps: float) -> None:
    n, e = res.north_m, res.east_m
    bad = [k for k in range(len(n)) if not env.contains(float(n[k]), float(e[k]))]
    assert not bad, f"{len(bad)} samples outside the free area, first at {bad[0]}"
    dt = np.diff(res.t_s)
    dist = np.hypot(np.diff(n), np.diff(e))
    assert np.all(dt > 0), "time stamps must increase"
    assert np.max(dist / dt) <= 1.05 * speed_mps + 1e-9


@pytest.mark.parametrize("system", ALL_SYSTEMS)
@pytest.mark.parametrize("preset", ["50m-0obs", "50m-1obs", "50m-4obs", "50m-5obs"])
def test_every_system_on_every_50m_preset_is_safe_and_consistent(system, preset):
    env = get_preset(preset)
    planner = make_planner(
        env,
        config=PlannerConfig(system=system, index=_index_for(system)),
        stop=StopCondition(0.9, max_time_s=600.0),
    )
    res = planner.run()
    assert_safe(env, res, 1.0)
    # coverage recomputed independently (shapely) from the samples
    ref = coverage_by_sample(env, 1.0, res.north_m, res.east_m)
    assert np.max(np.abs(ref - res.coverage)) <= 0.01


def test_standard_arnold_reaches_90_percent_like_the_thesis_and_recount_agrees():
    env = get_preset("50m-0obs")
    res = make_planner(env, stop=StopCondition(0.9, max_time_s=30000.0)).run()
    t90 = res.time_to(0.9)
    assert t90 is not None
    assert 2250 < t90 < 3 * 6950  # above the 1 m-swath lower bound; thesis 6950 s
    ref = coverage_by_sample(env, 1.0, res.north_m, res.east_m)
    t90_ref = res.t_s[np.flatnonzero(ref >= 0.9)[0]]
    assert abs(t90_ref - t90) <= 0.01 * t90
    assert_safe(env, res, 1.0)


star_polygon = st.builds(
    lambda n, radii, cx, cy: Polygon(
        [
            (cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n))
            for k, r in enumerate(radii[:n])
        ]
    ),
    st.integers(3, 10),
    st.lists(st.floats(8.0, 40.0), min_size=10, max_size=10),
    st.floats(-20, 20),
    st.floats(-20, 20),
)


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    area=star_polygon,
    obstacles=st.lists(
        st.tuples(st.floats(-30, 30), st.floats(-30, 30), st.floats(0.5, 12), st.floats(0.5, 12)),
        max_size=4,
    ),
    start=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    system=st.sampled_from(ALL_SYSTEMS),
    seed=st.one_of(st.none(), st.integers(0, 2**31)),
    speed=st.floats(0.5, 12.0),
    sensor=st.sampled_from([Sensor(), Sensor(3.0, "footprint"), Sensor(4.0)]),
)
def test_safety_invariant_over_random_areas(area, obstacles, start, system, seed, speed, sensor):
    """No sample ever leaves the area or enters an obstacle; speed <= 1.05 v."""
    obs = tuple(box(x, y, x + w, y + h) for x, y, w, h in obstacles)
    c = area.centroid
    start_ne = (c.y + start[0] * 5, c.x + start[1] * 5)
    try:
        env = Environment(area, obs, start_ne)
        planner = make_planner(
            env,
            Vehicle(speed_mps=speed),
            sensor,
            PlannerConfig(system=system, index=1, seed=seed),
            StopCondition(0.95, max_time_s=120.0),
        )
    except InvalidInputError:
        assume(False)
        return
    res = planner.run()
    assert_safe(env, res, speed)
    # and the path between samples never cuts through an obstacle
    line = LineString(np.column_stack([res.east_m, res.north_m])) if len(res.t_s) > 1 else None
    if line is not None:
        for o in env.obstacles:
            assert not line.intersects(o.buffer(-1e-6))


def test_same_seed_same_bytes_different_seed_differs(tmp_path):
    outs = []
    for seed in (5, 5, 6):
        out = tmp_path / f"p{len(outs)}.ndjson"
        rc = main(
            [
                "plan",
                "--preset",
                "50m-1obs",
                "--seed",
                str(seed),
                "--max-time",
                "300",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        assert rc == 0
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    assert outs[0] != outs[2]


def test_seeded_initial_states_are_chaotic_and_reproducible():
    cfg = PlannerConfig(system="arnold", seed=11)
    a = make_planner(get_preset("50m-0obs"), config=cfg)
    b = make_planner(get_preset("50m-0obs"), config=cfg)
    assert np.array_equal(a.initial_state, b.initial_state)
    assert not np.array_equal(a.initial_state, np.array(FLOWS["arnold"].initial_state))
    assert a.chaotic in (True, None)


def test_blocks_are_lazy_and_a_patrol_runs_past_full_coverage():
    env = get_preset("50m-0obs")
    planner = make_planner(
        env, sensor=Sensor(range_m=5.0), stop=StopCondition(patrol=True, rearm_coverage=0.5)
    )
    gen = planner.blocks()
    first = next(gen)
    assert first.phase == "approach" and first.t_s[0] == 0.0
    assert planner.t_s < 10.0  # nothing beyond the approach has been computed
    total = 0
    for block in itertools.islice(gen, 60):
        total += len(block)
    assert planner.lap >= 1  # the coverage map was re-armed at least once
    assert planner.t_s > 0.0 and total > 0
    with pytest.raises(InvalidInputError):
        planner.run()


def test_stop_conditions():
    env = get_preset("50m-0obs")
    res = make_planner(env, stop=StopCondition(None, max_time_s=250.0)).run()
    assert 249.0 <= res.t_s[-1] <= 250.2
    res = make_planner(env, stop=StopCondition(0.2)).run()
    assert res.coverage[-1] >= 0.2 and res.coverage[-2] < 0.2
    assert res.time_to(0.2) == pytest.approx(res.t_s[-1])


def test_maps_drive_the_robot_at_constant_speed():
    env = get_preset("50m-0obs")
    for name in MAPS:
        res = make_planner(
            env,
            config=PlannerConfig(system=name, index=1),
            stop=StopCondition(None, max_time_s=50.0),
        ).run()
        steps = np.hypot(np.diff(res.north_m), np.diff(res.east_m))
        assert np.median(steps) == pytest.approx(0.1, rel=1e-6)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(system="nope"), "system"),
        (dict(index=4), "planner.index"),
        (dict(system="logistic", index=2), "planner.index"),
        (dict(seed=-1), "planner.seed"),
        (dict(eps=0.0), "planner.eps"),
        (dict(dt_s=math.nan), "planner.dt_s"),
        (dict(transit="lorenz"), "planner.transit"),
        (dict(techniques=("warp",)), "planner.techniques"),
        (dict(params={"zz": 1.0}), "params.zz"),
        (dict(params={"A": math.inf}), "params.A"),
    ],
)
def test_bad_planner_config_names_the_field(kwargs, field):
    with pytest.raises(InvalidInputError) as err:
        PlannerConfig(**kwargs)
    assert err.value.field == field


def test_cli_outputs_and_errors(tmp_path, capsys):
    csv = tmp_path / "p.csv"
    png = tmp_path / "p.png"
    rc = main(
        [
            "plan",
            "--preset",
            "50m-4obs",
            "--max-time",
            "200",
            "--out",
            str(csv),
            "--plot",
            str(png),
            "--quiet",
            "--json",
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    lines = csv.read_text().splitlines()
    assert lines[0] == "t_s,north_m,east_m,down_m"
    assert len(lines) - 1 == summary["samples"]
    assert png.stat().st_size > 10_000
    for argv in (
        ["plan", "--preset", "nowhere"],
        ["plan", "--preset", "50m-0obs", "--speed", "0"],
        ["plan", "--preset", "50m-0obs", "--out", str(tmp_path / "x.txt")],
        ["plan", "--area", str(tmp_path / "missing.geojson")],
        ["plan", "--preset", "50m-1obs", "--start", "25,25"],
        ["plan", "--preset", "50m-0obs", "--start", "a,b"],
        ["plan", "--preset", "50m-0obs", "--system", "lorenz", "--index", "7"],
        ["plan"],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "error" in err[0]


def test_cli_geojson_area(tmp_path, capsys):
    area = tmp_path / "a.geojson"
    obs = tmp_path / "o.geojson"
    area.write_text(
        json.dumps(
            {
                "type": "Feature",
                "properties": {},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [[[0, 0], [40, 0], [40, 30], [0, 30], [0, 0]]],
                },
            }
        )
    )
    obs.write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {},
                        "geometry": {
                            "type": "Polygon",
                            "coordinates": [[[10, 10], [20, 10], [20, 20], [10, 20], [10, 10]]],
                        },
                    }
                ],
            }
        )
    )
    out = tmp_path / "p.ndjson"
    rc = main(
        [
            "plan",
            "--area",
            str(area),
            "--obstacles",
            str(obs),
            "--start",
            "5,5",
            "--max-time",
            "300",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    env = Environment.from_geojson(
        json.loads(area.read_text()), json.loads(obs.read_text()), (5.0, 5.0)
    )
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert rows[0]["t_s"] == 0.0 and (rows[0]["north_m"], rows[0]["east_m"]) == (5.0, 5.0)
    assert all(env.contains(r["north_m"], r["east_m"]) for r in rows)


def test_bad_technique_option_is_a_field_error_not_a_traceback(capsys):
    with pytest.raises(InvalidInputError) as err:
        PlannerConfig(
            transit="logistic",
            techniques=("orientation", "zoning"),
            extra={"hit_threshold_step": "abc"},
        )
    assert err.value.field == "planner.extra.hit_threshold_step"
    argv = [
        "plan",
        "--preset",
        "50m-0obs",
        "--transit",
        "logistic",
        "--techniques",
        "orientation,scaling",
        "--extra",
        "scaling_f_per_m=abc",
        "--quiet",
    ]
    assert main(argv) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert main(["plan", "--preset", "50m-0obs", "--extra", "novalue", "--quiet"]) == 2


@pytest.mark.parametrize(
    ("key", "value", "reason"),
    [
        ("hit_rounds", 10**9, "must be in [1, 100]"),  # unbounded work
        ("frontier_chain", -5, "must be in [1, 100000]"),
        ("frontier_chain", 2.5, "must be an integer"),
        ("frontier_min_m", -1.0, "must be in [0, 100000]"),
        ("frontier_goal", "far", "must be one of deepest, nearest"),
        ("zone_full_density", 0.0, "must be in (0, 1]"),
        ("zone_skip_current", "yes", "must be true or false"),
        ("transit_sign", 2, "must be one of toward, 1, -1"),
        ("orientation_min_new_cells", -1, "must be in [0, 1000000000]"),
        ("scaling_mode", "auto", "must be one of fixed, sensor"),
        ("scaling_f_per_m", float("inf"), "must be a finite number"),
    ],
)
def test_technique_option_ranges_name_the_key(key, value, reason):
    with pytest.raises(InvalidInputError) as err:
        PlannerConfig(
            transit="logistic",
            techniques=("orientation", "chase", "scaling"),
            extra={key: value},
        )
    assert err.value.field == f"planner.extra.{key}"
    assert reason in err.value.reason


def test_cli_extra_options_reach_the_techniques(tmp_path, capsys):
    rc = main(
        [
            "plan",
            "--preset",
            "50m-1obs",
            "--transit",
            "logistic",
            "--techniques",
            "orientation,zoning",
            "--extra",
            "zone_policy=free-centroid",
            "--extra",
            "hit_rounds=2",
            "--max-time",
            "200",
            "--quiet",
            "--json",
        ]
    )
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["t_end_s"] >= 199.0


# ------------------------------------------------------------------------ checkpoints
@pytest.mark.parametrize(
    "over",
    [
        {},
        {"transit": "logistic", "techniques": ("orientation", "zoning", "scaling"), "c": 0.65,
         "f": 2.0},
        {"transit": "logistic", "techniques": ("orientation", "chase"), "c": 1.0,
         "block_steps": 301},
        {"system": "lorenz", "index": 3, "transit": "henon",
         "techniques": ("orientation", "frontier"), "c": 1.0},
    ],
)  # fmt: skip
@pytest.mark.parametrize("patrol", [False, True])
def test_a_checkpoint_continues_with_the_same_samples(over, patrol):
    import pickle

    stop = (
        StopCondition(patrol=True, rearm_coverage=0.3)
        if patrol
        else StopCondition(0.9, max_time_s=2500.0)
    )
    p = Planner(get_preset("50m-5obs"), config=PlannerConfig(seed=5, **over), stop=stop)
    made: list = []
    p.checkpoint_every_samples = 2500
    p.checkpoint_sink = lambda seq, c: made.append((seq, c))
    cols = []
    for b in p.blocks():
        cols.append(np.c_[b.t_s, b.north_m, b.east_m, b.coverage])
        if sum(len(x) for x in cols) > 20_000:
            break
    full = np.concatenate(cols)
    assert len(made) >= 3
    assert [s for s, _ in made] == sorted({s for s, _ in made})
    for seq, ckpt in made[::2]:
        for src in (ckpt.checkpoint(), pickle.loads(pickle.dumps(ckpt))):
            assert src.checkpoint_sink is None
            rest, n = [], 0
            for b in src.blocks():
                rest.append(np.c_[b.t_s, b.north_m, b.east_m, b.coverage])
                n += len(b)
                if seq + n >= len(full):
                    break
            got = np.concatenate(rest)[: len(full) - seq]
            assert len(got) > 0
            np.testing.assert_array_equal(got, full[seq : seq + len(got)])
    # a checkpoint continues once; the original planner is untouched by checkpointing
    with pytest.raises(RuntimeError):
        c = made[0][1]
        list(itertools.islice(c.blocks(), 1))
        list(itertools.islice(c.blocks(), 1))


def test_checkpoints_share_the_static_grid_sized_arrays():
    """A checkpoint copies the coverage state, not the zones or per-cell geometry."""
    import pickle

    from uavchaos.planning.environment import Environment

    env = Environment.rectangle(300.0, 300.0, start_ne=(5.0, 5.0))
    cfg = PlannerConfig(seed=1, transit="logistic", techniques=("orientation", "chase"), c=1.0)
    p = Planner(env, config=cfg, stop=StopCondition(max_time_s=300.0))
    made: list = []
    p.checkpoint_every_samples = 500
    p.checkpoint_sink = lambda seq, c: made.append(c)
    for _ in p.blocks():
        pass
    a, b = made[-1], made[-1].checkpoint()
    za, zb = a.techniques[1], b.techniques[1]
    assert za._zones is zb._zones
    assert za.frontier["inside"] is zb.frontier["inside"]
    assert a.grid.covered is not b.grid.covered
    assert a.grid.free is b.grid.free
    cells = a.grid.free.size
    assert len(pickle.dumps(a)) < 3 * cells + 200_000  # masks, not float arrays per cell
