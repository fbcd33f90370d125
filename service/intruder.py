"""The learned intruder in a mission's ``metrics.json`` (issue 14; docs/unpredictability.md).

A mission that asks for it (``metrics: {"learned_intruder": true}``) gets a
``learned_intruder`` section: the intruder of :mod:`uavchaos.planning.intruder`, trained
on flights of the mission's own planner configuration with other seeds, scored on the
mission's plan (the held-out flight: its seed is never a training seed).

Training flies every training seed and fits 12 models, too slow for every request, so
the trained model is cached once per *configuration*: the area, obstacles and start, the
vehicle, the sensor, the planner options without the seed, the stop condition, the
training seeds and flight cap, the planning code's digest
(:func:`service.runner.checkpoint_version`) and scikit-learn's version. The cache is a
directory of pickles (``Settings.intruder_cache_dir``): unpickling runs code, so the
directory must be trusted like the code itself. It is bounded
(``Settings.intruder_cache_max_mib``): past the bound the least recently used pickles
are deleted (a hit marks its file used by setting its mtime).

A fleet mission (``partition`` strategy) gets one such section per vehicle and a fleet
summary (:func:`fleet_learned_intruder_section`): vehicle ``k`` is scored against an
intruder trained on *its own* planner configuration flown on *its own part* (the
intruder knows the algorithm, the partition included), with the seeds that vehicle
would fly in the same fleet with other fleet seeds. The ``shared`` strategy's vehicles
read one coverage map, which one vehicle's flights alone do not reproduce: refused at
``POST`` (docs/unpredictability.md).

The library stays pure; all of this file's I/O is the cache.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import os
import pickle
import tempfile
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from service.build import MissionInputs
from service.config import Settings
from service.runner import checkpoint_version, default_planner_factory
from uavchaos.planning.fleet import vehicle_seed
from uavchaos.planning.intruder import (
    HORIZONS_S,
    LEARNERS,
    LearnedIntruder,
    Track,
    evaluate,
    track_features,
)

log = logging.getLogger("uavchaos.service")

#: Trainings run by this process (the tests read it: a cache hit does not train).
TRAININGS = 0
_lock = threading.Lock()  # one training at a time (2 cores; a second request waits and hits)


def training_seeds(settings: Settings, mission_seed: int) -> tuple[int, ...]:
    """The configured training seeds without the mission's own (its flight is held out)."""
    return tuple(int(s) for s in settings.intruder_train_seeds if int(s) != int(mission_seed))


def training_stop(inputs: MissionInputs, cap_s: float) -> Any:
    """The mission's stop condition with its time limit capped at ``cap_s``: a training
    flight is never longer than the mission's own stop or the cap (a patrol: the cap)."""
    limit = cap_s if inputs.stop.max_time_s is None else min(inputs.stop.max_time_s, cap_s)
    return dataclasses.replace(inputs.stop, max_time_s=limit)


