"""What comes in (JobCreate, SimulateRequest) and what goes out (JobPublic, ...), as pydantic models.

Input models are strict (no "5" for 5, no 5.0 for an int, no NaN or infinity, no unknown field)
and carry hard caps; the limits that depend on the Settings, and everything heli_core knows
(algorithm names, hyperparameter ranges, model option limits, parameter bounds), are checked
by backend.validation with heli_core's own validators.
"""

from __future__ import annotations

import json
import sqlite3
from datetime import datetime, timezone
from typing import Annotated, Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, create_model, model_validator

from heli_core.cost import CostSpec
from heli_core.spec import RACE_SAFE, upgrade
from heli_core.options import DEFAULT_PROFILE, PROFILES, profile_scenarios

from .core.config import MAX_SQLITE_INT

Status = Literal["queued", "running", "completed", "failed", "cancelled", "interrupted"]
BoundPolicy = Literal["paper", "table4", "wide"]
Name = Annotated[str, Field(min_length=1, max_length=64)]
ProfileName = Literal[tuple(PROFILES)]  # type: ignore[valid-type]  # heli_core.options.PROFILES
PROFILE_DESCRIPTION = ("model profile from GET /api/profiles: its option values, then `options` on top "
                       "(individual options win)")

RACING_DESCRIPTION = ("exact racing (default true): a candidate whose cost is already known to exceed what the "
                      "algorithm's decision needs stops simulating and keeps a lower bound of its cost, so the best "
                      "costs, best parameters and random draws are bit for bit those of the run without racing; only "
                      "the work, the raced evaluations' stored costs (`raced`) and the population means "
                      "(`mean_is_bound`) differ. Only the race-safe algorithms "
                      f"race ({', '.join(RACE_SAFE)}: `race_safe` in GET /api/algorithms); false: every candidate "
                      "is simulated to the end")

_STRICT = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False)


def integral_floats(data: Any, fields: tuple[str, ...]) -> Any:
    """3.0 is the integer 3 in these integer fields (JSON Schema's "integer" says so too);
    3.5, "3" and true stay refused by the strict model."""
    if not isinstance(data, dict):
        return data
    return data | {name: int(data[name]) for name in fields
                   if isinstance(data.get(name), float) and data[name].is_integer()}
MAX_SEED = 2**64 - 1  # a campaign run's seed (CampaignConfig.run_seed) is 64 bits; it lives in the JSON request
HARD_MAX_ITERATIONS = 1_000_000  # Settings may only lower these (max_iterations, max_population)
HARD_MAX_POPULATION = 100_000


class CostBase(BaseModel):
    """The request shape of heli_core.cost.CostSpec; ``cost_model`` derives its fields."""

    model_config = ConfigDict(**_STRICT)
    spec_class: ClassVar[type[CostSpec]] = CostSpec

    def to_spec(self) -> CostSpec:
        return self.spec_class(**self.model_dump())


def cost_model(spec: type[CostSpec] = CostSpec, name: str = "Cost") -> type[CostBase]:
    """The pydantic model of a CostSpec: a field per cost field, with its kind, limits, default and
    description (CostSpec declares them once; a subclass with one more field gets one more here)."""
    definitions: dict[str, Any] = {}
    for info in spec.fields_info():
        annotation: Any = {"bool": bool, "float": float}.get(info.kind) or Literal[info.choices]  # type: ignore[valid-type]
        limits: dict[str, float] = {}
        if info.low is not None:
            limits["gt" if info.low_open else "ge"] = info.low
        if info.high is not None:
            limits["le"] = info.high
        if info.nullable:
            annotation = annotation | None
        definitions[info.name] = (annotation, Field(info.default, title=info.label, description=info.description,
                                                    **limits))
    model = create_model(name, __base__=CostBase, __doc__=f"What a candidate's cost is ({spec.__name__}): "
                                                          f"{spec.__doc__.split(':', 1)[-1].strip()}", **definitions)
    model.__module__ = __name__
    model.spec_class = spec
    return model


Cost = cost_model()


