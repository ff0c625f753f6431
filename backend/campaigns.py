"""Campaigns as jobs: a campaign row holds the CampaignConfig, each (algorithm, run) becomes an
ordinary job (same workers, checkpoints, restart recovery and limits) linked in campaign_runs.

A campaign keeps at most HELITUNE_CAMPAIGN_MAX_ACTIVE_JOBS of its jobs queued or running and
creates the next run's job when one ends (and on start, after the jobs are recovered), in
CampaignConfig.planned() order, within the queue's and the client's job limits. Its tables and
report are heli_core.campaign's, fed with the runs' results in the run-file shape.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import secrets
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from datetime import datetime, timezone
from typing import Any

from heli_core.campaign import CampaignConfig
from heli_core.campaign.estimate import work_cpu_seconds
from heli_core.campaign.report import label as algorithm_label
from heli_core.campaign.service_support import convergence_bands, render_campaign_report, run_record
from heli_core.campaign.stats import summary
from heli_core.decision import PARAM_NAMES
from heli_core.errors import FieldError
from heli_core.optimize import REGISTRY
from heli_core.spec import upgrade

from .core.config import Settings
from .db import ACTIVE_STATUSES
from .jobs import JobConflict, JobManager, JobNotFound, NotYours, QueueFull
from .campaign_schemas import AlgorithmProgress, CampaignCreate, CampaignPublic, CampaignRun
from .schemas import JobPublic
from .validation import domain_error, invalid, spec_limits

log = logging.getLogger("helitune.campaigns")
PROGRESS_INTERVAL = 0.25  # [s] progress-only campaign messages on its stream, at most this often
NO_RESULT = ("failed", "cancelled", "interrupted")


class CampaignNotFound(JobNotFound):
    def __init__(self, campaign_id: int) -> None:
        LookupError.__init__(self, f"campaign {campaign_id} not found")


# --------------------------------------------------------------------------- validation


def normalize_campaign(body: CampaignCreate, settings: Settings) -> tuple[CampaignConfig, dict[str, dict[str, Any]]]:
    """The campaign as it will run (CampaignConfig, seed drawn) and each algorithm's job spec
    (CampaignConfig.spec, seed 0 until a run gets its own): heli_core's checks, each FieldError a
    422 at its own loc, every job limit of POST /api/jobs (SpecLimits) for each algorithm; then the
    campaign's evaluation bound. Hyperparameters of an algorithm the campaign does not run are
    refused (a typo in the algorithms must not pass silently with its settings unused)."""
    chosen = {name.strip().lower() for name in body.algorithms}
    for name in body.hyperparameters:  # (a name no algorithm has is CampaignConfig's 422)
        if name.strip().lower() in REGISTRY and name.strip().lower() not in chosen:
            raise invalid(("hyperparameters", name), f"hyperparameters: {name!r} is not one of this campaign's algorithms "
                                                     f"({', '.join(sorted(chosen))}); drop its settings or add it")
    try:
        config = CampaignConfig(
            runs=body.runs, iterations=body.iterations, population=body.population,
            seed=body.seed if body.seed is not None else secrets.randbits(32),
            algorithms=tuple(dict.fromkeys(name.strip().lower() for name in body.algorithms)),
            bound_policy=body.bound_policy, cost=body.cost.to_spec(), options=body.options,
            hyperparameters=body.hyperparameters, profile=body.profile, racing=body.racing)
        limits = spec_limits(settings)
        requests = {algorithm: config.spec(algorithm, limits=limits).to_dict() for algorithm in config.algorithms}
    except FieldError as exc:
        raise domain_error(exc) from None
    total = config.runs * len(config.algorithms) * config.iterations * config.population
    if total > settings.max_campaign_evaluations:
        raise invalid(("runs",), f"runs x algorithms x iterations x population = {total:.3g} candidate evaluations "
                                 f"exceeds HELITUNE_MAX_CAMPAIGN_EVALUATIONS = {settings.max_campaign_evaluations:.3g}; "
                                 f"use fewer runs, algorithms, iterations or a smaller population")
    cpu_hours = work_cpu_seconds(config) / 3600
    if cpu_hours > settings.max_campaign_cpu_hours:
        raise invalid(("runs",), f"the campaign's simulations would take about {cpu_hours:,.0f} CPU hours "
                                 f"({cpu_hours / 24:,.1f} CPU days, every candidate flying its whole time), above "
                                 f"HELITUNE_MAX_CAMPAIGN_CPU_HOURS = {settings.max_campaign_cpu_hours:g}; use fewer runs, "
                                 f"algorithms, iterations, a smaller population or a shorter t_final")
    return config, requests


# --------------------------------------------------------------------------- the manager


def _when(value: float | None) -> datetime | None:
    return None if value is None else datetime.fromtimestamp(value, timezone.utc)


class CampaignManager:
    """Creates campaigns, feeds their runs to the JobManager as jobs, answers and streams them."""

    def __init__(self, jobs: JobManager, settings: Settings) -> None:
        self.jobs = jobs
        self.settings = settings
        self._subscribers: dict[int, set[asyncio.Queue]] = defaultdict(set)
        self._sent: dict[int, float] = {}
        self._reports: dict[int, tuple[tuple, dict[str, Any]]] = {}  # campaign -> (completed job ids, report)
        self._report_locks: dict[int, threading.Lock] = defaultdict(threading.Lock)

    @property
    def db(self):
        return self.jobs.db

    def start(self) -> None:
        """After JobManager.start (its jobs recovered): top up every running campaign."""
        self.jobs.listeners.append(self._on_job)
        for row in self.db.campaigns_with_status("running"):
            self._advance(row["id"])

    def stop(self) -> None:
        for queue in (q for qs in self._subscribers.values() for q in qs):
            queue.put_nowait(None)

    # -- requests -----------------------------------------------------------------------

    def create(self, config: CampaignConfig, requests: dict[str, dict[str, Any]], label: str | None,
               client: str | None, owner: str | None = None) -> CampaignPublic:
        if client is not None:
            active = sum(row["client"] == client for row in self.db.campaigns_with_status("running"))
            if active >= self.settings.client_max_active_campaigns:
                raise QueueFull(f"this client has {active} running campaigns (HELITUNE_CLIENT_MAX_ACTIVE_CAMPAIGNS); "
                                f"wait for one to end or cancel one")
            if self.db.count_active(client) >= self.settings.client_max_active_jobs:
                raise QueueFull("this client has HELITUNE_CLIENT_MAX_ACTIVE_JOBS queued or running jobs: no room "
                                "for a campaign's first run")
        if self.db.count_status("queued") >= self.settings.max_queued:
            raise QueueFull("the queue is full (HELITUNE_MAX_QUEUED): no room for a campaign's first run")
        row = self.db.create_campaign(config.to_dict(), requests, len(config.planned()), time.time(), label, client,
                                      owner)
        self._advance(row["id"])
        return self.get(row["id"])

    def get(self, campaign_id: int) -> CampaignPublic:
        row = self.db.get_campaign(campaign_id)
        if row is None:
            raise CampaignNotFound(campaign_id)
        return self._public(row)

    def page(self, offset: int, limit: int) -> tuple[list[CampaignPublic], int]:
        rows, total = self.db.list_campaigns(offset, limit)
        return [self._public(row) for row in rows], total

    def cancel(self, campaign_id: int, may_change: Callable[[str | None], bool] | None = None) -> CampaignPublic:
        """No more runs; the queued and running ones are cancelled (the finished ones stay).
        `may_change(owner)` must allow it (else NotYours); None: the service itself."""
        row = self.db.get_campaign(campaign_id)
        if row is None:
            raise CampaignNotFound(campaign_id)
        if may_change is not None and not may_change(row["owner"]):
            raise NotYours(f"campaign {campaign_id} was started by another client: only it, or the holder of "
                           f"HELITUNE_ADMIN_TOKEN, may cancel it")
        if row["status"] != "running":
            raise JobConflict(f"campaign {campaign_id} is already {row['status']}")
        runs = self.db.campaign_runs(campaign_id)
        done = sum(r["status"] == "completed" for r in runs)
        self.db.update_campaign(campaign_id, cancel_requested=1, status="cancelled", finished_at=time.time(),
                                message=f"cancelled with {done} of {row['planned']} runs completed")
        for run in runs:
            if run["status"] in ACTIVE_STATUSES:
                try:
                    self.jobs.cancel(run["id"])
                except (JobConflict, JobNotFound):
                    pass
        campaign = self.get(campaign_id)
        self._publish(campaign, final=True)
        return campaign

    def config_of(self, campaign_id: int) -> CampaignConfig:
        row = self.db.get_campaign(campaign_id)
        if row is None:
            raise CampaignNotFound(campaign_id)
        return CampaignConfig.from_dict(json.loads(row["config"]))

    def records(self, campaign_id: int) -> dict[tuple[str, int], dict[str, Any]]:
        """The completed runs as `helitune campaign`'s run files hold them."""
        config = self.config_of(campaign_id)
        out = {}
        for row in self.db.campaign_runs(campaign_id):
            if row["status"] != "completed" or row["best_params"] is None:
                continue
            params = json.loads(row["best_params"])  # as found: a solver may leave the limits vector_from_dict checks
            result = {"best_cost": row["best_cost"], "best_x": [params[name] for name in PARAM_NAMES],
                      "nfev": row["nfev"], "nit": row["iteration"], "elapsed": row["elapsed"],
                      "message": row["message"], "nraced": row["nraced"]}
            out[(row["run_algorithm"], row["run_index"])] = run_record(
                config, row["run_algorithm"], row["run_index"], result, self.db.history(row["id"]))
        return out

    def report(self, campaign_id: int) -> dict[str, Any]:
        """{"tables", "markdown", "html"} of the completed runs (cached until another run completes).
        Slow (it simulates every best): call it off the event loop."""
        with self._report_locks[campaign_id]:
            row = self.db.get_campaign(campaign_id)
            if row is None:
                raise CampaignNotFound(campaign_id)
            runs = self.db.campaign_runs(campaign_id)
            key = (row["status"], tuple(r["id"] for r in runs if r["status"] == "completed"))
            cached = self._reports.get(campaign_id)
            if cached is not None and cached[0] == key:
                return cached[1]
            records = self.records(campaign_id)
            if not records:
                raise JobConflict(f"campaign {campaign_id} has no completed run yet")
            note = (f"Service campaign {campaign_id} ({row['status']}): {len(records)} of {row['planned']} "
                    f"runs completed.")
            config = self.config_of(campaign_id)
            report = render_campaign_report(config, records, note) | {"fig8_band": convergence_bands(config, records)}
            self._reports[campaign_id] = (key, report)
            return report

    # -- streams ------------------------------------------------------------------------

    def subscribe(self, campaign_id: int) -> asyncio.Queue:
        queue: asyncio.Queue = asyncio.Queue()
        self._subscribers[campaign_id].add(queue)
        return queue

    def unsubscribe(self, queue: asyncio.Queue, campaign_id: int) -> None:
        subscribers = self._subscribers.get(campaign_id)
        if subscribers is not None:
            subscribers.discard(queue)
            if not subscribers:
                del self._subscribers[campaign_id]

    def _publish(self, campaign: CampaignPublic, final: bool = False) -> None:
        message = {"type": "final" if final else "campaign", "campaign": campaign.model_dump(mode="json")}
        for queue in self._subscribers.get(campaign.id, ()):
            queue.put_nowait(message)

    # -- feeding runs -------------------------------------------------------------------

    def _on_job(self, job: JobPublic, final: bool) -> None:
        campaign_id = self.db.campaign_of_job(job.id)
        if campaign_id is None:
            return
        if final:
            self._advance(campaign_id)
        elif campaign_id in self._subscribers:
            now = time.monotonic()
            if now - self._sent.get(campaign_id, -math.inf) >= PROGRESS_INTERVAL:
                self._sent[campaign_id] = now
                self._publish(self.get(campaign_id))

    def _advance(self, campaign_id: int) -> None:
        """Create the next runs' jobs up to the campaign's share; end the campaign when every run has."""
        row = self.db.get_campaign(campaign_id)
        if row is None or row["status"] != "running":
            return
        config = CampaignConfig.from_dict(json.loads(row["config"]))
        requests = {alg: upgrade(request) for alg, request in json.loads(row["job_requests"]).items()}
        runs = self.db.campaign_runs(campaign_id)
        created = {(r["run_algorithm"], r["run_index"]) for r in runs}
        active = sum(r["status"] in ACTIVE_STATUSES for r in runs)
        for alg, run in config.planned():
            if active >= self.settings.campaign_max_active_jobs or self.jobs.stopping():
                break
            if (alg, run) in created:
                continue
            seed = config.run_seed(alg, run)
            request = requests[alg] | {"seed": seed}
            try:
                self.jobs.submit(request, row["client"], on_created=lambda job_id, alg=alg, run=run, seed=seed:
                                 self.db.add_campaign_run(campaign_id, alg, run, seed, job_id),
                                 label=f"campaign {campaign_id}: {alg} run {run}", owner=row["owner"])
            except QueueFull as exc:  # the queue or the client is full: the next job end tries again
                log.info("campaign %d waits: %s", campaign_id, exc)
                break
            except RuntimeError:  # the executor is stopping: the next start goes on
                break
            active += 1
            created.add((alg, run))
        runs = self.db.campaign_runs(campaign_id)
        if len(runs) == row["planned"] and not any(r["status"] in ACTIVE_STATUSES for r in runs):
            missing = [f"{r['run_algorithm']} run {r['run_index']} {r['status']}" for r in runs
                       if r["status"] != "completed"]
            self.db.update_campaign(campaign_id, status="failed" if missing else "completed", finished_at=time.time(),
                                    message=(f"{len(missing)} of {row['planned']} runs ended without a result: "
                                             + ", ".join(missing)) if missing else
                                    f"all {row['planned']} runs completed")
            self._publish(self.get(campaign_id), final=True)
        else:
            self._publish(self.get(campaign_id))

    # -- views --------------------------------------------------------------------------

    def _public(self, row: Any) -> CampaignPublic:
        config = CampaignConfig.from_dict(json.loads(row["config"]))
        runs = self.db.campaign_runs(row["id"])
        by_alg: dict[str, list[Any]] = {alg: [] for alg in config.algorithms}
        for r in runs:
            by_alg.setdefault(r["run_algorithm"], []).append(r)
        algorithms = [self._algorithm_progress(config, alg, rows) for alg, rows in by_alg.items()]
        done = sum(a.completed for a in algorithms)
        return CampaignPublic(
            id=row["id"], label=row["label"], status=row["status"], config=config.to_dict(),
            cost=config.cost_description, created_at=_when(row["created_at"]), finished_at=_when(row["finished_at"]),
            cancel_requested=bool(row["cancel_requested"]), message=row["message"], planned=row["planned"],
            completed=done, active=sum(a.running + a.queued for a in algorithms),
            failed=sum(a.failed for a in algorithms),
            progress=sum(r["iteration"] for r in runs) / (row["planned"] * config.iterations),
            algorithms=algorithms,
            runs=[CampaignRun(algorithm=r["run_algorithm"], run=r["run_index"], seed=int(r["run_seed"]),
                              job_id=r["id"], status=r["status"], iteration=r["iteration"], best_cost=r["best_cost"])
                  for r in runs])

    @staticmethod
    def _algorithm_progress(config: CampaignConfig, alg: str, rows: list[Any]) -> AlgorithmProgress:
        completed = sorted((r for r in rows if r["status"] == "completed"), key=lambda r: r["run_index"])
        costs = [r["best_cost"] for r in completed]
        stats = summary(costs)
        best = min(completed, key=lambda r: r["best_cost"]) if completed else None

        def finite(value: float) -> float | None:
            return value if math.isfinite(value) else None

        return AlgorithmProgress(
            algorithm=alg, label=algorithm_label(alg), planned=config.runs, completed=len(completed),
            running=sum(r["status"] == "running" for r in rows), queued=sum(r["status"] == "queued" for r in rows),
            failed=sum(r["status"] in NO_RESULT for r in rows),
            progress=sum(r["iteration"] for r in rows) / (config.runs * config.iterations),
            final_costs=costs, best=finite(stats["best"]), mean=finite(stats["mean"]),
            median=finite(stats["median"]), std=finite(stats["std"]), worst=finite(stats["worst"]),
            best_run=best["run_index"] if best else None, best_job_id=best["id"] if best else None)
