"""The viser page in headless Chromium: a canvas, a connected client, frames arriving, a screenshot.

As a browser reaches it: through a real service's /viewer/ (viser's own port answers only that
proxy: backend/viewer/guard.py). Chromium is the system one (/usr/bin/chromium, never
downloaded), WebGL through SwiftShader. The screenshots land in test-artifacts/ (gitignored).
"""

from __future__ import annotations

import pytest

from viewer_support import ARTIFACTS, hide_notifications, wait_until

from tests.backend.conftest import LiveServer, free_socket, make_settings

pytestmark = pytest.mark.browser


@pytest.fixture
def served(tmp_path):
    """A service with its 3D view; (its viewer, the page's URL through the service)."""
    with free_socket() as sock:
        viser_port = sock.getsockname()[1]
    live = LiveServer(make_settings(tmp_path, workers=1, viewer_enabled=True, viser_port=viser_port)).start()
    try:
        yield live.app.state.viewer, f"{live.client.base}/viewer/"
    finally:
        live.stop()


def test_viser_page_shows_the_scene_and_counts_the_client(browser, served, sims):
    service, url = served
    service.load(sims["fuzzy"], sims["pid"], autoplay=False)
    service.seek(3.0)
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    # viser's websocket lives in a web worker, out of Playwright's sight: watch the time box instead
    time_box = page.locator("input.mantine-NumberInput-input").first

    def shown_t() -> float:
        try:
            return float(time_box.input_value(timeout=1000))
        except (ValueError, Exception):
            return float("nan")

    try:
        page.goto(url)
        page.wait_for_selector("canvas", state="attached", timeout=30_000)
        assert wait_until(lambda: len(service.server.get_clients()) >= 1)
        assert service.status()["clients"] >= 1
        hide_notifications(page)
        assert wait_until(lambda: shown_t() == 3.0)
        # the panel drives the playback: Play, Pause, typing a time
        page.get_by_role("button", name="Play").click()
        assert wait_until(lambda: service.playing, timeout=10.0)
        page.get_by_role("button", name="Pause").click()
        assert wait_until(lambda: not service.playing, timeout=10.0)
        time_box.fill("1.75")
        time_box.press("Enter")
        assert wait_until(lambda: service.t == 1.75, timeout=10.0)
        service.seek(3.0)
        # playing: the browser receives the animation (the time box follows the playback)
        service.play()
        assert wait_until(lambda: shown_t() >= 3.5, timeout=10.0)
        service.pause()
        service.seek(3.0)
        page.wait_for_timeout(1500)  # let SwiftShader draw
        ARTIFACTS.mkdir(exist_ok=True)
        shot = ARTIFACTS / "viewer-two-helicopters.png"
        page.screenshot(path=str(shot))
        assert shot.stat().st_size > 20_000
        # a reload is a reconnect: the client comes back and gets the current state
        service.seek(4.25)
        page.reload()
        page.wait_for_selector("canvas", state="attached", timeout=30_000)
        assert wait_until(lambda: len(service.server.get_clients()) == 1 and shown_t() == 4.25)
    finally:
        page.close()
