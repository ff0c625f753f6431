"""One optimization, from the request to the worker to the campaign: ``OptimizationSpec``.

A spec is what a run needs and nothing else: the algorithm and its hyperparameters (filled in),
population, iterations, seed, the cost (a frozen CostSpec), the model options (resolved) and
the profile they started from, the bound policy and whether the solver may race (exact racing:
the same result, less work; only the race-safe algorithms, RACE_SAFE, race).
``OptimizationSpec.build`` makes one from a request's parts (profile + option overrides,
hyperparameters that may be missing) and checks it; ``check(limits)`` raises a FieldError whose
``loc`` points at the request's field; the service stores ``to_dict()`` as is and a worker
rebuilds it with ``from_dict`` (which also reads the flat requests stored before specs,
SPEC_VERSION 0). ``spec.problem()`` and
``spec.solver()`` are the objective and the solver it describes; a campaign is a spec template
(heli_core.campaign.CampaignConfig.spec) times algorithms and runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .cost import COST_FIELD_NAMES, CostSpec
from .errors import FieldError
from .optimize import SOLVERS, Solver, check_solver_settings, create_solver, get_algorithm
from .options import DEFAULT_PROFILE, PROFILES, ModelOptions, ProfileError, options_for_profile
from .problem import BOUND_POLICIES, HelicopterProblem, bounds_for

SPEC_VERSION = 2  # 0: a job request stored before specs (the cost fields flat); 1: before rig v2
# (profile "rig" then meant what is now "rig_v1": options.PROFILES)
SPEC_FIELDS = ("algorithm", "iterations", "population", "seed", "hyperparameters", "cost", "options", "profile",
               "bound_policy", "racing")  # racing: no version step, a spec stored without it races (it is exact)
RACE_SAFE = tuple(name for name, solver in SOLVERS.items() if solver.race_safe)  # the algorithms `racing` acts on


class SpecError(FieldError):
    """A bad spec field (counts, seed, bound policy, the stored version); names the field."""


class LimitError(SpecError):
    """A field above a caller's limit (SpecLimits); the message names the limit, not the field
    (the 422 text the service gave before specs)."""

    field_in_text = False


@dataclass(frozen=True)
class Limit:
    """An upper limit of a spec's field and what sets it (named in the message)."""

    value: float
    source: str


@dataclass(frozen=True)
class SpecLimits:
    """Limits a caller puts on specs (the service's Settings): iterations, population and the
    plant integration steps of the whole run. None: no limit."""

    iterations: Limit | None = None
    population: Limit | None = None
    work_steps: Limit | None = None


