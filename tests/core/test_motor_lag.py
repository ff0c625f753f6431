"""The rotors' motor lag (issue 25, item 2, in part): the propellers' forces follow their
commands with dF/dt = (F_command - F) / tau, exactly over each plant step; the compiled loop
agrees with solve_ivp on the plant and the two lag states; off by default (the regression data
hold that) and refused for a continuous controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heli_core.options import ModelOptions, OptionError, options_for_profile
from heli_core.reference import reference_simulate_sampled
from heli_core.simulate import simulate

from test_kernel import SMOOTH

INSIDE = {"roll_limit": False, "pitch_limit_deg": 89.0, "t_final": 3.0}


@pytest.mark.parametrize("controller, params", [("pid", "pid_rig_v1"), ("fuzzy", SMOOTH)], ids=["pid", "fuzzy"])
@pytest.mark.parametrize("substeps", [1, 3])
def test_the_sampled_kernel_agrees_with_the_reference_with_a_motor_lag(controller, params, substeps):
    options = options_for_profile("rig_v1", INSIDE | {"motor_time_constant": 0.03, "plant_substeps": substeps})
    fast = simulate(params, "nominal", options, controller=controller)
    slow = reference_simulate_sampled(params, "nominal", options, controller=controller)
    for name in ("eps", "theta", "psi", "F_f", "F_b", "F_f_rotor", "F_b_rotor", "u2"):
        assert np.max(np.abs(fast.series[name] - slow["series"][name])) < 1e-7, name
    assert fast.rmse == pytest.approx(slow["rmse"], abs=1e-9)


def test_the_propellers_forces_lag_their_commands_from_rest():
    tau = 0.05
    res = simulate("pid_rig_v1", "nominal", options_for_profile("rig_v1", {"motor_time_constant": tau, "t_final": 2.0}),
                   controller="pid")
    rotor, command = res.series["F_f_rotor"], res.series["F_f"]
    assert rotor[0] == 0.0 and command[0] != 0.0  # from rest
    dt = res.time[1] - res.time[0]
    # one sample on: F_1 = c_0 + (F_0 - c_0) exp(-dt / tau) (the command held over the sample)
    assert rotor[1] == pytest.approx(command[0] * (1.0 - math.exp(-dt / tau)), rel=1e-12)
    plain = simulate("pid_rig_v1", "nominal", options_for_profile("rig_v1", {"t_final": 2.0}), controller="pid")
    assert np.array_equal(plain.series["F_f_rotor"], plain.series["F_f"])  # no lag: the commands
    assert res.rmse != plain.rmse


def test_a_motor_lag_needs_a_sampled_controller():
    with pytest.raises(OptionError, match="motor_time_constant"):
        ModelOptions(motor_time_constant=0.02)
