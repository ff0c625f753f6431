"""Every evaluated candidate of a job is kept (up to the cap), served as JSON and CSV, with the
history as CSV and a parameter importance from scikit-learn; real server, real workers, real SQLite."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from heli_core.decision import PARAM_NAMES
from heli_core.problem import HelicopterProblem

from .conftest import LiveServer, make_settings, tiny_job


@pytest.fixture(scope="module")
def capped(tmp_path_factory):
    live = LiveServer(make_settings(tmp_path_factory.mktemp("evaluations"), workers=1, max_evaluations_per_job=50)).start()
    try:
        yield live
    finally:
        live.stop()


def test_every_candidate_is_kept_with_its_cost(client):
    job = client.wait_finished(client.submit(tiny_job(iterations=4, population=8))["id"])
    data = client.http.get(f"/api/jobs/{job['id']}/evaluations").json()
    assert data["parameters"] == list(PARAM_NAMES)
    assert data["stored"] == job["nfev"] == len(data["cost"]) == len(data["params"]) == len(data["iteration"])
    assert sorted(set(data["iteration"])) == [1, 2, 3, 4]
    # the kept costs are the objective's on the kept parameters (float32 parameters: close, not equal)
    request = job["request"]
    problem = HelicopterProblem.from_dict(request)
    X = np.array(data["params"][:8])
    assert problem(X) == pytest.approx(np.array(data["cost"][:8]), rel=1e-3)
    assert min(data["cost"]) == pytest.approx(job["best_cost"], rel=1e-6)
    # CSV: the same rows
    text = client.http.get(f"/api/jobs/{job['id']}/evaluations", params={"format": "csv"})
    assert text.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(text.text)))
    assert rows[0] == ["iteration", "cost", "raced", *PARAM_NAMES] and len(rows) == data["stored"] + 1
    assert float(rows[1][1]) == data["cost"][0]
    assert [r[2] == "1" for r in rows[1:]] == data["raced"]
    history = client.http.get(f"/api/jobs/{job['id']}/history", params={"format": "csv"})
    lines = list(csv.DictReader(io.StringIO(history.text)))
    assert [float(r["best_cost"]) for r in lines] == [h["best_cost"] for h in client.history(job["id"])]


def test_the_cap_keeps_the_first_candidates_and_says_so(capped):
    client = capped.client
    job = client.wait_finished(client.submit(tiny_job(iterations=10, population=8))["id"])
    data = client.http.get(f"/api/jobs/{job['id']}/evaluations").json()
    assert data["cap"] == 50 and data["stored"] == 50 and data["nfev"] == job["nfev"] > 50
    assert data["iteration"] == sorted(data["iteration"])


def test_parameter_importance_is_a_share_per_parameter(client):
    job = client.wait_finished(client.submit(tiny_job(iterations=6, population=10))["id"])
    result = client.http.get(f"/api/jobs/{job['id']}/importance").json()
    names = [i["name"] for i in result["importances"]]
    assert names == list(PARAM_NAMES)
    shares = [i["importance"] for i in result["importances"]]
    assert all(s >= 0 for s in shares) and sum(shares) == pytest.approx(1.0)
    # fitted on the exact costs: every kept candidate but the raced ones (their costs are lower bounds)
    raced = sum(client.http.get(f"/api/jobs/{job['id']}/evaluations").json()["raced"])
    assert "permutation" in result["method"] and result["n"] == job["nfev"] - raced and result["raced"] == raced
    again = client.http.get(f"/api/jobs/{job['id']}/importance").json()
    assert again == result, "seeded: the same evaluations give the same figures"


def test_bad_requests_are_named(client):
    assert client.http.get("/api/jobs/999999/evaluations").status_code == 404
    response = client.http.get("/api/jobs/1/evaluations", params={"format": "xml"})
    assert response.status_code == 422 and "format" in response.text
    job = client.submit(tiny_job(iterations=1, population=4))
    client.wait_finished(job["id"])
    response = client.http.get(f"/api/jobs/{job['id']}/importance")
    assert response.status_code == 409 and "at least" in response.json()["detail"]
