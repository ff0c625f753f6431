"""The PID's conditional integration holds an integral on a saturation: a commanded force clipped,
not a propeller that gives other than its command (a rotor gain, a reversed rotor). With rotors
that never clip, conditional integration is no integration rule at all: the run is the run
without it, bit for bit, whatever the gains. Before the fix the kernel compared the propellers'
forces with the demands, so a gain of 0.9 counted as saturated all the time and held the
integrals whenever the error had their sign (the export, which compares its commands, disagreed:
tests/export/test_export_options.py)."""

from __future__ import annotations

import numpy as np
import pytest

from heli_core.options import options_for_profile
from heli_core.reference import reference_simulate_sampled
from heli_core.simulate import simulate

UNCLIPPED = {"t_final": 6.0, "rotor_thrust_min": -100.0, "rotor_thrust_max": 100.0,
             "rotor_gain_front": 0.9, "reverse_thrust_factor": 0.6}


@pytest.mark.parametrize("scenario", ["nominal", "disturbance_rig"])
def test_with_rotors_that_never_clip_conditional_integration_changes_nothing(scenario):
    """The rig's PID (sampled at 1 kHz, encoders, the motor lag) with rotors of +-100 N."""
    runs = {rule: simulate("pid_rig", scenario, options_for_profile("rig", {**UNCLIPPED, "pid_anti_windup": rule}),
                           controller="pid")
            for rule in ("none", "conditional")}
    none, conditional = runs["none"], runs["conditional"]
    assert not none.diverged
    assert np.max(np.abs(none.series["F_f"])) < 100.0 and np.max(np.abs(none.series["F_b"])) < 100.0
    for name, series in none.series.items():
        assert np.array_equal(series, conditional.series[name], equal_nan=True), name
    assert none.rmse == conditional.rmse
    # and no sample counts as saturated: the commands are the demands, the propellers' forces are not
    assert none.actuators.saturated_front == none.actuators.saturated_back == 0.0
    assert np.array_equal(none.series["F_f"], none.series["F_f_demand"])
    assert not np.array_equal(none.series["F_f_rotor"], none.series["F_f"])


def test_the_reference_model_agrees():
    """heli_core.reference, the kernel's independent check, has the same rule."""
    options = {rule: options_for_profile("rig", {**UNCLIPPED, "t_final": 1.0, "pid_anti_windup": rule})
               for rule in ("none", "conditional")}
    none, conditional = (reference_simulate_sampled("pid_rig", "nominal", options[rule], controller="pid")
                         for rule in ("none", "conditional"))
    assert np.isfinite(none["rmse"]) and none["rmse"] == conditional["rmse"]
