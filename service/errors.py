"""HTTP error mapping: every problem is a JSON ``detail`` naming the field and the reason.

Library :class:`~uavchaos.errors.InvalidInputError` -> 422 with ``loc = ["body", ...field]``;
request validation errors -> 422 (pydantic's ``loc``/``msg``/``type``, without echoing the
input, which may hold NaN); limits -> 413/429.
"""

from __future__ import annotations

import logging
import re
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from service.schemas import ErrorOut
from uavchaos.errors import InvalidInputError

log = logging.getLogger("uavchaos.service")


class LimitExceeded(Exception):
    """A configured limit: ``status_code`` 413 (too large) or 429 (too many / too fast)."""

    def __init__(self, status_code: int, field: str, reason: str) -> None:
        super().__init__(reason)
        self.status_code = status_code
        self.field = field
        self.reason = reason


def field_loc(field: str, prefix: str = "body") -> list[str | int]:
    """``"obstacles[2].geometry"`` -> ``["body", "obstacles", 2, "geometry"]``."""
    loc: list[str | int] = [prefix]
    for part in field.split("."):
        m = re.fullmatch(r"([^\[\]]*)((?:\[\d+\])*)", part)
        if m is None:
            loc.append(part)
            continue
        if m.group(1):
            loc.append(m.group(1))
        loc.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return loc


def error_body(loc: list[str | int], msg: str, type_: str) -> dict[str, Any]:
    return {"detail": [{"loc": loc, "msg": msg, "type": type_}]}


def install_handlers(app: FastAPI) -> None:
    @app.exception_handler(InvalidInputError)
    async def _invalid(request: Request, exc: InvalidInputError) -> JSONResponse:
        return JSONResponse(
            error_body(field_loc(exc.field), exc.reason, "invalid_input"), status_code=422
        )

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        items = []
        for e in exc.errors():
            loc = [p if isinstance(p, int) else str(p) for p in e.get("loc", ())]
            items.append(
                {
                    "loc": loc,
                    "msg": str(e.get("msg", "invalid")),
                    "type": str(e.get("type", "value_error")),
                }
            )
        return JSONResponse({"detail": items}, status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        if exc.status_code == 400 and "parsing the body" in str(exc.detail):
            # an undecodable body is invalid input like any other: 422, ``loc: ["body"]``
            return JSONResponse(
                error_body(["body"], "the body is not valid UTF-8 JSON", "json_invalid"),
                status_code=422,
            )
        return await http_exception_handler(request, exc)

    @app.exception_handler(LimitExceeded)
    async def _limit(request: Request, exc: LimitExceeded) -> JSONResponse:
        loc = field_loc(exc.field) if exc.field else ["body"]
        headers = {"Retry-After": "1"} if exc.status_code == 429 else None
        return JSONResponse(
            error_body(loc, exc.reason, "limit_exceeded"),
            status_code=exc.status_code,
            headers=headers,
        )


#: OpenAPI ``responses`` shared by the routes.
def responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    text = {
        401: "missing or unknown API key",
        404: "no such mission (for this API key)",
        409: "the artifact cannot be made for this mission",
        413: "request or area too large",
        422: "invalid input: ``detail[].loc`` names the field, ``msg`` the reason",
        429: "too many missions / streams, or too fast a stream",
    }
    return {c: {"model": ErrorOut, "description": text[c]} for c in codes}


class BodySizeLimit:
    """ASGI middleware: an HTTP request body over ``max_bytes`` is answered with a JSON
    413 (``loc = ["body"]``, as every other limit) instead of a plain-text one. A declared
    ``Content-Length`` is refused before any of the body is read; a chunked body is
    counted as it arrives, and the request is refused once it passes the limit."""

    def __init__(self, app: Any, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = int(max_bytes)

    async def _refuse(self, send: Any) -> None:
        body = JSONResponse(
            error_body(["body"], f"the request body is over {self.max_bytes} bytes", "too_large"),
            status_code=413,
        )
        await send({"type": "http.response.start", "status": 413, "headers": body.raw_headers})
        await send({"type": "http.response.body", "body": body.body})

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = -1
                if declared > self.max_bytes:
                    await self._refuse(send)
                    return
        seen = 0
        started = False
        too_large = False

        async def counted_receive() -> Any:
            nonlocal seen, too_large
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    too_large = True
                    raise _BodyTooLarge
            return message

        async def tracked_send(message: Any) -> None:
            nonlocal started
            if too_large:  # whatever the app made of the cut body, the answer is 413
                if not started:
                    started = True
                    await self._refuse(send)
                return
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted_receive, tracked_send)
        except Exception:  # ours (maybe inside an exception group), or the app's on a cut body
            if not too_large:
                raise
            if not started:
                await self._refuse(send)


class _BodyTooLarge(Exception):
    """Raised into the app when a streamed body passes the limit."""
