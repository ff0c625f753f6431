"""The kernel's own exp, sin, cos and atan2 against libm's (math), in ulps, and at their edges.

The kernels call these instead of libm so that a population's loops vectorize; a wrong
coefficient or a wrong quadrant would show here as thousands of ulps."""

import math

import numpy as np
import pytest
from numba import njit

from heli_core.kernel import EXP_MAX, EXP_MIN, atan2_right, cos_poly, exp_poly, sin_cos


@njit(cache=False)
def _evaluate(xs, ys):
    out = np.empty((4, xs.shape[0]))
    for i in range(xs.shape[0]):
        out[0, i] = exp_poly(xs[i])
        out[1, i], out[2, i] = sin_cos(xs[i])
        out[3, i] = atan2_right(ys[i], abs(xs[i]))
    return out


def _ulps(ours: np.ndarray, libm: np.ndarray) -> np.ndarray:
    return np.abs(ours - libm) / np.spacing(np.abs(libm))


def _libm(xs, ys):
    return (np.array([math.exp(x) for x in xs]), np.sin(xs), np.cos(xs),
            np.array([math.atan2(y, abs(x)) for x, y in zip(xs, ys)]))


@pytest.mark.parametrize("scale", [0.01, 1.0, 6.0, 40.0, 300.0])
def test_every_function_is_within_two_ulps_of_libm(scale):
    rng = np.random.default_rng(int(scale * 100))
    xs = rng.uniform(-scale, scale, 50_000)
    ys = rng.uniform(-scale, scale, 50_000) * rng.choice([1e-6, 1.0, 1e6], 50_000)
    ours = _evaluate(xs, ys)
    for name, row, libm in zip(("exp", "sin", "cos", "atan2"), ours, _libm(xs, ys)):
        worst = _ulps(row, libm).max()
        assert worst <= 2.0, f"{name} on +-{scale}: {worst:.1f} ulps"


def test_the_firing_strengths_range_of_exp_is_within_one_ulp():
    gaps = np.linspace(-40.0, 0.0, 200_001)  # kernel.FIRING_CUTOFF .. 0: every exp the rules take
    ours = _evaluate(gaps, gaps)[0]
    assert _ulps(ours, np.exp(gaps)).max() <= 1.0
    assert ours[-1] == 1.0


def test_the_quadrant_boundaries_and_the_signs():
    for k in range(-12, 13):
        s, c = sin_cos(k * math.pi / 2)
        assert abs(s - math.sin(k * math.pi / 2)) < 1e-15 and abs(c - math.cos(k * math.pi / 2)) < 1e-15, k
    for x in (0.3, 1.2, 2.0, 3.0, 4.5, 100.0):
        assert sin_cos(-x) == (-sin_cos(x)[0], sin_cos(x)[1])
        assert cos_poly(x) == sin_cos(x)[1]


def test_atan2_right_at_its_edges():
    assert math.copysign(1.0, atan2_right(0.0, 0.0)) == 1.0 and atan2_right(0.0, 0.0) == 0.0
    assert math.copysign(1.0, atan2_right(-0.0, 0.0)) == -1.0
    assert atan2_right(1.0, 0.0) == math.pi / 2 and atan2_right(-1.0, 0.0) == -math.pi / 2
    assert atan2_right(1e-300, 1e-300) == math.atan2(1e-300, 1e-300)
    assert atan2_right(math.inf, 1.0) == math.pi / 2
    assert math.isnan(atan2_right(math.nan, 1.0)) and math.isnan(atan2_right(1.0, math.nan))
    for y in (0.4375, 0.6875, 1.1875, 2.4375):  # the range boundaries
        for v in (np.nextafter(y, 0.0), y, np.nextafter(y, 9.0)):
            assert _ulps(np.array([atan2_right(v, 1.0)]), np.array([math.atan2(v, 1.0)]))[0] <= 1.0


def test_exp_clamps_its_argument_and_passes_nan():
    assert exp_poly(-1e6) == exp_poly(EXP_MIN) > 0.0
    assert exp_poly(1e6) == exp_poly(EXP_MAX) < math.inf
    assert math.isnan(exp_poly(math.nan))
    assert exp_poly(0.0) == 1.0
