"""Per-client limits, so one client cannot take the service: active jobs, websockets, simulations
per second; beyond each, 429 with Retry-After.

A client is its address. With HELITUNE_TOKEN set every client presents the same shared token, so
the token names no one; behind a reverse proxy, list the proxy in HELITUNE_TRUSTED_PROXIES (its
X-Forwarded-For then names the client) or every client is the proxy. Nobody else's X-Forwarded-For
is read (backend.core.server.uvicorn_options), so a client cannot rename itself past a limit.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from contextlib import asynccontextmanager
from collections.abc import AsyncIterator

from fastapi import HTTPException
from starlette.requests import HTTPConnection
from starlette.websockets import WebSocket

from .denial import deny

TOO_MANY = {429: {"description": "a per-client or service limit is reached; retry after `Retry-After` seconds",
                  "headers": {"Retry-After": {"description": "seconds to wait", "schema": {"type": "integer"}}}}}
QUEUE_RETRY_SECONDS = 5  # a job slot frees when a job ends: a few seconds is a fair guess
SOCKET_RETRY_SECONDS = 5  # a websocket slot frees when the client closes one: no better guess


def client_of(connection: HTTPConnection) -> str:
    return connection.client.host if connection.client else "unknown"


def too_many(detail: str, retry_after: float) -> HTTPException:
    return HTTPException(429, detail, headers={"Retry-After": str(max(1, math.ceil(retry_after)))})


class RateLimiter:
    """A token bucket per client: `rate` per second, bursts of `burst`."""

    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst = rate, burst
        self._buckets: dict[str, tuple[float, float]] = {}

    def take(self, client: str, now: float | None = None) -> float:
        """0 if the client may go now (one token taken), else the seconds until it may."""
        now = time.monotonic() if now is None else now
        tokens, last = self._buckets.get(client, (self.burst, now))
        tokens = min(self.burst, tokens + (now - last) * self.rate)
        if tokens >= 1:
            self._buckets[client] = (tokens - 1, now)
            if len(self._buckets) > 10_000:  # forget idle clients (a full bucket is the default)
                self._buckets = {c: b for c, b in self._buckets.items() if b[0] < self.burst}
            return 0.0
        self._buckets[client] = (tokens, now)
        return (1 - tokens) / self.rate


class SocketCounter:
    """Open websockets per client."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self._open: dict[str, int] = defaultdict(int)

    @asynccontextmanager
    async def hold(self, client: str) -> AsyncIterator[bool]:
        """Yields False (and holds nothing) when the client has `limit` open already."""
        if self._open[client] >= self.limit:
            yield False
            return
        self._open[client] += 1
        try:
            yield True
        finally:
            self._open[client] -= 1
            if not self._open[client]:
                del self._open[client]


async def simulate_rate(connection: HTTPConnection) -> None:
    """Route dependency: at most HELITUNE_CLIENT_SIMULATE_RATE simulations per second per client."""
    wait = connection.app.state.simulate_limiter.take(client_of(connection))
    if wait:
        raise too_many("too many simulations from this client (HELITUNE_CLIENT_SIMULATE_RATE)", wait)


@asynccontextmanager
async def socket_slot(websocket: WebSocket) -> AsyncIterator[bool]:
    """Hold one of the client's HELITUNE_CLIENT_MAX_WEBSOCKETS; refuse the handshake (429) if none is free."""
    async with websocket.app.state.sockets.hold(client_of(websocket)) as free:
        if not free:
            await deny(websocket, 429, "too many websockets from this client (HELITUNE_CLIENT_MAX_WEBSOCKETS)",
                       headers={"Retry-After": str(SOCKET_RETRY_SECONDS)})
        yield free
