"""Hypothesis properties of request validation against a live uvicorn server on 127.0.0.1 (real
worker, real SQLite): whatever JSON value goes into a field of a valid job or simulate body, the
service answers 2xx or 4xx, never 5xx; a 422 names the field it refused (its loc contains the
field's path); a refused job stores nothing (the job count does not change) and an accepted one is
stored with the value given; a simulation answers `points` samples (every sample of the run when it
has fewer); integral floats are the integers they equal in integer fields.

Small examples (max_examples 30-40, no deadline); CI loads the derandomized 'ci' profile
(tests/conftest.py). The server has small work limits (HELITUNE_MAX_JOB_STEPS 1e5,
HELITUNE_MAX_SIMULATE_STEPS 5000) so an accepted job or simulation is cheap; accepted jobs are
cancelled at once. Per-client limits are high: every request comes from 127.0.0.1, and 429 is
test_fairness.py's subject, not this one's.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from heli_core.decision import PRESETS, dict_from_vector
from heli_core.optimize import REGISTRY
from heli_core.options import PROFILES
from heli_core.pid import PID_PRESETS
from heli_core.problem import MAX_EFFORT_WEIGHT, ROBUST_AGGREGATES
from heli_core.scenarios import SCENARIOS
from tests.backend.conftest import LiveServer

from .conftest import serve

JOB = {"algorithm": "pso", "iterations": 2, "population": 8, "seed": 1, "options": {"t_final": 0.2, "dt": 0.002}}
SIMULATE = {"preset": "paper_mpso", "options": {"t_final": 0.2}, "points": 10}
JOB_FIELDS = ["algorithm", "hyperparameters", "iterations", "population", "seed", "options", "bound_policy",
              "label", "profile", "cost", "cost.scenario", "cost.robust", "cost.effort_weight", "cost.robust_aggregate",
              "cost.step_check", "cost.step_tolerance", "options.t_final", "options.dt", "hyperparameters.w0"]
FLOAT_FIELDS = ("cost.effort_weight", "cost.step_tolerance")  # an integer given is stored as the float
SIMULATE_FIELDS = ["params", "preset", "job_id", "controller", "scenario", "profile", "options", "points",
                   "options.t_final", "options.dt"]
SOURCES = ("params", "preset", "job_id")
PROPERTY = settings(max_examples=int(os.environ.get("HELITUNE_PROPERTY_EXAMPLES", "40")), deadline=None, suppress_health_check=[HealthCheck.too_slow])

text = st.text(st.characters(exclude_categories=("Cs",)), max_size=12)  # JSON strings (no lone surrogates)
scalars = (st.none() | st.booleans() | st.integers() | st.integers(-3, 3000)
           | st.floats(allow_nan=False, allow_infinity=False) | st.floats(-1.0, 300.0) | text
           | st.sampled_from(["pso", "de", "mpso", "nominal", "disturbance", "paper", "wide", "rig", "worst",
                              "paper_mpso", "pid_baseline", "pid", "fuzzy", "", 2**63, 2**64, -1, 0, 1, 1e308]))
json_values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(text, inner, max_size=4), max_leaves=8)
small_t = st.floats(0.01, 0.3)
PAPER_PARAMS = dict_from_vector(PRESETS["paper_mpso"]["vector"])
# values near or inside each field's valid set, so the accepting side is exercised as well
NEAR_VALID = {
    "algorithm": st.sampled_from(sorted(REGISTRY)), "hyperparameters": st.just({}),
    "iterations": st.integers(0, 8), "population": st.integers(0, 12),
    "seed": st.none() | st.integers(-1, 2**63), "scenario": st.sampled_from(sorted(SCENARIOS)),
    "cost": st.just({}) | st.fixed_dictionaries({"robust": st.booleans()}),
    "cost.scenario": st.sampled_from(sorted(SCENARIOS)), "cost.robust": st.booleans(),
    "cost.effort_weight": st.floats(-0.1, MAX_EFFORT_WEIGHT * 1.1),
    "cost.robust_aggregate": st.sampled_from(ROBUST_AGGREGATES), "cost.step_check": st.booleans(),
    "cost.step_tolerance": st.none() | st.floats(-0.1, 1.1),
    "options": st.fixed_dictionaries({"t_final": small_t}), "bound_policy": st.sampled_from(["paper", "table4", "wide"]),
    "robust": st.booleans(), "label": st.none() | text, "profile": st.sampled_from(sorted(PROFILES)),
    "effort_weight": st.floats(-0.1, MAX_EFFORT_WEIGHT * 1.1), "robust_aggregate": st.sampled_from(ROBUST_AGGREGATES),
    "step_check": st.booleans(), "options.t_final": st.floats(-0.1, 0.4), "options.dt": st.floats(0.0, 0.01),
    "hyperparameters.w0": st.floats(-1.0, 3.0),
    "params": st.builds(lambda scale: {k: v * scale for k, v in PAPER_PARAMS.items()}, st.floats(0.5, 1.5))
    | st.dictionaries(st.sampled_from(sorted(PAPER_PARAMS)), st.floats(0, 300), max_size=3),
    "preset": st.sampled_from(sorted(PRESETS) + sorted(PID_PRESETS)), "job_id": st.integers(0, 3),
    "controller": st.sampled_from(["fuzzy", "pid"]), "points": st.integers(0, 300),
}


def field_values(fields: list[str]):
    """(field, value): any JSON value, or one near the field's valid set."""
    return st.sampled_from(fields).flatmap(lambda f: st.tuples(st.just(f), json_values | NEAR_VALID[f]))


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    for live in serve(tmp_path_factory, "validation", workers=1, max_job_steps=1e5, max_simulate_steps=5000,
                      client_simulate_rate=10_000.0, client_max_active_jobs=100_000, max_queued=100_000):
        first = live.client.submit(JOB)  # a job with parameters, for simulate's job_id
        assert live.client.wait_finished(first["id"], timeout=120)["status"] == "completed"
        yield live


