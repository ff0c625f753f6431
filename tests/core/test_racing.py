"""Exact racing, the protocol (issue 26, item 1): a candidate may stop once its cost is known to
exceed its threshold. Exactness is the test: a candidate that finishes has bit for bit the cost it
has without racing; one that stopped reports a bound above its threshold and below its exact
cost, so every comparison against the threshold decides as the exact cost would."""

from __future__ import annotations

import numpy as np
import pytest

from heli_core import kernel as K
from heli_core.decision import get_preset
from heli_core.options import options_for_profile, profile_scenarios
from heli_core.problem import OUT_OF_DOMAIN_COST, HelicopterProblem
from heli_core.simulate import pack

SHORT = {"t_final": 3.0}


def _population(n: int, preset: str, seed: int = 0) -> np.ndarray:
    x = get_preset(preset)
    rng = np.random.default_rng(seed)
    return np.clip(x * rng.lognormal(0.0, 0.3, (n, x.size)), 0.0, 500.0)


def _assert_exact_decisions(exact, costs, raced, thresholds):
    assert np.array_equal(costs[~raced], exact[~raced])  # finished: bit for bit
    assert np.all(costs[raced] > thresholds[raced]) and np.all(costs[raced] <= exact[raced])
    assert np.array_equal(costs < thresholds, exact < thresholds)  # the decisions
    assert np.array_equal(costs <= thresholds, exact <= thresholds)


@pytest.mark.parametrize("profile, preset", [("paper", "helitune_de"), ("rig", "rig_mpso")])
@pytest.mark.parametrize("threads", [1, 2])
def test_the_kernel_races_lanes_without_moving_a_finished_cost(profile, preset, threads):
    p = pack("nominal", options_for_profile(profile, SHORT))
    opt = p.opt.copy()
    opt[K.OPT_EFFORT_WEIGHT] = 0.01
    args = (p.plant, p.eta, opt, p.dist_start, p.dist_mag)
    X = _population(40, preset)
    exact = K.population_costs(X, *args, threads)
    thresholds = np.random.default_rng(1).permutation(np.quantile(exact, np.linspace(0.0, 1.0, 40)))
    costs, raced = K.population_costs_raced(X, *args, threads, thresholds)
    assert 0 < raced.sum() < len(X)
    _assert_exact_decisions(exact, costs, raced, thresholds)
    never, none = K.population_costs_raced(X, *args, threads, np.full(len(X), np.inf))
    assert np.array_equal(never, exact) and not none.any()


@pytest.mark.parametrize("cost", [
    {"robust": True, "robust_aggregate": "worst", "effort_weight": 0.01},
    {"robust": True, "robust_aggregate": "worst", "effort_weight": 0.01, "step_check": True, "step_tolerance": 1e-3},
    {"scenario": "mass_1_1"}], ids=["worst", "worst-step-check", "one-scenario"])
def test_the_problem_races_scenario_by_scenario_and_decides_as_the_exact_cost(cost):
    problem = HelicopterProblem(options=options_for_profile("rig", SHORT), robust_scenarios=profile_scenarios("rig"),
                                **cost)
    X = _population(36, "rig_mpso", seed=2)
    X[0, 0] = -1.0  # out of the domain: its fixed cost, never simulated
    exact = problem(X)
    thresholds = np.full(len(X), np.median(exact))
    costs, raced = problem.race(X, thresholds)
    assert raced.any() and not raced.all() and costs[0] == OUT_OF_DOMAIN_COST
    _assert_exact_decisions(exact, costs, raced, thresholds)
    assert np.array_equal(problem.race(X, np.inf)[0], exact)


def test_the_mean_and_the_pid_are_not_raced():
    mean = HelicopterProblem(options=options_for_profile("rig", SHORT), robust=True)
    X = _population(20, "rig_mpso", seed=3)
    costs, raced = mean.race(X, np.zeros(len(X)))
    assert not raced.any() and np.array_equal(costs, mean(X))
    pid = HelicopterProblem(options=options_for_profile("rig", SHORT), controller="pid")
    gains = np.vstack([np.full(9, g) for g in (1.0, 2.0, 3.0)])
    costs, raced = pid.race(gains, np.zeros(3))
    assert not raced.any() and np.array_equal(costs, pid(gains))
