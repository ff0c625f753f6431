"""SQLite persistence (WAL): jobs, their requests, every iteration, checkpoints, results.

Only the service process writes (worker processes report to it), through one connection
guarded by a lock; writes are grouped with ``transaction()`` so a batch of worker messages
costs one commit. CHECK constraints keep a row well formed whatever the caller does.
"""

from __future__ import annotations

import json
import sqlite3
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

STATUSES = ("queued", "running", "completed", "failed", "cancelled", "interrupted")
ACTIVE_STATUSES = ("queued", "running")
TERMINAL_STATUSES = ("completed", "failed", "cancelled", "interrupted")
SCHEMA_VERSION = 6  # 2: jobs.attempts, jobs.client; 3: requests stored as OptimizationSpec (cost nested);
# 4: specs and campaigns stored before rig v2 name their profile "rig_v1" (heli_core.spec.upgrade);
# 5: exact racing: evaluations.raced, iterations.raced and mean_is_bound, jobs.nraced (0 on older rows)
# 6: jobs.owner and campaigns.owner (who submitted it, backend.api.security.caller_of; NULL on older rows)

_STATUS_LIST = ", ".join(f"'{s}'" for s in STATUSES)
SCHEMA = f"""
CREATE TABLE IF NOT EXISTS jobs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    label TEXT CHECK (label IS NULL OR length(label) <= 200),
    status TEXT NOT NULL CHECK (status IN ({_STATUS_LIST})),
    request TEXT NOT NULL CHECK (json_valid(request)),
    iterations INTEGER NOT NULL CHECK (iterations >= 1),
    iteration INTEGER NOT NULL DEFAULT 0 CHECK (iteration >= 0 AND iteration <= iterations),
    best_cost REAL,
    best_params TEXT CHECK (best_params IS NULL OR json_valid(best_params)),
    nfev INTEGER NOT NULL DEFAULT 0 CHECK (nfev >= 0),
    elapsed REAL,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    error TEXT,
    message TEXT,
    worker_pid INTEGER,
    cancel_requested INTEGER NOT NULL DEFAULT 0 CHECK (cancel_requested IN (0, 1)),
    resumed_from INTEGER,
    attempts TEXT NOT NULL DEFAULT '[]' CHECK (json_valid(attempts)),
    client TEXT,
    nraced INTEGER NOT NULL DEFAULT 0 CHECK (nraced >= 0),
    owner TEXT CHECK (owner IS NULL OR length(owner) <= 100)
);
CREATE INDEX IF NOT EXISTS jobs_by_status ON jobs (status, id);
CREATE TABLE IF NOT EXISTS iterations (
    job_id INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    iteration INTEGER NOT NULL CHECK (iteration >= 1),
    best_cost REAL NOT NULL,
    mean_cost REAL NOT NULL,
    nfev INTEGER NOT NULL CHECK (nfev >= 0),
    elapsed REAL NOT NULL,
    t REAL NOT NULL,
    raced INTEGER NOT NULL DEFAULT 0 CHECK (raced >= 0),
    mean_is_bound INTEGER NOT NULL DEFAULT 0 CHECK (mean_is_bound IN (0, 1)),
    PRIMARY KEY (job_id, iteration)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS checkpoints (
    job_id INTEGER PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
    iteration INTEGER NOT NULL CHECK (iteration >= 0),
    state BLOB NOT NULL,
    saved_at REAL NOT NULL
);
"""

JOB_COLUMNS = frozenset({
    "label", "status", "iteration", "best_cost", "best_params", "nfev", "elapsed", "started_at",
    "finished_at", "error", "message", "worker_pid", "cancel_requested", "resumed_from", "attempts", "nraced",
})


def _specs_from_requests(conn: sqlite3.Connection) -> None:
    """Every job's request becomes its OptimizationSpec dict at today's SPEC_VERSION, and every
    campaign's config (CampaignConfig.FORMAT) and per-algorithm job requests likewise: version 2 -> 3
    nests the cost fields under "cost" (the label only in its column), 3 -> 4 renames the profile
    "rig" of before rig v2 to "rig_v1". Values are kept as they were (json without float round-off:
    the seeds above 2**63 stay exact)."""
    from heli_core.campaign.config import upgrade_config
    from heli_core.spec import upgrade

    jobs = conn.execute("SELECT id, request FROM jobs").fetchall()
    for job_id, request in jobs:
        conn.execute("UPDATE jobs SET request = ? WHERE id = ?", (json.dumps(upgrade(json.loads(request))), job_id))
    if conn.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'campaigns'").fetchone():
        for campaign_id, config, requests in conn.execute("SELECT id, config, job_requests FROM campaigns").fetchall():
            specs = {alg: upgrade(request) for alg, request in json.loads(requests).items()}
            conn.execute("UPDATE campaigns SET config = ?, job_requests = ? WHERE id = ?",
                         (json.dumps(upgrade_config(json.loads(config))), json.dumps(specs), campaign_id))


