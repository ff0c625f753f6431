"""backend.db's campaign block on a real SQLite file: campaigns and their runs, 64-bit seeds,
the checks, and pruning that never deletes a campaign's jobs."""

from __future__ import annotations

import json
import sqlite3

import pytest

from backend.db import Database

CONFIG = {"runs": 2, "algorithms": ["mpso", "pso"], "iterations": 5}


@pytest.fixture
def db(tmp_path):
    database = Database(tmp_path / "helitune.sqlite3")
    yield database
    database.close()


def _job(db, created_at=1.0):
    return db.create_job({"algorithm": "pso", "iterations": 5, "label": None}, created_at)["id"]


def test_a_campaign_links_its_runs_to_jobs_with_their_64_bit_seeds(db):
    campaign = db.create_campaign(CONFIG, {"pso": {"algorithm": "pso"}}, 4, 10.0, "label", "127.0.0.1")
    assert campaign["status"] == "running" and campaign["planned"] == 4 and campaign["client"] == "127.0.0.1"
    seed = 2**64 - 5  # beyond SQLite's integers: stored as text
    first, second = _job(db), _job(db)
    db.add_campaign_run(campaign["id"], "pso", 1, seed, second)
    db.add_campaign_run(campaign["id"], "mpso", 0, 7, first)
    runs = db.campaign_runs(campaign["id"])
    assert [(r["run_index"], r["run_algorithm"], r["id"]) for r in runs] == [(0, "mpso", first), (1, "pso", second)]
    assert int(runs[1]["run_seed"]) == seed and runs[1]["status"] == "queued"
    assert db.campaign_of_job(second) == campaign["id"] and db.campaign_of_job(_job(db)) is None
    with pytest.raises(sqlite3.IntegrityError):  # one job per run, one run per job
        db.add_campaign_run(campaign["id"], "pso", 1, seed, _job(db))
    with pytest.raises(sqlite3.IntegrityError):
        db.add_campaign_run(campaign["id"], "de", 0, 1, first)


def test_campaign_rows_are_checked_and_updated_by_name(db):
    campaign = db.create_campaign(CONFIG, {}, 4, 10.0)
    db.update_campaign(campaign["id"], status="cancelled", cancel_requested=1, finished_at=11.0, message="m")
    row = db.get_campaign(campaign["id"])
    assert (row["status"], row["cancel_requested"], row["finished_at"], row["message"]) == ("cancelled", 1, 11.0, "m")
    assert [r["id"] for r in db.campaigns_with_status("running")] == []
    with pytest.raises(ValueError, match="not a campaign column"):
        db.update_campaign(campaign["id"], config="{}")
    with pytest.raises(sqlite3.IntegrityError):
        db.update_campaign(campaign["id"], status="exploded")
    with pytest.raises(sqlite3.IntegrityError):
        db.create_campaign(CONFIG, {}, 0, 10.0)  # planned >= 1
    newer = db.create_campaign(CONFIG, {}, 1, 12.0)
    rows, total = db.list_campaigns()
    assert total == 2 and [r["id"] for r in rows] == [newer["id"], campaign["id"]]


def test_prune_keeps_the_jobs_of_campaigns(db):
    campaign = db.create_campaign(CONFIG, {}, 4, 10.0)
    run_job, plain_job = _job(db), _job(db)
    db.add_campaign_run(campaign["id"], "pso", 0, 1, run_job)
    for job_id in (run_job, plain_job):
        db.update_job(job_id, status="completed", finished_at=5.0)
    assert db.prune(before=100.0) == 1
    assert db.get_job(plain_job) is None and db.get_job(run_job) is not None
    assert len(db.campaign_runs(campaign["id"])) == 1


def test_a_campaign_keeps_its_config_and_job_requests_as_json_and_refuses_nan(db):
    requests = {"pso": {"algorithm": "pso", "population": 6}, "mpso": {"algorithm": "mpso"}}
    row = db.create_campaign(CONFIG, requests, 4, 10.0)
    assert json.loads(row["config"]) == CONFIG and json.loads(row["job_requests"]) == requests
    assert row["label"] is None and row["created_at"] == 10.0
    again = db.get_campaign(row["id"])
    assert json.loads(again["config"]) == CONFIG and json.loads(again["job_requests"]) == requests
    assert db.get_campaign(row["id"] + 1) is None
    for config, job_requests in ((CONFIG | {"x": float("nan")}, requests), (CONFIG, {"pso": {"w0": float("inf")}})):
        with pytest.raises(ValueError, match="not JSON compliant"):
            db.create_campaign(config, job_requests, 4, 11.0)
    assert db.list_campaigns()[1] == 1


def test_campaigns_are_listed_newest_first_fifty_a_page_and_found_by_status(db):
    ids = [db.create_campaign(CONFIG, {}, 4, float(i))["id"] for i in range(52)]
    rows, total = db.list_campaigns()
    assert total == 52 and len(rows) == 50 and rows[0]["id"] == ids[-1]
    assert [r["id"] for r in db.list_campaigns(offset=50)[0]] == [ids[1], ids[0]]
    with db.transaction() as conn:
        conn.execute("UPDATE campaigns SET status = 'completed' WHERE id = ?", (ids[0],))
        conn.execute("UPDATE campaigns SET status = 'cancelled' WHERE id = ?", (ids[1],))
    assert [r["id"] for r in db.campaigns_with_status("completed", "cancelled")] == [ids[0], ids[1]]
    assert [r["id"] for r in db.campaigns_with_status("cancelled")] == [ids[1]]
