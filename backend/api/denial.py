"""Refusing a websocket handshake: an HTTP answer where the server can send one, else a close code.

A module of its own, below both the access check (security.py) and the per-client limits
(fairness.py), which each refuse handshakes, so neither imports the other."""

from __future__ import annotations

from starlette.responses import PlainTextResponse
from starlette.websockets import WebSocket

CLOSE_UNAUTHORIZED = 4401  # application close codes of the streams
CLOSE_FORBIDDEN = 4403
CLOSE_TOO_MANY = 4429


async def deny(websocket: WebSocket, status: int, detail: str, headers: dict[str, str] | None = None) -> None:
    """Refuse the handshake with ``status`` (and ``headers``: a 429's Retry-After)."""
    if "websocket.http.response" in websocket.scope.get("extensions", {}):
        await websocket.send_denial_response(PlainTextResponse(detail, status_code=status, headers=headers))
    else:  # the server cannot send a response: a plain refusal (403)
        await websocket.close({401: CLOSE_UNAUTHORIZED, 429: CLOSE_TOO_MANY}.get(status, CLOSE_FORBIDDEN))
