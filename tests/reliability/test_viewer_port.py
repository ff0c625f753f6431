"""viser's own port answers only the service's proxy, and the 3D page needs the token (issue 29
item 6), on a real uvicorn server with the real viser server: a websocket straight to viser's
port, with a foreign Origin or none, is refused before any scene byte; its page too; the proxy
at /viewer, behind the token, still carries the scene."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from backend.viewer.guard import SECRET_HEADER
from backend.viewer.probe import ViserProbe
from tests.backend.conftest import LiveServer, free_socket

from .conftest import TOKEN, serve

SUBPROTOCOL = [f"viser-v{viser.__version__}"]


@pytest.fixture(scope="module")
def with_viewer(tmp_path_factory) -> Iterator[LiveServer]:
    with free_socket() as sock:
        viser_port = sock.getsockname()[1]
    yield from serve(tmp_path_factory, "viewer-port", bearer=TOKEN, workers=1, token=TOKEN, viewer_enabled=True,
                     viser_port=viser_port)


def refused_status(url: str, headers: dict[str, str]) -> int:
    with pytest.raises(InvalidStatus) as refused:
        with connect(url, subprotocols=SUBPROTOCOL, additional_headers=headers, open_timeout=10) as ws:
            ws.recv(timeout=2)  # not reached: a scene message would mean the port is open
    return refused.value.response.status_code


def assert_scene(url: str, headers: dict[str, str]) -> None:
    """The scene arrives: viser's messages, decoded."""
    probe = ViserProbe(url, headers)
    try:
        assert probe.wait_for(lambda p: p.windows > 0 and len(p.nodes) > 0)
    finally:
        probe.close()


def test_viser_port_refuses_a_foreign_origin_and_anyone_without_the_secret(with_viewer):
    viewer = with_viewer.app.state.viewer
    direct = f"ws://127.0.0.1:{viewer.port}"
    secret = viewer.upstream_headers[SECRET_HEADER]
    assert refused_status(direct, {"Origin": "http://evil.example"}) == 403
    assert refused_status(direct, {}) == 403  # a local program with no secret
    assert refused_status(direct, {SECRET_HEADER: "not-the-secret"}) == 403
    assert refused_status(direct, {SECRET_HEADER: secret, "Origin": "http://evil.example"}) == 403
    page = httpx.get(f"http://127.0.0.1:{viewer.port}/", timeout=10)
    assert page.status_code == 403 and "/viewer/" in page.text
    assert_scene(direct, viewer.upstream_headers)  # with the secret and no Origin (what the proxy sends)


def test_the_proxy_behind_the_token_carries_the_scene(with_viewer):
    base = with_viewer.client.base
    proxied = base.replace("http://", "ws://") + "/viewer"
    assert refused_status(proxied, {}) == 401
    assert_scene(proxied, {"authorization": f"Bearer {TOKEN}"})


def test_the_viewer_page_needs_the_token(with_viewer):
    base = with_viewer.client.base
    assert httpx.get(base + "/viewer/", timeout=10).status_code == 401
    page = httpx.get(base + "/viewer/", headers={"authorization": f"Bearer {TOKEN}"}, timeout=10)
    assert page.status_code == 200 and "<html" in page.text.lower()
    with httpx.Client(base_url=base, timeout=10) as browser:
        assert browser.post("/api/auth/login", json={"token": TOKEN}).status_code == 204
        assert browser.get("/viewer/").status_code == 200
