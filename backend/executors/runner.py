"""The work of one job, the same in every executor: build, (restore,) iterate, report, checkpoint.

``run_job(spec, report, control)`` builds the objective and the solver of the job's stored
OptimizationSpec (heli_core.spec), restores the checkpoint if the spec has
one, then runs one iteration at a time. Between iterations it asks ``control()`` whether to
go on: "cancel" ends the job as cancelled with what it found so far, "suspend" saves a
checkpoint and stops so the job can be resumed elsewhere. It never raises: every outcome is
reported (see backend.executors.base for the events).
"""

from __future__ import annotations

import pickle
import time
import traceback
from collections.abc import Callable
from typing import Any

import numpy as np

from heli_core.optimize import Solver
from heli_core.spec import OptimizationSpec

from .base import JobSpec

Report = Callable[[str, dict[str, Any]], None]
Control = Callable[[], str | None]


class EvaluationLog:
    """The objective, keeping what it evaluated since the last take(): every candidate of an
    iteration goes to the service with the iteration (GET /api/jobs/{id}/evaluations). It races
    as the objective does (``race``), so a racing solver races through it; a raced candidate's
    cost is kept with its flag (a lower bound, not its cost)."""

    def __init__(self, objective: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.objective = objective
        self.params: list[np.ndarray] = []
        self.costs: list[np.ndarray] = []
        self.raced: dict[int, np.ndarray] = {}  # batch index in params -> its raced flags (race batches only)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        costs = self.objective(X)
        self.params.append(np.array(X, dtype=np.float32))
        self.costs.append(np.asarray(costs, dtype=float))
        return costs

    def race(self, X: np.ndarray, thresholds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The objective's race(X, thresholds) -> (costs, raced), logged with the flags; an
        objective that cannot race answers exactly (nothing raced)."""
        race = getattr(self.objective, "race", None)
        if race is None:
            return self(X), np.zeros(len(X), dtype=bool)
        costs, raced = race(X, thresholds)
        self.params.append(np.array(X, dtype=np.float32))
        self.costs.append(np.asarray(costs, dtype=float))
        self.raced[len(self.params) - 1] = np.asarray(raced, dtype=bool)
        return costs, raced

    def take(self) -> dict[str, list]:
        """{"params", "costs", "raced"} of everything evaluated since the last take, in order."""
        flags = [self.raced.get(k, np.zeros(len(p), dtype=bool)) for k, p in enumerate(self.params)]
        out = {"params": np.concatenate(self.params).tolist() if self.params else [],
               "costs": np.concatenate(self.costs).tolist() if self.costs else [],
               "raced": np.concatenate(flags).tolist() if flags else []}
        self.params, self.costs, self.raced = [], [], {}
        return out


def build_solver(request: dict[str, Any], log: EvaluationLog | None = None) -> Solver:
    """The solver of the job's stored spec (heli_core.spec.OptimizationSpec) on its objective,
    through `log` when given; fields a stored spec predates take their defaults."""
    spec = OptimizationSpec.from_dict(request)
    if log is None:
        return spec.solver()
    log.objective = spec.problem()
    return spec.solver(log)


def _reason(exc: BaseException) -> str:
    return "".join(traceback.format_exception_only(exc)).strip()


def _checkpoint(solver: Solver) -> dict[str, Any]:
    return {"iteration": solver.iteration, "state": pickle.dumps(solver.state_dict(), protocol=pickle.HIGHEST_PROTOCOL)}


def _result(solver: Solver, status: str) -> dict[str, Any]:
    if not solver.history:
        return {"status": status, "message": solver.stop_message or "stopped before the first iteration"}
    result = solver.result()
    return {"status": status, "best_cost": result.fun, "best_x": result.x.tolist(), "nfev": result.nfev,
            "nit": result.nit, "elapsed": solver.elapsed, "message": result.message, "nraced": solver.nraced}


def run_job(spec: JobSpec, report: Report, control: Control = lambda: None) -> str:
    """Run `spec` to its end; return the kind of the last event reported."""
    try:
        log = EvaluationLog()
        solver = build_solver(spec.request, log)
    except Exception as exc:
        kind = "unresumable" if spec.checkpoint else "failed"
        report(kind, {"error": f"could not build the solver: {_reason(exc)}"})
        return kind
    if spec.checkpoint:
        try:
            solver.load_state_dict(pickle.loads(spec.checkpoint))
        except Exception as exc:
            report("unresumable", {"error": f"could not restore the checkpoint: {_reason(exc)}"})
            return "unresumable"
    last_checkpoint = time.monotonic()
    try:
        while not solver.finished:
            command = control()
            if command == "cancel":
                solver.request_stop(f"cancelled after iteration {solver.iteration}")
                report("done", _result(solver, "cancelled"))
                return "done"
            if command == "suspend":
                report("checkpoint", _checkpoint(solver))
                report("suspended", {})
                return "suspended"
            it = next(solver)
            report("iteration", {"iteration": it.iteration, "best_cost": it.best_cost, "mean_cost": it.mean_cost,
                                 "nfev": it.nfev, "elapsed": it.elapsed, "t": time.time(),
                                 "raced": it.raced, "mean_is_bound": it.mean_is_bound, "nraced": solver.nraced,
                                 "best_x": it.best_x.tolist(), "evaluations": log.take()})
            if not solver.finished and time.monotonic() - last_checkpoint >= spec.checkpoint_seconds:
                report("checkpoint", _checkpoint(solver))
                last_checkpoint = time.monotonic()
        report("done", _result(solver, "completed"))
        return "done"
    except Exception as exc:
        report("failed", {"error": _reason(exc)})
        return "failed"
