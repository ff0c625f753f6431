"""Run tasks on local worker processes or on a Dask cluster, with events and cancel.

The one place that knows how to run work elsewhere; the campaign uses it, and so does the
service's Dask executor. A task is a module-level (picklable) function

    fn(payload, report, control) -> result

- ``report(event: dict)`` sends a picklable event back to the submitter, where the
  ``on_event`` given to ``submit`` is called with it, in order, from a background thread;
- ``control()`` returns None, or ``"cancel"`` once ``TaskHandle.cancel()`` was called
  (the task checks it between iterations and returns early).

Every event a task reported is delivered before its ``TaskHandle.result()`` returns (or
raises the task's exception). A task whose worker dies raises a clear error from
``result()`` instead of hanging: ``concurrent.futures.process.BrokenProcessPool`` locally,
``WorkerDiedError`` (or distributed's ``KilledWorker``) on Dask. A task cancelled before it
started raises ``concurrent.futures.CancelledError`` (locally) or distributed's
``CancelledError``.

    with make_task_pool(scheduler=None, max_workers=2) as ex:      # or "tcp://host:8786"
        handle = ex.submit(probe_task, {"events": 3}, on_event=print)
        handle.result()

Workers cap numba's threads at max(1, cores // workers) so that several processes on one
machine do not oversubscribe its cores. On a cluster every worker must have heli_core
installed (the functions are pickled by reference).
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import logging
import multiprocessing as mp
import os
import pickle
import queue as queue_module
import threading
import time
import traceback
import uuid
from abc import ABC, abstractmethod
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from typing import Any

log = logging.getLogger(__name__)

Report = Callable[[dict], None]
Control = Callable[[], str | None]
TaskFn = Callable[[Any, Report, Control], Any]
EventCallback = Callable[[dict], None]

CANCEL = "cancel"
_END = "end"
_EVENT = "event"
_DRAIN_SECONDS = 30.0  # after a task returned, wait at most this for its last events
_DASK_POLL_SECONDS = 0.05
_DASK_IDLE_POLL_SECONDS = 0.25  # how often an executor with no task looks for work to pump


class WorkerDiedError(RuntimeError):
    """The worker running a task died (killed, out of memory, machine lost) mid-task."""


class TaskError(RuntimeError):
    """A task raised an exception that cannot travel back to the submitter as itself (it does
    not survive pickling); carries its type name, message and the worker's traceback."""

    def __init__(self, type_name: str, message: str, traceback_text: str = "") -> None:
        super().__init__(type_name, message, traceback_text)
        self.type_name, self.message, self.traceback_text = type_name, message, traceback_text

    def __str__(self) -> str:
        return f"{self.type_name}: {self.message}"


def _call(fn: TaskFn, payload: Any, report: Report, control: Control) -> Any:
    """fn(payload, report, control); an exception that would not unpickle is wrapped in TaskError
    (a broken unpickle would otherwise break the local pool, or lose the error)."""
    try:
        return fn(payload, report, control)
    except Exception as exc:
        try:
            pickle.loads(pickle.dumps(exc))
        except Exception:
            raise TaskError(type(exc).__name__, str(exc), traceback.format_exc()) from None
        raise


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def core_share(cores: int, busy_workers: int) -> int:
    """Threads one busy worker may use: the cores shared out among the busy workers (a lone
    job gets them all, several never oversubscribe), at least one."""
    return max(1, int(cores) // max(1, int(busy_workers)))


def cap_numba_threads(threads: int) -> None:
    """Limit numba's parallel regions in this thread (and process) to `threads`."""
    try:
        import numba
    except ImportError:
        return
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))


