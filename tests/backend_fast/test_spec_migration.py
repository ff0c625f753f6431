"""Stored jobs and campaigns from before OptimizationSpec still load: a database made by main at
d0cfafa (tests/data/helitune_before_spec.sqlite: 7 jobs, one of them cancelled, and a campaign of
4 runs; what the service answered for each is in helitune_before_spec.json) is migrated in place
to schema 3, and every job and the campaign read back as they were answered then."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from backend.db import SCHEMA_VERSION, Database
from backend.executors.runner import build_solver
from backend.schemas import JobPublic
from heli_core.campaign import CampaignConfig
from heli_core.cost import COST_FIELD_NAMES
from heli_core.spec import SPEC_VERSION, OptimizationSpec

DATA = Path(__file__).resolve().parents[1] / "data"
RECORDED = json.loads((DATA / "helitune_before_spec.json").read_text())


@pytest.fixture
def migrated(tmp_path):
    path = tmp_path / "old.sqlite"
    shutil.copy(DATA / "helitune_before_spec.sqlite", path)
    db = Database(path)
    yield db
    db.close()


def _flat_to_spec(request: dict) -> dict:
    """What the old flat request says, in the spec's shape (written out here, not by heli_core); the
    profile "rig" of then is "rig_v1" today (rig v2 took the name)."""
    return {"algorithm": request["algorithm"], "iterations": request["iterations"],
            "population": request["population"], "seed": request["seed"],
            "hyperparameters": request["hyperparameters"], "options": request["options"],
            "profile": {"rig": "rig_v1"}.get(request["profile"], request["profile"]), "bound_policy": request["bound_policy"],
            "cost": {name: request[name] for name in COST_FIELD_NAMES}}


def test_the_old_file_is_at_schema_2_and_holds_flat_requests():
    import sqlite3

    with sqlite3.connect(DATA / "helitune_before_spec.sqlite") as conn:
        assert conn.execute("PRAGMA user_version").fetchone()[0] == 2 < SCHEMA_VERSION
        stored = [json.loads(r) for (r,) in conn.execute("SELECT request FROM jobs")]
    assert stored and all("cost" not in r and "robust" in r for r in stored)


def test_every_old_job_reads_back_as_the_service_answered_it(migrated):
    assert migrated._conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    assert len(RECORDED["jobs"]) == 7
    for job_id, answered in RECORDED["jobs"].items():
        row = migrated.get_job(int(job_id))
        stored = json.loads(row["request"])
        assert stored["spec_version"] == SPEC_VERSION and "label" not in stored and "robust" not in stored
        assert {k: v for k, v in stored.items() if k != "spec_version"} == _flat_to_spec(answered["request"])
        job = JobPublic.from_row(row)
        assert (job.label, job.status, job.cost, job.best_cost, job.iteration) == \
            (answered["label"], answered["status"], answered["cost"], answered["best_cost"], answered["iteration"])
        solver = build_solver(stored)  # a worker can still run (or resume) it
        assert solver.objective.cost.to_dict() == stored["cost"]


def test_the_old_campaign_reads_back_and_its_runs_get_specs(migrated):
    answered = RECORDED["campaign"]
    row = migrated.get_campaign(answered["id"])
    config = CampaignConfig.from_dict(json.loads(row["config"]))
    assert json.loads(row["config"])["format"] == 3
    assert config.cost_description == answered["cost"]
    old = answered["config"]
    assert config.cost.to_dict() == {name: old[name] for name in COST_FIELD_NAMES}
    assert (config.runs, config.seed, config.algorithms, config.hyperparameters) == \
        (old["runs"], old["seed"], tuple(old["algorithms"]), old["hyperparameters"])
    for alg, request in json.loads(row["job_requests"]).items():
        assert OptimizationSpec.from_dict(request) == config.spec(alg)
    # a run's job, with its 64-bit seed kept exactly
    for run in migrated.campaign_runs(answered["id"]):
        stored = json.loads(run["request"])
        assert stored["seed"] == config.run_seed(run["run_algorithm"], run["run_index"]) == int(run["run_seed"])


def test_opening_the_migrated_file_again_changes_nothing(migrated, tmp_path):
    before = [tuple(r) for r in migrated._conn.execute("SELECT id, request FROM jobs ORDER BY id")]
    path = migrated.path
    migrated.close()
    again = Database(path)
    assert [tuple(r) for r in again._conn.execute("SELECT id, request FROM jobs ORDER BY id")] == before
    again.close()


def test_old_jobs_and_campaigns_gain_an_empty_owner_that_lets_anyone_cancel(migrated, tmp_path):
    """Schema 6's owner columns, as a new file has them, and NULL on every older row: submitted when
    anyone could cancel anything, they stay so (backend.api.security.Caller.may_change)."""
    from backend.api.security import Caller

    fresh = Database(tmp_path / "fresh.sqlite")
    for table in ("jobs", "campaigns"):
        def columns(db):
            return [tuple(r)[1:] for r in db._conn.execute(f"PRAGMA table_info({table})")]
        assert columns(migrated) == columns(fresh), table
        owners = {r[0] for r in migrated._conn.execute(f"SELECT owner FROM {table}")}
        assert owners == {None}, (table, owners)
    fresh.close()
    assert Caller("client:someone").may_change(None) and not Caller("client:someone").may_change("client:other")
