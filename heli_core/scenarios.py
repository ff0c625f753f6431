"""The test cases: the paper's (section 5: nominal, mass x0.5, mass x1.5, step disturbances) and
the rig's (issue 25: mass changes the rotors can hold, disturbances at a stated fraction of each
axis's authority). Each model profile lists the ones it is judged on (options.PROFILES)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import FieldError
from .options import PROFILES, RIG_PITCH_LIMIT_DEG, RIG_ROTOR_THRUST_MAX
from .params import NOMINAL_PLANT


@dataclass(frozen=True)
class Disturbance:
    """A step of ``magnitude`` on one axis from ``start`` [s] to the end of the run."""

    axis: str  # "roll" | "pitch" | "yaw"
    start: float  # [s]
    magnitude: float  # [N m] or [rad], see ModelOptions.disturbance_channel


AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class Scenario:
    name: str
    label: str
    description: str
    mass_scale: float = 1.0
    disturbances: tuple[Disturbance, ...] = field(default_factory=tuple)

    def disturbance_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(start times, magnitudes) per axis in kernel order (roll, pitch, yaw); inf = none."""
        starts = np.full(3, np.inf)
        mags = np.zeros(3)
        for d in self.disturbances:
            i = AXES.index(d.axis)
            starts[i] = d.start
            mags[i] = d.magnitude
        return starts, mags

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "label": self.label, "description": self.description,
            "mass_scale": self.mass_scale,
            "disturbances": [{"axis": d.axis, "start": d.start, "magnitude": d.magnitude}
                             for d in self.disturbances],
            "profiles": [p.name for p in PROFILES.values() if self.name in p.scenarios],
        }


# The rig's scenarios (docs/MODEL.md, "Rig scenarios"). A body mass change of 10 % moves the
# hover thrust by g 0.1 M_h = 1.40 N against 0.925 N nominal: x0.9 needs -0.47 N, x1.1 +2.32 N, at
# most 41 % of the two rotors' 5.70 N (and 17 % of the reverse collective at reverse factor 0.5).
# x0.5 and x1.5 with gravity need -6.07 N and +7.92 N: not flyable.
RIG_MASS_CHANGE = 0.1
# Each disturbance is this fraction of its axis's authority about the nominal hover (physical
# gravity, rotors +-2.85 N, pitch stops +-32 deg): roll L_a (2 F_max - u_hover) = 3.15 N m,
# pitch L_h (2 F_max - u_hover) = 0.85 N m, yaw L_a u_hover tan(32 deg) = 0.38 N m.
RIG_DISTURBANCE_FRACTION = 0.2
_RIG_HOVER = NOMINAL_PLANT.scaled(1.0, gravity_sign="physical").hover_thrust
RIG_AXIS_AUTHORITY = {  # [N m]
    "roll": NOMINAL_PLANT.L_a * (2 * RIG_ROTOR_THRUST_MAX - _RIG_HOVER),
    "pitch": NOMINAL_PLANT.L_h * (2 * RIG_ROTOR_THRUST_MAX - _RIG_HOVER),
    "yaw": NOMINAL_PLANT.L_a * _RIG_HOVER * float(np.tan(np.radians(RIG_PITCH_LIMIT_DEG))),
}
_RIG_STEPS = {"roll": 12.0, "pitch": 14.0, "yaw": 16.0}  # [s] the paper's instants

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("nominal", "Nominal", "Table 1 plant, no disturbance."),
        Scenario("mass_half", "Mass x0.5", "Helicopter body mass halved (Figs. 5).", mass_scale=0.5),
        Scenario("mass_1_5", "Mass x1.5", "Helicopter body mass x1.5 (Figs. 6).", mass_scale=1.5),
        Scenario(
            "disturbance", "Disturbances",
            "Steps of 1, 1 and 0.1 on roll, pitch and yaw at 12, 14 and 16 s (Figs. 7).",
            disturbances=(Disturbance("roll", 12.0, 1.0), Disturbance("pitch", 14.0, 1.0),
                          Disturbance("yaw", 16.0, 0.1)),
        ),
        *(Scenario(name, f"Mass x{scale:g}", f"Body mass x{scale:g}; with the rig profile's gravity included, the "
                   f"hover thrust goes from {_RIG_HOVER:.2f} N to "
                   f"{NOMINAL_PLANT.scaled(scale, 'inertia_and_gravity', 'physical').hover_thrust:.2f} N.",
                   mass_scale=scale)
          for name, scale in (("mass_0_9", 1.0 - RIG_MASS_CHANGE), ("mass_1_1", 1.0 + RIG_MASS_CHANGE))),
        Scenario(
            "disturbance_rig", "Disturbances (rig)",
            "Torque steps of " + ", ".join(f"{RIG_DISTURBANCE_FRACTION * RIG_AXIS_AUTHORITY[a]:.3f}" for a in AXES)
            + f" N m on roll, pitch and yaw at 12, 14 and 16 s: {RIG_DISTURBANCE_FRACTION:.0%} of each axis's "
            "authority about the hover.",
            disturbances=tuple(Disturbance(a, _RIG_STEPS[a], round(RIG_DISTURBANCE_FRACTION * RIG_AXIS_AUTHORITY[a], 4))
                               for a in AXES),
        ),
    )
}


class ScenarioError(FieldError):
    """An unknown scenario name (``name``); the field is "scenario"."""

    def __init__(self, name: str) -> None:
        super().__init__("scenario", f"unknown scenario {name!r}; valid: {sorted(SCENARIOS)}")
        self.name = name


def get_scenario(name: str | Scenario) -> Scenario:
    if isinstance(name, Scenario):
        return name
    if name not in SCENARIOS:
        raise ScenarioError(name)
    return SCENARIOS[name]
