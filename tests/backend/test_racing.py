"""Exact racing through the service (real server, workers, SQLite, websocket): a job on a
race-safe algorithm races by default, stores which evaluations came back as lower bounds and
which iterations' means count one, and finds bit for bit what the same job with racing off finds;
the API documents and checks the field."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from .conftest import stream_job, tiny_job

SIZE = {"iterations": 4, "population": 12, "seed": 5}


@pytest.fixture(scope="module")
def pair(server):
    """The same PSO job twice: racing (the default) and not; both finished."""
    client = server.client
    racing = client.submit(tiny_job(**SIZE, label="racing"))
    exact = client.submit(tiny_job(**SIZE, racing=False, label="not racing"))
    return client.wait_finished(racing["id"]), client.wait_finished(exact["id"])


def _evaluations(client, job_id, **params):
    return client.http.get(f"/api/jobs/{job_id}/evaluations", params=params)


def test_racing_is_exact_and_the_job_says_how_much_it_raced(client, pair):
    racing, exact = pair
    assert (racing["status"], exact["status"]) == ("completed", "completed")
    assert (racing["request"]["racing"], exact["request"]["racing"]) == (True, False)
    assert (racing["racing"], exact["racing"]) == (True, False)
    assert (racing["best_cost"], racing["best_params"], racing["nfev"]) == \
        (exact["best_cost"], exact["best_params"], exact["nfev"])
    raced = _evaluations(client, racing["id"]).json()
    plain = _evaluations(client, exact["id"]).json()
    flags = np.array(raced["raced"])
    assert len(flags) == raced["stored"] == racing["nfev"] and 0 < flags.sum() < len(flags)
    assert racing["nraced"] == flags.sum() and exact["nraced"] == 0 and not any(plain["raced"])
    # the same candidates in the same order; a raced cost is a lower bound of the exact one
    assert raced["params"] == plain["params"]
    costs, exact_costs = np.array(raced["cost"]), np.array(plain["cost"])
    assert np.array_equal(costs[~flags], exact_costs[~flags]) and np.all(costs[flags] <= exact_costs[flags])


def test_the_history_marks_the_means_that_are_bounds(client, pair):
    racing, exact = pair
    history, plain = client.history(racing["id"]), client.history(exact["id"])
    assert [h["best_cost"] for h in history] == [h["best_cost"] for h in plain]
    assert sum(h["raced"] for h in history) == racing["nraced"] and not any(h["raced"] for h in plain)
    assert any(h["mean_is_bound"] for h in history) and not any(h["mean_is_bound"] for h in plain)
    for mine, theirs in zip(history, plain):  # a bound is below the mean; a mean without a bound is the mean
        assert mine["mean_cost"] <= theirs["mean_cost"] if mine["mean_is_bound"] else mine["mean_cost"] == theirs["mean_cost"]
    rows = list(csv.DictReader(io.StringIO(
        client.http.get(f"/api/jobs/{racing['id']}/history", params={"format": "csv"}).text)))
    assert [(int(r["raced"]), r["mean_is_bound"] == "1") for r in rows] == \
        [(h["raced"], h["mean_is_bound"]) for h in history]


def test_the_evaluations_csv_and_the_importance_know_the_bounds(client, pair):
    racing, _ = pair
    data = _evaluations(client, racing["id"]).json()
    rows = list(csv.DictReader(io.StringIO(_evaluations(client, racing["id"], format="csv").text)))
    assert [r["raced"] == "1" for r in rows] == data["raced"]
    importance = client.http.get(f"/api/jobs/{racing['id']}/importance").json()
    assert importance["raced"] == racing["nraced"] and importance["n"] == racing["nfev"] - racing["nraced"]


def test_the_stream_carries_raced_and_mean_is_bound(client):
    job = client.submit(tiny_job(**SIZE))
    history, live, final = stream_job(client, job["id"])
    items = history + live
    assert items == client.history(job["id"]) and final["nraced"] == sum(i["raced"] for i in items) > 0
    assert all(isinstance(i["mean_is_bound"], bool) for i in items) and any(i["mean_is_bound"] for i in items)


def test_an_algorithm_that_is_not_race_safe_does_not_race(client):
    job = client.wait_finished(client.submit(tiny_job(**SIZE, algorithm="ga"))["id"])
    assert job["request"]["racing"] is True and job["racing"] is False and job["nraced"] == 0
    assert not any(_evaluations(client, job["id"]).json()["raced"])


def test_the_openapi_document_describes_racing(client):
    schemas = client.http.get("/openapi.json").json()["components"]["schemas"]
    for branch in schemas["JobCreate"]["oneOf"]:
        racing = branch["properties"]["racing"]
        assert racing["type"] == "boolean" and racing["default"] is True and "exact" in racing["description"]
    campaign = schemas["CampaignCreate"]["properties"]["racing"]
    assert campaign["type"] == "boolean" and campaign["default"] is True
    assert {"raced", "mean_is_bound"} <= set(schemas["IterationItem"]["properties"])
    assert {"racing", "nraced"} <= set(schemas["JobPublic"]["properties"])
    response = client.http.post("/api/campaigns", json={"algorithms": ["pso"], "runs": 1, "iterations": 2,
                                                        "population": 12, "racing": "no"})
    assert response.status_code == 422 and response.json()["detail"][0]["loc"] == ["body", "racing"]
