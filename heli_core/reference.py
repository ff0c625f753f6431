"""A slow, obviously-correct reference of the closed loop: the same equations written as a
plain Python right-hand side and integrated by scipy's ``solve_ivp`` (RK45/DOP853, tight
tolerances). It exists only to test the compiled kernel and to benchmark against it.

The pitch's limited integrator is modelled as a hybrid system with solve_ivp events: when the
pitch reaches +-limit moving outward it sticks there (rate zero) until its acceleration points
inward again. The optional roll limit is not modelled: compare runs with it off. theta_d's
clip is algebraic and is modelled. Disturbance steps are handled by integrating piecewise
between their start times.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from .decision import N_RULES
from .kernel import COS_FLOOR, KPD_FLOOR
from .options import ModelOptions
from .params import NOMINAL_PLANT
from .scenarios import Scenario, get_scenario
from .simulate import ROLL_LIMITS_DEG, resolve_params


_MASK64 = (1 << 64) - 1


def noise_sample(seed: int, k: int, axis: int) -> float:
    """kernel.loop.noise_sample written with Python integers: splitmix64 of (seed, k, axis), four
    16-bit uniforms, their centred and scaled sum."""
    z = (seed * (1 << 32) + k * 4 + axis + 0x9E3779B97F4A7C15) & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    z ^= z >> 31
    total = sum((((z >> (16 * i)) & 0xFFFF) + 0.5) / 65536.0 for i in range(4))
    return (total - 2.0) * math.sqrt(3.0)


def _lyapunov(kp: float, kd: float, q: float) -> tuple[float, float]:
    from scipy.linalg import solve_continuous_lyapunov

    kp, kd = max(kp, KPD_FLOOR), max(kd, KPD_FLOOR)
    a = np.array([[0.0, 1.0], [-kp, -kd]])
    p = solve_continuous_lyapunov(a.T, -q * np.eye(2))
    return float(p[0, 1]), float(p[1, 1])


class ReferenceLoop:
    """The closed loop's right-hand side, in plain Python."""

    def __init__(self, x: np.ndarray, scenario: Scenario, options: ModelOptions, controller: str) -> None:
        self.x = np.asarray(x, dtype=float)
        self.options = options
        self.controller = controller
        plant = NOMINAL_PLANT.scaled(scenario.mass_scale, options.mass_model, options.gravity_sign)
        self.plant = plant
        self.eta_hat = NOMINAL_PLANT.eta
        self.dist_start, self.dist_mag = scenario.disturbance_arrays()
        self.pitch_limit = math.radians(options.pitch_limit_deg)
        if controller == "fuzzy":
            x = self.x
            self.k = x[0:3]
            self.p12, self.p22 = _lyapunov(x[3], x[4], options.lyapunov_q)
            self.gamma_ep = x[5:12]
            self.gamma_t = x[12:19]
            self.centres_e = np.concatenate([-x[19:22], [0.0], x[19:22][::-1]])
            self.centres_de = np.concatenate([-x[22:25], [0.0], x[22:25][::-1]])
            self.n_state = 7 + 3 * N_RULES
        else:
            self.n_state = 7 + 3

    def reference(self, t: float) -> tuple[float, float]:
        """The unit sigmoid of eq. 20 and its derivative (each axis scales it by its amplitude)."""
        rate = self.options.reference_rate
        r = 1.0 / (1.0 + math.exp(-rate * (t + self.options.reference_shift)))
        return r, rate * r * (1.0 - r)

    def commanded_forces(self, u1: float, u2: float) -> tuple[float, float]:
        """(F_f, F_b) [N] commanded: the demanded ones; with the rotor limits, allocated (per rotor
        or collective first) and clipped. One that differs from its demand is a saturation."""
        f_front, f_back = 0.5 * (u1 + u2), 0.5 * (u1 - u2)
        if not self.options.rotor_limits:
            return f_front, f_back
        low, high = self.options.rotor_thrust_min, self.options.rotor_thrust_max
        if self.options.rotor_allocation == "collective_first":  # u1 first, u2 gets what is left
            u1 = min(max(u1, 2 * low), 2 * high)
            u2 = min(max(u2, max(2 * low - u1, u1 - 2 * high)), min(2 * high - u1, u1 - 2 * low))
            f_front, f_back = 0.5 * (u1 + u2), 0.5 * (u1 - u2)
        return min(max(f_front, low), high), min(max(f_back, low), high)

    def rotor_forces(self, u1: float, u2: float) -> tuple[float, float]:
        """(F_f, F_b) [N] applied: the commanded ones as the propellers give them."""
        return self.propeller_forces(*self.commanded_forces(u1, u2))

    def propeller_forces(self, f_front: float, f_back: float) -> tuple[float, float]:
        """What the propellers give for commanded forces: with the rotor limits, a reversed rotor's
        force times reverse_thrust_factor, then each rotor's gain."""
        if not self.options.rotor_limits:
            return f_front, f_back
        r = self.options.reverse_thrust_factor
        f_front, f_back = (f_front if f_front >= 0 else r * f_front), (f_back if f_back >= 0 else r * f_back)
        return self.options.rotor_gain_front * f_front, self.options.rotor_gain_back * f_back

    def plant_derivative(self, t: float, y: np.ndarray, u1: float, u2: float,
                         torque_time: float | None = None) -> np.ndarray:
        """Eq. 1 with applied inputs u1, u2 [N] and the scenario's torques at ``torque_time``
        (default t; the sampled loop holds them over each interval, from its midpoint)."""
        eps, deps, theta, dtheta, psi, dpsi = y[:6]
        torque = np.where((t if torque_time is None else torque_time) >= self.dist_start, self.dist_mag, 0.0)
        if self.options.disturbance_channel == "angle":
            torque = np.zeros(3)
        p = self.plant
        return np.array([
            deps, (p.gravity_torque_coefficient * math.cos(eps) + p.L_a * math.cos(theta) * u1 + torque[0]) / p.J_eps,
            dtheta, (p.L_h * u2 + torque[1]) / p.J_theta,
            dpsi, (p.L_a * math.cos(eps) * math.sin(theta) * u1 + torque[2]) / p.J_psi])

    def firing(self, x1: float, x2: float) -> np.ndarray:
        log_f = -0.5 * ((x1 - self.centres_e) ** 2 + (x2 - self.centres_de) ** 2)
        f = np.exp(log_f - log_f.max())
        return f / f.sum()

    def fuzzy(self, e: float, de: float, k: float, gamma: np.ndarray, w: np.ndarray, eta: float):
        role = self.options.k_role
        phi = self.firing(k * e, k * de) if role == "input_scaling" else self.firing(e, de)
        s = self.p12 * e + self.p22 * de
        out = float(phi @ w)
        if role == "output_gain":
            out *= k
        elif role == "robust_term":
            out -= k * s
        return out, -gamma * phi * eta * s - self.options.adaptation_leakage * w

    def signals_and_derivative(self, t: float, y: np.ndarray) -> tuple[dict, np.ndarray]:
        eps, deps, theta, dtheta, psi, dpsi, z = y[:7]
        r, dr = self.reference(t)
        active = t >= self.dist_start
        d = np.where(active, self.dist_mag, 0.0)
        if self.options.disturbance_channel == "angle":
            eps_m, theta_m, psi_m = eps + d[0], theta + d[1], psi + d[2]
            torque = np.zeros(3)
        else:
            eps_m, theta_m, psi_m = eps, theta, psi
            torque = d
        amp_eps, amp_psi = self.options.reference_amplitude_roll, self.options.reference_amplitude_yaw
        e_eps, de_eps = eps_m - amp_eps * r, deps - amp_eps * dr
        e_psi, de_psi = psi_m - amp_psi * r, dpsi - amp_psi * dr
        dy = np.zeros_like(y)
        if self.controller == "fuzzy":
            w = y[7:]
            v1, dy[7:14] = self.fuzzy(e_eps, de_eps, self.k[0], self.gamma_ep, w[0:7], self.eta_hat[0])
            v2, dy[14:21] = self.fuzzy(e_psi, de_psi, self.k[1], self.gamma_ep, w[7:14], self.eta_hat[1])
        else:
            g = self.x
            on_measurement = self.options.pid_derivative == "measurement"
            v1 = -(g[0] * e_eps + g[1] * y[7] + g[2] * (deps if on_measurement else de_eps))
            v2 = -(g[3] * e_psi + g[4] * y[8] + g[5] * (dpsi if on_measurement else de_psi))
            dy[7], dy[8] = e_eps, e_psi
        cos_eps = max(math.cos(eps_m), COS_FLOOR)
        sign_v1 = 1.0 if v1 >= 0 else -1.0
        # eq. 9: theta_d = arctan(v2 / (cos(eps) v1)), limited
        if v1 == 0.0:
            theta_d = math.copysign(math.pi / 2, v2) if v2 != 0.0 else 0.0
        else:
            theta_d = math.atan(v2 / (cos_eps * v1))
        theta_d = min(max(theta_d, -self.pitch_limit), self.pitch_limit)
        if self.options.pitch_rate_reference == "filtered":
            dtheta_d = self.options.pitch_filter_bandwidth * (theta_d - z)
        else:
            dtheta_d = 0.0
        dy[6] = dtheta_d
        e_theta, de_theta = theta_m - theta_d, dtheta - dtheta_d
        if self.controller == "fuzzy":
            u2, dy[21:28] = self.fuzzy(e_theta, de_theta, self.k[2], self.gamma_t, y[21:28], self.eta_hat[2])
        else:
            g = self.x
            u2 = -(g[6] * e_theta + g[7] * y[9] + g[8] * (dtheta if self.options.pid_derivative == "measurement"
                                                          else de_theta))
            dy[9] = e_theta
        u1 = sign_v1 * math.sqrt(v1**2 + v2**2 / cos_eps**2)
        commanded = self.commanded_forces(u1, u2)
        f_front, f_back = self.propeller_forces(*commanded)
        u1_applied, u2_applied = (f_front + f_back, f_front - f_back) if self.options.rotor_limits else (u1, u2)
        if self.controller == "pid" and self.options.pid_anti_windup == "conditional":
            saturated = commanded != (0.5 * (u1 + u2), 0.5 * (u1 - u2))
            low, high = (math.radians(v) for v in ROLL_LIMITS_DEG)
            roll_stop = self.options.roll_limit and (eps >= high or eps <= low)
            pitch_stop = abs(theta) >= self.pitch_limit
            for row, error, stop in ((7, e_eps, roll_stop), (8, e_psi, False), (9, e_theta, pitch_stop)):
                if (saturated or stop) and error * y[row] > 0:
                    dy[row] = 0.0  # conditional integration: the integral holds
        dy[:6] = self.plant_derivative(t, y, u1_applied, u2_applied)
        sig = {"eps": eps, "theta": theta, "psi": psi, "eps_d": amp_eps * r, "theta_d": theta_d,
               "psi_d": amp_psi * r, "e_eps": e_eps, "e_theta": e_theta, "e_psi": e_psi, "v1": v1, "v2": v2,
               "u1": u1, "u2": u2, "F_f": commanded[0], "F_b": commanded[1], "u1_applied": u1_applied,
               "u2_applied": u2_applied, "propellers": (f_front, f_back)}  # F_f, F_b: the commands
        return sig, dy


