"""The exported C controller compiled and loaded into Python (ctypes): for the lockstep tests, and
for anyone who wants to drive the very binary they will fly from a Python rig loop."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path
from typing import Sequence

from .config import ControllerConfig
from .controller import Outputs

C_DIR = Path(__file__).parent / "c"
N_COEF = 40
CFLAGS = ("-std=c99", "-ffp-contract=off", "-fno-math-errno", "-Wall", "-Wextra", "-pedantic")


class Params(ctypes.Structure):
    _fields_ = [("controller", ctypes.c_int), ("coef", ctypes.c_double * N_COEF), ("eta", ctypes.c_double * 3),
                ("sample_time", ctypes.c_double), ("k_role", ctypes.c_int), ("pitch_rate_filtered", ctypes.c_int),
                ("pitch_filter_bandwidth", ctypes.c_double), ("adaptation_leakage", ctypes.c_double),
                ("pitch_limit", ctypes.c_double), ("roll_limit_on", ctypes.c_int), ("roll_low", ctypes.c_double),
                ("roll_high", ctypes.c_double), ("rotor_limits_on", ctypes.c_int), ("thrust_min", ctypes.c_double),
                ("thrust_max", ctypes.c_double), ("collective_first", ctypes.c_int),
                ("pid_derivative_on_measurement", ctypes.c_int), ("pid_anti_windup", ctypes.c_int),
                ("encoders", ctypes.c_int), ("count_angle", ctypes.c_double * 3), ("rate_filtered", ctypes.c_int),
                ("rate_filter_bandwidth", ctypes.c_double), ("force_per_volt", ctypes.c_double)]


class State(ctypes.Structure):
    _fields_ = [("p", Params), ("weights", ctypes.c_double * 21), ("integrals", ctypes.c_double * 3),
                ("pitch_filter", ctypes.c_double), ("rate_filters", ctypes.c_double * 3), ("k", ctypes.c_uint64)]


class Measurements(ctypes.Structure):
    _fields_ = [("counts", ctypes.c_int32 * 3), ("angles", ctypes.c_double * 3), ("rates", ctypes.c_double * 3)]


class References(ctypes.Structure):
    _fields_ = [("eps", ctypes.c_double), ("deps", ctypes.c_double), ("psi", ctypes.c_double),
                ("dpsi", ctypes.c_double)]


OUTPUT_FIELDS = ("v1", "v2", "u1", "u2", "theta_d", "e_eps", "e_theta", "e_psi", "f_front_demand", "f_back_demand",
                 "f_front", "f_back", "volts_front", "volts_back")


class COutputs(ctypes.Structure):
    _fields_ = [(name, ctypes.c_double) for name in OUTPUT_FIELDS] + [("saturated", ctypes.c_int)]


def params_struct(config: ControllerConfig) -> Params:
    """The C struct of params.h's HELITUNE_PARAMS_INIT, filled from the config."""
    p = Params()
    p.controller = 0 if config.controller == "fuzzy" else 1
    for i, c in enumerate(config.coef):
        p.coef[i] = c
    for i in range(3):
        p.eta[i] = config.eta[i]
        p.count_angle[i] = config.count_angle[i]
    for name, _ in Params._fields_:
        if name not in ("controller", "coef", "eta", "count_angle"):
            setattr(p, name, getattr(config, name))
    return p


def compile_shared(source_dir: Path, out: Path, opt_level: str = "-O2", compiler: str | None = None) -> Path:
    """helitune_controller.c in ``source_dir`` built as a shared library at ``out``."""
    cc = compiler or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise RuntimeError("no C compiler (cc or gcc) on PATH")
    cmd = [cc, *CFLAGS, opt_level, "-shared", "-fPIC", "-o", str(out), str(Path(source_dir) / "helitune_controller.c"),
           "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0 or done.stderr.strip():
        raise RuntimeError(f"{' '.join(cmd)} failed or warned:\n{done.stderr}")
    return out


class NativeController:
    """The compiled C controller behind SampledController's interface: reset(), step(...)."""

    def __init__(self, library: Path, config: ControllerConfig) -> None:
        self._lib = ctypes.CDLL(str(library))
        self._lib.helitune_init.argtypes = [ctypes.POINTER(State), ctypes.POINTER(Params)]
        self._lib.helitune_step.argtypes = [ctypes.POINTER(State), ctypes.POINTER(Measurements),
                                            ctypes.POINTER(References), ctypes.POINTER(COutputs)]
        for name in ("helitune_exp", "helitune_cos"):
            getattr(self._lib, name).restype = ctypes.c_double
            getattr(self._lib, name).argtypes = [ctypes.c_double]
        self._lib.helitune_atan2_right.restype = ctypes.c_double
        self._lib.helitune_atan2_right.argtypes = [ctypes.c_double, ctypes.c_double]
        self.config = config
        self._params = params_struct(config)
        self._state = State()
        self._m = Measurements()
        self._r = References()
        self._out = COutputs()
        self.reset()

    def reset(self) -> None:
        self._lib.helitune_init(ctypes.byref(self._state), ctypes.byref(self._params))

    @property
    def weights(self) -> list[float]:
        return list(self._state.weights)

    @property
    def integrals(self) -> list[float]:
        return list(self._state.integrals)

    def math(self, name: str, *args: float) -> float:
        """One of the C file's exp, cos, atan2_right (for the tests of the arithmetic alone)."""
        return getattr(self._lib, f"helitune_{name}")(*args)

    def step(self, angles: Sequence[float] | None = None, rates: Sequence[float] | None = None,
             references: Sequence[float] = (0.0, 0.0, 0.0, 0.0), counts: Sequence[int] | None = None) -> Outputs:
        m, r = self._m, self._r
        for i in range(3):
            if counts is not None:
                m.counts[i] = counts[i]
            if angles is not None:
                m.angles[i] = angles[i]
            if rates is not None:
                m.rates[i] = rates[i]
        r.eps, r.deps, r.psi, r.dpsi = references
        self._lib.helitune_step(ctypes.byref(self._state), ctypes.byref(m), ctypes.byref(r), ctypes.byref(self._out))
        o = self._out
        return Outputs(**{name: getattr(o, name) for name in OUTPUT_FIELDS}, saturated=bool(o.saturated))
