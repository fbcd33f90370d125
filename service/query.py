"""Unknown query parameters are errors (422 naming them), as unknown body fields are.

FastAPI ignores a query parameter an endpoint does not declare, so ``?from=5`` (for
``from_seq``) or ``?format=csv`` would silently stream from seq 0 in the default format.
:func:`reject_unknown_query` is an app-wide dependency (``service/main.py``): on a
``/v1`` HTTP route, every query name must be one the route's endpoint or its dependencies
declare. WebSockets keep their own error protocol (``{"event": "error"}``, close 4422).
"""

from __future__ import annotations

from fastapi.dependencies.models import Dependant
from fastapi.exceptions import RequestValidationError
from fastapi.routing import APIRoute
from starlette.requests import HTTPConnection

#: the attribute a route keeps its declared query names in (routes define ``__eq__``, so
#: they cannot key a dict, and an ``id`` could be reused by another app's route)
_ATTR = "_uavchaos_query_names"


def _query_names(dependant: Dependant) -> set[str]:
    """The query names of an endpoint and (recursively) of its dependencies."""
    names = {p.alias for p in dependant.query_params}
    for sub in dependant.dependencies:
        names |= _query_names(sub)
    return names


def _declared(route: APIRoute) -> frozenset[str]:
    names = getattr(route, _ATTR, None)
    if names is None:
        names = frozenset(_query_names(route.dependant))
        setattr(route, _ATTR, names)
    return names


async def reject_unknown_query(conn: HTTPConnection) -> None:
    """422 with ``loc: ["query", name]`` for a query parameter the route does not take."""
    if conn.scope.get("type") != "http" or not conn.url.path.startswith("/v1/"):
        return
    route = conn.scope.get("route")
    if not isinstance(route, APIRoute):
        return
    known = _declared(route)
    unknown = [k for k in conn.query_params if k not in known]
    if unknown:
        hint = ", ".join(sorted(known)) or "none"
        raise RequestValidationError(
            [
                {
                    "loc": ("query", name),
                    "msg": f"unknown query parameter; this endpoint takes: {hint}",
                    "type": "extra_forbidden",
                }
                for name in dict.fromkeys(unknown)
            ]
        )