def _integrate_segment(loop: ReferenceLoop, a: float, b: float, y0: np.ndarray, t_eval: np.ndarray,
                       method: str, rtol: float, atol: float) -> tuple[np.ndarray, np.ndarray]:
    """Integrate [a, b], switching between free and stuck-at-the-pitch-limit modes."""
    lim = loop.pitch_limit
    out = np.empty((t_eval.size, y0.size))
    filled = np.zeros(t_eval.size, dtype=bool)
    t, y = a, y0.copy()

    def stuck_side(y_now: np.ndarray) -> float:
        return math.copysign(1.0, y_now[2]) if abs(abs(y_now[2]) - lim) < 1e-12 else 0.0

    side = 0.0
    while t < b - 1e-12:
        if side == 0.0:
            def rhs(tt, yy):
                return loop.signals_and_derivative(tt, yy)[1]

            def hit_top(tt, yy):
                return yy[2] - lim

            def hit_bottom(tt, yy):
                return yy[2] + lim
            hit_top.terminal, hit_top.direction = True, 1.0
            hit_bottom.terminal, hit_bottom.direction = True, -1.0
            events = [hit_top, hit_bottom]
        else:
            def rhs(tt, yy, s=side):
                dy = loop.signals_and_derivative(tt, yy)[1]
                dy[2] = dy[3] = 0.0
                return dy

            def release(tt, yy, s=side):  # acceleration turns inward
                return s * loop.signals_and_derivative(tt, yy)[1][3]
            release.terminal, release.direction = True, -1.0
            events = [release]
        mask = (t_eval >= t - 1e-12) & (t_eval <= b + 1e-12) & ~filled
        sol = solve_ivp(rhs, (t, b), y, method=method, rtol=rtol, atol=atol, events=events, dense_output=True)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        t_stop = sol.t[-1]
        seg = mask & (t_eval <= t_stop + 1e-12)
        if np.any(seg):
            out[seg] = sol.sol(t_eval[seg]).T
            filled |= seg
        y = sol.y[:, -1].copy()
        if sol.status == 1:  # an event stopped it: switch mode
            if side == 0.0:
                side = math.copysign(1.0, y[2])
                y[2], y[3] = side * lim, 0.0
            else:
                side = 0.0
        t = t_stop
    if not np.all(filled):
        raise RuntimeError("reference integration left samples unfilled")
    return out, y


