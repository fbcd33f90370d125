"""``uavchaos bench tuning``'s learned-intruder columns (issue 14 in the tuning table):
which configuration each cell scores, its seeds, and how the report shows a missing
cell or one whose plans are not the table's. No planning: the scores are given."""

from __future__ import annotations

import argparse

import pytest

from uavchaos.bench import tuning as T

TUNED = {"system": "arnold", "index": 1, "techniques": ["orientation", "rays"], "c": 1.2}


def _results() -> dict:
    held = {
        k: {"times": [100.0 + i, 200.0, 300.0], "scores": [1.1, 1.2, 1.3], "unsafe": 0,
            "errors": [], "cap_s": 1e5}
        for i, k in enumerate(T.LEARNED_ROWS)
    }  # fmt: skip
    return {
        "50m-0obs": {
            "preset": "50m-0obs",
            "sensing_m": 1.0,
            "tuned": TUNED,
            "best_trial": 3,
            "tuning_value_s": 99.0,
            "warm_values_s": [120.0, 150.0],
            "trials": 4,
            "failed": 0,
            "wall_s": 1.0,
            "held": held,
        }
    }


def _score(ratio: float) -> dict:
    return {
        "score": {
            "train_seeds": list(T.LEARNED_TRAIN_SEEDS),
            "test_seeds": [101, 102, 103],
            "train_rows": 1000,
            "horizons": [
                {
                    "horizon_s": h,
                    "error_m": ratio * 10,
                    "stay_m": 10.0,
                    "error_over_stay": ratio if h == 30.0 else 0.5,
                    "learner": "hgb",
                    "errors_m": {"hgb": ratio * 10},
                }
                for h in (10.0, 30.0, 60.0)
            ],  # fmt: skip
        },
        "t90_s": None,
        "wall_s": 1.0,
    }


def _args() -> argparse.Namespace:
    p = argparse.ArgumentParser()
    T.add_arguments(p)
    return p.parse_args([])


def test_jobs_score_each_row_on_the_held_out_seeds():
    res = _results()
    jobs = T.learned_jobs(res, ["50m-0obs", "200m-5obs"], ["tuned", "thesis"])
    assert len(jobs) == 2  # a preset without a study has no job
    (p, cfg, train, test), (_, cfg2, _, _) = jobs
    assert p == "50m-0obs" and cfg == T._canonical(TUNED)
    assert cfg2 == T._canonical(T.thesis_config("50m-0obs"))
    assert train == tuple(range(11, 22)) and test == (101, 102, 103)
    assert not set(train) & set(test)  # the intruder never sees the scored flights
    assert not set(train) & {1, 2, 3}  # nor the tuning seeds
    # the key follows the configuration and the seeds, not the row's name
    assert T.learned_key(jobs[0]) != T.learned_key(jobs[1])
    other = T.learned_jobs({"100m-0obs": {**res["50m-0obs"]}}, ["100m-0obs"], ["rays"])[0]
    same = T.learned_jobs(res, ["50m-0obs"], ["rays"])[0]
    assert T.learned_key(other) != T.learned_key(same)  # another preset
    assert T.learned_key(same) == T.learned_key(T.learned_jobs(res, ["50m-0obs"], ["rays"])[0])


def test_report_shows_the_learned_column_and_names_the_missing_cells():
    res = _results()
    learned = {}
    for k, ratio in (("tuned", 0.83), ("rays", 0.91)):
        (job,) = T.learned_jobs(res, ["50m-0obs"], [k])
        got = _score(ratio)
        got["t90_s"] = list(res["50m-0obs"]["held"][k]["times"])
        learned[T.learned_key(job)] = got
    (job,) = T.learned_jobs(res, ["50m-0obs"], ["chase"])
    wrong = _score(0.4)
    wrong["t90_s"] = [1.0, 2.0, 3.0]  # not the table's plans
    learned[T.learned_key(job)] = wrong
    text = T.report(res, _args(), "", learned)
    head = next(line for line in text.splitlines() if line.startswith("| preset"))
    assert head.count("learned 30 s") == 4
    row = next(line for line in text.splitlines() if line.startswith("| 50m-0obs |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    cols = [c.strip() for c in head.strip("|").split("|")]
    at = {name: [i for i, c in enumerate(cols) if c == name] for name in ("learned 30 s",)}
    learned_cells = [cells[i] for i in at["learned 30 s"]]
    assert learned_cells == [
        "-",
        "0.40 (other plans)",
        "0.91",
        "0.83",
    ]  # thesis, chase, rays, tuned
    assert "not scored yet (1 of 4 cells): thesis (all 1 presets)." in text
    assert T._by_row(["50m-0obs thesis", "50m-1obs chase", "50m-1obs thesis"], 3) == (
        "thesis (50m-0obs, 50m-1obs); chase (50m-1obs)"
    )
    assert T._by_row(["a thesis", "b thesis"], 2) == "thesis (all 2 presets)"
    assert "other plans than the times'" in text and "50m-0obs chase" in text


def test_learned_only_needs_the_cached_studies(tmp_path):
    from uavchaos.errors import InvalidInputError

    args = _args()
    args.learned_only, args.cache = True, str(tmp_path / "none.json")
    with pytest.raises(InvalidInputError, match="cached studies"):
        T.run(args)
