"""The paper's test cases (section 5): nominal, mass x0.5, mass x1.5, step disturbances."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import FieldError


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
        }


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