def reference_simulate(params, scenario: str | Scenario = "nominal", options: ModelOptions | None = None,
                       controller: str = "fuzzy", method: str = "DOP853", rtol: float = 1e-10,
                       atol: float = 1e-10) -> dict:
    """Integrate with solve_ivp and sample on the kernel's grid t_k = k dt.

    Returns {"time", "series": {name: array}, "rmse", "iacs", "states"}.
    """
    options = options or ModelOptions()
    scen = get_scenario(scenario)
    x = resolve_params(params, controller)
    loop = ReferenceLoop(x, scen, options, controller)
    n = options.n_steps
    t_grid = np.arange(n + 1) * options.dt
    breaks = sorted({0.0, *[s for s in loop.dist_start if np.isfinite(s) and s < t_grid[-1]], float(t_grid[-1])})
    y = np.zeros(loop.n_state)
    states = np.empty((n + 1, loop.n_state))
    for a, b in zip(breaks[:-1], breaks[1:]):
        mask = (t_grid >= a - 1e-12) & (t_grid <= b + 1e-12)
        states[mask], y = _integrate_segment(loop, a, b, y, t_grid[mask], method, rtol, atol)
    names = ("eps", "theta", "psi", "eps_d", "theta_d", "psi_d", "e_eps", "e_theta", "e_psi", "v1", "v2", "u1", "u2")
    series = {k: np.empty(n + 1) for k in names}
    for i, t in enumerate(t_grid):
        sig, _ = loop.signals_and_derivative(t, states[i])
        for k in names:
            series[k][i] = sig[k]
    rmse = float(np.sqrt(np.mean(series["e_eps"] ** 2 + series["e_theta"] ** 2 + series["e_psi"] ** 2)))
    effort = np.abs(series["v1"]) + np.abs(series["v2"]) + np.abs(series["u2"])
    iacs = float(np.sum(effort[:-1]) * options.dt)
    return {"time": t_grid, "series": series, "rmse": rmse, "iacs": iacs, "states": states}


