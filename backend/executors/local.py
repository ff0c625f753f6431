"""The local executor: a pool of spawn-context worker processes on this machine.

Each worker owns one duplex pipe to the service (not one queue shared by all: a worker killed
in the middle of a write can only break its own pipe). Jobs beyond the pool's size wait in
the executor's queue, in submission order. One monitor thread in the service waits on every
pipe and every process sentinel at once: it forwards the workers' events to the sink, hands
queued jobs to idle workers, and when a worker dies it reports that worker's job as lost (the
service requeues it from its last checkpoint) and starts a replacement.

Workers run at a lower priority (nice), so the service itself stays responsive while every
worker is busy. The cores are shared among the busy workers, not the started ones: before each
iteration a worker sets numba's threads to heli_core.task_pools.core_share(cores, busy), the busy
count kept in a shared value by the monitor, so a lone job's population is evaluated on every
core and two jobs on two cores get one each (a job already in an iteration keeps its threads to
the end of it). Each iteration event says how many threads it ran with ("threads"). A worker
whose service is gone (its pipe closed, its parent changed) exits quietly, at once or after its
current iteration.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any

from heli_core.task_pools import available_cores, core_share

from .base import TERMINAL_EVENTS, Event, EventSink, JobExecutor, JobSpec
from .runner import run_job

log = logging.getLogger("helitune.executor")
MAX_BOOT_FAILURES = 5  # workers dying before they are ready, in a row, before we give up


def describe_exit(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"worker process exited with code {code} ({signal.Signals(-code).name})"
        except ValueError:
            pass
    return f"worker process exited with code {code}"


# --------------------------------------------------------------------------- worker side


def _warm_up() -> None:
    """Load the numba kernels (from numba's cache) before the first job needs them."""
    import numpy as np

    from heli_core.kernel import MIN_BLOCK_ROWS
    from heli_core.options import ModelOptions
    from heli_core.simulate import batch_cost

    # MIN_BLOCK_ROWS rows: the lanes (a population's path) and the row-by-row path both load
    batch_cost(np.ones((MIN_BLOCK_ROWS, 25)), options=ModelOptions(t_final=0.1, dt=0.01))
    batch_cost(np.ones((2, 25)), options=ModelOptions(t_final=0.1, dt=0.01))


class _Terminate:
    """SIGTERM: an idle worker exits at once, a busy one suspends its job first (the service
    hands the job to another worker, or resumes it on its next start)."""

    requested = False
    busy = False

    @classmethod
    def handle(cls, signum: int, frame: Any) -> None:
        cls.requested = True
        if not cls.busy:
            raise SystemExit(0)


def _control(conn: Connection, job_id: int, parent: int):
    command: list[str] = []

    def control() -> str | None:
        if os.getppid() != parent:
            raise SystemExit(0)  # the service is gone: nobody to report to
        try:
            while conn.poll():
                kind, target = conn.recv()
                if target == job_id and kind in ("cancel", "suspend"):
                    command.append(kind)
        except (EOFError, OSError):
            raise SystemExit(0) from None
        if _Terminate.requested:
            command.append("suspend")
        return "cancel" if "cancel" in command else (command[0] if command else None)

    return control


def _send_or_exit(conn: Connection, message: tuple) -> None:
    """Report to the service; if it is gone (its end of the pipe closed), exit quietly."""
    try:
        conn.send(message)
    except (BrokenPipeError, ConnectionError, EOFError, OSError):
        os._exit(0)  # an orphan: nobody to report to, nothing to clean up (the service owns the database)


def _sharing_cores(control: Callable[[], str | None], busy: Any, cores: int) -> Callable[[], str | None]:
    """``control`` that first sets numba's threads to this worker's share of the cores."""
    import numba

    def control_and_share() -> str | None:
        numba.set_num_threads(max(1, min(core_share(cores, busy.value), numba.config.NUMBA_NUM_THREADS)))
        return control()

    return control_and_share


def worker_main(conn: Connection, numba_threads: int, nice: int, busy: Any = None, cores: int = 1) -> None:
    """A worker process: warm up, say ready, then run one job at a time until told to exit.

    ``busy`` (a shared int the service updates) counts the workers with a job; each iteration
    runs on core_share(cores, busy) numba threads. Without it, always ``numba_threads``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl+C stops the service, which suspends us
    signal.signal(signal.SIGTERM, _Terminate.handle)
    if nice:
        os.nice(nice)
    import numba

    numba.set_num_threads(max(1, min(numba_threads, numba.config.NUMBA_NUM_THREADS)))
    _warm_up()
    parent = os.getppid()
    _send_or_exit(conn, ("ready", 0, {"pid": os.getpid()}))
    while not _Terminate.requested:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            break
        if message[0] == "exit":
            break
        if message[0] == "run":  # anything else is a late cancel for a job already over
            spec: JobSpec = message[1]
            _Terminate.busy = True

            def report(kind: str, payload: dict[str, Any]) -> None:
                if kind == "suspended" and _Terminate.requested:
                    payload = payload | {"retiring": True}  # give this worker no more jobs
                elif kind == "iteration":
                    payload = payload | {"threads": numba.get_num_threads()}
                _send_or_exit(conn, (kind, spec.job_id, payload))

            control = _control(conn, spec.job_id, parent)
            run_job(spec, report, control if busy is None else _sharing_cores(control, busy, cores))
            _Terminate.busy = False
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)  # everything is reported; skip the interpreter's (and numba's) slow teardown


# --------------------------------------------------------------------------- service side


@dataclass
class _Worker:
    process: BaseProcess
    conn: Connection
    ready: bool = False
    job_id: int | None = None
    cancel_sent: float | None = None  # monotonic time of the cancel
    killed_for_cancel: bool = False


class LocalJobExecutor(JobExecutor):
    def __init__(self, workers: int, numba_threads: int = 1, nice: int = 0, cancel_grace: float = 30.0,
                 cores: int | None = None) -> None:
        """``numba_threads``: each worker's threads while it warms up; ``cores``: what the busy
        workers share (default: this machine's)."""
        self.n_workers = workers
        self.numba_threads = numba_threads
        self.cores = int(cores or available_cores())
        self.nice = nice
        self.cancel_grace = cancel_grace
        self._ctx = mp.get_context("spawn")
        self._lock = threading.RLock()
        self._workers: list[_Worker] = []
        self._pending: deque[JobSpec] = deque()
        self._stopping = False
        self._closed = False
        self._boot_failures = 0
        self._sink: EventSink = lambda events: None
        self._thread: threading.Thread | None = None
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._busy_workers = self._ctx.RawValue("i", 0)  # written by the monitor, read by the workers

    # -- interface ----------------------------------------------------------------------

    def start(self, sink: EventSink) -> None:
        self._sink = sink
        with self._lock:
            self._workers = [self._spawn() for _ in range(self.n_workers)]
        self._thread = threading.Thread(target=self._monitor, name="helitune-executor", daemon=True)
        self._thread.start()

    def submit(self, spec: JobSpec) -> None:
        with self._lock:
            if self._stopping:
                raise RuntimeError("the executor is stopping")
            self._pending.append(spec)
        self._wake()

    def cancel(self, job_id: int) -> bool:
        with self._lock:
            for spec in self._pending:
                if spec.job_id == job_id:
                    self._pending.remove(spec)
                    return True
            for worker in self._workers:
                if worker.job_id == job_id and worker.cancel_sent is None:
                    self._send(worker, ("cancel", job_id))
                    worker.cancel_sent = time.monotonic()
        return False

    def stop(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        with self._lock:
            self._stopping = True
            self._pending.clear()
            for worker in self._workers:
                if worker.job_id is not None:
                    self._send(worker, ("suspend", worker.job_id))
        while time.monotonic() < deadline and self._busy():
            time.sleep(0.02)
        with self._lock:
            for worker in self._workers:
                self._send(worker, ("exit",))
            processes = [worker.process for worker in self._workers]
        for process in processes:
            process.join(max(0.1, deadline - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join(5)
        self._wake()
        while time.monotonic() < deadline + 5 and self._workers_left():
            time.sleep(0.02)  # the monitor buries them, forwarding what they sent last
        with self._lock:
            self._closed = True
        self._wake()
        if self._thread is not None:
            self._thread.join(5)

    def status(self) -> list[dict[str, Any]]:
        with self._lock:
            return [{"pid": w.process.pid, "ready": w.ready, "job_id": w.job_id} for w in self._workers]

    # -- internals ----------------------------------------------------------------------

    def _publish_busy(self, extra: int = 0) -> None:
        """The workers with a job (plus ``extra`` about to get one), for core_share in the workers."""
        self._busy_workers.value = sum(w.job_id is not None for w in self._workers) + extra

    def _spawn(self) -> _Worker:
        parent, child = self._ctx.Pipe()
        process = self._ctx.Process(target=worker_main,
                                    args=(child, self.numba_threads, self.nice, self._busy_workers, self.cores),
                                    name="helitune-worker", daemon=True)
        process.start()
        child.close()
        return _Worker(process, parent)

    def _wake(self) -> None:
        try:
            self._wake_w.send_bytes(b"!")
        except OSError:
            pass

    def _send(self, worker: _Worker, message: tuple) -> bool:
        try:
            worker.conn.send(message)
            return True
        except OSError:  # it died; the monitor will bury it
            return False

    def _busy(self) -> bool:
        with self._lock:
            return any(w.job_id is not None and w.process.is_alive() for w in self._workers)

    def _workers_left(self) -> bool:
        with self._lock:
            return bool(self._workers)

    def _monitor(self) -> None:
        while True:
            with self._lock:
                if self._closed:
                    return
                by_conn = {w.conn: w for w in self._workers}
                sentinels = [w.process.sentinel for w in self._workers]
            ready = wait([self._wake_r, *by_conn, *sentinels], timeout=0.25)
            events: list[Event] = []
            with self._lock:
                if self._wake_r in ready:
                    while self._wake_r.poll():
                        self._wake_r.recv_bytes()
                for obj in ready:
                    if obj in by_conn:
                        self._drain(by_conn[obj], events)
                for worker in list(self._workers):
                    if not worker.process.is_alive():
                        self._bury(worker, events)
                self._enforce_cancel_grace()
                self._dispatch(events)
                self._publish_busy()
            if events:
                try:
                    self._sink(events)
                except Exception:
                    log.exception("event sink failed on %d events", len(events))

    def _drain(self, worker: _Worker, events: list[Event]) -> None:
        while True:
            try:
                if not worker.conn.poll():
                    return
                kind, job_id, payload = worker.conn.recv()
            except Exception:  # EOF, or a message cut short by a killed process
                return
            if kind == "ready":
                worker.ready = True
                self._boot_failures = 0
                continue
            events.append(Event(kind, job_id, payload))
            if kind in TERMINAL_EVENTS:
                worker.job_id, worker.cancel_sent = None, None
                worker.ready = worker.ready and not payload.get("retiring", False)

    def _bury(self, worker: _Worker, events: list[Event]) -> None:
        worker.process.join(1)
        self._drain(worker, events)
        code = worker.process.exitcode
        if worker.job_id is not None:
            if self._stopping:  # killed for taking too long to suspend: resume from its last checkpoint
                events.append(Event("suspended", worker.job_id, {}))
            elif worker.killed_for_cancel:
                events.append(Event("done", worker.job_id, {
                    "status": "cancelled",
                    "message": f"worker terminated: it did not stop within {self.cancel_grace:g} s of the cancel"}))
            else:  # SIGKILL, OOM, a crash: the service retries it from its last checkpoint
                events.append(Event("lost", worker.job_id, {"error": describe_exit(code)}))
        worker.conn.close()
        self._workers.remove(worker)
        if self._stopping:
            return
        if not worker.ready:
            self._boot_failures += 1
            log.error("worker %s died while starting: %s", worker.process.pid, describe_exit(code))
        if self._boot_failures >= MAX_BOOT_FAILURES:
            log.error("workers keep dying while starting (%s); the executor gives up", describe_exit(code))
            return
        self._workers.append(self._spawn())

    def _enforce_cancel_grace(self) -> None:
        now = time.monotonic()
        for worker in self._workers:
            if worker.cancel_sent is not None and not worker.killed_for_cancel \
                    and now - worker.cancel_sent > self.cancel_grace:
                worker.killed_for_cancel = True
                worker.process.kill()

    def _dispatch(self, events: list[Event]) -> None:
        if self._stopping:
            return
        if not self._workers and self._boot_failures >= MAX_BOOT_FAILURES:
            events.extend(Event("failed", spec.job_id, {"error": "no worker process could start"})
                          for spec in self._pending)
            self._pending.clear()
        for worker in self._workers:
            if not self._pending:
                return
            if worker.ready and worker.job_id is None and worker.process.is_alive():
                spec = self._pending.popleft()
                # counted busy before it hears of the job, so its first iteration gets its share
                self._publish_busy(extra=1)
                if not self._send(worker, ("run", spec)):
                    self._pending.appendleft(spec)
                    continue
                worker.job_id, worker.killed_for_cancel = spec.job_id, False
                events.append(Event("started", spec.job_id, {"pid": worker.process.pid}))
