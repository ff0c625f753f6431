"""`helitune`: heli_core's commands (simulate, campaign) and `serve`, the service."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from heli_core.cli import add_core_commands, add_version_flag, run_guarded


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from .core.config import Settings
    from .core.server import uvicorn_options
    from .main import create_app

    overrides = {name: value for name in ("host", "port", "workers", "database", "dask_scheduler")
                 if (value := getattr(args, name)) is not None}
    settings = Settings(**overrides)
    where = f"jobs on the Dask cluster at {settings.dask_scheduler}" if settings.dask_scheduler \
        else f"{settings.workers} workers"
    app = create_app(settings)  # refuses to serve beyond loopback without a token
    print(f"HeliTune on http://{settings.host}:{settings.port}/ (database {settings.database}, {where})",
          flush=True)
    uvicorn.run(app, host=settings.host, port=settings.port, log_level=settings.log_level,
                **uvicorn_options(settings))
    return 0


def _when(text: str) -> float:
    """An ISO date or date-time (UTC unless it says otherwise) as seconds since the epoch."""
    from datetime import datetime, timezone

    try:
        moment = datetime.fromisoformat(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an ISO date (YYYY-MM-DD[THH:MM[:SS]]): {text!r}") from None
    return (moment if moment.tzinfo else moment.replace(tzinfo=timezone.utc)).timestamp()


def cmd_db(args: argparse.Namespace) -> int:
    from .core.config import Settings
    from .db import Database, backup_file

    path = Path(args.database) if args.database else Settings().database
    if not path.exists():
        raise ValueError(f"database: no such file {path} (HELITUNE_DATABASE or --database)")
    if args.db_command == "backup":
        copied = backup_file(path, args.path)
        print(f"backed up {path} to {args.path} ({copied} jobs)")
        return 0
    db = Database(path)
    try:
        removed = db.prune(args.before)
    finally:
        db.close()
    print(f"removed {removed} finished jobs that ended before {args.before:.0f} (epoch s) from {path}")
    return 0


def export_from_database(job_id: int, args: argparse.Namespace):
    """`helitune export --job N`: the job's best controller, read from the service's SQLite file
    (--database, else HELITUNE_DATABASE or the default), the refusals those of the API's."""
    from .core.config import Settings
    from .db import Database
    from .export import export_job
    from .jobs import JobConflict
    from .schemas import JobPublic

    path = Path(args.database) if args.database else Settings().database
    if not path.exists():
        raise ValueError(f"database: no such file {path} (HELITUNE_DATABASE or --database)")
    db = Database(path)
    try:
        row = db.get_job(job_id)
    finally:
        db.close()
    if row is None:
        raise ValueError(f"job: job {job_id} not found in {path}")
    try:
        return export_job(JobPublic.from_row(row), args.replay_seconds)
    except JobConflict as exc:
        raise ValueError(f"job: {exc}") from None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="helitune", description="HeliTune: tune a 3-DOF helicopter's "
                                                                  "fuzzy controller with metaheuristics.")
    add_version_flag(parser)
    sub = parser.add_subparsers(dest="command", required=True)
    add_core_commands(sub, job_exporter=export_from_database)
    serve = sub.add_parser("serve", help="run the service and the dashboard (settings: HELITUNE_* variables)")
    serve.add_argument("--host", help="interface to bind (HELITUNE_HOST, default 127.0.0.1)")
    serve.add_argument("--port", type=int, help="port (HELITUNE_PORT, default 8000)")
    serve.add_argument("--workers", type=int, help="worker processes (HELITUNE_WORKERS, default: the cores)")
    serve.add_argument("--database", help="SQLite file (HELITUNE_DATABASE, default data/helitune.sqlite3)")
    serve.add_argument("--scheduler", dest="dask_scheduler", metavar="tcp://host:8786",
                       help="run the jobs on this Dask cluster (HELITUNE_DASK_SCHEDULER; default: local workers)")
    serve.set_defaults(func=cmd_serve)
    db = sub.add_parser("db", help="maintain the service's SQLite file (safe while the service runs)")
    db.add_argument("--database", help="SQLite file (HELITUNE_DATABASE, default data/helitune.sqlite3)")
    db_sub = db.add_subparsers(dest="db_command", required=True)
    backup = db_sub.add_parser("backup", help="copy the database with SQLite's online backup API")
    backup.add_argument("path", help="the copy to write")
    prune = db_sub.add_parser("prune", help="delete finished jobs (with their history) that ended before DATE")
    prune.add_argument("--before", required=True, type=_when, metavar="DATE",
                       help="ISO date or date-time, UTC unless it has an offset (2026-01-31, 2026-01-31T12:00)")
    db.set_defaults(func=cmd_db)
    return parser


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    sys.exit(run_guarded(args.func, args))


if __name__ == "__main__":
    main()
