"""The job service: submits to the executor, records its events in SQLite, fans them out to streams.

Every event from the executor is applied on the event loop thread (the executor's thread hands
them over with call_soon_threadsafe): first written to the database, then published. A stream
subscribes and reads the history in one step with no await in between, so whatever it gets
afterwards is newer than what it read: no gap, no duplicate.

On start, jobs the last service left queued are queued again, and jobs it left running are
resumed from their checkpoint (from iteration 0 with the same seed if none was saved yet) or
marked interrupted when that is impossible (HELITUNE_RESUME off, unreadable checkpoint).
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import pickle
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np

from heli_core.decision import dict_from_vector

from .core.config import Settings
from .db import HISTORY_COLUMNS, HISTORY_DEFAULTS, TERMINAL_STATUSES, Database, Evaluations
from .executors import Event, JobExecutor, JobSpec, LocalJobExecutor
from .schemas import JobPublic

log = logging.getLogger("helitune.jobs")
LIST_PROGRESS_INTERVAL = 0.1  # [s] progress-only updates of one job on /ws/jobs, at most this often


class JobNotFound(LookupError):
    def __init__(self, job_id: int) -> None:
        super().__init__(f"job {job_id} not found")


class JobConflict(RuntimeError):
    """The job's state does not allow the request (e.g. cancelling a finished job)."""


class QueueFull(RuntimeError):
    pass


class NotYours(PermissionError):
    """The caller did not submit it and is not the admin (403)."""


def make_job_executor(settings: Settings) -> JobExecutor:
    """Local worker processes, or the Dask cluster at HELITUNE_DASK_SCHEDULER."""
    if settings.dask_scheduler:
        from .executors.dask import DaskJobExecutor

        return DaskJobExecutor(settings.dask_scheduler, cancel_grace=settings.cancel_grace_seconds)
    return LocalJobExecutor(settings.workers, settings.numba_threads, settings.worker_nice,
                         settings.cancel_grace_seconds)