RACING_COLUMNS = {  # schema 5; a table an older file lacks is created whole afterwards (IF NOT EXISTS)
    "jobs": ["nraced INTEGER NOT NULL DEFAULT 0 CHECK (nraced >= 0)"],
    "iterations": ["raced INTEGER NOT NULL DEFAULT 0 CHECK (raced >= 0)",
                   "mean_is_bound INTEGER NOT NULL DEFAULT 0 CHECK (mean_is_bound IN (0, 1))"],
    "evaluations": ["raced INTEGER NOT NULL DEFAULT 0 CHECK (raced IN (0, 1))"],
}


def _add_columns(conn: sqlite3.Connection, columns: dict[str, list[str]]) -> None:
    """Each table's new columns, on the tables the file has (a missing one is created whole later)."""
    for table, definitions in columns.items():
        if conn.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", (table,)).fetchone():
            for column in definitions:
                conn.execute(f"ALTER TABLE {table} ADD COLUMN {column}")


def _racing_columns(conn: sqlite3.Connection) -> None:
    """The racing columns on the tables the file has: a row stored before racing was not raced
    (no optimizer raced then), so every one reads 0."""
    _add_columns(conn, RACING_COLUMNS)


OWNER_COLUMN = "owner TEXT CHECK (owner IS NULL OR length(owner) <= 100)"


def _owner_columns(conn: sqlite3.Connection) -> None:
    """Who submitted a job or campaign; a row stored before ownership has none (NULL: anyone may
    cancel it, as anyone could when it was submitted)."""
    _add_columns(conn, {"jobs": [OWNER_COLUMN], "campaigns": [OWNER_COLUMN]})


# from version n to n + 1: SQL statements, or a function of the connection (inside the transaction)
MIGRATIONS: dict[int, list[str | Callable[[sqlite3.Connection], None]]] = {
    1: ["ALTER TABLE jobs ADD COLUMN attempts TEXT NOT NULL DEFAULT '[]' CHECK (json_valid(attempts))",
        "ALTER TABLE jobs ADD COLUMN client TEXT"],
    2: [_specs_from_requests],
    3: [_specs_from_requests],
    4: [_racing_columns],
    5: [_owner_columns],
}
# raced: the iteration's evaluations that stopped early; mean_is_bound: mean_cost counts one (a lower bound)
HISTORY_COLUMNS = ("iteration", "best_cost", "mean_cost", "nfev", "elapsed", "t", "raced", "mean_is_bound")
HISTORY_DEFAULTS = {"raced": 0, "mean_is_bound": False}  # what a report from before racing means

