"""The rig side of the model: rotor limits, the sampled-data controller, the gravity sign,
reference amplitudes, the profiles and the effort / worst-case costs (issue 10)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from heli_core.options import (PROFILES, ModelOptions, OptionError, ProfileError, options_for_profile,
                               profile_of)
from heli_core.params import NOMINAL_PLANT
from heli_core.pid import PID_PRESETS
from heli_core.decision import PRESETS
from heli_core.problem import CostOptionError, HelicopterProblem, ROBUST_SCENARIOS
from heli_core.reference import reference_simulate_sampled
from heli_core.scenarios import Disturbance, Scenario
from heli_core.simulate import simulate

from test_kernel import SMOOTH

RIG = options_for_profile("rig_v1")
BEFORE = Path(__file__).parent.parent / "data" / "paper_profile_before_rig.json"
VARIANTS = {"default": {}, "euler": {"integrator": "euler"}, "angle": {"disturbance_channel": "angle"},
            "roll_limit": {"roll_limit": True}, "gravity_mass": {"mass_model": "inertia_and_gravity"}}
EARLY_STEPS = Scenario("early_steps", "", "", disturbances=(
    Disturbance("roll", 1.0, -0.2), Disturbance("pitch", 1.5, 0.05), Disturbance("yaw", 2.0, 0.05)))


def _all_presets():
    return [(name, "fuzzy") for name in PRESETS] + [(name, "pid") for name in PID_PRESETS]


def test_the_paper_profile_reproduces_the_numbers_from_before_the_rig_options():
    """Recorded at commit b41c9b9, before rotor limits, sampling and gravity sign existed: every
    preset, scenario and option variant must give bit-for-bit the same RMSE, IACS and t_end.
    Re-recorded once, when the kernel moved from libm's exp, sin, cos, atan2 to its own
    (2026-12-16, docs/MODEL.md "Numerics"): the PID presets then stayed within 2e-16 of the
    b41c9b9 figures, helitune_de within 4.5 %, paper_mpso within 25 %, and paper_pso flipped to
    divergence in some cases (loops that follow the last bit of a function)."""
    before = json.loads(BEFORE.read_text())
    assert options_for_profile("paper") == ModelOptions()
    for key, (rmse, iacs, diverged, t_end) in before.items():
        variant, preset, scenario = key.split("|")
        controller = "pid" if preset in PID_PRESETS else "fuzzy"
        res = simulate(preset, scenario, ModelOptions(**VARIANTS[variant]), controller=controller, max_points=2)
        assert (res.rmse, res.iacs, res.diverged, res.t_end) == (rmse, iacs, diverged, t_end), key


@pytest.mark.parametrize("case", [("pid_rig_v1", "pid", "nominal"), ("pid_rig_v1", "pid", EARLY_STEPS),
                                  (SMOOTH, "fuzzy", "nominal"), (SMOOTH, "fuzzy", EARLY_STEPS)],
                         ids=["pid-nominal", "pid-steps", "fuzzy-nominal", "fuzzy-steps"])
def test_the_sampled_kernel_agrees_with_a_plain_sampled_reference(case):
    """Zero-order hold, plant between samples, forward-Euler controller states, clipped rotors:
    the compiled loop against solve_ivp on the held inputs (limits of the angles kept out of
    reach so the reference need not model them)."""
    params, controller, scenario = case
    options = options_for_profile("rig_v1", {"roll_limit": False, "pitch_limit_deg": 89.0, "t_final": 3.0})
    fast = simulate(params, scenario, options, controller=controller)
    slow = reference_simulate_sampled(params, scenario, options, controller=controller)
    assert np.nanmax(np.abs(fast.series["theta"])) < math.radians(89.0)
    assert fast.time[1] - fast.time[0] == pytest.approx(1e-3) and fast.time.shape == (3001,)
    for name in ("eps", "theta", "psi", "F_f", "F_b", "u1", "u2"):
        assert np.max(np.abs(fast.series[name] - slow["series"][name])) < 1e-8, name
    assert fast.rmse == pytest.approx(slow["rmse"], abs=1e-10)
    assert fast.iacs == pytest.approx(slow["iacs"], rel=1e-9)


@pytest.mark.parametrize("preset,controller", _all_presets())
@pytest.mark.parametrize("scenario", ROBUST_SCENARIOS)
def test_rotor_forces_never_leave_the_rig_limits(preset, controller, scenario):
    res = simulate(preset, scenario, RIG, controller=controller)
    s = res.series
    finite = np.isfinite(s["F_f"]) & np.isfinite(s["F_b"])
    for rotor in ("F_f", "F_b"):
        assert np.all(s[rotor][finite] <= RIG.rotor_thrust_max)
        assert np.all(s[rotor][finite] >= RIG.rotor_thrust_min)
    np.testing.assert_array_equal(s["u1_applied"], s["F_f"] + s["F_b"])
    np.testing.assert_array_equal(s["u2_applied"], s["F_f"] - s["F_b"])
    # the figures count every sample whose inputs were applied: recompute them from the full
    # recording (without the last sample, at T, unless the run stopped by diverging)
    steps = slice(0, len(res.time) - (0 if res.diverged else 1))
    assert res.actuators.saturated_front == pytest.approx(np.mean(s["F_f"][steps] != s["F_f_demand"][steps]))
    assert res.actuators.peak_demand_back == pytest.approx(np.max(np.abs(s["F_b_demand"][steps])))


def test_without_limits_the_applied_inputs_are_the_demanded_ones():
    res = simulate("helitune_de", "disturbance", ModelOptions())
    np.testing.assert_array_equal(res.series["u1_applied"], res.series["u1"])
    np.testing.assert_array_equal(res.series["u2_applied"], res.series["u2"])
    assert res.actuators.saturated_front == 0.0 and res.actuators.limits is None
    assert res.actuators.peak_demand > RIG.rotor_thrust_max  # the paper model's controllers need far more


@pytest.mark.parametrize("sign,expected", [("physical", 1.0), ("as_printed", -1.0)])
def test_holding_level_needs_the_hover_thrust_of_the_gravity_sign(sign, expected):
    """A flat reference: the PID's integral settles on u1 = -g(M_h L_a - M_w L_w)/L_a with the
    sign of the chosen gravity term (rotors lift on the rig, push down as printed)."""
    hover = NOMINAL_PLANT.scaled(1.0, gravity_sign=sign).hover_thrust
    assert math.copysign(1.0, hover) == expected and abs(hover) == pytest.approx(0.93, abs=0.01)
    options = ModelOptions(gravity_sign=sign, reference_amplitude_roll=0.0, reference_amplitude_yaw=0.0,
                           controller_rate_hz=1000.0)
    res = simulate("pid_rig_v1", "nominal", options, controller="pid")
    assert res.series["u1"][-1] == pytest.approx(hover, rel=1e-3)
    assert abs(res.series["eps"][-1]) < 1e-4


def test_reference_amplitudes_scale_each_axis():
    res = simulate("helitune_de", "nominal", ModelOptions(reference_amplitude_roll=0.4,
                                                          reference_amplitude_yaw=0.7, t_final=2.0))
    sigmoid = 1.0 / (1.0 + np.exp(-2.5 * (res.time - 2.0)))
    np.testing.assert_allclose(res.series["eps_d"], 0.4 * sigmoid, rtol=1e-12)
    np.testing.assert_allclose(res.series["psi_d"], 0.7 * sigmoid, rtol=1e-12)


def test_doubling_the_plant_substeps_barely_moves_a_smooth_sampled_loop():
    options = options_for_profile("rig_v1")
    base = simulate("pid_rig_v1", "nominal", options, controller="pid", max_points=2)
    finer = simulate("pid_rig_v1", "nominal", options.refined(), controller="pid", max_points=2)
    assert options.refined().plant_substeps == 2 * options.plant_substeps
    assert abs(finer.rmse - base.rmse) < 1e-6


def test_profiles_resolve_and_individual_options_override():
    assert profile_of(RIG) == "rig_v1" and profile_of(ModelOptions()) == "paper"
    assert RIG.sampled and RIG.rotor_limits and RIG.gravity_sign == "physical" and RIG.roll_limit
    override = options_for_profile("rig_v1", {"rotor_limits": False, "controller_rate_hz": 500.0})
    assert not override.rotor_limits and override.step == pytest.approx(2e-3) and profile_of(override) is None
    assert set(PROFILES) == {"paper", "rig", "rig_v1"}
    with pytest.raises(ProfileError) as err:
        options_for_profile("quanser")
    assert err.value.field == "profile" and "rig" in str(err.value)


@pytest.mark.parametrize("values,field", [
    ({"controller_rate_hz": 5.0}, "controller_rate_hz"),
    ({"controller_rate_hz": -1.0}, "controller_rate_hz"),
    ({"rotor_thrust_min": 3.0, "rotor_thrust_max": 2.0}, "rotor_thrust_min"),
    ({"plant_substeps": 1.5}, "plant_substeps"),
    ({"plant_substeps": 0}, "plant_substeps"),
    ({"gravity_sign": "down"}, "gravity_sign"),
    ({"reference_amplitude_roll": 4.0}, "reference_amplitude_roll"),
    ({"controller_rate_hz": 100000.0, "plant_substeps": 64, "t_final": 120.0}, "controller_rate_hz"),
])
def test_bad_rig_options_name_the_field(values, field):
    with pytest.raises(OptionError) as err:
        ModelOptions.from_dict(values)
    assert err.value.field == field


def test_the_effort_weight_and_the_worst_case_are_the_costs_they_claim():
    x = PRESETS["helitune_de"]["vector"]
    weight = 0.05
    runs = {s: simulate(x, s, RIG, max_points=2) for s in ROBUST_SCENARIOS}
    per = {s: r.rmse + weight * r.iacs / RIG.t_final for s, r in runs.items()}
    worst = HelicopterProblem(options=RIG, robust=True, robust_aggregate="worst", effort_weight=weight)
    mean = HelicopterProblem(options=RIG, robust=True, robust_aggregate="mean", effort_weight=weight)
    nominal = HelicopterProblem(options=RIG, effort_weight=weight)
    assert worst(x)[0] == pytest.approx(max(per.values()), rel=1e-12)
    assert mean(x)[0] == pytest.approx(np.mean(list(per.values())), rel=1e-12)
    assert nominal(x)[0] == pytest.approx(per["nominal"], rel=1e-12)
    assert HelicopterProblem(options=RIG)(x)[0] == runs["nominal"].rmse
    assert "worst" in worst.describe() and "0.05 IACS" in worst.describe()
    restored = HelicopterProblem.from_dict(worst.to_dict())
    assert restored(x)[0] == worst(x)[0]


@pytest.mark.parametrize("kwargs,field", [({"effort_weight": -0.1}, "effort_weight"),
                                          ({"effort_weight": float("nan")}, "effort_weight"),
                                          ({"robust_aggregate": "median"}, "robust_aggregate"),
                                          ({"robust_scenarios": ("nominal", "nominal")}, "robust_scenarios"),
                                          ({"robust_scenarios": ()}, "robust_scenarios")])
def test_bad_cost_options_name_the_field(kwargs, field):
    with pytest.raises(CostOptionError) as err:
        HelicopterProblem(**kwargs)
    assert err.value.field == field


def test_the_step_check_of_a_sampled_loop_doubles_the_plant_substeps():
    x = PRESETS["helitune_de"]["vector"]
    checked = HelicopterProblem(options=RIG, step_check=True)(x)[0]
    plain = simulate(x, "nominal", RIG, max_points=2).rmse
    finer = simulate(x, "nominal", RIG.refined(), max_points=2).rmse
    assert checked == max(plain, finer)


def _roll_step_at(start: float) -> Scenario:
    return Scenario(f"roll_step_{start}", "", "", disturbances=(Disturbance("roll", start, -0.2),))


def test_a_torque_step_acts_over_a_plant_substep_when_it_starts_before_the_substeps_midpoint():
    """The sampled plant holds each substep's torque at the substep's midpoint (kernel
    plant_rk4_step): a step starting 0.4 ms into a 1 ms substep acts over all of it, one starting
    0.6 ms in only from the next substep, and any start before the midpoint is the same run."""
    options = options_for_profile("rig_v1", {"t_final": 2.0})
    assert options.sampled and options.plant_substeps == 1 and options.disturbance_channel == "torque"
    early, before_mid, after_mid = (simulate("rig_v1_mpso", _roll_step_at(s), options, max_points=2)
                                    for s in (1.0001, 1.0004, 1.0006))
    assert (early.rmse, early.iacs) == (before_mid.rmse, before_mid.iacs)
    assert before_mid.rmse != after_mid.rmse
    assert abs(before_mid.rmse - after_mid.rmse) < 1e-3  # one substep apart, not another run
