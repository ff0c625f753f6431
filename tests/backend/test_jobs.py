"""Jobs end to end through a real server, real workers and a real websocket client."""

from __future__ import annotations

import os
import signal

from heli_core.decision import PARAM_NAMES

from .conftest import long_job, recv_json, stream_job, tiny_job, wait_until

HISTORY_KEYS = {"iteration", "best_cost", "mean_cost", "nfev", "elapsed", "t", "raced", "mean_is_bound"}


def _wait_iterations(client, job_id: int, at_least: int, timeout: float = 60):
    return client.wait_job(job_id, lambda j: j["iteration"] >= at_least, timeout,
                           f"job {job_id} to reach iteration {at_least}")


def test_stream_delivers_every_iteration_in_order_then_the_final_result(client):
    job = client.submit(tiny_job(iterations=15, seed=11, label="stream"))
    assert job["status"] == "queued" and job["label"] == "stream" and job["request"]["seed"] == 11
    history, live, final = stream_job(client, job["id"])

    items = history + live
    assert [item["iteration"] for item in items] == list(range(1, 16))
    assert all(set(item) == HISTORY_KEYS for item in items)
    assert [i["best_cost"] for i in items] == sorted((i["best_cost"] for i in items), reverse=True)

    assert final["status"] == "completed" and final["progress"] == 1.0 and final["iteration"] == 15
    assert final["best_cost"] == items[-1]["best_cost"]
    assert final["nfev"] == items[-1]["nfev"]
    assert list(final["best_params"]) == list(PARAM_NAMES)
    assert final["started_at"] >= final["created_at"] and final["finished_at"] >= final["started_at"]
    assert final["error"] is None and final["worker_pid"] is None
    assert client.job(job["id"]) == final
    assert client.history(job["id"]) == items


def test_late_websocket_clients_miss_nothing(client):
    job = client.submit(tiny_job(iterations=60, seed=12))
    _wait_iterations(client, job["id"], 5)
    history, live, final = stream_job(client, job["id"])  # joins mid-run
    assert len(history) >= 5
    assert [i["iteration"] for i in history + live] == list(range(1, 61))
    assert final["status"] == "completed"

    history_after, live_after, final_after = stream_job(client, job["id"])  # joins after the end
    assert live_after == [] and history_after == history + live and final_after == final


def test_cancel_a_running_job_keeps_its_history(client):
    job = client.submit(long_job(seed=13))
    _wait_iterations(client, job["id"], 3)
    with client.ws(f"/ws/jobs/{job['id']}") as ws:
        assert recv_json(ws)["type"] == "history"
        response = client.http.delete(f"/api/jobs/{job['id']}")
        assert response.status_code == 200
        assert response.json()["cancel_requested"] is True
        while (message := recv_json(ws))["type"] != "final":
            assert message["type"] == "iteration"
    cancelled = message["job"]
    assert cancelled["status"] == "cancelled" and cancelled["message"].startswith("cancelled after iteration")
    assert 3 <= cancelled["iteration"] < 2000
    assert len(client.history(job["id"])) == cancelled["iteration"]
    assert client.http.delete(f"/api/jobs/{job['id']}").status_code == 409


def test_cancel_a_queued_job_at_once(client):
    running = [client.submit(long_job(seed=s)) for s in (21, 22)]
    queued = client.submit(tiny_job(seed=23))
    try:
        for job in running:
            client.wait_job(job["id"], lambda j: j["status"] == "running")
        assert client.job(queued["id"])["status"] == "queued"
        response = client.http.delete(f"/api/jobs/{queued['id']}")
        assert response.status_code == 200
        assert response.json()["status"] == "cancelled" and response.json()["started_at"] is None
        # a job with no parameters yet cannot be simulated
        conflict = client.http.post("/api/simulate", json={"job_id": queued["id"]})
        assert conflict.status_code == 409 and "no parameters" in conflict.json()["detail"]
    finally:
        for job in running:
            client.http.delete(f"/api/jobs/{job['id']}")
    for job in running:
        assert client.wait_finished(job["id"])["status"] == "cancelled"


