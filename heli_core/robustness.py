"""A robustness sweep: one controller on many draws of the rig's uncertain parts (issue 25, item 6).

Each draw perturbs what a real rig does not know exactly: the body's mass (a scale of the mass
scenario's kind), each propeller's K_f, the reverse-thrust factor, the motor lag, whether the
angles come from the encoders and the noise on the angles read; the controller stays as tuned. Per draw: RMSE, IACS, bounded,
the fraction of samples a rotor was saturated, and the total variation of the propellers' forces
per second (N/s: how much the control chatters). The summary: the fraction bounded and the RMSE
quantiles of the bounded draws. Draws are seeded: the same seed gives the same sweep.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from .errors import FieldError
from .options import ModelOptions
from .scenarios import Scenario, get_scenario
from .simulate import SimulationResult, simulate

MAX_DRAWS = 10_000
QUANTILES = (0.1, 0.5, 0.9)


class RobustnessError(FieldError):
    """A bad sweep setting (draws, seed, ranges); names the field."""


@dataclass(frozen=True)
class Ranges:
    """What each draw varies, uniformly in [low, high] (encoders: the probability they are on)."""

    mass_scale: tuple[float, float] = (0.9, 1.1)  # body mass M_h, as the mass scenarios scale it
    rotor_gain: tuple[float, float] = (0.9, 1.1)  # each propeller's K_f, drawn apart
    reverse_thrust_factor: tuple[float, float] = (0.5, 1.0)
    motor_time_constant: tuple[float, float] = (0.0, 0.05)  # [s]
    encoders: float = 0.5  # needs a sampled controller; ignored (never on) for a continuous one
    # [rad] std of the noise on the angles read (about 1.3 counts of a 4096-count encoder at most);
    # drawn from a second Generator, so the other parts' draws stay those of a sweep without it
    measurement_noise: tuple[float, float] = (0.0, 0.002)

    def check(self) -> "Ranges":
        for name in ("mass_scale", "rotor_gain", "reverse_thrust_factor", "motor_time_constant", "measurement_noise"):
            low, high = getattr(self, name)
            if not low <= high:
                raise RobustnessError(name, f"low must not exceed high, got [{low:g}, {high:g}]")
        if not 0.0 <= self.encoders <= 1.0:
            raise RobustnessError("encoders", f"must be a probability in [0, 1], got {self.encoders!r}")
        return self


@dataclass(frozen=True)
class Draw:
    """One draw and what the controller did on it."""

    index: int
    mass_scale: float
    rotor_gain_front: float
    rotor_gain_back: float
    reverse_thrust_factor: float
    motor_time_constant: float
    encoders: bool
    measurement_noise: float = 0.0  # [rad], seeded by the draw's index (noise_seed)
    rmse: float = float("nan")
    iacs: float = float("nan")
    bounded: bool = False
    saturated: float = float("nan")  # the larger of the two rotors' saturated fractions
    force_variation: float = float("nan")  # [N/s] sum over both propellers of |dF| over the run, / T

    def options(self, base: ModelOptions) -> ModelOptions:
        """The base options with this draw's actuator and sensing parts."""
        changes: dict[str, Any] = {"rotor_gain_front": self.rotor_gain_front, "rotor_gain_back": self.rotor_gain_back,
                                   "reverse_thrust_factor": self.reverse_thrust_factor}
        if base.sampled:
            changes["motor_time_constant"] = self.motor_time_constant
            changes["sensing"] = "encoders" if self.encoders else "exact"
            changes["measurement_noise"] = self.measurement_noise
            changes["noise_seed"] = self.index
        return replace(base, **changes)


@dataclass(frozen=True)
class Sweep:
    """Every draw, and the summary of the bounded ones."""

    draws: tuple[Draw, ...]
    scenario: str
    seed: int
    quantiles: dict[str, float] = field(default_factory=dict)

    @property
    def bounded_fraction(self) -> float:
        return sum(d.bounded for d in self.draws) / len(self.draws)

    def to_dict(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "seed": self.seed, "draws": [asdict(d) for d in self.draws],
                "bounded_fraction": self.bounded_fraction, "rmse_quantiles": self.quantiles}


def draw_variations(draws: int, seed: int, ranges: Ranges = Ranges()) -> list[Draw]:
    """``draws`` seeded draws (one numpy Generator, the parts drawn in a fixed order per draw; the
    noise levels from a second one, seeded from the same seed)."""
    if isinstance(draws, bool) or not isinstance(draws, int) or not 1 <= draws <= MAX_DRAWS:
        raise RobustnessError("draws", f"must be an integer from 1 to {MAX_DRAWS}, got {draws!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise RobustnessError("seed", f"must be an integer of at least 0, got {seed!r}")
    ranges = ranges.check()
    rng = np.random.default_rng(seed)
    noise_rng = np.random.default_rng([seed, 1])
    out = []
    for index in range(draws):
        out.append(Draw(index=index, mass_scale=float(rng.uniform(*ranges.mass_scale)),
                        rotor_gain_front=float(rng.uniform(*ranges.rotor_gain)),
                        rotor_gain_back=float(rng.uniform(*ranges.rotor_gain)),
                        reverse_thrust_factor=float(rng.uniform(*ranges.reverse_thrust_factor)),
                        motor_time_constant=float(rng.uniform(*ranges.motor_time_constant)),
                        encoders=bool(rng.uniform() < ranges.encoders),
                        measurement_noise=float(noise_rng.uniform(*ranges.measurement_noise))))
    return out


def force_variation(result: SimulationResult) -> float:
    """[N/s] the total variation of both propellers' forces over the run, / T: how much the
    control chatters (the samples before a divergence only)."""
    front, back = result.series["F_f_rotor"], result.series["F_b_rotor"]
    finite = np.isfinite(front) & np.isfinite(back)
    return float((np.sum(np.abs(np.diff(front[finite]))) + np.sum(np.abs(np.diff(back[finite])))) / result.t_end)


def run_draw(params: Any, draw: Draw, base: ModelOptions, scenario: str = "nominal",
             controller: str = "fuzzy") -> Draw:
    """One draw simulated: the scenario with its mass scaled by the draw's, the draw's options."""
    scen = get_scenario(scenario)
    varied = Scenario(f"{scen.name} (draw {draw.index})", scen.label, scen.description,
                      mass_scale=scen.mass_scale * draw.mass_scale, disturbances=scen.disturbances)
    res = simulate(params, varied, draw.options(base), controller=controller)
    return replace(draw, rmse=float(res.rmse), iacs=float(res.iacs), bounded=not res.diverged,
                   saturated=float(max(res.actuators.saturated_front, res.actuators.saturated_back)),
                   force_variation=force_variation(res))


def robustness_sweep(params: Any, base: ModelOptions, draws: int = 200, seed: int = 0, scenario: str = "nominal",
                     controller: str = "fuzzy", ranges: Ranges = Ranges(),
                     progress: Callable[[int, int], None] | None = None) -> Sweep:
    """Every draw of draw_variations run (``progress(done, total)`` after each)."""
    planned = draw_variations(draws, seed, ranges)
    done = []
    for draw in planned:
        done.append(run_draw(params, draw, base, scenario, controller))
        if progress is not None:
            progress(len(done), len(planned))
    bounded = [d.rmse for d in done if d.bounded]
    quantiles = ({f"p{round(100 * q)}": float(v) for q, v in zip(QUANTILES, np.quantile(bounded, QUANTILES))}
                 if bounded else {})
    return Sweep(draws=tuple(done), scenario=scenario, seed=seed, quantiles=quantiles)
