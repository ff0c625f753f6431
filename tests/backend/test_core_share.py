"""Local workers share the cores among the busy ones (issue 12, item 4): a lone job's population
is evaluated on every core, two jobs at once get half each. Observed through what each job
records: the numba thread counts of its attempt's iterations (`attempts[-1].threads`)."""

from __future__ import annotations

import numba
import pytest

from heli_core.task_pools import available_cores, core_share

from .conftest import LiveServer, long_job, make_settings, tiny_job

CORES = available_cores()


def threads_for(busy: int) -> int:
    return min(core_share(CORES, busy), numba.config.NUMBA_NUM_THREADS)


@pytest.fixture(scope="module")
def idle_service(tmp_path_factory):
    """A service of its own (2 workers), so no other test's job is busy beside these."""
    tmp = tmp_path_factory.mktemp("core_share")
    (tmp / "frontend").mkdir()
    (tmp / "frontend" / "index.html").write_text("<!doctype html><title>HeliTune test</title>")
    live = LiveServer(make_settings(tmp, workers=2)).start()
    try:
        yield live.client
    finally:
        live.stop()


def test_core_share_divides_the_cores_and_never_gives_none():
    assert core_share(2, 0) == 2 and core_share(2, 1) == 2 and core_share(2, 2) == 1
    assert core_share(2, 3) == 1 and core_share(8, 3) == 2 and core_share(1, 1) == 1


def test_a_lone_job_runs_on_every_core(idle_service):
    job = idle_service.submit(tiny_job(iterations=6))
    done = idle_service.wait_finished(job["id"])
    assert done["status"] == "completed"
    assert [a["threads"] for a in done["attempts"]] == [[threads_for(1)]]


def test_two_jobs_at_once_share_the_cores(idle_service):
    """A runs alone, then B beside it: B's iterations all run on its share, A's on both counts."""
    a = idle_service.submit(long_job(seed=2))
    idle_service.wait_job(a["id"], lambda j: j["iteration"] >= 2, what="job A to run alone")
    b = idle_service.submit(long_job(seed=3))
    idle_service.wait_job(b["id"], lambda j: j["iteration"] >= 3, what="job B to run beside A")
    idle_service.wait_job(a["id"], lambda j: threads_for(2) in j["attempts"][-1]["threads"],
                          what="job A to run on its share beside B")
    assert idle_service.http.delete(f"/api/jobs/{b['id']}").status_code == 200
    b_done = idle_service.wait_finished(b["id"])
    assert idle_service.http.delete(f"/api/jobs/{a['id']}").status_code == 200
    a_done = idle_service.wait_finished(a["id"])
    assert b_done["status"] == a_done["status"] == "cancelled"
    assert b_done["attempts"][-1]["threads"] == [threads_for(2)]
    assert set(a_done["attempts"][-1]["threads"]) == {threads_for(1), threads_for(2)}
