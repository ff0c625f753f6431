"""Imperialist competitive algorithm.

E. Atashpaz-Gargari and C. Lucas, "Imperialist competitive algorithm: an algorithm for
optimization inspired by imperialistic competition", IEEE Congress on Evolutionary
Computation (CEC 2007), pp. 4661-4667.

Initial empires: the `n_imperialists` best of popsize random countries become
imperialists; the others (colonies) are dealt out at random in proportion to the
imperialists' normalised power, p_n = |C_n / sum_i C_i| with C_n = c_n - max_i c_i
(eqs. 1-3), each empire receiving at least one colony (largest-remainder rounding).

Each iteration ("decade"):
1. Assimilation: every colony moves toward its imperialist,
   x <- x + beta * U(0, 1)^d * (imperialist - x), beta = 2 (the paper: x ~ U(0, beta d),
   beta > 1). The paper's deviation angle theta has no unique generalisation beyond two
   dimensions; the independent per-dimension factors, as in the authors' own code,
   provide the deviation instead.
2. Revolution: each colony is, with probability `revolution_rate`, replaced by a random
   country (uniform in the bounds), as in the authors' code.
3. The moved colonies are evaluated (clipped to the bounds first); an empire whose best
   colony beats its imperialist swaps their roles.
4. Total cost of an empire: TC_n = c(imperialist_n) + zeta * mean(c(colonies_n)),
   zeta = 0.1 (eq. 4).
5. Imperialistic competition: the weakest colony of the weakest empire (highest TC) goes
   to the empire with the largest D = P - U(0, 1), P_n = |NTC_n / sum NTC|,
   NTC_n = TC_n - max_i TC_i (eqs. 5-7).
6. An empire left without colonies collapses: its imperialist becomes a colony of that
   winner.
With one empire left, assimilation and revolution continue until maxiter.

`mean_cost` is the mean over all countries; each iteration evaluates the colonies only.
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


def colony_counts(imperialist_costs: np.ndarray, n_colonies: int) -> np.ndarray:
    """Colonies per empire: one each, the rest in proportion to normalised power."""
    n_empires = imperialist_costs.size
    power = np.abs(imperialist_costs - imperialist_costs.max())
    share = power / power.sum() if power.sum() > 0 else np.full(n_empires, 1.0 / n_empires)
    spare = n_colonies - n_empires
    exact = share * spare
    counts = np.floor(exact).astype(int)
    remainder_order = sort_stable(-(exact - counts))
    counts[remainder_order[: spare - counts.sum()]] += 1
    return counts + 1


class ICASolver(Solver):
    info = AlgorithmInfo(
        name="ica",
        label="ICA",
        reference="E. Atashpaz-Gargari, C. Lucas, Imperialist competitive algorithm: an "
        "algorithm for optimization inspired by imperialistic competition, IEEE CEC 2007, "
        "pp. 4661-4667",
        year=2007,
        hyperparameters=(
            HyperParameter("n_imperialists", "int", 3, 1, 1000, "initial number of empires"),
            HyperParameter("beta", "float", 2.0, 0.0, 4.0, "assimilation coefficient"),
            HyperParameter(
                "revolution_rate", "float", 0.3, 0.0, 1.0,
                "probability a colony is replaced by a random country",
            ),
            HyperParameter(
                "zeta", "float", 0.1, 0.0, 1.0, "weight of the colonies in an empire's cost"
            ),
        ),
        uses_paper_bounds=True,
        min_popsize=2,
    )
    state_fields = ("countries", "costs", "empire_of", "imperialists")
    race_rule = "does not race: an empire's total cost is its colonies' mean, which reads every exact cost"

    def _check_configuration(self) -> None:
        most = self.popsize // 2
        self._require(
            self.hp["n_imperialists"] <= most, "n_imperialists",
            f"be at most popsize / 2 ({most}) so that every empire starts with a colony",
        )

    def _initialize(self) -> np.ndarray:
        self.countries = uniform_population(self.rng, self.low, self.high, self.popsize)
        self.costs = self.evaluate(self.countries)
        order = sort_stable(self.costs)
        n_empires = self.hp["n_imperialists"]
        self.imperialists = order[:n_empires].copy()
        colonies = self.rng.permutation(order[n_empires:])
        counts = colony_counts(self.costs[self.imperialists], colonies.size)
        self.empire_of = np.empty(self.popsize, dtype=int)
        self.empire_of[self.imperialists] = np.arange(n_empires)
        self.empire_of[colonies] = np.repeat(np.arange(n_empires), counts)
        return self.costs

    def _colony_mask(self) -> np.ndarray:
        mask = np.ones(self.popsize, dtype=bool)
        mask[self.imperialists[self.imperialists >= 0]] = False
        return mask

    def _step(self) -> np.ndarray:
        is_colony = self._colony_mask()
        leader = self.countries[self.imperialists[self.empire_of]]
        pull = self.rng.random(self.countries.shape)
        moved = self.countries + self.hp["beta"] * pull * (leader - self.countries)
        revolt = self.rng.random(self.popsize) < self.hp["revolution_rate"]
        random_countries = uniform_population(self.rng, self.low, self.high, self.popsize)
        moved = np.clip(np.where(revolt[:, None], random_countries, moved), self.low, self.high)

        self.countries, self.costs = self.countries.copy(), self.costs.copy()
        self.countries[is_colony] = moved[is_colony]
        self.costs[is_colony] = self.evaluate(moved[is_colony])
        self._exchange_with_best_colonies()
        self._compete()
        return self.costs

    def _members(self, empire: int) -> np.ndarray:
        """Colony indices of `empire` (its imperialist excluded)."""
        members = np.flatnonzero(self.empire_of == empire)
        return members[members != self.imperialists[empire]]

    def _exchange_with_best_colonies(self) -> None:
        for empire in np.flatnonzero(self.imperialists >= 0):
            colonies = self._members(empire)
            if colonies.size == 0:
                continue
            best = colonies[np.argmin(self.costs[colonies])]
            if self.costs[best] < self.costs[self.imperialists[empire]]:
                self.imperialists[empire] = best

    def _total_costs(self, alive: np.ndarray) -> np.ndarray:
        totals = np.empty(alive.size)
        for slot, empire in enumerate(alive):
            colonies = self._members(empire)
            colony_term = self.costs[colonies].mean() if colonies.size else 0.0
            totals[slot] = self.costs[self.imperialists[empire]] + self.hp["zeta"] * colony_term
        return totals

    def _compete(self) -> None:
        alive = np.flatnonzero(self.imperialists >= 0)
        if alive.size < 2:
            return
        totals = self._total_costs(alive)
        normalised = np.abs(totals - totals.max())
        if normalised.sum() > 0:
            possession = normalised / normalised.sum()
        else:
            possession = np.full(alive.size, 1.0 / alive.size)
        winner = alive[np.argmax(possession - self.rng.random(alive.size))]
        weakest = alive[np.argmax(totals)]
        colonies = self._members(weakest)
        if colonies.size:
            self.empire_of[colonies[np.argmax(self.costs[colonies])]] = winner
        if self._members(weakest).size == 0 and winner != weakest:
            self.empire_of[self.imperialists[weakest]] = winner
            self.imperialists[weakest] = -1
