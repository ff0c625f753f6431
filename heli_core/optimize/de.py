"""Differential evolution, DE/rand/1/bin.

R. Storn and K. Price, "Differential evolution - a simple and efficient heuristic for
global optimization over continuous spaces", Journal of Global Optimization 11 (1997),
pp. 341-359. For each target x_i (section 2 of the paper):

    mutation:   v_i = x_r1 + F (x_r2 - x_r3),  r1, r2, r3 distinct and != i   (eq. 1)
    crossover:  u_ij = v_ij if rand_j <= CR or j == jrand_i, else x_ij        (eq. 2)
    selection:  x_i <- u_i if f(u_i) <= f(x_i)

with F = 0.5 and CR = 0.9 by default (the paper recommends F in [0.5, 1], CR 0.1 or 0.9).

Choices: trial vectors are clipped to the bounds (the paper has no bound handling);
a trial that ties its target replaces it (as in the paper, "<="). Needs popsize >= 4.
"""

from __future__ import annotations

import numpy as np

from .base import AlgorithmInfo, HyperParameter, Solver, uniform_population


def distinct_partners(rng: np.random.Generator, n: int, count: int) -> np.ndarray:
    """(n, count) indices: row i holds `count` distinct members, none of them i."""
    keys = rng.random((n, n))
    np.fill_diagonal(keys, np.inf)
    return np.argsort(keys, axis=1)[:, :count]


def rand1_mutation(population: np.ndarray, partners: np.ndarray, F: float) -> np.ndarray:
    """v_i = x_r1 + F (x_r2 - x_r3) for partners[i] = (r1, r2, r3)."""
    r1, r2, r3 = partners[:, 0], partners[:, 1], partners[:, 2]
    return population[r1] + F * (population[r2] - population[r3])


def binomial_crossover(
    target: np.ndarray, mutant: np.ndarray, uniforms: np.ndarray, jrand: np.ndarray, CR: float
) -> np.ndarray:
    """u_ij = mutant_ij where uniforms_ij <= CR or j == jrand_i, else target_ij."""
    take_mutant = uniforms <= CR
    take_mutant[np.arange(target.shape[0]), jrand] = True
    return np.where(take_mutant, mutant, target)


class DESolver(Solver):
    info = AlgorithmInfo(
        name="de",
        label="DE",
        reference="R. Storn, K. Price, Differential evolution - a simple and efficient "
        "heuristic for global optimization over continuous spaces, J. Global Optimization "
        "11 (1997) 341-359",
        year=1997,
        hyperparameters=(
            HyperParameter("F", "float", 0.5, 0.0, 2.0, "differential weight"),
            HyperParameter("CR", "float", 0.9, 0.0, 1.0, "crossover probability"),
        ),
        uses_paper_bounds=False,
        min_popsize=4,
    )
    state_fields = ("population", "costs")
    race_safe = True
    race_rule = "races each trial against its target's cost: a trial above it is rejected"

    def _initialize(self) -> np.ndarray:
        self.population = uniform_population(self.rng, self.low, self.high, self.popsize)
        self.costs = self.evaluate(self.population)
        return self.costs

    def _step(self) -> np.ndarray:
        n = self.popsize
        partners = distinct_partners(self.rng, n, 3)
        mutant = rand1_mutation(self.population, partners, self.hp["F"])
        uniforms = self.rng.random((n, self.dim))
        jrand = self.rng.integers(0, self.dim, size=n)
        trial = binomial_crossover(self.population, mutant, uniforms, jrand, self.hp["CR"])
        trial = np.clip(trial, self.low, self.high)
        trial_costs = self.evaluate(trial, self.costs)
        accept = trial_costs <= self.costs
        self.population = np.where(accept[:, None], trial, self.population)
        self.costs = np.where(accept, trial_costs, self.costs)
        return self.costs
