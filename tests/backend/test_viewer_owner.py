"""Who loaded the shared 3D scene: load_id per load, and the push on /ws/jobs (real uvicorn, real viser).

The dashboard used to compare loaded_at, which is to the second: two browsers that loaded within
one second looked like one load, and the first was never told its run was replaced (the
ownership test's failure in a clean-clone CI run; docs/TESTING.md).
"""

from __future__ import annotations

import pytest

from .conftest import LiveServer, free_socket, make_settings, recv_json

SHORT = {"t_final": 1.0}


@pytest.fixture(scope="module")
def viewer_server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("viewer-owner")
    with free_socket() as sock:
        viser_port = sock.getsockname()[1]
    live = LiveServer(make_settings(tmp, workers=1, viewer_enabled=True, viser_port=viser_port)).start()
    try:
        yield live
    finally:
        live.stop()


def load(client, who: str) -> dict:
    response = client.http.post("/api/viewer/load", json={"preset": "pid_baseline", "controller": "pid",
                                                           "options": SHORT, "autoplay": False, "loaded_by": who})
    assert response.status_code == 200, response.text
    return response.json()


def test_every_load_has_its_own_id_even_within_one_second(viewer_server):
    client = viewer_server.client
    before = client.http.get("/api/viewer").json()["load_id"]
    first, second = load(client, "tab a"), load(client, "tab b")
    assert (first["load_id"], second["load_id"]) == (before + 1, before + 2)
    status = client.http.get("/api/viewer").json()
    assert (status["load_id"], status["loaded_by"]) == (second["load_id"], "tab b")
    # loaded_at stays to the second (it is for people); the ids tell the loads apart either way
    assert len(first["loaded_at"]) == len("2026-01-01T00:00:00+00:00")


def test_the_job_stream_pushes_each_load_to_every_dashboard(viewer_server):
    client = viewer_server.client
    with client.ws("/ws/jobs?limit=1") as watcher_a, client.ws("/ws/jobs?limit=1") as watcher_b:
        for ws in (watcher_a, watcher_b):
            assert recv_json(ws)["type"] == "snapshot"
        loads = [load(client, "tab a"), load(client, "tab b")]
        for ws in (watcher_a, watcher_b):
            pushed = [recv_json(ws, timeout=10) for _ in loads]
            assert [(m["type"], m["loaded"], m["loaded_by"], m["load_id"], m["loaded_at"]) for m in pushed] == [
                ("viewer", True, who, res["load_id"], res["loaded_at"]) for who, res in zip(("tab a", "tab b"), loads)]
