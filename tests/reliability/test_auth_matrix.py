"""The auth matrix against a live service with HELITUNE_TOKEN: every route and websocket with no
token, a wrong token and the right one; the login cookie; Origin and Host checks; headers on /;
the refusal to start off loopback without a token; the token never in the log."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import httpx
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from tests.backend.conftest import tiny_job

from .conftest import TOKEN

# what must never be open: everything that starts, cancels or changes work, and job data
MUST_BE_GUARDED = {("post", "/api/jobs"), ("delete", "/api/jobs/{job_id}"), ("post", "/api/simulate"),
                   ("post", "/api/viewer/load"), ("get", "/api/jobs"), ("get", "/api/jobs/{job_id}"),
                   ("get", "/api/jobs/{job_id}/history"), ("post", "/api/campaigns"),
                   ("post", "/api/campaign-estimate"), ("get", "/api/campaigns"),
                   ("get", "/api/campaigns/{campaign_id}"), ("delete", "/api/campaigns/{campaign_id}"),
                   ("get", "/api/campaigns/{campaign_id}/tables"), ("get", "/api/campaigns/{campaign_id}/report"),
                   ("get", "/api/campaigns/{campaign_id}/bests")}
WEBSOCKETS = ("/ws/jobs", "/ws/jobs/1", "/ws/campaigns/1", "/viewer")
CREDENTIALS = {"none": {}, "wrong": {"authorization": "Bearer not-the-token"},
               "right": {"authorization": f"Bearer {TOKEN}"}}


def operations(base: str) -> list[tuple[str, str, bool]]:
    """(method, path, guarded) of every operation the live service's OpenAPI document lists."""
    doc = httpx.get(base + "/openapi.json").json()
    return [(method, path, "401" in op.get("responses", {}))
            for path, item in doc["paths"].items() for method, op in item.items()
            if not path.startswith("/api/auth")]  # the login routes: test_login_...


def call(base: str, method: str, path: str, headers: dict[str, str]) -> httpx.Response:
    url = base + path.replace("{job_id}", "1").replace("{campaign_id}", "1")
    body = {} if method in ("post", "put", "patch") else None
    return httpx.request(method.upper(), url, json=body, headers=headers, timeout=30)


def test_every_route_that_changes_work_is_guarded_and_others_are_open(guarded):
    ops = operations(guarded.client.base)
    guarded_ops = {(m, p) for m, p, g in ops if g}
    assert MUST_BE_GUARDED <= guarded_ops, MUST_BE_GUARDED - guarded_ops
    for method, path, is_guarded in ops:
        for name, headers in CREDENTIALS.items():
            status = call(guarded.client.base, method, path, headers).status_code
            refused = status == 401
            expected_refusal = is_guarded and name != "right"
            assert refused == expected_refusal, (method, path, name, status)


def test_a_job_round_trip_needs_the_token(guarded):
    base, auth = guarded.client.base, CREDENTIALS["right"]
    assert httpx.post(base + "/api/jobs", json=tiny_job()).status_code == 401
    created = httpx.post(base + "/api/jobs", json=tiny_job(), headers=auth)
    assert created.status_code == 201, created.text
    job_id = created.json()["id"]
    assert httpx.delete(f"{base}/api/jobs/{job_id}").status_code == 401
    assert httpx.get(f"{base}/api/jobs/{job_id}", headers=auth).json()["cancel_requested"] is False


def test_login_sets_an_httponly_strict_cookie_that_opens_the_api(guarded):
    base = guarded.client.base
    with httpx.Client(base_url=base, timeout=30) as browser:
        assert browser.get("/api/auth").json() == {"token_required": True, "authenticated": False}
        assert browser.post("/api/auth/login", json={"token": "wrong"}).status_code == 401
        assert "set-cookie" not in browser.post("/api/auth/login", json={"token": "wrong"}).headers
        login = browser.post("/api/auth/login", json={"token": TOKEN})
        assert login.status_code == 204
        cookie = login.headers["set-cookie"].lower()
        assert "httponly" in cookie and "samesite=strict" in cookie
        assert browser.get("/api/auth").json()["authenticated"] is True
        assert browser.get("/api/jobs").status_code == 200
        # an unsafe request riding on the cookie from another site is refused
        forged = browser.post("/api/simulate", json={"preset": "paper_mpso"},
                              headers={"origin": "http://evil.example"})
        assert forged.status_code == 403
        session = browser.cookies["helitune_token"]
        assert TOKEN not in session  # the cookie is a signed session id, never the token itself
        with connect(guarded.client.ws_base + "/ws/jobs",
                     additional_headers={"cookie": f"helitune_token={session}"}, open_timeout=10) as ws:
            assert '"snapshot"' in ws.recv(timeout=10)
        with pytest.raises(InvalidStatus) as raw:  # the raw token in the cookie is no session
            connect(guarded.client.ws_base + "/ws/jobs", additional_headers={"cookie": f"helitune_token={TOKEN}"},
                    open_timeout=10)
        assert raw.value.response.status_code == 401
        forged_sid = session.partition(".")[0] + "." + "0" * 64
        assert httpx.get(guarded.client.base + "/api/jobs", cookies={"helitune_token": forged_sid}).status_code == 401
        assert browser.post("/api/auth/logout").status_code == 204
        assert browser.get("/api/jobs").status_code == 401
        # logging out ends the session itself: its cookie, replayed, no longer opens anything
        assert httpx.get(guarded.client.base + "/api/jobs", cookies={"helitune_token": session}).status_code == 401


