"""Campaigns: create (runs become jobs), estimate, list, inspect, tables, report, bests, cancel;
and the websocket of one campaign's progress."""

from __future__ import annotations

import asyncio
import csv
import io
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Path, Query, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, PlainTextResponse, Response
from starlette.requests import HTTPConnection

from heli_core.campaign.estimate import estimate_campaign, probe_batch_within
from heli_core.campaign.report import published_bests
from heli_core.decision import PARAM_NAMES

from ...campaign_schemas import CampaignCreate, CampaignEstimate, CampaignList, CampaignPublic
from ...campaigns import CampaignManager, normalize_campaign
from ...jobs import JobConflict
from ...core.config import MAX_SQLITE_INT
from ..deps import SettingsDep
from ..errors import CONFLICT, NOT_YOURS, QUEUE_FULL, TOO_LARGE
from ..fairness import TOO_MANY, client_of, simulate_rate, socket_slot, too_many
from ..security import admit_websocket, caller_of
from .streams import _client_gone, not_found, relay_until_final

router = APIRouter(prefix="/api", tags=["campaigns"])
ws_router = APIRouter(tags=["streams"])
ESTIMATE_PROBE_SECONDS = 0.5  # the CLI probes 2 s; a request answers sooner
ESTIMATE_PROBE_BATCH = 8  # candidates a probe batch at most: its one batch stays short whatever the population
ESTIMATE_BATCH_SECONDS = 1.0  # and at most what fits this much CPU by the cost's size (probe_batch_within)
ESTIMATE_WAIT_SECONDS = 15.0  # an estimate asked while another runs waits this long for its turn, then 429
ESTIMATE_RETRY_SECONDS = 3  # an estimate takes a second or a few
CampaignId = Annotated[int, Path(ge=1, le=MAX_SQLITE_INT, description="campaign id")]
NOT_FOUND = {404: {"description": "unknown campaign id", "content": {"application/json": {
    "example": {"detail": "campaign 42 not found"}}}}}
NO_RESULT = {409: {"description": "the campaign has no completed run yet (tables, report, bests), or (report) a "
                                  "best cannot be simulated", "content": {
    "application/json": {"example": {"detail": "campaign 3 has no completed run yet"}}}}}


def get_campaigns(connection: HTTPConnection) -> CampaignManager:
    return connection.app.state.campaigns


CampaignsDep = Annotated[CampaignManager, Depends(get_campaigns)]


async def _report(campaigns: CampaignManager, request: Request, campaign_id: int) -> dict[str, Any]:
    """The campaign's tables and report, computed in a thread (it simulates every best) under the
    service's simulation slots."""
    campaigns.get(campaign_id)  # 404 before any work
    async with request.app.state.simulation_slots:
        return await asyncio.to_thread(campaigns.report, campaign_id)


@router.post("/campaigns", status_code=201, response_model=CampaignPublic, summary="Start a campaign",
             description="Every (algorithm, run) becomes a job with the seed `helitune campaign` gives it; at most "
                         "HELITUNE_CAMPAIGN_MAX_ACTIVE_JOBS of them are queued or running at a time. Each run passes "
                         "the checks of POST /api/jobs; the whole is bounded by HELITUNE_MAX_CAMPAIGN_EVALUATIONS.",
             responses={**QUEUE_FULL, **TOO_LARGE})
async def create_campaign(body: CampaignCreate, request: Request, campaigns: CampaignsDep,
                          settings: SettingsDep) -> CampaignPublic:
    config, requests = normalize_campaign(body, settings)
    return campaigns.create(config, requests, body.label, client_of(request), caller_of(request).owner)


