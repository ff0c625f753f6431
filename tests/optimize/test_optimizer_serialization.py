"""What the optimizers hand to the service and the API: results, reports and registry entries as
JSON-ready dicts with exactly their documented keys, and errors that survive pickling (worker
processes send them to the service)."""

from __future__ import annotations

import json
import pickle
import time
from dataclasses import fields

import numpy as np
import pytest

from heli_core.optimize import REGISTRY, HyperparameterError, create_solver, get_algorithm
from heli_core.optimize.base import AlgorithmInfo, HyperParameter, IterationReport, OptimizeResult, sort_stable


def _sphere(X):
    return np.sum(X**2, axis=1)


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_a_registry_entry_is_every_field_with_the_hyperparameters_as_a_list(name):
    info = get_algorithm(name)
    data = info.to_dict()
    assert set(data) == {f.name for f in fields(AlgorithmInfo)}
    assert isinstance(data["hyperparameters"], list)
    assert data["hyperparameters"] == [{f.name: getattr(hp, f.name) for f in fields(HyperParameter)}
                                       for hp in info.hyperparameters]
    assert json.loads(json.dumps(data)) == data


def test_a_result_and_its_reports_are_json_ready_with_exactly_their_keys():
    solver = create_solver("pso", _sphere, np.tile([-1.0, 1.0], (3, 1)), seed=2, popsize=6, maxiter=3)
    reports = list(solver)
    result = solver.result()
    data = result.to_dict()
    assert set(data) == {f.name for f in fields(OptimizeResult)}
    assert data["x"] == [float(v) for v in result.x] and data["fun"] == result.fun
    assert (data["nfev"], data["nit"], data["message"]) == (result.nfev, result.nit, result.message)
    assert data["history"] == [r.to_dict() for r in reports]
    report = data["history"][-1]
    assert set(report) == {f.name for f in fields(IterationReport)}
    again = IterationReport.from_dict(json.loads(json.dumps(report)))
    assert again.to_dict() == report and np.array_equal(again.best_x, reports[-1].best_x)
    assert json.loads(json.dumps(data)) == data


def test_a_hyperparameter_error_keeps_its_name_and_message_through_pickle():
    with pytest.raises(HyperparameterError) as info:
        create_solver("pso", _sphere, np.tile([-1.0, 1.0], (2, 1)), seed=0, popsize=4, maxiter=1,
                      hyperparameters={"w0": 7})
    copy = pickle.loads(pickle.dumps(info.value))
    assert type(copy) is HyperparameterError
    assert (copy.name, str(copy)) == (info.value.name, str(info.value)) == ("w0", str(info.value))
    assert "'w0' of pso must be between" in str(copy)


# --- checkpoints: every field survives, mismatches are named (what `make mutants` found unchecked)

BOX3 = np.tile([-1.0, 1.0], (3, 1))


def _solver(name="de", *, seed=1, popsize=8, maxiter=5, bounds=BOX3, **hyperparameters):
    return create_solver(name, _sphere, bounds, seed=seed, popsize=popsize, maxiter=maxiter,
                         hyperparameters=hyperparameters)


def test_a_stopped_run_stays_stopped_with_its_reason_after_a_resume():
    stopped = _solver()
    next(stopped)
    stopped.request_stop("cancelled by the user")
    resumed = _solver(seed=2)
    resumed.load_state_dict(stopped.state_dict())
    assert resumed.finished and resumed.result().message == "cancelled by the user"


def test_an_unfinished_run_says_how_far_it_got():
    solver = _solver()
    next(solver), next(solver)
    assert solver.result().message == "not finished: 2 of 5 iterations run"


def test_a_state_drawn_from_another_bit_generator_resumes_identically():
    def run(seed):
        return create_solver("ga", _sphere, BOX3, seed=seed, popsize=8, maxiter=6)

    uninterrupted = run(np.random.Generator(np.random.MT19937(4)))
    list(uninterrupted)
    first = run(np.random.Generator(np.random.MT19937(4)))
    next(first), next(first)
    resumed = run(7)  # a PCG64 Generator
    resumed.load_state_dict(first.state_dict())
    assert type(resumed.rng.bit_generator) is np.random.MT19937
    list(resumed)
    assert [r.to_dict()["best_x"] for r in resumed.history] == [r.to_dict()["best_x"] for r in uninterrupted.history]


def test_a_resumed_run_keeps_drawing_from_the_generator_it_was_given():
    saved = _solver()
    next(saved)
    given = np.random.default_rng(99)
    resumed = create_solver("de", _sphere, BOX3, seed=given, popsize=8, maxiter=5)
    resumed.load_state_dict(saved.state_dict())
    assert resumed.rng is given and given.bit_generator.state == saved.rng.bit_generator.state


@pytest.mark.parametrize(
    "other, difference",
    [
        (dict(name="ga"), "algorithm 'de' != 'ga'"),
        (dict(bounds=np.tile([-1.0, 1.0], (2, 1))), "dim 3 != 2"),
        (dict(popsize=9), "popsize 8 != 9"),
        (dict(maxiter=6), "maxiter 5 != 6"),
        (dict(bounds=np.tile([-2.0, 1.0], (3, 1))), "bounds [[-1.0, 1.0], [-1.0, 1.0], [-1.0, 1.0]] != [[-2.0"),
        (dict(F=0.7), "hyperparameters {'F': 0.5, 'CR': 0.9} != {'F': 0.7, 'CR': 0.9}"),
    ],
)
def test_a_state_from_another_configuration_names_the_field_and_both_values(other, difference):
    state = _solver().state_dict()
    with pytest.raises(ValueError) as error:
        _solver(**other).load_state_dict(state)
    assert str(error.value).startswith("state was saved by a solver with a different configuration: ")
    assert difference in str(error.value)


def test_every_differing_field_is_listed():
    with pytest.raises(ValueError) as error:
        _solver(popsize=9, maxiter=6).load_state_dict(_solver().state_dict())
    assert str(error.value) == ("state was saved by a solver with a different configuration: "
                                "popsize 8 != 9, maxiter 5 != 6")


def test_a_state_of_another_format_is_refused_by_its_format():
    state = {**_solver().state_dict(), "format": 99}
    with pytest.raises(ValueError, match=r"^unsupported state format 99$"):
        _solver().load_state_dict(state)


def test_elapsed_starts_at_zero_and_counts_only_time_inside_next():
    solver = _solver()
    assert solver.state_dict()["elapsed"] == 0.0
    started = time.perf_counter()
    report = next(solver)
    assert 0.0 < report.elapsed <= time.perf_counter() - started


def test_before_any_iteration_the_best_point_is_nan_floats():
    best_x = _solver().state_dict()["best_x"]
    assert best_x.dtype == float and np.isnan(best_x).all()


def test_a_report_read_from_json_with_integral_numbers_has_a_float_point():
    """JavaScript writes 1.0 as 1: the point still comes back as floats."""
    report = IterationReport.from_dict(json.loads(
        '{"iteration": 1, "best_cost": 2, "mean_cost": 3, "nfev": 4, "elapsed": 0, "best_x": [1, -2]}'))
    assert report.best_x.dtype == float and report.best_x.tolist() == [1.0, -2.0]


def test_sort_stable_keeps_ties_in_index_order():
    costs = np.repeat(np.arange(5.0), 40)
    np.random.default_rng(0).shuffle(costs)
    expected = sorted(range(costs.size), key=lambda i: (costs[i], i))
    assert sort_stable(costs).tolist() == expected
