"""Registry metadata, and clear errors for every bad input: by name, with the limit."""

from __future__ import annotations

import json

import numpy as np
import pytest
from optimizer_benchmarks import box, sphere

from heli_core.optimize import (
    REGISTRY,
    AlgorithmInfo,
    HyperparameterError,
    UnknownAlgorithmError,
    create_solver,
    get_algorithm,
    minimize,
)
from heli_core.optimize.base import validate_hyperparameters

ALL_HYPERPARAMETERS = [(name, hp) for name, info in sorted(REGISTRY.items()) for hp in info.hyperparameters]


def test_registry_lists_the_papers_eight_algorithms():
    assert set(REGISTRY) == {"mpso", "pso", "ga", "aco", "ica", "gwo", "bat", "de"}
    assert {name for name, info in REGISTRY.items() if info.uses_paper_bounds} == {"mpso", "aco", "ica"}


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_metadata_is_complete_and_consistent(name):
    info = get_algorithm(name)
    assert isinstance(info, AlgorithmInfo) and info.name == name
    assert info.label and len(info.reference) > 20
    assert 1990 <= info.year <= 2025 and str(info.year) in info.reference
    assert info.min_popsize >= 2
    names = [hp.name for hp in info.hyperparameters]
    assert len(names) == len(set(names)) and names
    for hp in info.hyperparameters:
        assert hp.kind in ("float", "int") and hp.description
        assert hp.low <= hp.default <= hp.high
        assert isinstance(hp.default, int if hp.kind == "int" else float)
        assert hp.validate(hp.default, name) == hp.default
    as_dict = json.loads(json.dumps(info.to_dict()))
    assert as_dict["name"] == name and len(as_dict["hyperparameters"]) == len(names)
    assert set(as_dict["hyperparameters"][0]) == {"name", "kind", "default", "low", "high", "description"}


def test_paper_settings_are_the_defaults():
    assert get_algorithm("pso").defaults() == {
        "w0": 1.0, "w_decay": 0.98, "c1": 2.0, "c2": 2.0, "vmax_fraction": 0.15
    }
    mpso = get_algorithm("mpso").defaults()
    assert (mpso["elimination_period"], mpso["elimination_fraction"], mpso["saturation"]) == (40, 0.75, 0.9)
    assert (get_algorithm("de").defaults()["F"], get_algorithm("de").defaults()["CR"]) == (0.5, 0.9)
    bat = get_algorithm("bat").defaults()
    assert (bat["f_min"], bat["f_max"], bat["alpha"], bat["gamma"]) == (0.0, 2.0, 0.9, 0.9)
    assert get_algorithm("ica").defaults()["beta"] == 2.0 and get_algorithm("ica").defaults()["zeta"] == 0.1
    assert get_algorithm("aco").defaults()["xi"] == 0.85
    assert get_algorithm("gwo").defaults()["a_initial"] == 2.0


def test_unknown_algorithm_lists_valid_names():
    with pytest.raises(UnknownAlgorithmError, match="unknown algorithm 'psoo'; valid: mpso, pso") as error:
        get_algorithm("psoo")
    assert isinstance(error.value, ValueError)
    with pytest.raises(UnknownAlgorithmError):
        create_solver("nope", sphere, box(2), seed=0, popsize=10, maxiter=5)


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_unknown_hyperparameter_is_rejected_by_name(name):
    with pytest.raises(HyperparameterError, match="unknown hyperparameter 'w_0'") as error:
        create_solver(name, sphere, box(2), seed=0, popsize=10, maxiter=5, hyperparameters={"w_0": 1})
    assert error.value.name == "w_0"
    with pytest.raises(HyperparameterError, match="w_0"):
        minimize(name, sphere, box(2), seed=0, popsize=10, maxiter=5, w_0=1)


