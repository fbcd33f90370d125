"""``uavchaos bench baselines``: sweep, random walk and Levy walk on the thesis presets.

Every preset (50/100/200 m; 0, 1, 4, 5 obstacles; 1 m sensing, thesis coverage model) is
covered by the baselines of :mod:`uavchaos.planning.baselines` (boustrophedon once: it
is deterministic; random and Levy walks over named seeds), and on the 50 m presets also
by standard Arnold, the thesis' hybrid Arnold-Logistic and two frontier-chase hybrids of
ours (30 legs; our best, 1000 legs to any region within 8 m).
The table gives the time to 90 % (median and IQR, runs reaching it within the cap), the
lower bound 0.9 x free area / (swath x v), and the unpredictability of every planner
(30 s prediction error of the constant-velocity, best-fit-circle and pattern-aware
observers, largest Lyapunov exponent of the heading), written to
``docs/results/baselines.md``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from uavchaos.bench._report import RESULTS_DIR, machine_line, md_table
from uavchaos.bench.thesis import (
    BEST_CHASE,
    Spec,
    chase,
    fmt_iqr,
    fmt_s,
    pe_txt,
    run_all,
    summarize,
)
from uavchaos.bench.unpredictability import FLIGHT_CAP_S

DESCRIPTION = "boustrophedon / random walk / Levy walk vs chaotic planners, with lower bounds"

PRESETS = [f"{a}m-{o}obs" for a in (50, 100, 200) for o in (0, 1, 4, 5)]
#: simulated-time caps (s) for the walks (the random walk is very slow in large areas)
WALK_CAP_S = {50: 60_000.0, 100: 150_000.0, 200: 200_000.0}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=int, default=20, help="seeds for the 50 m presets")
    p.add_argument("--seeds-large", type=int, default=10, help="seeds for 100/200 m presets")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--dask", default=None, help="'local' or tcp://HOST:8786 (docs/tuning.md)")
    p.add_argument("--presets", default="all")
    p.add_argument("--cache", default="out/bench_cache/baselines.pkl")


def chaotic_specs(preset: str) -> list[tuple[str, Spec]]:
    base = {"system": "arnold", "index": 3}
    return [
        ("standard Arnold", Spec(f"{preset}-std", preset, 1.0, base, 60_000.0)),
        (
            "Arnold-Logistic, thesis (orientation+zoning, c=0.65)",
            Spec(
                f"{preset}-hyb",
                preset,
                1.0,
                {**base, "transit": "logistic", "techniques": ["orientation", "zoning"], "c": 0.65},
                60_000.0,
            ),
        ),
        (
            "Arnold-Logistic, ours (frontier chase, 30 legs)",
            Spec(
                f"{preset}-ours",
                preset,
                1.0,
                {
                    **base,
                    "transit": "logistic",
                    "techniques": ["orientation", "frontier"],
                    "c": 1.0,
                    "block_steps": 301,
                    "extra": chase(30),
                },
                60_000.0,
            ),
        ),
        (
            "Arnold-Logistic, ours (best chase: 1000 legs, any region, 8 m window)",
            Spec(
                f"{preset}-best",
                preset,
                1.0,
                {
                    **base,
                    "transit": "logistic",
                    "techniques": ["orientation", "frontier"],
                    "c": 1.0,
                    "block_steps": 301,
                    "extra": dict(BEST_CHASE),
                },
                60_000.0,
            ),
        ),
    ]


def preset_specs(preset: str) -> list[tuple[str, Spec]]:
    """The rows of one preset: (planner, spec), the chaotic ones on the 50 m presets only."""
    area = int(preset.split("m")[0])
    cap = WALK_CAP_S[area]
    items = [
        ("boustrophedon sweep", Spec(f"{preset}-bou", preset, 1.0, {}, 1e7, "boustrophedon")),
        ("random walk (turn every 2 s)", Spec(f"{preset}-rw", preset, 1.0, {}, cap, "random")),
        ("Levy walk (mu = 2)", Spec(f"{preset}-levy", preset, 1.0, {}, cap, "levy")),
    ]
    if area == 50:
        items += chaotic_specs(preset)
    return items


def run(args: argparse.Namespace) -> int:
    from uavchaos.planning.baselines import lower_bound_s
    from uavchaos.planning.environment import get_preset
    from uavchaos.planning.types import Sensor, Vehicle

    t0 = time.perf_counter()
    presets = PRESETS if args.presets == "all" else args.presets.split(",")
    groups = {preset: preset_specs(preset) for preset in presets}
    small = [s for p, it in groups.items() if p.startswith("50m") for _, s in it]
    large = [s for p, it in groups.items() if not p.startswith("50m") for _, s in it]
    # the sweep is deterministic: one run is enough (its seed runs are identical)
    cache = Path(args.cache) if args.cache else None
    dask = args.dask
    results = run_all(small, range(1, args.seeds + 1), args.workers, cache=cache, dask=dask)
    results.update(
        run_all(large, range(1, args.seeds_large + 1), args.workers, cache=cache, dask=dask)
    )
    elapsed = time.perf_counter() - t0
    cpu_min = sum(r.wall_s for rs in results.values() for r in rs) / 60.0
    header = [
        "preset", "planner", "t90 median [IQR] (s)", "reached", "lower bound (s)",
        "median / bound", "30 s pred. err. CV / circle / pattern (m)", "heading LE (1/s)",
    ]  # fmt: skip
    body = []
    unsafe = 0
    top = 0.0
    for preset, items in groups.items():
        bound = lower_bound_s(get_preset(preset), Sensor(), Vehicle(), 0.9)
        for name, spec in items:
            s = summarize(results[spec.key])
            unsafe += s["unsafe"]
            top = max(top, s["max_speed"])
            ratio = s["median"] / bound
            body.append([
                preset, name, fmt_iqr(s), f"{s['reached']}/{s['n']}", fmt_s(bound),
                f"{ratio:.2f}" if ratio < 1e9 else "-",
                pe_txt(s), f"{s['lyap']:.3f}",
            ])  # fmt: skip
    md = (
        "# Baselines on the thesis presets\n\n"
        f"Machine: {machine_line()}. Command: `uavchaos bench baselines --seeds {args.seeds} "
        f"--seeds-large {args.seeds_large} --workers {args.workers}` "
        f"(this invocation {elapsed / 60:.1f} min; "
        f"planning {cpu_min:.0f} min summed over runs, cached runs included). "
        f"Seeds 1..{args.seeds} on the 50 m presets, "
        f"1..{args.seeds_large} on the larger ones (the walks are slow there). Walk caps "
        "(simulated): " + ", ".join(f"{k} m: {fmt_s(v)} s" for k, v in WALK_CAP_S.items())
        + "; runs not reaching 90 % within the cap count as infinitely slow. Coverage: "
        "thesis model, 1 m cells, free cells only. Lower bound = 0.9 x free area / (swath x "
        "v); a sweep can sit a few seconds below it because a cell counts once the path "
        "enters it.\n\n"
        f"Safety over every run: **{unsafe} samples** outside the area or inside an "
        f"obstacle; top speed between samples **{top:.4f} x v**.\n\n"
        + md_table(header, body)
        + "\n\nReading the unpredictability columns: the first two observers are generic "
        "(constant velocity, best-fit circle; they know nothing of the planner). In the 50 m "
        "areas they rate the boustrophedon sweep as hard to predict 30 s ahead because it "
        "reverses at every 49 m lane end; in the 200 m areas its lanes are long and they "
        "predict it almost exactly. The third, pattern-aware observer (the method of "
        "analogues: the past 30 s stretch of the same shape, up to rotation and mirror, and "
        "what followed it; `uavchaos/planning/unpredictability.py`) predicts the sweep to a "
        "few centimetres everywhere: it is the test of whether a planner merely looks "
        "irregular to a generic observer. A sweep's heading Lyapunov exponent is an artefact "
        "of the finite (8 s) embedding. The bar (docs/hybrid.md) is >= 0.8 x the random walk's "
        "prediction error with the two generic observers (better observer: 7.7 m in "
        "50m-0obs, so 6.2 m); the pattern-aware column is reported next to it. The learned "
        "intruder (trained on other seeds of the same planner, the strongest observer we "
        "have) scores every planner row in [unpredictability.md](unpredictability.md): the "
        "50 m presets' on whole flights (second table), the 100 m and 200 m presets' on "
        f"the first {FLIGHT_CAP_S:,.0f} s of each flight (third table; any row not scored is "
        "named there).\n"
    )  # fmt: skip
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    (RESULTS_DIR / "baselines.md").write_text(md)
    print(f"wrote {RESULTS_DIR / 'baselines.md'}", flush=True)
    return 0
