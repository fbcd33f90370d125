"""The mock's own geodesy: NED metres about a WGS84 origin <-> latitude/longitude/altitude.

Independent of the streamer's ``uavchaos.mavlink.geo`` (same formulas, both from pymap3d),
so a geodesy mistake on one side of the link is not agreed by the other.
"""

from __future__ import annotations

from typing import NamedTuple

import pymap3d


class GeoOrigin(NamedTuple):
    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL (ellipsoid height treated as AMSL; the offset cancels locally)


DEFAULT_ORIGIN = GeoOrigin(47.397742, 8.545594, 488.0)


def parse_origin(text: str, field: str = "origin") -> GeoOrigin:
    """``"LAT,LON,ALT"`` -> :class:`GeoOrigin`; raises ``ValueError`` naming ``field``."""
    parts = text.split(",")
    if len(parts) != 3:
        raise ValueError(f"{field}: expected LAT,LON,ALT, got {text!r}")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"{field}: expected three numbers, got {text!r}") from None
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise ValueError(f"{field}: latitude/longitude out of range in {text!r}")
    return GeoOrigin(lat, lon, alt)


def ned_to_geodetic(
    origin: GeoOrigin, north_m: float, east_m: float, down_m: float
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m) of a NED point about ``origin``."""
    lat, lon, alt = pymap3d.ned2geodetic(
        north_m, east_m, down_m, origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    return float(lat), float(lon), float(alt)


def geodetic_to_ned(
    origin: GeoOrigin, lat_deg: float, lon_deg: float, alt_m: float
) -> tuple[float, float, float]:
    """(north_m, east_m, down_m) of a geodetic point about ``origin``."""
    n, e, d = pymap3d.geodetic2ned(
        lat_deg, lon_deg, alt_m, origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    return float(n), float(e), float(d)
