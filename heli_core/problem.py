"""The optimizers' objective: RMSE of the closed loop over the 25 parameters (eq. 19).

Bound policy (section 5.1): the paper gives MPSO, ACO and ICA Table 4's bounds and every other
algorithm [0, 200]; ``bound_policy="table4"`` or ``"wide"`` gives every algorithm the same
bounds instead, for a fair comparison. ``robust=True`` goes beyond the paper: the cost is the
mean (``robust_aggregate="mean"``) or the worst (``"worst"``) over the nominal, both mass and the
disturbance scenarios. ``effort_weight`` = lambda > 0 goes beyond it too: each scenario's cost is
J = RMSE + lambda IACS / T, so a controller pays for the effort it asks (eq. 21 as a penalty).
``step_check=True`` goes further: each candidate is also simulated with the plant step halved
(dt/2, or twice the plant substeps of a sampled controller) and costs the worse of the two, so
an optimizer cannot profit from integration error (docs/MODEL.md, "Step size"); it costs three
times the simulations.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from . import kernel as K
from .cost import (COST_FIELD_NAMES, MAX_EFFORT_WEIGHT, ROBUST_AGGREGATES, ROBUST_SCENARIOS, STEP_PENALTY,
                   CostOptionError, CostSpec)
from .decision import N_PARAMS, TABLE4_BOUNDS, VALUE_LIMITS, WIDE_BOUNDS
from .options import PAPER_SCENARIOS, RIG_SCENARIOS, ModelOptions, profile_scenarios
from .pid import N_PID_PARAMS, pid_search_bounds
from .scenarios import SCENARIOS
from .simulate import PID_GAIN_LIMIT, PackedProblem, batch_cost_scenarios, pack

BOUND_POLICIES = ("paper", "table4", "wide")
PAPER_BOUNDED_ALGORITHMS = frozenset({"mpso", "aco", "ica"})
CONTROLLERS = ("fuzzy", "pid")
__all__ = ["BOUND_POLICIES", "CONTROLLERS", "COST_FIELD_NAMES", "CostOptionError", "CostSpec", "HelicopterProblem",
           "MAX_EFFORT_WEIGHT", "OUT_OF_DOMAIN_COST", "ROBUST_AGGREGATES", "ROBUST_SCENARIOS", "STEP_PENALTY",
           "bounds_for", "check_robust_scenarios"]


def bounds_for(algorithm: str, bound_policy: str = "paper") -> np.ndarray:
    """Search bounds (25, 2) an algorithm gets under a bound policy."""
    if bound_policy not in BOUND_POLICIES:
        raise ValueError(f"bound_policy: must be one of {list(BOUND_POLICIES)}, got {bound_policy!r}")
    if bound_policy == "table4" or (bound_policy == "paper" and algorithm in PAPER_BOUNDED_ALGORITHMS):
        return TABLE4_BOUNDS.copy()
    return WIDE_BOUNDS.copy()


# the cost of a candidate outside the parameter domain: the divergence penalty at t = 0
OUT_OF_DOMAIN_COST = 2.0 * K.DIVERGED_COST

# The scenarios a race (HelicopterProblem.race) simulates first, one at a time, for each profile's
# scenario set (then the others, one at a time too): those most often a candidate's worst. Measured
# over the second half of a PSO run (pop 30, 40 iterations, worst-case cost with effort 0.01): rig
# mass_1_1 53 %, disturbance_rig 38 %; paper disturbance 50 %, mass_1_5 32 %. On the rig that PSO
# run simulated 2.7x less with both leads, 2.3x with mass_1_1 alone, 1.2x with all four side by
# side from the start (docs/BENCHMARKS.md, "Exact racing"). Only the work depends on it: the
# decisions never do.
RACE_LEADS: dict[tuple[str, ...], tuple[str, ...]] = {PAPER_SCENARIOS: ("disturbance", "mass_1_5"),
                                                      RIG_SCENARIOS: ("mass_1_1", "disturbance_rig")}


class HelicopterProblem:
    """Callable objective ``X (n, 25) -> (n,)`` with the cost (a CostSpec), the model options and
    the bound policy fixed. The cost's fields may also be given one by one
    (``HelicopterProblem(robust=True, effort_weight=0.01)``) and read back as attributes
    (``problem.robust``); ``controller="pid"``: X holds the 9 PID gains (the baseline tuned on the
    same cost); ``robust_scenarios`` (not a request field) replaces the robust cost's four;
    ``race_lead`` the scenarios a race simulates first (default: RACE_LEADS for those scenarios)."""

    def __init__(self, cost: CostSpec | None = None, *, options: ModelOptions | None = None,
                 bound_policy: str = "paper", controller: str = "fuzzy",
                 robust_scenarios: tuple[str, ...] = ROBUST_SCENARIOS, race_lead: tuple[str, ...] | None = None,
                 **cost_fields: Any) -> None:
        unknown = sorted(set(cost_fields) - set(COST_FIELD_NAMES))
        if unknown:
            raise TypeError(f"HelicopterProblem() got an unexpected keyword argument {unknown[0]!r}")
        if bound_policy not in BOUND_POLICIES:
            raise ValueError(f"bound_policy: must be one of {list(BOUND_POLICIES)}, got {bound_policy!r}")
        if controller not in CONTROLLERS:
            raise ValueError(f"controller: must be one of {list(CONTROLLERS)}, got {controller!r}")
        self.cost = replace(cost if cost is not None else CostSpec(), **cost_fields).check()
        self.options = options if options is not None else ModelOptions()
        self.bound_policy = bound_policy
        self.controller = controller
        check_robust_scenarios(robust_scenarios)
        self.robust_scenarios = tuple(robust_scenarios)
        names = self.robust_scenarios if self.cost.robust else (self.cost.scenario,)
        self._packed: list[PackedProblem] = [self._pack(name, self.options) for name in names]
        self._packed_half: list[PackedProblem] = []
        self.simulated_seconds = 0.0  # simulated time of every simulation this objective ran (its work)
        lead = RACE_LEADS.get(self.robust_scenarios, ()) if race_lead is None else tuple(race_lead)
        unknown = [name for name in lead if name not in names]
        if unknown and race_lead is not None:
            raise CostOptionError("race_lead", f"must name scenarios of the cost {list(names)}, got {unknown[0]!r}")
        self.race_lead = tuple(names.index(name) for name in lead if name in names)  # a race's first scenarios
        if self.cost.step_check:
            refined = self.options.refined()
            self._packed_half = [self._pack(name, refined) for name in names]

    @classmethod
    def from_spec(cls, spec: Any) -> "HelicopterProblem":
        """The objective of an OptimizationSpec (heli_core.spec): its cost, options and bounds."""
        return cls(spec.cost, options=spec.options, bound_policy=spec.bound_policy,
                   robust_scenarios=profile_scenarios(spec.profile))

    def __getattr__(self, name: str) -> Any:  # the cost's fields as the problem's (problem.robust)
        if name in COST_FIELD_NAMES and "cost" in self.__dict__:
            return getattr(self.cost, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __repr__(self) -> str:
        return (f"HelicopterProblem({self.cost!r}, options={self.options!r}, bound_policy={self.bound_policy!r}, "
                f"controller={self.controller!r})")

    def _pack(self, scenario: str, options: ModelOptions) -> PackedProblem:
        packed = pack(scenario, options, self.controller)
        packed.opt[K.OPT_EFFORT_WEIGHT] = self.cost.effort_weight
        return packed

    def describe(self) -> str:
        return self.cost.describe(self.robust_scenarios)

    @property
    def dim(self) -> int:
        return N_PARAMS if self.controller == "fuzzy" else N_PID_PARAMS

    def bounds_for(self, algorithm: str) -> np.ndarray:
        """The algorithm's search box: the bound policy's for the fuzzy controller's 25 parameters;
        the PID search box (pid.pid_search_bounds, every algorithm alike) for the PID's 9 gains."""
        if self.controller == "pid":
            return pid_search_bounds()
        return bounds_for(algorithm, self.bound_policy)

    def _aggregate(self, X: np.ndarray, packs: list[PackedProblem], thresholds: np.ndarray | None,
                   lift: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(costs, raced): the worst (or mean) over ``packs`` of every row, the scenarios side by
        side (batch_cost_scenarios), the aggregate formed in scenario order as one scenario after
        another forms it. With ``thresholds`` the rows race in stages, one scenario a stage, those of
        race_lead first, each stage for the rows still in; a raced
        row's cost is its bound, lifted by ``lift`` (3, n; batch_cost_scenarios)."""
        mean = self.cost.robust_aggregate == "mean" and len(packs) > 1
        n, n_scen = X.shape[0], len(packs)
        known = np.full((n, n_scen), np.nan)
        order = [s for s in self.race_lead if s < n_scen] if thresholds is not None else []
        rest = [s for s in range(n_scen) if s not in order]
        stages = [[s] for s in order + rest] if thresholds is not None else [rest]
        raced = np.zeros(n, dtype=bool)
        bounds = np.zeros(n)
        for stage in stages or [rest]:
            rows = np.flatnonzero(~raced)
            if rows.size == 0:
                break
            todo = np.where(np.isnan(known[rows]), 0.0, known[rows])  # 0: a scenario not begun counts 0 in the bound
            todo[:, stage] = np.nan
            answer = self._batch(X[rows], packs, None if thresholds is None else thresholds[rows], mean, todo,
                                 None if lift is None else lift[:, rows])
            known[np.ix_(rows, stage)] = answer.costs[:, stage]
            raced[rows], bounds[rows] = answer.raced, answer.bounds
        costs = known[:, 0].copy()
        for s in range(1, n_scen):
            costs = costs + known[:, s] if mean else np.maximum(costs, known[:, s])
        if mean:
            costs = costs / n_scen
        return np.where(raced, bounds, costs), raced

    def _batch(self, X: np.ndarray, packs: list[PackedProblem], thresholds: np.ndarray | None, mean: bool,
               known: np.ndarray, lift: np.ndarray | None = None) -> Any:
        answer = batch_cost_scenarios(X, packs, thresholds, mean=mean, known=known, lift=lift)
        self.simulated_seconds += float(answer.steps.sum()) * float(packs[0].opt[K.OPT_DT])
        return answer

    def in_domain(self, X: np.ndarray) -> np.ndarray:
        """(n,) bools: the candidates heli_core.simulate would accept (finite, within
        decision.VALUE_LIMITS, or 0..PID_GAIN_LIMIT for the PID's gains)."""
        X = np.atleast_2d(X)
        if self.controller == "fuzzy":
            low, high = VALUE_LIMITS[:, 0], VALUE_LIMITS[:, 1]
        else:
            low, high = 0.0, PID_GAIN_LIMIT
        return np.all(np.isfinite(X) & (X >= low) & (X <= high), axis=1)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Costs of the candidates X (n, dim). A candidate outside the parameter domain (MPSO's
        boxes may grow past 0: a negative gain or adaptation rate) is not simulated and costs
        OUT_OF_DOMAIN_COST, a run diverged at t = 0, so no optimizer can return a best that
        `simulate` refuses (docs/MODEL.md, silent choices)."""
        X = np.atleast_2d(X)
        inside = self.in_domain(X)
        if not inside.all():
            costs = np.full(X.shape[0], OUT_OF_DOMAIN_COST)
            if inside.any():
                costs[inside] = self(X[inside])
            return costs
        costs, _ = self._aggregate(X, self._packed, None)
        if self._packed_half:
            refined, _ = self._aggregate(X, self._packed_half, None)
            moved = np.abs(refined - costs)
            costs = np.maximum(costs, refined)
            if self.cost.step_tolerance is not None:  # a step-dependent controller is not one to publish
                costs = costs + np.where(moved > self.cost.step_tolerance, STEP_PENALTY, 0.0)
        return costs

    def race(self, X: np.ndarray, thresholds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact racing (issue 26): (costs, raced). A candidate may stop simulating once its cost
        is known to exceed its threshold: raced[i] is then True and costs[i] a lower bound above
        thresholds[i] (at most the exact cost), so every comparison against the threshold decides
        as the exact cost would. Every other cost is bit for bit __call__'s. The scenarios run one
        after another (_aggregate's stages), and a candidate that lost in one is not simulated in
        the next (its worst or mean cost is bounded by what it has so far); the step check's
        half-step simulations run only for the candidates that did not lose at the full step. The
        PID (its gains run one candidate at a time) is computed exactly."""
        X = np.atleast_2d(X)
        limits = np.broadcast_to(np.asarray(thresholds, dtype=np.float64), (X.shape[0],)).copy()
        raced = np.zeros(X.shape[0], dtype=bool)
        if self.controller != "fuzzy":
            return self(X), raced
        costs = np.full(X.shape[0], OUT_OF_DOMAIN_COST)
        live = np.flatnonzero(self.in_domain(X))
        if live.size == 0:
            return costs, raced
        base, lost = self._aggregate(X[live], self._packed, limits[live])
        costs[live] = base
        raced[live] = lost
        if self._packed_half:
            rows = live[~lost]  # exact at the full step: the half step decides the rest
            if rows.size:
                full = costs[rows]
                refined, lost_half = self._aggregate(X[rows], self._packed_half, limits[rows], self._step_lift(full))
                both = ~lost_half  # simulated to the end at both steps: the exact cost of __call__
                costs[rows[lost_half]] = refined[lost_half]  # the lifted bound
                exact = np.maximum(full[both], refined[both])
                if self.cost.step_tolerance is not None:
                    moved = np.abs(refined[both] - full[both])
                    exact = exact + np.where(moved > self.cost.step_tolerance, STEP_PENALTY, 0.0)
                costs[rows[both]] = exact
                raced[rows] = lost_half
        return costs, raced

    def _step_lift(self, full: np.ndarray) -> np.ndarray:
        """The half-step pass's lift (batch_cost_scenarios): the cost is at least the full step's
        cost ``full``, and once the half step's is above it by more than the tolerance the penalty
        is certain (required beyond a relative 1e-12 margin, so that the exact cost's own rounding
        of the difference agrees)."""
        tolerance = self.cost.step_tolerance
        if tolerance is None:
            return np.vstack([full, np.full(full.size, np.inf), np.zeros(full.size)])
        return np.vstack([full, (full + tolerance) * (1.0 + 1e-12), np.full(full.size, STEP_PENALTY)])

    def to_dict(self) -> dict[str, Any]:
        """The run files' "problem": the cost's fields flat beside options and bound_policy."""
        return {**self.cost.to_dict(), "options": self.options.to_dict(), "bound_policy": self.bound_policy,
                "robust_scenarios": list(self.robust_scenarios),
                **({"controller": self.controller} if self.controller != "fuzzy" else {})}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "HelicopterProblem":
        """From to_dict(), a stored job request (its ``cost`` nested, or flat as before
        OptimizationSpec) or a run file's problem; cost fields it predates take their default."""
        nested = data.get("cost")
        cost = CostSpec.from_dict(nested if isinstance(nested, dict)
                                  else {k: data[k] for k in COST_FIELD_NAMES if k in data})
        return cls(cost, options=ModelOptions.from_dict(data.get("options")),
                   bound_policy=data.get("bound_policy", "paper"), controller=data.get("controller", "fuzzy"),
                   robust_scenarios=tuple(data.get("robust_scenarios", ROBUST_SCENARIOS)))


def check_robust_scenarios(robust_scenarios: Any) -> None:
    """Raise CostOptionError unless a non-empty list of distinct known scenarios."""
    names = list(robust_scenarios) if isinstance(robust_scenarios, (list, tuple)) else None
    if not names or any(n not in SCENARIOS for n in names) or len(set(names)) != len(names):
        raise CostOptionError("robust_scenarios", f"must be a non-empty list of distinct scenarios from "
                                                  f"{list(SCENARIOS)}, got {robust_scenarios!r}")
