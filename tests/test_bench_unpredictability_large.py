"""bench unpredictability on the 100 m and 200 m presets (issue 14): every planner row of
baselines.md / thesis.md there has a job with its report's sensor, options and cap; the
intruder sees the first ``--flight-cap-s`` seconds of each flight; bad values exit 2."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavchaos.bench import baselines as bl
from uavchaos.bench import thesis as th
from uavchaos.bench import unpredictability as U
from uavchaos.cli import main


def test_every_100m_and_200m_planner_row_has_a_job():
    specs = U.large_specs()
    presets = [p for p in bl.PRESETS if not p.startswith("50m")]
    assert sorted(set(presets)) == sorted(U.PRESETS_LARGE)
    n_base = sum(len(bl.preset_specs(p)) for p in presets)
    t3 = [r for r in th.read_table3() if r["area_m"] != "50"]
    assert sum(1 for s in specs if s.report == "baselines.md") == n_base == 3 * 8
    assert sum(1 for s in specs if s.report == "thesis.md") == len(t3) == 20
    jobs = U.large_jobs(U.PRESETS_LARGE, U.TRAIN_SEEDS, U.TEST_SEEDS, 6000.0)
    assert len(jobs) == len(specs)
    assert len({key for _, key, _, _ in jobs}) == len(jobs)  # one line per row
    # 100 m first (the bench runs its jobs in this order), then 200 m
    sizes = [int(job[0].split("m")[0]) for *_, job in jobs]
    assert sizes == sorted(sizes) and set(sizes) == {100, 200}
    # each job flies its report's options: the thesis' hit threshold beyond 50 m
    for s in specs:
        if s.report == "thesis.md":
            assert s.cfg["hit_threshold"] == 100
            assert s.cap_s == th.CAP_S[int(s.preset.split("m")[0])]
        else:
            assert s.cfg["baseline"] in ("boustrophedon", "random", "levy")
    # the seed split is the 50 m rows' one, disjoint
    for *_, job in jobs:
        assert job[2] == tuple(range(11, 22)) and job[3] == tuple(range(1, 11))
        assert not set(job[2]) & set(job[3])


def test_the_sensor_is_the_reports_per_row():
    specs = U.large_specs()
    by_row = {}
    for i, row in enumerate(th.read_table3()):
        if row["area_m"] != "50":
            spec = th.row_spec(i, row)
            by_row.setdefault((spec.preset, float(row["sensing_range_m"])), 0)
            by_row[(spec.preset, float(row["sensing_range_m"]))] += 1
    got = {}
    for s in specs:
        if s.report == "thesis.md":
            got[(s.preset, s.sensing_m)] = got.get((s.preset, s.sensing_m), 0) + 1
            assert f"sensing {s.sensing_m:g} m" in s.row
    assert got == by_row
    # 100 m: 1 m everywhere; 200 m: 1 m and the thesis' 4 m rows; baselines: 1 m
    assert {s.sensing_m for s in specs if s.preset.startswith("100m")} == {1.0}
    assert {s.sensing_m for s in specs if s.preset.startswith("200m")} == {1.0, 4.0}
    assert {s.sensing_m for s in specs if s.report == "baselines.md"} == {1.0}
    # the same options with another sensor are another configuration (its own job)
    jobs = U.large_jobs(["200m-0obs"], U.TRAIN_SEEDS, U.TEST_SEEDS, 6000.0)
    keys = {U._key(job) for *_, job in jobs}
    assert len(keys) == len(jobs)
    assert any("|sensor 4 m|" in k for k in keys) and any("|sensor 1 m|" in k for k in keys)


def test_cache_keys_of_the_50m_rows_are_unchanged():
    job = ("50m-0obs", "standard Arnold", U.TRAIN_SEEDS, U.TEST_SEEDS)
    assert U._key(job) == "50m-0obs|standard Arnold|11-21|1-10"
    big = ("200m-5obs", "random walk", U.TRAIN_SEEDS, U.TEST_SEEDS, 1.0, 6000.0, 2e5)
    assert U._key(big) == "200m-5obs|random walk|11-21|1-10|sensor 1 m|cap 200000 s|first 6000 s"


def test_observed_is_the_first_part_of_the_whole_flight():
    from uavchaos.planning.types import StopCondition

    env = U.environment("50m-5obs")
    stop = StopCondition(0.9, max_time_s=U.CAP_S)
    part = U._observed(U._planner(env, {"baseline": "levy"}, 3, stop), 700.0, whole=False)
    p = U._planner(env, {"baseline": "levy"}, 3, stop)
    again = U._observed(p, 700.0, whole=True)
    assert part.t_s[-1] <= 700.0 < part.t_s[-1] + 1.0
    np.testing.assert_array_equal(part.t_s, again.t_s)
    np.testing.assert_array_equal(part.north_m, again.north_m)
    assert p.times_to_target[0.9] > 700.0  # the whole flight was planned on


def test_a_200m_row_with_the_4m_sensor_is_scored_on_its_first_seconds():
    from uavchaos.planning.baselines import lower_bound_s
    from uavchaos.planning.environment import get_preset
    from uavchaos.planning.types import Sensor, Vehicle

    jobs = U.large_jobs(["200m-5obs"], (11, 12), (1,), 600.0)
    job = next(
        j for _, key, _, j in jobs if key.endswith("Table 3: arnold none, index 3, sensing 4 m")
    )
    row = U.run_one(job)
    assert row.sensing_m == 4.0 and row.observed_s == 600.0 and row.cap_s == th.CAP_S[200]
    bound = lower_bound_s(get_preset("200m-5obs"), Sensor(4.0), Vehicle(speed_mps=1.0), 0.9)
    assert row.bound_s == pytest.approx(bound)
    # trained on two flights of 600 s (less the 30 s lag and the 60 s horizon) ...
    assert row.score["train_seeds"] == [11, 12] and row.score["test_seeds"] == [1]
    assert 0 < row.score["train_rows"] <= 2 * 600
    # ... while t90 is that of the whole test flight (the thesis' ~37,000 s median)
    assert 600.0 < row.t90_s[0] < th.CAP_S[200] and math.isfinite(row.t90_s[0])
    with pytest.raises(ValueError, match="both the training and test"):
        U.run_one((*job[:2], (1, 12), (1,), *job[4:]))


def _row(area: str, ratio: float, **kw) -> U.Row:
    score = {"horizons": [{"horizon_s": h, "error_m": 10.0 * ratio, "stay_m": 10.0,
                           "error_over_stay": ratio, "learner": "hgb"}
                          for h in (10.0, 30.0, 60.0)]}  # fmt: skip
    t90 = [20_000.0, 22_000.0, 28_000.0, 30_000.0]
    return U.Row(area, "x", t90, 9_000.0, score, (1.0, 2.0, 3.0), 50.0, **kw)


def test_the_large_report_lists_rows_by_area_and_what_is_missing():
    jobs = U.large_jobs(["100m-0obs", "200m-0obs"], U.TRAIN_SEEDS, U.TEST_SEEDS, 6000.0)
    sweep100 = next(j for j in jobs if j[1] == "100m-0obs|boustrophedon sweep")
    sweep200 = next(j for j in jobs if j[1] == "200m-0obs|boustrophedon sweep")
    rows = {
        U._key(sweep100[3]): _row("100m-0obs", 0.25, observed_s=6000.0, cap_s=1e7),
        U._key(sweep200[3]): _row("200m-0obs", 0.125, observed_s=6000.0, cap_s=1e7),
        "50m-0obs|boustrophedon sweep": _row("50m-0obs", 0.5),
    }
    cross = [("baselines.md", "50m-0obs|boustrophedon sweep", "boustrophedon sweep")]
    text = U.large_report(rows, jobs, cross, 6000.0)
    want = ("| baselines.md | boustrophedon sweep | 100m-0obs | 1 | - | 25,000 [20,000, 28,000] "
            "| 2.78 | 0.24 | 2.5 | 10.0 | **0.25** | 0.25 / 0.25 | 3.0 |")  # fmt: skip
    assert want in text
    assert "first 6,000 s of each flight" in text
    assert "| baselines.md boustrophedon sweep | 0.50 (1) | 0.25 (1) | 0.12 (1) |" in text
    assert (
        "Not scored (did not fit in the run's time): baselines.md random walk (100m-0obs);" in text
    )
    assert "thesis.md Table 3: arnold none, index 3, sensing 4 m (200m-0obs)" in text


@pytest.mark.parametrize("bad", ["0", "-5", "599", "nan", "inf", "x"])
def test_a_bad_flight_cap_exits_2(bad, capsys, tmp_path):
    argv = ["bench", "unpredictability", "--no-run", "--cache", "", "--out",
            str(tmp_path / "u.md"), "--flight-cap-s", bad]  # fmt: skip
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse: not a number
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "--flight-cap-s" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "u.md").exists()


def test_an_unknown_large_preset_exits_2(capsys, tmp_path):
    argv = ["bench", "unpredictability", "--no-run", "--cache", "", "--out",
            str(tmp_path / "u.md"), "--large-presets", "100m-0obs,50m-0obs"]  # fmt: skip
    assert main(argv) == 2
    assert "--large-presets: unknown preset '50m-0obs'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("presets", "seconds", "want"),
    [
        ("100m-0obs", "6000", "--cap-check-s"),  # the table's own cap
        ("100m-0obs", "10", "--cap-check-s"),
        ("100m-0obs", "forever", "--cap-check-s"),
        ("50m-0obs", "whole", "--cap-check-presets: unknown preset"),
    ],
)
def test_a_bad_cap_check_exits_2(presets, seconds, want, capsys, tmp_path):
    argv = ["bench", "unpredictability", "--no-run", "--cache", "", "--out",
            str(tmp_path / "u.md"), "--cap-check-presets", presets,
            "--cap-check-s", seconds]  # fmt: skip
    assert main(argv) == 2
    assert want in capsys.readouterr().err
    argv[argv.index("--cap-check-presets") + 1 :] = ["200m-0obs", "--large-presets", "100m-0obs"]
    assert main(argv) == 2
    assert "must be among --large-presets" in capsys.readouterr().err


def test_the_cap_check_compares_the_same_rows_on_two_observed_lengths():
    large = U.large_jobs(["100m-0obs"], U.TRAIN_SEEDS, U.TEST_SEEDS, 6000.0)
    check = U.large_jobs(["100m-0obs"], U.TRAIN_SEEDS, U.TEST_SEEDS, math.inf)
    assert U._key(check[0][3]).endswith("|whole flight")
    assert {U._key(j) for *_, j in large}.isdisjoint({U._key(j) for *_, j in check})
    rows = {
        U._key(large[0][3]): _row("100m-0obs", 0.25, observed_s=6000.0),
        U._key(check[0][3]): _row("100m-0obs", 0.5, observed_s=math.inf),
    }
    text = U.cap_check_report(rows, large, check, 6000.0, math.inf)
    assert (
        "| baselines.md | boustrophedon sweep | 100m-0obs | 25,000 | 0.25 | 0.50 | +0.25 |" in text
    )
    assert "moves by +0.25 to +0.25" in text
    assert "A row took 50-50 s on the first 6,000 s and 50-50 s on whole flights" in text
    assert (
        "Not scored (did not fit in the run's time): baselines.md random walk (100m-0obs)" in text
    )
