"""The FastAPI application: create_app(settings) wires routes, errors, static files and the lifespan."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import plotly
from fastapi import FastAPI
from fastapi.responses import FileResponse
from fastapi.middleware.cors import CORSMiddleware
from fastapi.staticfiles import StaticFiles
from starlette.middleware.trustedhost import TrustedHostMiddleware

from heli_core.options import ModelOptions
from heli_core.simulate import simulate

from .api.errors import BodySizeLimit, install_error_handlers
from .api import fairness, security
from .api.compression import PLOTLY_CACHE_CONTROL, StaticCompression
from .api.contract import contract_openapi
from .api.errors import MALFORMED, api_fallback
from .api.routes import campaigns, catalogue, export, jobs, simulate as simulate_routes, streams, viewer as viewer_routes, viewer_proxy
from .core.config import Settings
from .campaigns import CampaignManager
from .jobs import JobManager
from .viewer import ViewerService

log = logging.getLogger("helitune")
PLOTLY_JS = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"

DESCRIPTION = """
Tune the adaptive fuzzy controller of a 3-DOF helicopter: optimization jobs run in worker
processes and are kept in SQLite; `POST /api/simulate` serves the dashboard's plots.

Websocket streams (not listed below, OpenAPI has no websockets):

- `WS /ws/jobs/{id}`: `{"type": "history", "items": [...]}` (every iteration so far), then
  `{"type": "iteration", "item": {...}}` per iteration, then `{"type": "final", "job": JobPublic}`
  and the server closes. Unknown id: `{"type": "error", "detail": ...}` and close code 4404.
- `WS /ws/jobs?limit=50`: `{"type": "snapshot", "items": [JobPublic]}` (newest first), then
  `{"type": "job", "job": JobPublic}` on every status change (progress at most 10 per second per job).
- `WS /ws/campaigns/{id}`: `{"type": "campaign", "campaign": CampaignPublic}` now and on every change
  (a run created or finished; progress at most 4 per second), then `{"type": "final", "campaign"}` and
  the server closes. Unknown id: `{"type": "error", "detail": ...}` and close code 4404.
"""


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    settings: Settings = app.state.settings
    await asyncio.to_thread(simulate, "paper_mpso", options=ModelOptions(t_final=0.1))  # load the kernel
    app.state.jobs = JobManager(settings)
    await app.state.jobs.start()
    app.state.campaigns = CampaignManager(app.state.jobs, settings)
    app.state.campaigns.start()  # after the jobs' recovery: tops up the running campaigns
    # the 3D view: one viser server, in this process only (never in the workers)
    # on loopback only: browsers reach it through the service's /viewer proxy (same checks)
    app.state.viewer = ViewerService(settings.viser_port, "127.0.0.1") if settings.viewer_enabled else None
    try:
        if app.state.viewer is not None:
            await asyncio.to_thread(app.state.viewer.start)
        yield
    finally:
        if app.state.viewer is not None:
            await asyncio.to_thread(app.state.viewer.stop)
        await app.state.jobs.stop()
        app.state.campaigns.stop()


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    settings.check_exposure()
    app = FastAPI(title="HeliTune", version="0.1.0", description=DESCRIPTION, lifespan=lifespan)
    app.state.settings = settings
    app.state.simulation_slots = asyncio.Semaphore(settings.simulate_concurrency)
    app.state.robustness_slot = asyncio.Semaphore(1)  # one sweep at a time, beside the simulations
    app.state.analysis_slot = asyncio.Semaphore(1)  # one parameter importance computed at a time
    app.state.estimate_slot = asyncio.Semaphore(1)  # one campaign estimate at a time, never a simulation's slot
    app.state.importance_locks = {}  # job id -> asyncio.Lock: concurrent asks of one job compute it once
    app.state.simulate_limiter = fairness.RateLimiter(settings.client_simulate_rate, 2 * settings.client_simulate_rate)
    app.state.sockets = fairness.SocketCounter(settings.client_max_websockets)
    install_error_handlers(app)
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_body_bytes)
    app.add_middleware(StaticCompression)
    app.add_middleware(security.SecurityHeaders)
    if settings.cors_origins:  # closed unless configured
        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origins, allow_credentials=False,
                           allow_methods=["GET", "POST", "DELETE"], allow_headers=["authorization", "content-type"])
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=settings.trusted_hosts)
    for public in (security.router, catalogue.router, jobs.service_router, streams.router, campaigns.ws_router,
                   viewer_proxy.router):
        app.include_router(public)  # (the websockets check the token and Origin themselves)
    for guarded in (simulate_routes.router, jobs.router, export.router, campaigns.router, viewer_routes.router):
        app.include_router(guarded, dependencies=[security.Authorized], responses=security.UNAUTHORIZED | MALFORMED)

    app.openapi = lambda: contract_openapi(app, settings)  # type: ignore[method-assign]
    app.add_api_route("/api/{rest:path}", api_fallback(app), include_in_schema=False,
                      methods=["GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"])

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    async def plotly_js() -> FileResponse:
        return FileResponse(PLOTLY_JS, media_type="text/javascript",
                            headers={"cache-control": PLOTLY_CACHE_CONTROL})

    # last: the dashboard at / (index.html for directories)
    app.mount("/", StaticFiles(directory=settings.frontend_dir, html=True, check_dir=False), name="frontend")
    return app
