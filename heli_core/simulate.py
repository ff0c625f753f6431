"""Public entry points of the simulation: one labelled run, a cost, a batch of costs.

``simulate`` returns a ``SimulationResult`` (time, named series, RMSE, IACS, divergence flag)
that serializes straight to the dashboard's plots. ``cost`` and ``batch_cost`` are the
optimizers' paths: they never raise on a diverging closed loop, they return a finite penalty
(kernel.DIVERGED_COST * (2 - t_fail / T), always above any non-diverged RMSE).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numba
import numpy as np

from . import compile_notice  # noqa: F401  (says so when a kernel compiles at run time)
from . import kernel as K
from .decision import N_PARAMS, PARAM_NAMES, PRESETS, ParameterError, RULE_LABELS, get_preset, validate_params, vector_from_dict
from .options import ModelOptions
from .params import NOMINAL_PLANT
from .pid import N_PID_PARAMS, PID_PARAM_NAMES, PID_PRESETS
from .scenarios import Scenario, get_scenario

CONTROLLERS = ("fuzzy", "pid")
ROLL_LIMITS_DEG = (-27.5, 30.0)
PID_PRESET_NAME = "pid_baseline"
PID_GAIN_LIMIT = 1e4  # any PID gain beyond this is refused

# human-readable labels of the recorded series, for plots
SERIES_LABELS: dict[str, str] = {
    "eps": "roll eps [rad]", "theta": "pitch theta [rad]", "psi": "yaw psi [rad]",
    "eps_d": "roll reference [rad]", "theta_d": "pitch reference theta_d [rad]",
    "psi_d": "yaw reference [rad]", "e_eps": "roll error [rad]", "e_theta": "pitch error [rad]",
    "e_psi": "yaw error [rad]", "v1": "v1 (roll control) [N]", "v2": "v2 (yaw control) [N]",
    "u1": "u1 = F_f + F_b demanded [N]", "u2": "u2 = F_f - F_b demanded (pitch control) [N]",
    "de_eps": "roll error rate [rad/s]", "de_theta": "pitch error rate [rad/s]",
    "de_psi": "yaw error rate [rad/s]", "F_f": "front rotor thrust commanded (the demand within the limits) [N]",
    "F_b": "back rotor thrust commanded (the demand within the limits) [N]", "F_f_demand": "front rotor thrust demanded [N]",
    "F_b_demand": "back rotor thrust demanded [N]", "u1_applied": "u1 applied [N]",
    "u2_applied": "u2 applied [N]",
    "eps_measured": "roll as the controller reads it [rad]", "theta_measured": "pitch as the controller reads it [rad]",
    "psi_measured": "yaw as the controller reads it [rad]",
    "deps_measured": "roll rate as the controller reads it [rad/s]",
    "dtheta_measured": "pitch rate as the controller reads it [rad/s]",
    "dpsi_measured": "yaw rate as the controller reads it [rad/s]",
    "F_f_rotor": "front rotor thrust the propeller gives (after the motor lag) [N]",
    "F_b_rotor": "back rotor thrust the propeller gives (after the motor lag) [N]",
}


@dataclass(frozen=True)
class PackedProblem:
    """Everything the kernel needs besides the controller coefficients."""

    plant: np.ndarray
    eta: np.ndarray
    opt: np.ndarray
    dist_start: np.ndarray
    dist_mag: np.ndarray


def pack(scenario: str | Scenario = "nominal", options: ModelOptions | None = None,
         controller: str = "fuzzy") -> PackedProblem:
    """Kernel arrays for a scenario and model options. The controller's eta_hat is nominal."""
    options = options or ModelOptions()
    scen = get_scenario(scenario)
    if controller not in CONTROLLERS:
        raise ParameterError("controller", f"must be one of {list(CONTROLLERS)}, got {controller!r}")
    plant = NOMINAL_PLANT.scaled(scen.mass_scale, options.mass_model, options.gravity_sign)
    opt = np.zeros(K.OPT_SIZE)
    opt[K.OPT_DT] = options.step
    opt[K.OPT_N_STEPS] = options.n_steps
    opt[K.OPT_REF_SHIFT] = options.reference_shift
    opt[K.OPT_REF_RATE] = options.reference_rate
    opt[K.OPT_PITCH_LIMIT] = math.radians(options.pitch_limit_deg)
    opt[K.OPT_ROLL_LIMIT_ON] = 1.0 if options.roll_limit else 0.0
    opt[K.OPT_ROLL_LOW] = math.radians(ROLL_LIMITS_DEG[0])
    opt[K.OPT_ROLL_HIGH] = math.radians(ROLL_LIMITS_DEG[1])
    opt[K.OPT_K_ROLE] = ("input_scaling", "output_gain", "robust_term").index(options.k_role)
    opt[K.OPT_PITCH_RATE_FILTERED] = 1.0 if options.pitch_rate_reference == "filtered" else 0.0
    opt[K.OPT_FILTER_BW] = options.pitch_filter_bandwidth
    opt[K.OPT_LYAP_Q] = options.lyapunov_q
    opt[K.OPT_RK4] = 1.0 if options.integrator == "rk4" else 0.0
    opt[K.OPT_DIVERGENCE_ANGLE] = options.divergence_angle
    opt[K.OPT_DIST_ANGLE] = 1.0 if options.disturbance_channel == "angle" else 0.0
    opt[K.OPT_CONTROLLER] = CONTROLLERS.index(controller)
    opt[K.OPT_ROTOR_LIMITS_ON] = 1.0 if options.rotor_limits else 0.0
    opt[K.OPT_F_MIN] = options.rotor_thrust_min
    opt[K.OPT_F_MAX] = options.rotor_thrust_max
    opt[K.OPT_ALLOCATION] = ("per_rotor", "collective_first").index(options.rotor_allocation)
    opt[K.OPT_REVERSE_FACTOR] = options.reverse_thrust_factor
    opt[K.OPT_PID_DERIVATIVE] = ("error", "measurement").index(options.pid_derivative)
    opt[K.OPT_PID_ANTI_WINDUP] = ("none", "conditional").index(options.pid_anti_windup)
    opt[K.OPT_ENCODERS] = 1.0 if options.sensing == "encoders" else 0.0
    opt[K.OPT_Q_EPS] = 2.0 * math.pi / options.encoder_counts_elevation
    opt[K.OPT_Q_THETA] = 2.0 * math.pi / options.encoder_counts_pitch
    opt[K.OPT_Q_PSI] = 2.0 * math.pi / options.encoder_counts_travel
    opt[K.OPT_RATE_FILTERED] = 1.0 if options.rate_estimate == "filtered_derivative" else 0.0
    opt[K.OPT_RATE_BW] = options.rate_filter_bandwidth
    opt[K.OPT_LEAKAGE] = options.adaptation_leakage
    opt[K.OPT_NOISE] = options.measurement_noise
    opt[K.OPT_NOISE_SEED] = float(options.noise_seed)
    opt[K.OPT_GAIN_FRONT] = options.rotor_gain_front
    opt[K.OPT_GAIN_BACK] = options.rotor_gain_back
    if options.motor_time_constant > 0.0:
        h = options.step / max(1, options.plant_substeps)  # the sampled loop's plant step
        opt[K.OPT_MOTOR_LAG] = 1.0
        opt[K.OPT_LAG_HALF] = math.exp(-0.5 * h / options.motor_time_constant)
        opt[K.OPT_LAG_FULL] = math.exp(-h / options.motor_time_constant)
    opt[K.OPT_SAMPLED] = 1.0 if options.sampled else 0.0
    opt[K.OPT_SUBSTEPS] = options.plant_substeps
    opt[K.OPT_REF_AMP_ROLL] = options.reference_amplitude_roll
    opt[K.OPT_REF_AMP_YAW] = options.reference_amplitude_yaw
    starts, mags = scen.disturbance_arrays()
    return PackedProblem(plant.to_array(), np.array(NOMINAL_PLANT.eta), opt, starts, mags)


