"""``uavchaos serve``: run the mission service (FastAPI on uvicorn).

Settings come from ``UAVCHAOS_*`` environment variables (see ``service/config.py``);
the options here override them. Binding a non-loopback address requires API keys.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from uavchaos.cli import CLIError
from uavchaos.errors import InvalidInputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="run the mission service (REST + waypoint streams)")
    p.add_argument("--host", help="bind address (default 127.0.0.1; UAVCHAOS_HOST)")
    p.add_argument("--port", type=int, help="TCP port (default 8000; 0 = any free port)")
    p.add_argument("--db", dest="db_path", help="SQLite file (UAVCHAOS_DB_PATH)")
    p.add_argument(
        "--api-key",
        dest="api_keys",
        action="append",
        help="accepted API key (repeatable; UAVCHAOS_API_KEYS=k1,k2)",
    )
    p.add_argument("--log-level", default=None, help="uvicorn log level (info)")
    p.set_defaults(func=run)


def _check_db_path(path: Path) -> None:
    """Open the SQLite file as the store will (its directories made, service/db.py)
    before the server starts: a path that cannot be opened is one line, exit 2, not
    the app's start-up failing with a traceback."""
    import sqlite3

    if path.is_dir():
        raise InvalidInputError("--db", f"{path} is a directory, not a SQLite file")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        con = sqlite3.connect(path)
        try:
            con.execute("PRAGMA schema_version").fetchone()
        finally:
            con.close()
    except OSError as exc:
        raise InvalidInputError("--db", f"cannot create {path}: {exc.strerror}") from None
    except sqlite3.Error as exc:
        raise InvalidInputError("--db", f"cannot open {path} as SQLite: {exc}") from None


def run(args: argparse.Namespace) -> int:
    import uvicorn
    from pydantic import ValidationError

    from service.config import Settings
    from service.main import ConfigurationError, create_app

    overrides = {
        k: v
        for k, v in {
            "host": args.host,
            "port": args.port,
            "db_path": args.db_path,
            "api_keys": args.api_keys,
            "log_level": args.log_level,
            # the server process is ours: short GIL hand-overs (see service/main.py)
            "gil_switch_interval_s": None
            if os.environ.get("UAVCHAOS_GIL_SWITCH_INTERVAL_S")
            else 0.0005,
        }.items()
        if v is not None
    }
    try:
        settings = Settings(**overrides)
        app = create_app(settings)
    except ValidationError as exc:
        first = exc.errors()[0]
        raise CLIError(f"{'.'.join(map(str, first['loc']))}: {first['msg']}") from None
    except ConfigurationError as exc:
        raise CLIError(str(exc)) from None
    _check_db_path(Path(settings.db_path))
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        log_level=settings.log_level,
        ws="websockets-sansio",
        timeout_graceful_shutdown=5,
    )
    return 0
