"""MPSO's additions to PSO, checked by hand: the box update, the elimination, and that no
particle is ever evaluated outside its own box."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from optimizer_benchmarks import Recorder

from heli_core.optimize import create_solver
from heli_core.optimize.mpso import update_particle_bounds, worst_particles

INITIAL = np.array([[0.0, 10.0], [-1.0, 1.0]])  # units at saturation 0.9: 1.0 and 0.2


def _update(position, low, high, grow=True, saturation=0.9, min_width_fraction=0.1):
    return update_particle_bounds(
        np.array(position, dtype=float), np.array(low, dtype=float), np.array(high, dtype=float),
        INITIAL[:, 0], INITIAL[:, 1], saturation=saturation,
        min_width_fraction=min_width_fraction, grow_beyond_initial=grow,
    )


def test_box_update_by_hand_from_the_initial_bounds():
    positions = [
        [9.5, 0.0],    # dim 0 in the top 10 % (> 9): upper grows, lower shrinks; dim 1 interior
        [5.0, -0.95],  # dim 1 in the bottom 10 % (< -0.8): lower grows, upper shrinks
        [0.5, 0.85],   # dim 0 bottom, dim 1 top
        [8.9, 0.7],    # just inside the thresholds: everything shrinks
    ]
    low = np.tile(INITIAL[:, 0], (4, 1))
    high = np.tile(INITIAL[:, 1], (4, 1))
    new_low, new_high = _update(positions, low, high)
    np.testing.assert_allclose(new_low, [[1.0, -0.8], [1.0, -1.2], [-1.0, -0.8], [1.0, -0.8]])
    np.testing.assert_allclose(new_high, [[11.0, 0.8], [9.0, 0.8], [9.0, 1.2], [9.0, 0.8]])

    kept_low, kept_high = _update(positions, low, high, grow=False)
    np.testing.assert_allclose(kept_low, [[1.0, -0.8], [1.0, -1.0], [0.0, -0.8], [1.0, -0.8]])
    np.testing.assert_allclose(kept_high, [[10.0, 0.8], [9.0, 0.8], [9.0, 1.0], [9.0, 0.8]])


def test_the_unit_is_relative_to_the_initial_width_and_thresholds_to_the_current_box():
    # box [2, 6] in dim 0 (width 4): top 10 % starts at 2 + 3.6 = 5.6; unit is still 1.0
    new_low, new_high = _update([[5.7, 0.0]], [[2.0, -1.0]], [[6.0, 1.0]])
    np.testing.assert_allclose(new_low[0, 0], 3.0)
    np.testing.assert_allclose(new_high[0, 0], 7.0)
    new_low, new_high = _update([[5.5, 0.0]], [[2.0, -1.0]], [[6.0, 1.0]])
    np.testing.assert_allclose([new_low[0, 0], new_high[0, 0]], [3.0, 5.0])


def test_a_box_never_gets_narrower_than_the_minimum_width():
    # [4, 5.5] would become [5, 4.5]: re-centred on 4.75 with the minimum width 1.0
    new_low, new_high = _update([[5.0, 0.0]], [[4.0, -0.1]], [[5.5, 0.1]])
    np.testing.assert_allclose([new_low[0, 0], new_high[0, 0]], [4.25, 5.25])
    np.testing.assert_allclose([new_low[0, 1], new_high[0, 1]], [-0.1, 0.1])
    # without growth a minimal box at the lower wall stays at the wall: [0, 1]
    new_low, new_high = _update([[0.05, 0.0]], [[0.0, -1.0]], [[1.0, 1.0]], grow=False)
    np.testing.assert_allclose([new_low[0, 0], new_high[0, 0]], [0.0, 1.0])


def test_worst_particles_by_hand():
    np.testing.assert_array_equal(worst_particles(np.array([3.0, 1.0, 4.0, 1.0, 5.0]), 0.75), [4, 2, 0])
    np.testing.assert_array_equal(worst_particles(np.array([2.0, 2.0, 2.0, 2.0]), 0.5), [3, 2])
    assert worst_particles(np.zeros(4), 0.99).size == 3  # never the whole swarm
    assert worst_particles(np.zeros(4), 0.0).size == 0
    assert worst_particles(np.zeros(30), 0.75).size == 22  # the paper's e_t = 75 % of 30


@settings(max_examples=200, deadline=None)
@given(
    offsets=hnp.arrays(float, (5, 2), elements=st.floats(-30, 30)),
    widths=hnp.arrays(float, (5, 2), elements=st.floats(0.2, 30)),
    where=hnp.arrays(float, (5, 2), elements=st.floats(0, 1)),
    grow=st.booleans(),
    saturation=st.floats(0.5, 0.99),
    min_width_fraction=st.floats(1e-3, 1.0),
)
def test_box_update_keeps_low_below_high(offsets, widths, where, grow, saturation, min_width_fraction):
    initial_width = INITIAL[:, 1] - INITIAL[:, 0]
    low = INITIAL[:, 0] + offsets if grow else np.full((5, 2), INITIAL[:, 0])
    high = low + (widths if grow else np.full((5, 2), initial_width))
    position = low + where * (high - low)
    new_low, new_high = _update(position, low, high, grow, saturation, min_width_fraction)
    min_width = min_width_fraction * initial_width
    assert np.all(new_high > new_low)
    assert np.all(new_high - new_low >= min_width * (1 - 1e-9))
    if not grow:
        assert np.all(new_low >= INITIAL[:, 0]) and np.all(new_high <= INITIAL[:, 1])
    else:
        # a box that stays wide enough moves each bound by exactly one unit
        unit = (1 - saturation) * initial_width
        wide = new_high - new_low > min_width * (1 + 1e-9)
        np.testing.assert_allclose(np.abs(new_high - high)[wide], np.broadcast_to(unit, low.shape)[wide])
        np.testing.assert_allclose(np.abs(new_low - low)[wide], np.broadcast_to(unit, low.shape)[wide])


def _reference_box_update(x, low, high, initial_width, saturation):
    """The rule written out one bound at a time (no minimum width reached here)."""
    unit = (1 - saturation) * initial_width
    new_low, new_high = low.copy(), high.copy()
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            width = high[i, j] - low[i, j]
            new_high[i, j] += unit[j] if x[i, j] > low[i, j] + saturation * width else -unit[j]
            new_low[i, j] += -unit[j] if x[i, j] < high[i, j] - saturation * width else unit[j]
    return new_low, new_high


def test_one_elimination_phase_in_a_four_particle_swarm():
    recorder = Recorder(lambda X: np.sum((X - [7.0, 0.3]) ** 2, axis=1))
    solver = create_solver(
        "mpso", recorder, INITIAL, seed=5, popsize=4, maxiter=1,
        hyperparameters={"elimination_period": 1, "elimination_fraction": 0.5},
    )
    np.testing.assert_array_equal(solver.particle_bounds, np.broadcast_to(INITIAL, (4, 2, 2)))
    next(solver)
    assert [len(X) for X in recorder.calls] == [4, 4, 2]  # initial, the move, the 2 new particles
    moved, moved_costs = recorder.calls[1], recorder.costs[1]

    expected_low, expected_high = _reference_box_update(
        moved, np.tile(INITIAL[:, 0], (4, 1)), np.tile(INITIAL[:, 1], (4, 1)),
        INITIAL[:, 1] - INITIAL[:, 0], 0.9,
    )
    np.testing.assert_allclose(solver.particle_bounds[..., 0], expected_low)
    np.testing.assert_allclose(solver.particle_bounds[..., 1], expected_high)

    worst = list(np.argsort(moved_costs)[::-1][:2])  # the two highest costs, worst first
    survivors = sorted(set(range(4)) - set(worst))
    new = recorder.calls[2]
    assert np.all(new >= expected_low[worst]) and np.all(new <= expected_high[worst])
    np.testing.assert_array_equal(solver.x[worst], new)
    np.testing.assert_array_equal(solver.pbest_x[worst], new)
    np.testing.assert_array_equal(solver.pbest_cost[worst], recorder.costs[2])
    np.testing.assert_array_equal(solver.x[survivors], moved[survivors])
    assert solver.nfev == 10
    all_costs = np.concatenate(recorder.costs)
    assert solver.best_cost == all_costs.min()


def test_elimination_budget_matches_the_paper_settings():
    solver = create_solver("mpso", lambda X: np.sum(X**2, axis=1), np.tile([-1.0, 1.0], (3, 1)),
                           seed=0, popsize=30, maxiter=85)
    list(solver)
    assert solver.nfev == 30 + 30 * 85 + 22 * 2  # eliminations after iterations 40 and 80


def _run_recording_boxes(grow):
    """MPSO on a sphere centred at 3 with initial bounds [-1, 1]^3."""
    snapshots = []
    recorder = Recorder(lambda X: np.sum((X - 3.0) ** 2, axis=1))
    solver = create_solver(
        "mpso", recorder, np.tile([-1.0, 1.0], (3, 1)), seed=2, popsize=10, maxiter=120,
        hyperparameters={"elimination_period": 10, "grow_beyond_initial": int(grow)},
    )
    recorder.on_call = lambda X: snapshots.append(solver.particle_bounds.copy())
    checked = 0
    for _ in solver:
        for X, boxes in zip(recorder.calls[checked:], snapshots[checked:]):
            if len(X) == solver.popsize:  # initial population or the PSO move: row i is particle i
                rows = np.arange(len(X))
            else:  # new particles of an elimination: find which particle each became
                rows = [int(np.flatnonzero(np.all(solver.x == x, axis=1))[0]) for x in X]
            assert np.all(X >= boxes[rows, :, 0]) and np.all(X <= boxes[rows, :, 1])
        checked = len(recorder.calls)
    np.testing.assert_array_equal(snapshots[0], np.broadcast_to([[-1.0, 1.0]] * 3, (10, 3, 2)))
    return solver, recorder


def test_every_evaluation_lies_in_its_particles_own_box_and_boxes_can_grow():
    solver, recorder = _run_recording_boxes(grow=True)
    assert any(len(X) < solver.popsize for X in recorder.calls)  # eliminations happened
    assert solver.particle_bounds[..., 1].max() > 1.0  # boxes left the initial bounds
    # "it eliminates the need for specifying the exact boundaries": it finds the optimum at 3
    assert solver.result().fun < 1e-2


def test_boxes_stay_inside_the_initial_bounds_when_growth_is_off():
    solver, recorder = _run_recording_boxes(grow=False)
    assert solver.particle_bounds[..., 0].min() >= -1.0 and solver.particle_bounds[..., 1].max() <= 1.0
    assert all(np.all(np.abs(X) <= 1.0) for X in recorder.calls)
    assert solver.result().fun == pytest.approx(12.0, rel=1e-3)  # the corner (1, 1, 1)


def test_velocity_is_clamped_to_fifteen_percent_of_each_box():
    solver = create_solver("mpso", lambda X: np.sum(X**2, axis=1), INITIAL, seed=1, popsize=8, maxiter=30,
                           hyperparameters={"elimination_period": 4})
    for _ in solver:
        box_width = solver.particle_bounds[..., 1] - solver.particle_bounds[..., 0]
        survivors = np.abs(solver.v) <= 0.15 * box_width * (1 + 1e-12)
        # right after an elimination survivors' velocities refer to the old box; check the rest
        if solver.iteration % 4:
            assert np.all(survivors)


def test_re_seeded_particles_get_fresh_velocities_within_their_new_box_survivors_keep_theirs():
    """Two swarms with one seed: identical up to the first move, one then eliminates. The
    survivors keep the move's velocity; each new particle gets a velocity of its own, uniform
    in +-15 % of its new box (both signs, the whole range), not the velocity of the particle
    it replaces."""
    common = dict(seed=9, popsize=40, maxiter=1)
    objective = lambda X: np.sum((X - [7.0, 0.3]) ** 2, axis=1)  # noqa: E731
    eliminating = create_solver("mpso", objective, INITIAL, hyperparameters={"elimination_period": 1}, **common)
    plain = create_solver("mpso", objective, INITIAL, hyperparameters={"elimination_period": 1000}, **common)
    next(eliminating), next(plain)
    worst = worst_particles(plain.costs, 0.75)
    survivors = np.setdiff1d(np.arange(40), worst)
    assert worst.size == 30
    np.testing.assert_array_equal(eliminating.v[survivors], plain.v[survivors])
    np.testing.assert_array_equal(eliminating.x[survivors], plain.x[survivors])

    new_v = eliminating.v[worst]
    assert not np.any(new_v == plain.v[worst])
    boxes = eliminating.particle_bounds[worst]
    v_max = 0.15 * (boxes[..., 1] - boxes[..., 0])
    assert not np.allclose(v_max, 0.15 * (INITIAL[:, 1] - INITIAL[:, 0]))  # the boxes did change
    ratio = new_v / v_max
    assert np.all(np.abs(ratio) <= 1.0)
    assert ratio.min() < -0.8 and ratio.max() > 0.8  # both directions, up to the clamp
    assert 0.3 < np.mean(np.abs(ratio)) < 0.7  # spread over the range (uniform: 0.5)


def test_a_position_exactly_on_a_threshold_does_not_saturate_its_bound():
    # saturation 0.75 on [0, 8] puts the thresholds at 6.0 and 2.0 exactly; "x > low + s W" and
    # "x < high - s W" are strict, so at either one both bounds shrink by a unit (0.25 * 10)
    new_low, new_high = _update([[6.0, 0.0], [2.0, 0.0]], [[0.0, -1.0]] * 2, [[8.0, 1.0]] * 2,
                                saturation=0.75)
    np.testing.assert_array_equal(new_low, [[2.5, -0.5], [2.5, -0.5]])
    np.testing.assert_array_equal(new_high, [[5.5, 0.5], [5.5, 0.5]])


def test_worst_particles_edges():
    costs = np.array([2.0, 7.0, 1.0])
    np.testing.assert_array_equal(worst_particles(costs, 0.34), [1])  # one particle is still one
    np.testing.assert_array_equal(worst_particles(costs, 1.0), [1, 0])  # never the whole swarm
    assert costs[worst_particles(costs, 0.0)].size == 0  # no particle is still an index array


def test_an_elimination_of_one_particle_replaces_it():
    recorder = Recorder(lambda X: np.sum(X**2, axis=1))
    solver = create_solver("mpso", recorder, INITIAL, seed=0, popsize=2, maxiter=1,
                           hyperparameters={"elimination_period": 1, "elimination_fraction": 0.5})
    next(solver)
    assert [len(X) for X in recorder.calls] == [2, 2, 1]
    worst = int(np.argmax(recorder.costs[1]))
    np.testing.assert_array_equal(solver.x[worst], recorder.calls[2][0])