def _count(name: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        bound = f"between {low} and {high}" if high is not None else f"of at least {low}"
        raise SpecError(name, f"must be an integer {bound}, got {value!r}")
    return value


@dataclass(frozen=True)
class OptimizationSpec:
    """One run of an optimizer on the helicopter objective; frozen, JSON round-trip."""

    algorithm: str
    iterations: int
    population: int
    seed: int
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    cost: CostSpec = field(default_factory=CostSpec)
    options: ModelOptions = field(default_factory=ModelOptions)
    profile: str = DEFAULT_PROFILE
    bound_policy: str = "paper"
    racing: bool = True  # exact racing (heli_core.optimize.base): the same run, less simulation

    @classmethod
    def build(cls, *, algorithm: str, iterations: int, population: int, seed: int,
              hyperparameters: dict[str, Any] | None = None, cost: CostSpec | dict[str, Any] | None = None,
              options: dict[str, Any] | None = None, profile: str = DEFAULT_PROFILE, bound_policy: str = "paper",
              racing: bool = True, limits: SpecLimits | None = None) -> "OptimizationSpec":
        """The spec of a request: the profile's options with ``options`` on top, the cost from its
        fields, the hyperparameters filled in; checked (``check``)."""
        if not isinstance(cost, CostSpec):
            cost = CostSpec.from_dict(cost)
        resolved = options_for_profile(profile, options or {})  # ProfileError, OptionError (loc options.<name>)
        spec = cls(algorithm=algorithm, iterations=iterations, population=population, seed=seed,
                   hyperparameters=dict(hyperparameters or {}), cost=cost, options=resolved, profile=profile,
                   bound_policy=bound_policy, racing=racing)
        return spec.check(limits)

    def check(self, limits: SpecLimits | None = None) -> "OptimizationSpec":
        """This spec, checked and completed (every hyperparameter, the cost's stored form); raises
        a FieldError whose loc names the field: algorithm, iterations, population, seed,
        hyperparameters.<name>, cost.<field>, options.<name>, profile, bound_policy, racing."""
        limits = limits or SpecLimits()
        get_algorithm(self.algorithm)
        _count("iterations", self.iterations, 1)
        _count("population", self.population, 2)
        _count("seed", self.seed, 0, 2**64 - 1)
        for name in ("iterations", "population"):
            limit = getattr(limits, name)
            if limit is not None and getattr(self, name) > limit.value:
                raise LimitError(name, f"must be at most {limit.value} ({limit.source}), got {getattr(self, name)}")
        if self.profile not in PROFILES:
            raise ProfileError("profile", f"unknown model profile {self.profile!r}; valid: {sorted(PROFILES)}")
        if self.bound_policy not in BOUND_POLICIES:
            raise SpecError("bound_policy", f"must be one of {list(BOUND_POLICIES)}, got {self.bound_policy!r}")
        if not isinstance(self.racing, bool):
            raise SpecError("racing", f"must be true or false, got {self.racing!r}")
        cost = self.cost.check()
        hyperparameters = check_solver_settings(self.algorithm, popsize=self.population, maxiter=self.iterations,
                                                hyperparameters=self.hyperparameters)
        checked = OptimizationSpec(self.algorithm, self.iterations, self.population, self.seed, hyperparameters,
                                   cost, self.options, self.profile, self.bound_policy, self.racing)
        if limits.work_steps is not None and checked.work_steps > limits.work_steps.value:
            raise LimitError("iterations", f"iterations x population x integration steps x simulations per candidate "
                                          f"({cost.simulations}) = {checked.work_steps:.3g} exceeds "
                                          f"{limits.work_steps.source} = {limits.work_steps.value:.3g}; use fewer "
                                          f"iterations, a smaller population, a shorter t_final or a larger dt")
        return checked

    @property
    def integration_steps(self) -> int:
        """Plant integration steps of one simulation (a sampled controller's substeps count)."""
        return self.options.n_steps * (self.options.plant_substeps if self.options.sampled else 1)

    @property
    def work_steps(self) -> int:
        """Plant integration steps of the whole run: what HELITUNE_MAX_JOB_STEPS bounds."""
        return self.iterations * self.population * self.integration_steps * self.cost.simulations

    def problem(self) -> HelicopterProblem:
        """The objective this spec minimizes."""
        return HelicopterProblem.from_spec(self)

    def solver(self, objective: Any = None) -> Solver:
        """A fresh solver of this spec, on ``objective`` (the spec's problem when None; the
        service passes the problem wrapped in its evaluation log)."""
        return create_solver(self.algorithm, self.problem() if objective is None else objective,
                             bounds_for(self.algorithm, self.bound_policy), seed=self.seed, popsize=self.population,
                             maxiter=self.iterations, hyperparameters=self.hyperparameters, racing=self.racing)

    def to_dict(self) -> dict[str, Any]:
        """What a job stores: every field, the options resolved, the cost nested, and the version."""
        return {"spec_version": SPEC_VERSION, "algorithm": self.algorithm, "iterations": self.iterations,
                "population": self.population, "seed": self.seed, "hyperparameters": dict(self.hyperparameters),
                "cost": self.cost.to_dict(), "options": self.options.to_dict(), "profile": self.profile,
                "bound_policy": self.bound_policy, "racing": self.racing}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "OptimizationSpec":
        """A stored spec (to_dict) or a job request stored before specs (version 0, flat); fields a
        stored spec predates take their default (racing: True, the same result as without). Not
        checked again: it was when stored."""
        data = upgrade(data)
        return cls(algorithm=data["algorithm"], iterations=data["iterations"], population=data["population"],
                   seed=data["seed"], hyperparameters=dict(data.get("hyperparameters") or {}),
                   cost=CostSpec.from_dict(data.get("cost")), options=ModelOptions.from_dict(data.get("options")),
                   profile=data.get("profile", DEFAULT_PROFILE), bound_policy=data.get("bound_policy", "paper"),
                   racing=data.get("racing", True))


def upgrade(data: dict[str, Any]) -> dict[str, Any]:
    """A stored spec dict at SPEC_VERSION: a version-0 request (cost fields flat, maybe a label)
    gets its cost fields nested under "cost"; a spec stored before rig v2 (version 0 or 1) with the
    profile "rig" gets "rig_v1", the profile it was made under (its options are stored resolved;
    the profile names the scenarios it is judged on); keys that are not spec fields are dropped."""
    version = data.get("spec_version", 0)
    if not isinstance(version, int) or not 0 <= version <= SPEC_VERSION:
        raise SpecError("spec_version", f"this HeliTune reads specs up to version {SPEC_VERSION}, got {version!r}")
    out = {k: v for k, v in data.items() if k in SPEC_FIELDS}
    if version == 0:
        out["cost"] = {k: data[k] for k in COST_FIELD_NAMES if k in data}
    if version <= 1 and out.get("profile") == "rig":
        out["profile"] = "rig_v1"
    out["spec_version"] = SPEC_VERSION
    return out


__all__ = ["Limit", "LimitError", "OptimizationSpec", "RACE_SAFE", "SPEC_VERSION", "SpecError", "SpecLimits", "upgrade"]