def _canon(x: Any) -> Any:
    """A JSON-able, order-independent form of a value type (dataclasses, mappings)."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _canon(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, Mapping):
        return {str(k): _canon(v) for k, v in sorted(x.items(), key=lambda kv: str(kv[0]))}
    if isinstance(x, list | tuple):
        return [_canon(v) for v in x]
    if isinstance(x, float | int | str | bool) or x is None:
        return x
    if isinstance(x, np.generic):
        return x.item()
    return repr(x)


def _sklearn_version() -> str:
    import sklearn  # in-function: scikit-learn loads in ~1 s, only when a mission asks

    return str(sklearn.__version__)


def configuration_key(inputs: MissionInputs, seeds: Sequence[int], cap_s: float) -> str:
    """The cache key: a SHA-256 of everything the trained model depends on except the
    mission's seed (module doc)."""
    env = inputs.env
    conf = {
        "area_wkb": env.area.wkb_hex,
        "obstacles_wkb": [o.wkb_hex for o in env.obstacles],
        "start_ne": _canon(tuple(env.start_ne)),
        "vehicle": _canon(inputs.vehicle),
        "sensor": _canon(inputs.sensor),
        "planner": _canon(dataclasses.replace(inputs.config, seed=None)),
        "stop": _canon(training_stop(inputs, cap_s)),
        "train_seeds": [int(s) for s in seeds],
        "horizons_s": list(HORIZONS_S),
        "learners": list(LEARNERS),
        "code": checkpoint_version(),
        "sklearn": _sklearn_version(),  # a pickle needs the version that wrote it
    }
    blob = json.dumps(conf, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def cache_dir(settings: Settings) -> Path:
    """``intruder_cache_dir``, default ``intruder-cache/`` beside the database."""
    if settings.intruder_cache_dir is not None:
        return Path(settings.intruder_cache_dir)
    return Path(settings.db_path).parent / "intruder-cache"


def train(inputs: MissionInputs, seeds: Sequence[int], cap_s: float) -> LearnedIntruder:
    """Fly the configuration with every training seed (capped) and fit the intruder."""
    global TRAININGS
    stop = training_stop(inputs, cap_s)
    feats = []
    for s in seeds:
        run = dataclasses.replace(
            inputs, config=dataclasses.replace(inputs.config, seed=int(s)), stop=stop
        )
        track = Track.from_blocks(default_planner_factory(run).blocks())
        feats.append(track_features(track, inputs.env, inputs.sensor))
    TRAININGS += 1
    return LearnedIntruder.train(feats)


def cached_intruder(
    inputs: MissionInputs, seeds: Sequence[int], settings: Settings
) -> tuple[LearnedIntruder, str, bool]:
    """(the trained intruder, its key, whether it came from the cache)."""
    cap_s = settings.intruder_max_train_s
    key = configuration_key(inputs, seeds, cap_s)
    path = cache_dir(settings) / f"{key}.pkl"
    with _lock:
        if path.is_file():
            try:
                with path.open("rb") as fh:
                    model = pickle.load(fh)
                if isinstance(model, LearnedIntruder):
                    _touch(path)
                    return model, key, True
            except Exception as exc:  # a truncated or stale file: train again
                log.warning("intruder cache %s unreadable (%s): retraining", path, exc)
        model = train(inputs, seeds, cap_s)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            pickle.dump(model, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)  # atomic: a reader sees the old file or the whole new one
        evict(path.parent, settings.intruder_cache_max_mib, keep=path)
        return model, key, False


def _touch(path: Path) -> None:
    """Mark a cache file used now (its mtime: the eviction's order)."""
    try:
        os.utime(path)
    except OSError:  # a read-only cache still serves
        pass


def evict(directory: Path, max_mib: float, keep: Path | None = None) -> list[Path]:
    """Delete the least recently used pickles (oldest mtime first) until the directory's
    ``*.pkl`` files take at most ``max_mib``; ``keep`` (the file just written) stays even
    when it alone is larger. Returns the deleted files."""
    files = []
    for f in directory.glob("*.pkl"):
        try:
            st = f.stat()
        except OSError:  # deleted meanwhile
            continue
        files.append((st.st_mtime_ns, st.st_size, f))
    files.sort(key=lambda x: (x[0], x[2].name))
    total = sum(size for _, size, _ in files)
    limit = max_mib * 2**20
    gone = []
    for _, size, f in files:
        if total <= limit:
            break
        if keep is not None and f == keep:
            continue
        try:
            f.unlink()
        except OSError:
            continue
        total -= size
        gone.append(f)
        log.info("intruder cache: evicted %s (%d bytes)", f.name, size)
    return gone


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def score_track(
    inputs: MissionInputs,
    seeds: Sequence[int],
    test_seed: int,
    t: np.ndarray,
    n: np.ndarray,
    e: np.ndarray,
    settings: Settings,
) -> dict[str, Any]:
    """The track (t, n, e) of ``inputs`` flown with ``test_seed``, scored per horizon by
    the intruder trained on ``seeds`` (cached); the seed split is checked first."""
    if not seeds:
        raise ValueError("no training seed left once the mission's seed is held out")
    if int(test_seed) in {int(s) for s in seeds}:
        raise ValueError(f"seed {test_seed} is both the scored flight's and a training seed")
    intruder, key, hit = cached_intruder(inputs, seeds, settings)
    fs = track_features(Track(t, n, e), inputs.env, inputs.sensor, intruder.dt_s)
    horizons = []
    for h in evaluate(intruder, [fs]):
        horizons.append(
            {
                "horizon_s": h.horizon_s,
                "error_m": _num(h.error_m),
                "stay_m": _num(h.stay_m),
                "error_over_stay": _num(h.ratio),
                "learner": h.learner if math.isfinite(h.error_m) else None,
                "errors_m": {k: _num(v) for k, v in h.errors_m.items()},
            }
        )
    return {
        "train_seeds": [int(s) for s in seeds],
        "test_seed": int(test_seed),
        "train_rows": intruder.train_rows,
        "max_train_s": settings.intruder_max_train_s,
        "configuration": key[:16],
        "cached": hit,
        "horizons": horizons,
    }


def learned_intruder_section(
    inputs: MissionInputs,
    mission_seed: int,
    t: np.ndarray,
    n: np.ndarray,
    e: np.ndarray,
    settings: Settings,
) -> dict[str, Any]:
    """metrics.json's ``learned_intruder``: per horizon the median error, the error of
    "stays where it is" and their ratio on the mission's plan so far (null where the
    plan is shorter than the horizon), the stronger learner, the training seeds."""
    seeds = training_seeds(settings, mission_seed)
    return score_track(inputs, seeds, mission_seed, t, n, e, settings)


def vehicle_training_seeds(
    settings: Settings, mission_seed: int, k: int
) -> tuple[tuple[int, ...], int]:
    """Vehicle ``k``'s (training planner seeds, scored planner seed) in a fleet of seed
    ``mission_seed``: the seeds it flies in the same fleet with each configured seed but
    the mission's (:func:`uavchaos.planning.fleet.vehicle_seed`), and the one it flies in
    this mission."""
    fleet_seeds = training_seeds(settings, mission_seed)
    return tuple(vehicle_seed(s, k) for s in fleet_seeds), vehicle_seed(mission_seed, k)


def lane_inputs(fp: Any, k: int) -> MissionInputs:
    """Vehicle ``k`` of a partition fleet as a single-vehicle configuration: its part
    (the planner's environment), the vehicle as flown (its layer), its sensor, its
    planner options (the window scaled to the part) and the stop its planner has (a
    patrol of the part, bounded by the fleet's time limit). Flown with the vehicle's
    seed it gives the vehicle's track in the fleet, sample for sample (tested)."""
    p = fp.planners[k]
    return MissionInputs(p.env, p.vehicle, p.sensor, p.config, p.stop, None)


def fleet_learned_intruder_section(
    inputs: MissionInputs,
    mission_seed: int,
    fp: Any,
    t: np.ndarray,
    n: np.ndarray,
    e: np.ndarray,
    veh: np.ndarray,
    settings: Settings,
) -> dict[str, Any]:
    """A fleet mission's ``learned_intruder``: per vehicle the single-vehicle section of
    its track (``vehicles``), trained on its own part with the planner seeds it would
    fly in this fleet with the other fleet seeds (``train_fleet_seeds``: the configured
    seeds without the mission's); and a ``summary`` per horizon: the median over the
    vehicles and the worst vehicle (the smallest error / stay: an intruder picks the
    easiest vehicle to follow)."""
    if fp.shared_map:  # refused at POST (service/schemas.py); never trained
        raise ValueError("the learned intruder needs the partition strategy")
    fleet_seeds = training_seeds(settings, mission_seed)
    per = []
    for k in range(fp.size):
        seeds, test_seed = vehicle_training_seeds(settings, mission_seed, k)
        m = veh == k
        sec = score_track(lane_inputs(fp, k), seeds, test_seed, t[m], n[m], e[m], settings)
        per.append({"vehicle": k, **sec})
    return {
        "trained_on": "part",
        "train_fleet_seeds": list(fleet_seeds),
        "test_fleet_seed": int(mission_seed),
        "max_train_s": settings.intruder_max_train_s,
        "summary": fleet_summary(per),
        "vehicles": per,
    }


def fleet_summary(per: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per horizon, over the vehicles with a finite score: the median error, stay and
    error / stay, and the worst vehicle (smallest error / stay) with its figures; null
    figures where no vehicle's plan reaches the horizon."""
    out = []
    for i, h in enumerate(per[0]["horizons"] if per else []):
        rows = [(p["vehicle"], p["horizons"][i]) for p in per]
        ok = [(k, x) for k, x in rows if x["error_over_stay"] is not None]

        def med(key: str, ok=ok) -> float | None:
            return float(np.median([x[key] for _, x in ok])) if ok else None

        worst = min(ok, key=lambda kx: (kx[1]["error_over_stay"], kx[0])) if ok else None
        out.append(
            {
                "horizon_s": h["horizon_s"],
                "vehicles_scored": len(ok),
                "median": {
                    "error_m": med("error_m"),
                    "stay_m": med("stay_m"),
                    "error_over_stay": med("error_over_stay"),
                },
                "worst": None
                if worst is None
                else {
                    "vehicle": worst[0],
                    "error_m": worst[1]["error_m"],
                    "stay_m": worst[1]["stay_m"],
                    "error_over_stay": worst[1]["error_over_stay"],
                },
            }
        )
    return {"horizons": out}
