"""Websocket streams: one job's convergence, and the job list's changes."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

from fastapi import APIRouter, Query, WebSocket, WebSocketDisconnect

from ...core.config import MAX_SQLITE_INT
from ...db import TERMINAL_STATUSES
from ...schemas import JobPublic
from ..deps import JobsDep
from ..fairness import socket_slot
from ..security import admit_websocket

router = APIRouter(tags=["streams"])
CLOSE_NOT_FOUND = 4404  # application close code: no such job


async def _next(queue: asyncio.Queue, receiver: asyncio.Task) -> Any:
    """The next queued message, or None once the client has gone (or the service stops)."""
    getter = asyncio.ensure_future(queue.get())
    done, _ = await asyncio.wait({getter, receiver}, return_when=asyncio.FIRST_COMPLETED)
    if getter in done:
        return getter.result()
    getter.cancel()
    return None


async def not_found(websocket: WebSocket, detail: str) -> None:
    """Accepted, then refused: an error message and close code 4404."""
    await websocket.send_json({"type": "error", "detail": detail})
    await websocket.close(CLOSE_NOT_FOUND)


async def relay_until_final(websocket: WebSocket, queue: asyncio.Queue, receiver: asyncio.Task,
                            keep: Any = lambda message: True) -> None:
    """Send the queue's messages (those `keep` passes) until a "final" one, then close; close
    with 1012 when the service stops first."""
    while (message := await _next(queue, receiver)) is not None:
        if not keep(message):
            continue
        await websocket.send_json(message)
        if message["type"] == "final":
            await websocket.close()
            return
    if not receiver.done():
        await websocket.close(1012)  # the service restarts


async def _client_gone(websocket: WebSocket) -> None:
    """Ignore whatever the client sends; return when it disconnects."""
    while (await websocket.receive())["type"] != "websocket.disconnect":
        pass


@router.websocket("/ws/jobs/{job_id}")
async def job_stream(websocket: WebSocket, job_id: int, jobs: JobsDep) -> None:
    """{"type": "history", "items"}, then {"type": "iteration", "item"} each, then {"type": "final", "job"}."""
    if await admit_websocket(websocket):
        async with socket_slot(websocket) as free:
            if free:
                await _job_stream(websocket, job_id, jobs)


async def _job_stream(websocket: WebSocket, job_id: int, jobs: Any) -> None:
    await websocket.accept()
    if not 1 <= job_id <= MAX_SQLITE_INT or jobs.db.get_job(job_id) is None:
        await not_found(websocket, f"job {job_id} not found")
        return
    queue = jobs.subscribe(job_id)
    receiver = asyncio.ensure_future(_client_gone(websocket))
    try:
        # subscribe, then read: nothing can happen in between (no await), so no gap and no repeat
        job = jobs.get(job_id)
        history = jobs.history(job_id)
        await websocket.send_json({"type": "history", "items": history})
        if job.status in TERMINAL_STATUSES:
            await websocket.send_json({"type": "final", "job": job.model_dump(mode="json")})
            await websocket.close()
            return
        last = [history[-1]["iteration"] if history else 0]

        def new(message: dict) -> bool:  # an iteration the history already held is not sent again
            if message["type"] != "iteration":
                return True
            if message["item"]["iteration"] <= last[0]:
                return False
            last[0] = message["item"]["iteration"]
            return True

        await relay_until_final(websocket, queue, receiver, new)
    except WebSocketDisconnect:
        pass
    finally:
        receiver.cancel()
        jobs.unsubscribe(queue, job_id)


@router.websocket("/ws/jobs")
async def jobs_stream(websocket: WebSocket, jobs: JobsDep,
                      limit: Annotated[int, Query(ge=1, le=500)] = 50) -> None:
    """{"type": "snapshot", "items": [JobPublic] (newest first)}, then {"type": "job", "job"} per change."""
    if await admit_websocket(websocket):
        async with socket_slot(websocket) as free:
            if free:
                await _jobs_stream(websocket, jobs, limit)


async def _jobs_stream(websocket: WebSocket, jobs: Any, limit: int) -> None:
    await websocket.accept()
    queue = jobs.subscribe()
    receiver = asyncio.ensure_future(_client_gone(websocket))
    try:
        items, _ = jobs.page([], 0, limit)
        await websocket.send_json({"type": "snapshot", "items": [JobPublic.model_dump(j, mode="json") for j in items]})
        while (message := await _next(queue, receiver)) is not None:
            await websocket.send_json(message)
        if not receiver.done():
            await websocket.close(1012)
    except WebSocketDisconnect:
        pass
    finally:
        receiver.cancel()
        jobs.unsubscribe(queue)
