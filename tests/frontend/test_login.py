"""The dashboard's login: shown only when the service requires a token; the cookie it gets opens
the API and the job stream; a wrong token is refused with a message."""

from __future__ import annotations

import pytest

from dashboard_support import REPO, VIEWPORT, backend_support

TOKEN = "dashboard-login-test-token"


@pytest.fixture(scope="module")
def guarded_url(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("login-server")
    settings = backend_support.make_settings(tmp, frontend_dir=REPO / "frontend", workers=1, token=TOKEN)
    live = backend_support.LiveServer(settings)
    live.client.http.headers["authorization"] = f"Bearer {TOKEN}"
    live.start()
    try:
        yield f"http://127.0.0.1:{live.port}/"
    finally:
        live.stop()


def test_login_form_then_the_dashboard_goes_live(browser, guarded_url):
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(guarded_url)
        page.wait_for_selector("#login-form:not([hidden])")
        assert page.is_hidden("#main")
        page.fill("#login-token", "not-it")
        page.click("#login-submit")
        page.wait_for_function("() => document.querySelector('#login-error').textContent === 'Wrong token.'")
        page.fill("#login-token", TOKEN)
        page.click("#login-submit")
        page.wait_for_selector("body[data-ready=true]", timeout=30_000)
        assert page.is_hidden("#login-form") and page.is_visible("#main")
        page.wait_for_function("() => document.querySelector('#conn-status').dataset.state === 'open'")
        cookies = {c["name"]: c for c in context.cookies()}
        assert cookies["helitune_token"]["httpOnly"] and cookies["helitune_token"]["sameSite"] == "Strict"
        assert TOKEN not in cookies["helitune_token"]["value"]  # a signed session id, not the token
        assert page.evaluate("document.cookie") == ""  # the page's scripts never see the token
        page.reload()  # the cookie persists: no second login
        page.wait_for_selector("body[data-ready=true]", timeout=30_000)
        assert page.is_hidden("#login-form")
        assert not errors, errors
    finally:
        context.close()


def test_no_login_form_when_no_token_is_required(page):
    page.goto(page.base)
    page.wait_for_selector("body[data-ready=true]")
    assert page.is_hidden("#login-form")
