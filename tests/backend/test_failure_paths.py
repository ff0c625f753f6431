"""The service's failure paths, on the real local executor, real worker processes and a real
SQLite file: a worker that ignores a cancel, workers that die while starting, a worker that
does not suspend when the service stops, one bad event in a batch, a full queue, and a
database of an unknown schema version.

A hung worker is made with SIGSTOP: the real process, frozen, so it can neither read the
cancel nor answer the suspend (nothing in our code is replaced).
"""

from __future__ import annotations

import os
import signal
import sqlite3
import time
from contextlib import contextmanager

import pytest

from backend.db import SCHEMA_VERSION, Database
from backend.executors import Event
from backend.executors.local import MAX_BOOT_FAILURES

from .conftest import LiveServer, ServiceProcess, long_job, make_settings, process_alive, tiny_job, wait_until


@contextmanager
def served(settings, wait_for_workers: bool = True):
    live = LiveServer(settings).start(wait_for_workers)
    try:
        yield live
    finally:
        live.stop()


@contextmanager
def frozen(pid: int):
    """SIGSTOP the process; on the way out make sure it does not outlive the test."""
    os.kill(pid, signal.SIGSTOP)
    try:
        yield pid
    finally:
        if process_alive(pid):
            os.kill(pid, signal.SIGKILL)


def _running(client, body) -> dict:
    job = client.submit(body)
    return client.wait_job(job["id"], lambda j: j["status"] == "running" and j["iteration"] >= 1,
                           what=f"job {job['id']} to run")


def test_a_worker_that_ignores_a_cancel_is_killed_after_the_grace_and_replaced(tmp_path):
    settings = make_settings(tmp_path, workers=1, cancel_grace_seconds=0.3)
    with served(settings) as live:
        client = live.client
        job = _running(client, long_job(seed=11))
        pid = job["worker_pid"]
        with frozen(pid):
            response = client.http.delete(f"/api/jobs/{job['id']}")
            assert response.status_code == 200 and response.json()["cancel_requested"] is True
            final = client.wait_finished(job["id"], timeout=60)
            assert final["status"] == "cancelled"
            assert "did not stop within 0.3 s of the cancel" in final["message"]
            wait_until(lambda: not process_alive(pid), 10, "the frozen worker to be killed")
        # what it found before the kill stays: the history of the iterations it reported
        assert len(client.history(job["id"])) >= 1
        client.wait_ready(1)
        (worker,) = client.http.get("/api/health").json()["workers"]
        assert worker["pid"] != pid and worker["job_id"] is None
        after = client.submit(tiny_job(seed=12, iterations=3))
        assert client.wait_finished(after["id"])["status"] == "completed"


def test_workers_that_die_while_starting_make_the_executor_give_up_and_fail_queued_jobs(
        tmp_path, monkeypatch, caplog):
    # a worker is a spawned interpreter: with this variable its `import numba` raises
    # ("Number of threads specified must be > 0"), before it can say it is ready
    monkeypatch.setenv("NUMBA_NUM_THREADS", "0")
    settings = make_settings(tmp_path, workers=1)
    with caplog.at_level("ERROR", logger="helitune.executor"), served(settings, wait_for_workers=False) as live:
        client = live.client
        queued = client.submit(tiny_job(seed=21))
        final = client.wait_finished(queued["id"], timeout=120)
        assert final["status"] == "failed" and final["error"] == "no worker process could start"
        health = client.http.get("/api/health").json()
        assert health["workers"] == [] and health["queued"] == 0
        late = client.submit(tiny_job(seed=22))  # accepted, stored, and failed at once: no worker
        assert client.wait_finished(late["id"])["error"] == "no worker process could start"
    boots = [r for r in caplog.records if "died while starting" in r.getMessage()]
    assert len(boots) == MAX_BOOT_FAILURES
    assert any("gives up" in r.getMessage() for r in caplog.records)


def test_stop_kills_a_worker_that_does_not_suspend_and_the_next_start_resumes_its_job(tmp_path):
    settings = make_settings(tmp_path, workers=1, shutdown_seconds=1.0)  # checkpoint every iteration
    iterations = 300
    live = LiveServer(settings).start()
    try:
        job = live.client.wait_job(live.client.submit(tiny_job(seed=31, iterations=iterations))["id"],
                                   lambda j: j["iteration"] >= 3, what="three iterations")
        pid = job["worker_pid"]
        with frozen(pid):
            live.stop()  # asks for a suspend, waits shutdown_seconds, then kills the worker
            assert not process_alive(pid)
    finally:
        if live.thread.is_alive():
            live.stop()
    db = Database(settings.database)
    try:
        row = db.get_job(job["id"])
        checkpoint = db.load_checkpoint(job["id"])
    finally:
        db.close()
    # left as the next start expects it: still "running", no worker, its last checkpoint kept
    assert row["status"] == "running" and row["worker_pid"] is None
    # (the worker may be frozen between reporting an iteration and its checkpoint)
    assert checkpoint is not None and 2 <= checkpoint[0] < iterations, (checkpoint and checkpoint[0], row["iteration"])
    with served(settings) as again:
        final = again.client.wait_finished(job["id"], timeout=120)
        assert final["status"] == "completed" and final["iteration"] == iterations
        assert final["resumed_from"] == checkpoint[0]
        assert [i["iteration"] for i in again.client.history(job["id"])] == list(range(1, iterations + 1))


