"""Fixtures of the service tests: a real uvicorn server on 127.0.0.1 with real worker processes.

`LiveServer` runs create_app in uvicorn in a thread (stopping it is a graceful shutdown);
`ServiceProcess` runs `helitune serve` in a subprocess (so a test can SIGKILL the whole
service). Jobs are tiny: PSO, 8 particles, 2 s simulations at dt = 2 ms.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn
from websockets.sync.client import connect

from backend.core.config import Settings
from request_support import nest_cost
from backend.core.server import uvicorn_options
from backend.main import create_app

SHORT_OPTIONS = {"t_final": 2.0, "dt": 0.002}
READY_TIMEOUT = 120.0  # a fresh checkout compiles the numba kernels on the first start


def tiny_job(**overrides: Any) -> dict[str, Any]:
    return nest_cost({"algorithm": "pso", "iterations": 10, "population": 8, "seed": 1, "options": SHORT_OPTIONS}
                     | overrides)


def long_job(**overrides: Any) -> dict[str, Any]:
    """Runs for minutes unless stopped (2000 iterations)."""
    return tiny_job(iterations=2000, **overrides)


def free_socket() -> socket.socket:
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", 0))
    return sock


def wait_until(predicate, timeout: float, what: str, interval: float = 0.02):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def process_alive(pid: int) -> bool:
    """True while the process exists and is neither a zombie nor dead."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


class Client:
    """httpx and websockets against one base URL, with the waits the tests need."""

    def __init__(self, base: str) -> None:
        self.base = base
        self.http = httpx.Client(base_url=base, timeout=30)

    @property
    def ws_base(self) -> str:
        return self.base.replace("http://", "ws://")

    def ws(self, path: str):
        return connect(self.ws_base + path, open_timeout=10, max_size=2**24)

    def submit(self, body: dict[str, Any]) -> dict[str, Any]:
        response = self.http.post("/api/jobs", json=body)
        assert response.status_code == 201, response.text
        return response.json()

    def job(self, job_id: int) -> dict[str, Any]:
        response = self.http.get(f"/api/jobs/{job_id}")
        assert response.status_code == 200, response.text
        return response.json()

    def history(self, job_id: int) -> list[dict[str, Any]]:
        response = self.http.get(f"/api/jobs/{job_id}/history")
        assert response.status_code == 200, response.text
        return response.json()

    def wait_job(self, job_id: int, predicate, timeout: float = 60, what: str = "") -> dict[str, Any]:
        return wait_until(lambda: job if predicate(job := self.job(job_id)) else None, timeout,
                          what or f"job {job_id}")

    def wait_finished(self, job_id: int, timeout: float = 60) -> dict[str, Any]:
        return self.wait_job(job_id, lambda j: j["status"] not in ("queued", "running"), timeout,
                             f"job {job_id} to finish")

    def wait_ready(self, workers: int, timeout: float = READY_TIMEOUT) -> None:
        def ready() -> bool:
            try:
                health = self.http.get("/api/health").json()
            except httpx.HTTPError:
                return False
            return sum(w["ready"] for w in health["workers"]) == workers

        wait_until(ready, timeout, f"{workers} ready workers", interval=0.1)

    def close(self) -> None:
        self.http.close()


def recv_json(ws, timeout: float = 30) -> dict[str, Any]:
    return json.loads(ws.recv(timeout=timeout))


def stream_job(client: Client, job_id: int, timeout: float = 60) -> tuple[list[dict], list[dict], dict]:
    """Everything /ws/jobs/{id} sends: (history items, live iteration items, final job)."""
    with client.ws(f"/ws/jobs/{job_id}") as ws:
        first = recv_json(ws, timeout)
        assert first["type"] == "history", first
        live = []
        while True:
            message = recv_json(ws, timeout)
            if message["type"] == "final":
                return first["items"], live, message["job"]
            assert message["type"] == "iteration", message
            live.append(message["item"])


def make_settings(tmp_path: Path, **overrides: Any) -> Settings:
    values = {"database": tmp_path / "helitune.sqlite3", "workers": 2, "checkpoint_seconds": 0.0,
              "viewer_enabled": False, "frontend_dir": tmp_path / "frontend", "shutdown_seconds": 10.0}
    return Settings(**(values | overrides))


class LiveServer:
    """create_app(settings) served by uvicorn in a thread; stop() shuts it down gracefully."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.sock = free_socket()
        self.port = self.sock.getsockname()[1]
        self.app = create_app(settings)
        config = uvicorn.Config(self.app, log_level="warning", lifespan="on",
                                **uvicorn_options(settings))  # as `helitune serve` runs it
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True)
        self.client = Client(f"http://127.0.0.1:{self.port}")

    def start(self, wait_for_workers: bool = True) -> "LiveServer":
        self.thread.start()
        wait_until(lambda: self.server.started or not self.thread.is_alive(), READY_TIMEOUT, "uvicorn to start")
        assert self.server.started, "the server failed to start"
        if wait_for_workers:
            self.client.wait_ready(self.settings.workers)
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(60)
        self.sock.close()
        self.client.close()
        assert not self.thread.is_alive(), "the server did not stop"


class ServiceProcess:
    """`helitune serve` in a subprocess, configured through HELITUNE_* variables."""

    def __init__(self, settings: Settings, log_path: Path, env: dict[str, str] | None = None) -> None:
        with free_socket() as sock:
            self.port = sock.getsockname()[1]
        env = os.environ | {
            "HELITUNE_DATABASE": str(settings.database), "HELITUNE_WORKERS": str(settings.workers),
            "HELITUNE_CHECKPOINT_SECONDS": str(settings.checkpoint_seconds), "HELITUNE_PORT": str(self.port),
            "HELITUNE_VIEWER_ENABLED": "false", "HELITUNE_LOG_LEVEL": "warning",
        } | (env or {})
        self.log = open(log_path, "wb")
        self.process = subprocess.Popen([sys.executable, "-c", "from backend.cli import main; main()", "serve"],
                                        env=env, stdout=self.log, stderr=subprocess.STDOUT)
        self.client = Client(f"http://127.0.0.1:{self.port}")
        self.settings = settings

    def start(self) -> "ServiceProcess":
        self.client.wait_ready(self.settings.workers)
        return self

    def kill(self) -> None:
        self.process.send_signal(signal.SIGKILL)
        self.process.wait(10)
        self.client.close()
        self.log.close()


@pytest.fixture(scope="session")
def server(tmp_path_factory) -> Iterator[LiveServer]:
    """One service for the tests that do not restart it (2 workers, checkpoint every iteration)."""
    tmp = tmp_path_factory.mktemp("service")
    (tmp / "frontend").mkdir()
    (tmp / "frontend" / "index.html").write_text("<!doctype html><title>HeliTune test</title>")
    live = LiveServer(make_settings(tmp)).start()
    try:
        yield live
    finally:
        live.stop()


@pytest.fixture
def client(server: LiveServer) -> Client:
    return server.client
