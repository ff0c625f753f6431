"""The adaptation law's sigma-modification (issue 25, item 5, in part): dW/dt = -Gamma phi eta s
- sigma W bounds the weights where the error cannot go to 0, at a cost in tracking until the
controller is re-tuned; sigma = 0 is eq. 16 (the regression data hold that); the compiled loop
agrees with the reference's solve_ivp loop, and the lanes with the scalar loop (cases in
test_kernel_population.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heli_core.options import ModelOptions, options_for_profile
from heli_core.reference import reference_simulate, reference_simulate_sampled
from heli_core.simulate import simulate

from test_kernel import SMOOTH


def _weights(res, axis: str = "eps") -> np.ndarray:
    return np.array([series for name, series in res.series.items() if name.startswith(f"W_{axis}_")])


def test_leakage_bounds_the_roll_weights_on_an_unreachable_target_and_costs_tracking_on_a_reachable_one():
    unreachable = {"reference_amplitude_roll": 1.0}  # beyond the rig's 30 deg stop
    wound = simulate("rig_v1_mpso", "nominal", options_for_profile("rig_v1", unreachable))
    leaky = simulate("rig_v1_mpso", "nominal", options_for_profile("rig_v1", unreachable | {"adaptation_leakage": 0.1}))
    assert np.max(np.abs(_weights(leaky))) < 0.6 * np.max(np.abs(_weights(wound)))
    assert not leaky.diverged
    plain = simulate("rig_v1_mpso", "nominal", options_for_profile("rig_v1"))
    costly = simulate("rig_v1_mpso", "nominal", options_for_profile("rig_v1", {"adaptation_leakage": 0.1}))
    assert costly.rmse > plain.rmse  # tuned without leakage: re-tune with it


def test_the_continuous_kernel_agrees_with_the_reference_with_leakage():
    options = ModelOptions(t_final=3.0, adaptation_leakage=0.5)
    fast = simulate(SMOOTH, "nominal", options)
    slow = reference_simulate(SMOOTH, "nominal", options, rtol=1e-9, atol=1e-9)
    plain = simulate(SMOOTH, "nominal", ModelOptions(t_final=3.0))
    # as close as test_kernel.py's continuous cases get (sampling at the switches), and the
    # leakage moves the cost by far more than that
    assert fast.rmse == pytest.approx(slow["rmse"], abs=1e-4)
    assert abs(plain.rmse - fast.rmse) > 10 * abs(fast.rmse - slow["rmse"])


def test_the_sampled_kernel_agrees_with_the_reference_with_leakage():
    options = options_for_profile("rig_v1", {"roll_limit": False, "pitch_limit_deg": 89.0, "t_final": 3.0,
                                          "adaptation_leakage": 0.5})
    fast = simulate(SMOOTH, "nominal", options)
    slow = reference_simulate_sampled(SMOOTH, "nominal", options)
    for name in ("eps", "theta", "psi", "u2"):
        assert np.max(np.abs(fast.series[name] - slow["series"][name])) < 1e-8, name
    assert math.isclose(fast.rmse, slow["rmse"], abs_tol=1e-10)