class _ProbeError(Exception):
    """An exception whose pickle does not load (two required arguments, one in args)."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


def probe_task(payload: dict, report: Report, control: Control) -> dict:
    """A small task for tests and benchmarks: report `events` events `sleep` seconds apart,
    stop early on cancel; returns {"events_sent", "cancelled", "pid", "numba_threads"}."""
    sent, cancelled = 0, False
    for i in range(int(payload.get("events", 1))):
        if control() == CANCEL:
            cancelled = True
            break
        report({"i": i, "pid": os.getpid()})
        sent += 1
        time.sleep(float(payload.get("sleep", 0.0)))
    if payload.get("fail"):
        raise RuntimeError(str(payload["fail"]))
    if payload.get("fail_unpicklable"):
        raise _ProbeError(1, str(payload["fail_unpicklable"]))
    threads = None
    try:
        import numba
        threads = int(numba.get_num_threads())
    except ImportError:
        pass
    return {"events_sent": sent, "cancelled": cancelled, "pid": os.getpid(), "numba_threads": threads,
            "value": payload.get("value")}


class TaskHandle:
    """One submitted task: cancel it, ask whether it finished, wait for its result."""

    def __init__(self, task_id: str, future: Any, on_event: EventCallback | None,
                 request_cancel: Callable[[], None]) -> None:
        self.task_id = task_id
        self._future = future
        self._on_event = on_event
        self._request_cancel = request_cancel
        self._drained = threading.Event()

    def cancel(self) -> None:
        """Ask the task to stop: a queued task never starts, a running one sees "cancel"."""
        self._request_cancel()

    def done(self) -> bool:
        return self._future.done()

    def result(self, timeout: float | None = None) -> Any:
        """The task's return value (its last events delivered first), or its exception."""
        deadline = None if timeout is None else time.monotonic() + timeout
        value = self._future.result(timeout=timeout)
        wait = _DRAIN_SECONDS if deadline is None else max(0.0, deadline - time.monotonic())
        if not self._drained.wait(wait):
            log.warning("task %s: its last events did not arrive within %.1f s", self.task_id, wait)
        if not isinstance(self._future, cf.Future):
            # let go of a cluster future: its data is freed, and a later loss of the worker
            # that held it cannot make the scheduler recompute a finished task
            kept: cf.Future = cf.Future()
            kept.set_result(value)
            self._future = kept
        return value

    def _deliver(self, event: dict) -> None:
        if self._on_event is None:
            return
        try:
            self._on_event(event)
        except Exception:  # a broken callback must not stop other tasks' events
            log.exception("task %s: on_event raised", self.task_id)


class TaskPool(ABC):
    """Runs tasks somewhere; events come back to the submitter through a pumping thread."""

    def __init__(self) -> None:
        self._handles: dict[str, TaskHandle] = {}
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._pump: threading.Thread | None = None

    @abstractmethod
    def submit(self, fn: TaskFn, payload: Any, on_event: EventCallback | None = None) -> TaskHandle:
        """Queue `fn(payload, report, control)`; it runs when a worker is free."""

    @abstractmethod
    def close(self) -> None:
        """Cancel what has not finished and release the workers."""

    def __enter__(self) -> "TaskPool":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # events: (task_id, kind, event) tuples from the workers
    def _start_pump(self, get_batch: Callable[[], list]) -> None:
        def pump() -> None:
            while not self._closed.is_set():
                try:
                    batch = get_batch()
                except Exception:
                    if self._closed.is_set():
                        return
                    log.exception("event pump")
                    time.sleep(0.5)
                    continue
                for task_id, kind, event in batch:
                    with self._lock:
                        handle = self._handles.get(task_id)
                    if handle is None:
                        continue
                    if kind == _END:
                        handle._drained.set()
                        with self._lock:
                            self._handles.pop(task_id, None)
                    else:
                        handle._deliver(event)

        self._pump = threading.Thread(target=pump, name=f"{type(self).__name__}-events", daemon=True)
        self._pump.start()

    def _register(self, handle: TaskHandle) -> TaskHandle:
        with self._lock:
            self._handles[handle.task_id] = handle
        return handle


# --------------------------------------------------------------------------- local processes


_worker_state: dict[str, Any] = {}


def _init_local_worker(numba_threads: int, events: Any, cancels: Any) -> None:
    _worker_state.update(events=events, cancels=cancels)
    cap_numba_threads(numba_threads)


