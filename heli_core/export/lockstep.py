"""The exported controller flown in closed loop on HeliTune's own plant, one sample at a time, beside
the kernel's run of the same controller: the proof that the export is the controller that was tuned.

``run_lockstep`` plays the rig: it reads the plant as the sensors would (measurement noise, encoder
counts), hands the readings and the references to the controller under test, applies its commanded
forces through the rotors (reverse factor, gains, the motor lag) and integrates the plant between
samples, all with the kernel's own functions (heli_core.kernel.plant, .scenario, .loop). The kernel's
recorded run of the same parameters is then compared output by output, and its RMSE and IACS with
those the lockstep run accumulates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np

from .. import kernel as K
from ..kernel.loop import noise_sample
from ..kernel.plant import apply_limits, plant_rk4_lagged_step, plant_rk4_step
from ..options import ModelOptions
from ..simulate import pack, simulate
from .config import sampled_options
from .controller import Outputs

# controller output -> the kernel's recorded signal it must equal: the commanded forces (F_f, F_b),
# and rotor_front, rotor_back, the propellers' forces the lockstep's plant makes of them (the
# reverse factor, the gains, then the motor lag's state: the kernel's F_f_rotor, F_b_rotor)
COMPARED_SIGNALS = {"v1": "v1", "v2": "v2", "u1": "u1", "u2": "u2", "theta_d": "theta_d",
                    "f_front_demand": "F_f_demand", "f_back_demand": "F_b_demand", "f_front": "F_f",
                    "f_back": "F_b", "rotor_front": "F_f_rotor", "rotor_back": "F_b_rotor"}


class Controller(Protocol):
    def reset(self) -> None: ...

    def step(self, angles: Sequence[float] | None = None, rates: Sequence[float] | None = None,
             references: Sequence[float] = (0.0, 0.0, 0.0, 0.0), counts: Sequence[int] | None = None) -> Outputs: ...

    @property
    def weights(self) -> list[float]: ...

    @property
    def integrals(self) -> list[float]: ...


@dataclass
class LockstepRun:
    """What the controller under test did, sample by sample, and the figures of the run."""

    outputs: dict[str, np.ndarray]  # each compared output, one value per sample
    states: np.ndarray  # (samples, 21 or 3) the adaptive weights (or PID integrals) at each sample, before it
    rmse: float
    iacs: float
    diverged: bool
    samples: int


@dataclass
class LockstepComparison:
    """The largest relative difference of each compared output, and the figures of both runs."""

    max_relative: dict[str, float]
    rmse: tuple[float, float]  # (lockstep, kernel)
    iacs: tuple[float, float]
    samples: tuple[int, int]

    @property
    def worst(self) -> float:
        return max(self.max_relative.values())

    @property
    def figures_equal(self) -> bool:
        return self.rmse[0] == self.rmse[1] and self.iacs[0] == self.iacs[1] and self.samples[0] == self.samples[1]


def _diverged(y: np.ndarray, states: Sequence[float], limit: float) -> bool:
    """kernel.loop._diverged on the plant's states and the controller's."""
    for v in (*y[:6], *states):
        if not math.isfinite(v):
            return True
    if abs(y[K.Y_EPS]) > limit or abs(y[K.Y_PSI]) > limit:
        return True
    return any(abs(v) > K.WEIGHT_LIMIT for v in states)


def run_lockstep(controller: Controller, options: ModelOptions, scenario: str, kind: str) -> LockstepRun:
    """Fly ``controller`` (of kind "fuzzy" or "pid") on the plant of ``scenario`` under ``options``
    (made sampled: config.sampled_options) from rest to t_final."""
    options = sampled_options(options)
    packed = pack(scenario, options, kind)
    opt, plant, dist_start, dist_mag = packed.opt, packed.plant, packed.dist_start, packed.dist_mag
    dt = float(opt[K.OPT_DT])
    n = int(opt[K.OPT_N_STEPS])
    substeps = max(1, int(opt[K.OPT_SUBSTEPS]))
    h = dt / substeps
    sigma = float(opt[K.OPT_NOISE])
    seed = float(opt[K.OPT_NOISE_SEED])
    encoders = opt[K.OPT_ENCODERS] > 0.5
    sensing = encoders or opt[K.OPT_RATE_FILTERED] > 0.5 or sigma > 0.0
    lagged = opt[K.OPT_MOTOR_LAG] > 0.5
    limits = opt[K.OPT_ROTOR_LIMITS_ON] > 0.5
    reverse, gain_front, gain_back = opt[K.OPT_REVERSE_FACTOR], opt[K.OPT_GAIN_FRONT], opt[K.OPT_GAIN_BACK]
    quanta = (opt[K.OPT_Q_EPS], opt[K.OPT_Q_THETA], opt[K.OPT_Q_PSI])
    y = np.zeros(K.Y_CTRL)
    forces = np.zeros(2)
    controller.reset()
    recorded: dict[str, list[float]] = {name: [] for name in COMPARED_SIGNALS}
    states: list[list[float]] = []
    sum_sq = 0.0
    iacs = 0.0
    samples = 0
    diverged = False
    t_end = n * dt
    for k in range(n + 1):
        t = k * dt
        truth = (y[K.Y_EPS], y[K.Y_THETA], y[K.Y_PSI])
        read = list(truth)
        if sigma > 0.0:
            read = [a + sigma * noise_sample(seed, k, axis) for axis, a in enumerate(truth)]
        counts = None
        if encoders:
            counts = [int(math.floor(a / q + 0.5)) for a, q in zip(read, quanta)]
            read = [math.floor(a / q + 0.5) * q for a, q in zip(read, quanta)]
        states.append(controller.weights if kind == "fuzzy" else controller.integrals)
        o = controller.step(angles=read, rates=(y[K.Y_DEPS], y[K.Y_DTHETA], y[K.Y_DPSI]),
                            references=K.reference(t, opt), counts=counts)
        if limits:  # the propellers: a reversed rotor's share, each rotor's gain (the kernel's own function)
            front, back = K.propeller_forces(o.f_front, o.f_back, reverse, gain_front, gain_back)
            u1, u2 = front + back, front - back
        else:
            front, back = o.f_front, o.f_back
            u1, u2 = o.u1, o.u2
        propellers = {"rotor_front": forces[0] if lagged else front, "rotor_back": forces[1] if lagged else back}
        for name in COMPARED_SIGNALS:
            recorded[name].append(propellers[name] if name in propellers else getattr(o, name))
        if sensing:  # kernel.loop.true_errors: each error less its measurement error
            e_eps = o.e_eps - (read[0] - truth[0])
            e_theta = o.e_theta - (read[1] - truth[1])
            e_psi = o.e_psi - (read[2] - truth[2])
        else:
            e_eps, e_theta, e_psi = o.e_eps, o.e_theta, o.e_psi
        sum_sq += e_eps ** 2 + e_theta ** 2 + e_psi ** 2
        samples += 1
        if k == n:
            break
        iacs += (abs(o.v1) + abs(o.v2) + abs(o.u2)) * dt
        if lagged:
            c_front, c_back = 0.5 * (u1 + u2), 0.5 * (u1 - u2)
            for m in range(substeps):
                plant_rk4_lagged_step(y, forces, t + m * h, h, c_front, c_back, plant, opt, dist_start, dist_mag)
                apply_limits(y, opt)
        else:
            for m in range(substeps):
                plant_rk4_step(y, t + m * h, h, u1, u2, plant, opt, dist_start, dist_mag)
                apply_limits(y, opt)
        if _diverged(y, controller.weights if kind == "fuzzy" else controller.integrals,
                     opt[K.OPT_DIVERGENCE_ANGLE]):
            diverged = True
            t_end = (k + 1) * dt
            break
    rmse = K.DIVERGED_COST * (2.0 - t_end / (n * dt)) if diverged else math.sqrt(sum_sq / samples)
    return LockstepRun({name: np.array(v) for name, v in recorded.items()}, np.array(states), rmse, iacs,
                       diverged, samples)


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max(|b|, 1e-300) over the samples (0 where both are the same, NaN included)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    if same.all():
        return 0.0
    diff = np.abs(a - b) / np.maximum(np.abs(b), 1e-300)
    return float(np.max(np.where(same, 0.0, np.nan_to_num(diff, nan=np.inf))))


def compare_with_kernel(run: LockstepRun, params: Any, options: ModelOptions, scenario: str,
                        kind: str) -> LockstepComparison:
    """The lockstep run against the kernel's recorded run (every sample) of the same parameters."""
    ref = simulate(params, scenario, sampled_options(options), kind)
    rows = ref.time.shape[0]
    if rows != run.samples:
        return LockstepComparison({"samples": math.inf}, (run.rmse, ref.rmse), (run.iacs, ref.iacs),
                                  (run.samples, rows))
    diffs = {name: relative_difference(run.outputs[name], ref.series[signal])
             for name, signal in COMPARED_SIGNALS.items()}
    state_names = ([f"W_{axis}_{r}" for axis in ("eps", "psi", "theta") for r in ("NL", "NM", "NS", "Z", "PS", "PM", "PL")]
                   if kind == "fuzzy" else ["I_eps", "I_psi", "I_theta"])
    kernel_states = np.column_stack([ref.series[name] for name in state_names])
    diffs["states"] = relative_difference(run.states, kernel_states)
    return LockstepComparison(diffs, (run.rmse, ref.rmse), (run.iacs, ref.iacs), (run.samples, rows))
