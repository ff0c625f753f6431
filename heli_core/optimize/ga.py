"""Real-coded genetic algorithm.

Z. Michalewicz, "Genetic Algorithms + Data Structures = Evolution Programs", 3rd ed.,
Springer, 1996, chapter 6 (floating-point representation). Operators:

- Selection: tournament of `tournament_size` individuals drawn with replacement; the
  lowest cost wins (the book uses roulette selection; tournaments are scale-free and
  work with any sign of cost).
- Whole arithmetical crossover (section 6.2): with probability `crossover_rate` a pair of
  parents x, y gives  a x + (1 - a) y  and  (1 - a) x + a y,  a ~ U(0, 1) per pair;
  otherwise the children are copies of the parents.
- Non-uniform mutation (section 6.2): each gene mutates with probability
  `mutation_rate`, to  x + Delta(t, high - x)  or  x - Delta(t, x - low)  (a fair coin),
  with Delta(t, y) = y (1 - r^((1 - t / T)^b)), r ~ U(0, 1), T = maxiter and
  b = `nonuniformity` (5 in the book): wide steps early, fine ones late.
- Elitism: the `elite_count` best individuals pass to the next generation unchanged
  (and are not re-evaluated); the other popsize - elite_count are children.

Both operators keep children inside the bounds by construction (crossover is a convex
combination, mutation moves toward a bound by at most the distance to it); the final
clip only guards against floating-point rounding.
"""

from __future__ import annotations

import numpy as np

from .base import AlgorithmInfo, HyperParameter, Solver, sort_stable, uniform_population


def non_uniform_mutation(
    genes: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    mutate: np.ndarray,
    upward: np.ndarray,
    r: np.ndarray,
    progress: float,
    nonuniformity: float,
) -> np.ndarray:
    """Michalewicz's non-uniform mutation with its random draws given (progress = t / T)."""
    shrink = 1.0 - r ** ((1.0 - progress) ** nonuniformity)
    step = np.where(upward, (high - genes) * shrink, -(genes - low) * shrink)
    return np.where(mutate, genes + step, genes)


class GASolver(Solver):
    info = AlgorithmInfo(
        name="ga",
        label="GA (real-coded)",
        reference="Z. Michalewicz, Genetic Algorithms + Data Structures = Evolution Programs, "
        "3rd ed., Springer, 1996",
        year=1996,
        hyperparameters=(
            HyperParameter("tournament_size", "int", 2, 1, 16, "individuals per tournament"),
            HyperParameter(
                "crossover_rate", "float", 0.9, 0.0, 1.0, "probability a pair is recombined"
            ),
            HyperParameter("mutation_rate", "float", 0.1, 0.0, 1.0, "probability per gene"),
            HyperParameter(
                "nonuniformity", "float", 5.0, 0.0, 20.0,
                "b: how fast mutation steps shrink over the run",
            ),
            HyperParameter("elite_count", "int", 2, 0, 1000, "best individuals kept as they are"),
        ),
        uses_paper_bounds=False,
        min_popsize=2,
    )
    state_fields = ("population", "costs")
    race_rule = "does not race: tournaments compare the exact costs of any two individuals"

    def _check_configuration(self) -> None:
        self._require(
            self.hp["elite_count"] < self.popsize, "elite_count", f"be below popsize ({self.popsize})"
        )

    def _initialize(self) -> np.ndarray:
        self.population = uniform_population(self.rng, self.low, self.high, self.popsize)
        self.costs = self.evaluate(self.population)
        return self.costs

    def _tournament(self, count: int) -> np.ndarray:
        entrants = self.rng.integers(0, self.popsize, size=(count, self.hp["tournament_size"]))
        winners = np.argmin(self.costs[entrants], axis=1)
        return entrants[np.arange(count), winners]

    def _children(self, count: int) -> np.ndarray:
        pairs = (count + 1) // 2
        parents = self.population[self._tournament(2 * pairs)]
        x, y = parents[0::2], parents[1::2]
        a = self.rng.random((pairs, 1))
        crossed = self.rng.random((pairs, 1)) < self.hp["crossover_rate"]
        first = np.where(crossed, a * x + (1.0 - a) * y, x)
        second = np.where(crossed, (1.0 - a) * x + a * y, y)
        children = np.concatenate([first, second])[:count]
        shape = children.shape
        mutated = non_uniform_mutation(
            children,
            self.low,
            self.high,
            mutate=self.rng.random(shape) < self.hp["mutation_rate"],
            upward=self.rng.random(shape) < 0.5,
            r=self.rng.random(shape),
            progress=(self.iteration + 1) / self.maxiter,
            nonuniformity=self.hp["nonuniformity"],
        )
        return np.clip(mutated, self.low, self.high)  # only floating-point rounding can leave

    def _step(self) -> np.ndarray:
        elite = sort_stable(self.costs)[: self.hp["elite_count"]]
        children = self._children(self.popsize - elite.size)
        child_costs = self.evaluate(children)
        self.population = np.concatenate([self.population[elite], children])
        self.costs = np.concatenate([self.costs[elite], child_costs])
        return self.costs