def _local_run(fn: TaskFn, payload: Any, task_id: str) -> Any:
    events, cancels = _worker_state["events"], _worker_state["cancels"]

    def report(event: dict) -> None:
        events.put((task_id, _EVENT, event))

    def control() -> str | None:
        return CANCEL if cancels.get(task_id) else None

    try:
        return _call(fn, payload, report, control)
    finally:
        events.put((task_id, _END, None))


class LocalTaskPool(TaskPool):
    """A pool of spawn-context worker processes on this machine.

    Events go through a multiprocessing manager's queue pumped by a thread; cancel flags
    live in the manager's dict. A worker that dies breaks the pool: its tasks (and those
    queued with it) raise BrokenProcessPool, and the next submit starts a fresh pool."""

    def __init__(self, max_workers: int | None = None) -> None:
        super().__init__()
        if max_workers is not None and (isinstance(max_workers, bool) or int(max_workers) < 1):
            raise ValueError(f"workers: must be at least 1, got {max_workers!r}")
        self.max_workers = int(max_workers or available_cores())
        self.numba_threads = max(1, available_cores() // self.max_workers)
        self._ctx = mp.get_context("spawn")
        self._manager = self._ctx.Manager()
        self._events = self._manager.Queue()
        self._cancels = self._manager.dict()
        self._pool = self._new_pool()
        self._ids = itertools.count()

        def get_batch() -> list:
            try:
                first = self._events.get(timeout=0.2)
            except queue_module.Empty:
                return []
            batch = [first]
            while True:
                try:
                    batch.append(self._events.get_nowait())
                except queue_module.Empty:
                    return batch

        self._start_pump(get_batch)

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=self.max_workers, mp_context=self._ctx,
                                      initializer=_init_local_worker,
                                      initargs=(self.numba_threads, self._events, self._cancels))

    def submit(self, fn: TaskFn, payload: Any, on_event: EventCallback | None = None) -> TaskHandle:
        if self._closed.is_set():
            raise RuntimeError("the executor is closed")
        task_id = f"t{next(self._ids)}"
        try:
            future = self._pool.submit(_local_run, fn, payload, task_id)
        except BrokenProcessPool:
            log.warning("a worker died; starting a fresh pool of %d", self.max_workers)
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
            future = self._pool.submit(_local_run, fn, payload, task_id)

        def request_cancel() -> None:
            if not future.cancel():
                try:
                    self._cancels[task_id] = True
                except (OSError, EOFError, BrokenPipeError):  # manager already gone
                    pass

        return self._register(TaskHandle(task_id, future, on_event, request_cancel))

    def close(self) -> None:
        if self._closed.is_set():
            return
        with self._lock:
            handles = list(self._handles.values())
        for handle in handles:
            handle.cancel()
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._closed.set()
        if self._pump is not None:
            self._pump.join(timeout=2.0)
        self._manager.shutdown()


# --------------------------------------------------------------------------- Dask


