"""The closed loop compiled with numba, one room per part of the loop.

    layouts     option, coefficient, state, signal and result indices of the packed arrays
    mathfn      exp, sin, cos and atan2 in arithmetic only (shared by every loop)
    views       borrowed array views (no reference counting inside the loop)
    plant       eq. 1, the rotor limits, the pitch and roll stops, the plant's own RK4 step
    scenario    the references (eq. 20) and the step disturbances
    decoupling  eqs. 4-9 (eq. 6-7 corrected): the pitch reference and the total thrust
    fuzzy       the adaptive fuzzy controller, eqs. 11-18 and the adaptation law
    pid         the PID baseline's law
    loop        the scalar closed loop: its right-hand side (errors eq. 10, the parts above),
                continuous and sampled integration, recording, RMSE (eq. 19), IACS (eq. 21), costs
    population  the same closed loop lane by lane, for a population (bit-for-bit the same costs)
    cache       numba's disk cache keyed on every file of this package

``heli_core.simulate`` does the packing and is the public entry point; nothing outside
heli_core should call this package directly. The names below are the package's contract
with simulate.py, reference.py and the tests.
"""

from __future__ import annotations

import sys

from numba.core.dispatcher import Dispatcher

from . import decoupling, fuzzy, loop, mathfn, pid, plant, population, scenario, views  # noqa: F401  (every room loaded: dispatchers() finds them)
from .cache import ensure_fresh
from .fuzzy import FIRING_CUTOFF, INPUT_CLAMP, KPD_FLOOR, fuzzy_firing, lyapunov_p12_p22, pack_fuzzy_coef
from .layouts import *  # noqa: F401,F403  (the OPT_*, C_*, Y_*, SIG_*, RES_* indices)
from .decoupling import COS_FLOOR
from .loop import DIVERGED_COST, WEIGHT_LIMIT, closed_loop_cost, closed_loop_cost_batch, closed_loop_rhs, run_closed_loop
from .mathfn import EXP_MAX, EXP_MIN, TRIG_RANGE, atan2_right, cos_poly, exp_poly, sin_cos
from .plant import apply_limits, commanded_forces, plant_accelerations, propeller_forces, rotor_forces, rotor_thrust
from .population import (MAX_LANES, MIN_BLOCK_ROWS, RACE_EVERY, fuzzy_costs_lanes,
                         fuzzy_costs_scenarios, lanes_apply, population_costs, population_costs_raced,
                         population_costs_scenarios)
from .scenario import reference, step_disturbances


def dispatchers() -> list[Dispatcher]:
    """Every numba function of the package's rooms (each imported room: a new one joins by itself)."""
    rooms = [module for name, module in list(sys.modules.items()) if name.startswith(__name__ + ".")]
    return [value for module in rooms for value in vars(module).values()
            if isinstance(value, Dispatcher) and value.py_func.__module__ == module.__name__]


ensure_fresh(dispatchers())
