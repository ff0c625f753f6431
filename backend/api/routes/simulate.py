"""POST /api/simulate: one closed-loop run for the dashboard's plots."""

from __future__ import annotations

import time

import anyio
import pydantic_core
from fastapi import APIRouter, Depends, Request, Response

from heli_core.robustness import robustness_sweep
from heli_core.simulate import simulate

from ...schemas import RobustnessRequest, SimulateRequest, SimulateResponse
from ...validation import SimulationCall, invalid, normalize_simulation
from ..deps import JobsDep, SettingsDep
from ..errors import CONFLICT, NOT_FOUND, TOO_LARGE
from ..fairness import TOO_MANY, simulate_rate

router = APIRouter(prefix="/api", tags=["simulation"])


def run_simulation(call: SimulationCall) -> bytes:
    result = simulate(call.params, call.scenario, call.options, call.controller,
                      max_points=call.points).downsample(call.points)
    payload = result.to_dict()
    payload["params"] = call.param_dict()
    return pydantic_core.to_json(payload)


@router.post("/simulate", response_model=SimulateResponse,
             dependencies=[Depends(simulate_rate)], summary="Simulate one controller",
             description="Exactly one of `params`, `preset` or `job_id` (a job's best parameters so far; its "
                         "scenario, profile and options unless given). The options are the `profile`'s "
                         "values with `options` on top. `actuators` gives the peak demanded rotor thrusts "
                         "and the saturated fractions. RMSE and IACS are those of the full run; the "
                         "series are downsampled to `points` samples. The `server-timing` header gives "
                         "the time spent simulating and serializing.",
             responses={**NOT_FOUND, **CONFLICT, **TOO_LARGE, **TOO_MANY})
async def simulate_route(body: SimulateRequest, request: Request, settings: SettingsDep, jobs: JobsDep) -> Response:
    job = jobs.get(body.job_id) if body.job_id is not None else None
    call = normalize_simulation(body, settings, job and job.request.model_dump(), job and job.best_params)
    async with request.app.state.simulation_slots:
        started = time.perf_counter()
        payload = await anyio.to_thread.run_sync(run_simulation, call)
        took = time.perf_counter() - started
    return Response(payload, media_type="application/json", headers={"server-timing": f"simulate;dur={took * 1e3:.1f}"})


@router.post("/robustness", dependencies=[Depends(simulate_rate)], summary="A robustness sweep of one controller",
             description="The controller of `params`, `preset` or `job_id` (as POST /api/simulate resolves "
                         "them, with its scenario, profile and options) on `draws` seeded draws of the rig's "
                         "uncertain parts: the body's mass x0.9..1.1, each propeller's K_f x0.9..1.1, the "
                         "reverse-thrust factor 0.5..1, the motor lag 0..50 ms and the encoders (on in half "
                         "the draws; the last two with a sampled controller). Answers heli_core.robustness's "
                         "Sweep.to_dict(): every draw (its parts, RMSE, IACS, bounded, saturated fraction, the "
                         "propellers' total variation in N/s), the fraction bounded and the RMSE quantiles of "
                         "the bounded draws. One sweep runs at a time; others wait.",
             responses={**NOT_FOUND, **CONFLICT, **TOO_LARGE, **TOO_MANY})
async def robustness_route(body: RobustnessRequest, request: Request, settings: SettingsDep,
                           jobs: JobsDep) -> dict:
    if "draws" not in body.model_fields_set:  # the default, within this service's cap
        body = body.model_copy(update={"draws": min(body.draws, settings.max_robustness_draws)})
    if body.draws > settings.max_robustness_draws:
        raise invalid(("draws",), f"must be at most {settings.max_robustness_draws} "
                                  f"(HELITUNE_MAX_ROBUSTNESS_DRAWS), got {body.draws}")
    job = jobs.get(body.job_id) if body.job_id is not None else None
    call = normalize_simulation(body, settings, job and job.request.model_dump(), job and job.best_params)
    async with request.app.state.robustness_slot:
        sweep = await anyio.to_thread.run_sync(
            lambda: robustness_sweep(call.params, call.options, draws=body.draws, seed=body.seed,
                                     scenario=call.scenario, controller=call.controller))
    return sweep.to_dict() | {"params": call.param_dict(), "controller": call.controller}
