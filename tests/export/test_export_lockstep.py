"""Issue 27 item 2: the exported controller, flown on our plant one sample at a time, is the kernel's
controller: every output equal (aim: bit for bit; allowed: 1e-12 relative) at every sample of the
20 s, and the run's RMSE and IACS the kernel's, for every published preset in every scenario of
its profile; the C at -O0, -O2 and -O3, and the Python SampledController."""

from __future__ import annotations

import pytest

from heli_core.decision import PRESETS
from heli_core.export import SampledController, controller_config
from heli_core.export.lockstep import compare_with_kernel, run_lockstep
from heli_core.export.native import NativeController
from heli_core.options import options_for_profile, profile_scenarios
from heli_core.pid import PID_PRESETS

from conftest import LOCKSTEP_RESULTS

TOLERANCE = 1e-12
CASES = [(name, "fuzzy" if name in PRESETS else "pid", record["profile"], scenario)
         for name, record in [*PRESETS.items(), *PID_PRESETS.items()]
         for scenario in profile_scenarios(record["profile"])]


def _check(controller, name: str, kind: str, profile: str, scenario: str, build: str) -> None:
    options = options_for_profile(profile)
    run = run_lockstep(controller, options, scenario, kind)
    cmp = compare_with_kernel(run, name, options, scenario, kind)
    LOCKSTEP_RESULTS.append((name, scenario, build, cmp.worst, cmp.figures_equal))
    assert cmp.samples[0] == cmp.samples[1], f"{name}/{scenario}: the runs lasted {cmp.samples} samples"
    assert cmp.worst <= TOLERANCE, f"{name}/{scenario} ({build}): outputs differ: {cmp.max_relative}"
    assert cmp.rmse[0] == cmp.rmse[1], f"{name}/{scenario}: RMSE {cmp.rmse}"
    assert cmp.iacs[0] == cmp.iacs[1], f"{name}/{scenario}: IACS {cmp.iacs}"


@pytest.mark.parametrize("build", ["-O0", "-O2", "-O3"])
@pytest.mark.parametrize("name,kind,profile,scenario", CASES, ids=[f"{c[0]}-{c[3]}" for c in CASES])
def test_c_controller_flies_as_the_kernel(c_libraries, build, name, kind, profile, scenario) -> None:
    config = controller_config(name, kind, options_for_profile(profile))
    _check(NativeController(c_libraries[build], config), name, kind, profile, scenario, f"C {build}")


@pytest.mark.parametrize("name,kind,profile,scenario", CASES, ids=[f"{c[0]}-{c[3]}" for c in CASES])
def test_python_controller_flies_as_the_kernel(name, kind, profile, scenario) -> None:
    config = controller_config(name, kind, options_for_profile(profile))
    _check(SampledController(config), name, kind, profile, scenario, "Python")


def test_lockstep_sees_a_different_controller(c_libraries) -> None:
    """The comparison can fail: the same C controller with one gain changed in its last digit is
    caught at some sample, and its RMSE differs."""
    options = options_for_profile("rig")
    config = controller_config("rig_mpso", "fuzzy", options)
    coef = list(config.coef)
    coef[1] = coef[1] * (1 + 2 ** -52)  # K_psi, one ulp up
    nudged = type(config)(**{**config.to_dict(), "coef": tuple(coef)})
    run = run_lockstep(NativeController(c_libraries["-O2"], nudged), options, "nominal", "fuzzy")
    cmp = compare_with_kernel(run, "rig_mpso", options, "nominal", "fuzzy")
    assert cmp.worst > 0.0
    assert cmp.rmse[0] != cmp.rmse[1]