# -- campaigns (issue 14): a self-contained block, created on every start (IF NOT EXISTS), so an
# older file gains the tables without a version step. A campaign's runs are ordinary jobs; the
# campaign_runs row ties (algorithm, run) to its job. Pruning never deletes a campaign's jobs.
CAMPAIGN_STATUSES = ("running", "completed", "failed", "cancelled")
_CAMPAIGN_STATUS_LIST = ", ".join(f"'{s}'" for s in CAMPAIGN_STATUSES)
CAMPAIGN_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS campaigns (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    label TEXT CHECK (label IS NULL OR length(label) <= 200),
    status TEXT NOT NULL CHECK (status IN ({_CAMPAIGN_STATUS_LIST})),
    config TEXT NOT NULL CHECK (json_valid(config)),
    job_requests TEXT NOT NULL CHECK (json_valid(job_requests)),
    planned INTEGER NOT NULL CHECK (planned >= 1),
    created_at REAL NOT NULL,
    finished_at REAL,
    cancel_requested INTEGER NOT NULL DEFAULT 0 CHECK (cancel_requested IN (0, 1)),
    client TEXT,
    message TEXT,
    owner TEXT CHECK (owner IS NULL OR length(owner) <= 100)
);
CREATE TABLE IF NOT EXISTS campaign_runs (
    campaign_id INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
    algorithm TEXT NOT NULL,
    run INTEGER NOT NULL CHECK (run >= 0),
    seed TEXT NOT NULL,
    job_id INTEGER NOT NULL UNIQUE REFERENCES jobs (id),
    PRIMARY KEY (campaign_id, algorithm, run)
) WITHOUT ROWID;
"""
CAMPAIGN_COLUMNS = frozenset({"label", "status", "finished_at", "cancel_requested", "message"})
# ---- every evaluated candidate of a job (issue 15's analysis views): a table of its own,
# created if missing (no schema version step: older files simply gain it; its raced column came
# with schema 5: 1 says the cost is a lower bound, the candidate raced). Parameters are 25
# float32 in a BLOB (100 bytes a candidate); at most MAX_EVALUATIONS_PER_JOB rows per job, the
# first ones evaluated (the API reports how many were evaluated beside how many are kept).
EVALUATIONS_SCHEMA = """
CREATE TABLE IF NOT EXISTS evaluations (
    job_id INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    seq INTEGER NOT NULL CHECK (seq >= 0),
    iteration INTEGER NOT NULL CHECK (iteration >= 1),
    cost REAL NOT NULL,
    params BLOB NOT NULL,
    raced INTEGER NOT NULL DEFAULT 0 CHECK (raced IN (0, 1)),
    PRIMARY KEY (job_id, seq)
) WITHOUT ROWID
"""
MAX_EVALUATIONS_PER_JOB = 50_000  # 5 MB a job; the paper's 30 x 500 is 15 000
# ---- a finished job's parameter importance (GET /api/jobs/{id}/importance), computed once: its kept
# evaluations no longer change. A table of its own, created if missing (no schema version step).
IMPORTANCE_SCHEMA = """
CREATE TABLE IF NOT EXISTS importance (
    job_id INTEGER PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
    stored INTEGER NOT NULL,
    result TEXT NOT NULL
)
"""


class Evaluations(NamedTuple):
    """A job's kept candidates, in the order evaluated. ``raced[k]``: cost[k] is a lower bound (the
    candidate stopped early, exact racing), not its cost."""

    iteration: np.ndarray  # (n,) int
    cost: np.ndarray  # (n,)
    params: np.ndarray  # (n, 25) float32
    raced: np.ndarray  # (n,) bool


class Database:
    """The service's store; every method is safe to call from any thread of the service."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if str(path) != ":memory:":
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._conn = sqlite3.connect(str(path), check_same_thread=False, isolation_level=None)
        self._conn.row_factory = sqlite3.Row
        self._lock = threading.RLock()
        self._depth = 0
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=NORMAL")
        self._conn.execute("PRAGMA foreign_keys=ON")
        self._conn.execute("PRAGMA busy_timeout=5000")
        version = self._conn.execute("PRAGMA user_version").fetchone()[0]
        if not 0 <= version <= SCHEMA_VERSION:
            raise RuntimeError(f"{self.path}: schema version {version}, this service knows {SCHEMA_VERSION}")
        with self.transaction():
            for step in range(version or SCHEMA_VERSION, SCHEMA_VERSION):  # an older file: migrate in place
                for statement in MIGRATIONS[step]:
                    if callable(statement):
                        statement(self._conn)
                    else:
                        self._conn.execute(statement)
            for statement in (SCHEMA + CAMPAIGN_SCHEMA).split(";"):
                if statement.strip():
                    self._conn.execute(statement)
            self._conn.execute(EVALUATIONS_SCHEMA)
            self._conn.execute(IMPORTANCE_SCHEMA)
            self._conn.execute(f"PRAGMA user_version={SCHEMA_VERSION}")

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """One commit for everything inside (re-entrant: the outermost block commits)."""
        with self._lock:
            if self._depth == 0:
                self._conn.execute("BEGIN IMMEDIATE")
            self._depth += 1
            try:
                yield self._conn
            except BaseException:
                self._depth -= 1
                if self._depth == 0:
                    self._conn.execute("ROLLBACK")
                raise
            self._depth -= 1
            if self._depth == 0:
                self._conn.execute("COMMIT")

    @contextmanager
    def savepoint(self) -> Iterator[None]:
        """Inside a transaction: undo only this block if it raises."""
        with self.transaction() as conn:
            conn.execute("SAVEPOINT item")
            try:
                yield
            except BaseException:
                conn.execute("ROLLBACK TO item")
                conn.execute("RELEASE item")
                raise
            conn.execute("RELEASE item")

    def _query(self, sql: str, args: Sequence[Any] = ()) -> list[sqlite3.Row]:
        with self._lock:
            return self._conn.execute(sql, args).fetchall()

    # -- jobs ------------------------------------------------------------------------

    def create_job(self, request: Mapping[str, Any], created_at: float, client: str | None = None,
                   label: str | None = None, owner: str | None = None) -> sqlite3.Row:
        """Store a job: its spec (OptimizationSpec.to_dict) as is, queued."""
        with self.transaction() as conn:
            cursor = conn.execute(
                "INSERT INTO jobs (label, status, request, iterations, created_at, client, owner) "
                "VALUES (?, 'queued', ?, ?, ?, ?, ?)",
                (label, json.dumps(request, allow_nan=False), int(request["iterations"]), created_at,
                 client, owner),
            )
            return conn.execute("SELECT * FROM jobs WHERE id = ?", (cursor.lastrowid,)).fetchone()

    def get_job(self, job_id: int) -> sqlite3.Row | None:
        rows = self._query("SELECT * FROM jobs WHERE id = ?", (job_id,))
        return rows[0] if rows else None

    def list_jobs(self, statuses: Iterable[str] = (), offset: int = 0, limit: int = 50
                  ) -> tuple[list[sqlite3.Row], int]:
        """Newest first; `statuses` empty means all."""
        statuses = list(statuses)
        where = f"WHERE status IN ({', '.join('?' * len(statuses))})" if statuses else ""
        with self._lock:
            total = self._conn.execute(f"SELECT count(*) FROM jobs {where}", statuses).fetchone()[0]
            rows = self._conn.execute(f"SELECT * FROM jobs {where} ORDER BY id DESC LIMIT ? OFFSET ?",
                                      [*statuses, limit, offset]).fetchall()
        return rows, total

    def jobs_with_status(self, *statuses: str) -> list[sqlite3.Row]:
        """Oldest first (the order they were submitted in)."""
        return self._query(f"SELECT * FROM jobs WHERE status IN ({', '.join('?' * len(statuses))}) ORDER BY id",
                           statuses)

    def count_active(self, client: str) -> int:
        """Queued and running jobs submitted by `client`."""
        return self._query("SELECT count(*) FROM jobs WHERE client = ? AND status IN ('queued', 'running')",
                           (client,))[0][0]

    def count_status(self, status: str) -> int:
        return self._query("SELECT count(*) FROM jobs WHERE status = ?", (status,))[0][0]

    def update_job(self, job_id: int, **values: Any) -> None:
        unknown = set(values) - JOB_COLUMNS
        if unknown:
            raise ValueError(f"not a job column: {sorted(unknown)}")
        for name in ("best_params", "attempts"):
            if name in values and values[name] is not None:
                values[name] = json.dumps(values[name], allow_nan=False)
        assignments = ", ".join(f"{name} = ?" for name in values)
        with self.transaction() as conn:
            conn.execute(f"UPDATE jobs SET {assignments} WHERE id = ?", [*values.values(), job_id])

    # -- history ---------------------------------------------------------------------

    def add_iterations(self, job_id: int, items: Iterable[Mapping[str, Any]]) -> None:
        """Insert (or replace: a resumed run re-reports the same iterations) history rows; an item
        without raced or mean_is_bound (a report from before racing) was not raced."""
        with self.transaction() as conn:
            conn.executemany(
                f"INSERT OR REPLACE INTO iterations (job_id, {', '.join(HISTORY_COLUMNS)}) "
                f"VALUES (?, {', '.join('?' * len(HISTORY_COLUMNS))})",
                [(job_id, *(item[c] if c in item else HISTORY_DEFAULTS[c] for c in HISTORY_COLUMNS)) for item in items],
            )

    def history(self, job_id: int) -> list[dict[str, Any]]:
        """The iterations in order, as add_iterations took them (mean_is_bound a bool)."""
        rows = self._query(f"SELECT {', '.join(HISTORY_COLUMNS)} FROM iterations WHERE job_id = ? ORDER BY iteration",
                           (job_id,))
        return [dict(row) | {"mean_is_bound": bool(row["mean_is_bound"])} for row in rows]

    def add_evaluations(self, job_id: int, iteration: int, params: np.ndarray, costs: np.ndarray,
                        raced: np.ndarray | None = None, cap: int = MAX_EVALUATIONS_PER_JOB) -> int:
        """Keep one iteration's candidates ((n, 25) parameters, (n,) costs, (n,) raced flags: the
        cost a lower bound; None: none raced) while the job has fewer than `cap`; a resumed run's
        re-reported iteration replaces its rows. Returns how many were kept."""
        flags = np.zeros(len(costs), dtype=bool) if raced is None else np.asarray(raced, dtype=bool)
        if flags.shape != (len(costs),):
            raise ValueError(f"raced: one flag per cost ({len(costs)}), got shape {flags.shape}")
        with self.transaction() as conn:
            conn.execute("DELETE FROM evaluations WHERE job_id = ? AND iteration >= ?", (job_id, iteration))
            stored = conn.execute("SELECT COUNT(*) FROM evaluations WHERE job_id = ?", (job_id,)).fetchone()[0]
            room = max(0, cap - stored)
            rows = [(job_id, stored + k, iteration, float(c), np.asarray(x, dtype="<f4").tobytes(), int(r))
                    for k, (x, c, r) in enumerate(zip(params[:room], costs[:room], flags[:room]))]
            conn.executemany("INSERT INTO evaluations (job_id, seq, iteration, cost, params, raced) "
                             "VALUES (?, ?, ?, ?, ?, ?)", rows)
        return len(rows)

    def evaluations(self, job_id: int, limit: int | None = None) -> Evaluations:
        """(iterations (n,), costs (n,), parameters (n, 25) float32, raced (n,) bool) in the order
        evaluated; a raced cost is a lower bound."""
        rows = self._query("SELECT iteration, cost, params, raced FROM evaluations WHERE job_id = ? ORDER BY seq "
                           "LIMIT ?", (job_id, -1 if limit is None else limit))
        if not rows:
            return Evaluations(np.zeros(0, dtype=int), np.zeros(0), np.zeros((0, 0), dtype="<f4"),
                               np.zeros(0, dtype=bool))
        params = np.frombuffer(b"".join(r["params"] for r in rows), dtype="<f4").reshape(len(rows), -1)
        return Evaluations(np.array([r["iteration"] for r in rows]), np.array([r["cost"] for r in rows]), params,
                           np.array([bool(r["raced"]) for r in rows], dtype=bool))

    def importance(self, job_id: int) -> tuple[int, dict[str, Any]] | None:
        """(kept evaluations it was computed from, the result) of a finished job, or None."""
        rows = self._query("SELECT stored, result FROM importance WHERE job_id = ?", (job_id,))
        return (int(rows[0]["stored"]), json.loads(rows[0]["result"])) if rows else None

    def save_importance(self, job_id: int, stored: int, result: Mapping[str, Any]) -> None:
        with self.transaction() as conn:
            conn.execute("INSERT OR REPLACE INTO importance (job_id, stored, result) VALUES (?, ?, ?)",
                         (job_id, stored, json.dumps(result, allow_nan=False)))

    def truncate_history(self, job_id: int, after_iteration: int) -> None:
        with self.transaction() as conn:
            conn.execute("DELETE FROM iterations WHERE job_id = ? AND iteration > ?", (job_id, after_iteration))

    # -- checkpoints -----------------------------------------------------------------

    def save_checkpoint(self, job_id: int, iteration: int, state: bytes, saved_at: float) -> None:
        with self.transaction() as conn:
            conn.execute("INSERT OR REPLACE INTO checkpoints (job_id, iteration, state, saved_at) VALUES (?, ?, ?, ?)",
                         (job_id, iteration, state, saved_at))

    def load_checkpoint(self, job_id: int) -> tuple[int, bytes] | None:
        rows = self._query("SELECT iteration, state FROM checkpoints WHERE job_id = ?", (job_id,))
        return (rows[0]["iteration"], bytes(rows[0]["state"])) if rows else None

    def delete_checkpoint(self, job_id: int) -> None:
        with self.transaction() as conn:
            conn.execute("DELETE FROM checkpoints WHERE job_id = ?", (job_id,))

    # -- campaigns -------------------------------------------------------------------

    def create_campaign(self, config: Mapping[str, Any], job_requests: Mapping[str, Any], planned: int,
                        created_at: float, label: str | None = None, client: str | None = None,
                        owner: str | None = None) -> sqlite3.Row:
        """`config` is CampaignConfig.to_dict(); `job_requests` the normalized job request of each
        algorithm (seed and label set per run), so a restart with other limits creates the same runs."""
        with self.transaction() as conn:
            cursor = conn.execute(
                "INSERT INTO campaigns (label, status, config, job_requests, planned, created_at, client, owner) "
                "VALUES (?, 'running', ?, ?, ?, ?, ?, ?)",
                (label, json.dumps(config, allow_nan=False), json.dumps(job_requests, allow_nan=False), planned,
                 created_at, client, owner))
            return conn.execute("SELECT * FROM campaigns WHERE id = ?", (cursor.lastrowid,)).fetchone()

    def get_campaign(self, campaign_id: int) -> sqlite3.Row | None:
        rows = self._query("SELECT * FROM campaigns WHERE id = ?", (campaign_id,))
        return rows[0] if rows else None

    def list_campaigns(self, offset: int = 0, limit: int = 50) -> tuple[list[sqlite3.Row], int]:
        """Newest first."""
        with self._lock:
            total = self._conn.execute("SELECT count(*) FROM campaigns").fetchone()[0]
            rows = self._conn.execute("SELECT * FROM campaigns ORDER BY id DESC LIMIT ? OFFSET ?",
                                      (limit, offset)).fetchall()
        return rows, total

    def campaigns_with_status(self, *statuses: str) -> list[sqlite3.Row]:
        return self._query(f"SELECT * FROM campaigns WHERE status IN ({', '.join('?' * len(statuses))}) ORDER BY id",
                           statuses)

    def update_campaign(self, campaign_id: int, **values: Any) -> None:
        unknown = set(values) - CAMPAIGN_COLUMNS
        if unknown:
            raise ValueError(f"not a campaign column: {sorted(unknown)}")
        assignments = ", ".join(f"{name} = ?" for name in values)
        with self.transaction() as conn:
            conn.execute(f"UPDATE campaigns SET {assignments} WHERE id = ?", [*values.values(), campaign_id])

    def add_campaign_run(self, campaign_id: int, algorithm: str, run: int, seed: int, job_id: int) -> None:
        """The seed is stored as text: CampaignConfig.run_seed gives 64-bit seeds, beyond SQLite's integers."""
        with self.transaction() as conn:
            conn.execute("INSERT INTO campaign_runs (campaign_id, algorithm, run, seed, job_id) VALUES (?, ?, ?, ?, ?)",
                         (campaign_id, algorithm, run, str(seed), job_id))

    def campaign_runs(self, campaign_id: int) -> list[sqlite3.Row]:
        """Every run created so far with its job's row (columns of jobs, plus algorithm, run, seed)."""
        return self._query("SELECT jobs.*, r.algorithm AS run_algorithm, r.run AS run_index, r.seed AS run_seed "
                           "FROM campaign_runs AS r JOIN jobs ON jobs.id = r.job_id "
                           "WHERE r.campaign_id = ? ORDER BY r.run, r.algorithm", (campaign_id,))

    def campaign_of_job(self, job_id: int) -> int | None:
        rows = self._query("SELECT campaign_id FROM campaign_runs WHERE job_id = ?", (job_id,))
        return rows[0][0] if rows else None

    # -- maintenance -----------------------------------------------------------------

    def prune(self, before: float) -> int:
        """Delete finished jobs (with their history and checkpoints) that ended before `before`
        (seconds since the epoch); queued and running jobs are never touched."""
        with self.transaction() as conn:
            terminal = ", ".join(f"'{s}'" for s in TERMINAL_STATUSES)
            cursor = conn.execute(f"DELETE FROM jobs WHERE status IN ({terminal}) AND finished_at < ? "
                                  f"AND id NOT IN (SELECT job_id FROM campaign_runs)", (before,))
            return cursor.rowcount


def backup_file(source: str | Path, target: str | Path) -> int:
    """Copy the database at `source` to `target` with SQLite's online backup API: a consistent
    snapshot of what is committed, taken through a read-only connection (no write lock, so safe
    while the service writes); returns the jobs copied."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    reader = sqlite3.connect(f"file:{Path(source)}?mode=ro", uri=True)
    destination = sqlite3.connect(str(target))
    try:
        reader.backup(destination)
        return destination.execute("SELECT count(*) FROM jobs").fetchone()[0]
    finally:
        destination.close()
        reader.close()
