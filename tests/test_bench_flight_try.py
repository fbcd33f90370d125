"""``uavchaos bench flight --try``: variants of a level row scored by the learned
intruder (the table docs/unpredictability.md cites for the levels' tried variants)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from uavchaos.bench import flight
from uavchaos.planning.levels import LEVELS


def test_a_variant_merges_its_options_over_the_base_row():
    base = flight.LEVEL_ROWS["high"]
    name = flight.variant_name(base, {"ray_spread_deg": 120.0, "ray_max_s": 20.0})
    spec = flight.spec_for(name)
    assert spec["extra"] == {"ray_max_s": 20.0, "ray_spread_deg": 120.0}
    assert {k: v for k, v in spec.items() if k != "extra"} == {
        k: v for k, v in LEVELS["high"].items() if k != "extra"
    }
    # the base row itself is untouched, and a row name resolves to its own options
    assert flight.spec_for(base) == flight.planner_specs()[base]
    assert flight.planner_specs()[base]["extra"] == LEVELS["high"]["extra"]
    # the name is canonical: the same options in another order are the same row
    assert name == flight.variant_name(base, {"ray_max_s": 20.0, "ray_spread_deg": 120.0})


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--try", "nowhere:5"], "--try: expected FIELD:SPEED"),
        (["--try", "field-500m:fast"], "--try: expected FIELD:SPEED"),
        (["--try", "field-500m:0"], "--try: expected FIELD:SPEED"),
        (["--try-variant", "ray_max_s=20"], "--try-variant: only with --try"),
        (["--try", "field-500m:5", "--try-variant", "no_such_option=1"], "--try-variant"),
        (["--try", "field-500m:5", "--try-variant", "ray_max_s"], "--try-variant"),
        (["--try", "field-500m:5", "--try-base", "random walk"], "--try-base"),
    ],
)
def test_bad_try_input_is_one_line_and_exit_2(argv, needle):
    proc = subprocess.run(
        [sys.executable, "-m", "uavchaos", "bench", "flight", "--intruder-cache", "", *argv],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_intruder_section_names_the_rows_not_scored_yet():
    score = {"horizons": [{"horizon_s": h, "error_m": 5.0, "stay_m": 10.0,
                           "error_over_stay": 0.5, "learner": "hgb"}
                          for h in (10.0, 30.0, 60.0)]}  # fmt: skip
    seeds = (flight.INTRUDER_TRAIN_SEEDS, flight.INTRUDER_TEST_SEEDS)
    jobs = [
        ("50m-5obs", "standard Arnold", 5.0, *seeds),
        ("50m-5obs", "thesis hybrid", 5.0, *seeds),
    ]
    scores = {flight._intruder_key(jobs[0]): {"score": score, "flight_s": 700.0, "wall_s": 1.0}}
    md = flight.intruder_report({}, scores, jobs)
    assert "| 50m-5obs | standard Arnold |" in md and "| 50m-5obs | thesis hybrid |" not in md
    assert "Not scored yet (1 of 2 rows" in md and "50m-5obs: thesis hybrid." in md
    # every row scored: no such line (the report is as before)
    scores[flight._intruder_key(jobs[1])] = scores[flight._intruder_key(jobs[0])]
    assert "Not scored yet" not in flight.intruder_report({}, scores, jobs)
