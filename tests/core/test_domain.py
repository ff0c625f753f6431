"""The objective's domain: a candidate that `simulate` would refuse is never simulated and never
wins. MPSO's boxes may grow past the initial bounds (its `grow_beyond_initial`), so past 0 too:
a negative gain or adaptation rate would otherwise become a best that the report, Tune and 3D
cannot simulate."""

from __future__ import annotations

import numpy as np
import pytest

from heli_core.decision import PARAM_NAMES, ParameterError, VALUE_LIMITS, get_preset
from heli_core.options import ModelOptions
from heli_core.optimize import create_solver
from heli_core.pid import PID_PRESET
from heli_core.problem import OUT_OF_DOMAIN_COST, HelicopterProblem
from heli_core.simulate import simulate

SHORT = ModelOptions(t_final=1.0, dt=0.002)


def test_a_candidate_outside_the_domain_costs_the_penalty_and_the_others_are_unchanged():
    problem = HelicopterProblem(options=SHORT)
    good = get_preset("helitune_de")
    negative, huge, nan = good.copy(), good.copy(), good.copy()
    negative[PARAM_NAMES.index("Gamma_eps_psi_NL")] = -0.5
    huge[0] = VALUE_LIMITS[0, 1] * 1.01
    nan[3] = np.nan
    X = np.stack([negative, good, huge, nan, good])
    costs = problem(X)
    assert list(problem.in_domain(X)) == [False, True, False, False, True]
    assert costs[[0, 2, 3]].tolist() == [OUT_OF_DOMAIN_COST] * 3
    alone = problem(good[None, :])[0]
    assert costs[1] == costs[4] == alone < OUT_OF_DOMAIN_COST
    with pytest.raises(ParameterError):  # what the penalty stands for: simulate refuses it
        simulate(negative, "nominal", SHORT)


def test_the_domain_edges_are_inside():
    problem = HelicopterProblem(options=SHORT)
    edges = np.stack([VALUE_LIMITS[:, 0], VALUE_LIMITS[:, 1]])
    assert problem.in_domain(edges).tolist() == [True, True]
    pid = HelicopterProblem(options=SHORT, controller="pid")
    assert pid.in_domain(np.stack([PID_PRESET, -np.asarray(PID_PRESET)])).tolist() == [True, False]


def test_mpso_whose_boxes_grow_below_zero_returns_a_best_that_simulates():
    problem = HelicopterProblem(options=SHORT)
    evaluated = []

    def objective(X):
        costs = problem(X)
        evaluated.append((np.array(X), costs))
        return costs

    solver = create_solver("mpso", objective, problem.bounds_for("mpso"), seed=0, popsize=8, maxiter=30,
                           hyperparameters={"elimination_period": 1, "saturation": 0.5})  # boxes move fast
    for _ in solver:
        pass
    X = np.concatenate([x for x, _ in evaluated])
    costs = np.concatenate([c for _, c in evaluated])
    outside = ~problem.in_domain(X)
    assert outside.any(), "MPSO's boxes should have left the domain for this test to mean anything"
    assert (costs[outside] == OUT_OF_DOMAIN_COST).all() and (costs[~outside] < OUT_OF_DOMAIN_COST).all()
    assert problem.in_domain(solver.best_x[None, :])[0]
    simulate(solver.best_x, "nominal", SHORT)  # accepted
