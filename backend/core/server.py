"""How uvicorn serves the app: timeouts for slow clients, and the options `helitune serve` uses.

uvicorn closes idle keep-alive connections (timeout_keep_alive) but has no timeout for a
request that is still arriving: a client that sends half its headers, or announces a body it
never sends, holds its connection for ever (measured: 200 such connections all still open after
40 s). ``RequestDeadlineProtocol`` is uvicorn's h11 protocol with one more timer: a request's
headers and body must be in within HELITUNE_REQUEST_TIMEOUT_SECONDS of the connection opening
(or of the previous response), else the connection is closed. Once a request is complete the
timer is off (a long simulation is not a stall), and a websocket upgrade takes it off for good.
"""

from __future__ import annotations

import asyncio
import ipaddress
from collections import defaultdict
from typing import Any

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

from .config import Settings

_COMPLETE = (h11.DONE, h11.MUST_CLOSE, h11.CLOSED, h11.SWITCHED_PROTOCOL, h11.ERROR)


_REFUSAL = b"too many open connections from this client (HELITUNE_CLIENT_MAX_CONNECTIONS)\n"
_TOO_MANY_CONNECTIONS = (b"HTTP/1.1 503 Service Unavailable\r\nRetry-After: 5\r\nContent-Type: text/plain\r\n"
                         b"Content-Length: " + str(len(_REFUSAL)).encode() + b"\r\nConnection: close\r\n\r\n" + _REFUSAL)


class RequestDeadlineProtocol(H11Protocol):
    """uvicorn's h11 protocol, closing connections whose request stalls (see the module), and
    refusing (503) a client's connection beyond HELITUNE_CLIENT_MAX_CONNECTIONS of its own, so
    that one client holding idle sockets cannot take every one of HELITUNE_MAX_CONNECTIONS."""

    request_timeout = 30.0  # set per server by protocol_for(settings)
    client_limit = 0  # 0: no per-client limit
    exempt: tuple[Any, ...] = ()  # the trusted proxies' networks: their connections carry many clients
    open_by_client: dict[str, int] = {}  # the server's own dict (protocol_for)

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        self._deadline: asyncio.TimerHandle | None = None
        self._counted: str | None = None
        super().connection_made(transport)
        peer = transport.get_extra_info("peername")
        host = peer[0] if isinstance(peer, tuple) and peer else None
        if host is not None and self.client_limit and not self._exempt(host):
            if self.open_by_client[host] >= self.client_limit:
                transport.write(_TOO_MANY_CONNECTIONS)
                transport.close()
                return
            self.open_by_client[host] += 1
            self._counted = host
        self._arm()

    def _exempt(self, host: str) -> bool:
        try:
            address = ipaddress.ip_address(host)
        except ValueError:
            return False
        return any(address in network for network in self.exempt)

    def _arm(self) -> None:
        self._disarm()
        self._deadline = self.loop.call_later(self.request_timeout, self._stalled)

    def _disarm(self) -> None:
        if self._deadline is not None:
            self._deadline.cancel()
            self._deadline = None

    def _stalled(self) -> None:
        self._deadline = None
        if not self.transport.is_closing():
            self.logger.info("closing a connection whose request did not arrive within %g s", self.request_timeout)
            self.transport.close()

    def handle_events(self) -> None:
        super().handle_events()
        if self.conn.their_state in _COMPLETE:
            self._disarm()

    def handle_websocket_upgrade(self, event: h11.Request) -> None:
        self._disarm()
        # the websocket protocol takes the transport over and this protocol never hears of its end:
        # its slot goes now (websockets have their own per-client cap, HELITUNE_CLIENT_MAX_WEBSOCKETS)
        self._release()
        super().handle_websocket_upgrade(event)

    def _release(self) -> None:
        if self._counted is not None:
            self.open_by_client[self._counted] -= 1
            if self.open_by_client[self._counted] <= 0:
                del self.open_by_client[self._counted]
            self._counted = None

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing() and self.conn.their_state not in _COMPLETE:
            self._arm()  # the next request's clock

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        self._release()
        super().connection_lost(exc)


def protocol_for(settings: Settings) -> type[RequestDeadlineProtocol]:
    return type("RequestDeadlineProtocol", (RequestDeadlineProtocol,),
                {"request_timeout": settings.request_timeout_seconds,
                 "client_limit": settings.client_max_connections,
                 "exempt": tuple(ipaddress.ip_network(p) for p in settings.trusted_proxies),
                 "open_by_client": defaultdict(int)})


def uvicorn_options(settings: Settings) -> dict[str, Any]:
    """Keyword arguments of uvicorn.Config for this service. X-Forwarded-For is read only from
    HELITUNE_TRUSTED_PROXIES (uvicorn's own default trusts it from 127.0.0.1, so any local client
    could name itself anyone and dodge every per-client limit)."""
    proxies = settings.trusted_proxies
    return {"http": protocol_for(settings), "timeout_keep_alive": 5, "timeout_graceful_shutdown": 5,
            "limit_concurrency": settings.max_connections, "server_header": False,
            "proxy_headers": bool(proxies), "forwarded_allow_ips": ",".join(proxies) if proxies else None}
