"""The PID baseline's rig-v2 options (issue 25, item 5): conditional integration holds an axis's
integral while the axis is saturated, the derivative on the measurement takes the reference's
rate out of the derivative term; both off by default (the regression data hold that), the
compiled loop agrees with the plain sampled reference with both on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heli_core.options import options_for_profile
from heli_core.reference import reference_simulate_sampled
from heli_core.simulate import simulate

UNREACHABLE_ROLL = {"reference_amplitude_roll": 1.0}  # 1 rad: beyond the rig's 30 deg elevation stop


def _run(scenario="nominal", **options):
    return simulate("pid_rig_v1", scenario, options_for_profile("rig_v1", options), controller="pid")


@pytest.mark.parametrize("scenario", ["nominal", "disturbance"])
def test_conditional_integration_stops_the_roll_integral_winding_up_on_the_stop(scenario):
    wound = _run(scenario, **UNREACHABLE_ROLL)
    held = _run(scenario, **UNREACHABLE_ROLL, pid_anti_windup="conditional")
    on_stop = lambda res: np.mean(res.series["eps"] >= math.radians(30.0) - 1e-12)  # noqa: E731
    assert on_stop(wound) > 0.5 and on_stop(held) > 0.5  # the target is out of reach either way
    assert np.max(np.abs(held.series["I_eps"])) < 0.25 * np.max(np.abs(wound.series["I_eps"]))
    assert held.actuators.saturated_front < wound.actuators.saturated_front
    assert held.rmse < wound.rmse and not held.diverged


def test_on_a_reachable_target_without_saturation_conditional_integration_changes_little():
    plain, held = _run(), _run(pid_anti_windup="conditional")
    assert held.rmse == pytest.approx(plain.rmse, rel=0.05)


def test_the_derivative_on_the_measurement_takes_out_the_kick_of_the_reference():
    on_error, on_measurement = _run(), _run(pid_derivative="measurement")
    assert on_measurement.actuators.peak_demand < 0.5 * on_error.actuators.peak_demand
    assert not on_measurement.diverged


@pytest.mark.parametrize("scenario", ["nominal", "disturbance"])
def test_the_sampled_kernel_agrees_with_the_reference_with_both_pid_options(scenario):
    options = options_for_profile("rig_v1", {"roll_limit": False, "pitch_limit_deg": 89.0, "t_final": 3.0,
                                          "pid_derivative": "measurement", "pid_anti_windup": "conditional"})
    fast = simulate("pid_rig_v1", scenario, options, controller="pid")
    slow = reference_simulate_sampled("pid_rig_v1", scenario, options, controller="pid")
    for name in ("eps", "theta", "psi", "F_f", "F_b", "u1", "u2"):
        assert np.max(np.abs(fast.series[name] - slow["series"][name])) < 1e-8, name
    assert fast.rmse == pytest.approx(slow["rmse"], abs=1e-10)
