"""Fixtures of the reliability suite: real uvicorn servers on 127.0.0.1 with a token."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.backend.conftest import LiveServer, make_settings

TOKEN = "reliability-suite-token-0123456789"


def serve(tmp_path_factory, name: str, bearer: str | None = None, **overrides) -> Iterator[LiveServer]:
    """A started LiveServer on make_settings(**overrides) in a fresh folder with a stub dashboard;
    its own client (live.client, also for the start's readiness wait) sends `bearer` if given;
    stopped when the generator closes (the body of a module fixture: `yield from serve(...)`)."""
    tmp = tmp_path_factory.mktemp(name)
    (tmp / "frontend").mkdir()
    (tmp / "frontend" / "index.html").write_text("<!doctype html><title>HeliTune test</title>")
    live = LiveServer(make_settings(tmp, **overrides))
    if bearer is not None:
        live.client.http.headers["authorization"] = f"Bearer {bearer}"
    live.start()
    try:
        yield live
    finally:
        live.stop()


@pytest.fixture(scope="module")
def guarded(tmp_path_factory) -> Iterator[LiveServer]:
    """A service with HELITUNE_TOKEN set, one worker, and one allowed foreign origin."""
    yield from serve(tmp_path_factory, "guarded", bearer=TOKEN, workers=1, token=TOKEN,
                     allowed_origins=["http://dashboard.example"])
