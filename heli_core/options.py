"""Every choice the paper leaves open, as one named, validated option with a default.

Each option is listed in docs/MODEL.md with the paper's equation number and the reason for
its default. ``ModelOptions`` is frozen and round-trips through plain dicts, so the service
can store it with a job and the dashboard can show it as a form (``OPTION_SPECS``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from .errors import FieldError

# Quanser 3 DOF Helicopter / Hover user manuals: propeller force-thrust constant K_f = 0.1188 N/V
# (Graupner 20x15 cm propellers on Pittman motors), motor input +-24 V (docs/MODEL.md, "Rig").
RIG_ROTOR_FORCE_CONSTANT = 0.1188  # [N/V]
RIG_MOTOR_VOLTAGE_MAX = 24.0  # [V]
RIG_ROTOR_THRUST_MAX = round(RIG_ROTOR_FORCE_CONSTANT * RIG_MOTOR_VOLTAGE_MAX, 4)  # [N] 2.8512
RIG_PITCH_LIMIT_DEG = 32.0  # [deg] Quanser 3 DOF Helicopter: pitch range +-32 deg


@dataclass(frozen=True)
class OptionSpec:
    """Metadata of one model option: what the API and the UI list."""

    name: str
    kind: str  # "choice" | "float" | "int" | "bool"
    default: Any
    description: str
    equation: str
    choices: tuple[str, ...] = ()
    low: float | None = None
    high: float | None = None

    @property
    def unit(self) -> str:
        """The unit the description starts with ("[s] final time T." -> "s"); "" when none."""
        if self.description.startswith("[") and "]" in self.description:
            return self.description[1:self.description.index("]")]
        return ""

    @property
    def label(self) -> str:
        """A readable name for forms (OPTION_LABELS), the name itself when none is given."""
        return OPTION_LABELS.get(self.name, self.name)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["choices"] = list(self.choices)
        d["label"] = self.label
        d["unit"] = self.unit
        return d


# What a form shows for each option (the API serves it as `label`, beside `unit`).
OPTION_LABELS: dict[str, str] = {
    "k_role": "Role of the gains K",
    "pitch_rate_reference": "Pitch reference rate",
    "pitch_filter_bandwidth": "Pitch derivative filter bandwidth",
    "reference_shift": "Reference time shift",
    "reference_rate": "Reference steepness",
    "roll_limit": "Roll range limit",
    "pitch_limit_deg": "Pitch range limit",
    "mass_model": "Mass change scales",
    "disturbance_channel": "Disturbances act on",
    "lyapunov_q": "Lyapunov weight q",
    "integrator": "Integrator",
    "dt": "Integration step",
    "t_final": "Final time T",
    "divergence_angle": "Divergence angle",
    "gravity_sign": "Gravity sign",
    "rotor_limits": "Rotor thrust limits",
    "rotor_thrust_min": "Rotor thrust minimum",
    "rotor_thrust_max": "Rotor thrust maximum",
    "rotor_allocation": "Rotor allocation under saturation",
    "reverse_thrust_factor": "Reverse thrust factor",
    "rotor_gain_front": "Front rotor gain",
    "rotor_gain_back": "Back rotor gain",
    "motor_time_constant": "Motor time constant",
    "adaptation_leakage": "Adaptation leakage σ",
    "pid_derivative": "PID derivative of",
    "pid_anti_windup": "PID anti-windup",
    "sensing": "Angle sensing",
    "encoder_counts_elevation": "Elevation encoder counts",
    "encoder_counts_pitch": "Pitch encoder counts",
    "encoder_counts_travel": "Travel encoder counts",
    "rate_estimate": "Rate estimate",
    "measurement_noise": "Measurement noise",
    "noise_seed": "Noise seed",
    "rate_filter_bandwidth": "Rate filter bandwidth",
    "controller_rate_hz": "Controller sampling rate",
    "plant_substeps": "Plant substeps per sample",
    "reference_amplitude_roll": "Roll reference amplitude",
    "reference_amplitude_yaw": "Yaw reference amplitude",
}


OPTION_SPECS: tuple[OptionSpec, ...] = (
    OptionSpec("k_role", "choice", "input_scaling",
               "Meaning of K_eps, K_psi, K_theta: fuzzy input scaling (inputs K e, K de/dt), an "
               "output gain, or the gain of a robust term -K (p12 e + p22 de/dt).",
               "Table 2 (ambiguity 2)", choices=("input_scaling", "output_gain", "robust_term")),
    OptionSpec("pitch_rate_reference", "choice", "filtered",
               "How d(theta_d)/dt enters the pitch error rate: a filtered derivative of theta_d, or "
               "neglected (de_theta/dt = dtheta/dt).", "eq. 10 (ambiguity 7)",
               choices=("filtered", "neglected")),
    OptionSpec("pitch_filter_bandwidth", "float", 30.0,
               "[rad/s] bandwidth of the first-order filter that differentiates theta_d.",
               "eq. 10 (ambiguity 7)", low=1.0, high=1000.0),
    OptionSpec("reference_shift", "float", -2.0,
               "[s] shift s of the reference 1/(1+exp(-rate (t + s))). The print has +2 (a near "
               "step at t = 0); -2 gives the smooth rise the figures suggest.",
               "eq. 20 (ambiguity 5)", low=-20.0, high=20.0),
    OptionSpec("reference_rate", "float", 2.5, "[1/s] steepness of the sigmoid reference.",
               "eq. 20", low=0.01, high=100.0),
    OptionSpec("roll_limit", "bool", False,
               "Apply the roll range -27.5..30 deg as a limited integrator. Off by default: with "
               "it a 1 rad roll target is unreachable.", "section 2 (ambiguity 6)"),
    OptionSpec("pitch_limit_deg", "float", 45.0,
               "[deg] pitch range +-limit, on theta_d and on the plant (limited integrator).",
               "eq. 9, section 2 (ambiguity 6)", low=1.0, high=89.0),
    OptionSpec("mass_model", "choice", "inertia_only",
               "What a mass change scales: the inertias M_h enters only, or also the gravity "
               "torque.", "section 5 (ambiguity 9)", choices=("inertia_only", "inertia_and_gravity")),
    OptionSpec("disturbance_channel", "choice", "torque",
               "Where the step disturbances act: as torques [N m] on each axis, or added to the "
               "measured angles [rad].", "section 5", choices=("torque", "angle")),
    OptionSpec("lyapunov_q", "float", 1.0,
               "Q = q I in A^T P + P A = -Q.", "eq. 17 (ambiguity 4)", low=1e-6, high=1e6),
    OptionSpec("integrator", "choice", "rk4",
               "Fixed-step integrator of the closed loop.", "(ambiguity 11)", choices=("rk4", "euler")),
    OptionSpec("dt", "float", 0.001, "[s] fixed integration step, chosen by a convergence study "
               "(docs/MODEL.md).", "(ambiguity 11)", low=1e-5, high=0.02),
    OptionSpec("t_final", "float", 20.0, "[s] final time T.", "eq. 19, 21 (ambiguity 8)",
               low=0.1, high=120.0),
    OptionSpec("divergence_angle", "float", 6.0,
               "[rad] a roll or yaw angle beyond this ends the run as diverged.", "(kernel)",
               low=0.5, high=100.0),
    OptionSpec("gravity_sign", "choice", "as_printed",
               "Sign of the gravity torque: as printed (+g(M_h L_a - M_w L_w) cos eps, pushes the "
               "heavier body side up) or physical (-g(...) cos eps, as on the rig).",
               "eq. 1", choices=("as_printed", "physical")),
    OptionSpec("rotor_limits", "bool", False,
               "Clip each rotor's thrust F_f, F_b to [rotor_thrust_min, rotor_thrust_max]; u1, u2 are "
               "recomputed from the clipped forces.", "eq. 1 (actuators)"),
    OptionSpec("rotor_thrust_min", "float", -RIG_ROTOR_THRUST_MAX,
               "[N] lowest thrust of one rotor (negative: reversible rotor).", "eq. 1 (actuators)",
               low=-100.0, high=100.0),
    OptionSpec("rotor_thrust_max", "float", RIG_ROTOR_THRUST_MAX,
               "[N] highest thrust of one rotor (Quanser: K_f 0.1188 N/V x 24 V = 2.85 N).",
               "eq. 1 (actuators)", low=-100.0, high=100.0),
    OptionSpec("rotor_allocation", "choice", "per_rotor",
               "How the demanded u1, u2 become rotor forces when a rotor saturates (with rotor_limits): "
               "per_rotor clips each rotor's force (u1 +- u2) / 2 on its own, so a saturated rotor can "
               "reverse the applied u1 against the demand; collective_first clamps u1 to the rotors' "
               "collective range [2 F_min, 2 F_max] first and gives u2 what the two rotors have left, so "
               "the applied u1 keeps the demand's sign and the pitch axis takes the cut.",
               "eqs. 6-7 (actuators)", choices=("per_rotor", "collective_first")),
    OptionSpec("reverse_thrust_factor", "float", 1.0,
               "A rotor driven in reverse gives this fraction of the force the linear model promises "
               "(thrust K_f V for V >= 0, r K_f V below; 1: Quanser's linear model). With rotor_limits, "
               "after the allocation; the controller does not know it.", "eq. 1 (actuators)",
               low=0.0, high=1.0),
    *(OptionSpec(f"rotor_gain_{rotor}", "float", 1.0,
                 f"The {rotor} propeller gives this multiple of the force the linear model K_f V promises (K_f "
                 f"differs from rotor to rotor; 1: the nominal 0.1188 N/V). With rotor_limits, after the "
                 f"allocation and the reverse factor; the controller does not know it.", "eq. 1 (actuators)",
                 low=0.5, high=1.5) for rotor in ("front", "back")),
    OptionSpec("motor_time_constant", "float", 0.0,
               "[s] first-order lag of each rotor's force behind its command (motor and propeller), "
               "dF/dt = (F_command - F) / tau, integrated exactly over each plant step; 0: none. Needs a "
               "sampled controller.", "eq. 1 (actuators, rig v2)", low=0.0, high=1.0),
    OptionSpec("adaptation_leakage", "float", 0.0,
               "[1/s] sigma of the adaptation law's sigma-modification: dW_i/dt = -Gamma_i phi_i eta s - "
               "sigma W_i, so the weights cannot wind up while the error cannot be driven to 0 (a "
               "saturated rotor, a stop); 0: eq. 16 as printed.", "eq. 16 (rig v2)", low=0.0, high=100.0),
    OptionSpec("pid_derivative", "choice", "error",
               "The PID's derivative term: of the error (de/dt, the references' rates included), or of "
               "the measurement alone (d(angle)/dt): a reference that moves fast, like the decoupling's "
               "theta_d, then gives no derivative kick.", "PID baseline (rig v2)",
               choices=("error", "measurement")),
    OptionSpec("pid_anti_windup", "choice", "none",
               "The PID integrals' anti-windup: none, or conditional integration: an axis's integral holds "
               "while the axis is saturated (a rotor clipped, or its angle on its stop) and its error "
               "would grow the integral further.", "PID baseline (rig v2)",
               choices=("none", "conditional")),
    OptionSpec("sensing", "choice", "exact",
               "What the sampled controller reads of the angles: the plant's exact ones, or quadrature "
               "encoders' (each angle rounded to the nearest count of encoder_counts_*). Needs a sampled "
               "controller; RMSE stays on the true angles.", "eqs. 4-18 (sensing, rig v2)",
               choices=("exact", "encoders")),
    *(OptionSpec(f"encoder_counts_{axis}", "int", counts,
                 f"[counts/rev] {angle} encoder (Quanser 3 DOF Helicopter: {counts}).", "eqs. 4-18 (sensing)",
                 low=16, high=10_000_000)
      for axis, angle, counts in (("elevation", "elevation (roll eps)", 4096), ("pitch", "pitch (theta)", 4096),
                                  ("travel", "travel (yaw psi)", 8192))),
    OptionSpec("rate_estimate", "choice", "exact",
               "The rates the sampled controller reads: the plant's exact ones, or a filtered derivative "
               "of the measured angles, w s / (s + w), as a forward-Euler state at the sample rate (as "
               "the controller's other states). Needs a sampled controller.", "eq. 10 (sensing, rig v2)",
               choices=("exact", "filtered_derivative")),
    OptionSpec("rate_filter_bandwidth", "float", 100.0,
               "[rad/s] w of the rate estimate's filtered derivative.", "eq. 10 (sensing)",
               low=1.0, high=10000.0),
    OptionSpec("measurement_noise", "float", 0.0,
               "[rad] standard deviation of zero-mean noise on each angle the sampled controller reads, "
               "added before the encoder's rounding (vibration, encoder jitter); the same draws for every "
               "candidate, sample by sample (noise_seed); 0: none. Needs a sampled controller.",
               "eqs. 4-18 (sensing, rig v2)", low=0.0, high=0.1),
    OptionSpec("noise_seed", "int", 0, "The measurement noise's seed: the same seed, the same noise.",
               "eqs. 4-18 (sensing)", low=0, high=2**31 - 1),
    OptionSpec("controller_rate_hz", "float", 0.0,
               "[Hz] sample rate of a digital controller that holds u1, u2 between samples (zero-order "
               "hold); 0 = continuous-time controller integrated with the plant.",
               "eqs. 4-18 (sampled)", low=0.0, high=100000.0),
    OptionSpec("plant_substeps", "int", 1,
               "RK4 steps of the plant per controller sample (sampled controller only).",
               "eq. 1 (sampled)", low=1, high=64),
    OptionSpec("reference_amplitude_roll", "float", 1.0,
               "[rad] final value of the roll reference (eq. 20 asks for 1 rad).", "eq. 20",
               low=0.0, high=3.0),
    OptionSpec("reference_amplitude_yaw", "float", 1.0,
               "[rad] final value of the yaw reference (eq. 20 asks for 1 rad).", "eq. 20",
               low=0.0, high=6.0),
)

_SPEC_BY_NAME = {spec.name: spec for spec in OPTION_SPECS}
MIN_CONTROLLER_RATE_HZ = 10.0  # a sampled controller slower than this is refused
MAX_STEPS = 2_000_000  # t_final / dt beyond this is refused: bounded work per simulation


class OptionError(FieldError):
    """A model option is unknown or outside its limits; the message names it."""

    loc_prefix = ("options",)


@dataclass(frozen=True)
class ModelOptions:
    """The closed loop's open choices. Defaults are documented in docs/MODEL.md."""

    k_role: str = "input_scaling"
    pitch_rate_reference: str = "filtered"
    pitch_filter_bandwidth: float = 30.0
    reference_shift: float = -2.0
    reference_rate: float = 2.5
    roll_limit: bool = False
    pitch_limit_deg: float = 45.0
    mass_model: str = "inertia_only"
    disturbance_channel: str = "torque"
    lyapunov_q: float = 1.0
    integrator: str = "rk4"
    dt: float = 0.001
    t_final: float = 20.0
    divergence_angle: float = 6.0
    gravity_sign: str = "as_printed"
    rotor_limits: bool = False
    rotor_thrust_min: float = -RIG_ROTOR_THRUST_MAX
    rotor_thrust_max: float = RIG_ROTOR_THRUST_MAX
    rotor_allocation: str = "per_rotor"
    reverse_thrust_factor: float = 1.0
    rotor_gain_front: float = 1.0
    rotor_gain_back: float = 1.0
    motor_time_constant: float = 0.0
    adaptation_leakage: float = 0.0
    pid_derivative: str = "error"
    pid_anti_windup: str = "none"
    sensing: str = "exact"
    encoder_counts_elevation: int = 4096
    encoder_counts_pitch: int = 4096
    encoder_counts_travel: int = 8192
    rate_estimate: str = "exact"
    rate_filter_bandwidth: float = 100.0
    measurement_noise: float = 0.0
    noise_seed: int = 0
    controller_rate_hz: float = 0.0
    plant_substeps: int = 1
    reference_amplitude_roll: float = 1.0
    reference_amplitude_yaw: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            _validate_option(f.name, getattr(self, f.name))
        if self.rotor_thrust_min >= self.rotor_thrust_max:
            raise OptionError("rotor_thrust_min", f"must be below rotor_thrust_max ({self.rotor_thrust_max:g} N), "
                                                  f"got {self.rotor_thrust_min:g}")
        for name in ("sensing", "rate_estimate"):
            if getattr(self, name) != "exact" and not self.sampled:
                raise OptionError(name, f"{getattr(self, name)} needs a sampled controller (controller_rate_hz > 0)")
        for name, what in (("measurement_noise", "noise on the readings"), ("motor_time_constant", "a motor lag")):
            if getattr(self, name) > 0.0 and not self.sampled:
                raise OptionError(name, f"{what} needs a sampled controller (controller_rate_hz > 0)")
        if self.rate_estimate != "exact" and self.rate_filter_bandwidth * self.step >= 2.0:
            raise OptionError("rate_filter_bandwidth", f"w x sample period must be below 2 (a stable forward-Euler "
                                                       f"filter), got {self.rate_filter_bandwidth * self.step:g}")
        if 0.0 < self.controller_rate_hz < MIN_CONTROLLER_RATE_HZ:
            raise OptionError("controller_rate_hz", f"must be 0 (continuous) or at least "
                                                    f"{MIN_CONTROLLER_RATE_HZ:g} Hz, got {self.controller_rate_hz:g}")
        if self.sampled:
            steps = self.t_final * self.controller_rate_hz * self.plant_substeps
            if steps > MAX_STEPS:
                raise OptionError("controller_rate_hz", f"t_final x controller_rate_hz x plant_substeps = "
                                                        f"{steps:.0f} plant steps exceeds the limit of {MAX_STEPS}")
        else:
            steps = self.t_final / self.dt
            if steps > MAX_STEPS:
                raise OptionError("dt", f"t_final / dt = {steps:.0f} steps exceeds the limit of {MAX_STEPS}")

    @property
    def sampled(self) -> bool:
        """True for a digital controller (zero-order hold at controller_rate_hz)."""
        return self.controller_rate_hz > 0.0

    @property
    def step(self) -> float:
        """[s] the loop's time base: the controller's sample period, or the integration step dt."""
        return 1.0 / self.controller_rate_hz if self.sampled else self.dt

    @property
    def n_steps(self) -> int:
        """Number of intervals of ``step`` in [0, T] (RMSE uses the n_steps + 1 instants)."""
        return int(round(self.t_final / self.step))

    def refined(self) -> "ModelOptions":
        """The same loop with the plant's integration step halved: dt / 2 for the continuous
        loop, twice the plant substeps for a sampled one (the controller's rate is a property
        of the controller, so it does not change)."""
        if self.sampled:
            return replace(self, plant_substeps=self.plant_substeps * 2)
        return replace(self, dt=self.dt / 2)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> "ModelOptions":
        """Build from a (partial) dict; unknown keys are an error, not silently dropped."""
        data = dict(data or {})
        unknown = sorted(set(data) - set(_SPEC_BY_NAME))
        if unknown:
            raise OptionError(unknown[0], f"unknown model option; valid: {sorted(_SPEC_BY_NAME)}")
        return cls(**data)


