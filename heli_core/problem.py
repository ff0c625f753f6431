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

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .decision import N_PARAMS, TABLE4_BOUNDS, VALUE_LIMITS, WIDE_BOUNDS
from .pid import N_PID_PARAMS
import math

from . import kernel as K
from .errors import FieldError
from .options import ModelOptions
from .scenarios import SCENARIOS, get_scenario
from .simulate import PID_GAIN_LIMIT, PackedProblem, batch_cost, pack

BOUND_POLICIES = ("paper", "table4", "wide")
PAPER_BOUNDED_ALGORITHMS = frozenset({"mpso", "aco", "ica"})
ROBUST_SCENARIOS = ("nominal", "mass_half", "mass_1_5", "disturbance")
ROBUST_AGGREGATES = ("mean", "worst")
MAX_EFFORT_WEIGHT = 1000.0
STEP_PENALTY = 1.0  # added to a candidate whose cost moves by more than step_tolerance (step check)


class CostOptionError(FieldError):
    """A bad cost option (effort weight, robust aggregate or scenarios); names the field."""


def describe_cost(effort_weight: float = 0.0, robust: bool = False, robust_aggregate: str = "mean",
                  scenario: str = "nominal", robust_scenarios: tuple[str, ...] = ROBUST_SCENARIOS,
                  step_check: bool = False, step_tolerance: float | None = None) -> str:
    """One line that says what a candidate's cost is, for reports and job pages."""
    per = "RMSE" if effort_weight == 0 else f"RMSE + {effort_weight:g} IACS / T"
    where = (f"the {robust_aggregate} over {', '.join(robust_scenarios)}" if robust else f"scenario {scenario}")
    check = "; the worse of the plant step and half of it" if step_check else ""
    if step_check and step_tolerance is not None:
        check += f", + {STEP_PENALTY:g} when the two differ by more than {step_tolerance:g}"
    return f"{per}, {where}{check}"


def bounds_for(algorithm: str, bound_policy: str = "paper") -> np.ndarray:
    """Search bounds (25, 2) an algorithm gets under a bound policy."""
    if bound_policy not in BOUND_POLICIES:
        raise ValueError(f"bound_policy: must be one of {list(BOUND_POLICIES)}, got {bound_policy!r}")
    if bound_policy == "table4" or (bound_policy == "paper" and algorithm in PAPER_BOUNDED_ALGORITHMS):
        return TABLE4_BOUNDS.copy()
    return WIDE_BOUNDS.copy()


# the cost of a candidate outside the parameter domain: the divergence penalty at t = 0
OUT_OF_DOMAIN_COST = 2.0 * K.DIVERGED_COST


