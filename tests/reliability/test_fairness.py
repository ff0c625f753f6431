"""Per-client limits against a live service: 429 with Retry-After for simulations beyond the rate,
jobs beyond the per-client active limit, websockets beyond the per-client limit."""

from __future__ import annotations

import httpx
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from tests.backend.conftest import long_job

from .conftest import serve


@pytest.fixture(scope="module")
def limited(tmp_path_factory):
    yield from serve(tmp_path_factory, "limited", workers=1, client_simulate_rate=1.0, client_max_active_jobs=2,
                     client_max_websockets=3)


def test_simulations_beyond_the_rate_get_429_with_retry_after(limited):
    body = {"preset": "paper_mpso", "options": {"t_final": 0.2}, "points": 10}
    statuses = [limited.client.http.post("/api/simulate", json=body) for _ in range(4)]
    assert [r.status_code for r in statuses[:2]] == [200, 200]  # the burst: twice the rate
    refused = [r for r in statuses if r.status_code == 429]
    assert refused and all(int(r.headers["retry-after"]) >= 1 for r in refused)
    assert "HELITUNE_CLIENT_SIMULATE_RATE" in refused[0].json()["detail"]


def test_a_client_cannot_hold_more_active_jobs_than_its_limit(limited):
    http = limited.client.http
    jobs = [http.post("/api/jobs", json=long_job(seed=i)) for i in range(3)]
    try:
        assert [r.status_code for r in jobs] == [201, 201, 429]
        assert jobs[2].headers["retry-after"].isdigit()
        assert "HELITUNE_CLIENT_MAX_ACTIVE_JOBS" in jobs[2].json()["detail"]
        http.delete(f"/api/jobs/{jobs[1].json()['id']}")  # a queued one: cancelled at once, a slot frees
        assert http.post("/api/jobs", json=long_job(seed=9)).status_code == 201
    finally:
        for job in http.get("/api/jobs", params={"status": ["queued", "running"]}).json()["items"]:
            http.delete(f"/api/jobs/{job['id']}")


def test_a_client_cannot_open_more_websockets_than_its_limit(limited):
    url = limited.client.ws_base + "/ws/jobs"
    held = [connect(url, open_timeout=10) for _ in range(3)]
    try:
        for ws in held:
            assert '"snapshot"' in ws.recv(timeout=10)
        with pytest.raises(InvalidStatus) as refused:
            connect(url, open_timeout=10)
        assert refused.value.response.status_code == 429
        assert int(refused.value.response.headers["retry-after"]) >= 1  # as docs/API.md says of every 429
    finally:
        for ws in held:
            ws.close()
    with connect(url, open_timeout=10) as ws:  # closing one frees its slot
        assert '"snapshot"' in ws.recv(timeout=10)
    assert httpx.get(limited.client.base + "/api/health").status_code == 200


def test_a_forwarded_for_header_does_not_make_a_new_client(limited):
    """Without HELITUNE_TRUSTED_PROXIES a client is the address it connects from: rotating
    X-Forwarded-For from 127.0.0.1 is one client, limited like any other."""
    body = {"preset": "paper_mpso", "options": {"t_final": 0.2}, "points": 10}
    statuses = [limited.client.http.post("/api/simulate", json=body, headers={"x-forwarded-for": f"203.0.113.{i}"})
                for i in range(1, 6)]
    assert any(r.status_code == 429 for r in statuses), [r.status_code for r in statuses]


@pytest.fixture(scope="module")
def behind_proxy(tmp_path_factory):
    yield from serve(tmp_path_factory, "proxied", workers=1, client_simulate_rate=1.0,
                     trusted_proxies=["127.0.0.1"])


def test_a_trusted_proxy_names_the_client(behind_proxy):
    """With the proxy's address in HELITUNE_TRUSTED_PROXIES its X-Forwarded-For names the client:
    five clients behind it each get their own burst, and one of them alone is still limited."""
    http = behind_proxy.client.http
    body = {"preset": "paper_mpso", "options": {"t_final": 0.2}, "points": 10}
    each = [http.post("/api/simulate", json=body, headers={"x-forwarded-for": f"203.0.113.{i}"}) for i in range(1, 6)]
    assert [r.status_code for r in each] == [200] * 5
    one = [http.post("/api/simulate", json=body, headers={"x-forwarded-for": "198.51.100.7"}) for _ in range(4)]
    assert any(r.status_code == 429 for r in one)


def test_trusted_proxies_must_be_addresses():
    from backend.core.config import Settings

    for bad in ("proxy.example", "*", "10.0.0.1/8"):
        with pytest.raises(ValueError, match="trusted_proxies"):
            Settings(trusted_proxies=bad)
    assert Settings(trusted_proxies="10.0.0.1, 192.168.0.0/16").trusted_proxies == ["10.0.0.1", "192.168.0.0/16"]


