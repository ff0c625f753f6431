"""Exact racing, the optimizers (issue 26, items 2-3): an algorithm marked race_safe passes each
candidate a threshold, and a run with racing is bit for bit the run without it: the same best
cost and best parameters after every iteration, the same result, the same Generator state. Only
the work (and the population means, marked as bounds) may differ. Checked on the helicopter
cost itself, both profiles, the worst and the mean over the scenarios, with and without the step
check; and on a cheap objective whose race is dimension by dimension, for many seeds."""

from __future__ import annotations

import numpy as np
import pytest

from heli_core.optimize import SOLVERS, create_solver
from heli_core.options import options_for_profile, profile_scenarios
from heli_core.problem import HelicopterProblem

RACE_SAFE = sorted(name for name, cls in SOLVERS.items() if cls.race_safe)
SHORT = {"t_final": 2.0}
HYPER = {"mpso": {"elimination_period": 3}}  # an elimination inside the short run


def test_the_race_safe_algorithms_are_those_whose_decisions_are_threshold_comparisons():
    assert RACE_SAFE == ["aco", "bat", "de", "gwo", "mpso", "pso"]
    for name, cls in SOLVERS.items():  # every algorithm states its rule
        assert cls.race_rule and ("does not race" in cls.race_rule) != cls.race_safe


class DimensionRace:
    """A sum of squares, raced one dimension at a time (its partial sums only grow)."""

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return np.sum((X - 0.3) ** 2, axis=1)

    def race(self, X: np.ndarray, thresholds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        partial = np.zeros(len(X))
        raced = np.zeros(len(X), dtype=bool)
        for d in range(X.shape[1]):
            live = ~raced
            partial[live] += (X[live, d] - 0.3) ** 2
            raced |= partial > thresholds
        return partial, raced


def _run(name: str, objective, bounds, racing: bool, seed: int, popsize: int, maxiter: int):
    solver = create_solver(name, objective, bounds, seed=seed, popsize=popsize, maxiter=maxiter,
                           hyperparameters=HYPER.get(name), racing=racing)
    history = [(r.best_cost, r.best_x.tobytes(), r.nfev) for r in solver]
    result = solver.result()
    return history, (result.fun, result.x.tobytes(), result.nfev), solver.rng.bit_generator.state, solver


def _assert_same_run(name, objective_factory, bounds, seed, popsize, maxiter) -> int:
    exact = _run(name, objective_factory(), bounds, False, seed, popsize, maxiter)
    raced = _run(name, objective_factory(), bounds, True, seed, popsize, maxiter)
    assert raced[0] == exact[0]  # best cost and parameters after every iteration, and nfev
    assert raced[1] == exact[1]  # the result
    assert raced[2] == exact[2]  # the Generator: the same draws
    assert exact[3].nraced == 0
    return raced[3].nraced


@pytest.mark.parametrize("name", RACE_SAFE)
def test_racing_is_exact_on_a_raced_sum_of_squares(name):
    bounds = np.array([[-5.0, 5.0]] * 6)
    raced = sum(_assert_same_run(name, DimensionRace, bounds, seed, 12, 40) for seed in range(5))
    assert raced > 0  # it did race


@pytest.mark.parametrize("name", sorted(set(SOLVERS) - set(RACE_SAFE)))
def test_the_others_never_pass_thresholds(name):
    solver = create_solver(name, DimensionRace(), np.array([[-5.0, 5.0]] * 6), seed=0, popsize=12, maxiter=5)
    for _ in solver:
        pass
    assert not solver.racing and solver.nraced == 0


CASES = [("paper", {"robust": True, "robust_aggregate": "worst", "effort_weight": 0.01}),
         ("rig", {"robust": True, "robust_aggregate": "worst", "effort_weight": 0.01}),
         ("rig", {"robust": True, "robust_aggregate": "worst", "effort_weight": 0.01, "step_check": True,
                  "step_tolerance": 1e-3}),
         ("paper", {"robust": True, "robust_aggregate": "mean", "step_check": True}),
         ("rig", {"robust": True, "robust_aggregate": "mean", "effort_weight": 0.01}),
         ("rig", {"scenario": "nominal"})]


@pytest.mark.parametrize("profile, cost", CASES, ids=["paper-worst", "rig-worst", "rig-worst-step", "paper-mean-step",
                                                      "rig-mean", "rig-nominal"])
@pytest.mark.parametrize("name", RACE_SAFE)
def test_racing_is_exact_on_the_helicopter_cost(name, profile, cost):
    def problem() -> HelicopterProblem:
        return HelicopterProblem(options=options_for_profile(profile, SHORT), robust_scenarios=profile_scenarios(profile),
                                 **cost)

    bounds = problem().bounds_for(name)
    raced = _assert_same_run(name, problem, bounds, 1, 10, 8)
    assert raced > 0


def test_a_raced_run_does_less_work_and_marks_its_bounds():
    def problem() -> HelicopterProblem:
        return HelicopterProblem(options=options_for_profile("rig", SHORT), robust=True, effort_weight=0.01,
                                 robust_aggregate="worst", robust_scenarios=profile_scenarios("rig"))

    runs = {}
    for racing in (False, True):
        objective = problem()
        solver = create_solver("pso", objective, objective.bounds_for("pso"), seed=2, popsize=12, maxiter=8,
                               racing=racing)
        runs[racing] = (list(solver), objective.simulated_seconds)
    exact, raced = runs[False][0], runs[True][0]
    assert runs[True][1] < runs[False][1]  # less simulated time
    assert not any(r.mean_is_bound or r.raced for r in exact)
    marked = [r for r in raced if r.mean_is_bound]
    assert marked and all(r.raced > 0 for r in marked)
    for e, r in zip(exact, raced):  # a bound is below the exact mean; an unmarked mean is the exact one
        assert r.mean_cost <= e.mean_cost if r.mean_is_bound else r.mean_cost == e.mean_cost


def test_racing_off_or_an_objective_that_cannot_race_means_no_thresholds():
    solver = create_solver("pso", lambda X: np.sum(X ** 2, axis=1), np.array([[-1.0, 1.0]] * 3), seed=0, popsize=6,
                           maxiter=3)
    assert not solver.racing
    assert not create_solver("pso", DimensionRace(), np.array([[-1.0, 1.0]] * 3), seed=0, popsize=6, maxiter=3,
                             racing=False).racing


def test_a_race_that_breaks_the_protocol_is_refused():
    class Liar(DimensionRace):
        def race(self, X, thresholds):
            costs, raced = super().race(X, thresholds)
            return np.where(raced, thresholds - 1.0, costs), raced  # a "bound" below the threshold

    solver = create_solver("de", Liar(), np.array([[-5.0, 5.0]] * 4), seed=0, popsize=8, maxiter=20)
    with pytest.raises(ValueError, match="above its threshold"):
        for _ in solver:
            pass