@router.post("/campaign-estimate", response_model=CampaignEstimate, summary="How long a campaign would take",
             description="Checks the body as POST /api/campaigns does, then heli_core.campaign.estimate (the CLI's "
                         "estimate): a short timed probe of the campaign's cost on this machine (batches of at most "
                         f"{ESTIMATE_PROBE_BATCH} candidates, fewer where a candidate's simulations take more than "
                         f"{ESTIMATE_BATCH_SECONDS:g} s / {ESTIMATE_PROBE_BATCH} of CPU, at least one), scaled to every run on the service's workers; nothing "
                         "is stored. One estimate runs at a time, in a slot of its own (never one of POST "
                         "/api/simulate's): another asked meanwhile waits for its turn, at most "
                         f"{ESTIMATE_WAIT_SECONDS:g} s, then gets 429 with Retry-After.",
             dependencies=[Depends(simulate_rate)], responses={**TOO_MANY, **TOO_LARGE})
async def estimate(body: CampaignCreate, request: Request, settings: SettingsDep) -> dict[str, Any]:
    config, _ = normalize_campaign(body, settings)
    parallel = settings.campaign_max_active_jobs if settings.dask_scheduler else \
        min(settings.workers, settings.campaign_max_active_jobs)
    slot = request.app.state.estimate_slot
    try:
        await asyncio.wait_for(slot.acquire(), ESTIMATE_WAIT_SECONDS)
    except TimeoutError:
        raise too_many(f"other estimates are running: one runs at a time, and none freed within "
                       f"{ESTIMATE_WAIT_SECONDS:g} s; retry", ESTIMATE_RETRY_SECONDS) from None
    try:
        estimate = await asyncio.to_thread(estimate_campaign, config, parallel, probe_seconds=ESTIMATE_PROBE_SECONDS,
                                           probe_batch=probe_batch_within(config, ESTIMATE_BATCH_SECONDS,
                                                                          ESTIMATE_PROBE_BATCH))
    finally:
        slot.release()
    return estimate.to_dict()


@router.get("/campaigns", response_model=CampaignList, summary="List campaigns, newest first")
async def list_campaigns(campaigns: CampaignsDep, offset: Annotated[int, Query(ge=0, le=MAX_SQLITE_INT)] = 0,
                         limit: Annotated[int, Query(ge=1, le=100)] = 20) -> CampaignList:
    items, total = campaigns.page(offset, limit)
    return CampaignList(items=items, total=total)


@router.get("/campaigns/{campaign_id}", response_model=CampaignPublic, summary="One campaign: progress, runs, "
            "statistics per algorithm", responses=NOT_FOUND)
async def get_campaign(campaign_id: CampaignId, campaigns: CampaignsDep) -> CampaignPublic:
    return campaigns.get(campaign_id)


@router.get("/campaigns/{campaign_id}/tables", summary="Tables 2, 3, 5, 6, 7, Fig. 8 and robustness as JSON",
            description="heli_core.campaign's tables (the same code as `helitune campaign`) of the runs completed so "
                        "far; `fig8_band` adds the interquartile band of the best-so-far cost over the runs.",
            responses={**NOT_FOUND, **NO_RESULT})
async def campaign_tables(campaign_id: CampaignId, request: Request, campaigns: CampaignsDep) -> dict[str, Any]:
    report = await _report(campaigns, request, campaign_id)
    return report["tables"] | {"fig8_band": report["fig8_band"], "simulation_error": report["error"]}


@router.get("/campaigns/{campaign_id}/report", summary="The campaign report, Markdown or HTML",
            response_class=Response, responses={**NOT_FOUND, **NO_RESULT, 200: {"content": {
                "text/markdown": {"schema": {"type": "string"}}, "text/html": {"schema": {"type": "string"}}}}})
async def campaign_report(campaign_id: CampaignId, request: Request, campaigns: CampaignsDep,
                          format: Annotated[Literal["md", "html"], Query(description="md or html")] = "md") -> Response:
    report = await _report(campaigns, request, campaign_id)
    if report["error"]:
        raise JobConflict(report["error"])
    disposition = {"content-disposition": f'attachment; filename="campaign-{campaign_id}-report.{format}"'}
    if format == "html":
        return HTMLResponse(report["html"], headers=disposition)
    return PlainTextResponse(report["markdown"], media_type="text/markdown", headers=disposition)


