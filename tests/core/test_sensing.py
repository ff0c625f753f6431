"""The rig's sensing (issue 25, item 1, in part): encoder-quantized angles and rates from a
filtered derivative of them, read by the sampled controller only; RMSE stays on the true angles;
the compiled loop agrees with the plain sampled reference; off by default (the regression data
hold that) and refused for a continuous controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heli_core.options import ModelOptions, OptionError, options_for_profile
from heli_core.reference import reference_simulate_sampled
from heli_core.simulate import simulate

from test_kernel import SMOOTH

ENCODERS = {"sensing": "encoders"}
FILTERED = {"sensing": "encoders", "rate_estimate": "filtered_derivative"}


def test_the_controller_reads_angles_on_the_encoder_grid_and_the_record_keeps_the_true_ones():
    options = options_for_profile("rig_v1", ENCODERS)
    res = simulate("rig_v1_mpso", "nominal", options)
    for name, counts in (("eps", 4096), ("theta", 4096), ("psi", 8192)):
        quantum = 2 * math.pi / counts
        measured, true = res.series[f"{name}_measured"], res.series[name]
        steps = measured / quantum
        assert np.max(np.abs(steps - np.round(steps))) < 1e-6, name  # on the grid
        assert np.max(np.abs(measured - true)) <= 0.5 * quantum + 1e-12, name  # the nearest count
        off_grid = np.abs(true / quantum - np.round(true / quantum))
        assert np.mean(off_grid > 1e-3) > 0.5, name  # the plant's own angles are not on it
    exact = simulate("rig_v1_mpso", "nominal", options_for_profile("rig_v1"))
    assert np.array_equal(exact.series["eps_measured"], exact.series["eps"])  # exact sensing: the same


def test_the_rmse_is_on_the_true_angles():
    res = simulate("pid_rig_v1", "nominal", options_for_profile("rig_v1", FILTERED), controller="pid")
    true_errors = res.series["e_eps"] ** 2 + res.series["e_theta"] ** 2 + res.series["e_psi"] ** 2
    assert res.rmse == pytest.approx(math.sqrt(np.mean(true_errors)), rel=1e-12)
    assert np.allclose(res.series["e_eps"], res.series["eps"] - res.series["eps_d"], atol=1e-12)


@pytest.mark.parametrize("preset, controller", [("rig_v1_mpso", "fuzzy"), ("pid_rig_v1", "pid")])
def test_the_published_rig_controllers_track_worse_once_the_rates_are_estimated(preset, controller):
    """docs/MODEL.md, "Sensing": the figures quoted there, in their direction."""
    exact = simulate(preset, "nominal", options_for_profile("rig_v1"), controller=controller)
    sensed = simulate(preset, "nominal", options_for_profile("rig_v1", FILTERED), controller=controller)
    assert sensed.rmse > 1.5 * exact.rmse and not sensed.diverged
    assert sensed.actuators.saturated_front > exact.actuators.saturated_front


@pytest.mark.parametrize("controller, params, noise", [
    ("pid", "pid_rig_v1", {}), ("fuzzy", SMOOTH, {}),
    ("pid", "pid_rig_v1", {"measurement_noise": 0.002, "noise_seed": 5}),
    # the smooth fuzzy set (tuned for the paper model) is driven hard by noisy rates: a small noise
    # keeps its 3 s on a trajectory two implementations can follow together
    ("fuzzy", SMOOTH, {"measurement_noise": 0.0002, "noise_seed": 5})], ids=["pid", "fuzzy", "pid-noise", "fuzzy-noise"])
def test_the_sampled_kernel_agrees_with_the_reference_with_sensing(controller, params, noise):
    options = options_for_profile("rig_v1", {"roll_limit": False, "pitch_limit_deg": 89.0, "t_final": 3.0} | FILTERED
                                  | noise)
    fast = simulate(params, "nominal", options, controller=controller)
    slow = reference_simulate_sampled(params, "nominal", options, controller=controller)
    for name in ("eps", "theta", "psi", "eps_measured", "theta_measured", "psi_measured", "F_f", "F_b", "u2"):
        assert np.max(np.abs(fast.series[name] - slow["series"][name])) < 1e-8, name
    assert fast.rmse == pytest.approx(slow["rmse"], abs=1e-10)


def test_sensing_needs_a_sampled_controller_and_a_stable_filter():
    with pytest.raises(OptionError, match="sensing: encoders needs a sampled controller"):
        ModelOptions(sensing="encoders")
    with pytest.raises(OptionError, match="rate_estimate"):
        ModelOptions(rate_estimate="filtered_derivative")
    with pytest.raises(OptionError, match="rate_filter_bandwidth"):
        options_for_profile("rig_v1", {"rate_estimate": "filtered_derivative", "rate_filter_bandwidth": 2500.0})
