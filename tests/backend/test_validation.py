"""Bad input of every kind gets a clear error naming the field, and nothing is stored."""

from __future__ import annotations

import json

import pytest

from .conftest import tiny_job

MiB = 1 << 20


def _post(client, path: str, body) -> tuple[int, dict]:
    if isinstance(body, (bytes, str)):
        response = client.http.post(path, content=body, headers={"content-type": "application/json"})
    else:
        response = client.http.post(path, json=body)
    return response.status_code, response.json()


def _assert_names(detail: list[dict], loc: list, *words: str) -> None:
    """One error at `loc` whose message starts with the field path and contains `words`."""
    matching = [e for e in detail if e["loc"] == ["body", *loc]]
    assert matching, f"no error at {loc}: {detail}"
    message = matching[0]["msg"]
    assert message.startswith(".".join(map(str, loc)) + ":"), message
    for word in words:
        assert word in message, message


BAD_JOBS = [
    # wrong types
    ({"iterations": "10"}, ["iterations"], "integer"),
    ({"iterations": 10.5}, ["iterations"], "integer"),
    ({"population": True}, ["population"], "integer"),
    ({"seed": "x"}, ["seed"], "integer"),
    ({"robust": "yes"}, ["cost", "robust"], "boolean"),
    ({"algorithm": 5}, ["algorithm"], "string"),
    ({"hyperparameters": [1, 2]}, ["hyperparameters"], "dictionary"),
    ({"hyperparameters": {"w0": "1"}}, ["hyperparameters", "w0"], "number"),
    ({"options": {"dt": "0.002"}}, ["options", "dt"], "number"),
    ({"options": {"roll_limit": 1}}, ["options", "roll_limit"], "true or false"),
    ({"label": 7}, ["label"], "string"),
    ({"racing": "yes"}, ["racing"], "boolean"),
    ({"racing": 1}, ["racing"], "boolean"),
    ({"racing": None}, ["racing"], "boolean"),
    # out of bounds
    ({"iterations": 0}, ["iterations"], "greater than or equal to 1"),
    ({"iterations": 2001}, ["iterations"], "at most 2000", "HELITUNE_MAX_ITERATIONS"),
    ({"population": 1}, ["population"], "greater than or equal to 2"),
    ({"population": 201}, ["population"], "at most 200"),
    ({"seed": -1}, ["seed"], "greater than or equal to 0"),
    ({"label": "x" * 201}, ["label"], "200"),
    ({"hyperparameters": {"w0": 7}}, ["hyperparameters", "w0"], "between 0 and 2"),
    ({"algorithm": "ga", "population": 4, "hyperparameters": {"elite_count": 4}},
     ["hyperparameters", "elite_count"], "below popsize"),
    ({"algorithm": "ica", "population": 4, "hyperparameters": {"n_imperialists": 3}},
     ["hyperparameters", "n_imperialists"], "popsize / 2"),
    ({"options": {"t_final": 500}}, ["options", "t_final"], "between 0.1 and 120"),
    ({"options": {"integrator": "rk45"}}, ["options", "integrator"], "rk4"),
    ({"bound_policy": "loose"}, ["bound_policy"], "paper"),
    ({"profile": "lab"}, ["profile"], "paper", "rig"),
    ({"effort_weight": 1001}, ["cost", "effort_weight"], "less than or equal to 1000"),
    ({"effort_weight": -0.1}, ["cost", "effort_weight"], "greater than or equal to 0"),
    ({"effort_weight": "0.1"}, ["cost", "effort_weight"], "number"),
    ({"robust_aggregate": "median"}, ["cost", "robust_aggregate"], "mean", "worst"),
    ({"step_check": "yes"}, ["cost", "step_check"], "boolean"),
    ({"options": {"t_final": 120, "dt": 0.0001}, "iterations": 2000, "population": 200},
     ["iterations"], "HELITUNE_MAX_JOB_STEPS"),
    # unknown names
    ({"algorithm": "simulated_annealing"}, ["algorithm"], "unknown algorithm", "mpso"),
    ({"hyperparameters": {"inertia": 0.5}}, ["hyperparameters", "inertia"], "unknown hyperparameter", "w0"),
    ({"scenario": "moon"}, ["cost", "scenario"], "nominal", "mass_half"),
    ({"step_tolerance": 0.05}, ["cost", "step_tolerance"], "needs step_check"),
    ({"cost": {"colour": "red"}}, ["cost", "colour"], "Extra inputs"),
    ({"options": {"gravity": 1.6}}, ["options", "gravity"], "unknown model option"),
    ({"colour": "red"}, ["colour"], "Extra inputs"),
    # huge numbers
    ({"iterations": 10**30}, ["iterations"], "less than or equal"),
    ({"seed": 2**70}, ["seed"], "less than or equal"),
    ({"hyperparameters": {"w0": 1e308}}, ["hyperparameters", "w0"], "between 0 and 2"),
    ({"hyperparameters": {"w0": 10**400}}, ["hyperparameters", "w0"], "number"),
    ({"options": {"t_final": 10**400}}, ["options", "t_final"], "number"),
    ({"options": {"t_final": 10**300}}, ["options", "t_final"], "between 0.1 and 120"),
]


@pytest.mark.parametrize(("change", "loc", "words"), [(c, loc, w) for c, loc, *w in BAD_JOBS],
                         ids=[".".join(map(str, loc)) + f"-{i}" for i, (c, loc, *w) in enumerate(BAD_JOBS)])
def test_bad_job_requests_get_422_naming_the_field(client, change, loc, words):
    status, body = _post(client, "/api/jobs", tiny_job(**change))
    assert status == 422, body
    _assert_names(body["detail"], loc, *words)