class JobManager:
    def __init__(self, settings: Settings, executor: JobExecutor | None = None) -> None:
        self.settings = settings
        self.executor = executor or make_job_executor(settings)
        self.db: Database | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._job_subscribers: dict[int, set[asyncio.Queue]] = defaultdict(set)
        self._list_subscribers: set[asyncio.Queue] = set()
        self._list_sent: dict[int, float] = {}
        self._stopping = False
        # called with (job, final) after every recorded change of a job (backend.campaigns listens)
        self.listeners: list[Callable[[JobPublic, bool], None]] = []

    # -- life cycle ---------------------------------------------------------------------

    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        self.db = Database(self.settings.database)
        self.executor.start(self._sink)
        self._recover()

    async def stop(self) -> None:
        self._stopping = True
        await asyncio.to_thread(self.executor.stop, self.settings.shutdown_seconds)
        for _ in range(3):  # let the events the executor handed over last be applied
            await asyncio.sleep(0)
        for queue in [*self._list_subscribers, *(q for qs in self._job_subscribers.values() for q in qs)]:
            queue.put_nowait(None)
        self.db.close()

    def _recover(self) -> None:
        for row in self.db.jobs_with_status("queued", "running"):
            job_id, now = row["id"], time.time()
            if row["cancel_requested"]:
                self.db.update_job(job_id, status="cancelled", finished_at=now, worker_pid=None,
                                   message="cancelled while the service was stopped")
                self.db.delete_checkpoint(job_id)
                continue
            if row["status"] == "running" and not self.settings.resume:
                self._interrupt(job_id, "the service stopped while the job was running (HELITUNE_RESUME is off)")
                continue
            if row["status"] == "running" or self.db.load_checkpoint(job_id):
                self._requeue(row, "service stopped")
            else:
                self.executor.submit(JobSpec(job_id, json.loads(row["request"]), None, self.settings.checkpoint_seconds))

    def _requeue(self, row: Any, outcome: str) -> None:
        """Queue a job that has run again, from its checkpoint (from iteration 0 if it has none);
        `outcome` ends its current attempt."""
        job_id = row["id"]
        self.db.update_job(job_id, attempts=_end_attempt(row, outcome))
        checkpoint = self.db.load_checkpoint(job_id)
        try:
            iteration, progress = _restore_point(checkpoint)
        except Exception as exc:
            self._interrupt(job_id, f"the checkpoint at iteration {checkpoint[0]} cannot be read: {exc}")
            return
        self.db.truncate_history(job_id, iteration)
        self.db.update_job(job_id, status="queued", worker_pid=None, resumed_from=iteration, **progress)
        log.info("job %d resumes from iteration %d", job_id, iteration)
        try:
            self.executor.submit(JobSpec(job_id, json.loads(row["request"]), checkpoint[1] if checkpoint else None,
                                         self.settings.checkpoint_seconds))
        except RuntimeError:  # the executor is stopping: the next start takes it (status queued)
            log.info("job %d stays queued for the next start", job_id)

    def _interrupt(self, job_id: int, reason: str) -> None:
        self.db.update_job(job_id, status="interrupted", error=reason, finished_at=time.time(), worker_pid=None,
                           attempts=_end_attempt(self.db.get_job(job_id), "interrupted", reason))
        self.db.delete_checkpoint(job_id)

    # -- requests -----------------------------------------------------------------------

    def get(self, job_id: int) -> JobPublic:
        row = self.db.get_job(job_id)
        if row is None:
            raise JobNotFound(job_id)
        return JobPublic.from_row(row)

    def history(self, job_id: int) -> list[dict[str, Any]]:
        if self.db.get_job(job_id) is None:
            raise JobNotFound(job_id)
        return self.db.history(job_id)

    def evaluations(self, job_id: int) -> Evaluations:
        """(iterations, costs, parameters, raced) of the candidates kept for the job (db.add_evaluations)."""
        if self.db.get_job(job_id) is None:
            raise JobNotFound(job_id)
        return self.db.evaluations(job_id)

    def page(self, statuses: list[str], offset: int, limit: int) -> tuple[list[JobPublic], int]:
        rows, total = self.db.list_jobs(statuses, offset, limit)
        return [JobPublic.from_row(row) for row in rows], total

    def submit(self, request: dict[str, Any], client: str | None = None,
               on_created: Callable[[int], None] | None = None, label: str | None = None,
               owner: str | None = None) -> JobPublic:
        """Store a job's spec (backend.validation.normalize_job) and queue it;
        `on_created(job_id)` runs in the same transaction as the insert (a campaign links its run)."""
        queued = self.db.count_status("queued")
        if queued >= self.settings.max_queued:
            raise QueueFull(f"the queue is full: {queued} jobs wait for a worker (HELITUNE_MAX_QUEUED)")
        if client is not None and (active := self.db.count_active(client)) >= self.settings.client_max_active_jobs:
            raise QueueFull(f"this client has {active} queued or running jobs (HELITUNE_CLIENT_MAX_ACTIVE_JOBS); "
                            f"wait for one to end or cancel one")
        with self.db.transaction():
            row = self.db.create_job(request, time.time(), client, label, owner)
            if on_created is not None:
                on_created(row["id"])
        self.executor.submit(JobSpec(row["id"], request, None, self.settings.checkpoint_seconds))
        job = JobPublic.from_row(row)
        self._publish_list(job)
        return job

    def cancel(self, job_id: int, may_change: Callable[[str | None], bool] | None = None) -> JobPublic:
        """Cancel it; `may_change(owner)` (a caller's, backend.api.security.Caller.may_change) must
        allow it, else NotYours; None: the service itself (a campaign cancelling its runs)."""
        row = self.db.get_job(job_id)
        if row is None:
            raise JobNotFound(job_id)
        if may_change is not None and not may_change(row["owner"]):
            raise NotYours(f"job {job_id} was submitted by another client: only it, or the holder of "
                           f"HELITUNE_ADMIN_TOKEN, may cancel it")
        if row["status"] in TERMINAL_STATUSES:
            raise JobConflict(f"job {job_id} is already {row['status']}")
        with self.db.transaction():
            self.db.update_job(job_id, cancel_requested=1)
            if self.executor.cancel(job_id):
                self.db.update_job(job_id, status="cancelled", finished_at=time.time(),
                                   message="cancelled before it started")
        job = self.get(job_id)
        self._publish(job, final=job.status == "cancelled")
        self._notify(job, job.status == "cancelled")
        return job

    def stopping(self) -> bool:
        return self._stopping

    def _notify(self, job: JobPublic, final: bool) -> None:
        for listener in self.listeners:
            try:
                listener(job, final)
            except Exception:
                log.exception("a job listener failed on job %d", job.id)

    def health(self) -> dict[str, Any]:
        return {"status": "ok", "workers": self.executor.status(),
                "queued": self.db.count_status("queued"), "running": self.db.count_status("running")}

    # -- streams ------------------------------------------------------------------------

    def subscribe(self, job_id: int | None = None) -> asyncio.Queue:
        """A queue of stream messages (None: the service stops); for one job, or the job list."""
        queue: asyncio.Queue = asyncio.Queue()
        (self._list_subscribers if job_id is None else self._job_subscribers[job_id]).add(queue)
        return queue

    def unsubscribe(self, queue: asyncio.Queue, job_id: int | None = None) -> None:
        if job_id is None:
            self._list_subscribers.discard(queue)
            return
        subscribers = self._job_subscribers.get(job_id)
        if subscribers is not None:
            subscribers.discard(queue)
            if not subscribers:
                del self._job_subscribers[job_id]

    def broadcast(self, message: dict[str, Any]) -> None:
        """A message for every job-list stream (/ws/jobs): a job's change, or the 3D scene's owner."""
        for queue in self._list_subscribers:
            queue.put_nowait(message)

    def _publish(self, job: JobPublic, final: bool = False, progress_only: bool = False) -> None:
        if final:
            message = {"type": "final", "job": job.model_dump(mode="json")}
            for queue in self._job_subscribers.get(job.id, ()):
                queue.put_nowait(message)
        self._publish_list(job, progress_only)

    def _publish_list(self, job: JobPublic, progress_only: bool = False) -> None:
        if not self._list_subscribers:
            return
        now = time.monotonic()
        if progress_only and now - self._list_sent.get(job.id, -math.inf) < LIST_PROGRESS_INTERVAL:
            return
        self._list_sent[job.id] = now
        self.broadcast({"type": "job", "job": job.model_dump(mode="json")})

    # -- executor events ----------------------------------------------------------------

    def _sink(self, events: list[Event]) -> None:
        """Called from the executor's thread."""
        try:
            self._loop.call_soon_threadsafe(self._apply, events)
        except RuntimeError:  # the loop is closed: the service is gone
            log.warning("dropped %d executor events after the loop closed", len(events))

    def _apply(self, events: list[Event]) -> None:
        touched: dict[int, dict[str, Any]] = {}  # job id -> {"items": [...], "status": bool, "final": bool}
        with self.db.transaction():
            for event in events:
                row = self.db.get_job(event.job_id)
                if row is None or row["status"] in TERMINAL_STATUSES:
                    log.warning("ignored %s event for job %d (%s)", event.kind, event.job_id,
                                "unknown" if row is None else row["status"])
                    continue
                change = touched.setdefault(event.job_id, {"items": [], "status": False, "final": False})
                try:
                    with self.db.savepoint():
                        getattr(self, f"_on_{event.kind}")(event.job_id, row, event.payload, change)
                except Exception:
                    log.exception("could not record %s event of job %d", event.kind, event.job_id)
        for job_id, change in touched.items():
            subscribers = self._job_subscribers.get(job_id, ())
            for item in change["items"]:
                message = {"type": "iteration", "item": item}
                for queue in subscribers:
                    queue.put_nowait(message)
            if subscribers or self._list_subscribers or self.listeners:
                job = self.get(job_id)
                self._publish(job, final=change["final"], progress_only=not (change["status"] or change["final"]))
                self._notify(job, change["final"])

    def _on_started(self, job_id: int, row: Any, payload: dict, change: dict) -> None:
        now = time.time()
        attempts = [*_end_attempt(row, "superseded"), {
            "worker_pid": payload["pid"], "started_at": now, "from_iteration": row["iteration"],
            "ended_at": None, "outcome": None, "error": None}]
        self.db.update_job(job_id, status="running", worker_pid=payload["pid"],
                           started_at=row["started_at"] or now, attempts=attempts)
        change["status"] = True

    def _on_iteration(self, job_id: int, row: Any, payload: dict, change: dict) -> None:
        # a worker from before racing reports neither raced nor mean_is_bound: nothing raced
        item = {name: payload.get(name, HISTORY_DEFAULTS.get(name)) for name in HISTORY_COLUMNS}
        item |= {"raced": int(item["raced"]), "mean_is_bound": bool(item["mean_is_bound"])}
        self.db.add_iterations(job_id, [item])
        evaluated = payload.get("evaluations")
        if evaluated and evaluated["costs"]:
            self.db.add_evaluations(job_id, item["iteration"], np.asarray(evaluated["params"], dtype=np.float32),
                                    np.asarray(evaluated["costs"]), evaluated.get("raced"),
                                    cap=self.settings.max_evaluations_per_job)
        raced = {"nraced": int(payload["nraced"])} if "nraced" in payload else {}
        self.db.update_job(job_id, iteration=item["iteration"], best_cost=item["best_cost"],
                           best_params=dict_from_vector(payload["best_x"]), nfev=item["nfev"],
                           elapsed=item["elapsed"], **raced, **_with_threads(row, payload.get("threads")))
        change["items"].append(item)

    def _on_checkpoint(self, job_id: int, row: Any, payload: dict, change: dict) -> None:
        self.db.save_checkpoint(job_id, payload["iteration"], payload["state"], time.time())

    def _on_done(self, job_id: int, row: Any, payload: dict, change: dict) -> None:
        values: dict[str, Any] = {"status": payload["status"], "message": payload["message"]}
        if "best_cost" in payload:
            values.update(best_cost=payload["best_cost"], best_params=dict_from_vector(payload["best_x"]),
                          nfev=payload["nfev"], elapsed=payload["elapsed"], iteration=payload["nit"])
            if "nraced" in payload:  # a worker from before racing leaves the count as it was
                values["nraced"] = int(payload["nraced"])
        self._finish(row, change, **values)

    def _on_failed(self, job_id: int, row: Any, payload: dict, change: dict) -> None:
        self._finish(row, change, status="failed", error=payload["error"])

    def _on_unresumable(self, job_id: int, row: Any, payload: dict, change: dict) -> None:
        self._finish(row, change, status="interrupted", error=payload["error"])

    def _on_lost(self, job_id: int, row: Any, payload: dict, change: dict) -> None:
        """Its worker died (SIGKILL, OOM, a lost Dask worker): run it again from its last
        checkpoint, unless that already happened HELITUNE_MAX_ATTEMPTS times."""
        change["status"] = True
        attempts = _end_attempt(row, "lost", payload["error"])
        lost = sum(a["outcome"] == "lost" for a in attempts)
        if self._stopping:  # the next start resumes it (the job stays "running")
            self.db.update_job(job_id, worker_pid=None, attempts=attempts)
            return
        if lost >= self.settings.max_attempts:
            self.db.update_job(job_id, attempts=attempts)
            why = "; ".join(f"attempt {n}: {a['error']}" for n, a in enumerate(attempts, 1) if a["outcome"] == "lost")
            self._finish(self.db.get_job(job_id), change, status="failed",
                         error=f"its worker died in {lost} attempts (HELITUNE_MAX_ATTEMPTS = "
                               f"{self.settings.max_attempts}): {why}")
            return
        log.warning("job %d: its worker died (%s); attempt %d of %d", job_id, payload["error"], lost + 1,
                    self.settings.max_attempts)
        self.db.update_job(job_id, attempts=attempts)
        self._requeue(self.db.get_job(job_id), "lost")

    def _on_suspended(self, job_id: int, row: Any, payload: dict, change: dict) -> None:
        """The service stops (the job stays "running": the next start resumes it), or its worker
        was asked to terminate (SIGTERM): another worker takes the job from its checkpoint."""
        change["status"] = True
        if self._stopping:
            self.db.update_job(job_id, worker_pid=None, attempts=_end_attempt(row, "suspended"))
        else:
            self._requeue(row, "suspended")

    def _finish(self, row: Any, change: dict, **values: Any) -> None:
        job_id = row["id"]
        self.db.update_job(job_id, finished_at=time.time(), worker_pid=None,
                           attempts=_end_attempt(row, values["status"], values.get("error")), **values)
        self.db.delete_checkpoint(job_id)
        change["final"] = True
        self._list_sent.pop(job_id, None)


