"""Physics invariants of the plant and the controller's building blocks."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from heli_core import kernel as K
from heli_core.decision import WIDE_BOUNDS, N_PARAMS
from heli_core.options import ModelOptions
from heli_core.params import NOMINAL_PLANT, PlantParams
from heli_core.simulate import simulate


def test_thrust_that_balances_gravity_holds_the_helicopter_still():
    plant = NOMINAL_PLANT.to_array()
    for eps in (-0.4, 0.0, 0.3, 1.0):
        # L_a cos(theta) u1 = -g (M_h L_a - M_w L_w) cos(eps), theta = 0, u2 = 0
        u1 = -NOMINAL_PLANT.gravity_torque_coefficient * math.cos(eps) / NOMINAL_PLANT.L_a
        acc = K.plant_accelerations(eps, 0.0, u1, 0.0, plant, 0.0, 0.0, 0.0)
        assert acc == pytest.approx((0.0, 0.0, 0.0), abs=1e-14)
    # and without that thrust it does not
    assert K.plant_accelerations(0.3, 0.0, 0.0, 0.0, plant, 0.0, 0.0, 0.0)[0] != 0.0


def test_table1_inertias_match_the_quanser_geometry():
    p = NOMINAL_PLANT
    assert p.M_h * p.L_a**2 + p.M_w * p.L_w**2 == pytest.approx(p.J_eps, rel=1e-3)
    assert p.M_h * p.L_h**2 == pytest.approx(p.J_theta, rel=1e-2)
    assert p.J_psi == p.J_eps


def test_mass_scaling_moves_inertias_and_optionally_gravity():
    half = PlantParams(mass_scale=0.5)
    assert half.J_theta == pytest.approx(0.5 * NOMINAL_PLANT.J_theta)
    assert half.J_eps == pytest.approx(NOMINAL_PLANT.J_eps - 0.5 * NOMINAL_PLANT.M_h * NOMINAL_PLANT.L_a**2)
    assert half.gravity_torque_coefficient == NOMINAL_PLANT.gravity_torque_coefficient
    with_gravity = PlantParams(mass_scale=0.5, mass_model="inertia_and_gravity")
    # halving M_h flips the sign of g (M_h L_a - M_w L_w) (docs/PAPER.md)
    assert with_gravity.gravity_torque_coefficient < 0 < NOMINAL_PLANT.gravity_torque_coefficient


@settings(max_examples=200, deadline=None)
@given(kp=st.floats(1e-3, 1e3), kd=st.floats(1e-3, 1e3), q=st.floats(1e-3, 1e3))
def test_lyapunov_closed_form_solves_the_lyapunov_equation(kp, kd, q):
    """The closed form meets A^T P + P A = -q I to round-off. Checked against the equation's
    residual, not against scipy's solver, which is less accurate when kp and kd are far apart
    (kp = 1e-3, kd = 449: scipy off by 7e-6, the closed form's residual 1e-11)."""
    p12, p22 = K.lyapunov_p12_p22(kp, kd, q)
    a = np.array([[0.0, 1.0], [-kp, -kd]])
    # p11 is the one value the (1, 2) entry of the equation leaves free: p11 = kp p22 + kd p12
    p11 = kp * p22 + kd * p12
    p = np.array([[p11, p12], [p12, p22]])
    residual = a.T @ p + p @ a + q * np.eye(2)
    # each residual entry sums terms of size at most this; round-off is a few ulps of it
    scale = max(q, kp * abs(p22), kd * abs(p12), abs(p12), kd * abs(p22), abs(p11))
    assert np.max(np.abs(residual)) <= 1e-13 * scale
    # P is the positive definite solution (what makes V = E^T P E a Lyapunov function)
    assert p22 > 0 and p11 * p22 - p12 * p12 > 0


def _coef_with_centres(ce, cde):
    x = np.zeros(N_PARAMS)
    x[19:22] = ce
    x[22:25] = cde
    return K.pack_fuzzy_coef(x, 1.0)


@settings(max_examples=300, deadline=None)
@given(x1=st.floats(allow_nan=False), x2=st.floats(allow_nan=False),
       ce=st.lists(st.floats(0, 200), min_size=3, max_size=3),
       cde=st.lists(st.floats(0, 200), min_size=3, max_size=3))
def test_firing_strengths_sum_to_one_for_any_input(x1, x2, ce, cde):
    coef = _coef_with_centres(ce, cde)
    phi = np.zeros(7)
    K.fuzzy_firing(x1, x2, coef, phi)
    assert np.all(np.isfinite(phi))
    assert np.all(phi >= 0)
    assert phi.sum() == pytest.approx(1.0, abs=1e-12)


def test_firing_strengths_pick_the_nearest_rule_far_out():
    coef = _coef_with_centres([3.0, 2.0, 1.0], [3.0, 2.0, 1.0])
    phi = np.zeros(7)
    K.fuzzy_firing(1e6, 1e6, coef, phi)  # beyond PL on both inputs
    assert phi[6] == 1.0
    K.fuzzy_firing(0.0, 0.0, coef, phi)
    assert np.argmax(phi) == 3 and phi[2] == pytest.approx(phi[4])


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=N_PARAMS, max_size=N_PARAMS))
def test_pitch_never_leaves_its_limit(unit):
    x = WIDE_BOUNDS[:, 0] + np.array(unit) * (WIDE_BOUNDS[:, 1] - WIDE_BOUNDS[:, 0])
    res = simulate(x, options=ModelOptions(t_final=3.0))
    limit = math.radians(45.0)
    theta = res.series["theta"][np.isfinite(res.series["theta"])]
    assert np.all(np.abs(theta) <= limit + 1e-12)
    assert np.all(np.abs(res.series["theta_d"][np.isfinite(res.series["theta_d"])]) <= limit + 1e-12)


def test_roll_limit_option_keeps_roll_in_its_range():
    res = simulate("helitune_de", options=ModelOptions(roll_limit=True, t_final=8.0))
    eps = res.series["eps"]
    assert eps.max() <= math.radians(30.0) + 1e-12
    assert eps.min() >= math.radians(-27.5) - 1e-12
    # the 1 rad target is then unreachable: the error stays large
    assert res.rmse > 0.3
