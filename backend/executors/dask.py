"""The Dask executor: the service's jobs on a Dask cluster (HELITUNE_DASK_SCHEDULER=tcp://host:8786).

Built on heli_core.task_pools.DaskTaskPool, the one piece of code that runs tasks on Dask (the
campaign uses it too): each job is one task, ``run_job_task``, which runs
backend.executors.runner.run_job on a worker. What this module adds is the service's side of
the executor interface (backend.executors.base):

- events: the task reports every run_job event (plus ``started`` with the worker's pid and
  address) through heli_core's event channel; they reach the sink in order, exactly like the
  local executor's. Each submission is a separate run: once a run has reported its terminal
  event (or been given one here), whatever it still sends is dropped, so a resumed job never
  mixes two runs.
- queue: the Dask scheduler queues the tasks (in submission order) and places them on free
  worker threads; one job per thread.
- cancel: TaskHandle.cancel(). A job that has not started is never run (True, no event); a
  running one sees "cancel" between iterations and reports ``done`` (cancelled). One that
  ignores it for ``cancel_grace`` seconds is reported cancelled and its late events dropped
  (a Dask thread cannot be killed).
- a worker that dies: the scheduler announces the worker's removal (topic "all"); each job
  that was running there fails at once with the worker named in the error. heli_core never
  reruns such a task (its result raises WorkerDiedError), which this module reports as the
  failure if the announcement was missed. A worker that leaves gracefully (SIGTERM to
  ``dask worker``, ``docker compose --scale`` down, retire_workers) makes its jobs suspend:
  they report a checkpoint and ``suspended``, and the service resumes them on another worker,
  as the local executor does for a SIGTERMed process; one that cannot report in time is
  resumed from its last saved checkpoint.
- stop: the running jobs are asked to suspend (one distributed.Event for the whole executor,
  polled by the tasks with the cancel), queued ones are dropped (they stay queued in
  the database), and jobs that did not suspend within the timeout are reported suspended (the
  next start resumes them from their last checkpoint).
- cost: a task asks for cancel and stop at most every CONTROL_POLL_SECONDS (not every
  iteration: each question is a round trip to the scheduler), and reports each event as it
  happens (heli_core's channel).
- status: one entry per worker thread of the cluster (pid, address, the job it runs).
"""

from __future__ import annotations

import logging
import os
import queue as queue_module
import threading
import time
import uuid
from dataclasses import dataclass
from functools import partial
from typing import Any

from heli_core.task_pools import CANCEL, DaskTaskPool, TaskHandle, WorkerDiedError

from .base import TERMINAL_EVENTS, Event, EventSink, JobExecutor, JobSpec
from .runner import run_job

log = logging.getLogger("helitune.executor.dask")

CONTROL_POLL_SECONDS = 0.2  # how often a task asks whether it is cancelled or the service stops
MONITOR_SECONDS = 0.05
WORKERS_REFRESH_SECONDS = 5.0  # besides every join and departure the scheduler announces
LEAVE_GRACE_SECONDS = 15.0  # a gracefully leaving worker's job: time to report its suspension
RESULT_DRAIN_SECONDS = 5.0  # a finished task's last events: at most this wait (normally ~0.1 s)


# --------------------------------------------------------------------------- worker side


def run_job_task(payload: dict[str, Any], report, control) -> str:
    """One job on a Dask worker: heli_core's task function around run_job.

    `payload`: {"spec": JobSpec, "suspend": name of the executor's distributed.Event}.
    Reports {"kind", "payload"} events; returns the kind of the last one ("dropped" if the job
    was cancelled before it started)."""
    from distributed import Event as DaskEvent
    from distributed import get_worker
    from distributed.core import Status

    if control() == CANCEL:
        return "dropped"
    worker = get_worker()
    suspend = DaskEvent(payload["suspend"])
    leaving = (Status.closing, Status.closing_gracefully, Status.closed)
    state: dict[str, Any] = {"next_poll": 0.0, "command": None}

    def job_control() -> str | None:
        """Between iterations: the worker's own state at once, the service's (cancel, stop;
        one round trip to the scheduler each) at most every CONTROL_POLL_SECONDS."""
        if worker.status in leaving:
            return "suspend"  # the worker is shutting down: hand the job back
        now = time.monotonic()
        if state["command"] is None and now >= state["next_poll"]:
            state["next_poll"] = now + CONTROL_POLL_SECONDS
            state["command"] = control() or ("suspend" if suspend.is_set() else None)
        return state["command"]

    def job_report(kind: str, event: dict[str, Any]) -> None:
        report({"kind": kind, "payload": event})

    job_report("started", {"pid": os.getpid(), "worker": worker.address})
    return run_job(payload["spec"], job_report, job_control)