def _validate_option(name: str, value: Any) -> None:
    spec = _SPEC_BY_NAME[name]
    if spec.kind == "choice":
        if value not in spec.choices:
            raise OptionError(name, f"must be one of {list(spec.choices)}, got {value!r}")
    elif spec.kind == "bool":
        if not isinstance(value, bool):
            raise OptionError(name, f"must be true or false, got {value!r}")
    elif spec.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise OptionError(name, f"must be a whole number between {spec.low:g} and {spec.high:g}, got {value!r}")
        if not (spec.low <= value <= spec.high):
            raise OptionError(name, f"must be between {spec.low:g} and {spec.high:g}, got {value!r}")
    else:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise OptionError(name, f"must be a number, got {value!r}")
        try:
            finite = math.isfinite(value)
        except OverflowError:  # an int beyond float range
            finite = False
        if not finite:
            raise OptionError(name, f"must be a finite number between {spec.low:g} and {spec.high:g}")
        if not (spec.low <= value <= spec.high):
            raise OptionError(name, f"must be between {spec.low:g} and {spec.high:g}, got {value!r}")


PAPER_SCENARIOS = ("nominal", "mass_half", "mass_1_5", "disturbance")
RIG_SCENARIOS = ("nominal", "mass_0_9", "mass_1_1", "disturbance_rig")