@pytest.mark.parametrize("name, hp", ALL_HYPERPARAMETERS, ids=lambda v: getattr(v, "name", v))
def test_out_of_range_and_wrong_type_are_rejected_by_name(name, hp):
    def attempt(value):
        with pytest.raises(HyperparameterError) as error:
            create_solver(name, sphere, box(2), seed=0, popsize=10, maxiter=5, hyperparameters={hp.name: value})
        assert error.value.name == hp.name and repr(hp.name) in str(error.value)
        return str(error.value)

    message = attempt(hp.high + 1)
    assert f"of {name} must be between {hp.low:g} and {hp.high:g}" in message
    attempt(hp.low - 1)
    assert "must be a" in attempt("0.5")
    attempt(float("nan"))
    if hp.kind == "int":
        assert "integer" in attempt(hp.default + 0.5)
    else:
        attempt(True)


def test_error_message_reads_well():
    with pytest.raises(HyperparameterError) as error:
        create_solver("pso", sphere, box(2), seed=0, popsize=10, maxiter=5, hyperparameters={"w0": 5})
    assert str(error.value) == "hyperparameter 'w0' of pso must be between 0 and 2, got 5"


def test_valid_values_are_converted_to_their_kind():
    solver = create_solver(
        "mpso", sphere, box(2), seed=0, popsize=10, maxiter=5,
        hyperparameters={"elimination_period": 10.0, "w0": 1, "grow_beyond_initial": False},
    )
    assert solver.hp["elimination_period"] == 10 and isinstance(solver.hp["elimination_period"], int)
    assert isinstance(solver.hp["w0"], float) and solver.hp["grow_beyond_initial"] == 0


@pytest.mark.parametrize(
    "name, hyperparameters, field",
    [
        ("ica", {"n_imperialists": 6}, "n_imperialists"),  # popsize 10: at most 5 empires
        ("ga", {"elite_count": 10}, "elite_count"),
        ("bat", {"f_min": 3.0}, "f_min"),
        ("aco", {"archive_size": 1}, "archive_size"),
    ],
)
def test_cross_field_limits(name, hyperparameters, field):
    with pytest.raises(HyperparameterError) as error:
        create_solver(name, sphere, box(2), seed=0, popsize=10, maxiter=5, hyperparameters=hyperparameters)
    assert error.value.name == field


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_popsize_and_maxiter_limits(name):
    minimum = get_algorithm(name).min_popsize
    with pytest.raises(ValueError, match=f"popsize of {name} must be at least {minimum}"):
        create_solver(name, sphere, box(2), seed=0, popsize=minimum - 1, maxiter=5)
    with pytest.raises(ValueError, match="maxiter .* at least 1"):
        create_solver(name, sphere, box(2), seed=0, popsize=10, maxiter=0)
    with pytest.raises(TypeError, match="popsize must be an integer"):
        create_solver(name, sphere, box(2), seed=0, popsize=10.5, maxiter=5)


def test_de_needs_four_members():
    assert get_algorithm("de").min_popsize == 4


@pytest.mark.parametrize(
    "bounds, message",
    [
        ([0.0, 1.0], "shape"),
        (np.zeros((3, 3)), "shape"),
        (np.zeros((0, 2)), "shape"),
        ([[0.0, 1.0], [2.0, 2.0]], "row 1 must have low < high"),
        ([[0.0, np.inf]], "finite"),
        ([["a", "b"]], "numbers"),
    ],
)
def test_bad_bounds(bounds, message):
    with pytest.raises(ValueError, match=message):
        create_solver("pso", sphere, bounds, seed=0, popsize=10, maxiter=5)


def test_bad_seed_and_objective():
    with pytest.raises(TypeError, match="seed"):
        create_solver("pso", sphere, box(2), seed="1", popsize=10, maxiter=5)
    with pytest.raises(TypeError, match="callable"):
        create_solver("pso", None, box(2), seed=1, popsize=10, maxiter=5)
    wrong_shape = create_solver("pso", lambda X: X, box(2), seed=1, popsize=10, maxiter=5)
    with pytest.raises(ValueError, match=r"shape \(10,\)"):
        next(wrong_shape)
    not_finite = create_solver("pso", lambda X: np.full(len(X), np.nan), box(2), seed=1, popsize=10, maxiter=5)
    with pytest.raises(ValueError, match="non-finite"):
        next(not_finite)


