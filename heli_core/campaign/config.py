"""A campaign's configuration: validated, JSON round-trip, one seed per (algorithm, run).

The seed of run r of algorithm a comes from ``numpy.random.SeedSequence(seed,
spawn_key=(crc32(a), r))``: it depends only on the campaign seed, the algorithm's name and
the run index, so adding runs or algorithms later never changes the runs already done.

``racing`` (default True) lets the race-safe algorithms race (heli_core.optimize.base, exact
racing): the runs' results are the same either way, so it is no resume field and a stored
configuration without it reads as True (no format step).
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from ..cost import COST_FIELD_NAMES, CostSpec
from ..optimize import REGISTRY, HyperparameterError, check_solver_settings, get_algorithm
from ..optimize.base import CountError, validate_hyperparameters
from ..options import DEFAULT_PROFILE, ModelOptions, options_for_profile, profile_scenarios
from ..errors import FieldError
from ..kernel import DIVERGED_COST
from ..problem import BOUND_POLICIES, HelicopterProblem
from ..spec import OptimizationSpec, SpecLimits

FORMAT = 3  # 3: rig v2 ("rig" before it is "rig_v1"); 2: the cost nested (a CostSpec); 1: its fields flat
QUICK = {"runs": 3, "iterations": 20, "population": 10}  # every algorithm, the model unchanged
# what must match for a rerun to resume a campaign folder (runs and algorithms may change); and every cost field
RESUME_FIELDS = ("iterations", "population", "seed", "bound_policy", "options", "profile", "controller")
CONTROLLER_CHOICES = ("fuzzy", "pid")  # what the runs tune: the adaptive fuzzy controller's 25, or the PID's 9 gains


class CampaignConfigError(FieldError):
    """A bad campaign setting; the message starts with the field's name."""


