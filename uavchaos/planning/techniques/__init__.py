"""Chaos control techniques (thesis Ch. 4) as pluggable strategies.

A technique is an object with a ``name`` and ``after_block(planner, block)``, a generator
of extra blocks it flies (possibly none) after the planner's motion block; what it may
use of the planner is :class:`~uavchaos.planning.techniques.contract.PlannerView`. The
registry :data:`TECHNIQUES` maps names (as used in ``PlannerConfig.techniques`` and on
the command line) to factories taking the
:class:`~uavchaos.planning.planner.PlannerConfig`; :data:`TECHNIQUE_OPTIONS` maps them
to the technique's option model (a :class:`~uavchaos.planning.options.TechniqueOptions`),
whose fields are the keys the technique reads from ``PlannerConfig.extra``.

``extra`` is checked as a whole: a key no registered technique declares is an error
naming ``planner.extra.<key>``; every declared key's value is validated by every model
that declares it, whether or not its technique is enabled (so a value is valid or not
whatever the technique list); an option of a technique that is not enabled is then
accepted and ignored (one ``extra`` can be shared by configurations that differ only in
their techniques).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from uavchaos.errors import InvalidInputError
from uavchaos.planning.options import TechniqueOptions

if TYPE_CHECKING:
    from uavchaos.planning.planner import PlannerConfig
    from uavchaos.planning.techniques.contract import Technique

TECHNIQUES: dict[str, Callable[[Any], Technique]] = {}
TECHNIQUE_OPTIONS: dict[str, type[TechniqueOptions]] = {}


def register(
    name: str, options: type[TechniqueOptions] = TechniqueOptions
) -> Callable[[Callable[[Any], Technique]], Callable[[Any], Technique]]:
    """Register a technique factory under ``name`` with its option model."""

    def deco(factory: Callable[[Any], Technique]) -> Callable[[Any], Technique]:
        TECHNIQUES[name] = factory
        TECHNIQUE_OPTIONS[name] = options
        return factory

    return deco


def _load() -> None:
    # Import the technique modules so that they register themselves.
    import importlib
    import pkgutil

    for info in pkgutil.iter_modules(__path__):
        if not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")


def technique_names() -> list[str]:
    """The registered techniques' names, sorted (tests iterate over these)."""
    _load()
    return sorted(TECHNIQUES)


def option_models() -> dict[str, type[TechniqueOptions]]:
    """Every registered technique's option model, by technique name."""
    _load()
    return dict(TECHNIQUE_OPTIONS)


def extra_keys() -> dict[str, list[str]]:
    """Every declared ``extra`` key -> the techniques declaring it."""
    out: dict[str, list[str]] = {}
    for name, model in option_models().items():
        for key in model.model_fields:
            out.setdefault(key, []).append(name)
    return out


def check_extra(extra: Mapping[str, Any]) -> None:
    """Refuse an unknown key and validate every declared one (see the module doc)."""
    keys = extra_keys()
    for key in extra:
        if key not in keys:
            raise InvalidInputError(
                f"planner.extra.{key}",
                "unknown technique option; known: " + ", ".join(sorted(keys)),
            )
    for model in dict.fromkeys(option_models().values()):
        model.from_extra(extra)


def validate_techniques(config: PlannerConfig) -> None:
    if not config.techniques and not config.extra:
        # nothing to check (every model's defaults are valid) and nothing to build: the
        # plain planner does not import the technique modules (start-up, docs/tuning.md)
        return
    _load()
    seen = set()
    for name in config.techniques:
        if name not in TECHNIQUES:
            known = ", ".join(sorted(TECHNIQUES)) or "none available"
            raise InvalidInputError(
                "planner.techniques", f"unknown technique {name!r}; known: {known}"
            )
        if name in seen:
            raise InvalidInputError("planner.techniques", f"technique {name!r} given twice")
        seen.add(name)
    check_extra(config.extra)
    build_techniques(config)  # a technique may check more when it is made


def build_techniques(config: PlannerConfig) -> list[Technique]:
    """Instantiate the configured techniques; a bad option value (in ``config.extra``)
    becomes an :class:`InvalidInputError` naming ``planner.extra``, not a bare
    ``ValueError`` from deep inside a technique."""
    if not config.techniques:
        return []
    _load()
    out = []
    for name in config.techniques:
        try:
            out.append(TECHNIQUES[name](config))
        except InvalidInputError:
            raise
        except (ValueError, TypeError, KeyError) as exc:
            raise InvalidInputError("planner.extra", f"technique {name!r}: {exc}") from None
    return out
