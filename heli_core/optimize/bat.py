"""Bat algorithm.

X.-S. Yang, "A new metaheuristic bat-inspired algorithm", in Nature Inspired Cooperative
Strategies for Optimization (NICSO 2010), Studies in Computational Intelligence 284,
Springer, 2010, pp. 65-74. Each bat i has a position x_i, velocity v_i, loudness A_i
and pulse rate r_i. Per iteration t (section 3):

    f_i = f_min + (f_max - f_min) beta,  beta ~ U(0, 1)                 (eq. 2)
    v_i <- v_i + (x* - x_i) f_i                                         (eq. 3)
    candidate_i = x_i + v_i                                             (eq. 4)
    if rand > r_i:  candidate_i = x* + eps A_mean,  eps ~ U(-1, 1)^d    (local search)
    if f(candidate_i) <= f(x_i) and rand < A_i:
        x_i <- candidate_i,  A_i <- alpha A_i,  r_i <- r_i^0 (1 - exp(-gamma t))   (eq. 6)

with f in [0, 2] and alpha = gamma = 0.9 (the paper's values), x* the best point so far.

Choices where the paper is loose:
- eq. 3 prints (x_i - x*), which pushes bats away from the best for f > 0; Yang's
  reference code attracts them (its frequency is negative), so we write (x* - x_i).
- The local step eps A_mean is scaled by `local_search_scale` times the range in each
  dimension, so the algorithm does not depend on the units of the bounds. The paper's
  step is in absolute units on test domains about 10-20 wide; the default 0.05 (5 % of
  the range at A = 1) is of that order.
- Acceptance compares with the bat's own cost, as in Yang's code (the pseudo-code's
  comparison with the global best would freeze almost every bat).
- The velocity update always applies (x_i moves only on acceptance), as in Yang's code.
- Candidates are clipped to the bounds with absorbing walls (`base.clip_absorbing`).
- Initial loudness A^0 = 1 and pulse rate r^0 = 0.5 for every bat, initial velocity 0.
"""

from __future__ import annotations

import numpy as np

from .base import (
    AlgorithmInfo,
    HyperParameter,
    Solver,
    clip_absorbing,
    uniform_population,
)


class BatSolver(Solver):
    info = AlgorithmInfo(
        name="bat",
        label="Bat algorithm",
        reference="X.-S. Yang, A new metaheuristic bat-inspired algorithm, NICSO 2010, "
        "Studies in Computational Intelligence 284, Springer, 2010, pp. 65-74",
        year=2010,
        hyperparameters=(
            HyperParameter("f_min", "float", 0.0, 0.0, 10.0, "lowest pulse frequency"),
            HyperParameter("f_max", "float", 2.0, 0.0, 10.0, "highest pulse frequency"),
            HyperParameter("alpha", "float", 0.9, 0.0, 1.0, "loudness factor on success"),
            HyperParameter("gamma", "float", 0.9, 0.0, 10.0, "pulse-rate growth rate"),
            HyperParameter("initial_loudness", "float", 1.0, 0.0, 2.0, "A^0"),
            HyperParameter("initial_pulse_rate", "float", 0.5, 0.0, 1.0, "r^0"),
            HyperParameter(
                "local_search_scale", "float", 0.05, 0.0, 1.0,
                "local random-walk step, as a fraction of the range, times mean loudness",
            ),
        ),
        uses_paper_bounds=False,
        min_popsize=2,
    )
    state_fields = ("x", "v", "costs", "loudness", "pulse_rate")
    race_safe = True
    race_rule = ("races each candidate against its bat's current cost: a candidate above it is not "
                 "accepted, and the loudness draw happens either way")

    def _check_configuration(self) -> None:
        self._require(
            self.hp["f_min"] <= self.hp["f_max"], "f_min", f"not exceed f_max ({self.hp['f_max']:g})"
        )

    def _initialize(self) -> np.ndarray:
        self.x = uniform_population(self.rng, self.low, self.high, self.popsize)
        self.v = np.zeros_like(self.x)
        self.costs = self.evaluate(self.x)
        self.loudness = np.full(self.popsize, self.hp["initial_loudness"])
        self.pulse_rate = np.full(self.popsize, self.hp["initial_pulse_rate"])
        return self.costs

    def _step(self) -> np.ndarray:
        t = self.iteration + 1
        n, d = self.x.shape
        hp = self.hp
        frequency = hp["f_min"] + (hp["f_max"] - hp["f_min"]) * self.rng.random(n)
        velocity = self.v + (self.best_x - self.x) * frequency[:, None]
        candidate, self.v = clip_absorbing(self.x + velocity, velocity, self.low, self.high)

        local = self.rng.random(n) > self.pulse_rate
        step = hp["local_search_scale"] * self.width * np.mean(self.loudness)
        walk = self.best_x + self.rng.uniform(-1.0, 1.0, size=(n, d)) * step
        candidate = np.where(local[:, None], np.clip(walk, self.low, self.high), candidate)

        candidate_costs = self.evaluate(candidate, self.costs)
        accept = (candidate_costs <= self.costs) & (self.rng.random(n) < self.loudness)
        self.x = np.where(accept[:, None], candidate, self.x)
        self.costs = np.where(accept, candidate_costs, self.costs)
        self.loudness = np.where(accept, hp["alpha"] * self.loudness, self.loudness)
        grown_rate = hp["initial_pulse_rate"] * (1.0 - np.exp(-hp["gamma"] * t))
        self.pulse_rate = np.where(accept, grown_rate, self.pulse_rate)
        return self.costs