class JobCreate(BaseModel):
    """One optimization run: an algorithm of heli_core.optimize on the helicopter objective."""

    model_config = ConfigDict(**_STRICT, json_schema_extra={"examples": [
        {"algorithm": "mpso", "hyperparameters": {"elimination_period": 20}, "iterations": 100,
         "population": 30, "seed": 1, "cost": {"scenario": "nominal"}, "options": {"t_final": 20.0},
         "bound_policy": "paper", "label": "MPSO, paper settings"},
        {"algorithm": "pso", "iterations": 20, "population": 10, "seed": 7,
         "options": {"t_final": 2.0, "dt": 0.002}},
        {"algorithm": "de", "iterations": 50, "population": 20, "profile": "rig",
         "cost": {"robust": True, "robust_aggregate": "worst", "effort_weight": 0.01},
         "label": "rig, worst case with effort"},
    ]})

    algorithm: Name = Field(description="a name from GET /api/algorithms")
    hyperparameters: Annotated[dict[Name, float], Field(max_length=64)] = Field(
        default_factory=dict,
        description="{name: number}; each within the algorithm's [low, high] (GET /api/algorithms); "
                    "missing ones take their default")
    iterations: int = Field(ge=1, le=HARD_MAX_ITERATIONS,
                            description="iterations (generations); at most HELITUNE_MAX_ITERATIONS (2000)")
    population: int = Field(ge=2, le=HARD_MAX_POPULATION,
                            description="population size; at least the algorithm's min_popsize, "
                                        "at most HELITUNE_MAX_POPULATION (200)")
    seed: int | None = Field(None, ge=0, le=MAX_SEED,
                             description="random seed (up to 2^64 - 1); null: the service draws one and stores it")
    options: Annotated[dict[Name, Any], Field(max_length=64)] = Field(
        default_factory=dict, description="model options {name: value} (GET /api/options); missing ones "
                                          "take their default")
    bound_policy: BoundPolicy = Field("paper", description="search bounds: the paper's per-algorithm "
                                                           "choice, Table 4 for all, or [0, 200] for all")
    label: Annotated[str, Field(max_length=200)] | None = None
    profile: ProfileName = Field(DEFAULT_PROFILE, description=PROFILE_DESCRIPTION)
    cost: Cost = Field(default_factory=Cost, description="what a candidate's cost is (GET /api/cost-fields); "
                                                         "missing fields take their default")
    racing: bool = Field(True, description=RACING_DESCRIPTION)

    @model_validator(mode="before")
    @classmethod
    def _integral(cls, data: Any) -> Any:
        return integral_floats(data, ("iterations", "population", "seed"))

    @classmethod
    def from_spec(cls, spec: dict[str, Any], label: str | None) -> "JobCreate":
        """The request as run, from the stored spec (OptimizationSpec.to_dict)."""
        return cls.model_validate({k: v for k, v in spec.items() if k != "spec_version"} | {"label": label})


class CostDescription(BaseModel):
    """The sentence a job with these cost fields carries as its `cost`."""

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"description": "RMSE + 0.5 IACS / T, the worst over nominal, mass_half, mass_1_5, disturbance"}]})

    description: str


class IterationItem(BaseModel):
    """One iteration of a job's history."""

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"iteration": 12, "best_cost": 0.2713, "mean_cost": 0.3391, "nfev": 104, "elapsed": 0.41,
         "t": 1767268800.25, "raced": 3, "mean_is_bound": True}]})

    iteration: int
    best_cost: float = Field(description="best RMSE found so far")
    mean_cost: float = Field(description="mean cost of the population after the iteration; a lower bound of it "
                                         "when mean_is_bound")
    nfev: int = Field(description="objective evaluations so far")
    elapsed: float = Field(description="[s] solver time so far")
    t: float = Field(description="[s since the epoch] when the worker finished the iteration")
    raced: int = Field(0, description="evaluations of this iteration that stopped early (racing): their costs "
                                      "are lower bounds")
    mean_is_bound: bool = Field(False, description="mean_cost counts a raced cost: it is a lower bound of the "
                                                   "population's mean, not the mean")


