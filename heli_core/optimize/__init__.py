"""Eight metaheuristics behind one interface, and the registry that lists them.

    solver = create_solver("mpso", objective, bounds, seed=1, popsize=30, maxiter=500)
    for report in solver:          # one iteration per step: publish, cancel, checkpoint
        ...
    result = solver.result()

or in one call, like scipy's `differential_evolution`:

    result = minimize("de", objective, bounds, seed=1, maxiter=500, popsize=30, F=0.6)

See `base.py` for the conventions every algorithm shares and each module's docstring
for its paper, equations and the choices made where the paper is silent.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ..errors import FieldError
from .base import (
    AlgorithmInfo,
    CountError,
    HyperParameter,
    HyperparameterError,
    IterationReport,
    Objective,
    OptimizeResult,
    Seed,
    Solver,
)
from .aco import ACOSolver
from .bat import BatSolver
from .de import DESolver
from .ga import GASolver
from .gwo import GWOSolver
from .ica import ICASolver
from .mpso import MPSOSolver
from .pso import PSOSolver

# In the paper's order (section 5.1); the API and the UI list them so.
SOLVERS: dict[str, type[Solver]] = {
    cls.info.name: cls
    for cls in (
        MPSOSolver, PSOSolver, GASolver, ACOSolver, ICASolver, GWOSolver, BatSolver, DESolver
    )
}

REGISTRY: dict[str, AlgorithmInfo] = {name: cls.info for name, cls in SOLVERS.items()}


class UnknownAlgorithmError(FieldError):
    """An algorithm name that is not in the registry; ``str(err)`` is the message alone."""

    field_in_text = False

    def __init__(self, message: str) -> None:
        super().__init__("algorithm", message)


def get_algorithm(name: str) -> AlgorithmInfo:
    """The registry entry for `name`, or UnknownAlgorithmError listing the valid names."""
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise UnknownAlgorithmError(
            f"unknown algorithm {name!r}; valid: {', '.join(REGISTRY)}"
        ) from None


def create_solver(
    name: str,
    objective: Objective,
    bounds: Any,
    *,
    seed: Seed,
    popsize: int,
    maxiter: int,
    hyperparameters: Mapping[str, Any] | None = None,
    racing: bool = True,
) -> Solver:
    """A fresh run of algorithm `name`; nothing is drawn or evaluated until the first next().
    ``racing``: a race-safe algorithm races on an objective that can (Solver, exact racing)."""
    get_algorithm(name)
    return SOLVERS[name](
        objective, bounds, seed=seed, popsize=popsize, maxiter=maxiter,
        hyperparameters=hyperparameters, racing=racing,
    )


def check_solver_settings(name: str, *, popsize: int, maxiter: int,
                          hyperparameters: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Algorithm `name`'s checks of a run's settings (Solver.check); the hyperparameters in full."""
    get_algorithm(name)
    return SOLVERS[name].check(popsize=popsize, maxiter=maxiter, hyperparameters=hyperparameters)


def minimize(
    name: str,
    objective: Objective,
    bounds: Any,
    *,
    seed: Seed,
    maxiter: int,
    popsize: int,
    callback: Callable[[IterationReport], bool | None] | None = None,
    **hyperparameters: Any,
) -> OptimizeResult:
    """Run algorithm `name` to the end; `callback(report)` returning True stops early."""
    solver = create_solver(
        name, objective, bounds, seed=seed, popsize=popsize, maxiter=maxiter,
        hyperparameters=hyperparameters,
    )
    for report in solver:
        if callback is not None and callback(report):
            solver.request_stop(f"stopped by callback at iteration {report.iteration}")
            break
    return solver.result()


__all__ = [
    "REGISTRY",
    "SOLVERS",
    "AlgorithmInfo",
    "HyperParameter",
    "HyperparameterError",
    "IterationReport",
    "OptimizeResult",
    "Solver",
    "UnknownAlgorithmError",
    "CountError",
    "check_solver_settings",
    "create_solver",
    "get_algorithm",
    "minimize",
]
