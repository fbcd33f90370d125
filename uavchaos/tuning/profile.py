"""Profiles: a tuned result saved as JSON (every planner option + the study's provenance).

A profile is read back through the same declarations as any request: its ``planner``
section must hold valid :class:`~uavchaos.planning.options.PlannerOptions` (checked by
building a :class:`~uavchaos.planning.planner.PlannerConfig`), and errors name the field
(``profile.planner.c``). The seed is not part of a profile: it is the mission's.

Precedence (``uavchaos plan --profile``, the service's ``planner.profile``): the
profile's values are the base, an option given explicitly (a flag, a key of the
request's ``planner``) overrides it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from uavchaos.errors import InvalidInputError
from uavchaos.planning.options import PlannerOptions

FORMAT = "uavchaos-profile/1"
#: a profile's name: also its file name (``<name>.json``) in a profiles directory
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"


class Provenance(BaseModel):
    """Where a profile comes from (enough to rerun its study)."""

    model_config = ConfigDict(extra="allow")
    study: str
    sampler: str
    sampler_seed: int
    trials: int  # asked for
    completed: int
    failed: int
    trial: int  # the number of the trial taken
    area: str
    vehicle: dict[str, Any]
    sensor: dict[str, Any]
    target: float
    max_time_s: float
    seeds: list[int]
    objectives: list[str]
    values: list[float]
    pareto: list[dict[str, Any]] = Field(default_factory=list)
    pick: str = "best"
    uavchaos_version: str
    created_utc: str


class Profile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    format: Literal["uavchaos-profile/1"] = FORMAT
    name: Annotated[str, Field(pattern=NAME_PATTERN)]
    planner: dict[str, Any]
    provenance: Provenance

    def planner_values(self) -> dict[str, Any]:
        """The planner options as ``PlannerConfig`` keywords (lists as tuples)."""
        out = dict(self.planner)
        for key in ("techniques", "zones"):
            if isinstance(out.get(key), list):
                out[key] = tuple(out[key])
        return out


def planner_dict(cfg: dict[str, Any]) -> dict[str, Any]:
    """Every planner option (declared defaults filled in) as JSON values, seed dropped."""
    opts = PlannerOptions.model_validate({k: v for k, v in cfg.items() if k != "seed"})
    data = opts.model_dump(mode="json")
    data.pop("seed", None)
    return data


def check_planner(values: dict[str, Any], field: str) -> None:
    """Validate a profile's planner options as the library does; errors name
    ``<field>.planner.<option>``."""
    from uavchaos.planning.planner import PlannerConfig

    try:
        if "seed" in values:
            raise InvalidInputError("planner.seed", "a profile holds no seed (it is the mission's)")
        PlannerConfig(**values)
    except InvalidInputError as exc:
        raise InvalidInputError(f"{field}.{exc.field}", exc.reason) from None
    except TypeError as exc:  # an unknown key
        raise InvalidInputError(f"{field}.planner", str(exc)) from None


def profile_from_data(data: Any, field: str = "profile") -> Profile:
    """A validated :class:`Profile` from parsed JSON."""
    if not isinstance(data, dict):
        raise InvalidInputError(field, "must be a JSON object")
    try:
        prof = Profile.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        raise InvalidInputError(f"{field}.{loc}" if loc else field, err["msg"]) from None
    unknown = [k for k in prof.planner if k not in PlannerOptions.model_fields]
    if unknown:
        raise InvalidInputError(
            f"{field}.planner.{unknown[0]}",
            "unknown option; known: " + ", ".join(PlannerOptions.model_fields),
        )
    check_planner(prof.planner_values(), field)
    return prof


def load_profile(path: Path, field: str = "profile") -> Profile:
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise InvalidInputError(field, f"cannot read {path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise InvalidInputError(field, f"{path} is not valid JSON: {exc.msg}") from None
    except UnicodeDecodeError:
        raise InvalidInputError(field, f"{path} is not UTF-8 text (JSON expected)") from None
    return profile_from_data(data, field)


def profile_path(directory: Path, name: str, field: str = "planner.profile") -> Path:
    """``<directory>/<name>.json`` for a valid name (no path tricks)."""
    if not re.match(NAME_PATTERN, name):
        raise InvalidInputError(field, f"not a profile name: {name!r} (letters, digits, _ . -)")
    return Path(directory) / f"{name}.json"


def save_profile(profile: Profile, path: Path) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(profile.model_dump(mode="json"), indent=2) + "\n")