def put(body: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """A copy of body with value at the dotted path (a nested field's parent dict is created)."""
    body = json.loads(json.dumps(body))
    *parents, last = path.split(".")
    target = body
    for name in parents:
        target = target.setdefault(name, {})
    target[last] = value
    return body


def post(live: LiveServer, route: str, body: Any):
    # serialized here: no NaN/infinity (JSON has none), ASCII escapes
    response = live.client.http.post(route, content=json.dumps(body, allow_nan=False),
                                     headers={"content-type": "application/json"})
    event(f"{route} {response.status_code}")
    return response


def job_count(live: LiveServer) -> int:
    return live.client.http.get("/api/jobs", params={"limit": 1}).json()["total"]


def locs(response) -> list[list[Any]]:
    detail = response.json()["detail"]
    assert isinstance(detail, list) and detail, detail
    return [error["loc"] for error in detail]


def names(loc: list[Any], path: str) -> bool:
    """True if the body location `loc` is the field at `path` or inside it."""
    parts = path.split(".")
    return loc[:1] == ["body"] and [str(p) for p in loc[1:1 + len(parts)]] == parts


def cancel(live: LiveServer, job_id: int) -> None:
    assert live.client.http.delete(f"/api/jobs/{job_id}").status_code in (200, 409)  # 409: finished already


@PROPERTY
@given(field_value=field_values(JOB_FIELDS))
def test_any_value_in_a_job_field_is_accepted_and_stored_or_refused_naming_it(service, field_value):
    field, value = field_value
    before = job_count(service)
    response = post(service, "/api/jobs", put(JOB, field, value))
    assert response.status_code in (201, 422), (response.status_code, response.text)
    if response.status_code == 422:
        where = locs(response)
        work_limit = "HELITUNE_MAX_JOB_STEPS" in response.text  # a product of fields: reported on iterations
        assert any(names(loc, field) for loc in where) or (work_limit and where == [["body", "iterations"]]), where
        assert job_count(service) == before, "a refused job was stored"
        return
    job = response.json()
    cancel(service, job["id"])
    assert job_count(service) == before + 1
    stored: Any = service.client.job(job["id"])["request"]
    for name in field.split("."):
        stored = stored[name]
    if isinstance(value, dict):  # hyperparameters, options: the given ones, the rest filled in
        assert {k: stored[k] for k in value} == value
    elif field != "seed" or value is not None:  # a null seed is drawn
        integral = isinstance(value, float) and field in ("iterations", "population", "seed")
        as_float = isinstance(value, int) and not isinstance(value, bool) and field in FLOAT_FIELDS
        assert stored == value and type(stored) is (int if integral else float if as_float else type(value))


def check_simulation(live: LiveServer, body: dict[str, Any], response) -> None:
    """`points` samples in the time axis and every series, or every sample of the run if it has fewer."""
    payload, points = response.json(), body.get("points", 1000)
    samples = len(payload["time"])
    assert payload["series"] and all(len(s) == samples for s in payload["series"].values())
    if samples != points:  # the whole run, asked for with the most points allowed, has exactly these
        whole = post(live, "/api/simulate", body | {"points": live.settings.max_simulate_points}).json()
        assert samples == len(whole["time"]) < points, (samples, points)
    assert isinstance(payload["rmse"], float) and (math.isfinite(payload["rmse"]) or payload["diverged"])


@PROPERTY
@given(field_value=field_values(SIMULATE_FIELDS))
def test_any_value_in_a_simulate_field_gets_200_or_a_4xx_naming_it(service, field_value):
    field, value = field_value
    base = {k: v for k, v in SIMULATE.items() if k != "preset"} if field in SOURCES else SIMULATE  # one source
    body = put(base, field, value)
    response = post(service, "/api/simulate", body)
    allowed = (200, 422, 404, 409) if field == "job_id" else (200, 422)  # an unknown job, one without params
    assert response.status_code in allowed, (response.status_code, response.text)
    if response.status_code == 200:
        check_simulation(service, body, response)
    elif response.status_code == 422:
        # the controller decides which preset names and params are valid: a clash may name the source
        named = [field] + (["preset", "params"] if field == "controller" else [])
        assert any(names(loc, f) for loc in locs(response) for f in named), (field, value, response.text)


@PROPERTY
@given(field=st.sampled_from(["iterations", "population", "seed"]), n=st.integers(2, 6), half=st.booleans())
def test_integral_floats_are_integers_in_job_fields(service, field, n, half):
    before = job_count(service)
    response = post(service, "/api/jobs", JOB | {field: n + 0.5 if half else float(n)})
    if half:
        assert response.status_code == 422 and any(names(loc, field) for loc in locs(response)), response.text
        assert job_count(service) == before
        return
    assert response.status_code == 201, response.text
    cancel(service, response.json()["id"])
    stored = service.client.job(response.json()["id"])["request"][field]
    assert stored == n and type(stored) is int


@settings(max_examples=30, deadline=None)
@given(points=st.integers(2, 200), as_float=st.booleans(), source=st.sampled_from(["preset", "job_id"]))
def test_integral_floats_are_integers_in_simulate_fields(service, points, as_float, source):
    body = {"options": {"t_final": 0.2}, "points": float(points) if as_float else points}
    body |= {"preset": "paper_mpso"} if source == "preset" else {"job_id": 1.0 if as_float else 1}
    response = post(service, "/api/simulate", body)
    assert response.status_code == 200, response.text
    check_simulation(service, body, response)


@settings(max_examples=30, deadline=None)
@given(route=st.sampled_from(["/api/jobs", "/api/simulate"]),
       key=text.filter(lambda k: k not in JOB_FIELDS + SIMULATE_FIELDS), value=json_values)
def test_an_unknown_field_is_refused_by_name_and_nothing_is_stored(service, route, key, value):
    before = job_count(service)
    response = post(service, route, (JOB if route == "/api/jobs" else SIMULATE) | {key: value})
    assert response.status_code == 422, response.text
    assert ["body", key] in locs(response)
    assert job_count(service) == before


@settings(max_examples=30, deadline=None)
@given(route=st.sampled_from(["/api/jobs", "/api/simulate"]), body=json_values.filter(lambda v: not isinstance(v, dict)))
def test_a_body_that_is_not_an_object_is_refused_as_the_body(service, route, body):
    before = job_count(service)
    response = post(service, route, body)
    assert response.status_code == 422, response.text
    assert locs(response) == [["body"]]
    assert job_count(service) == before