class Attempt(BaseModel):
    """One run of a job on a worker (a job whose worker dies runs again from its checkpoint)."""

    worker_pid: int | None
    started_at: datetime
    from_iteration: int = Field(description="the iteration it started (or resumed) from")
    ended_at: datetime | None
    outcome: str | None = Field(description="null while it runs; then completed, cancelled, failed, "
                                            "interrupted, lost (its worker died), suspended (handed on) or "
                                            "service stopped")
    error: str | None = Field(description="why it ended, for lost, failed and interrupted")
    threads: list[int] = Field(default_factory=list, description="the numba thread counts its iterations "
                               "ran with (local workers share the cores among the busy ones)")


class JobPublic(BaseModel):
    """A job as the API shows it."""

    model_config = ConfigDict(json_schema_extra={"examples": [{
        "id": 3, "label": None, "status": "running", "request": {"algorithm": "pso", "iterations": 20,
        "population": 10, "seed": 7, "hyperparameters": {"w0": 1.0}, "options": {"t_final": 2.0}},
        "progress": 0.25, "iteration": 5,
        "best_cost": 0.31, "best_params": {"K_eps": 83.2}, "nfev": 60, "created_at": "2026-01-01T12:00:00Z",
        "started_at": "2026-01-01T12:00:01Z", "finished_at": None, "elapsed": 0.12, "error": None,
        "message": None, "worker_pid": 4242, "cancel_requested": False, "resumed_from": None,
        "cost": "RMSE, scenario nominal", "racing": True, "nraced": 14,
        "attempts": [{"worker_pid": 4242, "started_at": "2026-01-01T12:00:01Z", "from_iteration": 0,
                      "ended_at": None, "outcome": None, "error": None, "threads": [2]}]}]})

    id: int
    label: str | None
    status: Status
    request: JobCreate = Field(description="the request as run: seed drawn if it was null, every "
                                           "hyperparameter and model option filled in")
    progress: float = Field(ge=0, le=1, description="iteration / iterations")
    iteration: int = Field(description="iterations done (the last one in the history)")
    best_cost: float | None = Field(description="best cost so far (see `cost`; the result once finished)")
    best_params: dict[str, float] | None = Field(description="the 25 parameters of best_cost, by name")
    nfev: int
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    elapsed: float | None = Field(description="[s] solver time (excludes queueing and worker start)")
    error: str | None = Field(description="why the job failed or was interrupted")
    message: str | None = Field(description="the solver's stop message once finished")
    worker_pid: int | None = Field(description="process id of the worker running it")
    cancel_requested: bool
    resumed_from: int | None = Field(description="iteration of the checkpoint it was last resumed from")
    cost: str = Field(description="what the job minimizes (effort weight, scenarios and their aggregate, "
                                  "step check)")
    attempts: list[Attempt] = Field(default_factory=list, description="its runs on workers, oldest first; "
                                    "at most HELITUNE_MAX_ATTEMPTS of them may end lost")
    racing: bool = Field(False, description="whether its solver races: request.racing and a race-safe algorithm "
                                            f"({', '.join(RACE_SAFE)})")
    nraced: int = Field(0, description="its evaluations so far that came back as lower bounds (raced); 0 for a "
                                       "job stored before racing (nothing raced then)")

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> "JobPublic":
        def when(value: float | None) -> datetime | None:
            return None if value is None else datetime.fromtimestamp(value, timezone.utc)

        # the stored spec; a row stored before specs (version 0) is read as its spec (heli_core.spec.upgrade)
        request = JobCreate.from_spec(upgrade(json.loads(row["request"])), row["label"])
        return cls(
            id=row["id"], label=row["label"], status=row["status"], request=request,
            cost=request.cost.to_spec().describe(profile_scenarios(request.profile)),
            progress=row["iteration"] / row["iterations"], iteration=row["iteration"],
            best_cost=row["best_cost"],
            best_params=None if row["best_params"] is None else json.loads(row["best_params"]),
            nfev=row["nfev"], created_at=when(row["created_at"]), started_at=when(row["started_at"]),
            finished_at=when(row["finished_at"]), elapsed=row["elapsed"], error=row["error"],
            message=row["message"], worker_pid=row["worker_pid"],
            cancel_requested=bool(row["cancel_requested"]), resumed_from=row["resumed_from"],
            racing=request.racing and request.algorithm in RACE_SAFE, nraced=row["nraced"],
            attempts=[Attempt(**a | {"started_at": when(a["started_at"]), "ended_at": when(a["ended_at"])})
                      for a in json.loads(row["attempts"])],
        )


