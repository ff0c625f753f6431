"""Grey wolf optimizer.

S. Mirjalili, S. M. Mirjalili, A. Lewis, "Grey Wolf Optimizer", Advances in Engineering
Software 69 (2014), pp. 46-61. The pack follows its three best wolves alpha, beta and
delta (eqs. 3.1-3.7):

    A = 2 a r1 - a,  C = 2 r2,  D_L = |C x_L - x|,  X_L = x_L - A D_L   (L = alpha, beta, delta)
    x <- (X_alpha + X_beta + X_delta) / 3

with r1, r2 ~ U(0, 1) per wolf, leader and dimension, and a decreasing linearly from 2
toward 0 over the run: iteration t (1-based) uses a = a_initial (1 - (t - 1) / maxiter),
as in the authors' reference code (a = 2 - l * 2 / Max_iter, l = 0, 1, ...).

Choices: alpha, beta and delta are the three best points evaluated so far ("we save the
first three best solutions obtained so far"); positions are clipped to the bounds.
"""

from __future__ import annotations

import numpy as np

from .base import AlgorithmInfo, HyperParameter, Solver, sort_stable, uniform_population


class GWOSolver(Solver):
    info = AlgorithmInfo(
        name="gwo",
        label="GWO",
        reference="S. Mirjalili, S. M. Mirjalili, A. Lewis, Grey Wolf Optimizer, Advances in "
        "Engineering Software 69 (2014) 46-61",
        year=2014,
        hyperparameters=(
            HyperParameter(
                "a_initial", "float", 2.0, 0.0, 4.0,
                "initial value of a, decreased linearly to 0 over the run",
            ),
        ),
        uses_paper_bounds=False,
        min_popsize=3,
    )
    state_fields = ("wolves", "costs", "leaders", "leader_costs")
    race_safe = True
    race_rule = ("races every wolf against the third leader's cost: a wolf above it cannot enter the "
                 "three leaders (ties keep the old leader)")

    def _population_is_bound(self) -> bool:
        return bool(self._last_raced.any())

    def _initialize(self) -> np.ndarray:
        self.wolves = uniform_population(self.rng, self.low, self.high, self.popsize)
        self.costs = self.evaluate(self.wolves)
        order = sort_stable(self.costs)[:3]
        self.leaders, self.leader_costs = self.wolves[order].copy(), self.costs[order].copy()
        return self.costs

    def _step(self) -> np.ndarray:
        a = self.hp["a_initial"] * (1.0 - self.iteration / self.maxiter)
        n, d = self.wolves.shape
        r1 = self.rng.random((3, n, d))
        r2 = self.rng.random((3, n, d))
        A = 2.0 * a * r1 - a
        C = 2.0 * r2
        leaders = self.leaders[:, None, :]
        distance = np.abs(C * leaders - self.wolves[None])
        self.wolves = np.clip(np.mean(leaders - A * distance, axis=0), self.low, self.high)
        self.costs = self.evaluate(self.wolves, self.leader_costs[-1])
        pool_x = np.concatenate([self.leaders, self.wolves])
        pool_cost = np.concatenate([self.leader_costs, self.costs])
        order = sort_stable(pool_cost)[:3]
        self.leaders, self.leader_costs = pool_x[order], pool_cost[order]
        return self.costs
