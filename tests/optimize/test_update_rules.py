"""One iteration of each algorithm against its published update rule, and the invariants of
acceptance and tie-breaking that `make mutants` found unchecked.

A step is replayed from a copy of the solver's seeded Generator: the draws are taken in the
order the module's docstring gives them and the rule is written out from the paper's
equations (quoted in each module's docstring), so the test fails if a sign, a factor, an
iteration index or the shape of a draw changes.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from optimizer_benchmarks import Recorder, box, rastrigin, sphere

from heli_core.optimize import REGISTRY, create_solver
from heli_core.optimize.aco import kernel_weights, kernel_widths
from heli_core.optimize.ica import colony_counts

ALGORITHMS = sorted(REGISTRY)

# the arrays each algorithm carries, as (positions, their costs)
CARRIED = {
    "aco": [("archive", "archive_costs")],
    "bat": [("x", "costs")],
    "de": [("population", "costs")],
    "ga": [("population", "costs")],
    "gwo": [("wolves", "costs"), ("leaders", "leader_costs")],
    "ica": [("countries", "costs")],
    "mpso": [("x", "costs"), ("pbest_x", "pbest_cost")],
    "pso": [("x", "costs"), ("pbest_x", "pbest_cost")],
}


def constant(X: np.ndarray) -> np.ndarray:
    """A plateau (as the controller cost's finite failure penalty is): every point ties."""
    return np.full(X.shape[0], 3.0)


def test_every_algorithm_is_listed():
    assert set(CARRIED) == set(REGISTRY)


@pytest.mark.parametrize("name", ALGORITHMS)
def test_carried_costs_are_the_costs_of_the_carried_points(name):
    """No algorithm may keep a point with another point's cost (that would fake its progress)."""
    solver = create_solver(name, rastrigin, box(3), seed=4, popsize=8, maxiter=12,
                           hyperparameters={"elimination_period": 3} if name == "mpso" else {})
    for report in solver:
        for points, costs in CARRIED[name]:
            np.testing.assert_allclose(getattr(solver, costs), rastrigin(getattr(solver, points)), rtol=1e-12)
        assert report.mean_cost == pytest.approx(np.mean(getattr(solver, CARRIED[name][0][1])))


@pytest.mark.parametrize("name", ALGORITHMS)
def test_on_a_plateau_the_best_point_is_the_first_one_found(name):
    """A tie never replaces the best point: best_x does not wander across a penalty plateau."""
    recorder = Recorder(constant)
    solver = create_solver(name, recorder, box(3), seed=1, popsize=8, maxiter=4)
    list(solver)
    np.testing.assert_array_equal(solver.result().x, recorder.calls[0][0])


# ------------------------------------------------------------------ Bat (Yang 2010)


def test_one_bat_step_follows_yangs_equations():
    hp = {"f_min": 0.5, "f_max": 1.5, "alpha": 0.8, "gamma": 0.7, "initial_loudness": 0.9,
          "initial_pulse_rate": 0.5, "local_search_scale": 0.1}
    recorder = Recorder(rastrigin)
    solver = create_solver("bat", recorder, box(3), seed=6, popsize=16, maxiter=3, hyperparameters=hp)
    next(solver)
    x, v, costs = solver.x.copy(), solver.v.copy(), solver.costs.copy()
    loudness, pulse_rate, best = solver.loudness.copy(), solver.pulse_rate.copy(), solver.best_x.copy()
    rng = copy.deepcopy(solver.rng)
    low, high = solver.low, solver.high
    n = x.shape[0]

    frequency = hp["f_min"] + (hp["f_max"] - hp["f_min"]) * rng.random(n)  # eq. 2
    velocity = v + (best - x) * frequency[:, None]  # eq. 3, toward the best
    moved = x + velocity  # eq. 4
    hit_wall = (moved < low) | (moved > high)
    expected = np.clip(moved, low, high)
    local = rng.random(n) > pulse_rate  # local search around the best
    step = hp["local_search_scale"] * (high - low) * loudness.mean()
    walk = np.clip(best + rng.uniform(-1.0, 1.0, size=x.shape) * step, low, high)
    expected[local] = walk[local]

    next(solver)
    candidate = recorder.calls[-1]
    np.testing.assert_allclose(candidate, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(solver.v, np.where(hit_wall, 0.0, velocity), rtol=1e-12, atol=1e-12)
    candidate_costs = recorder.costs[-1]
    accept = (candidate_costs <= costs) & (rng.random(n) < loudness)
    assert local.any() and not local.all() and accept.any() and not accept.all()
    np.testing.assert_array_equal(solver.x, np.where(accept[:, None], candidate, x))
    np.testing.assert_array_equal(solver.costs, np.where(accept, candidate_costs, costs))
    np.testing.assert_allclose(solver.loudness, np.where(accept, 0.8 * loudness, loudness))  # eq. 6
    grown = 0.5 * (1.0 - np.exp(-0.7 * 2))  # r^0 (1 - exp(-gamma t)) at t = 2
    np.testing.assert_allclose(solver.pulse_rate, np.where(accept, grown, pulse_rate))


def test_a_loud_bat_takes_a_candidate_that_ties_its_cost():
    """Acceptance is f(candidate) <= f(x_i): with A > every draw, every bat moves on a plateau."""
    recorder = Recorder(constant)
    solver = create_solver("bat", recorder, box(3), seed=2, popsize=6, maxiter=3,
                           hyperparameters={"initial_loudness": 2.0, "alpha": 0.9})
    list(solver)
    np.testing.assert_array_equal(solver.x, recorder.calls[-1])
    np.testing.assert_allclose(solver.loudness, 2.0 * 0.9**3)


def test_a_fixed_frequency_is_allowed_and_f_min_above_f_max_is_refused_with_the_limit():
    create_solver("bat", sphere, box(2), seed=0, popsize=4, maxiter=1,
                  hyperparameters={"f_min": 1.0, "f_max": 1.0})
    with pytest.raises(ValueError, match=r"'f_min' of bat must not exceed f_max \(1.5\), got 2"):
        create_solver("bat", sphere, box(2), seed=0, popsize=4, maxiter=1,
                      hyperparameters={"f_min": 2.0, "f_max": 1.5})


# ------------------------------------------------------------------ DE, PSO: ties


def test_a_de_trial_that_ties_its_target_replaces_it():
    recorder = Recorder(constant)
    solver = create_solver("de", recorder, box(3), seed=0, popsize=6, maxiter=1)
    next(solver)
    np.testing.assert_array_equal(solver.population, recorder.calls[1])


def test_a_pso_pbest_is_kept_when_a_later_position_only_ties_it():
    recorder = Recorder(constant)
    solver = create_solver("pso", recorder, box(3), seed=0, popsize=6, maxiter=3)
    list(solver)
    np.testing.assert_array_equal(solver.pbest_x, recorder.calls[0])
    assert not np.array_equal(solver.x, recorder.calls[0])


def test_pso_iteration_t_moves_with_inertia_w0_times_decay_to_the_t_minus_1():
    """With c1 = c2 = 0 the update is v <- w v: iteration 2 scales iteration 1's velocity by
    w0 * w_decay and iteration 3 by w0 * w_decay**2 (Shi & Eberhart's decaying weight)."""
    solver = create_solver("pso", sphere, box(4, 100.0), seed=3, popsize=10, maxiter=3,
                           hyperparameters={"c1": 0.0, "c2": 0.0, "w0": 0.9, "w_decay": 0.5,
                                            "vmax_fraction": 0.01})
    velocities = [next(solver) and solver.v.copy() for _ in range(3)]
    for t in (2, 3):
        free = velocities[t - 1] != 0  # not stopped by a wall
        assert free.mean() > 0.9
        np.testing.assert_allclose(velocities[t - 1][free], 0.9 * 0.5 ** (t - 1) * velocities[t - 2][free])


# ------------------------------------------------------------------ ACO_R (Socha & Dorigo 2008)


def test_each_ant_samples_around_its_own_archive_member():
    recorder = Recorder(rastrigin)
    solver = create_solver("aco", recorder, box(3), seed=8, popsize=12, maxiter=2,
                           hyperparameters={"q": 0.5, "xi": 0.85})
    next(solver)
    archive = solver.archive.copy()
    rng = copy.deepcopy(solver.rng)
    chosen = rng.choice(12, size=12, p=kernel_weights(12, 0.5))  # eq. 8, one member per ant
    noise = rng.standard_normal((12, 3))
    expected = np.clip(archive[chosen] + kernel_widths(archive, 0.85)[chosen] * noise, solver.low, solver.high)
    next(solver)
    assert np.unique(chosen).size > 3
    np.testing.assert_allclose(recorder.calls[-1], expected, rtol=1e-12)


def test_archive_size_one_is_refused_with_the_limit():
    with pytest.raises(ValueError, match=r"'archive_size' of aco must be 0 \(popsize\) or at least 2, got 1"):
        create_solver("aco", sphere, box(2), seed=0, popsize=4, maxiter=1, hyperparameters={"archive_size": 1})


# ------------------------------------------------------------------ GA


def test_ga_children_of_parents_on_the_bounds_stay_on_the_bounds():
    """a x + (1 - a) x can round one ulp past x; a population sitting on the walls must not
    produce a child outside them."""
    bounds = np.array([[1.7, 2.5], [-2.9, -1.0], [0.1, 5.3], [-4.0, 1.7]])
    corner = np.array([1.7, -2.9, 5.3, 1.7])  # values where the rounding goes both ways
    recorder = Recorder(sphere)
    solver = create_solver("ga", recorder, bounds, seed=0, popsize=40, maxiter=20,
                           hyperparameters={"crossover_rate": 1.0, "mutation_rate": 0.0, "elite_count": 0})
    next(solver)
    solver.population = np.tile(corner, (40, 1))
    solver.costs = sphere(solver.population)
    list(solver)
    children = np.concatenate(recorder.calls[2:])
    assert np.all(children >= bounds[:, 0]) and np.all(children <= bounds[:, 1])
    np.testing.assert_allclose(children, np.broadcast_to(corner, children.shape), rtol=1e-15)


# ------------------------------------------------------------------ ICA (Atashpaz-Gargari & Lucas 2007)


def _ica_with_empires(costs, empire_of, imperialists, seed=0):
    """An ICA solver whose countries' costs and empires are set by hand."""
    n = len(costs)
    solver = create_solver("ica", lambda X: np.zeros(len(X)), box(1), seed=seed, popsize=n, maxiter=5,
                           hyperparameters={"n_imperialists": len(imperialists), "zeta": 0.1})
    next(solver)
    solver.costs = np.array(costs, dtype=float)
    solver.empire_of = np.array(empire_of)
    solver.imperialists = np.array(imperialists)
    return solver


# Country 0 leads empire 0 (an index 0 must count as alive). Empire 2 is the weakest; its worst
# colony is country 8, not its first colony 6.
COSTS = [1.0, 3.0, 5.0, 2.0, 2.0, 4.0, 7.0, 6.0, 9.0]
EMPIRE_OF = [0, 0, 0, 1, 1, 1, 2, 2, 2]
IMPERIALISTS = [0, 4, 7]


def test_total_cost_of_an_empire_is_eq_4():
    solver = _ica_with_empires(COSTS, EMPIRE_OF, IMPERIALISTS)
    # TC = c(imperialist) + zeta mean(c(colonies)): 1 + 0.1 * 4, 2 + 0.1 * 3, 6 + 0.1 * 8
    np.testing.assert_allclose(solver._total_costs(np.arange(3)), [1.4, 2.3, 6.8])


@pytest.mark.parametrize("scale", [1.0, 2.0**-6])
def test_competition_gives_the_weakest_colony_to_the_largest_p_minus_u(scale):
    """P_n = |NTC_n / sum NTC|, NTC = TC - max TC (eqs. 5-7); D = P - U(0, 1), one draw per
    empire. Scaling every cost by a positive factor changes no decision."""
    possession = np.array([5.4, 4.5, 0.0]) / 9.9
    winners = []
    for seed in range(30):
        solver = _ica_with_empires(np.array(COSTS) * scale, EMPIRE_OF, IMPERIALISTS)
        solver.rng = np.random.default_rng(seed)
        winner = int(np.argmax(possession - np.random.default_rng(seed).random(3)))
        solver._compete()
        expected = np.array(EMPIRE_OF)
        expected[8] = winner
        np.testing.assert_array_equal(solver.empire_of, expected)
        np.testing.assert_array_equal(solver.imperialists, IMPERIALISTS)
        winners.append(winner)
    assert {0, 1} <= set(winners)  # the draw matters: the most powerful empire does not always win


def test_competition_between_equal_empires_is_a_fair_draw():
    winners = set()
    for seed in range(20):
        solver = _ica_with_empires([2.0] * 6, [0, 0, 1, 1, 2, 2], [0, 2, 4])
        solver.rng = np.random.default_rng(seed)
        winner = int(np.argmax(np.full(3, 1 / 3) - np.random.default_rng(seed).random(3)))
        solver._compete()
        assert solver.empire_of[1] == winner  # the weakest (ties: the first) loses its colony
        winners.add(winner)
    assert winners == {0, 1, 2}


def test_a_colony_better_than_its_imperialist_takes_its_place_a_tie_does_not():
    # empire 0: colony 2 beats imperialist 0; empire 1: its only colony 4 beats imperialist 5;
    # empire 2: colony 6 only ties imperialist 7
    solver = _ica_with_empires([3.0, 4.0, 1.0, 5.0, 0.5, 2.0, 6.0, 6.0],
                               [0, 0, 0, 0, 1, 1, 2, 2], [0, 5, 7])
    solver._exchange_with_best_colonies()
    np.testing.assert_array_equal(solver.imperialists, [2, 4, 7])


def test_colony_counts_do_not_depend_on_the_scale_of_the_costs():
    costs = np.array([1.0, 2.0, 4.0])
    np.testing.assert_array_equal(colony_counts(costs * 2.0**-6, 12), colony_counts(costs, 12))


def test_too_many_imperialists_is_refused_with_the_limit():
    with pytest.raises(ValueError, match=r"'n_imperialists' of ica must be at most popsize / 2 \(5\) .*got 6"):
        create_solver("ica", sphere, box(2), seed=0, popsize=11, maxiter=1, hyperparameters={"n_imperialists": 6})