@pytest.mark.parametrize("path", WEBSOCKETS)
@pytest.mark.parametrize("credentials", ["none", "wrong"])
def test_websockets_refuse_the_handshake_without_the_token(guarded, path, credentials):
    with pytest.raises(InvalidStatus) as refused:
        connect(guarded.client.ws_base + path, additional_headers=CREDENTIALS[credentials], open_timeout=10)
    assert refused.value.response.status_code == 401


@pytest.mark.parametrize("path", ["/ws/jobs", "/ws/jobs/1"])
def test_websockets_accept_the_token(guarded, path):
    with connect(guarded.client.ws_base + path, additional_headers=CREDENTIALS["right"], open_timeout=10) as ws:
        assert ws.recv(timeout=10)  # the snapshot, or "job 1 not found" then close 4404


@pytest.mark.parametrize("origin,allowed", [
    ("http://evil.example", False), ("http://dashboard.example", True), (None, True), ("own", True)])
def test_websocket_origin_check(guarded, origin, allowed):
    if origin == "own":
        origin = guarded.client.base
    headers = CREDENTIALS["right"] | ({"origin": origin} if origin else {})
    if allowed:
        with connect(guarded.client.ws_base + "/ws/jobs", additional_headers=headers, open_timeout=10) as ws:
            assert '"snapshot"' in ws.recv(timeout=10)
    else:
        with pytest.raises(InvalidStatus) as refused:
            connect(guarded.client.ws_base + "/ws/jobs", additional_headers=headers, open_timeout=10)
        assert refused.value.response.status_code == 403


def test_a_foreign_host_header_is_refused(guarded):
    base = guarded.client.base
    assert httpx.get(base + "/api/health", headers={"host": "rebound.example"}).status_code == 400
    assert httpx.get(base + "/api/health", headers={"host": f"localhost:{guarded.port}"}).status_code == 200


def test_the_dashboard_is_sent_with_security_headers_and_cors_stays_closed(guarded):
    base = guarded.client.base
    page = httpx.get(base + "/")
    csp = page.headers["content-security-policy"]
    assert "frame-ancestors 'none'" in csp and "script-src 'self'" in csp and "object-src 'none'" in csp
    assert page.headers["x-content-type-options"] == "nosniff"
    preflight = httpx.options(base + "/api/jobs", headers={"origin": "http://evil.example",
                                                           "access-control-request-method": "POST"})
    assert "access-control-allow-origin" not in preflight.headers


def serve(env: dict[str, str], *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "from backend.cli import main; main()", "serve", *args],
                          env=os.environ | env, capture_output=True, text=True, timeout=timeout)


def test_off_loopback_without_a_token_the_service_refuses_to_start(tmp_path):
    done = serve({"HELITUNE_DATABASE": str(tmp_path / "db.sqlite3"), "HELITUNE_TOKEN": ""}, "--host", "0.0.0.0")
    assert done.returncode == 2
    assert "HELITUNE_TOKEN" in done.stderr and "0.0.0.0" in done.stderr
    assert not (tmp_path / "db.sqlite3").exists(), "nothing was started"


def test_the_token_never_reaches_the_log(tmp_path):
    """A real `helitune serve` at log level info, its access log, a login and a refused one."""
    from tests.backend.conftest import ServiceProcess, make_settings

    service = ServiceProcess(make_settings(tmp_path, workers=1), tmp_path / "service.log",
                             env={"HELITUNE_TOKEN": TOKEN, "HELITUNE_LOG_LEVEL": "info"})
    try:
        service.client.http.headers["authorization"] = f"Bearer {TOKEN}"
        service.start()
        http = service.client.http
        assert http.post("/api/auth/login", json={"token": TOKEN}).status_code == 204
        assert http.post("/api/simulate", json={"preset": "paper_mpso", "options": {"t_final": 0.5}}).status_code == 200
        assert httpx.get(service.client.base + "/api/jobs", headers={"authorization": "Bearer x" + TOKEN}
                         ).status_code == 401
    finally:
        service.kill()
    log = (tmp_path / "service.log").read_text()
    assert "POST /api/simulate" in log and "401" in log  # the access log was on
    assert not re.search(re.escape(TOKEN), log)
