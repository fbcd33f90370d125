"""The benches that measure the ``unpredictability`` levels (issue 14): their rows are
the levels' options exactly, and bench unpredictability's cross table scores every
planner row of baselines.md / thesis.md with the options those benches run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavchaos.bench import flight, unpredictability
from uavchaos.bench import thesis as th
from uavchaos.cli import CLIError
from uavchaos.planning.levels import LEVELS


def test_bench_flight_flies_every_level_option_for_option():
    specs = flight.planner_specs()
    assert set(flight.LEVEL_ROWS) == set(LEVELS) - {"none"}
    for level, row in flight.LEVEL_ROWS.items():
        assert unpredictability._same(specs[row], LEVELS[level]), level
    # the rays row (cached before the levels) is the fast level
    assert flight.LEVEL_ROWS["fast"] == "rays (1000 legs, 64 chaotic headings)"


def test_planner_names_may_hold_commas():
    specs = flight.planner_specs()
    got = flight._names("chase, 30 legs,standard Arnold," + flight.LEVEL_ROWS["fast"], specs)
    assert got == ["chase, 30 legs", "standard Arnold", flight.LEVEL_ROWS["fast"]]
    with pytest.raises(CLIError, match="unknown planner"):
        flight._names("standard Arnold,no such planner", specs)


def test_the_cross_table_names_every_50m_row_with_its_own_options():
    rows = unpredictability.cross_specs()
    t3 = [r for r in th.read_table3() if r["area_m"] == "50"]
    assert sum(1 for r in rows if r[1].startswith("Table 3:")) == len(t3)
    assert sum(1 for r in rows if r[0] == "baselines.md") == 7 * 4
    jobs = {key: name for _, key, name in unpredictability.cross_jobs(unpredictability.PRESETS_50)}
    assert len(jobs) == len(rows)
    # a row that is a reported planner option for option reuses its result ...
    assert jobs["50m-0obs|Table 3: arnold none, index 3"] == "standard Arnold"
    assert jobs["50m-0obs|past the thesis: frontier chase, 30 legs"] == "chase (30 legs)"
    # ... and one that differs (the thesis' index 2 on 50m-5obs) is scored on its own
    name = jobs["50m-5obs|Table 3: arnold none, index 2"]
    assert name != "standard Arnold"
    specs = unpredictability.all_specs()
    assert specs[name]["index"] == 2
    # every configuration is scored once, and is a valid planner
    names = list(specs)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            assert not unpredictability._same(specs[a], specs[b]), (a, b)


def test_the_cross_report_lists_what_is_missing():
    score = {"horizons": [{"horizon_s": h, "error_m": 5.0, "stay_m": 10.0,
                           "error_over_stay": 0.5, "learner": "hgb"}
                          for h in (10.0, 30.0, 60.0)]}  # fmt: skip
    row = unpredictability.Row("50m-0obs", "standard Arnold", [4000.0, 5000.0, 6000.0, math.inf],
                               2000.0, score, (1.0, 2.0, 3.0), 0.0)  # fmt: skip
    cross = [("baselines.md", "50m-0obs|standard Arnold", "standard Arnold"),
             ("thesis.md", "50m-5obs|Table 3: arnold none, index 2", "x")]  # fmt: skip
    text = unpredictability.cross_report({"50m-0obs|standard Arnold": row}, cross)
    want = "| baselines.md | standard Arnold | 50m-0obs | - | 5,500 [4,000, 6,000] | 2.75 |"
    assert want + " 5.0 | 10.0 |" in text
    assert "**0.50**" in text
    assert "Not computed yet: thesis.md Table 3: arnold none, index 2 (50m-5obs)." in text
    assert np.isclose(float(np.median(row.t90_s)) / row.bound_s, 2.75)


def test_bench_flight_scores_the_levels_at_more_speeds(monkeypatch, tmp_path, capsys):
    """``--intruder-level-speeds``: the levels' rows get the learned intruder at those
    speeds too (a report section per speed); a speed that is not flown is an error."""
    from uavchaos.bench import flight
    from uavchaos.cli import main

    asked: list = []

    def fake_intruder(jobs, workers, cache, no_run=False):
        asked.extend(jobs)
        return {}

    monkeypatch.setattr(flight, "run_intruder", fake_intruder)
    monkeypatch.setattr(flight, "run_jobs", lambda jobs, *a, **k: {})
    monkeypatch.setattr(flight, "figures", lambda *a, **k: [])
    monkeypatch.setattr(flight, "RESULTS_DIR", tmp_path)
    argv = ["bench", "flight", "--skip-speed", "--fields", "50m-5obs", "--speeds", "5,10",
            "--intruder-planners", "boustrophedon sweep", "--intruder-speed", "10"]  # fmt: skip
    assert main([*argv, "--intruder-level-speeds", "5"]) == 0
    at5 = sorted(j[1] for j in asked if j[2] == 5.0)
    assert at5 == sorted(flight.LEVEL_ROWS.values())
    assert [j[1] for j in asked if j[2] == 10.0] == ["boustrophedon sweep"]
    assert "--intruder-level-speeds 5" in (tmp_path / "flight.md").read_text()
    for bad in ("7", "10", "x"):
        assert main([*argv, "--intruder-level-speeds", bad]) == 2
        assert "--intruder-level-speeds" in capsys.readouterr().err
