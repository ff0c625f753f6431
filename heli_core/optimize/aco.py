"""Ant colony optimization for continuous domains, ACO_R.

K. Socha and M. Dorigo, "Ant colony optimization for continuous domains", European
Journal of Operational Research 185 (2008), pp. 1155-1173, section 3. The pheromone is
an archive of the k best solutions s_1..s_k, sorted by cost. Each ant

1. picks one archive solution l with probability p_l = w_l / sum(w), where
   w_l = exp(-(l - 1)^2 / (2 q^2 k^2)) / (q k sqrt(2 pi))                  (eq. 8)
   (one choice per ant for all dimensions, as in the paper);
2. samples every dimension i from the Gaussian N(s_l^i, sigma_l^i) with
   sigma_l^i = xi * sum_e |s_e^i - s_l^i| / (k - 1)                        (eq. 9).

The popsize ants' solutions join the archive and the worst are dropped to keep k.

Defaults: q = 1e-4 and xi = 0.85, the values Socha & Dorigo recommend;
with so small a q nearly every ant samples around the best solution. Choices: the
number of ants per iteration is popsize (the paper uses m = 2, but the campaign gives
every algorithm popsize evaluations per iteration); the archive size k is popsize
unless `archive_size` says otherwise (0 means popsize; the initial archive is k random
solutions); samples are clipped to the bounds.
"""

from __future__ import annotations

import numpy as np

from .base import (
    AlgorithmInfo,
    HyperParameter,
    Solver,
    sort_stable,
    uniform_population,
)


def kernel_weights(k: int, q: float) -> np.ndarray:
    """Selection probabilities p_l of the k ranked archive members (eq. 8, normalised)."""
    rank = np.arange(k, dtype=float)
    weights = np.exp(-(rank**2) / (2.0 * (q * k) ** 2))
    return weights / weights.sum()


def kernel_widths(archive: np.ndarray, xi: float) -> np.ndarray:
    """sigma_l^i for every archive member l and dimension i (eq. 9)."""
    k = archive.shape[0]
    spread = np.abs(archive[None, :, :] - archive[:, None, :]).sum(axis=1)
    return xi * spread / (k - 1)


class ACOSolver(Solver):
    info = AlgorithmInfo(
        name="aco",
        label="ACO_R",
        reference="K. Socha, M. Dorigo, Ant colony optimization for continuous domains, "
        "European Journal of Operational Research 185 (2008) 1155-1173",
        year=2008,
        hyperparameters=(
            HyperParameter(
                "archive_size", "int", 0, 0, 10_000, "k, solutions kept; 0 means popsize"
            ),
            HyperParameter(
                "q", "float", 1e-4, 1e-6, 10.0,
                "locality: small q favours the best-ranked solutions",
            ),
            HyperParameter(
                "xi", "float", 0.85, 1e-3, 10.0,
                "speed of convergence: scale of the sampling widths",
            ),
        ),
        uses_paper_bounds=True,
        min_popsize=2,
    )
    state_fields = ("archive", "archive_costs")
    race_safe = True
    race_rule = ("races every sample against the archive's k-th cost: a sample above it cannot enter "
                 "the archive (ties keep the old member)")

    @property
    def archive_size(self) -> int:
        return self.hp["archive_size"] or self.popsize

    def _check_configuration(self) -> None:
        self._require(self.hp["archive_size"] != 1, "archive_size", "be 0 (popsize) or at least 2")

    def _initialize(self) -> np.ndarray:
        archive = uniform_population(self.rng, self.low, self.high, self.archive_size)
        costs = self.evaluate(archive)
        order = sort_stable(costs)
        self.archive, self.archive_costs = archive[order], costs[order]
        return self.archive_costs

    def _step(self) -> np.ndarray:
        k = self.archive_size
        chosen = self.rng.choice(k, size=self.popsize, p=kernel_weights(k, self.hp["q"]))
        widths = kernel_widths(self.archive, self.hp["xi"])[chosen]
        noise = self.rng.standard_normal((self.popsize, self.dim))
        samples = np.clip(self.archive[chosen] + widths * noise, self.low, self.high)
        sample_costs = self.evaluate(samples, self.archive_costs[-1])
        pool_x = np.concatenate([self.archive, samples])
        pool_cost = np.concatenate([self.archive_costs, sample_costs])
        order = sort_stable(pool_cost)[:k]
        self.archive, self.archive_costs = pool_x[order], pool_cost[order]
        return self.archive_costs
