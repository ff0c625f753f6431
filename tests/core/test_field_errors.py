"""Every heli_core validation error is a FieldError that says where it sits in a request (loc),
survives pickling to and from worker processes with it, and nests under a prefix; a solver's
settings are checked without building a solver on a dummy objective (Solver.check)."""

from __future__ import annotations

import pickle

import pytest

from heli_core.campaign.config import CampaignConfigError
from heli_core.decision import ParameterError
from heli_core.errors import FieldError
from heli_core.optimize import (REGISTRY, SOLVERS, CountError, HyperparameterError, UnknownAlgorithmError,
                                check_solver_settings, create_solver, get_algorithm)
from heli_core.options import OptionError, ProfileError
from heli_core.problem import CostOptionError, bounds_for
from heli_core.scenarios import ScenarioError, get_scenario
from heli_core.spec import LimitError, SpecError

ERRORS = [
    (OptionError("dt", "too big"), ("options", "dt"), "dt: too big"),
    (ProfileError("profile", "unknown profile 'moon'"), ("profile",), "profile: unknown profile 'moon'"),
    (ParameterError("K_eps", "must be finite"), ("params", "K_eps"), "K_eps: must be finite"),
    (ParameterError("preset", "unknown preset"), ("preset",), "preset: unknown preset"),
    (ScenarioError("moon"), ("scenario",), "scenario: unknown scenario 'moon'"),
    (HyperparameterError("w0", "hyperparameter 'w0' of pso must be between 0 and 2, got 5"),
     ("hyperparameters", "w0"), "hyperparameter 'w0' of pso must be between 0 and 2, got 5"),
    (UnknownAlgorithmError("unknown algorithm 'sa'; valid: mpso"), ("algorithm",), "unknown algorithm 'sa'"),
    (CountError("popsize", "popsize of ga must be at least 4, got 2"), ("population",), "popsize of ga must"),
    (CostOptionError("effort_weight", "must be at least 0"), ("cost", "effort_weight"), "effort_weight: must be"),
    (CampaignConfigError("runs", "must be an integer"), ("runs",), "runs: must be an integer"),
    (SpecError("seed", "must be an integer"), ("seed",), "seed: must be an integer"),
    (LimitError("iterations", "must be at most 10 (X), got 11"), ("iterations",), "must be at most 10 (X)"),
]


@pytest.mark.parametrize("error, loc, text", ERRORS, ids=lambda v: type(v).__name__ if isinstance(v, Exception) else "")
def test_each_domain_error_names_its_place_and_keeps_it_across_processes(error, loc, text):
    assert isinstance(error, FieldError) and isinstance(error, ValueError)
    assert error.loc == loc and str(error).startswith(text)
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error) and str(back) == str(error)
    assert (back.loc, back.field, back.message) == (error.loc, error.field, error.message)
    nested = error.with_prefix("hyperparameters", "pso") if loc[0] == "hyperparameters" else error.with_prefix("runs", 2)
    assert nested.loc[2:] == loc and nested.loc[:2] in (("hyperparameters", "pso"), ("runs", 2))
    assert error.loc == loc and str(nested) == str(error)  # the original is untouched
    assert pickle.loads(pickle.dumps(nested)).loc == nested.loc


def test_the_raisers_raise_them():
    with pytest.raises(ScenarioError) as err:
        get_scenario("moon")
    assert err.value.loc == ("scenario",) and err.value.name == "moon"
    with pytest.raises(UnknownAlgorithmError) as err:
        get_algorithm("simulated_annealing")
    assert err.value.loc == ("algorithm",)


@pytest.mark.parametrize("name", list(REGISTRY))
def test_solver_check_is_what_the_constructor_checks(name):
    info = get_algorithm(name)
    popsize = max(info.min_popsize, 10)
    built = create_solver(name, lambda X: X[:, 0], bounds_for(name), seed=0, popsize=popsize, maxiter=3)
    assert check_solver_settings(name, popsize=popsize, maxiter=3) == dict(built.hp)
    with pytest.raises(CountError) as err:
        SOLVERS[name].check(popsize=info.min_popsize - 1, maxiter=3)
    assert err.value.loc == ("population",) and f"popsize of {name} must be at least" in str(err.value)
    with pytest.raises(CountError) as err:
        SOLVERS[name].check(popsize=popsize, maxiter=0)
    assert err.value.loc == ("iterations",)
    if info.hyperparameters:
        first = info.hyperparameters[0]
        with pytest.raises(HyperparameterError) as err:
            check_solver_settings(name, popsize=popsize, maxiter=3, hyperparameters={first.name: first.high * 10 + 1})
        assert err.value.loc == ("hyperparameters", first.name)


def test_a_cross_check_against_the_population_is_a_hyperparameter_error():
    with pytest.raises(HyperparameterError) as err:  # GA's elite count must stay below popsize
        check_solver_settings("ga", popsize=4, maxiter=3, hyperparameters={"elite_count": 4})
    assert err.value.loc == ("hyperparameters", "elite_count") and "below popsize" in str(err.value)
