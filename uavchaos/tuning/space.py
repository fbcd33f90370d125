"""The search space, derived from the option declarations.

What is searched is a short hand list (:data:`PLANNER_WINDOWS`, :data:`EXTRA_WINDOWS`):
*which* options, and for a number the part of its declared range worth sampling (the
declared bounds of ``c`` are (0, 1000]; a search over them would waste its trials). The
kind (int, float, choice, bool), the choices and the bounds are read from the
declarations (:func:`uavchaos.planning.options.option_spec`): a window is clipped to the
declared range, a choice offers exactly the declared values, and a technique option is
searched only when its technique is chosen. ``system`` and ``transit`` are registry
names (:mod:`uavchaos.systems`); ``index`` runs over the chosen system's dimension.

A trial's parameters are Optuna distributions named after the option
(``planner.c``, ``extra.frontier_chain``, ``technique.orientation``); the same name
always has the same distribution, so TPE and NSGA-II can share information between
trials that chose different techniques.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from uavchaos.errors import InvalidInputError
from uavchaos.planning.options import OptionSpec, PlannerOptions, option_spec
from uavchaos.planning.techniques import option_models
from uavchaos.planning.techniques.zoning import ZoningOptions
from uavchaos.systems import MAPS, get_system

#: planner options searched: name -> (low, high, log) sampling window (clipped to the
#: declared bounds). ``zones`` is a pair: both of its items use the window.
PLANNER_WINDOWS: dict[str, tuple[float, float, bool]] = {
    "c": (0.05, 2.0, True),
    "f": (0.5, 4.0, False),
    "block_steps": (101, 2001, True),
    "hit_threshold": (5, 200, True),
    "zones": (2, 8, False),
}

#: technique options searched (keys of ``PlannerConfig.extra``): a number gets its
#: window (clipped to the declaration); a choice or a bool gets its declared values
#: (window ``None``). Options not listed keep their technique's default.
EXTRA_WINDOWS: dict[str, tuple[float, float, bool] | None] = {
    "orientation_min_new_cells": (0, 20, False),
    "zone_policy": None,
    "frontier_chain": (1, 2000, True),
    "frontier_goal": None,
    "frontier_min_m": (0.5, 6.0, False),
    "frontier_size_power": (-1.0, 2.0, False),
    "frontier_min_cells": (1, 16, True),
    "frontier_window_m": (4.0, 40.0, True),
    "ray_chain": (10, 2000, True),
    # 8..512 (was 8..128): more headings per leg keep paying past 128 (docs/tuning.md,
    # "The search space ...": measured on the tuning seeds)
    "ray_candidates": (8, 512, True),
    "ray_pick": (1, 8, False),
    "scaling_f_per_m": (0.25, 4.0, True),
}

#: The default families: techniques that transit between regions (zoning and the ones
#: built on it) are exclusive of each other; the others are switched on or off.
NO_TRANSIT = "none"
#: the choice of a number (not one of the declared words) in a ``.form`` dimension
NUMBER = "number"


class TrialLike(Protocol):
    """What the space needs of an Optuna trial (``optuna.trial.Trial``)."""

    def suggest_float(self, name: str, low: float, high: float, *, log: bool = False) -> float: ...
    def suggest_int(self, name: str, low: int, high: int, *, log: bool = False) -> int: ...
    def suggest_categorical(self, name: str, choices: Sequence[Any]) -> Any: ...


def _clip(spec: OptionSpec, window: tuple[float, float, bool]) -> tuple[float, float, bool]:
    lo, hi, log = window
    if spec.lo is not None:
        lo = max(lo, spec.lo + (1e-9 if spec.lo_open and spec.kind == "float" else 0))
        if spec.lo_open and spec.kind == "int" and lo <= spec.lo:
            lo = spec.lo + 1
    if spec.hi is not None:
        hi = min(hi, spec.hi)
    if lo > hi:
        raise InvalidInputError(spec.name, f"search window {window} is outside the declaration")
    return lo, hi, log and lo > 0


@dataclass(frozen=True)
class Dimension:
    """One searched parameter: its Optuna name, kind and values (from a declaration)."""

    name: str
    kind: str  # "int", "float", "choice"
    lo: float = 0.0
    hi: float = 0.0
    log: bool = False
    choices: tuple[Any, ...] = ()

    def suggest(self, trial: TrialLike) -> Any:
        if self.kind == "int":
            return trial.suggest_int(self.name, int(self.lo), int(self.hi), log=self.log)
        if self.kind == "float":
            return trial.suggest_float(self.name, float(self.lo), float(self.hi), log=self.log)
        return trial.suggest_categorical(self.name, list(self.choices))


def dimension(name: str, spec: OptionSpec, window: tuple[float, float, bool] | None) -> Dimension:
    """The dimension of a declared option (``spec``) searched over ``window``."""
    if spec.kind == "choice":
        return Dimension(name, "choice", choices=tuple(spec.choices))
    if spec.kind == "bool":
        return Dimension(name, "choice", choices=(True, False))
    if spec.kind == "tuple" and spec.item is not None:
        return dimension(name, spec.item, window)
    if spec.kind in ("int", "float") and window is not None:
        lo, hi, log = _clip(spec, window)
        return Dimension(name, spec.kind, lo, hi, log)
    raise InvalidInputError(name, f"cannot search an option of kind {spec.kind}")


@dataclass(frozen=True)
class SearchSpace:
    """The space of one study: which systems, transit maps and techniques may be chosen,
    and the fixed options (``base``: every other planner option, e.g. ``dt_s``)."""

    systems: tuple[str, ...] = ("arnold",)
    transits: tuple[str, ...] = tuple(sorted(MAPS))
    techniques: tuple[str, ...] = field(default_factory=lambda: tuple(sorted(option_models())))
    base: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        known = option_models()
        for name in self.systems:
            get_system(name)  # raises InvalidInputError naming the system
        for name in self.transits:
            if get_system(name).kind != "map":
                raise InvalidInputError("transits", f"{name} is a flow; transit needs a map")
        for name in self.techniques:
            if name not in known:
                raise InvalidInputError(
                    "techniques", f"unknown technique {name!r}; known: {', '.join(sorted(known))}"
                )
        for key in self.base:
            if key not in PlannerOptions.model_fields:
                raise InvalidInputError(f"planner.{key}", "unknown option")

    # families, from the option models: a technique whose options extend ZoningOptions
    # is a transit technique (at most one per plan)
    @property
    def transit_family(self) -> tuple[str, ...]:
        models = option_models()
        return tuple(t for t in self.techniques if issubclass(models[t], ZoningOptions))

    @property
    def switches(self) -> tuple[str, ...]:
        return tuple(t for t in self.techniques if t not in self.transit_family)

    def dimensions(self) -> list[Dimension]:
        """Every dimension the space may ask for (for docs and tests)."""
        out = [Dimension("planner.system", "choice", choices=self.systems)]
        out += [self._index_dim(s) for s in self.systems]
        out += [Dimension(f"technique.{t}", "choice", choices=(True, False)) for t in self.switches]
        if self.transit_family:
            out.append(
                Dimension("planner.transit_technique", "choice",
                          choices=(NO_TRANSIT, *self.transit_family))
            )  # fmt: skip
            out.append(Dimension("planner.transit", "choice", choices=self.transits))
        for name, window in PLANNER_WINDOWS.items():
            out.append(dimension(f"planner.{name}", option_spec(PlannerOptions, name), window))
        models = option_models()
        seen = set()
        for t in self.techniques:
            for key in models[t].model_fields:
                if key in EXTRA_WINDOWS and key not in seen:
                    seen.add(key)
                    word = self._word_dim(t, key)
                    out += [word] if word is not None else []
                    out.append(self._extra_dim(t, key))
        return out

    def _index_dim(self, system: str) -> Dimension:
        spec = option_spec(PlannerOptions, "index")
        dim = get_system(system).dim
        return Dimension(
            f"planner.index.{system}", "int", max(1, spec.lo or 1), min(dim, spec.hi or dim)
        )

    def _word_dim(self, technique: str, key: str) -> Dimension | None:
        """A number that the declaration also allows as a word ("auto", "none"): first
        a choice among the words and ``number`` (then the number is sampled)."""
        spec = option_spec(option_models()[technique], key)
        if not spec.words or spec.kind not in ("int", "float"):
            return None
        return Dimension(f"extra.{key}.form", "choice", choices=(*spec.words, NUMBER))

    def _extra_dim(self, technique: str, key: str) -> Dimension:
        return dimension(
            f"extra.{key}", option_spec(option_models()[technique], key), EXTRA_WINDOWS[key]
        )

    def suggest(self, trial: TrialLike) -> dict[str, Any]:
        """A trial's planner options (a dict for ``PlannerConfig``), sampled define-by-run:
        a technique's options only when it is chosen."""
        cfg: dict[str, Any] = dict(self.base)
        system = Dimension("planner.system", "choice", choices=self.systems).suggest(trial)
        cfg["system"] = system
        cfg["index"] = self._index_dim(system).suggest(trial)
        chosen: list[str] = []
        for t in self.switches:
            if Dimension(f"technique.{t}", "choice", choices=(True, False)).suggest(trial):
                chosen.append(t)
        transit_tech = NO_TRANSIT
        if self.transit_family:
            transit_tech = Dimension(
                "planner.transit_technique", "choice", choices=(NO_TRANSIT, *self.transit_family)
            ).suggest(trial)
        if transit_tech != NO_TRANSIT:
            chosen.insert(0 if not chosen else len(chosen), transit_tech)
            cfg["transit"] = Dimension("planner.transit", "choice", choices=self.transits).suggest(
                trial
            )
            cfg["c"] = self._planner_dim("c").suggest(trial)
            z = self._planner_dim("zones")
            cfg["zones"] = (
                Dimension("planner.zones.north", z.kind, z.lo, z.hi, z.log).suggest(trial),
                Dimension("planner.zones.east", z.kind, z.lo, z.hi, z.log).suggest(trial),
            )
            cfg["hit_threshold"] = self._planner_dim("hit_threshold").suggest(trial)
        if "scaling" in chosen:
            cfg["f"] = self._planner_dim("f").suggest(trial)
        if chosen:
            cfg["block_steps"] = self._planner_dim("block_steps").suggest(trial)
        # orientation first, then the transit technique, then the rest (the thesis' order)
        order = {"orientation": 0}
        cfg["techniques"] = tuple(sorted(chosen, key=lambda t: (order.get(t, 1), t == "scaling")))
        models = option_models()
        extra: dict[str, Any] = dict(self.base.get("extra", {}) or {})
        for t in cfg["techniques"]:
            for key in models[t].model_fields:
                if key in EXTRA_WINDOWS and key not in extra:
                    word = self._word_dim(t, key)
                    pick = word.suggest(trial) if word is not None else NUMBER
                    extra[key] = self._extra_dim(t, key).suggest(trial) if pick == NUMBER else pick
        cfg["extra"] = extra
        return cfg

    def params_of(self, cfg: Mapping[str, Any]) -> dict[str, Any]:
        """The trial parameters that :meth:`suggest` turns into ``cfg`` (a hand-set
        configuration given to the study as a first trial: ``Study.enqueue_trial``).
        Options outside the space are refused: a warm start must be a point of it."""
        system = cfg.get("system", "arnold")
        techs = tuple(cfg.get("techniques", ()))
        out: dict[str, Any] = {"planner.system": system, f"planner.index.{system}": cfg["index"]}
        for t in self.switches:
            out[f"technique.{t}"] = t in techs
        transit = [t for t in techs if t in self.transit_family]
        if self.transit_family:
            out["planner.transit_technique"] = transit[0] if transit else NO_TRANSIT
        defaults = PlannerOptions()
        if transit:
            out["planner.transit"] = cfg["transit"]
            out["planner.c"] = cfg.get("c", defaults.c)
            zones = cfg.get("zones", defaults.zones)
            out["planner.zones.north"], out["planner.zones.east"] = zones
            out["planner.hit_threshold"] = cfg.get("hit_threshold", defaults.hit_threshold)
        if "scaling" in techs:
            out["planner.f"] = cfg.get("f", defaults.f)
        if techs:
            out["planner.block_steps"] = cfg.get("block_steps", defaults.block_steps)
        models = option_models()
        extra = cfg.get("extra", {}) or {}
        for t in techs:
            for key in models[t].model_fields:
                if key in EXTRA_WINDOWS:
                    value = extra.get(key, models[t].model_fields[key].default)
                    if self._word_dim(t, key) is not None:
                        is_word = isinstance(value, str) or value is None
                        word = ("none" if value is None else value) if is_word else NUMBER
                        out[f"extra.{key}.form"] = word
                        if is_word:
                            continue
                    out[f"extra.{key}"] = value
        return out

    def _planner_dim(self, name: str) -> Dimension:
        return dimension(
            f"planner.{name}", option_spec(PlannerOptions, name), PLANNER_WINDOWS[name]
        )


def parse_names(text: str, registry: Mapping[str, Any], what: str) -> tuple[str, ...]:
    """A comma list of registry names (``all``: every one), for the CLI."""
    if text.strip().lower() == "all":
        return tuple(sorted(registry))
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise InvalidInputError(what, "give at least one name")
    for n in names:
        if n not in registry:
            raise InvalidInputError(what, f"unknown {n!r}; known: {', '.join(sorted(registry))}")
    return names


def count_values(dims: Sequence[Dimension]) -> float:
    """A rough size of the space (product of the choices and of the integer ranges)."""
    size = 1.0
    for d in dims:
        if d.kind == "choice":
            size *= len(d.choices)
        elif d.kind == "int":
            size *= d.hi - d.lo + 1
        else:
            size = math.inf
    return size


__all__ = [
    "EXTRA_WINDOWS",
    "PLANNER_WINDOWS",
    "Dimension",
    "SearchSpace",
    "dimension",
    "parse_names",
]