@dataclass(frozen=True)
class ModelProfile:
    """A named, documented set of option values (docs/MODEL.md, "Profiles"), and the scenarios
    (heli_core.scenarios) a controller is judged on under it: the robust cost's and the presets'."""

    name: str
    label: str
    description: str
    values: tuple[tuple[str, Any], ...]
    scenarios: tuple[str, ...] = PAPER_SCENARIOS

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "label": self.label, "description": self.description,
                "options": dict(self.values), "scenarios": list(self.scenarios)}


RIG_ROLL_REFERENCE = 0.4  # [rad] 23 deg: inside the elevation stops (-27.5..30 deg) with 7 deg to spare
RIG_MOTOR_TIME_CONSTANT = 0.025  # [s] no Quanser figure: the middle of the robustness sweep's 0-50 ms

_RIG_V1 = (("gravity_sign", "physical"), ("rotor_limits", True),
           ("rotor_thrust_min", -RIG_ROTOR_THRUST_MAX), ("rotor_thrust_max", RIG_ROTOR_THRUST_MAX),
           ("controller_rate_hz", 1000.0), ("roll_limit", True),
           ("reference_amplitude_roll", RIG_ROLL_REFERENCE))

PROFILES: dict[str, ModelProfile] = {p.name: p for p in (
    ModelProfile("paper", "Paper model", "The model as printed: every option at its default (gravity sign "
                 "as in eq. 1, no actuator limits, a continuous-time controller, 1 rad references).", ()),
    ModelProfile("rig", "Quanser rig", "The rig of Table 1 as it senses and drives (rig v2): physical gravity, "
                 "rotors of +-2.85 N allocated so saturation keeps the collective thrust's sign, a "
                 f"{1000 * RIG_MOTOR_TIME_CONSTANT:g} ms motor lag, the controller sampled at 1 kHz reading the "
                 "encoders and filtered-derivative rates, the elevation stops and pitch stops of "
                 f"+-{RIG_PITCH_LIMIT_DEG:g} deg, mass changes that move gravity too, the PID with anti-windup and "
                 f"its derivative on the measurement, and a roll reference of {RIG_ROLL_REFERENCE} rad that the "
                 "stops allow. Judged on the rig's scenarios.",
                 _RIG_V1 + (("pitch_limit_deg", RIG_PITCH_LIMIT_DEG), ("rotor_allocation", "collective_first"),
                            ("motor_time_constant", RIG_MOTOR_TIME_CONSTANT), ("sensing", "encoders"),
                            ("rate_estimate", "filtered_derivative"), ("mass_model", "inertia_and_gravity"),
                            ("pid_anti_windup", "conditional"), ("pid_derivative", "measurement")),
                 scenarios=RIG_SCENARIOS),
    ModelProfile("rig_v1", "Ideal rig (v1)", "The rig as first modelled: physical gravity, rotors of +-2.85 N "
                 "clipped one by one, the controller sampled at 1 kHz reading exact angles and rates, the "
                 f"elevation stops on, and a roll reference of {RIG_ROLL_REFERENCE} rad; the paper's scenarios "
                 "(mass changes that leave gravity alone). docs/RESULTS.md's first rig study used it.", _RIG_V1),
)}
DEFAULT_PROFILE = "paper"


class ProfileError(FieldError):
    """An unknown model profile."""


def options_for_profile(profile: str = DEFAULT_PROFILE, overrides: dict[str, Any] | None = None) -> ModelOptions:
    """The profile's option values, then ``overrides`` on top (individual options win)."""
    if profile not in PROFILES:
        raise ProfileError("profile", f"unknown model profile {profile!r}; valid: {sorted(PROFILES)}")
    return ModelOptions.from_dict({**dict(PROFILES[profile].values), **(overrides or {})})


def profile_scenarios(profile: str = DEFAULT_PROFILE) -> tuple[str, ...]:
    """The scenarios a controller is judged on under ``profile`` (the robust cost's, the presets')."""
    if profile not in PROFILES:
        raise ProfileError("profile", f"unknown model profile {profile!r}; valid: {sorted(PROFILES)}")
    return PROFILES[profile].scenarios


def profile_of(options: ModelOptions) -> str | None:
    """The name of the profile that gives exactly these options, or None (custom options)."""
    for name in PROFILES:
        if options_for_profile(name) == options:
            return name
    return None
