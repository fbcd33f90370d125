"""``uavchaos bench fleet`` smoke test: tiny settings, every planner, the report's parts."""

from __future__ import annotations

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
    assert "runs to do" in capsys.readouterr().out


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
        bf._key(("200m-0obs", p, 4, s, bf.WINDOW_S)): bf.FleetRun(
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