@dataclass
class HelicopterProblem:
    """Callable objective ``X (n, 25) -> (n,)`` with the scenario and model options fixed."""

    scenario: str = "nominal"
    options: ModelOptions = field(default_factory=ModelOptions)
    robust: bool = False
    bound_policy: str = "paper"
    step_check: bool = False
    effort_weight: float = 0.0
    robust_aggregate: str = "mean"
    robust_scenarios: tuple[str, ...] = ROBUST_SCENARIOS
    controller: str = "fuzzy"  # "pid": X holds the 9 PID gains (the baseline tuned on the same cost)
    step_tolerance: float | None = None  # with step_check: a cost moving more than this is penalised

    def __post_init__(self) -> None:
        get_scenario(self.scenario)
        if self.bound_policy not in BOUND_POLICIES:
            raise ValueError(f"bound_policy: must be one of {list(BOUND_POLICIES)}, got {self.bound_policy!r}")
        if not isinstance(self.step_check, bool):
            raise ValueError(f"step_check: must be true or false, got {self.step_check!r}")
        check_cost_options(self.effort_weight, self.robust_aggregate, self.robust_scenarios, self.step_tolerance)
        self.robust_scenarios = tuple(self.robust_scenarios)
        names = self.robust_scenarios if self.robust else (self.scenario,)
        self._packed: list[PackedProblem] = [self._pack(name, self.options) for name in names]
        self._packed_half: list[PackedProblem] = []
        if self.step_check:
            refined = self.options.refined()
            self._packed_half = [self._pack(name, refined) for name in names]

    def _pack(self, scenario: str, options: ModelOptions) -> PackedProblem:
        packed = pack(scenario, options, self.controller)
        packed.opt[K.OPT_EFFORT_WEIGHT] = self.effort_weight
        return packed

    def describe(self) -> str:
        return describe_cost(self.effort_weight, self.robust, self.robust_aggregate, self.scenario,
                             self.robust_scenarios, self.step_check, self.step_tolerance)

    @property
    def dim(self) -> int:
        return N_PARAMS if self.controller == "fuzzy" else N_PID_PARAMS

    def bounds_for(self, algorithm: str) -> np.ndarray:
        return bounds_for(algorithm, self.bound_policy)

    def _aggregate_cost(self, X: np.ndarray, packs: list[PackedProblem]) -> np.ndarray:
        costs = batch_cost(X, packed=packs[0], controller=self.controller)
        worst = self.robust_aggregate == "worst"
        for packed in packs[1:]:
            other = batch_cost(X, packed=packed, controller=self.controller)
            costs = np.maximum(costs, other) if worst else costs + other
        return costs if worst else costs / len(packs)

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
        costs = self._aggregate_cost(X, self._packed)
        if self._packed_half:
            refined = self._aggregate_cost(X, self._packed_half)
            moved = np.abs(refined - costs)
            costs = np.maximum(costs, refined)
            if self.step_tolerance is not None:  # a step-dependent controller is not one to publish
                costs = costs + np.where(moved > self.step_tolerance, STEP_PENALTY, 0.0)
        return costs

    def to_dict(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "options": self.options.to_dict(), "robust": self.robust,
                "bound_policy": self.bound_policy, "step_check": self.step_check,
                "effort_weight": self.effort_weight, "robust_aggregate": self.robust_aggregate,
                "robust_scenarios": list(self.robust_scenarios), "step_tolerance": self.step_tolerance}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "HelicopterProblem":
        return cls(scenario=data.get("scenario", "nominal"),
                   options=ModelOptions.from_dict(data.get("options")),
                   robust=bool(data.get("robust", False)),
                   bound_policy=data.get("bound_policy", "paper"),
                   step_check=bool(data.get("step_check", False)),
                   effort_weight=data.get("effort_weight", 0.0),
                   robust_aggregate=data.get("robust_aggregate", "mean"),
                   robust_scenarios=tuple(data.get("robust_scenarios", ROBUST_SCENARIOS)),
                   step_tolerance=data.get("step_tolerance"))


def check_cost_options(effort_weight: Any, robust_aggregate: Any,
                       robust_scenarios: Any = ROBUST_SCENARIOS, step_tolerance: Any = None) -> None:
    """Raise CostOptionError naming the field and its limit."""
    if step_tolerance is not None and (isinstance(step_tolerance, bool) or not isinstance(step_tolerance, (int, float))
                                       or not 0.0 < step_tolerance <= 1.0):
        raise CostOptionError("step_tolerance", f"must be a number in (0, 1], got {step_tolerance!r}")
    if (isinstance(effort_weight, bool) or not isinstance(effort_weight, (int, float))
            or not math.isfinite(effort_weight) or not 0.0 <= effort_weight <= MAX_EFFORT_WEIGHT):
        raise CostOptionError("effort_weight", f"must be a number between 0 and {MAX_EFFORT_WEIGHT:g}, "
                                               f"got {effort_weight!r}")
    if robust_aggregate not in ROBUST_AGGREGATES:
        raise CostOptionError("robust_aggregate", f"must be one of {list(ROBUST_AGGREGATES)}, "
                                                  f"got {robust_aggregate!r}")
    names = list(robust_scenarios) if isinstance(robust_scenarios, (list, tuple)) else None
    if not names or any(n not in SCENARIOS for n in names) or len(set(names)) != len(names):
        raise CostOptionError("robust_scenarios", f"must be a non-empty list of distinct scenarios from "
                                                  f"{list(SCENARIOS)}, got {robust_scenarios!r}")


assert set(ROBUST_SCENARIOS) <= set(SCENARIOS)