@pytest.mark.parametrize(("raw", "loc"), [
    ('{"algorithm": "pso", "iterations": 10, "population": 8, "hyperparameters": {"w0": NaN}}',
     ["hyperparameters", "w0"]),
    ('{"algorithm": "pso", "iterations": 10, "population": 8, "options": {"t_final": Infinity}}',
     ["options", "t_final"]),
    ('{"algorithm": "pso", "iterations": 10, "population": 8, "options": {"dt": -Infinity}}', ["options", "dt"]),
    ('{"algorithm": "pso", "iterations": 10, "population": 8, "hyperparameters": {"c1": 1e400}}',
     ["hyperparameters", "c1"]),
    ('{"algorithm": "pso", "iterations": NaN, "population": 8}', ["iterations"]),
])
def test_non_finite_numbers_are_refused(client, raw, loc):
    status, body = _post(client, "/api/jobs", raw)
    assert status == 422, body
    _assert_names(body["detail"], loc)
    assert "finite" in body["detail"][0]["msg"] or "integer" in body["detail"][0]["msg"]


def test_missing_fields_and_malformed_bodies(client):
    status, body = _post(client, "/api/jobs", {"algorithm": "pso"})
    assert status == 422 and {tuple(e["loc"]) for e in body["detail"]} == {("body", "iterations"),
                                                                          ("body", "population")}
    assert all("Field required" in e["msg"] for e in body["detail"])
    for raw in ("[1, 2]", "null", '"pso"', ""):  # JSON, or no body, of the wrong shape: 422
        status, body = _post(client, "/api/jobs", raw)
        assert status == 422, (raw, body)
    # not JSON at all: always 400
    status, body = _post(client, "/api/jobs", "{not json")
    assert status == 400 and "not valid JSON" in body["detail"], body
    status, _ = _post(client, "/api/jobs", "[" * 200_000 + "]" * 200_000)  # nesting beyond the parser
    assert status == 400
    status, _ = _post(client, "/api/jobs", '{"algorithm": "pso", "iterations": 1' + "0" * 5000 + "}")
    assert status == 400  # beyond Python's integer-string limit


def test_integral_floats_are_integers_and_fractions_are_refused(client):
    """JSON Schema's "integer" includes 3.0, so the service takes it (stored as 3); 3.5 is refused."""
    job = client.submit(tiny_job(iterations=10.0, population=8.0, seed=4.0))
    assert (job["request"]["iterations"], job["request"]["population"], job["request"]["seed"]) == (10, 8, 4)
    status, body = _post(client, "/api/jobs", tiny_job(iterations=10.5))
    assert status == 422 and body["detail"][0]["loc"] == ["body", "iterations"]
    status, body = _post(client, "/api/simulate", {"preset": "paper_mpso", "points": 20.0,
                                                   "options": {"t_final": 0.5}})
    assert status == 200 and len(body["time"]) == 20


def test_oversized_bodies_get_413(client):
    big = json.dumps(tiny_job(label="x" * (2 * MiB)))
    status, body = _post(client, "/api/jobs", big)
    assert status == 413 and "HELITUNE_MAX_BODY_BYTES" in body["detail"]

    def chunks():  # no content-length: counted while it streams in
        for _ in range(40):
            yield b" " * 65536

    response = client.http.post("/api/jobs", content=chunks(), headers={"content-type": "application/json"})
    assert response.status_code == 413
    response = client.http.post("/api/simulate", content=b"{" + b" " * (2 * MiB) + b"}",
                                headers={"content-type": "application/json"})
    assert response.status_code == 413


def test_bad_ids_and_queries(client):
    assert client.http.get("/api/jobs/999999").status_code == 404
    assert client.http.get("/api/jobs/999999").json() == {"detail": "job 999999 not found"}
    assert client.http.get("/api/jobs/999999/history").status_code == 404
    assert client.http.delete("/api/jobs/999999").status_code == 404
    for bad in ("abc", "0", "-3", "1.5", str(10**30)):
        response = client.http.get(f"/api/jobs/{bad}")
        assert response.status_code == 422, bad
        assert response.json()["detail"][0]["loc"] == ["path", "job_id"]
    for params in ({"limit": 0}, {"limit": 501}, {"offset": -1}, {"status": "sleeping"}, {"limit": "many"}):
        response = client.http.get("/api/jobs", params=params)
        assert response.status_code == 422, params
        assert response.json()["detail"][0]["msg"].startswith(next(iter(params)))


def test_websocket_for_an_unknown_job(client):
    from websockets.exceptions import ConnectionClosed

    with client.ws("/ws/jobs/999999") as ws:
        message = json.loads(ws.recv(timeout=10))
        assert message == {"type": "error", "detail": "job 999999 not found"}
        with pytest.raises(ConnectionClosed):
            ws.recv(timeout=10)
        assert ws.close_code == 4404


def test_bad_requests_store_nothing(client):
    before = client.http.get("/api/jobs").json()["total"]
    for change, *_ in BAD_JOBS[:10]:
        _post(client, "/api/jobs", tiny_job(**change))
    assert client.http.get("/api/jobs").json()["total"] == before


def test_a_cost_field_given_flat_as_before_specs_says_where_it_goes_now(client):
    body = {"algorithm": "pso", "iterations": 10, "population": 8, "robust": True}  # the shape before `cost`
    status, answer = _post(client, "/api/jobs", body)
    assert status == 422
    (error,) = answer["detail"]
    assert error["loc"] == ["body", "robust"] and 'inside `cost`: {"cost": {"robust": ...}}' in error["msg"]
