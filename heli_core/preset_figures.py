"""The figures recorded with every preset: what its parameters give under its profile.

Above heli_core.simulate, which loads the presets (through decision and pid) from
preset_data, the data files' reader below it.
"""

from __future__ import annotations

from typing import Any

from .options import options_for_profile, profile_scenarios
from .simulate import simulate


def preset_metrics(params: Any, controller: str, profile: str) -> dict[str, dict[str, Any]]:
    """What a parameter set gives under its profile in each scenario: RMSE, IACS, boundedness,
    peak demanded rotor thrust, the saturated fraction and the RMSE with the plant step halved
    (the profile's scenarios)."""
    options = options_for_profile(profile)
    out = {}
    for scenario in profile_scenarios(profile):
        res = simulate(params, scenario, options, controller=controller, max_points=2)
        refined = simulate(params, scenario, options.refined(), controller=controller, max_points=2)
        act = res.actuators
        out[scenario] = {"rmse": res.rmse, "iacs": res.iacs, "diverged": res.diverged,
                         "peak_demand": act.peak_demand,
                         "saturated": max(act.saturated_front, act.saturated_back),
                         "rmse_refined": refined.rmse}
    return out