def _dask_run(fn: TaskFn, payload: Any, task_id: str, prefix: str, threads_by_host: dict[str, int]) -> Any:
    from distributed import Event, Queue, get_worker

    started = Event(f"{prefix}-started-{task_id}")
    if started.is_set():  # the scheduler rescheduled it: the first worker died mid-task
        raise WorkerDiedError(f"task {task_id}: the worker running it died; not rerunning it")
    started.set()
    host = get_worker().address.rsplit(":", 1)[0]
    cap_numba_threads(max(1, available_cores() // max(1, threads_by_host.get(host, 1))))
    events = Queue(f"{prefix}-events")
    cancel = Event(f"{prefix}-cancel-{task_id}")

    def report(event: dict) -> None:
        events.put((task_id, _EVENT, event))

    def control() -> str | None:
        return CANCEL if cancel.is_set() else None

    try:
        return _call(fn, payload, report, control)
    finally:
        events.put((task_id, _END, None))


class DaskTaskPool(TaskPool):
    """Tasks on a Dask cluster (``distributed``): events through a distributed.Queue, cancel
    through one distributed.Event per task. A task is never rerun after its worker died:
    ``result()`` raises WorkerDiedError (or KilledWorker) instead."""

    def __init__(self, address: "str | Any", connect_timeout: float = 10.0) -> None:
        super().__init__()
        from distributed import Client, Queue

        if isinstance(address, Client):
            self.client, self._own_client = address, False
        else:
            if not isinstance(address, str) or not address.strip():
                raise ValueError(f"scheduler: expected an address like tcp://host:8786, got {address!r}")
            try:
                self.client = Client(address, timeout=connect_timeout, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ValueError(f"scheduler: cannot connect to {address}: {exc}") from None
            self._own_client = True
        self._prefix = f"helitune-{uuid.uuid4().hex[:12]}"
        self._events = Queue(f"{self._prefix}-events", client=self.client)
        self._futures: dict[str, Any] = {}
        self._ids = itertools.count()

        def get_batch() -> list:
            # an idle executor does not ask the scheduler 20 times a second: events only come
            # from registered tasks, and they wait in the queue until read
            with self._lock:
                idle = not self._handles
            if idle:
                time.sleep(_DASK_IDLE_POLL_SECONDS)
                return []
            # non-blocking polls: a server-side blocking get logs an error when it times out
            batch = self._events.get(batch=True)
            if not batch:
                time.sleep(_DASK_POLL_SECONDS)
            return batch

        self._start_pump(get_batch)

    def _threads_by_host(self) -> dict[str, int]:
        hosts: dict[str, int] = {}
        for address, info in self.client.scheduler_info().get("workers", {}).items():
            host = address.rsplit(":", 1)[0]
            hosts[host] = hosts.get(host, 0) + int(info.get("nthreads", 1))
        return hosts

    def submit(self, fn: TaskFn, payload: Any, on_event: EventCallback | None = None) -> TaskHandle:
        from distributed import Event

        if self._closed.is_set():
            raise RuntimeError("the executor is closed")
        task_id = f"t{next(self._ids)}"
        self._futures = {k: f for k, f in self._futures.items() if not f.done()}
        future = self.client.submit(_dask_run, fn, payload, task_id, self._prefix, self._threads_by_host(),
                                    key=f"{self._prefix}-{task_id}", pure=False)
        self._futures[task_id] = future
        cancel_event = Event(f"{self._prefix}-cancel-{task_id}", client=self.client)

        def request_cancel() -> None:
            if future.status == "pending" and not self._started(task_id):
                future.cancel()
            cancel_event.set()

        return self._register(TaskHandle(task_id, future, on_event, request_cancel))

    def _started(self, task_id: str) -> bool:
        from distributed import Event

        return Event(f"{self._prefix}-started-{task_id}", client=self.client).is_set()

    def close(self) -> None:
        if self._closed.is_set():
            return
        pending = [f for f in self._futures.values() if not f.done()]
        with self._lock:
            handles = list(self._handles.values())
        for handle in handles:
            try:
                handle.cancel()
            except Exception:  # the scheduler may be gone already
                pass
        if pending:
            try:
                self.client.cancel(pending)
            except Exception:
                pass
        self._closed.set()
        if self._pump is not None:
            self._pump.join(timeout=3.0)
        if self._own_client:
            self.client.close()


def make_task_pool(scheduler: str | None = None, max_workers: int | None = None) -> TaskPool:
    """Local processes (``scheduler`` None or "local"), else a Dask cluster at `scheduler`."""
    if scheduler is None or scheduler in ("", "local"):
        return LocalTaskPool(max_workers)
    return DaskTaskPool(scheduler)


__all__ = ["TaskFn", "TaskHandle", "TaskPool", "LocalTaskPool", "DaskTaskPool", "make_task_pool",
           "WorkerDiedError", "TaskError", "probe_task", "cap_numba_threads", "core_share", "CANCEL"]