def test_constructor_neither_draws_nor_evaluates():
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    calls = []
    create_solver("mpso", lambda X: calls.append(X) or sphere(X), box(2), seed=rng, popsize=10, maxiter=5)
    assert not calls and rng.bit_generator.state == state


def test_result_before_any_iteration_is_an_error():
    with pytest.raises(RuntimeError, match="no iteration"):
        create_solver("pso", sphere, box(2), seed=0, popsize=10, maxiter=5).result()


# --- messages name the field, the algorithm and the limit (what `make mutants` found unchecked)


@pytest.mark.parametrize(
    "hyperparameters, message",
    [
        ({"w0": True}, "hyperparameter 'w0' of pso must be a number, got True"),
        ({"w0": "1"}, "hyperparameter 'w0' of pso must be a float, not str, got '1'"),
        ({"w0": float("inf")}, "hyperparameter 'w0' of pso must be finite, got inf"),
    ],
)
def test_a_bad_float_hyperparameter_is_named_with_what_it_must_be(hyperparameters, message):
    with pytest.raises(HyperparameterError) as error:
        create_solver("pso", sphere, box(2), seed=0, popsize=4, maxiter=1, hyperparameters=hyperparameters)
    assert str(error.value) == message


def test_a_fractional_int_hyperparameter_is_named_with_what_it_must_be():
    with pytest.raises(HyperparameterError) as error:
        create_solver("ga", sphere, box(2), seed=0, popsize=4, maxiter=1, hyperparameters={"elite_count": 1.5})
    assert str(error.value) == "hyperparameter 'elite_count' of ga must be an integer, got 1.5"


def test_an_unknown_hyperparameter_lists_the_valid_ones():
    with pytest.raises(HyperparameterError) as error:
        create_solver("pso", sphere, box(2), seed=0, popsize=4, maxiter=1, hyperparameters={"w": 1})
    assert str(error.value).endswith("valid: w0, w_decay, c1, c2, vmax_fraction")
    bare = AlgorithmInfo(name="bare", label="bare", reference="-", year=2000, hyperparameters=(),
                         uses_paper_bounds=False)
    with pytest.raises(HyperparameterError, match=r"unknown hyperparameter 'w' for bare; valid: \(none\)$"):
        validate_hyperparameters(bare, {"w": 1})


def test_a_cross_field_limit_names_the_algorithm_and_the_value():
    with pytest.raises(HyperparameterError) as error:
        create_solver("ga", sphere, box(2), seed=0, popsize=4, maxiter=1, hyperparameters={"elite_count": 4})
    assert str(error.value) == "hyperparameter 'elite_count' of ga must be below popsize (4), got 4"


def test_count_seed_and_bounds_messages_give_the_limit_and_what_was_got():
    with pytest.raises(TypeError, match=r"^popsize must be an integer, got float 10.5$"):
        create_solver("pso", sphere, box(2), seed=0, popsize=10.5, maxiter=5)
    with pytest.raises(ValueError, match=r"^maxiter of pso must be at least 1, got 0$"):
        create_solver("pso", sphere, box(2), seed=0, popsize=10, maxiter=0)
    with pytest.raises(ValueError, match=r"^seed must be a non-negative integer, got -1$"):
        create_solver("pso", sphere, box(2), seed=-1, popsize=10, maxiter=5)
    with pytest.raises(TypeError, match=r"^seed must be an int or a numpy.random.Generator, got str$"):
        create_solver("pso", sphere, box(2), seed="1", popsize=10, maxiter=5)
    with pytest.raises(ValueError, match=r"^bounds row 1 must have low < high, got \[3, 2\]$"):
        create_solver("pso", sphere, [[0.0, 1.0], [3.0, 2.0]], seed=0, popsize=10, maxiter=5)
