"""Both executors: events reach the submitter before result(), cancel reaches the task, a
failing task raises its error, a killed worker gives an error rather than a hang."""

from __future__ import annotations

import os
import signal
import time

import pytest

from heli_core.task_pools import (DaskTaskPool, LocalTaskPool, TaskError, WorkerDiedError, available_cores,
                                 make_task_pool, probe_task)


@pytest.fixture(scope="module")
def local_executor():
    with LocalTaskPool(max_workers=2) as ex:
        yield ex


def wait_for(items: list, timeout: float = 60.0) -> None:
    """Until the task reported its first event."""
    deadline = time.monotonic() + timeout
    while not items and time.monotonic() < deadline:
        time.sleep(0.02)
    assert items, "no event within the timeout"


def kill_while_running(ex):
    """Submit a long task, SIGKILL its worker after the first event; return the handle."""
    pids = []
    handle = ex.submit(probe_task, {"events": 2000, "sleep": 0.02}, on_event=lambda e: pids.append(e["pid"]))
    wait_for(pids)
    os.kill(pids[0], signal.SIGKILL)
    return handle


def _check_events_and_result(ex):
    events = []
    handle = ex.submit(probe_task, {"events": 4, "value": 7}, on_event=events.append)
    result = handle.result(timeout=60)
    assert handle.done()
    assert result["events_sent"] == 4 and result["value"] == 7 and not result["cancelled"]
    assert [e["i"] for e in events] == [0, 1, 2, 3]  # all delivered, in order, before result()
    assert {e["pid"] for e in events} == {result["pid"]} and result["pid"] != os.getpid()


def _check_cancel(ex):
    events = []
    handle = ex.submit(probe_task, {"events": 1000, "sleep": 0.02}, on_event=events.append)
    wait_for(events)
    handle.cancel()
    result = handle.result(timeout=60)
    assert result["cancelled"] and 1 <= result["events_sent"] < 1000


def _check_failure(ex):
    handle = ex.submit(probe_task, {"events": 1, "fail": "boom"})
    with pytest.raises(RuntimeError, match="boom"):
        handle.result(timeout=60)
    # an exception that does not unpickle comes back as TaskError, and the workers live on
    with pytest.raises(TaskError, match="_ProbeError: bang") as info:
        ex.submit(probe_task, {"fail_unpicklable": "bang"}).result(timeout=60)
    assert "Traceback" in info.value.traceback_text
    assert ex.submit(probe_task, {"value": 2}).result(timeout=60)["value"] == 2


def test_local_events_and_result(local_executor):
    _check_events_and_result(local_executor)


def test_local_cancel_is_seen_by_the_task(local_executor):
    _check_cancel(local_executor)


def test_local_failure_raises_the_tasks_error(local_executor):
    _check_failure(local_executor)


def test_local_workers_cap_numba_threads(local_executor):
    import numba

    expected = max(1, min(available_cores() // 2, numba.config.NUMBA_NUM_THREADS))
    assert local_executor.submit(probe_task, {}).result(timeout=60)["numba_threads"] == expected


def test_local_killed_worker_raises_and_the_executor_recovers():
    with LocalTaskPool(max_workers=1) as ex:
        handle = kill_while_running(ex)
        with pytest.raises(Exception) as info:
            handle.result(timeout=60)
        assert "terminated abruptly" in str(info.value) or "BrokenProcessPool" in type(info.value).__name__
        assert ex.submit(probe_task, {"value": 1}).result(timeout=60)["value"] == 1


def test_make_executor_and_bad_workers():
    with pytest.raises(ValueError, match="workers"):
        LocalTaskPool(max_workers=0)
    with make_task_pool(None, 1) as ex:
        assert isinstance(ex, LocalTaskPool) and ex.max_workers == 1
    with pytest.raises(ValueError, match="scheduler"):
        DaskTaskPool("")


def test_dask_events_result_cancel_failure(dask_client):
    with DaskTaskPool(dask_client) as ex:
        _check_events_and_result(ex)
        _check_cancel(ex)
        _check_failure(ex)
        assert ex.submit(probe_task, {}).result(timeout=60)["numba_threads"] == 1  # 2 workers x 1 thread, 2 cores
    assert dask_client.status == "running"  # a Client passed in is not closed


def test_make_executor_connects_to_a_scheduler(dask_cluster):
    with make_task_pool(dask_cluster.scheduler_address) as ex:
        assert isinstance(ex, DaskTaskPool)
        assert ex.submit(probe_task, {"value": 3}).result(timeout=60)["value"] == 3


def test_dask_killed_worker_raises_instead_of_hanging():
    import distributed

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster, set_as_default=False) as client, DaskTaskPool(client) as ex:
        handle = kill_while_running(ex)
        started = time.monotonic()
        with pytest.raises((WorkerDiedError, distributed.KilledWorker)):
            handle.result(timeout=60)
        assert time.monotonic() - started < 30
