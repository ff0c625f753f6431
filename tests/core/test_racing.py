"""Exact racing, the protocol (issue 26, item 1): a candidate may stop once its cost is known to
exceed its threshold. Exactness is the test: a candidate that finishes has bit for bit the cost it
has without racing; one that stopped reports a bound above its threshold and below its exact
cost, so every comparison against the threshold decides as the exact cost would."""

from __future__ import annotations

from dataclasses import replace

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
    {"robust": True, "robust_aggregate": "mean"},
    {"robust": True, "robust_aggregate": "mean", "effort_weight": 0.01, "step_check": True},
    {"scenario": "mass_1_1"}], ids=["worst", "worst-step-check", "mean", "mean-step-check", "one-scenario"])
@pytest.mark.parametrize("profile, preset", [("paper", "helitune_de"), ("rig", "rig_mpso")])
def test_the_problem_races_every_scenario_at_once_and_decides_as_the_exact_cost(cost, profile, preset):
    problem = HelicopterProblem(options=options_for_profile(profile, SHORT), robust_scenarios=profile_scenarios(profile),
                                **cost)
    X = _population(36, preset, seed=2)
    X[0, 0] = -1.0  # out of the domain: its fixed cost, never simulated
    exact = problem(X)
    # the step penalty comes after the race (a bound cannot see it): thresholds from the costs without it
    unpenalized = exact if problem.step_tolerance is None else HelicopterProblem(
        replace(problem.cost, step_tolerance=None), options=problem.options, robust_scenarios=problem.robust_scenarios)(X)
    thresholds = np.full(len(X), np.median(unpenalized))
    work = problem.simulated_seconds
    costs, raced = problem.race(X, thresholds)
    raced_work = problem.simulated_seconds - work
    assert raced.any() and not raced.all() and costs[0] == OUT_OF_DOMAIN_COST
    _assert_exact_decisions(exact, costs, raced, thresholds)
    assert 0.0 < raced_work < work  # the race simulated less than the exact batch
    assert np.array_equal(problem.race(X, np.inf)[0], exact)


def test_the_scenario_lanes_are_the_scenarios_one_by_one():
    """Every scenario of a batch in blocks side by side: each cost is bit for bit that scenario's
    own batch; a raced row's bound is above its threshold and at most its exact worst."""
    options = options_for_profile("rig", SHORT)
    packs = [pack(name, options) for name in profile_scenarios("rig")]
    X = _population(20, "rig_mpso", seed=4)
    one_by_one = np.column_stack([K.population_costs(X, p.plant, p.eta, p.opt, p.dist_start, p.dist_mag, 2)
                                  for p in packs])
    plants = np.stack([p.plant for p in packs])
    dists = np.stack([np.concatenate((p.dist_start, p.dist_mag)) for p in packs])
    costs, raced, _, steps = K.population_costs_scenarios(X, plants, packs[0].eta, packs[0].opt, dists, 2, None)
    assert np.array_equal(costs, one_by_one) and not raced.any()
    assert np.all(steps == int(packs[0].opt[K.OPT_N_STEPS]) + 1)
    worst = one_by_one.max(axis=1)
    thresholds = np.quantile(worst, 0.4) * np.ones(len(X))
    costs, raced, bounds, steps = K.population_costs_scenarios(X, plants, packs[0].eta, packs[0].opt, dists, 2,
                                                               thresholds)
    assert raced.any() and np.array_equal(raced, worst > thresholds)
    assert np.all(bounds[raced] > thresholds[raced]) and np.all(bounds[raced] <= worst[raced])
    assert np.array_equal(costs[~raced], one_by_one[~raced])
    assert np.all((steps[raced] < int(packs[0].opt[K.OPT_N_STEPS]) + 1).any(axis=1))  # it stopped somewhere


def test_the_pid_is_not_raced():
    pid = HelicopterProblem(options=options_for_profile("rig", SHORT), controller="pid")
    gains = np.vstack([np.full(9, g) for g in (1.0, 2.0, 3.0)])
    costs, raced = pid.race(gains, np.zeros(3))
    assert not raced.any() and np.array_equal(costs, pid(gains))


@pytest.mark.parametrize("profile, preset", [("paper", "helitune_de"), ("rig", "rig_mpso")])
def test_a_certain_step_penalty_races_too(profile, preset):
    """The half step's pass knows the full step's cost: once the half step's exceeds it by more
    than the tolerance the penalty is certain, so a candidate that loses only by its penalty
    leaves early as well, and every decision is still the exact cost's."""
    options, scenarios = options_for_profile(profile, SHORT), profile_scenarios(profile)
    X = _population(30, preset, seed=5)
    cost = {"robust": True, "robust_aggregate": "worst", "effort_weight": 0.01}
    moved = np.abs(HelicopterProblem(options=options.refined(), robust_scenarios=scenarios, **cost)(X)
                   - HelicopterProblem(options=options, robust_scenarios=scenarios, **cost)(X))
    problem = HelicopterProblem(options=options, robust_scenarios=scenarios, step_check=True,
                                step_tolerance=float(np.median(moved)), **cost)  # about half of them penalized
    exact = problem(X)
    unpenalized = HelicopterProblem(replace(problem.cost, step_tolerance=None), options=problem.options,
                                    robust_scenarios=problem.robust_scenarios)(X)
    penalized = exact > unpenalized
    thresholds = unpenalized + 0.5 * (exact - unpenalized)  # only the penalty puts a candidate above its threshold
    assert penalized.any()
    costs, raced = problem.race(X, thresholds)
    _assert_exact_decisions(exact, costs, raced, thresholds)
    assert not raced[~penalized].any()
    if profile == "paper":  # the rig's half step moves a cost by little, and late: it rarely races there
        assert raced[penalized].any()