@router.get("/campaigns/{campaign_id}/bests", summary="Every algorithm's best run: parameters and figures",
            description="json: heli_core.campaign.report.published_bests (each best's parameters and its figures on "
                        "the four scenarios, and the PID baseline); csv: one row per parameter, one column per "
                        "algorithm, and the cost.", response_class=Response,
            responses={**NOT_FOUND, **NO_RESULT, 200: {"content": {
                "application/json": {"schema": {"type": "object"}}, "text/csv": {"schema": {"type": "string"}}}}})
async def campaign_bests(campaign_id: CampaignId, request: Request, campaigns: CampaignsDep,
                         format: Annotated[Literal["json", "csv"], Query(description="json or csv")] = "json"
                         ) -> Response:
    report = await _report(campaigns, request, campaign_id)
    disposition = {"content-disposition": f'attachment; filename="campaign-{campaign_id}-bests.{format}"'}
    bests = report["tables"]["table2"]["bests"]
    if format == "csv":
        text = io.StringIO()
        writer = csv.writer(text)
        writer.writerow(["parameter", *bests])
        for name in PARAM_NAMES:
            writer.writerow([name, *(repr(bests[a]["params"][name]) for a in bests)])
        writer.writerow(["cost", *(repr(bests[a]["rmse"]) for a in bests)])
        return Response(text.getvalue(), media_type="text/csv", headers=disposition)
    if report["error"]:  # no figures per scenario: the parameters and costs alone
        data = {"controllers": bests, "note": report["error"]}
    else:
        data = published_bests(campaigns.config_of(campaign_id), report["tables"])
    return Response(_json(data), media_type="application/json", headers=disposition)


def _json(data: Any) -> str:
    import json

    return json.dumps(data, allow_nan=False, indent=1)


@router.delete("/campaigns/{campaign_id}", response_model=CampaignPublic, summary="Cancel a campaign's remaining runs",
               description="No further run starts; queued runs are cancelled at once, running ones after their "
                           "current iteration; completed runs stay (tables and report still answer).",
               responses={**NOT_FOUND, **NOT_YOURS, **CONFLICT})
async def cancel_campaign(campaign_id: CampaignId, request: Request, campaigns: CampaignsDep) -> CampaignPublic:
    return campaigns.cancel(campaign_id, caller_of(request).may_change)


@ws_router.websocket("/ws/campaigns/{campaign_id}")
async def campaign_stream(websocket: WebSocket, campaign_id: int) -> None:
    """{"type": "campaign", "campaign"} now and on every change, then {"type": "final", "campaign"}."""
    if await admit_websocket(websocket):
        async with socket_slot(websocket) as free:
            if free:
                await _campaign_stream(websocket, campaign_id, websocket.app.state.campaigns)


async def _campaign_stream(websocket: WebSocket, campaign_id: int, campaigns: CampaignManager) -> None:
    await websocket.accept()
    if not 1 <= campaign_id <= MAX_SQLITE_INT or campaigns.db.get_campaign(campaign_id) is None:
        await not_found(websocket, f"campaign {campaign_id} not found")
        return
    queue = campaigns.subscribe(campaign_id)  # then read: no await in between, so nothing is missed
    receiver = asyncio.ensure_future(_client_gone(websocket))
    try:
        campaign = campaigns.get(campaign_id)
        final = campaign.status != "running"
        await websocket.send_json({"type": "final" if final else "campaign", "campaign": campaign.model_dump(mode="json")})
        if final:
            await websocket.close()
            return
        await relay_until_final(websocket, queue, receiver)
    except WebSocketDisconnect:
        pass
    finally:
        receiver.cancel()
        campaigns.unsubscribe(queue, campaign_id)