def test_a_killed_worker_s_job_resumes_from_its_checkpoint_and_the_service_carries_on(client):
    """SIGKILL (or the OOM killer): no chance to save anything; the job runs again from the last
    checkpoint the worker reported, on the replacement worker, and ends as if uninterrupted."""
    job = client.submit(tiny_job(seed=31, iterations=300))
    running = client.wait_job(job["id"], lambda j: j["worker_pid"] is not None and j["iteration"] >= 3)
    neighbour = client.submit(tiny_job(seed=34, iterations=40))  # on the other worker
    client.wait_job(neighbour["id"], lambda j: j["status"] == "running")
    pid = running["worker_pid"]
    os.kill(pid, signal.SIGKILL)
    history, live, final = stream_job(client, job["id"], timeout=120)
    assert client.wait_finished(neighbour["id"], timeout=180)["status"] == "completed"
    assert len(client.history(neighbour["id"])) == 40
    assert final["status"] == "completed" and final["error"] is None
    assert [i["iteration"] for i in history + live] == list(range(1, 301))
    first, second = final["attempts"]
    assert (first["worker_pid"], first["outcome"]) == (pid, "lost")
    assert first["error"] == "worker process exited with code -9 (SIGKILL)"
    assert second["outcome"] == "completed" and second["worker_pid"] != pid
    assert second["from_iteration"] == final["resumed_from"] >= 2  # checkpoint_seconds = 0: each iteration
    reference = client.wait_finished(client.submit(tiny_job(seed=31, iterations=300))["id"], timeout=180)
    assert final["best_cost"] == reference["best_cost"] and final["best_params"] == reference["best_params"]
    workers = client.http.get("/api/health").json()["workers"]
    assert len(workers) == 2 and pid not in [w["pid"] for w in workers]


def test_a_terminated_worker_hands_its_job_to_another(client):
    """SIGTERM (e.g. systemd stopping everything): the job moves on from its checkpoint."""
    job = client.submit(tiny_job(seed=33, iterations=80))
    running = client.wait_job(job["id"], lambda j: j["worker_pid"] is not None and j["iteration"] >= 3)
    os.kill(running["worker_pid"], signal.SIGTERM)
    history, live, final = stream_job(client, job["id"])
    assert final["status"] == "completed" and final["resumed_from"] >= 3 and final["error"] is None, final["error"]
    assert [i["iteration"] for i in history + live] == list(range(1, 81))
    reference = client.wait_finished(client.submit(tiny_job(seed=33, iterations=80))["id"])
    assert (final["best_cost"], final["best_params"]) == (reference["best_cost"], reference["best_params"])
    wait_until(lambda: len([w for w in client.http.get("/api/health").json()["workers"] if w["ready"]]) == 2,
               60, "a replacement worker")


def test_jobs_stream_reports_status_changes(client):
    with client.ws("/ws/jobs?limit=5") as ws:
        snapshot = recv_json(ws)
        assert snapshot["type"] == "snapshot" and len(snapshot["items"]) <= 5
        job = client.submit(tiny_job(seed=41))
        statuses = []
        while "completed" not in statuses:
            message = recv_json(ws)
            assert message["type"] == "job"
            if message["job"]["id"] == job["id"]:
                statuses.append(message["job"]["status"])
    assert statuses[0] == "queued" and "running" in statuses and statuses[-1] == "completed"


def test_list_pages_and_filters(client):
    ids = [client.submit(tiny_job(seed=50 + i, iterations=3))["id"] for i in range(3)]
    for job_id in ids:
        client.wait_finished(job_id)
    everything = client.http.get("/api/jobs", params={"limit": 500}).json()
    assert everything["total"] == len(everything["items"]) >= 3
    assert [j["id"] for j in everything["items"]] == sorted((j["id"] for j in everything["items"]), reverse=True)

    page = client.http.get("/api/jobs", params={"status": "completed", "limit": 2, "offset": 1}).json()
    completed = [j for j in everything["items"] if j["status"] == "completed"]
    assert page["total"] == len(completed) and [j["id"] for j in page["items"]] == [j["id"] for j in completed[1:3]]

    both = client.http.get("/api/jobs", params=[("status", "completed"), ("status", "cancelled")]).json()
    assert both["total"] == sum(j["status"] in ("completed", "cancelled") for j in everything["items"])


def test_same_request_same_result(client):
    """Seeded jobs are reproducible across workers (what resuming relies on)."""
    first, second = (client.submit(tiny_job(seed=61, iterations=8)) for _ in range(2))
    a, b = client.wait_finished(first["id"]), client.wait_finished(second["id"])
    assert a["best_cost"] == b["best_cost"] and a["best_params"] == b["best_params"]
    strip = lambda h: [(i["iteration"], i["best_cost"], i["mean_cost"], i["nfev"]) for i in h]  # noqa: E731
    assert strip(client.history(first["id"])) == strip(client.history(second["id"]))


def test_health_lists_the_workers(client):
    health = client.http.get("/api/health").json()
    assert health["status"] == "ok" and len(health["workers"]) == 2
    wait_until(lambda: all(w["ready"] for w in client.http.get("/api/health").json()["workers"]), 60, "workers")