class JobList(BaseModel):
    items: list[JobPublic]
    total: int = Field(description="jobs matching the filter, all pages together")


class SimulateRequest(BaseModel):
    """One closed-loop run for the dashboard: exactly one of params, preset, job_id."""

    model_config = ConfigDict(**_STRICT, json_schema_extra={"examples": [
        {"preset": "paper_mpso", "scenario": "nominal", "points": 1000},
        {"preset": "pid_baseline", "controller": "pid", "scenario": "disturbance"},
        {"job_id": 3, "points": 500},
        {"params": {"K_eps": 83.21, "K_psi": 168.53, "...": "all 25 names of GET /api/presets"},
         "options": {"t_final": 10.0}},
    ]})

    params: Annotated[dict[Name, float], Field(max_length=64)] | None = Field(
        None, description="{name: value} with the 25 fuzzy parameters (or the 9 PID gains)")
    preset: Name | None = Field(None, description="a preset name from GET /api/presets")
    job_id: int | None = Field(None, ge=1, le=MAX_SQLITE_INT,
                               description="a job's best parameters; its scenario and options unless given")
    controller: Literal["fuzzy", "pid"] = Field("fuzzy", description="a PID preset implies pid")
    scenario: Name = "nominal"
    profile: ProfileName = Field(DEFAULT_PROFILE, description=PROFILE_DESCRIPTION + "; with job_id: the "
                                                                                   "job's unless given")
    options: Annotated[dict[Name, Any], Field(max_length=64)] = Field(default_factory=dict)
    points: int = Field(1000, ge=2, le=1_000_000, description="samples of the returned series "
                                                              "(2..HELITUNE_MAX_SIMULATE_POINTS, 20000)")

    @model_validator(mode="before")
    @classmethod
    def _integral(cls, data: Any) -> Any:
        return integral_floats(data, ("job_id", "points"))


class RobustnessRequest(SimulateRequest):
    """POST /api/robustness: one controller (as POST /api/simulate names it) on seeded draws of
    the rig's uncertain parts (heli_core.robustness)."""

    model_config = ConfigDict(**_STRICT, json_schema_extra={"examples": [
        {"preset": "rig_mpso", "profile": "rig", "draws": 50, "seed": 0},
        {"preset": "pid_rig", "controller": "pid", "profile": "rig", "scenario": "disturbance_rig", "draws": 20}]})

    draws: int = Field(50, ge=1, le=10_000, description="draws (at most HELITUNE_MAX_ROBUSTNESS_DRAWS, 200; "
                                                        "left out: 50, or that cap if lower)")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="the draws' seed: the same seed, the same sweep")

    @model_validator(mode="before")
    @classmethod
    def _integral_sweep(cls, data: Any) -> Any:
        return integral_floats(data, ("job_id", "points", "draws", "seed"))


class SimulateResponse(BaseModel):
    """SimulationResult.to_dict(), downsampled; non-finite samples (a diverged run) are null."""

    model_config = ConfigDict(json_schema_extra={"examples": [{
        "controller": "fuzzy", "scenario": "nominal", "rmse": 0.187, "iacs": 1520.4, "diverged": False,
        "t_end": 20.0, "options": {"t_final": 20.0, "dt": 0.001, "...": "every model option"},
        "params": {"K_eps": 83.21, "...": "the 25 parameters"}, "time": [0.0, 10.0, 20.0],
        "series": {"theta": [0.0, 0.98, 1.0], "...": "every recorded signal"},
        "labels": {"theta": "pitch theta [rad]"},
        "actuators": {"peak_demand_front": 193.0, "peak_demand_back": 150.2, "peak_demand": 193.0,
                      "saturated_front": 0.0, "saturated_back": 0.0, "limits": None}}]})

    controller: str
    scenario: str
    rmse: float
    iacs: float | None
    diverged: bool
    t_end: float
    options: dict[str, Any]
    params: dict[str, float]
    time: list[float | None]
    series: dict[str, list[float | None]]
    labels: dict[str, str]
    actuators: dict[str, Any] | None = Field(
        None, description="what the run asked of the rotors over every sample: peak demanded thrust [N] per "
                          "rotor, the fraction of samples each was saturated, the limits [F_min, F_max] or null")
