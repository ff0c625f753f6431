"""The population kernel (lane by lane) gives bit-for-bit the scalar kernel's cost of every
candidate: under each profile and the options that change its loop, with candidates that
diverge at different times (they leave the lanes mid-run), with the effort term, and however
the population is split over threads."""

import numpy as np
import pytest

from heli_core import kernel as K
from heli_core.decision import PRESETS, get_preset
from heli_core.kernel import MAX_LANES, MIN_BLOCK_ROWS, fuzzy_costs_lanes, lanes_apply, population_costs
from heli_core.options import ModelOptions, options_for_profile
from heli_core.simulate import batch_cost, pack


def _population(size: int, seed: int = 0) -> np.ndarray:
    """Every preset, then jittered copies of them: some track, some diverge early or late."""
    rng = np.random.default_rng(seed)
    presets = np.vstack([get_preset(name) for name in PRESETS])
    scaled = presets[rng.integers(0, len(presets), size)] * rng.lognormal(0.0, 0.6, (size, presets.shape[1]))
    shifted = presets[0] + rng.normal(0.0, 2.0, (size, presets.shape[1]))
    mixed = np.empty((2 * size, presets.shape[1]))
    mixed[0::2], mixed[1::2] = scaled, shifted
    return np.clip(np.vstack([presets, mixed]), 0.0, 500.0)[:size]


def _args(profile: str, scenario: str = "nominal", effort_weight: float = 0.0, **overrides):
    p = pack(scenario, options_for_profile(profile, {"t_final": 4.0, **overrides}))
    opt = p.opt.copy()
    opt[K.OPT_EFFORT_WEIGHT] = effort_weight
    return p.plant, p.eta, opt, p.dist_start, p.dist_mag


def _scalar(X, args):
    return np.array([K.closed_loop_cost(x, *args) for x in X])


CASES = [
    ("paper", "nominal", {}),
    ("rig", "nominal", {}),
    ("paper", "disturbance", {"t_final": 8.0, "disturbance_channel": "angle"}),
    ("rig", "disturbance", {"t_final": 8.0}),
    ("paper", "mass_1_5", {"k_role": "output_gain"}),
    ("paper", "nominal", {"k_role": "robust_term", "pitch_rate_reference": "neglected"}),
    ("paper", "nominal", {"rotor_limits": True, "roll_limit": True}),
    ("rig", "mass_half", {"plant_substeps": 2}),
    ("rig", "nominal", {"controller_rate_hz": 200.0, "divergence_angle": 1.0}),
    ("rig", "disturbance", {"t_final": 6.0, "rotor_thrust_min": 0.0, "rotor_allocation": "collective_first"}),
    ("paper", "nominal", {"rotor_limits": True, "rotor_thrust_min": -1.0, "reverse_thrust_factor": 0.5,
                          "rotor_allocation": "collective_first"}),
    ("rig", "nominal", {"sensing": "encoders", "rate_estimate": "filtered_derivative"}),
    ("rig", "disturbance", {"t_final": 6.0, "sensing": "encoders", "encoder_counts_pitch": 512}),
    ("rig", "nominal", {"motor_time_constant": 0.03, "plant_substeps": 2}),
    ("rig", "nominal", {"adaptation_leakage": 0.5}),
    ("rig", "nominal", {"measurement_noise": 0.002, "noise_seed": 3}),
    ("rig_v1", "disturbance", {"t_final": 6.0, "measurement_noise": 0.001}),
    ("paper", "nominal", {"adaptation_leakage": 0.2}),
]


@pytest.mark.parametrize("profile,scenario,overrides", CASES, ids=[f"{p}-{s}-{i}" for i, (p, s, _) in enumerate(CASES)])
def test_lanes_give_the_scalar_cost_of_every_candidate_bit_for_bit(profile, scenario, overrides):
    args = _args(profile, scenario, **overrides)
    assert lanes_apply(args[2])
    X = _population(40)
    scalar = _scalar(X, args)
    lanes = fuzzy_costs_lanes(X, *args)
    assert np.array_equal(lanes, scalar), np.flatnonzero(lanes != scalar)
    diverged = scalar >= K.DIVERGED_COST
    if "divergence_angle" in overrides:
        # a tight divergence angle: candidates leave the lanes at many different times
        assert 5 <= diverged.sum() < len(X) and len(set(scalar[diverged])) >= 5


def test_the_effort_term_is_added_as_the_scalar_kernel_adds_it():
    X = _population(24, seed=1)
    for profile in ("paper", "rig"):
        args = _args(profile, effort_weight=0.05)
        plain = _args(profile)
        scalar = _scalar(X, args)
        assert np.array_equal(fuzzy_costs_lanes(X, *args), scalar)
        assert np.all(scalar > _scalar(X, plain))  # the term is there, and it is positive


@pytest.mark.parametrize("size", [1, 2, 5, MIN_BLOCK_ROWS, 31, MAX_LANES + 6])
@pytest.mark.parametrize("threads", [1, 2, 3])
def test_any_split_into_blocks_gives_the_same_costs(size, threads):
    args = _args("rig")
    X = _population(size, seed=size)
    scalar = _scalar(X, args)
    assert np.array_equal(population_costs(X, *args, threads), scalar)
    assert np.array_equal(fuzzy_costs_lanes(X, *args), scalar)  # one block, however small
    assert lanes_apply(args[2], size) == (size >= MIN_BLOCK_ROWS)


def test_the_pid_and_the_euler_loop_go_row_by_row_with_the_same_costs():
    rng = np.random.default_rng(5)
    pid = pack("nominal", ModelOptions(t_final=3.0), controller="pid")
    pid_args = (pid.plant, pid.eta, pid.opt, pid.dist_start, pid.dist_mag)
    gains = rng.uniform(0.0, 20.0, (6, 9))
    assert not lanes_apply(pid.opt)
    assert np.array_equal(population_costs(gains, *pid_args, 2), _scalar(gains, pid_args))
    euler = _args("paper", integrator="euler")
    assert not lanes_apply(euler[2])
    X = _population(6)
    assert np.array_equal(population_costs(X, *euler, 2), _scalar(X, euler))


def test_batch_cost_is_the_population_kernel():
    X = _population(12, seed=3)
    options = options_for_profile("rig", {"t_final": 3.0})
    args = _args("rig", t_final=3.0)
    assert np.array_equal(batch_cost(X, options=options), fuzzy_costs_lanes(X, *args))