def reference_simulate_sampled(params, scenario: str | Scenario = "nominal", options: ModelOptions | None = None,
                               controller: str = "fuzzy", rtol: float = 1e-11, atol: float = 1e-11) -> dict:
    """The sampled-data loop written plainly: at each t_k the controller's signals and its
    states' derivatives from the Python right-hand side, u1, u2 held while solve_ivp (DOP853)
    integrates eq. 1 alone to t_k+1, then one forward-Euler step of the controller's states.
    The pitch and roll limits are not modelled: compare runs that stay inside them. Sensing
    (encoder counts, the rates' filtered derivative) is: the controller reads the measured state,
    the errors of the cost are the true angles'.
    """
    options = options or ModelOptions()
    if not options.sampled:
        raise ValueError("controller_rate_hz: the sampled reference needs a sampled controller")
    scen = get_scenario(scenario)
    loop = ReferenceLoop(resolve_params(params, controller), scen, options, controller)
    n, ts = options.n_steps, options.step
    y = np.zeros(loop.n_state)
    names = ("eps", "theta", "psi", "e_eps", "e_theta", "e_psi", "v1", "v2", "u1", "u2", "F_f", "F_b")
    series = {k: np.empty(n + 1) for k in names + ("eps_measured", "theta_measured", "psi_measured", "F_f_rotor",
                                                   "F_b_rotor")}
    rates = np.zeros(3)  # the rate filters' states (rate_estimate = filtered_derivative)
    tau, forces = options.motor_time_constant, np.zeros(2)  # the rotors' lagged forces, from rest
    counts = (options.encoder_counts_elevation, options.encoder_counts_pitch, options.encoder_counts_travel)
    w = options.rate_filter_bandwidth
    for k in range(n + 1):
        t = k * ts
        ym = y.copy()  # what the controller reads
        for axis, (angle, rate) in enumerate(((0, 1), (2, 3), (4, 5))):
            if options.measurement_noise > 0.0:
                ym[angle] = y[angle] + options.measurement_noise * noise_sample(options.noise_seed, k, axis)
            if options.sensing == "encoders":
                quantum = 2.0 * math.pi / counts[axis]
                ym[angle] = math.floor(ym[angle] / quantum + 0.5) * quantum
            if options.rate_estimate == "filtered_derivative":
                ym[rate] = w * (ym[angle] - rates[axis])
        sig, dy = loop.signals_and_derivative(t, ym)
        for name, angle in (("eps", 0), ("theta", 2), ("psi", 4)):  # the cost's errors on the true angles
            sig[f"{name}_measured"] = ym[angle]
            sig[f"e_{name}"] = sig[f"e_{name}"] - (ym[angle] - y[angle])
            sig[name] = y[angle]
        sig["F_f_rotor"], sig["F_b_rotor"] = (forces if tau > 0.0 else sig["propellers"])
        for name in series:
            series[name][k] = sig[name]
        if k == n:
            break
        u1, u2 = sig["u1_applied"], sig["u2_applied"]
        mid = t + 0.5 * ts
        if tau > 0.0:  # the propellers' forces lag the commands: two more states
            command = np.array([0.5 * (u1 + u2), 0.5 * (u1 - u2)])

            def lagged(tt, yy):
                f_front, f_back = yy[6], yy[7]
                plant = loop.plant_derivative(tt, yy[:6], f_front + f_back, f_front - f_back, mid)
                return np.concatenate([plant, (command - yy[6:8]) / tau])

            sol = solve_ivp(lagged, (t, t + ts), np.concatenate([y[:6], forces]), method="DOP853", rtol=rtol,
                            atol=atol)
            forces = sol.y[6:8, -1]
        else:
            sol = solve_ivp(lambda tt, yy: loop.plant_derivative(tt, yy, u1, u2, mid), (t, t + ts), y[:6],
                            method="DOP853", rtol=rtol, atol=atol)
        y = np.concatenate([sol.y[:6, -1], y[6:] + ts * dy[6:]])
        rates = rates + ts * (w * (ym[[0, 2, 4]] - rates))
    rmse = float(np.sqrt(np.mean(series["e_eps"] ** 2 + series["e_theta"] ** 2 + series["e_psi"] ** 2)))
    effort = np.abs(series["v1"]) + np.abs(series["v2"]) + np.abs(series["u2"])
    return {"time": np.arange(n + 1) * ts, "series": series, "rmse": rmse,
            "iacs": float(np.sum(effort[:-1]) * ts)}