def _item(iteration: int) -> dict:
    return {"iteration": iteration, "best_cost": 1.0 / iteration, "mean_cost": 2.0, "nfev": 8 * iteration,
            "elapsed": 0.01 * iteration, "t": time.time(), "best_x": [1.0] * 25}


def test_one_bad_event_is_rolled_back_while_the_rest_of_its_batch_commits(tmp_path, caplog):
    """The batch goes in where the executor's monitor thread hands its events over (the
    manager's sink); a worker never sends a malformed event, so this one is made by hand."""
    settings = make_settings(tmp_path, workers=1)
    with served(settings) as live:
        client, manager = live.client, live.app.state.jobs
        busy = _running(client, long_job(seed=41))
        waiting = client.submit(tiny_job(seed=42))  # queued behind it: no worker reports for it
        bad = _item(2)
        del bad["best_x"]  # fails after its history row was written: that row must go too
        with caplog.at_level("ERROR", logger="helitune.jobs"):
            manager._sink([Event("iteration", waiting["id"], _item(1)), Event("iteration", waiting["id"], bad),
                           Event("iteration", waiting["id"], _item(3)),
                           Event("checkpoint", waiting["id"], {"iteration": 3, "state": b"state at 3"})])
            job = client.wait_job(waiting["id"], lambda j: j["iteration"] == 3, what="the batch to be applied")
        assert [i["iteration"] for i in client.history(waiting["id"])] == [1, 3]
        assert job["best_cost"] == pytest.approx(1.0 / 3) and job["status"] == "queued"
        assert manager.db.load_checkpoint(waiting["id"]) == (3, b"state at 3")
        assert any(f"could not record iteration event of job {waiting['id']}" in r.getMessage()
                   for r in caplog.records)
        for job_id in (waiting["id"], busy["id"]):
            client.http.delete(f"/api/jobs/{job_id}")
        assert client.wait_finished(waiting["id"])["status"] == "cancelled"


def test_a_full_queue_answers_429_and_stores_nothing(tmp_path):
    settings = make_settings(tmp_path, workers=1, max_queued=1)
    with served(settings) as live:
        client = live.client
        busy = _running(client, long_job(seed=51))  # running: it does not count as queued
        waiting = client.submit(tiny_job(seed=52))
        response = client.http.post("/api/jobs", json=tiny_job(seed=53))
        assert response.status_code == 429
        assert "HELITUNE_MAX_QUEUED" in response.json()["detail"]
        assert client.http.get("/api/jobs").json()["total"] == 2
        client.http.delete(f"/api/jobs/{waiting['id']}")  # a place frees up
        accepted = client.submit(tiny_job(seed=53))
        for job_id in (accepted["id"], busy["id"]):
            client.http.delete(f"/api/jobs/{job_id}")
        assert client.wait_finished(busy["id"])["status"] == "cancelled"


def test_a_database_of_an_unknown_schema_version_is_refused_and_left_as_it_was(tmp_path):
    settings = make_settings(tmp_path, workers=1)
    db = Database(settings.database)
    job_id = db.create_job({"iterations": 5}, time.time(), label="kept")["id"]
    db.close()
    newer = SCHEMA_VERSION + 1
    with sqlite3.connect(settings.database) as conn:
        conn.execute(f"PRAGMA user_version={newer}")
    with pytest.raises(RuntimeError, match=f"schema version {newer}, this service knows {SCHEMA_VERSION}"):
        Database(settings.database)
    # the service refuses to start on it, naming the version
    service = ServiceProcess(settings, tmp_path / "serve.log")
    try:
        code = service.process.wait(120)
    finally:
        if service.process.poll() is None:
            service.kill()
        service.log.close()
        service.client.close()
    assert code != 0
    assert f"schema version {newer}" in (tmp_path / "serve.log").read_text()
    with sqlite3.connect(settings.database) as conn:
        assert conn.execute("PRAGMA user_version").fetchone()[0] == newer
        assert conn.execute("SELECT label FROM jobs WHERE id = ?", (job_id,)).fetchone() == ("kept",)
