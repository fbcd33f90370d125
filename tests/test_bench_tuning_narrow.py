"""``uavchaos bench tuning --techniques`` (the narrow space of ``uavchaos tune``),
``--reuse-held`` (hand-set held-out rows from an earlier cache, checked by one flight)
and the wider ``ray_candidates`` window. Two real plans of 50m-0obs (about 1 s each)."""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ThreadPoolExecutor

import optuna
import pytest

from uavchaos.bench import tuning as T
from uavchaos.cli import main
from uavchaos.errors import InvalidInputError
from uavchaos.planning.planner import PlannerConfig
from uavchaos.tuning.executor import Pool
from uavchaos.tuning.space import SearchSpace

NARROW = "orientation,rays,scaling"


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    T.add_arguments(p)
    return p.parse_args(list(argv))


def test_techniques_narrow_the_studies_space() -> None:
    space = T.bench_space(_args("--techniques", NARROW))
    assert space.techniques == ("orientation", "rays", "scaling")
    dims = {d.name: d for d in space.dimensions()}
    assert dims["planner.transit_technique"].choices == ("none", "rays")
    assert {"technique.orientation", "technique.scaling"} <= set(dims)
    assert "technique.chase" not in dims and "technique.frontier" not in dims
    assert T.bench_space(_args()).techniques == SearchSpace().techniques  # default: all
    # every sampled configuration uses only the allowed techniques, and rays' warm start
    # is a point of the narrow space
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    study.enqueue_trial(space.params_of(T.rays_config()))
    first = PlannerConfig(**space.suggest(study.ask()))
    assert tuple(first.techniques) == ("orientation", "rays") and first.c == 1.0
    for _ in range(30):
        cfg = space.suggest(study.ask())
        assert set(cfg["techniques"]) <= {"orientation", "rays", "scaling"}
        PlannerConfig(**cfg)


def test_ray_candidates_window_reaches_512_within_the_declaration() -> None:
    dims = {d.name: d for d in SearchSpace(techniques=("rays",)).dimensions()}
    d = dims["extra.ray_candidates"]
    assert (d.lo, d.hi, d.log) == (8, 512, True)


def test_a_warm_start_outside_the_techniques_is_refused(capsys) -> None:
    with pytest.raises(InvalidInputError, match="chase uses frontier"):
        T.warm_configs("50m-0obs", "rays,chase", ("orientation", "rays", "scaling"))
    assert len(T.warm_configs("50m-0obs", "rays", ("orientation", "rays"))) == 1
    for argv, flag in (
        (["--techniques", "orientation,bogus"], "--techniques"),
        (["--techniques", NARROW], "--warm"),  # the default warm start is chase,thesis
        (["--techniques", NARROW, "--warm", "rays", "--reuse-held", "/nonexistent.json"],
         "--reuse-held"),
    ):  # fmt: skip
        rc = main(["bench", "tuning", "--presets", "50m-0obs", "--cache", "", *argv])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and flag in err and "\n" not in err, err


def test_reused_rows_are_checked_by_one_flight_else_flown_again(tmp_path) -> None:
    seeds = [101, 102]
    with ThreadPoolExecutor(1) as ex:
        pool = Pool(ex, 1, "threads")
        (fresh,) = T.held_out(pool, "50m-0obs", {"rays": T.rays_config()}, seeds[:1]).values()
        t101, s101 = fresh["times"][0], fresh["scores"][0]
        good = {"times": [t101, 1.0], "scores": [s101, 0.5], "unsafe": 0, "errors": [],
                "cap_s": fresh["cap_s"]}  # fmt: skip
        cache = tmp_path / "earlier.json"
        cache.write_text(json.dumps({"50m-0obs": {"held": {"rays": good}}}))
        reused = T.reused_rows(str(cache), "50m-0obs", len(seeds))
        assert set(reused) == {"rays"} and reused["rays"]["reused_from"] == str(cache)
        assert T.reused_rows(str(cache), "50m-0obs", 3) == {}  # other seeds: not the row
        kept = T.held_out(pool, "50m-0obs", {"rays": T.rays_config()}, seeds, reused)["rays"]
        # seed 102's cached 1.0 s is kept: the row was not flown again, only checked
        assert kept["times"] == [t101, 1.0] and "same time" in kept["check"]
        stale = {"rays": {**reused["rays"], "times": [t101 + 1.0, 1.0]}}
        again = T.held_out(pool, "50m-0obs", {"rays": T.rays_config()}, seeds, stale)["rays"]
    assert again["times"][0] == t101 and again["times"][1] not in (None, 1.0)
    assert "reflown" in again and "check" not in again
    results = {
        "50m-0obs": {"held": {"rays": kept, "chase": {"times": [1.0]}}},
        "50m-1obs": {"held": {"rays": again}},
    }
    note = T._reuse_note(results)
    assert f"taken from `{cache}`" in note and "rays (50m-0obs)" in note
    assert "Flown again in full" in note and "50m-1obs rays" in note
