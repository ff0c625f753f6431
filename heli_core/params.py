"""Plant parameters of the 3-DOF helicopter (paper eq. 1, Table 1).

Table 1's values match a Quanser 3-DOF helicopter: J_eps = M_h L_a^2 + M_w L_w^2 and
J_theta = M_h L_h^2. The printed table calls the yaw inertia "J_eps" a second time; it is J_psi.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

MASS_MODELS = ("inertia_only", "inertia_and_gravity")
GRAVITY_SIGNS = ("as_printed", "physical")


@dataclass(frozen=True)
class PlantParams:
    """Physical constants of the helicopter, with a scale on the body mass M_h.

    The inertias are Table 1's nominal values; a mass change adds (scale - 1) * M_h * L^2 to
    each inertia that M_h enters, and, with ``mass_model="inertia_and_gravity"``, to the
    gravity torque too (docs/PAPER.md, item 9).
    """

    M_h: float = 1.426  # [kg] mass of the helicopter body
    M_w: float = 1.870  # [kg] mass of the counterweight
    L_a: float = 0.660  # [m] roll axis to the body's centre of mass
    L_w: float = 0.470  # [m] roll axis to the counterweight
    L_h: float = 0.178  # [m] pitch axis to each motor
    J_eps_nominal: float = 1.0348  # [kg m^2] inertia about the roll (elevation) axis
    J_theta_nominal: float = 0.0451  # [kg m^2] inertia about the pitch axis
    J_psi_nominal: float = 1.0348  # [kg m^2] inertia about the yaw (travel) axis
    g: float = 9.81  # [m/s^2]
    mass_scale: float = 1.0  # [-] multiplies M_h (robustness scenarios)
    mass_model: str = "inertia_only"
    gravity_sign: str = "as_printed"  # eq. 1's +g(...) cos eps, or the rig's physical -g(...) cos eps

    def __post_init__(self) -> None:
        if self.gravity_sign not in GRAVITY_SIGNS:
            raise ValueError(f"gravity_sign must be one of {GRAVITY_SIGNS}, got {self.gravity_sign!r}")
        if self.mass_model not in MASS_MODELS:
            raise ValueError(f"mass_model must be one of {MASS_MODELS}, got {self.mass_model!r}")
        if not (0.0 < self.mass_scale <= 10.0):
            raise ValueError(f"mass_scale must be in (0, 10], got {self.mass_scale}")

    @property
    def extra_body_mass(self) -> float:
        """[kg] mass added to (or removed from) the body by ``mass_scale``."""
        return (self.mass_scale - 1.0) * self.M_h

    @property
    def J_eps(self) -> float:
        return self.J_eps_nominal + self.extra_body_mass * self.L_a**2

    @property
    def J_theta(self) -> float:
        return self.J_theta_nominal * self.mass_scale

    @property
    def J_psi(self) -> float:
        return self.J_psi_nominal + self.extra_body_mass * self.L_a**2

    @property
    def gravity_mass_h(self) -> float:
        """[kg] body mass seen by the gravity term of eq. 1."""
        if self.mass_model == "inertia_and_gravity":
            return self.M_h * self.mass_scale
        return self.M_h

    @property
    def gravity_torque_coefficient(self) -> float:
        """[N m] +g (M_h L_a - M_w L_w) as printed in eq. 1, or its negative (physical: with eps
        positive upward the heavier body side pulls the arm down)."""
        torque = self.g * (self.gravity_mass_h * self.L_a - self.M_w * self.L_w)
        return -torque if self.gravity_sign == "physical" else torque

    @property
    def hover_thrust(self) -> float:
        """[N] u1 that holds eps = 0, theta = 0 against gravity (negative: rotors push down)."""
        return -self.gravity_torque_coefficient / self.L_a

    @property
    def eta(self) -> tuple[float, float, float]:
        """Input gains of the decoupled system (eq. 18): (eta_eps, eta_psi, eta_theta)."""
        return (self.L_a / self.J_eps, self.L_a / self.J_psi, self.L_h / self.J_theta)

    def scaled(self, mass_scale: float, mass_model: str | None = None,
               gravity_sign: str | None = None) -> "PlantParams":
        return replace(self, mass_scale=mass_scale, mass_model=mass_model or self.mass_model,
                       gravity_sign=gravity_sign or self.gravity_sign)

    def to_array(self) -> np.ndarray:
        """Packed for the numba kernel: [g*(M_h L_a - M_w L_w), L_a, L_h, J_eps, J_theta, J_psi]."""
        return np.array(
            [self.gravity_torque_coefficient, self.L_a, self.L_h, self.J_eps, self.J_theta, self.J_psi],
            dtype=np.float64,
        )


NOMINAL_PLANT = PlantParams()