@dataclass(frozen=True)
class ActuatorReport:
    """What the run asked of the rotors, over every sample (not only the recorded ones)."""

    peak_demand_front: float  # [N] max |F_f demanded|
    peak_demand_back: float  # [N] max |F_b demanded|
    saturated_front: float  # fraction of samples at which F_f was clipped
    saturated_back: float
    limits: tuple[float, float] | None  # [N] (F_min, F_max) when the rotor limits are on

    @property
    def peak_demand(self) -> float:
        """[N] the larger of both rotors' peak demanded thrust."""
        return max(self.peak_demand_front, self.peak_demand_back)

    def exceeds(self, limits: tuple[float, float]) -> bool:
        """Whether the demanded thrust ever left ``limits`` (F_min, F_max)."""
        return self.peak_demand > max(abs(limits[0]), abs(limits[1]))

    @classmethod
    def from_kernel(cls, res: np.ndarray, options: ModelOptions) -> "ActuatorReport":
        limits = (options.rotor_thrust_min, options.rotor_thrust_max) if options.rotor_limits else None
        return cls(float(res[K.RES_PEAK_FRONT]), float(res[K.RES_PEAK_BACK]), float(res[K.RES_SAT_FRONT]),
                   float(res[K.RES_SAT_BACK]), limits)

    def to_dict(self) -> dict[str, Any]:
        return {"peak_demand_front": self.peak_demand_front, "peak_demand_back": self.peak_demand_back,
                "peak_demand": self.peak_demand, "saturated_front": self.saturated_front,
                "saturated_back": self.saturated_back,
                "limits": list(self.limits) if self.limits else None}


