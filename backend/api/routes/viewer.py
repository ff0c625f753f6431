"""The 3D view: POST /api/viewer/load puts one or two simulated runs in the viser scene, GET /api/viewer.

A source is what POST /api/simulate takes (exactly one of params, preset, job_id; controller,
scenario, profile, options), checked by the same ``normalize_simulation``; ``compare`` is a second
source shown beside the first. The viewer plays the full-resolution run unless ``points`` is
given. The viser server itself lives on app.state.viewer (started by the lifespan).
"""

from __future__ import annotations

from datetime import datetime, timezone
from typing import Annotated, Any

import anyio
from fastapi import APIRouter, Depends, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, Field

from heli_core.simulate import SimulationResult, simulate

from ...jobs import JobConflict, JobManager
from ...schemas import SimulateRequest
from ...validation import SOURCES, SimulationCall, normalize_simulation
from ...viewer import ViewerService
from ..deps import JobsDep, SettingsDep
from ..errors import CONFLICT, NOT_FOUND, TOO_LARGE
from ..fairness import TOO_MANY, simulate_rate
from .viewer_proxy import viewer_url

router = APIRouter(prefix="/api", tags=["viewer"])

UNAVAILABLE = {503: {"description": "the 3D viewer is disabled or not running", "content": {
    "application/json": {"example": {"detail": "the 3D viewer is disabled (HELITUNE_VIEWER_ENABLED)"}}}}}


class ViewerSource(SimulateRequest):
    """A run to show: the fields of POST /api/simulate, and a caption."""

    label: Annotated[str, Field(min_length=1, max_length=80)] | None = Field(
        None, description="caption above the helicopter; default: source, controller, scenario, RMSE")


class ViewerLoadRequest(ViewerSource):
    model_config = {"json_schema_extra": {"examples": [
        {"preset": "paper_mpso", "scenario": "disturbance",
         "compare": {"preset": "paper_pso", "scenario": "disturbance"}},
        {"job_id": 3, "compare": {"preset": "pid_baseline"}, "autoplay": False},
    ]}}

    compare: ViewerSource | None = Field(None, description="a second run, shown beside the first (/b)")
    autoplay: bool = Field(True, description="start playing at once")
    loaded_by: Annotated[str, Field(min_length=1, max_length=80)] | None = Field(
        None, description="who loads (the dashboard sends a name for its browser tab): the scene is shared, "
                          "so GET /api/viewer says who loaded it and when")


class Helicopter(BaseModel):
    prefix: str = Field(description="scene node prefix: /a (the first run) or /b (compare)")
    title: str
    controller: str
    scenario: str
    rmse: float
    diverged: bool
    t_end: float = Field(description="[s] end of the run (earlier than t_final when it diverged)")
    disturbances: list[dict[str, Any]] = Field(description="[{axis, start, magnitude}] of the scenario")
    actuators: dict[str, Any] | None = Field(None, description="peak demanded rotor thrusts, saturated fractions "
                                                               "and limits, as POST /api/simulate gives them")


class ViewerStatus(BaseModel):
    running: bool
    url: str | None = Field(description="the viser page through this service (/viewer/), for an iframe or a new window")
    port: int | None = Field(description="the loopback port viser got (the next free one if HELITUNE_VISER_PORT was busy); browsers use url")
    clients: int = Field(description="browsers connected now")
    loaded: bool
    playing: bool
    t: float = Field(description="[s] playback time")
    duration: float | None
    speed: float
    loop: bool
    fps: float = Field(description="target frames per second of the playback")
    frames_sent: int
    helicopters: list[Helicopter]
    loaded_by: str | None = Field(None, description="the loaded_by of the last load (null: not given)")
    loaded_at: str | None = Field(None, description="UTC ISO time of the last load (to the second: for people)")
    load_id: int = Field(0, description="number of loads since the service started (0: none); changes on every "
                                        "load, so a browser compares it, not loaded_at, to notice a replaced scene")


class ViewerLoadResponse(ViewerStatus):
    pass


def get_viewer(request: Request) -> ViewerService:
    viewer = getattr(request.app.state, "viewer", None)
    if viewer is None or not viewer.running:
        reason = ("disabled (HELITUNE_VIEWER_ENABLED)" if not request.app.state.settings.viewer_enabled
                  else "not running")
        raise HTTPException(503, f"the 3D viewer is {reason}")
    return viewer


def owner_of(request: Request) -> dict[str, Any]:
    """Who loaded the shared scene last: loaded_by, loaded_at, load_id (0 before any load)."""
    return getattr(request.app.state, "viewer_owner", None) or {"loaded_by": None, "loaded_at": None, "load_id": 0}


