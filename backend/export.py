"""A job's best controller as an export (heli_core.export): what the API's GET /api/jobs/{id}/export
and `helitune export --job N` both make, with the same refusals."""

from __future__ import annotations

import math
from typing import Any

from heli_core.export import ControllerExport, export_for_params
from heli_core.options import options_for_profile, profile_scenarios

from .jobs import JobConflict


def job_source(job: Any) -> dict[str, Any]:
    """What the export records as where its parameters came from."""
    request = job.request
    best = job.best_cost if job.best_cost is not None and math.isfinite(job.best_cost) else None
    return {"job": job.id, "algorithm": request.algorithm, "profile": request.profile, "best_cost": best,
            "seed": request.seed, "finished_at": job.model_dump(mode="json")["finished_at"]}


def job_scenarios(job: Any) -> list[str]:
    """The scenarios the job was judged on: its cost's scenario, or the profile's four when robust."""
    cost = job.request.cost
    return list(profile_scenarios(job.request.profile)) if cost.robust else [cost.scenario]


def check_exportable_job(job: Any) -> None:
    """JobConflict unless the job completed with best parameters (the export takes its final best)."""
    if job.status in ("queued", "running"):
        raise JobConflict(f"job {job.id} is {job.status}: it must finish first (the export takes its final "
                          f"best parameters)")
    if job.status != "completed":
        raise JobConflict(f"job {job.id} is {job.status}: only a completed job's best parameters are exported")
    if not job.best_params:
        raise JobConflict(f"job {job.id} completed with no best parameters: nothing to export")


def export_job(job: Any, replay_seconds: float | None = None) -> ControllerExport:
    """The export of a completed job's best fuzzy parameters under its profile and options (stored
    resolved), with figures on the scenarios it was judged on. Refusals: JobConflict, ExportError."""
    check_exportable_job(job)
    options = options_for_profile(job.request.profile, job.request.options)
    extra = {} if replay_seconds is None else {"replay_seconds": replay_seconds}
    return export_for_params(job.best_params, "fuzzy", options, job_source(job), job_scenarios(job), **extra)
