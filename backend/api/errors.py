"""Error responses: 422 whose messages name the field, heli_core errors, 404/409/429, 413 bodies."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from heli_core.cost import COST_FIELD_NAMES
from heli_core.errors import FieldError

from ..jobs import JobConflict, JobNotFound, NotYours, QueueFull

# error responses for the OpenAPI document
NOT_FOUND = {404: {"description": "unknown job id", "content": {"application/json": {
    "example": {"detail": "job 42 not found"}}}}}
CONFLICT = {409: {"description": "the job's state does not allow it", "content": {"application/json": {
    "example": {"detail": "job 3 is already completed"}}}}}
NOT_YOURS = {403: {"description": "submitted by another client (the caller is neither it nor the admin token)",
                   "content": {"application/json": {"example": {
                       "detail": "job 3 was submitted by another client: only it, or the holder of "
                                 "HELITUNE_ADMIN_TOKEN, may cancel it"}}}}}
TOO_LARGE = {413: {"description": "body over HELITUNE_MAX_BODY_BYTES"}}
QUEUE_FULL = {429: {"description": "HELITUNE_MAX_QUEUED jobs are already waiting, or this client has "
                                   "HELITUNE_CLIENT_MAX_ACTIVE_JOBS queued or running; see Retry-After",
                    "headers": {"Retry-After": {"description": "seconds", "schema": {"type": "integer"}}}}}


def _field_path(loc: tuple | list) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path"):
        parts = parts[1:]
    return ".".join(parts)


def clean_errors(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """FastAPI's shape, with the field named in each message and no echoed input (it may be
    NaN, which JSON cannot carry, or a whole oversized value)."""
    out = []
    for error in errors:
        loc = list(error.get("loc", ()))
        path, msg = _field_path(loc), str(error.get("msg", "invalid"))
        if path and not msg.startswith(path + ":"):
            own = path.split(".")[-1] + ": "  # heli_core's messages start with the bare field name
            msg = f"{path}: {msg[len(own):] if msg.startswith(own) else msg}"
        if error.get("type") == "extra_forbidden" and len(loc) == 2 and loc[1] in COST_FIELD_NAMES:
            msg += f"; a cost field goes inside `cost`: {{\"cost\": {{\"{loc[1]}\": ...}}}} (GET /api/cost-fields)"
        out.append({"loc": loc, "msg": msg, "type": error.get("type", "value_error")})
    return out


MALFORMED = {400: {"description": "the body is not JSON (syntax or encoding)", "content": {"application/json": {
    "example": {"detail": "the request body is not valid JSON: Expecting ',' delimiter at line 1 column 9"}}}}}


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = list(exc.errors())
        malformed = [e for e in errors if e.get("type") == "json_invalid"]
        if malformed:  # one status for a body that is not JSON at all: 400 (FastAPI's own parse errors too)
            reason = (malformed[0].get("ctx") or {}).get("error", "")
            return JSONResponse({"detail": f"the request body is not valid JSON{': ' + reason if reason else ''}"},
                                status_code=400)
        return JSONResponse({"detail": clean_errors(errors)}, status_code=422)

    @app.exception_handler(FieldError)
    async def field_error(request: Request, exc: FieldError) -> JSONResponse:
        """Any heli_core validation error a route lets through: the 422 of the body field its loc names."""
        errors = [{"loc": ("body", *exc.loc), "msg": str(exc), "type": "value_error"}]
        return JSONResponse({"detail": clean_errors(errors)}, status_code=422)

    @app.exception_handler(JobNotFound)
    async def not_found(request: Request, exc: JobNotFound) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=404)

    @app.exception_handler(JobConflict)
    async def conflict(request: Request, exc: JobConflict) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=409)

    @app.exception_handler(NotYours)
    async def not_yours(request: Request, exc: NotYours) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=403)

    @app.exception_handler(QueueFull)
    async def queue_full(request: Request, exc: QueueFull) -> JSONResponse:
        from .fairness import QUEUE_RETRY_SECONDS

        return JSONResponse({"detail": str(exc)}, status_code=429,
                            headers={"retry-after": str(QUEUE_RETRY_SECONDS)})


def api_fallback(app: FastAPI):
    """The last /api route: 405 with the right Allow for a path of the OpenAPI document and a
    method it does not list, an OPTIONS answer with Allow, else a JSON 404 (never the static
    mount's answers)."""
    from starlette.routing import compile_path

    table: list[tuple[Any, set[str]]] = []

    async def fallback(request: Request) -> Response:
        if not table:
            for path, item in app.openapi()["paths"].items():
                methods = {m.upper() for m in item} | ({"HEAD"} if "get" in item else set())
                table.append((compile_path(path)[0], methods))
        allowed = set().union(*(methods for regex, methods in table if regex.match(request.url.path)))
        if not allowed:
            return JSONResponse({"detail": f"no such API route: {request.url.path}"}, status_code=404)
        allow = ", ".join(sorted(allowed | {"OPTIONS"}))
        if request.method == "OPTIONS":
            return Response(status_code=204, headers={"allow": allow})
        return JSONResponse({"detail": f"method {request.method} not allowed on {request.url.path}; allowed: {allow}"},
                            status_code=405, headers={"allow": allow})

    return fallback


class BodySizeLimit:
    """Read the whole body first (at most `max_bytes`), answer 413 beyond, else pass it on."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = dict(scope["headers"]).get(b"content-length")
        if length is not None and (not length.isdigit() or int(length) > self.max_bytes):
            await self._reject(scope, receive, send)
            return
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                await self._reject(scope, receive, send)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body, replayed = b"".join(chunks), False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _reject(self, scope: Scope, receive: Receive, send: Send) -> None:
        response = JSONResponse({"detail": f"request body larger than {self.max_bytes} bytes "
                                           f"(HELITUNE_MAX_BODY_BYTES)"}, status_code=413,
                                headers={"connection": "close"})
        await response(scope, receive, send)
