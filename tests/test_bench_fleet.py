"""``uavchaos bench fleet`` smoke test: tiny settings, every planner, the report's parts."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uavchaos.bench import fleet as bench
from uavchaos.cli import main
from uavchaos.planning.fleet import STRATEGIES, Deconfliction


def test_bench_fleet_smoke(tmp_path, monkeypatch, capsys):
    # a small preset with a coarse sensor keeps every run to a fraction of a second
    monkeypatch.setattr(bench, "FIELDS", {"50m-0obs": (5.0, "thesis")})
    monkeypatch.setattr(bench, "TAUS_S", (30.0, 120.0))
    out = tmp_path / "fleet.md"
    argv = ["bench", "fleet", "--seeds", "1", "--fields", "50m-0obs", "--vehicles", "1,2",
            "--window", "300", "--workers", "1", "--cache", "", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    text = out.read_text()
    # every registered strategy (rays, judged; chase) and both baselines ran, for N = 1 and 2
    for s in STRATEGIES:
        assert f"| 50m-0obs | rays {s} | 2 |" in text
        assert f"| 50m-0obs | chase {s}" in text
    for name in ("sweeps", "random walks"):
        assert f"| 50m-0obs | {name} | 2 |" in text
    assert "Separation violations over every run" in text and "**0**" in text
    assert "P_D(30 s) mean / observing" in text and "Claim: the chaotic fleet" in text
    assert (tmp_path / "figures" / "fleet_t90.png").stat().st_size > 0
    assert (tmp_path / "figures" / "fleet_pd.png").stat().st_size > 0
    assert "| 50m-0obs | rays partition (fixed windows) | 2 |" in text
    # the earlier window exponent's row, for the reader (the default is the bench's choice)
    assert bench.default_exponent() != bench.EARLIER_EXPONENT
    assert "| 50m-0obs | rays partition (windows p=0.5) | 2 |" in text
    assert "runs to do" in capsys.readouterr().out


def test_rows_that_fly_one_fleet_are_one_run_and_old_cache_keys_keep_their_exponent(tmp_path):
    import pickle

    p = bench.default_exponent()
    flown = bench.flown_job
    job = ("f", "rays partition", 4, 1, 3600.0)
    assert flown(job)[1] == f"rays partition (windows p={p:g})"
    assert flown(("f", f"rays partition (windows p={p:g})", 4, 1, 3600.0)) == flown(job)
    assert flown(("f", "rays partition (windows p=0.5)", 4, 1, 3600.0))[1] == (
        "rays partition (windows p=0.5)"
    )
    # one vehicle flies the config's window whatever the row; shared keeps it too
    for row in ("rays partition (fixed windows)", "rays partition (windows p=1)"):
        assert flown(("f", row, 1, 1, 3600.0))[1] == "rays partition"
    assert flown(("f", "rays shared", 8, 1, 3600.0))[1] == "rays shared"
    assert bench.parse_planner("rays partition (windows p=1.5)") == ("rays", "partition", "scaled")
    assert bench.row_exponent("rays partition (windows p=1.5)") == 1.5
    assert bench.primary_names(["rays partition", "rays partition (windows p=0.5)"]) == [
        "rays partition"
    ]
    # a cache written before the exponent was an option: its scaled partition runs at
    # N > 1 flew the square root, and are served as that row, not as today's default
    run = bench.FleetRun("f", "rays partition", 4, 1, 123.0, {}, 0, None, True, 1, 1.0, 0.0)
    one = dataclasses.replace(run, vehicles=1, first_lap_s=400.0)
    cache = tmp_path / "fleet.pkl"
    cache.write_bytes(pickle.dumps({"f|rays partition|4|1|3600": run,
                                    "f|rays partition|1|1|3600": one}))  # fmt: skip
    jobs = [("f", "rays partition (windows p=0.5)", 4, 1, 3600.0),
            ("f", "rays partition", 1, 1, 3600.0),
            ("f", "rays partition (fixed windows)", 1, 1, 3600.0),
            ("f", "rays partition", 4, 1, 3600.0)]  # fmt: skip
    got = bench.run_jobs(jobs, 1, cache, no_run=True)
    assert got[bench._key(jobs[0])].first_lap_s == 123.0
    assert got[bench._key(jobs[0])].planner == "rays partition (windows p=0.5)"
    assert bench._key(jobs[3]) not in got  # today's default was never flown
    assert got[bench._key(jobs[1])].first_lap_s == got[bench._key(jobs[2])].first_lap_s == 400.0
    assert "copy_of" not in got[bench._key(jobs[1])].extra  # counted once
    assert "copy_of" in got[bench._key(jobs[2])].extra


def test_bench_fleet_window_exponents_chooses_by_the_goal(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench, "FIELDS", {"50m-0obs": (5.0, "thesis")})
    out = tmp_path / "w.md"
    argv = ["bench", "fleet", "--window-exponents", "0.5,3", "--seeds", "1", "--fields",
            "50m-0obs", "--vehicles", "1,2", "--workers", "1", "--cache", "", "--out",
            str(out)]  # fmt: skip
    assert main(argv) == 0
    text = out.read_text()
    assert "| 50m-0obs | 2 |" in text and "| p = 0.5 | p = 3 |" in text
    assert "The bench's choice: **p = " in text
    assert "Check: the shipped default planner" in text
    for bad in (["--window-exponents", "5"], ["--window-exponents", "x"],
                ["--window-exponents", "1", "--planners", "sweeps"]):  # fmt: skip
        assert main(["bench", "fleet", "--cache", "", *bad]) == 2
        err = capsys.readouterr().err
        assert "--window-exponents" in err and len(err.strip().splitlines()) == 1


def test_exponent_choice_goal_first_then_geometric_mean():
    def run(name: str, n: int, t: float) -> bench.FleetRun:
        return bench.FleetRun("f", name, n, 1, t, {}, 0, None, True, 1, 1.0, 0.0)

    rs = [run("rays partition", 1, 800.0)]
    # p = 1 meets the goal at N = 2 and 4 (goal 500 and 250 s); p = 2 is faster at N = 2
    # but misses at N = 4; p = 3 meets both, slower than p = 1
    for p, t2, t4 in ((1.0, 480.0, 240.0), (2.0, 420.0, 260.0), (3.0, 490.0, 245.0)):
        rs += [run(f"rays partition (windows p={p:g})", 2, t2),
               run(f"rays partition (windows p={p:g})", 4, t4)]  # fmt: skip
    results = {str(k): r for k, r in enumerate(rs)}
    table, choice = bench.exponent_choice(results, ["f"], [1, 2, 4], [1.0, 2.0, 3.0])
    assert table[2.0][:2] == (1, 2) and table[1.0][:2] == (2, 2)
    assert table[1.0][2] == pytest.approx(math.sqrt(2 * 480 / 800 * 4 * 240 / 800))
    assert choice == 1.0


def test_bench_fleet_bad_flags_exit_2(capsys):
    for flags, word in ((["--fields", "nope"], "--fields"), (["--vehicles", "0"], "--vehicles"),
                        (["--vehicles", "a"], "--vehicles"), (["--window", "10"], "--window"),
                        (["--planners", "x"], "--planners")):  # fmt: skip
        assert main(["bench", "fleet", "--cache", "", *flags]) == 2
        assert word in capsys.readouterr().err


def test_merge_streams_is_time_ordered_and_complete():
    a = iter(
        [(np.array([0.0, 1.0, 2.0]), *([np.zeros(3)] * 3)), (np.array([5.0]), *[np.ones(1)] * 3)]
    )
    b = iter([(np.array([0.5, 1.0, 4.0, 9.0]), *([np.full(4, 2.0)] * 3))])
    blocks = list(bench.merge_streams([a, b]))
    t = np.concatenate([x[0] for x in blocks])
    v = np.concatenate([x[1] for x in blocks])
    assert t.tolist() == [0.0, 0.5, 1.0, 1.0, 2.0, 4.0, 5.0, 9.0]
    assert v.tolist() == [0, 1, 0, 1, 0, 1, 0, 1]


def test_separation_counts_violations():
    dc = Deconfliction("horizontal", separation_m=5.0)
    t = np.array([0.0, 1.0])
    close = [(t, np.zeros(2), np.zeros(2), np.zeros(2)), (t, np.array([10.0, 3.0]), np.zeros(2),
                                                             np.zeros(2))]  # fmt: skip
    bad, closest, _ = bench.separation(close, dc, [], [])
    assert bad > 0 and closest == pytest.approx(3.0)
    layered = [close[0], (t, close[1][1], close[1][2], np.full(2, -5.0))]
    bad, closest, _ = bench.separation(layered, Deconfliction("layers"), [], [])
    assert bad == 0 and closest is None


def test_bench_fleet_diagnose_reports_every_vehicle(monkeypatch, capsys):
    monkeypatch.setattr(bench, "FIELDS", {"50m-0obs": (5.0, "thesis")})
    assert main(["bench", "fleet", "--diagnose", "50m-0obs:2", "--seeds", "1", "--cache", ""]) == 0
    text = capsys.readouterr().out
    for row in ("rays partition", "rays partition (fixed windows)"):
        assert f"### 50m-0obs, N = 2, {row}" in text
    # two vehicles, each starting in its own part; the scaled window is shorter
    assert text.count("| yes |") == 4
    assert "| 0 | " in text and "| 1 | " in text and "| 301 |" in text
    assert main(["bench", "fleet", "--diagnose", "50m-0obs:x", "--cache", ""]) == 2
    assert "--diagnose" in capsys.readouterr().err


def test_bench_fleet_diagnose_flies_the_variants(monkeypatch, capsys):
    """A variant row (``rounded``: rays with ``ray_fillet_m`` auto) is flown only when
    ``--diagnose`` names it, with its options; the bench itself refuses it."""
    monkeypatch.setattr(bench, "FIELDS", {"50m-0obs": (5.0, "thesis")})
    seen = []
    real = bench._setup

    def spy(*args, **kw):
        env, sensor, fp = real(*args, **kw)
        seen.append(dict(fp.config.extra))
        return env, sensor, fp

    monkeypatch.setattr(bench, "_setup", spy)
    argv = ["bench", "fleet", "--diagnose", "50m-0obs:2", "--seeds", "1", "--cache", ""]
    assert main([*argv, "--planners", "rounded partition"]) == 0
    assert "### 50m-0obs, N = 2, rounded partition" in capsys.readouterr().out
    assert seen and all(e.get("ray_fillet_m") == "auto" for e in seen)
    assert main(["bench", "fleet", "--planners", "rounded partition", "--cache", ""]) == 2
    assert "--planners" in capsys.readouterr().err
    seen.clear()
    assert main([*argv, "--planners", "rays partition", "--extra", "ray_candidates=8"]) == 0
    assert "### 50m-0obs, N = 2, rays partition + ray_candidates=8" in capsys.readouterr().out
    assert seen and all(e.get("ray_candidates") == 8 for e in seen)
    for bad in (["--extra", "ray_candidatez=8"], ["--extra", "ray_candidates=0"]):
        assert main([*argv, *bad]) == 2
        err = capsys.readouterr().err
        assert "--extra ray_candidat" in err and len(err.strip().splitlines()) == 1
    assert main(["bench", "fleet", "--extra", "ray_candidates=8", "--cache", ""]) == 2
    assert "only with --diagnose" in capsys.readouterr().err


def test_the_fleet_frontier_puts_each_row_against_the_sweeps_time_and_observing_pd(tmp_path):
    from uavchaos.bench import fleet as bf

    def run(planner: str, n: int, seed: int, t90: float | None, pd: float) -> bf.FleetRun:
        scores = {"detection": {"60": {"mean": 0.5, "observing": pd}}}
        return bf.FleetRun("200m-0obs", planner, n, seed, t90, scores, 0, None, True, 1, 1.0, 0.0)

    results = {
        "a": run("sweeps", 2, 1, 100.0, 0.05),
        "b": run("sweeps", 2, 2, 120.0, 0.07),
        "c": run("rays partition", 2, 1, 90.0, 0.2),
        "d": run("rays partition", 2, 2, 130.0, 0.4),
        "e": run("random walks", 2, 1, None, 0.6),
        "f": run("rays partition (fixed windows)", 2, 1, 50.0, 0.9),
    }
    names = ["rays partition", "rays partition (fixed windows)", "sweeps", "random walks"]
    md = bf.frontier(results, ["200m-0obs"], [2], names, tmp_path)
    rows = [ln for ln in md.splitlines() if ln.startswith("| 200m-0obs")]
    # medians: rays 110 s over the sweeps' 110 s, P_D 0.3; fixed windows left out;
    # a row that never reaches 90 % keeps its P_D and says so
    assert rows == [
        "| 200m-0obs | 2 | rays partition | 110 | 1.00 | 0.300 |",
        "| 200m-0obs | 2 | sweeps | 110 | 1.00 | 0.060 |",
        "| 200m-0obs | 2 | random walks | - | not reached | 0.600 |",
    ]
    assert (tmp_path / "fleet_frontier.png").stat().st_size > 0


def test_bench_unpredictability_draws_the_fleet_frontier_from_the_fleet_cache(tmp_path):
    import pickle

    from uavchaos.bench import fleet as bf
    from uavchaos.bench import unpredictability as bu

    assert "Not drawn" in bu.fleet_section(tmp_path / "none.pkl", tmp_path)
    scores = {"detection": {"60": {"mean": 0.5, "observing": 0.25}}}
    runs = {
        bf._key(bf.flown_job(("200m-0obs", p, 4, s, bf.WINDOW_S))): bf.FleetRun(
            "200m-0obs", p, 4, s, t, scores, 0, None, True, 1, 1.0, 0.0
        )
        for p, t in (("sweeps", 400.0), ("rays partition", 420.0))
        for s in range(1, 6)
    }
    cache = tmp_path / "fleet.pkl"
    cache.write_bytes(pickle.dumps(runs))
    md = bu.fleet_section(cache, tmp_path)
    assert "for the rows of [fleet.md](fleet.md)" in md
    assert "| 200m-0obs | 4 | rays partition | 420 | 1.05 | 0.250 |" in md
