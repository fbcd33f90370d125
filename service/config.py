"""Service settings, read from environment variables prefixed ``UAVCHAOS_``.

Example: ``UAVCHAOS_PORT=8080 UAVCHAOS_API_KEYS='["k1","k2"]' uavchaos serve``.
Lists may also be given comma-separated (``UAVCHAOS_API_KEYS=k1,k2``).
"""

from __future__ import annotations

import ipaddress
import json
from pathlib import Path
from typing import Annotated

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict


def is_loopback_host(host: str) -> bool:
    """True when ``host`` only accepts connections from this machine."""
    if host in ("localhost", "localhost.localdomain"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Settings(BaseSettings):
    """Everything the service can be tuned with; defaults suit a single 2-core box."""

    model_config = SettingsConfigDict(env_prefix="UAVCHAOS_", extra="ignore")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    db_path: Path = Path("uavchaos.sqlite3")
    #: Accepted API keys (header ``X-API-Key``). Required when ``host`` is not loopback.
    api_keys: Annotated[list[str], NoDecode] = Field(default_factory=list)
    #: Largest coverage grid (cells of the area's bounding box) a mission may have -> 413.
    max_area_cells: int = Field(4_000_000, ge=1)
    #: Largest request body in bytes -> 413.
    max_request_bytes: int = Field(1_000_000, ge=1024)
    #: Missions still running (not completed/cancelled) per API key -> 429.
    max_active_missions: int = Field(32, ge=1)
    #: Open waypoint streams (HTTP + WebSocket) over the whole service -> 429.
    max_open_streams: int = Field(256, ge=1)
    #: Fastest a single stream may deliver (waypoints per second); streams are paced to it.
    max_stream_rate_wps: float = Field(20_000.0, gt=0)
    #: A finite mission is computed to its end in the background, at most this many samples.
    max_mission_samples: int = Field(5_000_000, ge=1)
    #: Largest number of samples an artifact (PNG/GeoJSON/CSV/plan) is built from.
    max_artifact_samples: int = Field(2_000_000, ge=1)
    #: How far (samples) a patrol's shared generator runs ahead of its furthest reader.
    lookahead_samples: int = Field(20_000, ge=1)
    #: Recent samples every mission keeps in memory for its live readers.
    buffer_samples: int = Field(50_000, ge=1)
    #: After creation a mission's generator waits this long for a first reader before
    #: computing ahead on its own (see MissionRunner._wait_first_reader).
    background_start_s: float = Field(0.25, ge=0.0, le=60.0)
    #: A planner checkpoint every this many samples (0: none): a reader behind the memory
    #: window regenerates from the nearest checkpoint instead of from seq 0, and a patrol
    #: restarted with the same database continues from its latest stored checkpoint.
    checkpoint_samples: int = Field(50_000, ge=0)
    #: Checkpoints kept in memory per mission (thinned to every other one when full),
    #: and the memory they may take per mission (MiB; each holds a copy of the coverage
    #: map, one byte per grid cell): the smaller bound wins, at least 2 are kept.
    max_checkpoints: int = Field(32, ge=2, le=10_000)
    checkpoint_budget_mib: float = Field(16.0, gt=0, le=65_536)
    #: Checkpoints of a patrol kept in the database (the latest ones).
    stored_checkpoints: int = Field(4, ge=0, le=1_000)
    #: Progress is written to the database at most this often per mission (seconds).
    progress_interval_s: float = Field(0.5, ge=0.0)
    #: ``sys.setswitchinterval`` while the service runs (see service/main.py); process-
    #: wide, so only ``uavchaos serve`` sets it (0.0005) unless given here.
    gil_switch_interval_s: float | None = Field(None, gt=0, le=0.1)
    log_level: str = "info"
    #: MAVLink 2 signing key (64 hex chars) for flights that do not bring their own; with a
    #: key, the streamer signs what it sends and refuses unsigned messages.
    mavlink_signing_key_hex: str | None = Field(None, pattern="^[0-9a-fA-F]{64}$")
    #: Map tiles drawn under a mission that has a WGS84 origin, in the operator console
    #: (a Leaflet URL template, e.g. ``https://tiles.example/{z}/{x}/{y}.png``; unset: the
    #: console draws local metres only and needs no tile server).
    tile_url: str | None = Field(None, max_length=500, pattern=r"^(https?://|/)\S*\{z\}\S*$")
    tile_attribution: str = Field("", max_length=500)
    #: Tuned profiles (``uavchaos tune --out``, docs/tuning.md) a mission names with
    #: ``planner: {"profile": NAME}``: the file ``<profiles_dir>/<NAME>.json`` (unset: none).
    profiles_dir: Path | None = None
    #: The learned intruder of a mission's metrics.json (``metrics.learned_intruder``,
    #: service/intruder.py): trained models are cached here, one pickle per planner
    #: configuration (unset: ``intruder-cache/`` beside the database). Unpickling runs
    #: code: trust this directory like the code.
    intruder_cache_dir: Path | None = None
    #: Training flights' seeds (the mission's own seed is skipped: it is the held-out one).
    intruder_train_seeds: list[int] = Field(
        default_factory=lambda: list(range(11, 22)), min_length=1, max_length=64
    )
    #: A training flight stops at the mission's stop or after this many seconds of plan.
    intruder_max_train_s: float = Field(3000.0, gt=60.0, le=100_000.0)
    #: The cache's bound (MiB of pickles): past it the least recently used are deleted
    #: after a training (a model of 40,000 rows holds its k-NN data: tens of MiB).
    intruder_cache_max_mib: float = Field(2048.0, gt=0.0, le=10**7)

    @field_validator("api_keys", mode="before")
    @classmethod
    def _split_keys(cls, v: object) -> object:
        if isinstance(v, str):
            s = v.strip()
            if s.startswith("["):
                return json.loads(s)
            return [k.strip() for k in s.split(",") if k.strip()]
        return v

    @property
    def require_api_key(self) -> bool:
        return bool(self.api_keys) or not is_loopback_host(self.host)
