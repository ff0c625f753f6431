"""POST /api/simulate against heli_core.simulate, and its input checks."""

from __future__ import annotations

import pytest

from heli_core.decision import PARAM_NAMES, PRESETS, dict_from_vector
from heli_core.options import ModelOptions
from heli_core.pid import PID_PARAM_NAMES
from heli_core.simulate import simulate

from .conftest import tiny_job

SHORT = {"t_final": 4.0}


def _simulate(client, **body):
    response = client.http.post("/api/simulate", json=body)
    assert response.status_code == 200, response.text
    return response.json()


def test_preset_run_matches_heli_core_and_is_downsampled(client):
    got = _simulate(client, preset="paper_mpso", scenario="disturbance", options=SHORT, points=300)
    want = simulate("paper_mpso", scenario="disturbance", options=ModelOptions(**SHORT))
    assert got["rmse"] == want.rmse and got["iacs"] == want.iacs and got["diverged"] == want.diverged
    assert len(got["time"]) == 300 and got["time"][0] == 0.0 and got["time"][-1] == pytest.approx(want.t_end)
    assert set(got["series"]) == set(want.series) and all(len(v) == 300 for v in got["series"].values())
    assert got["params"] == dict_from_vector(PRESETS["paper_mpso"]["vector"])
    assert got["options"] == ModelOptions(**SHORT).to_dict() and got["scenario"] == "disturbance"
    assert got["labels"]["theta"] == want.labels["theta"]


def test_params_by_name_give_the_preset_result(client):
    params = dict_from_vector(PRESETS["paper_pso"]["vector"])
    by_name = _simulate(client, params=params, options=SHORT, points=50)
    by_preset = _simulate(client, preset="paper_pso", options=SHORT, points=50)
    assert by_name == by_preset


def test_pid_baseline_implies_the_pid_controller(client):
    got = _simulate(client, preset="pid_baseline", options=SHORT, points=20)
    assert got["controller"] == "pid" and list(got["params"]) == list(PID_PARAM_NAMES)
    again = _simulate(client, params=got["params"], controller="pid", options=SHORT, points=20)
    assert again["rmse"] == got["rmse"]


def test_a_job_id_uses_the_jobs_best_parameters_scenario_and_options(client):
    job = client.submit(tiny_job(iterations=5, seed=71, scenario="mass_half"))
    job = client.wait_finished(job["id"])
    got = _simulate(client, job_id=job["id"], points=10)
    want = simulate(job["best_params"], scenario="mass_half", options=ModelOptions.from_dict(job["request"]["options"]))
    assert got["rmse"] == want.rmse == job["best_cost"]
    assert got["scenario"] == "mass_half" and got["params"] == job["best_params"]
    other = _simulate(client, job_id=job["id"], scenario="nominal", options=SHORT, points=10)
    assert other["scenario"] == "nominal" and other["options"]["t_final"] == 4.0


def _error(client, body, status=422):
    response = client.http.post("/api/simulate", json=body)
    assert response.status_code == status, response.text
    return response.json()["detail"]


@pytest.mark.parametrize(("body", "loc", "word"), [
    ({}, ["body"], "exactly one of"),
    ({"preset": "paper_mpso", "job_id": 1}, ["body", "job_id"], "exactly one of"),
    ({"preset": "table9"}, ["body", "preset"], "unknown preset"),
    ({"params": {"K_eps": 1.0}}, ["body", "params", "K_psi"], "missing"),
    ({"params": dict.fromkeys(PARAM_NAMES, 1.0) | {"K_eps": 5000.0}}, ["body", "params", "K_eps"], "between 0 and 1000"),
    ({"params": dict.fromkeys(PARAM_NAMES, 1.0) | {"K_x": 1.0}}, ["body", "params", "K_x"], "unknown"),
    ({"params": dict.fromkeys(PID_PARAM_NAMES, 1.0), "controller": "pid"} | {"params": {"Kp_eps": 1.0}},
     ["body", "params", "Ki_eps"], "PID gains"),
    ({"preset": "paper_mpso", "controller": "lqr"}, ["body", "controller"], "fuzzy"),
    ({"preset": "paper_mpso", "points": 1}, ["body", "points"], "greater than or equal to 2"),
    ({"preset": "paper_mpso", "points": 20001}, ["body", "points"], "at most 20000"),
    ({"preset": "paper_mpso", "options": {"t_final": 121}}, ["body", "options", "t_final"], "between"),
    ({"preset": "paper_mpso", "options": {"t_final": 100, "dt": 0.0001}}, ["body", "options", "t_final"],
     "HELITUNE_MAX_SIMULATE_STEPS"),
    ({"preset": "paper_mpso", "scenario": "moon"}, ["body", "scenario"], "unknown scenario"),
    ({"job_id": 1, "controller": "pid"}, ["body", "controller"], "fuzzy-controller"),
])
def test_bad_simulations(client, body, loc, word):
    if body.get("job_id") == 1 and "preset" not in body:
        body = body | {"job_id": client.submit(tiny_job(iterations=2))["id"]}
    detail = _error(client, body)
    assert detail[0]["loc"] == loc, detail
    assert word in detail[0]["msg"], detail


def test_unknown_job_is_404(client):
    assert _error(client, {"job_id": 10**9}, status=404) == "job 1000000000 not found"


def test_a_robustness_sweep_is_heli_cores_sweep_of_the_resolved_controller(client):
    from heli_core.options import options_for_profile
    from heli_core.robustness import robustness_sweep

    body = {"preset": "pid_rig", "profile": "rig", "scenario": "mass_1_1", "options": {"t_final": 2.0},
            "draws": 5, "seed": 4}
    response = client.http.post("/api/robustness", json=body)
    assert response.status_code == 200, response.text
    got = response.json()
    want = robustness_sweep("pid_rig", options_for_profile("rig", {"t_final": 2.0}), draws=5, seed=4,
                            scenario="mass_1_1", controller="pid").to_dict()
    assert {k: got[k] for k in want} == want and got["controller"] == "pid"  # a PID preset implies the PID
    assert set(got["params"]) == set(PID_PARAM_NAMES)
    too_many = client.http.post("/api/robustness", json=body | {"draws": 10_000})
    assert too_many.status_code == 422
    (error,) = too_many.json()["detail"]
    assert error["loc"] == ["body", "draws"] and "HELITUNE_MAX_ROBUSTNESS_DRAWS" in error["msg"]
    default = client.http.post("/api/robustness", json={k: v for k, v in body.items() if k != "draws"})
    assert default.status_code == 200 and len(default.json()["draws"]) == 50  # the default, under the cap
    no_source = client.http.post("/api/robustness", json={"draws": 2})
    assert no_source.status_code == 422 and "exactly one of params, preset, job_id" in no_source.text