def test_a_finished_jobs_importance_is_computed_once_and_then_costs_nothing(limited):
    """GET /api/jobs/{id}/importance of a finished job is stored in SQLite after the first call:
    later calls read it (no limit reached however many), and six at once compute it once."""
    import sqlite3
    from concurrent.futures import ThreadPoolExecutor

    from tests.backend.conftest import tiny_job

    client = limited.client
    job = client.wait_finished(client.submit(tiny_job(iterations=6, population=10))["id"], timeout=120)
    url = f"{client.base}/api/jobs/{job['id']}/importance"
    with ThreadPoolExecutor(6) as pool:  # at once: one computes, the others wait for it and read it
        answers = list(pool.map(lambda _: httpx.get(url, timeout=120), range(6)))
    assert [a.status_code for a in answers] == [200] * 6  # one computed (one token), five read it
    ok = answers
    assert all(a.json() == ok[0].json() for a in ok)
    with sqlite3.connect(limited.settings.database) as db:
        rows = db.execute("SELECT stored FROM importance WHERE job_id = ?", (job["id"],)).fetchall()
    assert rows == [(job["nfev"],)]  # computed from every kept candidate, stored once
    later = [httpx.get(url, timeout=60) for _ in range(8)]  # far beyond the rate of 1 a second: read, not computed
    assert [r.status_code for r in later] == [200] * 8 and all(r.json() == ok[0].json() for r in later)


@pytest.fixture(scope="module")
def estimating(tmp_path_factory):
    yield from serve(tmp_path_factory, "estimating", workers=1, client_simulate_rate=1000.0)


def test_heavy_estimates_leave_simulations_alone(estimating):
    """Three heavy campaign estimates at once (issue 29: MPSO 50 x 100, robust, t_final 120 s) run one
    at a time in a slot of their own, and another client's small simulations meanwhile answer
    with a p95 under a second (they took up to 119 s when estimates held the simulation slots)."""
    import statistics
    import threading
    import time

    from request_support import nest_cost

    base = estimating.client.base
    heavy = nest_cost({"algorithms": ["mpso"], "runs": 50, "iterations": 100, "population": 100, "seed": 1,
                       "cost": {"robust": True}, "options": {"t_final": 120.0}})
    answers: list[httpx.Response] = []

    def ask() -> None:
        answers.append(httpx.post(base + "/api/campaign-estimate", json=heavy, timeout=120))

    askers = [threading.Thread(target=ask) for _ in range(3)]
    for t in askers:
        t.start()
    body = {"preset": "paper_mpso", "options": {"t_final": 0.2}, "points": 10}
    latencies = []
    with httpx.Client(base_url=base, timeout=60) as other:
        while any(t.is_alive() for t in askers) or len(latencies) < 20:
            started = time.perf_counter()
            assert other.post("/api/simulate", json=body).status_code == 200
            latencies.append(time.perf_counter() - started)
            time.sleep(0.05)
    for t in askers:
        t.join()
    codes = sorted(a.status_code for a in answers)
    assert codes[0] == 200 and set(codes) <= {200, 429}, [a.text[:200] for a in answers]
    assert all(int(a.headers["retry-after"]) >= 1 for a in answers if a.status_code == 429)
    p95 = statistics.quantiles(latencies, n=20)[-1]
    assert p95 < 1.0, f"simulate p95 {p95:.3f} s over {len(latencies)} requests while three estimates ran"


def test_one_client_cannot_hold_every_connection(tmp_path_factory):
    """A client (127.0.0.2) holding HELITUNE_CLIENT_MAX_CONNECTIONS idle sockets gets 503 for the
    next one, while another client (127.0.0.1) still gets its answers; closing one frees a slot."""
    import socket

    server = serve(tmp_path_factory, "connections", workers=1, client_max_connections=5, max_connections=50)
    live = next(server)
    try:
        held = []
        for _ in range(5):
            sock = socket.socket()
            sock.bind(("127.0.0.2", 0))
            sock.connect(("127.0.0.1", live.port))
            held.append(sock)
        extra = socket.socket()
        extra.bind(("127.0.0.2", 0))
        extra.settimeout(10)
        extra.connect(("127.0.0.1", live.port))
        answer = extra.recv(4096)
        extra.close()
        assert answer.startswith(b"HTTP/1.1 503") and b"HELITUNE_CLIENT_MAX_CONNECTIONS" in answer
        assert b"Retry-After: 5" in answer
        assert httpx.get(live.client.base + "/api/health", timeout=10).status_code == 200  # another client
        held.pop().close()
        with httpx.Client(transport=httpx.HTTPTransport(local_address="127.0.0.2"), timeout=10) as same:
            assert wait_ok(lambda: same.get(live.client.base + "/api/health").status_code == 200)
        for sock in held:
            sock.close()
        # websockets come and go (a dashboard reconnects): each frees its connection's slot when it
        # upgrades, so ten of them one after the other leave the client its five connections
        for _ in range(10):
            ws_sock = socket.socket()
            ws_sock.bind(("127.0.0.2", 0))
            ws_sock.settimeout(10)
            ws_sock.connect(("127.0.0.1", live.port))
            ws_sock.sendall(b"GET /ws/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                            b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n")
            assert ws_sock.recv(4096).startswith(b"HTTP/1.1 101")
            ws_sock.close()
        with httpx.Client(transport=httpx.HTTPTransport(local_address="127.0.0.2"), timeout=10) as same:
            assert wait_ok(lambda: all(same.get(live.client.base + "/api/health").status_code == 200
                                       for _ in range(3)))
        fresh = []
        for _ in range(5):  # all five of its connections are its own again
            sock = socket.socket()
            sock.bind(("127.0.0.2", 0))
            sock.settimeout(10)
            sock.connect(("127.0.0.1", live.port))
            sock.sendall(b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            fresh.append(sock)
        assert all(sock.recv(4096).startswith(b"HTTP/1.1 200") for sock in fresh)
        for sock in fresh:
            sock.close()
    finally:
        server.close()


def wait_ok(check, seconds: float = 10.0) -> bool:
    import time

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            if check():
                return True
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    return False
