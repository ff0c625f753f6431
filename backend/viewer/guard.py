"""viser's own port answers only this service's proxy (issue 29 item 6).

viser binds 127.0.0.1 and has no access control: any local program, and any web page the user's
browser opens (a websocket may go to any origin), could connect to its port and read the whole
scene. So each start draws a secret, and every request to viser's port (its page and its
websocket handshake) must carry it in the X-HeliTune-Viewer-Secret header and no Origin (a
browser always sends one; the proxy at /viewer never does), else 403. Only the proxy, behind the
token and Origin checks of backend.api.security, knows the secret.

viser 1.x offers no hook for this: its server calls websockets' ``serve`` with its own
``process_request``. ``guarded_serve`` wraps that call while viser's server starts (viser's
constructor returns once the port is bound), under a lock, so only that server is wrapped.
"""

from __future__ import annotations

import hmac
import secrets
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from http import HTTPStatus
from typing import Any

import websockets.asyncio.server as websocket_server

SECRET_HEADER = "X-HeliTune-Viewer-Secret"
_wrap_lock = threading.Lock()


def new_secret() -> str:
    return secrets.token_urlsafe(32)


def admitted(headers: Any, secret: str) -> bool:
    """The proxy's request: the secret (constant-time) and no Origin."""
    presented = headers.get(SECRET_HEADER) or ""
    return headers.get("Origin") is None and hmac.compare_digest(presented.encode(), secret.encode())


@contextmanager
def guarded_serve(secret: str) -> Iterator[None]:
    """While inside, a websockets server started refuses every request without the secret."""
    original = websocket_server.serve

    def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
        def check(connection: Any, request: Any) -> Any:
            if not admitted(request.headers, secret):
                return connection.respond(HTTPStatus.FORBIDDEN, "the 3D view is served by HeliTune at /viewer/\n")
            return process_request(connection, request) if process_request is not None else None

        return original(handler, *args, process_request=check, **kwargs)

    with _wrap_lock:
        websocket_server.serve = serve  # type: ignore[assignment]
        try:
            yield
        finally:
            websocket_server.serve = original  # type: ignore[assignment]
