"""What an exported controller is made of: the tuned parameters as the kernel packs them, the
estimate eta of eq. 18 and every option the sampled controller reads (and nothing the plant
alone reads: gravity, the motor lag, the rotors' gains live on the rig, not in the controller)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from .. import kernel as K
from ..errors import FieldError
from ..options import RIG_ROTOR_FORCE_CONSTANT, ModelOptions
from ..simulate import pack, resolve_params

EXPORT_RATE_HZ = 1000.0  # a continuous-time profile's controller is exported sampled at this rate (the rig's)


class ExportError(FieldError):
    """An export that cannot be made as asked: the message names the field and why."""


def sampled_options(options: ModelOptions) -> ModelOptions:
    """The options the exported controller runs under: these, if the controller is already sampled;
    else the same loop sampled at 1 / dt (1 kHz at the paper's dt = 1 ms) with one plant RK4 step
    per sample, so that the figures the export records are those its C code reproduces."""
    if options.sampled:
        return options
    return replace(options, controller_rate_hz=1.0 / options.dt, plant_substeps=1)


@dataclass(frozen=True)
class ControllerConfig:
    """The sampled controller's constants, in the units and order the C struct holds them."""

    controller: str  # "fuzzy" or "pid"
    coef: tuple[float, ...]  # fuzzy: kernel.pack_fuzzy_coef's 40 coefficients; pid: the 9 gains
    eta: tuple[float, float, float]  # eta_eps, eta_psi, eta_theta (eq. 18, the nominal plant)
    sample_time: float  # [s]
    k_role: int  # 0 input scaling, 1 output gain, 2 robust term (option k_role)
    pitch_rate_filtered: int
    pitch_filter_bandwidth: float  # [rad/s]
    adaptation_leakage: float  # [1/s]
    pitch_limit: float  # [rad]
    roll_limit_on: int
    roll_low: float  # [rad]
    roll_high: float  # [rad]
    rotor_limits_on: int
    thrust_min: float  # [N]
    thrust_max: float  # [N]
    collective_first: int
    pid_derivative_on_measurement: int
    pid_anti_windup: int
    encoders: int
    count_angle: tuple[float, float, float]  # [rad] one encoder count: elevation, pitch, travel
    rate_filtered: int
    rate_filter_bandwidth: float  # [rad/s]
    force_per_volt: float  # [N/V] K_f: the commanded voltages are the forces / K_f

    @property
    def n_coef(self) -> int:
        return len(self.coef)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def check_exportable(options: ModelOptions) -> None:
    """Refuse the options whose controller the export cannot hold, naming the option."""
    if options.disturbance_channel == "angle":
        raise ExportError("options", "disturbance_channel 'angle' adds the disturbance inside the controller's "
                                     "reading; the exported controller takes the sensors' readings: use 'torque'")
    if options.integrator != "rk4" and not options.sampled:
        raise ExportError("options", "integrator 'euler' with a continuous controller has no sampled "
                                     "counterpart; export a sampled controller (controller_rate_hz > 0)")


def controller_config(params: Any, controller: str, options: ModelOptions) -> ControllerConfig:
    """The exported controller's constants for these parameters under ``options`` (made sampled:
    sampled_options)."""
    if controller not in ("fuzzy", "pid"):
        raise ExportError("controller", f"must be 'fuzzy' or 'pid', got {controller!r}")
    check_exportable(options)
    options = sampled_options(options)
    x = resolve_params(params, controller)
    packed = pack("nominal", options, controller)
    opt = packed.opt
    coef = (K.pack_fuzzy_coef(np.ascontiguousarray(x), opt[K.OPT_LYAP_Q]) if controller == "fuzzy"
            else np.asarray(x, dtype=np.float64))
    return ControllerConfig(
        controller=controller, coef=tuple(float(c) for c in coef), eta=tuple(float(e) for e in packed.eta),
        sample_time=float(opt[K.OPT_DT]), k_role=int(opt[K.OPT_K_ROLE]),
        pitch_rate_filtered=int(opt[K.OPT_PITCH_RATE_FILTERED]), pitch_filter_bandwidth=float(opt[K.OPT_FILTER_BW]),
        adaptation_leakage=float(opt[K.OPT_LEAKAGE]), pitch_limit=float(opt[K.OPT_PITCH_LIMIT]),
        roll_limit_on=int(opt[K.OPT_ROLL_LIMIT_ON]), roll_low=float(opt[K.OPT_ROLL_LOW]),
        roll_high=float(opt[K.OPT_ROLL_HIGH]), rotor_limits_on=int(opt[K.OPT_ROTOR_LIMITS_ON]),
        thrust_min=float(opt[K.OPT_F_MIN]), thrust_max=float(opt[K.OPT_F_MAX]),
        collective_first=int(opt[K.OPT_ALLOCATION]), pid_derivative_on_measurement=int(opt[K.OPT_PID_DERIVATIVE]),
        pid_anti_windup=int(opt[K.OPT_PID_ANTI_WINDUP]), encoders=int(opt[K.OPT_ENCODERS]),
        count_angle=(float(opt[K.OPT_Q_EPS]), float(opt[K.OPT_Q_THETA]), float(opt[K.OPT_Q_PSI])),
        rate_filtered=int(opt[K.OPT_RATE_FILTERED]), rate_filter_bandwidth=float(opt[K.OPT_RATE_BW]),
        force_per_volt=RIG_ROTOR_FORCE_CONSTANT,
    )
