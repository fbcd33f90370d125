"""Fleet vehicles from plain values (a ``--fleet`` file, later a mission's ``vehicles``).

:func:`vehicle_specs` turns a list of per-vehicle objects into
:class:`~uavchaos.planning.fleet.planner.VehicleSpec`. Keys: every
:class:`~uavchaos.planning.types.Vehicle` field (``speed_mps``, ``altitude_m``, ``model``,
``max_accel_mps2``, ...), the sensor's ``sensing_range_m``, ``sensor_model`` and
``cell_m``, and ``start_ne`` ``[north_m, east_m]``. A missing key takes the default
vehicle's / sensor's value; a missing ``start_ne`` the default start of that index.
Errors name ``vehicles[k].<key>``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

from uavchaos.errors import InvalidInputError
from uavchaos.planning.fleet.darp import MAX_VEHICLES
from uavchaos.planning.fleet.planner import VehicleSpec
from uavchaos.planning.types import Sensor, Vehicle

__all__ = ["SENSOR_KEYS", "vehicle_specs"]

#: per-vehicle key -> Sensor field
SENSOR_KEYS = {"sensing_range_m": "range_m", "sensor_model": "model", "cell_m": "cell_m"}
_VEHICLE_KEYS = tuple(f.name for f in dataclasses.fields(Vehicle))


def _start(value: Any, field: str) -> tuple[float, float]:
    if not (isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 2):
        raise InvalidInputError(field, f"must be [north_m, east_m], got {value!r}")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        raise InvalidInputError(field, f"must be two numbers, got {value!r}")
    north, east = float(value[0]), float(value[1])
    if not (math.isfinite(north) and math.isfinite(east)):
        raise InvalidInputError(field, "coordinates must be finite")
    return (north, east)


def vehicle_specs(
    items: Any,
    default_vehicle: Vehicle,
    default_sensor: Sensor,
    default_starts_ne: Sequence[tuple[float, float]] | None = None,
) -> list[VehicleSpec]:
    """Validate ``items`` (a list of objects) into vehicle specs (see module docstring).

    ``default_starts_ne[k]`` is vehicle ``k``'s start when its object has no
    ``start_ne``; without it, ``start_ne`` is required.
    """
    if not isinstance(items, list):
        raise InvalidInputError("vehicles", "must be a list of vehicle objects")
    if not 1 <= len(items) <= MAX_VEHICLES:
        raise InvalidInputError("vehicles", f"must hold 1 to {MAX_VEHICLES} vehicles")
    specs: list[VehicleSpec] = []
    for k, item in enumerate(items):
        name = f"vehicles[{k}]"
        if not isinstance(item, Mapping):
            raise InvalidInputError(name, "must be an object")
        unknown = sorted(set(item) - set(_VEHICLE_KEYS) - set(SENSOR_KEYS) - {"start_ne"})
        if unknown:
            known = ", ".join((*_VEHICLE_KEYS, *SENSOR_KEYS, "start_ne"))
            raise InvalidInputError(f"{name}.{unknown[0]}", f"unknown key; known: {known}")
        v_kw = {key: item[key] for key in _VEHICLE_KEYS if key in item}
        s_kw = {SENSOR_KEYS[key]: item[key] for key in SENSOR_KEYS if key in item}
        try:
            vehicle = dataclasses.replace(default_vehicle, **v_kw)
        except InvalidInputError as exc:
            raise InvalidInputError(
                f"{name}.{exc.field.removeprefix('vehicle.')}", exc.reason
            ) from None
        try:
            sensor = dataclasses.replace(default_sensor, **s_kw)
        except InvalidInputError as exc:
            field = exc.field.removeprefix("sensor.")
            back = {v: k for k, v in SENSOR_KEYS.items()}
            raise InvalidInputError(f"{name}.{back.get(field, field)}", exc.reason) from None
        if "start_ne" in item:
            start = _start(item["start_ne"], f"{name}.start_ne")
        elif default_starts_ne is not None and k < len(default_starts_ne):
            start = default_starts_ne[k]
        else:
            raise InvalidInputError(f"{name}.start_ne", "is required")
        specs.append(VehicleSpec(vehicle, sensor, start))
    return specs