# --------------------------------------------------------------------------- service side


@dataclass(eq=False)
class _Run:
    """One submission of a job (a resumed job is a new run)."""

    spec: JobSpec
    handle: TaskHandle | None = None
    started: bool = False
    worker: str | None = None
    pid: int | None = None
    over: bool = False  # its terminal event went to the sink: drop what it sends later
    cancel_sent: float | None = None
    leaving_since: float | None = None  # its worker is leaving gracefully

    @property
    def job_id(self) -> int:
        return self.spec.job_id


class DaskJobExecutor(JobExecutor):
    """The backend's JobExecutor on a Dask cluster; `scheduler` is an address or a distributed.Client."""

    def __init__(self, scheduler: Any, cancel_grace: float = 30.0, connect_timeout: float = 10.0,
                 leave_grace: float = LEAVE_GRACE_SECONDS) -> None:
        self.scheduler = scheduler
        self.cancel_grace = cancel_grace
        self.connect_timeout = connect_timeout
        self.leave_grace = leave_grace
        self.tasks: DaskTaskPool | None = None
        self._sink: EventSink = lambda events: None
        self._lock = threading.RLock()
        self._runs: dict[int, _Run] = {}  # job id -> its current run
        self._workers: dict[str, dict[str, Any]] = {}  # address -> {"pid", "nthreads", "ready"}
        self._pids: dict[str, Any] = {}  # address -> pid
        self._departed: dict[str, bool] = {}  # address -> left gracefully
        self._closing: dict[str, str] = {}  # address -> the reason it announced for closing
        self._subscribed: set[str] = set()  # workers whose own topic we follow
        self._cluster_events: queue_module.SimpleQueue = queue_module.SimpleQueue()
        self._stopping = False
        self._closed = threading.Event()
        self._thread: threading.Thread | None = None
        self._suspend_name = f"helitune-jobs-{uuid.uuid4().hex[:12]}-suspend"
        self._suspend = None
        self._workers_refreshed = 0.0

    # -- interface ----------------------------------------------------------------------

    def start(self, sink: EventSink) -> None:
        from distributed import Event as DaskEvent

        self._sink = sink
        if isinstance(self.scheduler, str):
            self.tasks = DaskTaskPool(self.scheduler, connect_timeout=self.connect_timeout)
        else:
            self.tasks = DaskTaskPool(self.scheduler)
        client = self.tasks.client
        self._suspend = DaskEvent(self._suspend_name, client=client)
        client.subscribe_topic("all", self._on_cluster_event)
        self._refresh_workers()
        log.info("jobs run on the Dask cluster at %s (%d workers)", client.scheduler.address, len(self._workers))
        self._thread = threading.Thread(target=self._monitor, name="helitune-dask-executor", daemon=True)
        self._thread.start()

    def submit(self, spec: JobSpec) -> None:
        run = _Run(spec)
        with self._lock:
            if self._stopping or self.tasks is None:
                raise RuntimeError("the executor is stopping")
            previous = self._runs.get(spec.job_id)
            if previous is not None:
                previous.over = True  # a job resubmitted (resumed): its old run has nothing more to say
            self._runs[spec.job_id] = run
        try:
            run.handle = self.tasks.submit(run_job_task, {"spec": spec, "suspend": self._suspend_name},
                                           on_event=partial(self._on_task_event, run))
        except Exception as exc:
            with self._lock:
                self._retire(run)
            raise RuntimeError(f"the Dask cluster did not take job {spec.job_id}: {exc}") from exc

    def cancel(self, job_id: int) -> bool:
        with self._lock:
            run = self._runs.get(job_id)
            if run is None or run.over or run.cancel_sent is not None:
                return False
            run.cancel_sent = time.monotonic()
            queued = not run.started
            if queued:  # it will not run: drop whatever a racing start reports
                self._retire(run)
        self._cancel_handle(run)
        return queued

    def stop(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        with self._lock:
            self._stopping = True
            runs = list(self._runs.values())
            for run in runs:
                if not run.started:
                    self._retire(run)  # stays queued in the database: the next start submits it
        for run in runs:
            if not run.started:
                self._cancel_handle(run)
        try:
            if self._suspend is not None:
                self._suspend.set()
        except Exception:
            log.exception("could not ask the Dask tasks to suspend")
        while time.monotonic() < deadline and self._running_runs():
            time.sleep(0.02)
        with self._lock:
            for run in self._running_runs():  # resumed from its last checkpoint on the next start
                log.warning("job %d did not suspend within %.0f s", run.job_id, timeout)
                self._emit(run, "suspended", {})
        self._closed.set()
        if self._thread is not None:
            self._thread.join(5)
        if self.tasks is not None:
            try:
                self.tasks.client.unsubscribe_topic("all")
            except Exception:
                pass
            try:
                if self._suspend is not None:
                    self._suspend.clear()
            except Exception:
                pass
            self.tasks.close()

    def status(self) -> list[dict[str, Any]]:
        with self._lock:
            jobs: dict[str, list[int]] = {}
            for run in self._runs.values():
                if run.started and not run.over:
                    jobs.setdefault(run.worker, []).append(run.job_id)
            entries = []
            for address, info in sorted(self._workers.items()):
                running = jobs.get(address, [])
                for slot in range(max(1, info["nthreads"])):
                    entries.append({"pid": info["pid"], "ready": info["ready"],
                                    "job_id": running[slot] if slot < len(running) else None,
                                    "address": address})
            return entries

    # -- events -------------------------------------------------------------------------

    def _on_task_event(self, run: _Run, event: dict[str, Any]) -> None:
        """heli_core's pump thread: one event of one run."""
        kind, payload = event["kind"], event["payload"]
        with self._lock:
            if run.over:
                return
            if kind == "started":
                run.started, run.worker, run.pid = True, payload["worker"], payload["pid"]
                payload = {"pid": payload["pid"], "worker": payload["worker"]}
                self._emit(run, kind, payload)
                # its worker left, or began to, before this start got here
                if run.worker in self._departed:
                    lost = self._worker_left(run, self._departed[run.worker])
                else:
                    lost = run.worker in self._closing and self._worker_left(run, expected=True)
            else:
                self._emit(run, kind, payload)
                return
        if lost:
            self._cancel_handle(run)

    def _emit(self, run: _Run, kind: str, payload: dict[str, Any]) -> None:
        """Hand one event to the sink (under the lock: one order for every thread)."""
        if kind in TERMINAL_EVENTS:
            self._retire(run)
        try:
            self._sink([Event(kind, run.job_id, payload)])
        except Exception:
            log.exception("event sink failed on a %s event of job %d", kind, run.job_id)

    def _retire(self, run: _Run) -> None:
        run.over = True
        if self._runs.get(run.job_id) is run:
            del self._runs[run.job_id]

    def _on_cluster_event(self, event: tuple[float, Any]) -> None:
        """The client's event loop: a scheduler event on topic "all"; handled by the monitor."""
        _, message = event
        if isinstance(message, dict) and message.get("action") in ("remove-worker", "add-worker"):
            self._cluster_events.put(message)

    def _on_worker_topic(self, address: str, event: tuple[float, Any]) -> None:
        """The client's event loop: an event on a worker's own topic. A worker that closes in
        order (SIGTERM to `dask worker`, a nanny restart, the scheduler closing it) says so
        first; one that is killed or crashes does not."""
        _, message = event
        if isinstance(message, dict) and message.get("action") == "closing-worker":
            self._cluster_events.put({"action": "closing-worker", "worker": address,
                                      "reason": message.get("reason")})

    def _worker_left(self, run: _Run, expected: bool) -> bool:
        """Under the lock; True if the run's task is to be cancelled (outside the lock)."""
        if expected:
            if run.leaving_since is None:
                run.leaving_since = time.monotonic()
            return False
        pid = f" (pid {run.pid})" if run.pid is not None else ""
        self._emit(run, "lost", {"error": f"Dask worker {run.worker}{pid} died while running the job"})
        return True

    # -- monitor ------------------------------------------------------------------------

    def _monitor(self) -> None:
        while not self._closed.wait(MONITOR_SECONDS):
            try:
                self._monitor_once()
            except Exception:
                log.exception("Dask executor monitor")

    def _monitor_once(self) -> None:
        changed = False
        while True:
            try:
                message = self._cluster_events.get_nowait()
            except queue_module.Empty:
                break
            changed = True
            if message["action"] == "closing-worker":
                log.info("Dask worker %s is closing (%s)", message["worker"], message["reason"])
                with self._lock:
                    self._closing[message["worker"]] = message["reason"]
                    for run in self._runs.values():
                        if run.started and run.worker == message["worker"]:
                            self._worker_left(run, expected=True)
            elif message["action"] == "remove-worker":
                address = message["worker"]
                expected = bool(message.get("expected")) or address in self._closing
                log.log(logging.INFO if expected else logging.WARNING, "Dask worker %s left the cluster (%s)",
                        address, "gracefully" if expected else "lost")
                with self._lock:
                    self._departed[address] = expected
                    self._workers.pop(address, None)
                    lost = [r for r in list(self._runs.values()) if r.started and r.worker == address
                            and self._worker_left(r, expected)]
                for run in lost:
                    self._cancel_handle(run)
                if address in self._subscribed:
                    self._subscribed.discard(address)
                    try:
                        self.tasks.client.unsubscribe_topic(address)
                    except Exception:
                        pass
        if changed or time.monotonic() - self._workers_refreshed >= WORKERS_REFRESH_SECONDS:
            self._refresh_workers()
        now = time.monotonic()
        with self._lock:
            runs = list(self._runs.values())
        for run in runs:
            if run.over:
                continue
            if run.handle is not None and run.handle.done():
                self._finished(run)
            elif run.leaving_since is not None and now - run.leaving_since > self.leave_grace:
                with self._lock:
                    if not run.over:
                        log.warning("job %d: its worker %s left without handing it back; resuming it from "
                                    "its last checkpoint", run.job_id, run.worker)
                        self._emit(run, "suspended", {})
                self._cancel_handle(run)
            elif run.cancel_sent is not None and now - run.cancel_sent > self.cancel_grace:
                with self._lock:
                    if not run.over:
                        self._emit(run, "done", {
                            "status": "cancelled",
                            "message": f"the Dask task did not stop within {self.cancel_grace:g} s of the cancel; "
                                       f"its result is discarded"})

    def _finished(self, run: _Run) -> None:
        """The run's task ended: its events are all delivered; report what they did not."""
        kind = "failed"
        try:
            outcome = run.handle.result(timeout=RESULT_DRAIN_SECONDS)
            error = None if outcome in TERMINAL_EVENTS or outcome == "dropped" else \
                f"the Dask task ended without a result ({outcome!r})"
        except WorkerDiedError:
            kind, error = "lost", f"the Dask worker running the job died{f' ({run.worker})' if run.worker else ''}"
        except Exception as exc:  # KilledWorker, CancelledError, a lost scheduler, ...
            kind = "lost" if type(exc).__name__ == "KilledWorker" else "failed"
            error = f"the Dask task failed: {type(exc).__name__}: {exc}"
        with self._lock:
            if run.over:
                return
            if error is None and run.cancel_sent is not None:
                self._retire(run)  # cancelled before it started: nothing to report
                return
            if run.leaving_since is not None:  # its worker closed under it: resume elsewhere
                self._emit(run, "suspended", {})
                return
            self._emit(run, kind, {"error": error or "the Dask task ended without reporting its end"})

    def _refresh_workers(self) -> None:
        client = self.tasks.client
        try:
            info = client.scheduler_info(n_workers=-1)["workers"]
            unknown = [address for address in info if address not in self._pids]
            if unknown:  # the scheduler does not know pids: ask each new worker once
                self._pids.update(client.run(os.getpid, workers=unknown, on_error="return"))
        except Exception as exc:
            log.warning("could not read the Dask cluster's workers: %s", exc)
            return
        workers = {address: {"pid": self._pids.get(address) if isinstance(self._pids.get(address), int) else None,
                             "nthreads": int(w.get("nthreads", 1)), "ready": w.get("status") == "running"}
                   for address, w in info.items()}
        with self._lock:
            self._workers = workers
            self._workers_refreshed = time.monotonic()
            for address in [a for a in self._pids if a not in info]:
                del self._pids[address]
        for address in info:
            if address not in self._subscribed and address not in self._departed:
                self._subscribed.add(address)
                client.subscribe_topic(address, partial(self._on_worker_topic, address))

    # -- helpers ------------------------------------------------------------------------

    def _running_runs(self) -> list[_Run]:
        with self._lock:
            return [run for run in self._runs.values() if run.started and not run.over]

    def _cancel_handle(self, run: _Run) -> None:
        if run.handle is None:
            return
        try:
            run.handle.cancel()
        except Exception as exc:  # the scheduler may be gone
            log.warning("could not cancel the Dask task of job %d: %s", run.job_id, exc)
