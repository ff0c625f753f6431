"""Export a tuned controller as a zip of C sources (heli_core.export): a preset's, or a job's best."""

from __future__ import annotations

import re
from typing import Annotated, Any

import anyio
from fastapi import APIRouter, Depends, HTTPException, Path, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response

from heli_core.decision import PRESETS, ParameterError
from heli_core.errors import FieldError
from heli_core.export import ControllerExport, ExportError, export_for_preset
from heli_core.pid import PID_PRESETS

from ...export import check_exportable_job, export_job
from ...schemas import ProfileName
from ..deps import JobsDep
from ..errors import CONFLICT, NOT_FOUND
from ..fairness import TOO_MANY, simulate_rate
from .jobs import JobId

router = APIRouter(prefix="/api", tags=["export"])

ZIP = {200: {"description": "a zip of the controller's C sources, `<folder>/...` (an attachment)",
             "content": {"application/zip": {"schema": {"type": "string", "format": "binary"}}}}}
UNKNOWN_PRESET = {404: {"description": "unknown preset", "content": {"application/json": {
    "example": {"detail": "preset 'table9' not found; known: paper_mpso, ..."}}}}}
NOT_EXPORTABLE = {422: {"description": "the export cannot be made as asked (the field it names says why)"}}
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def zip_download(export: ControllerExport) -> Response:
    """The export as an attachment named after its folder."""
    name = _UNSAFE.sub("_", export.folder).strip("._") or "helitune_controller"
    return Response(export.zip_bytes(), media_type="application/zip",
                    headers={"content-disposition": f'attachment; filename="{name}.zip"'})


def unexportable(exc: FieldError, where: tuple[str, ...] = ()) -> RequestValidationError:
    """heli_core's refusal as the app's 422 shape, at the request part it names (a query, or none)."""
    return RequestValidationError([{"loc": (*where, *exc.loc), "msg": str(exc), "type": "value_error"}])


async def _build(request: Request, make: Any, *args: Any) -> ControllerExport:
    """Run the export (it simulates each scenario it records figures for, a second or more) in a
    thread, holding one of the simulation slots as POST /api/simulate does."""
    async with request.app.state.simulation_slots:
        return await anyio.to_thread.run_sync(make, *args)


@router.get("/presets/{name}/export", response_class=Response, dependencies=[Depends(simulate_rate)],
            summary="A published preset's controller as C sources (zip)",
            description="heli_core.export's folder of C sources (helitune_controller.c/.h, params.h, a "
                        "Makefile, README.md, ...) for a fuzzy or PID preset of GET /api/presets, under the "
                        "profile it was tuned on. `profile`: if given, it must be that profile (422 at "
                        "`profile` otherwise). Counts once against HELITUNE_CLIENT_SIMULATE_RATE.",
            responses={**ZIP, **UNKNOWN_PRESET, **NOT_EXPORTABLE, **TOO_MANY})
async def export_preset(name: Annotated[str, Path(description="a preset name (GET /api/presets)")],
                        request: Request,
                        profile: Annotated[ProfileName | None, Query(
                            description="the profile the preset was tuned on; another one is refused")] = None
                        ) -> Response:
    known = [*PRESETS, *PID_PRESETS]
    if name not in known:
        shown = name if len(name) <= 80 else name[:80] + "..."
        raise HTTPException(404, f"preset {shown!r} not found; known: {', '.join(known)}")
    try:
        export = await _build(request, export_for_preset, name, profile)
    except ParameterError as exc:
        if exc.field == "preset":
            raise HTTPException(404, f"preset {name!r}: {exc.message}") from None
        raise unexportable(exc) from None
    except FieldError as exc:  # ExportError("profile", ...): the preset was tuned on another profile
        raise unexportable(exc, ("query",) if exc.field == "profile" else ()) from None
    return zip_download(export)


@router.get("/jobs/{job_id}/export", response_class=Response, dependencies=[Depends(simulate_rate)],
            summary="A completed job's best controller as C sources (zip)",
            description="heli_core.export's folder of C sources for the job's best parameters (the fuzzy "
                        "controller) under the job's profile and resolved options, with figures recorded on "
                        "the scenarios the job was judged on; params.h and README.md name the job, its "
                        "algorithm, profile, best cost, seed and when it finished. 409 unless the job is "
                        "completed with best parameters; 422 when its options cannot be exported (the "
                        "message says which). Counts once against HELITUNE_CLIENT_SIMULATE_RATE.",
            responses={**ZIP, **NOT_FOUND, **CONFLICT, **NOT_EXPORTABLE, **TOO_MANY})
async def export_job_route(job_id: JobId, request: Request, jobs: JobsDep) -> Response:
    job = jobs.get(job_id)
    check_exportable_job(job)
    try:
        export = await _build(request, export_job, job)
    except ExportError as exc:
        raise unexportable(exc) from None
    return zip_download(export)
