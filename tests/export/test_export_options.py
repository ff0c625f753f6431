"""The exported controller follows every option it reads, not only the profiles' values: each variant
below changes one choice the controller makes (or one the plant makes around it) and the C and the
Python controller still fly as the kernel, bit for bit, over a short run."""

from __future__ import annotations

import pytest

from heli_core.export import ExportError, SampledController, controller_config
from heli_core.export.lockstep import compare_with_kernel, run_lockstep
from heli_core.export.native import NativeController
from heli_core.options import options_for_profile

from conftest import LOCKSTEP_RESULTS

SHORT = {"t_final": 4.0}
VARIANTS = [
    ("rig", "rig_mpso", "fuzzy", {"k_role": "output_gain"}),
    ("rig", "rig_mpso", "fuzzy", {"k_role": "robust_term"}),
    ("rig", "rig_mpso", "fuzzy", {"adaptation_leakage": 0.5}),
    ("rig", "rig_mpso", "fuzzy", {"measurement_noise": 0.002, "noise_seed": 7}),
    ("rig", "rig_mpso", "fuzzy", {"rate_estimate": "exact"}),
    ("rig", "rig_mpso", "fuzzy", {"sensing": "exact", "rate_estimate": "exact", "motor_time_constant": 0.0}),
    ("rig", "rig_mpso", "fuzzy", {"rotor_allocation": "per_rotor", "rotor_thrust_max": 1.5}),
    ("rig", "rig_mpso", "fuzzy", {"pitch_rate_reference": "neglected"}),
    ("rig", "rig_mpso", "fuzzy", {"rotor_gain_front": 0.9, "reverse_thrust_factor": 0.6}),
    ("rig", "rig_mpso", "fuzzy", {"controller_rate_hz": 500.0, "plant_substeps": 4}),
    ("rig", "pid_rig", "pid", {"pid_derivative": "error"}),
    ("rig", "pid_rig", "pid", {"pid_anti_windup": "none", "rotor_thrust_max": 1.0}),
    ("rig", "pid_rig", "pid", {"rotor_thrust_max": 0.8, "roll_limit": True}),
    # conditional integration asks whether a commanded force was clipped, not whether the propeller
    # gives its command: a gain or a reversed rotor is not a saturation (kernel.loop, the export)
    ("rig", "pid_rig", "pid", {"rotor_gain_front": 0.9, "reverse_thrust_factor": 0.6}),
    ("paper", "helitune_de", "fuzzy", {"controller_rate_hz": 1000.0}),
    ("paper", "helitune_de", "fuzzy", {"lyapunov_q": 3.0, "pitch_limit_deg": 20.0}),
]


@pytest.mark.parametrize("profile,name,kind,overrides", VARIANTS,
                         ids=[f"{v[1]}-{'-'.join(v[3])}" for v in VARIANTS])
def test_variant_flies_as_the_kernel(c_libraries, profile, name, kind, overrides) -> None:
    options = options_for_profile(profile, {**SHORT, **overrides})
    config = controller_config(name, kind, options)
    for build, controller in (("C -O2", NativeController(c_libraries["-O2"], config)),
                              ("Python", SampledController(config))):
        run = run_lockstep(controller, options, "disturbance_rig" if profile == "rig" else "disturbance", kind)
        cmp = compare_with_kernel(run, name, options, "disturbance_rig" if profile == "rig" else "disturbance", kind)
        LOCKSTEP_RESULTS.append((name, "+".join(overrides), build, cmp.worst, cmp.figures_equal))
        assert cmp.worst == 0.0, f"{build} {overrides}: {cmp.max_relative}"
        assert cmp.figures_equal, f"{build} {overrides}: RMSE {cmp.rmse}, IACS {cmp.iacs}"


def test_angle_channel_disturbances_are_refused() -> None:
    with pytest.raises(ExportError) as err:
        controller_config("rig_mpso", "fuzzy", options_for_profile("rig", {"disturbance_channel": "angle"}))
    assert err.value.field == "options" and "disturbance_channel" in str(err.value)


def test_a_controller_kind_outside_the_two_is_refused() -> None:
    with pytest.raises(ExportError) as err:
        controller_config("rig_mpso", "lqr", options_for_profile("rig"))
    assert err.value.field == "controller"
