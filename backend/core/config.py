"""The service's one configuration object, read from HELITUNE_* environment variables."""

from __future__ import annotations

import ipaddress
import os
from pathlib import Path

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from ..db import MAX_EVALUATIONS_PER_JOB

REPO_ROOT = Path(__file__).resolve().parents[2]
MAX_SQLITE_INT = 2**63 - 1


LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
WILDCARD_HOSTS = ("0.0.0.0", "::", "")


class ExposureError(ValueError):
    """The settings would expose the service without access control."""


def is_loopback(host: str) -> bool:
    host = host.strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _cores() -> int:
    return os.cpu_count() or 1


class Settings(BaseSettings):
    """Every knob of the service; `HELITUNE_<NAME>` overrides `<name>` (e.g. HELITUNE_PORT=9000)."""

    model_config = SettingsConfigDict(env_prefix="HELITUNE_", extra="ignore", frozen=True)

    host: str = Field("127.0.0.1", description="interface uvicorn binds")
    port: int = Field(8000, ge=0, le=65535)
    database: Path = Field(Path("data/helitune.sqlite3"),
                           description="SQLite file (created with its folder); relative to the working dir")
    workers: int = Field(default_factory=_cores, ge=1, le=64, description="worker processes for jobs")
    dask_scheduler: str | None = Field(
        None, description="address of a Dask scheduler (tcp://host:8786): jobs run on that cluster's "
                          "workers instead of local worker processes (then `workers` is unused)")
    max_queued: int = Field(100, ge=1, le=100_000, description="jobs waiting for a worker beyond which POST gets 429")
    max_iterations: int = Field(2000, ge=1, le=1_000_000)
    max_population: int = Field(200, ge=2, le=100_000)
    max_evaluations_per_job: int = Field(
        MAX_EVALUATIONS_PER_JOB, ge=0, le=10_000_000,
        description="evaluated candidates kept per job for GET /api/jobs/{id}/evaluations (the first ones); "
                    "0 keeps none")
    max_job_steps: float = Field(
        2e10, gt=0,
        description="bound on the work of one job: iterations x population x integration steps "
                    "(x4 when robust, x3 with step_check); 2000 x 200 at the default 20 s / 2 ms is 4e9")
    max_body_bytes: int = Field(1 << 20, ge=1024, description="request bodies above this get 413")
    max_simulate_points: int = Field(20_000, ge=2, le=1_000_000)
    max_simulate_steps: int = Field(
        200_000, ge=1,
        description="t_final / dt bound for POST /api/simulate (each step is recorded in memory)")
    simulate_concurrency: int = Field(2, ge=1, le=64, description="simulations run at once; more wait")
    max_robustness_draws: int = Field(
        200, ge=1, le=10_000, description="draws one POST /api/robustness may ask for (each a full simulation); "
                                          "one sweep runs at a time, others wait")
    checkpoint_seconds: float = Field(
        5.0, ge=0, description="a running job saves the solver state at most this often (0: every iteration)")
    cancel_grace_seconds: float = Field(
        30.0, gt=0, description="a worker that has not honoured a cancel by then is terminated")
    shutdown_seconds: float = Field(
        10.0, gt=0, description="on shutdown, how long running jobs get to save a final checkpoint")
    resume: bool = Field(True, description="resume jobs left running by a stopped service (else: interrupted)")
    worker_nice: int = Field(10, ge=0, le=19, description="niceness of worker processes, so the API stays responsive")
    frontend_dir: Path = Field(REPO_ROOT / "frontend", description="static dashboard served at /")
    viser_port: int = Field(8080, ge=0, le=65535)
    viewer_enabled: bool = True
    log_level: str = "info"
    # -- access (docs/API.md, "Access") --
    token: SecretStr | None = Field(
        None, description="shared secret every job, simulate, viewer and websocket request must carry "
                          "(Bearer header or the login cookie); required when host is not loopback")
    admin_token: SecretStr | None = Field(
        None, description="a second secret whose holder may cancel any client's job or campaign (others get 403 "
                          "on what they did not submit); it also passes wherever the token does; unset: no one may")
    allowed_hosts: list[str] | None = Field(
        None, description="Host headers accepted (TrustedHostMiddleware); default: the loopback names "
                          "and the bound host ('*' when bound to a wildcard address, where the token guards)")
    allowed_origins: list[str] = Field(
        default_factory=list, description="websocket Origins accepted besides the service's own")
    cors_origins: list[str] = Field(default_factory=list, description="CORS: origins allowed (none: closed)")
    cookie_secure: bool = Field(False, description="mark the login cookie Secure (behind HTTPS)")
    # -- fairness and slow clients --
    request_timeout_seconds: float = Field(
        30.0, gt=0, le=3600, description="a request's headers and body must arrive within this, else the "
                                         "connection is closed (backend.core.server)")
    max_connections: int = Field(1000, ge=1, description="open connections beyond which uvicorn answers 503")
    client_max_connections: int = Field(
        200, ge=1, description="open connections one client (its address; a trusted proxy's are not counted) may "
                               "hold; beyond, 503: one client's idle sockets cannot take them all")
    trusted_proxies: list[str] = Field(
        default_factory=list,
        description="addresses (or networks, 10.0.0.0/8) of reverse proxies whose X-Forwarded-For names the client; "
                    "default none: a client is the address it connects from, whatever headers it sends (the "
                    "per-client limits count it)")
    client_max_active_jobs: int = Field(
        20, ge=1, description="queued + running jobs one client (its address) may have; beyond: 429")
    client_max_websockets: int = Field(20, ge=1, description="websockets one client may hold open")
    client_simulate_rate: float = Field(
        20.0, gt=0, description="simulations per second one client may ask for (a burst of twice that)")
    max_attempts: int = Field(3, ge=1, le=100, description="a job whose worker dies runs at most this often")
    # -- campaigns (POST /api/campaigns): their runs are jobs under the limits above, plus these --
    max_campaign_evaluations: float = Field(
        1e7, gt=0, description="bound on a campaign's total work: runs x algorithms x iterations x population "
                               "candidate evaluations (the paper's 8 x 25 x 500 x 30 is 3e6)")
    max_campaign_cpu_hours: float = Field(
        72.0, gt=0, description="bound on a campaign's simulations in CPU hours, every candidate flying its whole "
                                "time (heli_core.campaign.estimate.work_cpu_seconds: plant steps x the kernel's "
                                "measured time a step); the paper-size rig study with the step check is about 30")
    campaign_max_active_jobs: int = Field(
        4, ge=1, le=10_000, description="jobs of one campaign queued or running at once; the next run's job is "
                                        "created when one ends (so a campaign never floods the queue)")
    client_max_active_campaigns: int = Field(4, ge=1, description="running campaigns one client may have; "
                                                                   "beyond: 429")

    @field_validator("token", "admin_token")
    @classmethod
    def _blank_token_is_none(cls, value: SecretStr | None) -> SecretStr | None:
        return None if value is None or not value.get_secret_value().strip() else value

    @model_validator(mode="after")
    def _admin_token_of_its_own(self) -> "Settings":
        """The admin token must not be the shared one: every token holder would be the admin."""
        if self.admin_token is not None and self.token is not None and \
                self.admin_token.get_secret_value() == self.token.get_secret_value():
            raise ValueError("admin_token: HELITUNE_ADMIN_TOKEN must differ from HELITUNE_TOKEN "
                             "(else every holder of the shared token may cancel anyone's jobs)")
        return self

    @field_validator("allowed_hosts", "allowed_origins", "cors_origins", "trusted_proxies", mode="before")
    @classmethod
    def _comma_list(cls, value: object) -> object:
        """HELITUNE_ALLOWED_HOSTS=a.example,b.example as well as a JSON list."""
        if isinstance(value, str):
            text = value.strip()
            if text.startswith("["):
                return value
            return [part.strip() for part in text.split(",") if part.strip()]
        return value

    @field_validator("trusted_proxies")
    @classmethod
    def _proxy_addresses(cls, value: list[str]) -> list[str]:
        """Each an IP address or network: a typo must not silently trust nobody (or everybody)."""
        for entry in value:
            if entry == "*":
                raise ValueError("trusted_proxies: '*' would let every client name itself; list the proxies")
            try:
                ipaddress.ip_network(entry)  # as uvicorn reads it (an address, or a network with its host bits 0)
            except ValueError:
                raise ValueError(f"trusted_proxies: {entry!r} is not an IP address or network") from None
        return value

    @field_validator("dask_scheduler")
    @classmethod
    def _blank_is_none(cls, value: str | None) -> str | None:
        return None if value is None else value.strip() or None  # HELITUNE_DASK_SCHEDULER="": local

    @property
    def loopback(self) -> bool:
        """True when uvicorn binds a loopback address only (nobody else can connect)."""
        return is_loopback(self.host)

    @property
    def trusted_hosts(self) -> list[str]:
        if self.allowed_hosts is not None:
            return self.allowed_hosts
        if self.host in WILDCARD_HOSTS:
            return ["*"]
        return sorted({*LOOPBACK_NAMES, self.host.strip("[]")})

    def check_exposure(self) -> None:
        """Refuse to serve beyond loopback without a token (raises ExposureError)."""
        if not self.loopback and self.token is None:
            raise ExposureError(
                f"HELITUNE_HOST={self.host} is not a loopback address and no HELITUNE_TOKEN is set: anyone "
                f"who reaches the port could run and cancel jobs. Set one, e.g. "
                f"HELITUNE_TOKEN=$(python -c 'import secrets; print(secrets.token_urlsafe(32))'), "
                f"or bind 127.0.0.1.")

    @property
    def numba_threads(self) -> int:
        """Numba threads per worker: the cores shared out among the workers."""
        return max(1, _cores() // self.workers)
