"""Modified PSO (MPSO): PSO whose particles each carry their own, adapting search box.

M. Naderi, M. J. Blondin, B. Rezaie, "Optimizing an adaptive fuzzy logic controller of
a 3-DOF helicopter with a modified PSO algorithm" (section 4 and Fig. 2), after
M. Naderi et al. 2020 ("Designing ...") and K. Salahshour et al. 2019, whose full
texts were not available; the description below is what the helicopter paper says,
made precise where it is not.

Between elimination phases MPSO is the PSO of `pso.py` (w0 = 1, w <- 0.98 w, c1 = c2 = 2,
velocity clamp, absorbing walls), except that particle i is confined to its own box
[low_i, high_i] (per dimension) instead of the global bounds, and its velocity clamp is
`vmax_fraction` (15 %) of its own box width. Boxes start as the given bounds.

Every `elimination_period` iterations (e_p = 40), after that iteration's PSO move and
evaluation:

(a) Box update, per particle and per dimension, from the particle's current position x
    in its box [low, high] of width W, with saturation s (0.9) and one unit
    u = (1 - s) * (initial range width):
    - upper bound: if x > low + s W (x in the top 10 % of the box) the bound grows to
      high + u, otherwise it shrinks to high - u;
    - lower bound: if x < high - s W (x in the bottom 10 %) it grows to low - u,
      otherwise it shrinks to low + u.
    The paper's example ([-1, 1], s = 90 %: bounds move to 0.9 / 1.1 and -1.1 / -0.9)
    fixes the rule's shape but not the unit's reference (0.1 there is (1 - s) times the
    bound's magnitude, or the half range); we take (1 - s) times the initial range width,
    which also moves bounds that start at 0 (every lower bound of the paper's Table 4).
    A box never gets narrower than `min_width_fraction` (default 0.1 = one unit) times
    the initial width: a box that would, is re-centred on the middle of the proposed box
    with exactly that width, so low < high always.
    With `grow_beyond_initial` = 1 (default; "it eliminates the need for specifying the
    exact boundaries") boxes may leave the initial bounds; with 0 they are kept inside.
(b) Elimination: the floor(e_t * popsize) particles (e_t = 75 %) with the highest cost at
    their current position (ties: the later index is worse), never all of them, are
    replaced by new particles uniform in their own new boxes, with random velocities; their
    pbest is reset to the new position. The new particles are evaluated at once (one
    extra objective call on those rows, counted in nfev). gbest, the best point ever
    evaluated, is kept.

Survivors may lie outside their shrunk box until their next move clips them, so no
position is ever evaluated outside its particle's box at the time of evaluation.
`particle_bounds` exposes the boxes as a (popsize, dim, 2) array.
"""

from __future__ import annotations

import numpy as np

from .base import AlgorithmInfo, HyperParameter, sort_stable
from .pso import PSO_HYPERPARAMETERS, PSOSolver


