"""The PID baseline (paper Figs. 4-7; docs/PAPER.md, item 10).

Three PIDs act through the same decoupling as the fuzzy controllers: roll and yaw give v1 and
v2, the pitch PID gives u2 from e_theta. The paper gives no gains; we place the poles of each
decoupled axis. Axis i is J x'' = L v (eq. 5, gravity left to the integral action), i.e. the
plant eta / s^2; with v = -(Kp e + Ki int e + Kd de/dt) the closed loop's characteristic
polynomial is s^3 + eta Kd s^2 + eta Kp s + eta Ki. A triple pole at -omega gives

    Kd = 3 omega / eta,   Kp = 3 omega^2 / eta,   Ki = omega^3 / eta.

The three omegas are chosen by a grid search on the nominal RMSE (``pid_tuning.tune_pole_frequencies``
over ``POLE_GRID``), with the pitch frequency capped at 32 rad/s so that the inner loop stays
well resolved by the integration step (omega dt <= 0.032 at dt = 1 ms) and the result does not
depend on the step. The search picked roll 1 rad/s, yaw 0.5 rad/s, pitch 32 rad/s.
"""

from __future__ import annotations

import numpy as np

from .params import NOMINAL_PLANT, PlantParams

PID_PARAM_NAMES = (
    "Kp_eps", "Ki_eps", "Kd_eps",
    "Kp_psi", "Ki_psi", "Kd_psi",
    "Kp_theta", "Ki_theta", "Kd_theta",
)
N_PID_PARAMS = len(PID_PARAM_NAMES)
DEFAULT_POLES = {"roll": 1.0, "yaw": 0.5, "pitch": 32.0}  # [rad/s], from tune_pole_frequencies
POLE_GRID = {  # [rad/s]
    "roll": (0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0),
    "yaw": (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0),
    "pitch": (8.0, 16.0, 24.0, 32.0),
}
# The rig versions: the same pole placement and grid search, on the rig campaign's cost (the worst
# over the profile's four scenarios of RMSE + 0.01 IACS / T) under the rotor limits and the 1 kHz
# sampling. Its pitch grid reaches lower: with rotors of 2.85 N the search chose the grid's lowest
# pitch frequency (8 rad/s) when the grid stopped there.
RIG_POLE_GRID = dict(POLE_GRID, pitch=(2.0, 4.0, 6.0, 8.0, 12.0, 16.0))
# profile rig_v1 (pid_rig_v1): tune_pole_frequencies(RIG_POLE_GRID) on that cost
RIG_V1_POLES = {"roll": 1.0, "yaw": 0.5, "pitch": 6.0}  # [rad/s]
# profile rig (rig v2, pid_rig): the same grid on that cost over the rig's scenarios, with the step
# check (the worse of the plant step and half of it, + 1 beyond 1e-3): pid_tuning.rig_pid_problem()
RIG_POLES = {"roll": 1.5, "yaw": 0.5, "pitch": 4.0}  # [rad/s]


def pid_gains_by_pole_placement(omega_roll: float = DEFAULT_POLES["roll"],
                                omega_yaw: float = DEFAULT_POLES["yaw"],
                                omega_pitch: float = DEFAULT_POLES["pitch"],
                                plant: PlantParams = NOMINAL_PLANT) -> np.ndarray:
    """Gains [Kp, Ki, Kd] x (roll, yaw, pitch) placing a triple pole at -omega on each axis."""
    eta_eps, eta_psi, eta_theta = plant.eta
    gains = []
    for omega, eta in ((omega_roll, eta_eps), (omega_yaw, eta_psi), (omega_pitch, eta_theta)):
        gains += [3.0 * omega**2 / eta, omega**3 / eta, 3.0 * omega / eta]
    return np.array(gains)


PID_PRESET = pid_gains_by_pole_placement()

# A PID search (a campaign with controller "pid": the optimizers on the 9 gains, on the fuzzy
# campaign's cost) draws every gain from 0 up to the gain of the grids' fastest poles, so that every
# PID the pole-placement grids can give (POLE_GRID, RIG_POLE_GRID) is inside the box, and its
# optimizers may leave the pole placement's structure (one triple pole per axis) behind.
PID_SEARCH_POLES = {axis: max(max(POLE_GRID[axis]), max(RIG_POLE_GRID[axis])) for axis in ("roll", "yaw", "pitch")}


def pid_search_bounds() -> np.ndarray:
    """(9, 2) the box of a PID search: [0, the gain at PID_SEARCH_POLES] for every gain (each
    gain of eq. pole placement grows with its pole frequency)."""
    upper = pid_gains_by_pole_placement(PID_SEARCH_POLES["roll"], PID_SEARCH_POLES["yaw"], PID_SEARCH_POLES["pitch"])
    return np.column_stack([np.zeros(N_PID_PARAMS), upper])


def _pid_presets() -> dict[str, dict]:
    """The PID presets of heli_core/data/presets: pid_baseline (paper), pid_rig (rig), pid_rig_v1."""
    from .preset_data import load_preset_files

    return {name: {"label": r["label"], "description": r["description"], "profile": r["profile"],
                   "poles": r["poles"], "vector": np.array([r["params"][n] for n in PID_PARAM_NAMES])}
            for name, r in load_preset_files().items() if r["controller"] == "pid"}


PID_PRESETS: dict[str, dict] = _pid_presets()


def pid_preset_for(profile: str) -> str:
    """The PID preset tuned for a model profile (pid_rig on the rig, pid_rig_v1 on rig_v1), else
    pid_baseline."""
    return next((name for name, p in PID_PRESETS.items() if p["profile"] == profile), "pid_baseline")
