"""The executor interface: the service hands it JobSpecs and receives Events back.

Events (kind, job_id, payload) an executor reports, in order for one job:

- ``started``    {"pid": worker pid}: a worker took the job
- ``iteration``  {"iteration", "best_cost", "mean_cost", "nfev", "elapsed", "t", "best_x", "raced" (this
                  iteration's evaluations that came back as lower bounds), "mean_is_bound" (mean_cost
                  counts one), "nraced" (the run's so far), "evaluations" {"params", "costs", "raced"}}
- ``checkpoint`` {"iteration", "state": pickled Solver.state_dict()}
- then exactly one of
  ``done``       {"status": "completed" | "cancelled", "best_cost", "best_x", "nfev", "nit",
                  "elapsed", "message", "nraced"} (the result keys are absent if no iteration ran),
  ``failed``     {"error": reason} (the job itself failed: retrying would fail again),
  ``lost``       {"error": reason} (its worker died: SIGKILL, OOM, a lost Dask worker; the service
                  requeues it from its last checkpoint up to HELITUNE_MAX_ATTEMPTS times),
  ``unresumable`` {"error": reason} (its checkpoint could not be restored),
  ``suspended``  {} (the executor is stopping; the last checkpoint is the one to resume from).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

TERMINAL_EVENTS = frozenset({"done", "failed", "unresumable", "suspended", "lost"})


@dataclass(frozen=True)
class JobSpec:
    """Everything a worker needs to run (or resume) one job; picklable."""

    job_id: int
    request: dict[str, Any]  # the stored spec (heli_core.spec.OptimizationSpec.to_dict; normalize_job)
    checkpoint: bytes | None = None
    checkpoint_seconds: float = 5.0


class Event(NamedTuple):
    kind: str
    job_id: int
    payload: dict[str, Any]


EventSink = Callable[[list[Event]], None]


class JobExecutor(ABC):
    """Runs jobs somewhere and reports their events to one sink, from any thread."""

    @abstractmethod
    def start(self, sink: EventSink) -> None:
        """Bring the workers up; events go to `sink` from now on."""

    @abstractmethod
    def submit(self, spec: JobSpec) -> None:
        """Queue a job; it runs when a worker is free, in submission order."""

    @abstractmethod
    def cancel(self, job_id: int) -> bool:
        """True if the job was still queued (it will never run, no event follows); otherwise a
        running job is asked to stop after its current iteration (a ``done`` event follows)."""

    @abstractmethod
    def stop(self, timeout: float) -> None:
        """Suspend running jobs (each reports a checkpoint and ``suspended`` within `timeout`),
        drop the queue and shut the workers down."""

    @abstractmethod
    def status(self) -> list[dict[str, Any]]:
        """One entry per worker: {"pid", "ready", "job_id"}."""
