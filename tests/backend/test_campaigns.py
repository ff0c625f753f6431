"""Campaigns in the service, on a real server with real workers and SQLite: runs are jobs with
the CLI's seeds, the stream follows them, cancel stops the rest, a restart mid-campaign
resumes it, and the tables equal those of `helitune campaign` on the same seeds."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from backend.db import Database
from heli_core.campaign import CampaignConfig
from heli_core.campaign.service_support import cli_arguments
from heli_core.decision import PARAM_NAMES

from request_support import nest_cost

from .conftest import SHORT_OPTIONS, LiveServer, ServiceProcess, make_settings, recv_json, wait_until

REPO = Path(__file__).resolve().parents[2]
TIMING = ("elapsed_mean_s",)  # the only figures of a table that depend on the machine, not the seeds


def tiny_campaign(**overrides) -> dict:
    return nest_cost({"algorithms": ["mpso", "pso"], "runs": 2, "iterations": 6, "population": 6, "seed": 5,
                      "options": SHORT_OPTIONS} | overrides)


def create(client, body: dict) -> dict:
    response = client.http.post("/api/campaigns", json=body)
    assert response.status_code == 201, response.text
    return response.json()


def campaign(client, campaign_id: int) -> dict:
    response = client.http.get(f"/api/campaigns/{campaign_id}")
    assert response.status_code == 200, response.text
    return response.json()


def wait_campaign(client, campaign_id: int, predicate, timeout: float = 180, what: str = "") -> dict:
    return wait_until(lambda: c if predicate(c := campaign(client, campaign_id)) else None, timeout,
                      what or f"campaign {campaign_id}", interval=0.1)


def stream_campaign(client, campaign_id: int, timeout: float = 180) -> list[dict]:
    """Every message of /ws/campaigns/{id} up to and including the final one."""
    messages = []
    with client.ws(f"/ws/campaigns/{campaign_id}") as ws:
        while True:
            message = recv_json(ws, timeout)
            messages.append(message)
            if message["type"] == "final":
                return messages
            assert message["type"] == "campaign", message


def cli_tables(config: CampaignConfig, out: Path) -> dict:
    """`helitune campaign` on the configuration the service stored, one worker; its tables.json."""
    command = [sys.executable, "-c", "from backend.cli import main; main()", "campaign", *cli_arguments(config),
               "--workers", "1", "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=REPO)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return json.loads((out / "tables.json").read_text())


def without_timing(tables: dict) -> dict:
    tables = json.loads(json.dumps(tables))
    for row in tables["table5"]:
        for name in TIMING:
            row.pop(name)
    return tables


def test_a_campaign_runs_as_jobs_streams_its_progress_and_its_tables_equal_the_clis(client, tmp_path):
    body = tiny_campaign()
    created = create(client, body)
    assert created["status"] == "running" and created["planned"] == 4
    messages = stream_campaign(client, created["id"])
    final = messages[-1]["campaign"]
    assert final["status"] == "completed" and final["completed"] == 4 and final["progress"] == 1.0
    done = [m["campaign"]["completed"] for m in messages]
    assert done == sorted(done) and done[-1] == 4 and len(set(done)) >= 2, done  # runs finish while it streams
    config = CampaignConfig.from_dict(final["config"])
    for run in final["runs"]:  # every run is a job, with the seed the CLI gives it
        job = client.job(run["job_id"])
        assert job["status"] == "completed" and job["request"]["seed"] == run["seed"]
        assert run["seed"] == config.run_seed(run["algorithm"], run["run"])
        assert job["request"]["algorithm"] == run["algorithm"] and job["request"]["iterations"] == 6
    for alg in final["algorithms"]:  # the running statistics are the runs' final costs
        costs = sorted(client.job(r["job_id"])["best_cost"] for r in final["runs"] if r["algorithm"] == alg["algorithm"])
        assert sorted(alg["final_costs"]) == costs and alg["best"] == costs[0] and alg["worst"] == costs[-1]

    tables = client.http.get(f"/api/campaigns/{created['id']}/tables")
    assert tables.status_code == 200, tables.text
    tables = tables.json()
    for name in ("table2", "table3", "table5", "table6", "table7", "fig8", "fig8_band"):
        assert tables[name], name
    assert tables["fig8_band"]["mpso"]["runs"] == 2 and len(tables["fig8_band"]["mpso"]["mean"]) == 6
    assert tables["simulation_error"] is None
    service_only = {"fig8_band": None, "simulation_error": None}
    assert without_timing(tables) | service_only == without_timing(cli_tables(config, tmp_path / "cli")) | service_only

    report = client.http.get(f"/api/campaigns/{created['id']}/report", params={"format": "html"})
    assert report.status_code == 200 and report.text.lower().startswith("<!doctype html>")
    assert "Table 5" in report.text and "attachment" in report.headers["content-disposition"]
    markdown = client.http.get(f"/api/campaigns/{created['id']}/report").text
    assert markdown.startswith("# Campaign report") and "4 of 4 runs completed" in markdown
    bests_csv = list(csv.reader(io.StringIO(client.http.get(f"/api/campaigns/{created['id']}/bests",
                                                            params={"format": "csv"}).text)))
    assert bests_csv[0] == ["parameter", "mpso", "pso"] and [row[0] for row in bests_csv[1:-1]] == list(PARAM_NAMES)
    assert float(bests_csv[-1][1]) == tables["table2"]["bests"]["mpso"]["rmse"]
    bests = client.http.get(f"/api/campaigns/{created['id']}/bests").json()
    assert bests["controllers"]["pso"]["params"] == tables["table2"]["bests"]["pso"]["params"]
    listed = client.http.get("/api/campaigns").json()
    assert created["id"] in [c["id"] for c in listed["items"]] and listed["total"] >= 1


def test_cancel_stops_the_remaining_runs_and_keeps_what_finished(client):
    created = create(client, tiny_campaign(algorithms=["pso", "de"], runs=4, iterations=2000, seed=8))
    running = wait_campaign(client, created["id"], lambda c: any(r["status"] == "running" for r in c["runs"]),
                            what="a run to start")
    assert len(running["runs"]) <= 4, "at most HELITUNE_CAMPAIGN_MAX_ACTIVE_JOBS (4) runs exist at a time"
    response = client.http.delete(f"/api/campaigns/{created['id']}")
    assert response.status_code == 200, response.text
    assert response.json()["status"] == "cancelled"
    ended = wait_campaign(client, created["id"], lambda c: c["active"] == 0, what="the runs to stop")
    assert ended["status"] == "cancelled" and {r["status"] for r in ended["runs"]} == {"cancelled"}
    assert len(ended["runs"]) == len(running["runs"]) or len(ended["runs"]) <= 4, "no run starts after the cancel"
    again = client.http.delete(f"/api/campaigns/{created['id']}")
    assert again.status_code == 409 and "already cancelled" in again.json()["detail"]
    none_yet = client.http.get(f"/api/campaigns/{created['id']}/tables")
    assert none_yet.status_code == 409 and "no completed run" in none_yet.json()["detail"]
    with client.ws(f"/ws/campaigns/{created['id']}") as ws:  # a finished campaign: its state, then close
        assert recv_json(ws)["type"] == "final"


@pytest.mark.parametrize("change, loc, words", [
    ({"algorithms": ["nope"]}, ["body", "algorithms"], "nope"),
    ({"algorithms": []}, ["body", "algorithms"], "at least 1"),
    ({"runs": 0}, ["body", "runs"], "greater than or equal to 1"),
    ({"iterations": 5000}, ["body", "iterations"], "HELITUNE_MAX_ITERATIONS"),
    ({"algorithms": ["ica"], "population": 4}, ["body", "population"], "ica"),
    ({"hyperparameters": {"pso": {"w0": 99.0}}}, ["body", "hyperparameters", "pso", "w0"], "w0"),
    ({"hyperparameters": {"nope": {"w0": 1.0}}}, ["body", "hyperparameters"], "nope"),
    ({"hyperparameters": {"de": {"F": 0.7}}}, ["body", "hyperparameters", "de"], "not one of this campaign's"),
    ({"options": {"dt": 5.0}}, ["body", "options", "dt"], "dt"),
    ({"runs": 1000, "iterations": 2000, "population": 200}, ["body", "runs"], "HELITUNE_MAX_CAMPAIGN_EVALUATIONS"),
    # issue 29's 68-day campaign: within the evaluation bound, not within the CPU bound
    ({"algorithms": ["mpso", "pso", "ga", "aco", "ica", "gwo", "bat", "de"], "runs": 250, "iterations": 50,
      "population": 100, "cost": {"robust": True}, "options": {"t_final": 120.0}}, ["body", "runs"],
     "HELITUNE_MAX_CAMPAIGN_CPU_HOURS = 72"),
    ({"surprise": 1}, ["body", "surprise"], "surprise"),
])
def test_bad_input_is_a_422_naming_the_field_and_stores_nothing(client, change, loc, words):
    before = client.http.get("/api/campaigns").json()["total"]
    jobs_before = client.http.get("/api/jobs").json()["total"]
    response = client.http.post("/api/campaigns", json=tiny_campaign() | change)
    assert response.status_code == 422, response.text
    errors = response.json()["detail"]
    assert any(e["loc"] == loc and words in e["msg"] for e in errors), errors
    assert client.http.get("/api/campaigns").json()["total"] == before
    assert client.http.get("/api/jobs").json()["total"] == jobs_before


def test_unknown_campaigns_are_404_on_every_route_and_4404_on_the_stream(client):
    for path in ("/api/campaigns/999999", "/api/campaigns/999999/tables", "/api/campaigns/999999/report",
                 "/api/campaigns/999999/bests"):
        response = client.http.get(path)
        assert response.status_code == 404 and response.json()["detail"] == "campaign 999999 not found", path
    assert client.http.delete("/api/campaigns/999999").status_code == 404
    with client.ws("/ws/campaigns/999999") as ws:
        assert recv_json(ws)["type"] == "error"
        with pytest.raises(Exception) as closed:
            ws.recv(timeout=10)
        assert getattr(closed.value, "rcvd", None) is not None and closed.value.rcvd.code == 4404


def test_the_estimate_is_the_clis_for_the_services_workers(client):
    body = tiny_campaign(runs=25, iterations=500, population=30)
    response = client.http.post("/api/campaign-estimate", json=body)
    assert response.status_code == 200, response.text
    estimate = response.json()
    assert estimate["runs"] == 50 and estimate["workers"] == 2
    assert estimate["evaluations"] >= 50 * 500 * 30  # each run: at least iterations x population simulations
    assert estimate["seconds"] > 0 and estimate["seconds_per_evaluation"] > 0
    assert f"{estimate['evaluations']:,}" in estimate["text"]
    refused = client.http.post("/api/campaign-estimate", json=body | {"runs": 0})
    assert refused.status_code == 422 and refused.json()["detail"][0]["loc"] == ["body", "runs"]


def test_a_restart_mid_campaign_resumes_it_to_the_end(tmp_path):
    settings = make_settings(tmp_path, campaign_max_active_jobs=2)
    body = tiny_campaign(runs=3, iterations=150, seed=11)
    first = LiveServer(settings).start()
    try:
        created = create(first.client, body)
        wait_campaign(first.client, created["id"],
                      lambda c: c["completed"] >= 1 and any(r["status"] == "running" and r["iteration"] >= 3
                                                            for r in c["runs"]), what="one run done, one running")
    finally:
        first.stop()
    db = Database(settings.database)
    stopped = {r["run_index"] * 10 + (r["run_algorithm"] == "pso"): r["status"] for r in db.campaign_runs(created["id"])}
    assert db.get_campaign(created["id"])["status"] == "running" and "running" in stopped.values()
    assert len(stopped) < 6, "the restart must come before every run exists"
    db.close()

    second = LiveServer(settings).start()
    try:
        final = wait_campaign(second.client, created["id"], lambda c: c["status"] != "running", timeout=300)
        assert final["status"] == "completed" and final["completed"] == 6 and len(final["runs"]) == 6
        resumed = [second.client.job(r["job_id"]) for r in final["runs"]]
        assert any((job["resumed_from"] or 0) >= 3 for job in resumed), "a running run resumes from its checkpoint"
        for job in resumed:
            assert [i["iteration"] for i in second.client.history(job["id"])] == list(range(1, 151))
        tables = second.client.http.get(f"/api/campaigns/{created['id']}/tables").json()
        assert tables["runs_found"] == {"mpso": 3, "pso": 3} and [r["n"] for r in tables["table5"]] == [3, 3]
        report = second.client.http.get(f"/api/campaigns/{created['id']}/report")
        if tables["simulation_error"]:  # MPSO's boxes may leave the limits simulate() enforces: said, not a 500
            assert report.status_code == 409 and "outside the simulator's limits" in report.json()["detail"]
            assert "table3" not in tables and set(tables["table2"]["bests"]) == {"mpso", "pso"}
        else:
            assert report.status_code == 200 and "Table 3" in report.text
    finally:
        second.stop()


def test_a_killed_service_resumes_its_campaign_to_the_tables_of_an_uninterrupted_one(tmp_path):
    settings = make_settings(tmp_path)
    limits = {"HELITUNE_CAMPAIGN_MAX_ACTIVE_JOBS": "2", "HELITUNE_CLIENT_MAX_ACTIVE_CAMPAIGNS": "1"}
    body = tiny_campaign(algorithms=["pso", "de"], runs=2, iterations=150, seed=12)
    service = ServiceProcess(settings, tmp_path / "serve.log", env=limits).start()
    try:
        created = create(service.client, body)
        refused = service.client.http.post("/api/campaigns", json=body)  # one running campaign per client here
        assert refused.status_code == 429 and "HELITUNE_CLIENT_MAX_ACTIVE_CAMPAIGNS" in refused.json()["detail"]
        assert refused.headers["retry-after"]
        running = wait_campaign(service.client, created["id"], lambda c: any(
            r["status"] == "running" and r["iteration"] >= 3 for r in c["runs"]), what="a run under way")
        assert len(running["runs"]) <= 2, "at most HELITUNE_CAMPAIGN_MAX_ACTIVE_JOBS runs exist at a time"
    finally:
        service.kill()  # SIGKILL: no checkpoint beyond the last one, no goodbye

    second = LiveServer(settings.model_copy(update={"client_max_active_campaigns": 1})).start()
    try:
        final = wait_campaign(second.client, created["id"], lambda c: c["status"] != "running", timeout=300)
        assert final["status"] == "completed" and final["completed"] == 4
        outcomes = [a["outcome"] for r in final["runs"] for a in second.client.job(r["job_id"])["attempts"]]
        assert "service stopped" in outcomes, outcomes
        resumed = second.client.http.get(f"/api/campaigns/{created['id']}/tables").json()
        again = create(second.client, body)  # the same campaign, uninterrupted
        stream_campaign(second.client, again["id"], timeout=300)
        uninterrupted = second.client.http.get(f"/api/campaigns/{again['id']}/tables").json()
        assert without_timing(resumed) == without_timing(uninterrupted)
    finally:
        second.stop()


def test_a_campaign_takes_the_step_tolerance_and_each_of_its_jobs_carries_it(client):
    created = create(client, tiny_campaign(algorithms=["pso"], runs=1, iterations=2, step_check=True,
                                           step_tolerance=0.05))
    assert created["config"]["cost"]["step_tolerance"] == 0.05 and "differ by more than 0.05" in created["cost"]
    final = wait_campaign(client, created["id"], lambda c: c["status"] == "completed", what="the campaign")
    (run,) = final["runs"]
    job = client.job(run["job_id"])
    assert job["request"]["cost"]["step_tolerance"] == 0.05 and job["cost"] == created["cost"]
    refused = client.http.post("/api/campaigns", json=tiny_campaign(step_tolerance=0.05))  # without step_check
    assert refused.status_code == 422 and refused.json()["detail"][0]["loc"] == ["body", "cost", "step_tolerance"]
