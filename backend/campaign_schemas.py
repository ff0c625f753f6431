"""Campaigns in the API: what comes in (CampaignCreate) and goes out (CampaignPublic, ...).

A campaign is heli_core.campaign.CampaignConfig run as jobs: the same fields, strict like
JobCreate; the limits that depend on the Settings and heli_core's own checks are applied by
backend.campaigns.normalize_campaign (422 naming the field).
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from heli_core.options import DEFAULT_PROFILE

from .core.config import MAX_SQLITE_INT
from .schemas import (_STRICT, Cost, HARD_MAX_ITERATIONS, HARD_MAX_POPULATION, PROFILE_DESCRIPTION, RACING_DESCRIPTION,
                      BoundPolicy, Name, ProfileName, Status, integral_floats)

HARD_MAX_RUNS = 1000  # runs per algorithm; HELITUNE_MAX_CAMPAIGN_EVALUATIONS bounds the product
CampaignStatus = Literal["running", "completed", "failed", "cancelled"]


class CampaignCreate(BaseModel):
    """N runs of each algorithm, each a job (CampaignConfig of heli_core.campaign)."""

    model_config = ConfigDict(**_STRICT, json_schema_extra={"examples": [
        {"algorithms": ["mpso", "pso"], "runs": 3, "iterations": 20, "population": 10, "seed": 1,
         "options": {"t_final": 2.0}, "label": "a quick look"},
        {"algorithms": ["mpso", "pso", "ga", "aco", "ica", "gwo", "bat", "de"], "runs": 25, "iterations": 500,
         "population": 30, "seed": 0, "label": "the paper's campaign"},
        {"algorithms": ["mpso", "de"], "runs": 4, "iterations": 100, "population": 20, "profile": "rig",
         "cost": {"robust": True, "robust_aggregate": "worst", "effort_weight": 0.01},
         "hyperparameters": {"de": {"F": 0.6}}},
    ]})

    algorithms: Annotated[list[Name], Field(min_length=1, max_length=64)] = Field(
        description="names from GET /api/algorithms (repeats count once)")
    runs: int = Field(ge=1, le=HARD_MAX_RUNS, description="runs of each algorithm")
    iterations: int = Field(ge=1, le=HARD_MAX_ITERATIONS, description="iterations of each run; at most "
                                                                         "HELITUNE_MAX_ITERATIONS (2000)")
    population: int = Field(ge=2, le=HARD_MAX_POPULATION, description="population of each run; at least each "
                                                                        "algorithm's min_popsize, at most "
                                                                        "HELITUNE_MAX_POPULATION (200)")
    seed: int | None = Field(None, ge=0, le=MAX_SQLITE_INT,
                             description="campaign seed (each run's seed derives from it, the algorithm's name "
                                         "and the run index, as in `helitune campaign`); null: drawn and stored")
    hyperparameters: Annotated[dict[Name, Annotated[dict[Name, float], Field(max_length=64)]],
                               Field(max_length=64)] = Field(
        default_factory=dict, description="{algorithm: {name: number}}; missing ones take their default")
    profile: ProfileName = Field(DEFAULT_PROFILE, description=PROFILE_DESCRIPTION)
    options: Annotated[dict[Name, Any], Field(max_length=64)] = Field(
        default_factory=dict, description="model options {name: value} (GET /api/options)")
    bound_policy: BoundPolicy = Field("paper", description="search bounds (as for jobs)")
    label: Annotated[str, Field(max_length=200)] | None = None
    cost: Cost = Field(default_factory=Cost, description="what every run's candidates cost (as for jobs)")
    racing: bool = Field(True, description="every run's racing (as for jobs): " + RACING_DESCRIPTION)

    @model_validator(mode="before")
    @classmethod
    def _integral(cls, data: Any) -> Any:
        return integral_floats(data, ("runs", "iterations", "population", "seed"))


class CampaignEstimate(BaseModel):
    """How long a campaign would take here: heli_core.campaign.estimate.CampaignEstimate.to_dict()."""

    seconds: float = Field(description="[s] the estimated wall time")
    runs: int
    evaluations: int = Field(description="simulations of every run, counted by stepping each solver")
    seconds_per_evaluation: float = Field(description="[s] wall, on one worker's numba threads (`threads`), "
                                                      "measured now")
    race_factor: float = Field(description="a raced simulation's share of an exact one's time, measured in the "
                                           "same probe (1: no run races)")
    raced_runs: int = Field(description="runs of a race-safe algorithm with racing on")
    optimizer_seconds: float = Field(description="[s] the solvers' own work, summed over the runs")
    workers: int = Field(description="runs at once: the workers (at most HELITUNE_CAMPAIGN_MAX_ACTIVE_JOBS)")
    cores: int
    probe_seconds: float
    probe_evaluations: int
    warm_up_seconds: float
    threads: int = Field(description="numba threads one worker has (cores // workers): the probe ran on as many")
    text: str = Field(description="the estimate in words, with what it rests on")


class CampaignRun(BaseModel):
    """One (algorithm, run) of a campaign: the job that runs it."""

    algorithm: str
    run: int
    seed: int = Field(description="CampaignConfig.run_seed(algorithm, run), the job's seed")
    job_id: int
    status: Status
    iteration: int
    best_cost: float | None


class AlgorithmProgress(BaseModel):
    """Runs of one algorithm so far, and the statistics of their final costs."""

    algorithm: str
    label: str
    planned: int
    completed: int
    running: int
    queued: int
    failed: int = Field(description="runs that ended without a result (failed, interrupted, cancelled)")
    progress: float = Field(ge=0, le=1, description="iterations done over iterations planned")
    final_costs: list[float] = Field(description="final best cost of each completed run, by run index")
    best: float | None
    mean: float | None
    median: float | None
    std: float | None = Field(description="sample standard deviation (null below 2 runs)")
    worst: float | None
    best_run: int | None
    best_job_id: int | None = Field(description="the job of the best run: its parameters for Tune and 3D")


class CampaignPublic(BaseModel):
    """A campaign as the API shows it."""

    id: int
    label: str | None
    status: CampaignStatus
    config: dict[str, Any] = Field(description="CampaignConfig.to_dict() (options resolved, seed drawn)")
    cost: str = Field(description="what every run minimizes")
    created_at: datetime
    finished_at: datetime | None
    cancel_requested: bool
    message: str | None
    planned: int = Field(description="runs x algorithms")
    completed: int
    active: int = Field(description="runs queued or running now")
    failed: int
    progress: float = Field(ge=0, le=1)
    algorithms: list[AlgorithmProgress]
    runs: list[CampaignRun] = Field(description="the runs created so far (a campaign keeps at most "
                                                "HELITUNE_CAMPAIGN_MAX_ACTIVE_JOBS of them queued or running)")


class CampaignList(BaseModel):
    items: list[CampaignPublic]
    total: int
