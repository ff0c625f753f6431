"""Measurement noise (issue 25, item 1): seeded noise on the angles the sampled controller reads,
before the encoder's rounding; the same draws for every candidate and every lane (the lanes'
test: test_kernel_population; the reference's: test_sensing); off by default and refused for a continuous
controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heli_core.kernel.loop import noise_sample
from heli_core.options import ModelOptions, OptionError, options_for_profile
from heli_core.reference import noise_sample as reference_noise
from heli_core.simulate import simulate

NOISY = {"measurement_noise": 0.002, "noise_seed": 5}


def test_the_noise_is_the_references_and_has_unit_variance():
    samples = np.array([noise_sample(11.0, k, axis) for k in range(30_000) for axis in range(3)])
    again = np.array([reference_noise(11, k, axis) for k in range(30_000) for axis in range(3)])
    assert np.array_equal(samples, again)
    assert abs(samples.mean()) < 0.02 and abs(samples.std() - 1.0) < 0.02
    assert np.max(np.abs(samples)) <= 2 * math.sqrt(3.0)
    by_axis = samples.reshape(-1, 3)
    assert abs(np.corrcoef(by_axis[:, 0], by_axis[:, 1])[0, 1]) < 0.02  # the axes draw apart
    assert abs(np.corrcoef(by_axis[:-1, 0], by_axis[1:, 0])[0, 1]) < 0.02  # white: no sample-to-sample memory
    other_seed = np.array([noise_sample(12.0, k, 0) for k in range(1000)])
    assert not np.array_equal(other_seed, by_axis[:1000, 0])


def test_the_controller_reads_the_true_angle_plus_the_seeded_noise():
    options = options_for_profile("rig_v1", NOISY | {"t_final": 2.0})
    res = simulate("pid_rig_v1", "nominal", options, controller="pid")
    k = np.arange(len(res.time))
    for name, axis in (("eps", 0), ("theta", 1), ("psi", 2)):
        noise = np.array([noise_sample(5.0, int(i), axis) for i in k])
        assert np.allclose(res.series[f"{name}_measured"] - res.series[name], 0.002 * noise, atol=1e-15, rtol=0)
    assert res.rmse == pytest.approx(math.sqrt(np.mean(
        res.series["e_eps"] ** 2 + res.series["e_theta"] ** 2 + res.series["e_psi"] ** 2)), rel=1e-12)
    again = simulate("pid_rig_v1", "nominal", options, controller="pid")
    other = simulate("pid_rig_v1", "nominal", options_for_profile("rig_v1", NOISY | {"t_final": 2.0, "noise_seed": 6}),
                     controller="pid")
    quiet = simulate("pid_rig_v1", "nominal", options_for_profile("rig_v1", {"t_final": 2.0}), controller="pid")
    assert again.rmse == res.rmse and other.rmse != res.rmse and quiet.rmse != res.rmse


def test_with_encoders_the_noisy_reading_is_rounded_to_the_grid():
    res = simulate("rig_mpso", "nominal", options_for_profile("rig", NOISY | {"t_final": 2.0}))
    quantum = 2 * math.pi / 4096
    steps = res.series["eps_measured"] / quantum
    assert np.max(np.abs(steps - np.round(steps))) < 1e-6
    assert np.max(np.abs(res.series["eps_measured"] - res.series["eps"])) <= 0.5 * quantum + 0.002 * 2 * math.sqrt(3)
    exact = simulate("rig_mpso", "nominal", options_for_profile("rig", {"t_final": 2.0}))
    assert not np.array_equal(exact.series["eps_measured"], res.series["eps_measured"])


def test_more_noise_makes_the_rig_pid_track_worse():
    rmse = [simulate("pid_rig", "nominal", options_for_profile("rig", {"measurement_noise": sigma}),
                     controller="pid").rmse for sigma in (0.0, 0.005, 0.02)]
    assert rmse[0] < rmse[1] < rmse[2]


def test_noise_is_off_by_default_and_needs_a_sampled_controller():
    assert ModelOptions().measurement_noise == 0.0 and options_for_profile("rig").measurement_noise == 0.0
    with pytest.raises(OptionError, match="measurement_noise"):
        ModelOptions(measurement_noise=0.001)
    with pytest.raises(OptionError, match="measurement_noise: must be between 0 and 0.1"):
        options_for_profile("rig", {"measurement_noise": 0.5})
    with pytest.raises(OptionError, match="noise_seed"):
        options_for_profile("rig", {"noise_seed": -1})