def _positive_int(name: str, value: Any, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise CampaignConfigError(name, f"must be an integer of at least {low}, got {value!r}")
    return int(value)


def parse_algorithms(spec: str | list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """'all', 'mpso,pso' or a list; unknown names raise, naming the valid ones."""
    names = spec.split(",") if isinstance(spec, str) else list(spec)
    names = [n.strip().lower() for n in names if n.strip()]
    if names == ["all"]:
        return tuple(REGISTRY)
    if not names:
        raise CampaignConfigError("algorithms", "give at least one algorithm, or 'all'")
    for name in names:
        try:
            get_algorithm(name)
        except ValueError as exc:
            raise CampaignConfigError("algorithms", str(exc)) from None
    return tuple(dict.fromkeys(names))


@dataclass(frozen=True)
class CampaignConfig:
    """N runs of each algorithm, each `iterations` x `population`, on one cost: a spec template
    (``spec(algorithm, run)`` is run r's OptimizationSpec) times algorithms and runs."""

    runs: int = 25
    iterations: int = 500
    population: int = 30
    seed: int = 0
    algorithms: tuple[str, ...] = tuple(REGISTRY)
    bound_policy: str = "paper"
    cost: CostSpec = field(default_factory=CostSpec)
    options: dict[str, Any] = field(default_factory=dict)
    hyperparameters: dict[str, dict[str, Any]] = field(default_factory=dict)
    quick: bool = False
    profile: str = DEFAULT_PROFILE  # model profile under `options` (which hold every option, resolved)
    racing: bool = True  # exact racing: the same runs, less simulation (only the race-safe algorithms race)
    controller: str = "fuzzy"  # "pid": the optimizers tune the PID baseline's 9 gains on the same cost (issue 30)

    def __post_init__(self) -> None:
        _positive_int("runs", self.runs)
        if not isinstance(self.racing, bool):
            raise CampaignConfigError("racing", f"must be true or false, got {self.racing!r}")
        if self.controller not in CONTROLLER_CHOICES:
            raise CampaignConfigError("controller", f"must be one of {list(CONTROLLER_CHOICES)}, got {self.controller!r}")
        _positive_int("iterations", self.iterations)
        _positive_int("population", self.population, 2)
        _positive_int("seed", self.seed, 0)
        object.__setattr__(self, "algorithms", parse_algorithms(self.algorithms))
        if self.bound_policy not in BOUND_POLICIES:
            raise CampaignConfigError("bound_policy", f"must be one of {list(BOUND_POLICIES)}, got {self.bound_policy!r}")
        if not isinstance(self.cost, CostSpec):
            raise CampaignConfigError("cost", f"must be a CostSpec, got {type(self.cost).__name__}")
        object.__setattr__(self, "cost", self.cost.check())
        object.__setattr__(self, "options", options_for_profile(self.profile, self.options).to_dict())
        for name in self.algorithms:
            info = REGISTRY[name]
            if self.population < info.min_popsize:
                raise CampaignConfigError("population", f"{name} needs at least {info.min_popsize}, got {self.population}")
        unknown = sorted(set(self.hyperparameters) - set(REGISTRY))
        if unknown:
            raise CampaignConfigError("hyperparameters", f"unknown algorithm {unknown[0]!r}; valid: {', '.join(REGISTRY)}")
        checked = {}
        for alg, values in self.hyperparameters.items():
            try:
                checked[alg] = validate_hyperparameters(REGISTRY[alg], values)
            except HyperparameterError as exc:
                raise exc.at("hyperparameters", alg, exc.name) from None
        object.__setattr__(self, "hyperparameters",
                           {alg: {k: checked[alg][k] for k in values} for alg, values in self.hyperparameters.items()})
        for name in self.algorithms:  # the solvers' own checks (e.g. ICA: n_imperialists <= popsize / 2)
            try:
                check_solver_settings(name, popsize=self.population, maxiter=self.iterations,
                                      hyperparameters=self.hyperparameters.get(name))
            except (HyperparameterError, CountError) as exc:
                given = isinstance(exc, HyperparameterError) and exc.name in self.hyperparameters.get(name, {})
                where = ("hyperparameters", name, exc.field) if given else ("population",)
                raise CampaignConfigError(where[0], f"{name}: {exc}", loc=where) from None

    @property
    def model_options(self) -> ModelOptions:
        return ModelOptions.from_dict(self.options)

    def spec(self, algorithm: str, run: int | None = None, limits: SpecLimits | None = None) -> OptimizationSpec:
        """Run `run` of `algorithm` as an OptimizationSpec (hyperparameters filled in, checked, within
        ``limits`` when given); ``run=None``: the algorithm's template, seed 0."""
        seed = 0 if run is None else self.run_seed(algorithm, run)
        return OptimizationSpec(algorithm=algorithm, iterations=self.iterations, population=self.population,
                                seed=seed, hyperparameters=self.hyperparameters.get(algorithm, {}), cost=self.cost,
                                options=self.model_options, profile=self.profile,
                                bound_policy=self.bound_policy, racing=self.racing).check(limits)

    def problem(self, step_check: bool | None = None, controller: str | None = None, **changes: Any) -> HelicopterProblem:
        """The objective of every run (model options overridden by `changes`, e.g. dt; the
        report's step check asks for the plain cost with ``step_check=False``; ``controller``: the
        same cost for another controller, e.g. the report's PID baseline)."""
        options = replace(self.model_options, **changes) if changes else self.model_options
        cost = self.cost if step_check is None else replace(self.cost, step_check=step_check,
                                                            step_tolerance=self.cost.step_tolerance if step_check else None)
        return HelicopterProblem(cost, options=options, bound_policy=self.bound_policy,
                                 controller=controller or self.controller, robust_scenarios=self.scenarios)

    @property
    def scenarios(self) -> tuple[str, ...]:
        """The profile's scenarios: the robust cost's and the report's."""
        return profile_scenarios(self.profile)

    @property
    def diverged_cost(self) -> float:
        """The lowest final cost that means "diverged": the kernel's penalty (DIVERGED_COST and
        up), divided by the number of scenarios when the robust cost is their mean (one diverged
        scenario is enough). No bounded run's RMSE comes near it."""
        if self.cost.robust and self.cost.robust_aggregate == "mean":
            return DIVERGED_COST / len(self.scenarios)
        return DIVERGED_COST

    @property
    def cost_description(self) -> str:
        return self.cost.describe(self.scenarios)

    def run_seed(self, algorithm: str, run: int) -> int:
        sequence = np.random.SeedSequence(self.seed, spawn_key=(zlib.crc32(algorithm.encode()), run))
        return int(sequence.generate_state(1, np.uint64)[0])

    def planned(self) -> list[tuple[str, int]]:
        """Every (algorithm, run), run-major: a partial campaign has balanced runs."""
        return [(alg, run) for run in range(self.runs) for alg in self.algorithms]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["algorithms"] = list(self.algorithms)
        d["cost"] = self.cost.to_dict()
        return {"format": FORMAT, **d}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "CampaignConfig":
        """From to_dict(); a format-1 campaign.json (its cost fields flat) too."""
        data = upgrade_config(data)
        data = {k: v for k, v in data.items() if k != "format"}
        unknown = sorted(set(data) - {f for f in cls.__dataclass_fields__})
        if unknown:
            raise CampaignConfigError(unknown[0], "unknown campaign setting")
        try:
            cost = CostSpec.from_dict(data.pop("cost", None))
        except TypeError as exc:
            raise CampaignConfigError("cost", str(exc)) from None
        return cls(cost=cost, **data)

    def plan_differences(self, previous: "CampaignConfig") -> list[str]:
        """The plan fields (runs, algorithms) in which these settings differ from `previous`."""
        return [name for name in ("runs", "algorithms") if getattr(self, name) != getattr(previous, name)]

    def extended(self, previous: "CampaignConfig") -> "CampaignConfig":
        """`previous` grown by these settings: the larger run count and every algorithm of both
        (the folder's first, in its order); never fewer runs or algorithms than `previous`; racing
        as these settings say (it changes the work, not the runs). Raises, like check_resumable,
        when a setting that changes the runs differs."""
        self.check_resumable(previous)
        algorithms = tuple(dict.fromkeys((*previous.algorithms, *self.algorithms)))
        return replace(previous, runs=max(self.runs, previous.runs), algorithms=algorithms,
                       hyperparameters={**self.hyperparameters, **previous.hyperparameters}, racing=self.racing)

    def check_resumable(self, previous: "CampaignConfig") -> None:
        """Raise if a folder holding `previous` cannot be resumed with these settings."""
        pairs = [(name, getattr(self, name), getattr(previous, name)) for name in RESUME_FIELDS]
        pairs += [(name, getattr(self.cost, name), getattr(previous.cost, name)) for name in COST_FIELD_NAMES]
        for name, mine, theirs in pairs:
            if mine != theirs:
                raise CampaignConfigError(
                    name, f"the folder holds a campaign with {name}={theirs!r}, not "
                          f"{mine!r}; use the same settings to resume, or another --out")
        for alg in set(self.algorithms) & set(previous.algorithms):
            if self.hyperparameters.get(alg, {}) != previous.hyperparameters.get(alg, {}):
                raise CampaignConfigError(
                    "hyperparameters", f"{alg}'s differ from the campaign in the folder "
                                       f"({previous.hyperparameters.get(alg, {})!r})")


def upgrade_config(data: dict[str, Any]) -> dict[str, Any]:
    """A stored campaign configuration at FORMAT: format 1's flat cost fields nested under "cost";
    before format 3 the profile "rig" was what is now "rig_v1" (spec.upgrade does the same)."""
    version = data.get("format", 1)
    if not isinstance(version, int) or not 1 <= version <= FORMAT:
        raise CampaignConfigError("format", f"this HeliTune reads campaign formats 1 to {FORMAT}, got {version!r}")
    if version == 1:
        data = {k: v for k, v in data.items() if k not in COST_FIELD_NAMES} | {
            "cost": {k: data[k] for k in COST_FIELD_NAMES if k in data}}
    if version <= 2 and data.get("profile") == "rig":
        data = data | {"profile": "rig_v1"}
    return data | {"format": FORMAT}
