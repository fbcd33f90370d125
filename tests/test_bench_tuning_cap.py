"""``bench tuning --learned-only --learned-flight-cap-s T`` (issue 14): the flag's
validation, the learned cache's key with and without a cap, the capped track, and how
the report marks a capped cell. Fast: one 50 m plan, no intruder trained."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from uavchaos.bench import tuning as T
from uavchaos.cli import main
from uavchaos.planning.intruder import Track

PRESET = "50m-0obs"


def _results(n_held: int = 10) -> dict:
    """A cached study's minimum for the learned jobs: the tuned configuration and the
    number of held-out seeds."""
    return {
        PRESET: {
            "tuned": T.rays_config() | {"c": 1.1},
            "held": {
                "tuned": {"times": [1000.0 + s for s in range(n_held)]},
                "thesis": {"times": [5000.0 + s for s in range(n_held)]},
            },
        }
    }


@pytest.mark.parametrize(
    "argv",
    [
        ["--learned-only", "--no-run", "--learned-flight-cap-s", "100"],
        ["--learned-only", "--no-run", "--learned-flight-cap-s", "599.9"],
        ["--learned-only", "--no-run", "--learned-flight-cap-s", "nan"],
        ["--learned-only", "--no-run", "--learned-flight-cap-s", "inf"],
        ["--learned-only", "--no-run", "--learned-flight-cap-s", "soon"],
        ["--learned-flight-cap-s", "6000"],  # the cap is for --learned-only only
    ],
)
def test_a_bad_flight_cap_is_one_line_and_exit_2(argv, capsys, tmp_path):
    missing = str(tmp_path / "no_such.json")  # nothing may be read or written before
    try:
        rc = main(["bench", "tuning", "--cache", missing, *argv])
    except SystemExit as exc:  # a value that is no number: argparse's one line
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert "--learned-flight-cap-s" in err
    assert len(err.splitlines()) == 1
    assert "Traceback" not in err


def test_the_cap_check_accepts_none_and_600_s_or_more():
    assert T.check_learned_cap(None) is None
    assert T.check_learned_cap(600.0) == 600.0
    assert T.check_learned_cap(6000.0) == 6000.0


def test_the_cache_key_without_a_cap_is_unchanged_and_with_one_names_it():
    results = _results()
    (whole,) = T.learned_jobs(results, [PRESET], ["tuned"])
    (capped,) = T.learned_jobs(results, [PRESET], ["tuned"], 6000.0)
    assert len(whole) == 4 and capped[:4] == whole and capped[4] == 6000.0
    # the key the existing cells are cached under (before the flag), spelt out
    digest = hashlib.sha256(T._canonical(results[PRESET]["tuned"]).encode()).hexdigest()[:16]
    assert T.learned_key(whole) == f"{PRESET}|{digest}|11-21|101-110"
    assert T.learned_key(capped) == f"{PRESET}|{digest}|11-21|101-110|first 6000 s"
    (other,) = T.learned_jobs(results, [PRESET], ["tuned"], 3000.0)
    assert len({T.learned_key(j) for j in (whole, capped, other)}) == 3


def test_a_capped_track_is_the_start_of_the_whole_one():
    from uavchaos.tuning.objective import run_seed

    prob = T.problem_for(PRESET, ("time", "learned"))  # the tracks come back, every second
    r = run_seed((prob, T.rays_config(), 101))
    assert r.error is None and r.track is not None
    whole = Track(*r.track)
    assert whole.t_s[-1] > 1500.0  # rays at 50 m take about 2,000 s: a real cut
    part = T.first_seconds(whole, 600.0)
    k = len(part.t_s)
    assert part.t_s[-1] <= 600.0 < whole.t_s[k]  # up to the cap, and nothing after it
    assert part.t_s[-1] >= 599.0
    for a, b in ((part.t_s, whole.t_s), (part.north_m, whole.north_m), (part.east_m, whole.east_m)):
        np.testing.assert_array_equal(a, b[:k])
    assert T.first_seconds(whole, None) is whole  # no cap: the whole flight


def _got(ratio: float, t90: list[float]) -> dict:
    return {"score": {"horizons": [{"horizon_s": 30.0, "error_over_stay": ratio}]}, "t90_s": t90}


def test_a_capped_cell_is_marked_and_a_whole_flight_score_wins():
    results = _results()
    times = results[PRESET]["held"]["thesis"]["times"]
    (job,) = T.learned_jobs(results, [PRESET], ["thesis"])
    assert T._learned_cell({}, results, PRESET, "thesis") == ("-", "missing", None)
    learned = {T.learned_key((*job, 6000.0)): _got(0.61, times)}
    assert T._learned_cell(learned, results, PRESET, "thesis") == ("0.61 (c)", None, 6000.0)
    learned[T.learned_key((*job, 3000.0))] = _got(0.55, times)  # the longest cap is shown
    assert T._learned_cell(learned, results, PRESET, "thesis")[0] == "0.61 (c)"
    learned[T.learned_key(job)] = _got(0.58, times)
    assert T._learned_cell(learned, results, PRESET, "thesis") == ("0.58", None, None)
    # a capped cell is still checked against the table's times (the same plans)
    other = {T.learned_key((*job, 6000.0)): _got(0.61, [t + 1 for t in times])}
    cell, problem, _ = T._learned_cell(other, results, PRESET, "thesis")
    assert cell == "0.61 (c) (other plans)" and problem == "times differ"