def update_particle_bounds(
    position: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    initial_low: np.ndarray,
    initial_high: np.ndarray,
    *,
    saturation: float,
    min_width_fraction: float,
    grow_beyond_initial: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """MPSO's box update (a): returns the new (low, high), both shaped like `position`."""
    initial_width = initial_high - initial_low
    unit = (1.0 - saturation) * initial_width
    width = high - low
    upper_saturated = position > low + saturation * width
    lower_saturated = position < high - saturation * width
    new_high = high + np.where(upper_saturated, unit, -unit)
    new_low = low + np.where(lower_saturated, -unit, unit)
    if not grow_beyond_initial:
        new_low = np.maximum(new_low, initial_low)
        new_high = np.minimum(new_high, initial_high)
    min_width = min_width_fraction * initial_width
    too_narrow = new_high - new_low < min_width
    centre = 0.5 * (new_low + new_high)
    if not grow_beyond_initial:
        centre = np.clip(centre, initial_low + 0.5 * min_width, initial_high - 0.5 * min_width)
    new_low = np.where(too_narrow, centre - 0.5 * min_width, new_low)
    new_high = np.where(too_narrow, centre + 0.5 * min_width, new_high)
    return new_low, new_high


def worst_particles(costs: np.ndarray, fraction: float) -> np.ndarray:
    """Indices of the floor(fraction * n) highest costs (at most n - 1), worst first."""
    n = costs.shape[0]
    count = min(int(np.floor(fraction * n + 1e-9)), n - 1)
    if count <= 0:
        return np.empty(0, dtype=int)
    return sort_stable(costs)[::-1][:count]


class MPSOSolver(PSOSolver):
    """PSO with per-particle adaptive boxes and periodic elimination of the worst particles."""

    info = AlgorithmInfo(
        name="mpso",
        label="MPSO",
        reference="M. Naderi et al. 2020 and K. Salahshour et al. 2019, as described in "
        "M. Naderi, M. J. Blondin, B. Rezaie, Optimizing an adaptive fuzzy logic controller "
        "of a 3-DOF helicopter with a modified PSO algorithm, section 4",
        year=2020,
        hyperparameters=PSO_HYPERPARAMETERS
        + (
            HyperParameter(
                "elimination_period", "int", 40, 1, 100_000,
                "e_p: iterations between box updates and eliminations",
            ),
            HyperParameter(
                "elimination_fraction", "float", 0.75, 0.0, 0.99,
                "e_t: fraction of the swarm (worst first) replaced at each elimination",
            ),
            HyperParameter(
                "saturation", "float", 0.9, 0.5, 0.99,
                "position beyond this fraction of its box makes the bound grow; "
                "one unit of bound motion is (1 - saturation) of the initial range",
            ),
            HyperParameter(
                "min_width_fraction", "float", 0.1, 1e-6, 1.0,
                "narrowest box, as a fraction of the initial range",
            ),
            HyperParameter(
                "grow_beyond_initial", "int", 1, 0, 1,
                "1: boxes may grow beyond the initial bounds; 0: kept inside them",
            ),
        ),
        uses_paper_bounds=True,
        min_popsize=2,
    )
    state_fields = PSOSolver.state_fields + ("particle_low", "particle_high")
    race_rule = ("races each particle against its personal best, except in an elimination iteration "
                 "(the worst particles are ranked by their exact costs) and for the new particles "
                 "(their costs become personal bests as they are)")

    @property
    def particle_bounds(self) -> np.ndarray:
        """(popsize, dim, 2): each particle's current [low, high]."""
        if getattr(self, "particle_low", None) is None:
            return np.broadcast_to(self.bounds, (self.popsize, self.dim, 2)).copy()
        return np.stack([self.particle_low, self.particle_high], axis=-1)

    def _particle_box(self) -> tuple[np.ndarray, np.ndarray]:
        return self.particle_low, self.particle_high

    def _initialize(self) -> np.ndarray:
        self.particle_low = np.tile(self.low, (self.popsize, 1))
        self.particle_high = np.tile(self.high, (self.popsize, 1))
        return super()._initialize()

    def _eliminates(self) -> bool:
        """Whether the iteration about to run ends with the box update and elimination."""
        return (self.iteration + 1) % self.hp["elimination_period"] == 0

    def _race_thresholds(self) -> np.ndarray | None:
        return None if self._eliminates() else self.pbest_cost

    def _population_is_bound(self) -> bool:
        return False if self._eliminates_done else super()._population_is_bound()

    def _step(self) -> np.ndarray:
        self._eliminates_done = self._eliminates()
        super()._step()
        if self._eliminates_done:
            self._update_boxes_and_eliminate()
        return self.costs

    def _update_boxes_and_eliminate(self) -> None:
        self.particle_low, self.particle_high = update_particle_bounds(
            self.x,
            self.particle_low,
            self.particle_high,
            self.low,
            self.high,
            saturation=self.hp["saturation"],
            min_width_fraction=self.hp["min_width_fraction"],
            grow_beyond_initial=bool(self.hp["grow_beyond_initial"]),
        )
        worst = worst_particles(self.costs, self.hp["elimination_fraction"])
        if worst.size == 0:
            return
        new_x, new_v = self._random_particles(
            self.particle_low[worst], self.particle_high[worst], worst.size
        )
        new_costs = self.evaluate(new_x)
        self.x, self.v, self.costs = self.x.copy(), self.v.copy(), self.costs.copy()
        self.pbest_x, self.pbest_cost = self.pbest_x.copy(), self.pbest_cost.copy()
        self.x[worst], self.v[worst], self.costs[worst] = new_x, new_v, new_costs
        self.pbest_x[worst], self.pbest_cost[worst] = new_x, new_costs
