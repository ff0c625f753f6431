"""Optimization jobs: submit, list, inspect, history, cancel; and the service's health."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any, Literal

import anyio
from fastapi import APIRouter, Path, Query, Request
from fastapi.responses import Response
from pydantic import BaseModel, Field

from heli_core.decision import PARAM_NAMES

from ...analysis import IMPORTANCE_MIN_EVALUATIONS, evaluations_csv, history_csv, parameter_importance
from ...db import HISTORY_COLUMNS, TERMINAL_STATUSES
from ...jobs import JobConflict

from ...core.config import MAX_SQLITE_INT
from heli_core.cost import CostOptionError
from heli_core.options import DEFAULT_PROFILE, profile_scenarios

from ...schemas import Cost, CostDescription, IterationItem, JobCreate, JobList, JobPublic, ProfileName, Status
from ...validation import invalid, normalize_job
from ..deps import JobsDep, SettingsDep
from ..errors import CONFLICT, NOT_FOUND, NOT_YOURS, QUEUE_FULL, TOO_LARGE
from ..fairness import TOO_MANY, client_of, simulate_rate
from ..security import caller_of

router = APIRouter(prefix="/api", tags=["jobs"])
service_router = APIRouter(prefix="/api", tags=["service"])  # public: no token needed
JobId = Annotated[int, Path(ge=1, le=MAX_SQLITE_INT, description="job id")]


@router.post("/jobs", status_code=201, response_model=JobPublic, summary="Submit an optimization job",
             description="Validated against heli_core's registries before anything is stored; runs in a worker "
                         "process when one is free (status queued until then).",
             responses={**QUEUE_FULL, **TOO_LARGE})
async def create_job(body: JobCreate, request: Request, jobs: JobsDep, settings: SettingsDep) -> JobPublic:
    return jobs.submit(normalize_job(body, settings), client_of(request), label=body.label,
                       owner=caller_of(request).owner)


@router.post("/cost", response_model=CostDescription, summary="Describe a job's cost",
             description="The sentence a job with this `cost` (that of POST /api/jobs) carries as its "
                         "`cost` text: what a candidate's cost is. The job form shows it as the fields change.",
             responses={**TOO_LARGE})
async def describe_cost_route(body: Cost,  # type: ignore[valid-type]
                              profile: Annotated[ProfileName, Query(description="the job's model profile: its "
                                                                    "scenarios are the robust cost's")] = DEFAULT_PROFILE
                              ) -> CostDescription:
    try:
        cost = body.to_spec().check()
    except CostOptionError as exc:  # its loc is ("cost", field); here the body is the cost
        raise invalid(exc.loc[1:], str(exc)) from None
    return CostDescription(description=cost.describe(profile_scenarios(profile)))


@router.get("/jobs", response_model=JobList, summary="List jobs, newest first")
async def list_jobs(jobs: JobsDep,
                    status: Annotated[list[Status] | None, Query(description="repeat to give several")] = None,
                    offset: Annotated[int, Query(ge=0, le=MAX_SQLITE_INT)] = 0,
                    limit: Annotated[int, Query(ge=1, le=500)] = 50) -> JobList:
    items, total = jobs.page(status or [], offset, limit)
    return JobList(items=items, total=total)


@router.get("/jobs/{job_id}", response_model=JobPublic, summary="One job", responses=NOT_FOUND)
async def get_job(job_id: JobId, jobs: JobsDep) -> JobPublic:
    return jobs.get(job_id)


Format = Annotated[Literal["json", "csv"], Query(description="json, or csv (a download, one row per item)")]
CSV = {200: {"content": {"text/csv": {"schema": {"type": "string"}}}, "description": "JSON, or CSV with format=csv"}}


def csv_download(text: str, name: str) -> Response:
    return Response(text, media_type="text/csv; charset=utf-8",
                    headers={"content-disposition": f'attachment; filename="{name}"'})


class Evaluations(BaseModel):
    job_id: int
    parameters: list[str] = Field(description="the names of each row's params, in order")
    nfev: int = Field(description="candidates the job evaluated")
    stored: int = Field(description="candidates kept (the first HELITUNE_MAX_EVALUATIONS_PER_JOB)")
    cap: int = Field(description="HELITUNE_MAX_EVALUATIONS_PER_JOB")
    iteration: list[int] = Field(description="the iteration of each candidate")
    cost: list[float] = Field(description="each candidate's cost; a lower bound of it where `raced`")
    raced: list[bool] = Field(description="whether each candidate stopped early (exact racing): its `cost` is then "
                                          "a lower bound above what the algorithm's decision needed, not its cost")
    params: list[list[float]] = Field(description="the 25 parameters of each candidate (float32 precision)")


class Importance(BaseModel):
    job_id: int
    method: str
    n: int = Field(description="candidates the model was fitted on (exact costs only)")
    raced: int = Field(description="raced candidates left out: their costs are lower bounds")
    r2: float = Field(description="R^2 of the random forest on them")
    importances: list[dict[str, Any]] = Field(description="[{name, importance (share, sums to 1), std}]")


@router.get("/jobs/{job_id}/history", response_model=list[IterationItem], summary="Every iteration so far",
            responses={**NOT_FOUND, **CSV})
async def job_history(job_id: JobId, jobs: JobsDep, format: Format = "json") -> Any:
    items = jobs.history(job_id)
    return csv_download(history_csv(items, HISTORY_COLUMNS), f"job-{job_id}-history.csv") if format == "csv" else items


@router.get("/jobs/{job_id}/evaluations", response_model=Evaluations, summary="Every evaluated candidate kept",
            description="Parameters, cost, raced flag and iteration of each candidate the job's objective evaluated, "
                        "in the order evaluated, up to HELITUNE_MAX_EVALUATIONS_PER_JOB per job (the first ones). "
                        "A raced candidate's cost is a lower bound (exact racing).",
            responses={**NOT_FOUND, **CSV})
async def job_evaluations(job_id: JobId, jobs: JobsDep, settings: SettingsDep, format: Format = "json") -> Any:
    kept = jobs.evaluations(job_id)
    if format == "csv":
        return csv_download(evaluations_csv(kept.iteration, kept.cost, kept.params, kept.raced),
                            f"job-{job_id}-evaluations.csv")
    return {"job_id": job_id, "parameters": list(PARAM_NAMES), "nfev": jobs.get(job_id).nfev or 0,
            "stored": len(kept.cost), "cap": settings.max_evaluations_per_job, "iteration": kept.iteration.tolist(),
            "cost": kept.cost.tolist(), "raced": kept.raced.tolist(),
            "params": [[float(v) for v in row] for row in kept.params]}


@router.get("/jobs/{job_id}/importance", response_model=Importance, summary="Parameter importance",
            description="Permutation importance of a random forest fitted to the kept candidates whose cost is "
                        "exact (raced ones, whose costs are lower bounds, are left out; backend/analysis.py, "
                        f"scikit-learn); 409 with fewer than {IMPORTANCE_MIN_EVALUATIONS} exact candidates. A "
                        "finished job's is computed once and stored (its candidates no longer change); one "
                        "computation runs at a time; each call that computes counts against "
                        "HELITUNE_CLIENT_SIMULATE_RATE (429 beyond).",
            responses={**NOT_FOUND, **CONFLICT, **TOO_MANY})
async def job_importance(job_id: JobId, request: Request, jobs: JobsDep) -> dict[str, Any]:
    job = jobs.get(job_id)  # 404
    finished = job.status in TERMINAL_STATUSES
    state = request.app.state
    async with state.importance_locks.setdefault(job_id, asyncio.Lock()):  # six at once compute it once
        stored = jobs.db.importance(job_id) if finished else None
        if stored is not None:
            return {"job_id": job_id, **stored[1]}
        await simulate_rate(request)  # only a call that computes costs a simulation's share
        kept = jobs.evaluations(job_id)
        exact = int((~kept.raced).sum())
        if exact < IMPORTANCE_MIN_EVALUATIONS:
            raise JobConflict(f"job {job_id} has {exact} evaluated candidates kept with an exact cost "
                              f"({len(kept.cost) - exact} raced left out); parameter importance needs at least "
                              f"{IMPORTANCE_MIN_EVALUATIONS}")
        async with state.analysis_slot:  # 8-11 s of one core each: one at a time, beside the simulations
            result = await anyio.to_thread.run_sync(parameter_importance, kept.params, kept.cost, kept.raced)
        if finished:
            jobs.db.save_importance(job_id, len(kept.cost), result)
    state.importance_locks.pop(job_id, None)
    return {"job_id": job_id, **result}


@router.delete("/jobs/{job_id}", response_model=JobPublic, summary="Cancel a queued or running job",
               description="A queued job is cancelled at once; a running one stops after its current iteration "
                           "(cancel_requested is true until then) and keeps its history.",
               responses={**NOT_FOUND, **NOT_YOURS, **CONFLICT})
async def cancel_job(job_id: JobId, request: Request, jobs: JobsDep) -> JobPublic:
    return jobs.cancel(job_id, caller_of(request).may_change)


@service_router.get("/health", summary="Worker processes and queue",
            responses={200: {"content": {"application/json": {"example": {
                "status": "ok", "workers": [{"pid": 4242, "ready": True, "job_id": 3}], "queued": 0, "running": 1}}}}})
async def health(jobs: JobsDep) -> dict[str, Any]:
    return jobs.health()