def _end_attempt(row: Any, outcome: str, error: str | None = None) -> list[dict[str, Any]]:
    """The job's attempts with the open one (if any) ended now with `outcome`."""
    attempts = json.loads(row["attempts"])
    if attempts and attempts[-1]["ended_at"] is None:
        attempts[-1] = attempts[-1] | {"ended_at": time.time(), "outcome": outcome, "error": error}
    return attempts


def _with_threads(row: Any, threads: int | None) -> dict[str, Any]:
    """{"attempts": ...} with `threads` added to the open attempt's thread counts, if new there
    (the local executor reports the numba threads each iteration ran with); else {}."""
    attempts = json.loads(row["attempts"])
    if threads is None or not attempts or attempts[-1]["ended_at"] is not None \
            or threads in attempts[-1].get("threads", []):
        return {}
    attempts[-1] = attempts[-1] | {"threads": sorted([*attempts[-1].get("threads", []), int(threads)])}
    return {"attempts": attempts}


def _restore_point(checkpoint: tuple[int, bytes] | None) -> tuple[int, dict[str, Any]]:
    """The iteration a job resumes from and its progress fields at that point."""
    if checkpoint is None:
        return 0, {"iteration": 0, "best_cost": None, "best_params": None, "nfev": 0, "elapsed": None, "nraced": 0}
    state = pickle.loads(checkpoint[1])
    found = math.isfinite(state["best_cost"])
    return int(state["iteration"]), {
        "iteration": int(state["iteration"]), "best_cost": state["best_cost"] if found else None,
        "best_params": dict_from_vector(state["best_x"]) if found else None,
        "nfev": int(state["nfev"]), "elapsed": float(state["elapsed"]), "nraced": int(state.get("nraced", 0)),
    }
