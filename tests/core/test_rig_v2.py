"""Rig v2 (issue 25): the profile `rig` senses and drives as the Quanser rig does, and is judged on
scenarios the rig can survive; `rig_v1` keeps the ideal rig of before, so what was published under
it still recomputes. The magnitudes are recomputed here from Table 1 and the rotor limits, not
read back from heli_core.scenarios."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from heli_core.campaign.config import CampaignConfig, upgrade_config
from heli_core.cost import CostSpec
from heli_core.options import PROFILES, options_for_profile, profile_of, profile_scenarios
from heli_core.params import NOMINAL_PLANT
from heli_core.pid import PID_PARAM_NAMES, RIG_POLE_GRID, RIG_POLES, pid_gains_by_pole_placement
from heli_core.pid_tuning import rig_pid_problem, tune_pole_frequencies
from heli_core.preset_data import load_preset_files
from heli_core.robustness import force_variation, robustness_sweep
from heli_core.scenarios import SCENARIOS
from heli_core.simulate import simulate
from heli_core.spec import OptimizationSpec, upgrade

F_MAX = 0.1188 * 24.0  # [N] one rotor: K_f x 24 V (Quanser)
G, M_H, M_W, L_A, L_W, L_H = 9.81, 1.426, 1.870, 0.660, 0.470, 0.178  # Table 1


def _hover(mass_scale: float) -> float:
    """[N] u1 holding eps = 0 with physical gravity, the body mass scaled, gravity included."""
    return G * (mass_scale * M_H * L_A - M_W * L_W) / L_A


def test_the_rig_profile_turns_on_what_the_rig_has_and_rig_v1_keeps_the_ideal_rig():
    rig, v1 = options_for_profile("rig"), options_for_profile("rig_v1")
    assert (rig.sensing, rig.rate_estimate, rig.rotor_allocation) == ("encoders", "filtered_derivative",
                                                                     "collective_first")
    assert (rig.pitch_limit_deg, rig.mass_model, rig.pid_anti_windup, rig.pid_derivative) == \
        (32.0, "inertia_and_gravity", "conditional", "measurement")
    assert rig.motor_time_constant > 0 and rig.sampled and rig.rotor_limits and rig.roll_limit
    assert (v1.sensing, v1.rate_estimate, v1.rotor_allocation, v1.motor_time_constant, v1.pitch_limit_deg,
            v1.mass_model) == ("exact", "exact", "per_rotor", 0.0, 45.0, "inertia_only")
    assert profile_of(rig) == "rig" and profile_of(v1) == "rig_v1"
    assert profile_scenarios("rig") == ("nominal", "mass_0_9", "mass_1_1", "disturbance_rig")
    assert profile_scenarios("rig_v1") == profile_scenarios("paper") == ("nominal", "mass_half", "mass_1_5",
                                                                          "disturbance")
    assert PROFILES["rig"].to_dict()["scenarios"] == list(profile_scenarios("rig"))


def test_the_rig_mass_changes_are_ones_the_rotors_can_hold_and_the_papers_are_not():
    hover = _hover(1.0)
    assert hover == pytest.approx(NOMINAL_PLANT.scaled(1.0, gravity_sign="physical").hover_thrust)
    for name in ("mass_0_9", "mass_1_1"):
        need = _hover(SCENARIOS[name].mass_scale)
        assert abs(need) < 0.45 * 2 * F_MAX, name  # margin left for tracking
        if need < 0:  # pushed down: within half the reverse collective at the sweep's weakest factor, 0.5
            assert -need < 0.5 * (0.5 * 2 * F_MAX), name
        scen_plant = NOMINAL_PLANT.scaled(SCENARIOS[name].mass_scale, "inertia_and_gravity", "physical")
        assert scen_plant.hover_thrust == pytest.approx(need)
    for name in ("mass_half", "mass_1_5"):  # the paper's, with gravity: beyond both rotors
        assert abs(_hover(SCENARIOS[name].mass_scale)) > 2 * F_MAX, name


def test_the_rig_disturbances_are_a_fifth_of_each_axis_authority_about_the_hover():
    hover = _hover(1.0)
    authority = {"roll": L_A * (2 * F_MAX - hover), "pitch": L_H * (2 * F_MAX - hover),
                 "yaw": L_A * hover * math.tan(math.radians(32.0))}
    steps = {d.axis: d for d in SCENARIOS["disturbance_rig"].disturbances}
    assert set(steps) == set(authority)
    for axis, d in steps.items():
        assert d.magnitude == pytest.approx(0.2 * authority[axis], abs=1e-4), axis
        assert d.magnitude < authority[axis]
    assert (steps["roll"].start, steps["pitch"].start, steps["yaw"].start) == (12.0, 14.0, 16.0)
    paper_pitch = next(d for d in SCENARIOS["disturbance"].disturbances if d.axis == "pitch").magnitude
    assert paper_pitch > authority["pitch"]  # the paper's 1 N m pitch step: beyond the rig's pitch authority


def test_a_scenario_lists_the_profiles_judged_on_it():
    assert SCENARIOS["mass_0_9"].to_dict()["profiles"] == ["rig"]
    assert SCENARIOS["mass_half"].to_dict()["profiles"] == ["paper", "rig_v1"]
    assert set(SCENARIOS["nominal"].to_dict()["profiles"]) == set(PROFILES)


def test_the_robust_cost_is_over_the_profiles_scenarios_from_spec_to_campaign():
    cost = CostSpec(robust=True, robust_aggregate="worst")
    spec = OptimizationSpec.build(algorithm="pso", iterations=2, population=6, seed=0, cost=cost, profile="rig")
    assert spec.problem().robust_scenarios == profile_scenarios("rig")
    assert "mass_0_9, mass_1_1, disturbance_rig" in spec.problem().describe()
    paper = OptimizationSpec.build(algorithm="pso", iterations=2, population=6, seed=0, cost=cost)
    assert paper.problem().robust_scenarios == profile_scenarios("paper")
    config = CampaignConfig(runs=1, iterations=1, population=6, algorithms=("pso",), cost=cost, profile="rig")
    assert config.scenarios == profile_scenarios("rig") and "disturbance_rig" in config.cost_description
    assert config.problem().robust_scenarios == profile_scenarios("rig")


def test_what_was_stored_under_rig_before_v2_reads_back_as_rig_v1():
    old_spec = OptimizationSpec.build(algorithm="pso", iterations=2, population=6, seed=0, profile="rig_v1").to_dict()
    old_spec |= {"spec_version": 1, "profile": "rig"}
    assert upgrade(old_spec)["profile"] == "rig_v1"
    assert OptimizationSpec.from_dict(old_spec).options == options_for_profile("rig_v1")
    today = OptimizationSpec.build(algorithm="pso", iterations=2, population=6, seed=0, profile="rig").to_dict()
    assert upgrade(today)["profile"] == "rig"  # a spec of today keeps its rig
    assert upgrade_config({"format": 2, "profile": "rig"})["profile"] == "rig_v1"
    assert upgrade_config({"format": 3, "profile": "rig"})["profile"] == "rig"


RIG_PRESETS = [name for name, r in load_preset_files().items() if r["profile"] == "rig"]
ROBUSTNESS = Path(__file__).resolve().parents[2] / "docs" / "results" / "robustness"


def test_both_kinds_of_controller_have_a_rig_v2_preset():
    kinds = {load_preset_files()[name]["controller"] for name in RIG_PRESETS}
    assert kinds == {"fuzzy", "pid"}, RIG_PRESETS


@pytest.mark.parametrize("name", RIG_PRESETS)
@pytest.mark.parametrize("scenario", profile_scenarios("rig"))
def test_a_rig_preset_flies_every_rig_scenario_as_the_rig_would(name, scenario):
    """Bounded; forces within the rotors' limits; the controller read encoder counts; the applied
    collective thrust never opposes a demand above the hover thrust; the propellers do not chatter."""
    record = load_preset_files()[name]
    options = options_for_profile("rig")
    res = simulate(record["params"], scenario, options, controller=record["controller"])
    assert not res.diverged and res.t_end == options.t_final
    for force in ("F_f", "F_b", "F_f_rotor", "F_b_rotor"):
        assert np.all(np.abs(res.series[force]) <= options.rotor_thrust_max + 1e-12), force
    for angle, counts in (("eps", 4096), ("theta", 4096), ("psi", 8192)):
        steps = res.series[f"{angle}_measured"] / (2 * math.pi / counts)
        assert np.max(np.abs(steps - np.round(steps))) < 1e-6, angle  # on the encoder grid
        assert np.any(res.series[f"{angle}_measured"] != res.series[angle]), angle  # and not the true angle
    hover = NOMINAL_PLANT.scaled(SCENARIOS[scenario].mass_scale, options.mass_model, options.gravity_sign).hover_thrust
    above = res.series["u1"] > max(hover, 0.0)
    assert above.any() and np.all(res.series["u1_applied"][above] > 0)
    assert force_variation(res) <= 200.0


@pytest.mark.parametrize("name", RIG_PRESETS)
def test_a_rig_presets_published_sweep_is_what_the_sweep_gives_and_holds_95_percent(name):
    record = load_preset_files()[name]
    stored = json.loads((ROBUSTNESS / f"{name}-nominal-200-seed0.json").read_text())
    sweep = robustness_sweep(name, options_for_profile("rig"), draws=200, seed=0, controller=record["controller"])
    assert sweep.to_dict() == stored
    assert sweep.bounded_fraction >= 0.95


def test_the_rig_pid_is_the_pole_grids_choice_on_the_rig_v2_cost():
    """pid.RIG_POLES is what the grid search picks on pid_tuning.rig_pid_problem(), and pid_rig's
    gains are that pole placement (the search reruns: 336 pole triples, one batch)."""
    poles, cost = tune_pole_frequencies(RIG_POLE_GRID, problem=rig_pid_problem())
    assert poles == RIG_POLES and cost < 1.0
    record = load_preset_files()["pid_rig"]
    gains = pid_gains_by_pole_placement(poles["roll"], poles["yaw"], poles["pitch"])
    assert [record["params"][n] for n in PID_PARAM_NAMES] == pytest.approx(gains.tolist(), rel=1e-15)
    assert record["poles"] == RIG_POLES and rig_pid_problem().robust_scenarios == profile_scenarios("rig")