def status_of(viewer: ViewerService, request: Request) -> dict[str, Any]:
    return viewer.status() | {"url": viewer_url(request)} | owner_of(request)


def record_owner(request: Request, loaded_by: str | None, jobs: JobManager) -> None:
    """Who replaced the shared scene, and when; told at once to every dashboard on /ws/jobs.

    Two loads within one second have the same loaded_at, so the identity of a load is load_id,
    a counter; the push means a browser in the background need not wait for its next poll.
    """
    owner = {"loaded_by": loaded_by, "loaded_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
             "load_id": owner_of(request)["load_id"] + 1}
    request.app.state.viewer_owner = owner
    jobs.broadcast({"type": "viewer", "loaded": True} | owner)


def _with_prefix(exc: RequestValidationError, prefix: str) -> RequestValidationError:
    errors = []
    for e in exc.errors():
        loc = list(e.get("loc", ()))
        if loc and loc[0] == "body":
            loc = ["body", prefix, *loc[1:]]
        errors.append({**e, "loc": tuple(loc)})
    return RequestValidationError(errors)


def resolve(source: ViewerSource, settings: Any, jobs: JobManager, where: str | None) -> tuple[SimulationCall, str]:
    """Checked simulate() arguments of a source, and a caption naming it (errors at `where`)."""
    job_request = job_params = None
    try:
        given = sum(getattr(source, f) is not None for f in SOURCES)
        if source.job_id is not None and given == 1:  # else normalize_simulation says which is extra
            job = jobs.get(source.job_id)
            if job.best_params is None:
                raise JobConflict(f"job {job.id} has no parameters yet (status {job.status})")
            job_request, job_params = job.request.model_dump(), job.best_params
            name = f"job {job.id} ({job.request.algorithm})"
        else:
            name = f"preset {source.preset}" if source.preset else "custom parameters"
        body = SimulateRequest.model_validate(source.model_dump(exclude={"label", "compare", "autoplay", "loaded_by"},
                                                                exclude_unset=True))
        call = normalize_simulation(body, settings, job_request, job_params)
    except RequestValidationError as exc:
        raise _with_prefix(exc, where) if where else exc
    return call, source.label or name


def run(call: SimulationCall, downsample: bool) -> SimulationResult:
    result = simulate(call.params, call.scenario, call.options, call.controller)
    return result.downsample(call.points) if downsample else result


def caption(tag: str, name: str, res: SimulationResult, custom: bool) -> str:
    if custom:
        return f"{tag}: {name}"
    return (f"{tag}: {name} · {res.controller} · {res.scenario} · RMSE {res.rmse:.4g}"
            + (" (diverged)" if res.diverged else ""))


@router.post("/viewer/load", response_model=ViewerLoadResponse,
             dependencies=[Depends(simulate_rate)], summary="Show runs in the 3D view",
             description="Simulates the source (and `compare`, beside it) and plays it in the viser scene "
                         "that every connected browser sees; returns the viewer's status and URL.",
             responses={**NOT_FOUND, **CONFLICT, **TOO_LARGE, **TOO_MANY, **UNAVAILABLE})
async def load_route(body: ViewerLoadRequest, request: Request, settings: SettingsDep,
                     jobs: JobsDep) -> dict[str, Any]:
    viewer = get_viewer(request)
    sources = [(body, None)] + ([(body.compare, "compare")] if body.compare is not None else [])
    calls = [resolve(src, settings, jobs, where) for src, where in sources]
    results = []
    slots = getattr(request.app.state, "simulation_slots", None)
    for (call, _), (src, _) in zip(calls, sources):
        downsample = "points" in src.model_fields_set
        if slots is not None:
            async with slots:
                results.append(await anyio.to_thread.run_sync(run, call, downsample))
        else:
            results.append(await anyio.to_thread.run_sync(run, call, downsample))
    titles = [caption(tag, name, res, src.label is not None)
              for tag, (_, name), res, (src, _) in zip("AB", calls, results, sources)]
    await anyio.to_thread.run_sync(
        lambda: viewer.load(results[0], results[1] if len(results) > 1 else None, titles=titles,
                            autoplay=body.autoplay))
    # one scene for every browser: record who replaced it, so the others can say so
    record_owner(request, body.loaded_by, jobs)
    return status_of(viewer, request)


@router.get("/viewer", response_model=ViewerStatus, summary="The 3D viewer's status",
            responses={**UNAVAILABLE})
async def status_route(request: Request) -> dict[str, Any]:
    return status_of(get_viewer(request), request)
