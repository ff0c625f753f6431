"""The 3D view under the service's own origin: viser's page at /viewer/, its websocket at /viewer.

viser's client is one self-contained index.html whose websocket URL is the page's own URL
(http://host/viewer/ -> ws://host/viewer), so serving that page here and relaying the websocket
to the viser server (bound to 127.0.0.1 only, answering only requests that carry the per-start
secret this proxy adds: backend.viewer.guard) puts the 3D view behind the same token, Origin and
Host checks as the rest; only the service's port needs to be reachable.
"""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path

import viser
from fastapi import APIRouter, Request, WebSocket
from fastapi.responses import FileResponse, RedirectResponse
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed
from websockets.typing import Subprotocol

from ..fairness import socket_slot
from ..security import Authorized, admit_websocket

log = logging.getLogger("helitune.viewer")
router = APIRouter(include_in_schema=False)
VISER_PAGE = Path(viser.__file__).parent / "client" / "build" / "index.html"
# the viser page runs its own inline scripts; it may only be framed by the dashboard
VIEWER_HEADERS = {"content-security-policy": "frame-ancestors 'self'", "x-frame-options": "SAMEORIGIN",
                  "cache-control": "no-cache"}


@router.get("/viewer")
async def viewer_redirect() -> RedirectResponse:
    return RedirectResponse("/viewer/")


@router.get("/viewer/", dependencies=[Authorized])
async def viewer_page() -> FileResponse:
    return FileResponse(VISER_PAGE, media_type="text/html; charset=utf-8", headers=VIEWER_HEADERS)


async def _pump_client_to_viser(websocket: WebSocket, upstream) -> None:
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            return
        data = message.get("bytes")
        await upstream.send(data if data is not None else message.get("text", ""))


async def _pump_viser_to_client(websocket: WebSocket, upstream) -> None:
    async for data in upstream:
        if isinstance(data, bytes):
            await websocket.send_bytes(data)
        else:
            await websocket.send_text(data)


@router.websocket("/viewer")
async def viewer_socket(websocket: WebSocket) -> None:
    """Relay one browser's viser websocket (same subprotocol, binary frames both ways)."""
    if await admit_websocket(websocket):
        async with socket_slot(websocket) as free:
            if free:
                await _relay(websocket)


async def _relay(websocket: WebSocket) -> None:
    viewer = getattr(websocket.app.state, "viewer", None)
    if viewer is None or not viewer.running:
        await websocket.close(1013)  # try again later
        return
    offered = [Subprotocol(p) for p in websocket.scope.get("subprotocols", [])]
    try:
        upstream_cm = connect(f"ws://127.0.0.1:{viewer.port}", subprotocols=offered or None,
                              additional_headers=viewer.upstream_headers,  # the per-start secret, no Origin
                              max_size=50 * 1024 * 1024, compression=None, open_timeout=10)
        async with upstream_cm as upstream:
            await websocket.accept(subprotocol=upstream.subprotocol)
            tasks = [asyncio.ensure_future(_pump_client_to_viser(websocket, upstream)),
                     asyncio.ensure_future(_pump_viser_to_client(websocket, upstream))]
            try:
                await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            finally:
                for task in tasks:
                    task.cancel()
                await asyncio.gather(*tasks, return_exceptions=True)  # a closed side ends the relay
    except (OSError, asyncio.TimeoutError, ConnectionClosed) as exc:
        log.info("viewer proxy: viser connection ended: %s", exc)
    try:
        await websocket.close()
    except RuntimeError:
        pass  # already closed


def viewer_url(request: Request) -> str:
    """The 3D view as the browser that asked reaches it: through this service."""
    return str(request.base_url) + "viewer/"