@dataclass
class SimulationResult:
    """A labelled closed-loop run (like python-control's TimeResponseData)."""

    time: np.ndarray
    series: dict[str, np.ndarray]
    rmse: float
    iacs: float
    diverged: bool
    t_end: float
    controller: str
    scenario: str
    options: ModelOptions
    params: np.ndarray
    labels: dict[str, str] = field(default_factory=dict)
    actuators: ActuatorReport | None = None

    @property
    def cost(self) -> float:
        return self.rmse

    def downsample(self, n_points: int) -> "SimulationResult":
        """Evenly spaced samples (first and last kept); metrics stay those of the full run."""
        n = self.time.shape[0]
        if n_points < 2:
            raise ValueError(f"n_points must be at least 2, got {n_points}")
        if n_points >= n:
            return self
        idx = np.unique(np.linspace(0, n - 1, n_points).round().astype(int))
        return SimulationResult(self.time[idx], {k: v[idx] for k, v in self.series.items()},
                                self.rmse, self.iacs, self.diverged, self.t_end, self.controller,
                                self.scenario, self.options, self.params, self.labels, self.actuators)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: non-finite samples (a diverging run's last ones) become None."""
        def clean(a: np.ndarray) -> list:
            # one pass in numpy, not one isfinite per sample: Tune's 43 series x 1000 points
            # took 3.5 ms per request the Python way, 0.9 ms this way (bench/bench_simulate.py)
            finite = np.isfinite(a)
            if finite.all():
                return a.tolist()
            samples = a.astype(object)
            samples[~finite] = None
            return samples.tolist()
        return {
            "controller": self.controller, "scenario": self.scenario,
            "rmse": float(self.rmse), "iacs": float(self.iacs) if math.isfinite(self.iacs) else None,
            "diverged": bool(self.diverged), "t_end": float(self.t_end),
            "options": self.options.to_dict(), "params": [float(v) for v in self.params],
            "time": clean(self.time), "series": {k: clean(v) for k, v in self.series.items()},
            "labels": self.labels,
            "actuators": self.actuators.to_dict() if self.actuators else None,
        }


def resolve_params(params: np.ndarray | Mapping[str, float] | str, controller: str) -> np.ndarray:
    """Accept a preset name, a {name: value} dict or an array; validate for the controller."""
    if isinstance(params, str):
        own, other, other_kind = (PID_PRESETS, PRESETS, "fuzzy") if controller == "pid" else (PRESETS, PID_PRESETS, "pid")
        if params in other:
            raise ParameterError("preset", f"{params!r} is a {other_kind} preset: use controller {other_kind!r}, or "
                                           f"one of {', '.join(own)}")
        if params not in own:
            raise ParameterError("preset", f"unknown preset {params!r}; valid: {', '.join([*PRESETS, *PID_PRESETS])} "
                                           f"(the PID ones with controller 'pid')")
        if controller == "pid":
            return PID_PRESETS[params]["vector"].copy()
        return get_preset(params)
    if controller == "pid":
        if isinstance(params, Mapping):
            missing = [n for n in PID_PARAM_NAMES if n not in params]
            extra = sorted(set(params) - set(PID_PARAM_NAMES))
            if missing or extra:
                field = (missing or extra)[0]
                raise ParameterError(field, ("missing PID gain" if missing else "unknown PID gain")
                                     + "; valid names are " + ", ".join(PID_PARAM_NAMES))
            params = [params[n] for n in PID_PARAM_NAMES]
        try:
            arr = np.array(params, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise ParameterError("params", f"PID gains must be {N_PID_PARAMS} numbers") from None
        if arr.shape != (N_PID_PARAMS,):
            raise ParameterError("params", f"expected {N_PID_PARAMS} PID gains, got shape {arr.shape}")
        for name, value in zip(PID_PARAM_NAMES, arr):
            if not (math.isfinite(value) and 0.0 <= value <= PID_GAIN_LIMIT):
                raise ParameterError(name, f"must be between 0 and {PID_GAIN_LIMIT:g}, got {value}")
        return arr
    if isinstance(params, Mapping):
        return vector_from_dict(params)
    return validate_params(params)


def _coef(x: np.ndarray, packed: PackedProblem) -> np.ndarray:
    if packed.opt[K.OPT_CONTROLLER] == K.CONTROLLER_PID:
        return np.ascontiguousarray(x, dtype=np.float64)
    return K.pack_fuzzy_coef(np.ascontiguousarray(x, dtype=np.float64), packed.opt[K.OPT_LYAP_Q])


def _state_names(controller: str) -> list[str]:
    if controller == "pid":
        return ["I_eps", "I_psi", "I_theta"]
    return [f"W_{axis}_{r}" for axis in ("eps", "psi", "theta") for r in RULE_LABELS]


def simulate(params: np.ndarray | Mapping[str, float] | str, scenario: str | Scenario = "nominal",
             options: ModelOptions | None = None, controller: str = "fuzzy",
             max_points: int | None = None) -> SimulationResult:
    """Run the closed loop once and record every signal.

    ``max_points`` records only every k-th step (k = n_steps // (max_points - 1), last step
    kept), which is what a plot needs and much cheaper than recording all; RMSE and IACS are
    those of the full run either way.
    """
    options = options or ModelOptions()
    packed = pack(scenario, options, controller)
    x = resolve_params(params, controller)
    states = _state_names(controller)
    n = options.n_steps
    stride = 1
    if max_points is not None:
        if max_points < 2:
            raise ParameterError("points", f"must be at least 2, got {max_points}")
        stride = max(1, n // (max_points - 1))
    out = np.full((n // stride + 2, K.N_SIG + len(states)), np.nan)
    res = K.run_closed_loop(_coef(x, packed), packed.plant, packed.eta, packed.opt,
                            packed.dist_start, packed.dist_mag, True, out, stride)
    out = out[:int(res[K.RES_ROWS])]
    series = {name: out[:, i].copy() for i, name in enumerate(K.SIGNAL_NAMES) if name != "t"}
    for j, name in enumerate(states):
        series[name] = out[:, K.N_SIG + j].copy()
    return SimulationResult(
        time=out[:, K.SIG_T].copy(), series=series, rmse=float(res[0]), iacs=float(res[1]),
        diverged=bool(res[3]), t_end=float(res[4]), controller=controller,
        scenario=get_scenario(scenario).name, options=options, params=x,
        labels={k: SERIES_LABELS.get(k, k) for k in series},
        actuators=ActuatorReport.from_kernel(res, options),
    )


def cost(x: np.ndarray, scenario: str | Scenario = "nominal", options: ModelOptions | None = None,
         controller: str = "fuzzy") -> float:
    """RMSE of a 25-parameter vector (or 9 PID gains); finite: divergence gives the penalty."""
    packed = pack(scenario, options, controller)
    return float(K.closed_loop_cost(np.ascontiguousarray(x, dtype=np.float64), packed.plant, packed.eta,
                              packed.opt, packed.dist_start, packed.dist_mag))


def batch_cost(X: np.ndarray, scenario: str | Scenario = "nominal", options: ModelOptions | None = None,
               packed: PackedProblem | None = None, controller: str = "fuzzy") -> np.ndarray:
    """RMSE of every row of X (n, 25) (or (n, 9) PID gains), rows spread over the cores; the
    same numbers as cost()."""
    X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    packed = packed or pack(scenario, options, controller)
    width = N_PARAMS if packed.opt[K.OPT_CONTROLLER] == K.CONTROLLER_FUZZY else N_PID_PARAMS
    if X.shape[1] != width:
        raise ParameterError("params", f"expected rows of {width} values, got shape {X.shape}")
    return K.population_costs(X, packed.plant, packed.eta, packed.opt, packed.dist_start, packed.dist_mag,
                            numba.get_num_threads())


@dataclass(frozen=True)
class ScenarioCosts:
    """batch_cost_scenarios's answer: each row's cost in each scenario, and what racing did."""

    costs: np.ndarray  # (n, S): exact where the row finished; partial where it raced
    raced: np.ndarray  # (n,) bools: the row stopped, its aggregate cost known to exceed its threshold
    bounds: np.ndarray  # (n,): a raced row's lower bound of its aggregate (worst or mean) cost
    steps: np.ndarray  # (n, S): samples simulated (the work; a row run one at a time counts them all)


def batch_cost_scenarios(X: np.ndarray, packs: list[PackedProblem], thresholds: np.ndarray | None = None,
                         mean: bool = False, known: np.ndarray | None = None,
                         lift: np.ndarray | None = None) -> ScenarioCosts:
    """batch_cost of every row in every scenario of ``packs`` (one options set: the same opt and
    eta; each its plant and disturbances), one lane per (row, scenario), and exact racing of the
    rows' worst (``mean``: mean) cost against ``thresholds`` (kernel.population_costs_scenarios);
    ``known`` (n, S): costs already simulated, NaN where to simulate; ``lift`` (3, n): what a raced
    row's cost is at least given its aggregate (kernel.fuzzy_costs_scenarios)."""
    X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    first = packs[0]
    if any(not (np.array_equal(p.opt, first.opt) and np.array_equal(p.eta, first.eta)) for p in packs[1:]):
        raise ValueError("batch_cost_scenarios: every pack must share the options (opt, eta)")
    plants = np.stack([p.plant for p in packs])
    dists = np.stack([np.concatenate((p.dist_start, p.dist_mag)) for p in packs])
    limits = None if thresholds is None else np.asarray(thresholds, dtype=np.float64)
    return ScenarioCosts(*K.population_costs_scenarios(X, plants, first.eta, first.opt, dists,
                                                       numba.get_num_threads(), limits, mean, known, lift))


__all__ = ["simulate", "cost", "batch_cost", "batch_cost_scenarios", "ScenarioCosts", "SimulationResult", "pack", "PackedProblem",
           "PARAM_NAMES", "CONTROLLERS", "PID_PRESET_NAME"]
