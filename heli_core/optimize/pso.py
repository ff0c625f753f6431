"""Particle swarm optimization with a decaying inertia weight.

J. Kennedy and R. Eberhart, "Particle swarm optimization", Proc. IEEE International
Conference on Neural Networks, 1995, pp. 1942-1948; the inertia weight w is from
Y. Shi and R. Eberhart, "A modified particle swarm optimizer", IEEE World Congress on
Computational Intelligence, 1998, pp. 69-73. This is eq. 2-3 of the helicopter paper:

    v_i <- w v_i + c1 r1 (pbest_i - x_i) + c2 r2 (gbest - x_i)
    x_i <- x_i + v_i

with r1, r2 ~ U(0, 1) drawn per particle and per dimension.

Settings (the paper's, section 5): w0 = 1, w multiplied by 0.98 after every iteration
(geometric: iteration t uses w0 * 0.98**(t - 1)), c1 = c2 = 2.

Choices the papers leave open:
- Initial velocities are uniform in [-v_max, v_max] ("initialized randomly").
- Velocities are clamped to v_max = 15 % of the search range in each dimension.
- Positions are clipped to the bounds with absorbing walls: a velocity component that
  carried its particle through a wall is set to zero (`base.clip_absorbing`).
- gbest is the best point evaluated so far.
"""

from __future__ import annotations

import numpy as np

from .base import AlgorithmInfo, HyperParameter, Solver, clip_absorbing, uniform_population

PSO_HYPERPARAMETERS = (
    HyperParameter("w0", "float", 1.0, 0.0, 2.0, "initial inertia weight"),
    HyperParameter("w_decay", "float", 0.98, 0.5, 1.0, "inertia weight factor per iteration"),
    HyperParameter("c1", "float", 2.0, 0.0, 4.0, "cognitive acceleration (toward pbest)"),
    HyperParameter("c2", "float", 2.0, 0.0, 4.0, "social acceleration (toward gbest)"),
    HyperParameter(
        "vmax_fraction", "float", 0.15, 0.01, 1.0, "velocity clamp as a fraction of the range"
    ),
)


class PSOSolver(Solver):
    """Global-best PSO; subclasses may give each particle its own box via `_particle_box`."""

    info = AlgorithmInfo(
        name="pso",
        label="PSO",
        reference="J. Kennedy, R. Eberhart, Particle swarm optimization, Proc. ICNN 1995, "
        "pp. 1942-1948 (inertia weight: Y. Shi, R. Eberhart, 1998)",
        year=1995,
        hyperparameters=PSO_HYPERPARAMETERS,
        uses_paper_bounds=False,
        min_popsize=2,
    )
    state_fields = ("x", "v", "costs", "pbest_x", "pbest_cost")
    race_safe = True
    race_rule = ("races each particle against its personal best: a cost above it changes neither "
                 "the personal nor the global best")

    def _particle_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The box each particle is confined to, broadcastable to (popsize, dim)."""
        return self.low, self.high

    def _max_velocity(self, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        return self.hp["vmax_fraction"] * (high - low)

    def inertia(self, iteration: int) -> float:
        """w for iteration `iteration` (1-based): w0 * w_decay**(iteration - 1)."""
        return self.hp["w0"] * self.hp["w_decay"] ** (iteration - 1)

    def _random_particles(
        self, low: np.ndarray, high: np.ndarray, n: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """New particles uniform in their boxes with velocities uniform in +-v_max."""
        position = uniform_population(self.rng, low, high, n)
        v_max = self._max_velocity(low, high)
        velocity = self.rng.uniform(-v_max, v_max, size=position.shape)
        return position, velocity

    def _initialize(self) -> np.ndarray:
        low, high = self._particle_box()
        self.x, self.v = self._random_particles(low, high, self.popsize)
        self.costs = self.evaluate(self.x)
        self.pbest_x = self.x.copy()
        self.pbest_cost = self.costs.copy()
        return self.costs

    def _race_thresholds(self) -> np.ndarray | None:
        """This iteration's thresholds: each particle's personal best."""
        return self.pbest_cost

    def _population_is_bound(self) -> bool:
        return bool(self._last_raced.any())

    def _step(self) -> np.ndarray:
        w = self.inertia(self.iteration + 1)
        c1, c2 = self.hp["c1"], self.hp["c2"]
        r1 = self.rng.random(self.x.shape)
        r2 = self.rng.random(self.x.shape)
        low, high = self._particle_box()
        v_max = self._max_velocity(low, high)
        velocity = w * self.v + c1 * r1 * (self.pbest_x - self.x) + c2 * r2 * (self.best_x - self.x)
        velocity = np.clip(velocity, -v_max, v_max)
        self.x, self.v = clip_absorbing(self.x + velocity, velocity, low, high)
        self.costs = self.evaluate(self.x, self._race_thresholds())
        improved = self.costs < self.pbest_cost
        self.pbest_x = np.where(improved[:, None], self.x, self.pbest_x)
        self.pbest_cost = np.where(improved, self.costs, self.pbest_cost)
        return self.costs
