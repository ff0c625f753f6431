"""A client's jobs and campaigns are its own (issue 29 item 5), on real uvicorn servers: client B's
cancel of client A's job or campaign gets 403 and changes nothing; A's own cancel and the admin
token's get 200. Two services: one with HELITUNE_TOKEN and HELITUNE_ADMIN_TOKEN (browsers that log
in, scripts with the shared token), one without a token (a local tool: browsers and local scripts).
The model is docs/RELIABILITY.md's "Who may do what"."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import closing

import httpx
import pytest

from tests.backend.conftest import SHORT_OPTIONS, long_job, make_settings, nest_cost

from .conftest import TOKEN, serve

ADMIN = "reliability-suite-admin-token-9876543210"


@pytest.fixture(scope="module")
def owned(tmp_path_factory) -> Iterator:
    """A service with the shared token and an admin token, one worker."""
    yield from serve(tmp_path_factory, "owned", bearer=ADMIN, workers=1, token=TOKEN, admin_token=ADMIN)


@pytest.fixture(scope="module")
def open_service(tmp_path_factory) -> Iterator:
    """A service with no token (loopback only), and an admin token."""
    yield from serve(tmp_path_factory, "open", workers=1, admin_token=ADMIN)


def browser(base: str, login: bool) -> httpx.Client:
    """What a browser does: load the page (which hands out the client id), then log in."""
    client = httpx.Client(base_url=base, timeout=30)
    page = client.get("/")
    assert page.status_code == 200
    assert "helitune_client" in client.cookies, page.headers.get_list("set-cookie")
    if login:
        assert client.post("/api/auth/login", json={"token": TOKEN}).status_code == 204
    return client


def script(base: str, token: str | None) -> httpx.Client:
    headers = {"authorization": f"Bearer {token}"} if token else {}
    return httpx.Client(base_url=base, timeout=30, headers=headers)


def submit(client: httpx.Client) -> int:
    created = client.post("/api/jobs", json=long_job())
    assert created.status_code == 201, created.text
    return created.json()["id"]


def assert_refused(client: httpx.Client, path: str, owner: httpx.Client) -> None:
    """403 naming the admin token, and the job (or campaign) is exactly as before."""
    before = owner.get(path).json()
    refused = client.delete(path)
    assert refused.status_code == 403, refused.text
    assert "another client" in refused.json()["detail"] and "HELITUNE_ADMIN_TOKEN" in refused.json()["detail"]
    after = owner.get(path).json()
    assert after["cancel_requested"] is False and after["status"] in ("queued", "running")
    assert before["status"] in ("queued", "running")


@pytest.mark.parametrize("service", ["owned", "open_service"])
def test_another_client_cannot_cancel_a_job_but_its_owner_and_the_admin_can(service, request):
    live = request.getfixturevalue(service)
    base, login = live.client.base, service == "owned"
    alice, bob = browser(base, login), browser(base, login)
    shared = script(base, TOKEN if login else None)  # a script: the shared token, or local
    with closing(alice), closing(bob), closing(shared):
        first, second = submit(alice), submit(alice)
        for other in (bob, shared):
            assert_refused(other, f"/api/jobs/{first}", alice)
        own = alice.delete(f"/api/jobs/{first}")
        assert own.status_code == 200 and own.json()["cancel_requested"] is True
        with script(base, ADMIN) as admin:
            assert admin.delete(f"/api/jobs/{second}").status_code == 200
        # the script's own job is the script's: the browsers cannot cancel it, it can
        third = submit(shared)
        assert_refused(alice, f"/api/jobs/{third}", shared)
        assert shared.delete(f"/api/jobs/{third}").status_code == 200
        # the 403 is not a 404 in disguise, nor does it hide a 409
        assert bob.delete("/api/jobs/999999").status_code == 404
        assert bob.delete(f"/api/jobs/{first}").status_code in (403, 409)


def test_a_campaign_and_its_runs_belong_to_who_started_it(owned):
    base = owned.client.base
    alice, bob = browser(base, True), browser(base, True)
    with closing(alice), closing(bob):
        body = nest_cost({"algorithms": ["pso"], "runs": 2, "iterations": 2000, "population": 8, "seed": 3,
                          "options": SHORT_OPTIONS})
        created = alice.post("/api/campaigns", json=body)
        assert created.status_code == 201, created.text
        campaign = created.json()["id"]
        assert_refused(bob, f"/api/campaigns/{campaign}", alice)
        runs = alice.get(f"/api/campaigns/{campaign}").json()["runs"]
        assert runs, "the campaign made no run job"
        assert_refused(bob, f"/api/jobs/{runs[0]['job_id']}", alice)
        cancelled = alice.delete(f"/api/campaigns/{campaign}")
        assert cancelled.status_code == 200 and cancelled.json()["status"] == "cancelled"


def test_the_client_id_is_handed_out_by_pages_only_and_kept_as_a_hash(owned):
    base = owned.client.base
    page = httpx.get(base + "/")
    cookie = next(c for c in page.headers.get_list("set-cookie") if c.startswith("helitune_client="))
    flags = {part.strip().lower() for part in cookie.split(";")[1:]}
    assert {"httponly", "samesite=strict", "path=/"} <= flags and any(f.startswith("max-age=") for f in flags)
    value = cookie.split(";")[0].split("=", 1)[1]
    again = httpx.get(base + "/", cookies={"helitune_client": value})
    assert not any(c.startswith("helitune_client=") for c in again.headers.get_list("set-cookie"))
    api = httpx.get(base + "/api/jobs", headers={"authorization": f"Bearer {TOKEN}"})
    assert not any(c.startswith("helitune_client=") for c in api.headers.get_list("set-cookie"))
    with closing(browser(base, True)) as alice:
        job = submit(alice)
        alice.delete(f"/api/jobs/{job}")
        client_id = alice.cookies["helitune_client"]
    stored = owned.app.state.jobs.db.get_job(job)["owner"]
    assert stored.startswith("client:") and client_id not in stored


def test_a_browser_keeps_its_jobs_across_a_new_login(owned):
    """Ownership follows the browser's client id, not the session: logging in again (as after a
    restart of the service, which ends every session) leaves the browser its jobs."""
    base = owned.client.base
    with closing(browser(base, True)) as alice:
        job = submit(alice)
        assert alice.post("/api/auth/logout").status_code == 204
        assert alice.delete(f"/api/jobs/{job}").status_code == 401
        assert alice.post("/api/auth/login", json={"token": TOKEN}).status_code == 204
        assert alice.delete(f"/api/jobs/{job}").status_code == 200


def test_the_admin_token_must_differ_from_the_shared_one(tmp_path):
    with pytest.raises(ValueError, match="admin_token: HELITUNE_ADMIN_TOKEN must differ from HELITUNE_TOKEN"):
        make_settings(tmp_path, token=TOKEN, admin_token=TOKEN)
