"""The rotors' allocation under saturation and the reverse-thrust factor (issue 25, item 2):
clipping each rotor on its own can turn the applied u1 against the demand; collective_first
cannot; a reversed rotor gives reverse_thrust_factor of its force; the compiled loop agrees with
the plain sampled reference with both on, and the lanes with the scalar loop bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heli_core import kernel as K
from heli_core.options import ModelOptions, OptionError, options_for_profile
from heli_core.reference import reference_simulate_sampled
from heli_core.simulate import simulate

from test_kernel import SMOOTH

F_MAX = 2.8512


def _demands(n: int = 4000, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-12.0, 12.0, size=(n, 2))


@pytest.mark.parametrize("f_min", [-F_MAX, -1.0, 0.0])
def test_collective_first_keeps_u1_and_both_forces_within_the_limits(f_min):
    for u1, u2 in _demands():
        f_front, f_back = K.rotor_forces(u1, u2, f_min, F_MAX, True, 1.0, 1.0, 1.0)
        assert f_min <= f_front <= F_MAX and f_min <= f_back <= F_MAX
        u1_clamped = min(max(u1, 2 * f_min), 2 * F_MAX)
        assert f_front + f_back == pytest.approx(u1_clamped, abs=1e-12)  # the collective, as demanded
        assert (f_front - f_back) * u2 >= -1e-12  # the pitch input never turned against its demand
        fits = f_min <= 0.5 * (u1 + u2) <= F_MAX and f_min <= 0.5 * (u1 - u2) <= F_MAX
        if fits:  # nothing saturates: the demand itself
            assert (f_front, f_back) == K.rotor_forces(u1, u2, f_min, F_MAX, False, 1.0, 1.0, 1.0)


def test_per_rotor_clipping_can_reverse_u1_and_collective_first_cannot():
    u1, u2 = -1.0, 4.0  # docs/MODEL.md, "Rotor forces": one-way rotors
    f_front, f_back = K.rotor_forces(u1, u2, 0.0, F_MAX, False, 1.0, 1.0, 1.0)
    assert (f_front, f_back) == (1.5, 0.0) and f_front + f_back > 0 > u1
    f_front, f_back = K.rotor_forces(u1, u2, 0.0, F_MAX, True, 1.0, 1.0, 1.0)
    assert (f_front, f_back) == (0.0, 0.0)  # u1 clamped to 0 (one-way rotors cannot push down)
    flips = sum((sum(K.rotor_forces(a, b, -1.0, F_MAX, False, 1.0, 1.0, 1.0)) * a < 0) for a, b in _demands())
    assert flips > 0
    assert all(sum(K.rotor_forces(a, b, -1.0, F_MAX, True, 1.0, 1.0, 1.0)) * a >= 0 for a, b in _demands())


def test_a_reversed_rotor_gives_its_share_and_a_factor_of_one_is_the_plain_clip():
    for u1, u2 in _demands(500):
        plain = K.rotor_forces(u1, u2, -F_MAX, F_MAX, False, 1.0, 1.0, 1.0)
        assert plain == (min(max(0.5 * (u1 + u2), -F_MAX), F_MAX), min(max(0.5 * (u1 - u2), -F_MAX), F_MAX))
        weak = K.rotor_forces(u1, u2, -F_MAX, F_MAX, False, 0.25, 1.0, 1.0)
        for p, w in zip(plain, weak):
            assert w == (p if p >= 0 else 0.25 * p)
    with pytest.raises(OptionError, match="reverse_thrust_factor"):
        ModelOptions(reverse_thrust_factor=1.5)
    with pytest.raises(OptionError, match="rotor_allocation"):
        ModelOptions(rotor_allocation="greedy")


def test_on_one_way_rotors_collective_first_never_turns_u1_against_the_demand():
    """The rig profile's rig_v1_mpso with rotors that cannot push (F_min = 0): clipped one by one,
    the applied u1 runs against a demand beyond the hover thrust; allocated collective first, never."""
    one_way = {"rotor_thrust_min": 0.0, "t_final": 6.0}
    against = {}
    for allocation in ("per_rotor", "collective_first"):
        res = simulate("rig_v1_mpso", "disturbance", options_for_profile("rig_v1", one_way | {"rotor_allocation": allocation}))
        demand, applied = res.series["u1"], res.series["u1_applied"]
        against[allocation] = int(np.sum(np.sign(applied) * np.sign(demand) < 0))
        assert np.all(res.series["F_f"] >= 0) and np.all(res.series["F_b"] >= 0)
    assert against["per_rotor"] > 0 and against["collective_first"] == 0, against


@pytest.mark.parametrize("controller, params", [("pid", "pid_rig_v1"), ("fuzzy", SMOOTH)], ids=["pid", "fuzzy"])
def test_the_sampled_kernel_agrees_with_the_reference_with_the_new_actuators(controller, params):
    options = options_for_profile("rig_v1", {"roll_limit": False, "pitch_limit_deg": 89.0, "t_final": 3.0,
                                          "rotor_thrust_min": -1.0, "rotor_allocation": "collective_first",
                                          "reverse_thrust_factor": 0.5})
    fast = simulate(params, "nominal", options, controller=controller)
    slow = reference_simulate_sampled(params, "nominal", options, controller=controller)
    assert np.nanmax(np.abs(fast.series["theta"])) < math.radians(89.0)
    for name in ("eps", "theta", "psi", "F_f", "F_b", "F_f_rotor", "F_b_rotor", "u1", "u2"):
        assert np.max(np.abs(fast.series[name] - slow["series"][name])) < 1e-8, name
    assert fast.rmse == pytest.approx(slow["rmse"], abs=1e-10)
    # the commands within F_min, the propellers' forces within r x F_min (a reversed rotor's share)
    assert np.min(fast.series["F_f"]) >= -1.0 - 1e-12 and np.min(fast.series["F_b"]) >= -1.0 - 1e-12
    assert min(np.min(fast.series["F_f"]), np.min(fast.series["F_b"])) < -0.5  # a command does reverse
    assert np.min(fast.series["F_f_rotor"]) >= -0.5 - 1e-12 and np.min(fast.series["F_b_rotor"]) >= -0.5 - 1e-12
