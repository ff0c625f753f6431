"""Model profiles and cost options through the real server: resolution, overrides, errors, jobs."""

from __future__ import annotations

import numpy as np
import pytest

from backend.core.config import Settings
from backend.db import Database
from backend.executors.base import JobSpec
from backend.executors.runner import build_solver, run_job
from backend.schemas import JobCreate, JobPublic
from backend.validation import normalize_job
from heli_core.decision import PRESETS, vector_from_dict
from heli_core.options import PROFILES, ModelOptions, options_for_profile, profile_scenarios
from heli_core.scenarios import SCENARIOS
from heli_core.pid import PID_PARAM_NAMES, PID_PRESETS
from heli_core.cost import CostSpec
from heli_core.problem import HelicopterProblem
from heli_core.simulate import simulate

from .conftest import SHORT_OPTIONS, tiny_job

SHORT = {"t_final": 3.0}
PAPER_PRESET = next(name for name, p in PRESETS.items() if p["profile"] == "paper")


def _simulate(client, **body):
    response = client.http.post("/api/simulate", json=body)
    assert response.status_code == 200, response.text
    return response.json()


def _error(client, path, body):
    response = client.http.post(path, json=body)
    assert response.status_code == 422, response.text
    return response.json()["detail"]


def test_profiles_and_presets_come_from_heli_core(client):
    assert client.http.get("/api/profiles").json() == [p.to_dict() for p in PROFILES.values()]
    presets = client.http.get("/api/presets").json()
    assert [(p["name"], p["profile"]) for p in presets["fuzzy"]] == [(n, p["profile"]) for n, p in PRESETS.items()]
    assert [(p["name"], p["profile"]) for p in presets["pid"]] == [(n, p["profile"]) for n, p in PID_PRESETS.items()]
    for entry in presets["pid"]:
        assert list(entry["params"]) == list(PID_PARAM_NAMES)
        assert np.array_equal([entry["params"][n] for n in PID_PARAM_NAMES], PID_PRESETS[entry["name"]]["vector"])


def test_each_profile_lists_its_scenarios_with_their_magnitudes(client):
    everything = client.http.get("/api/scenarios").json()
    assert [s["name"] for s in everything] == list(SCENARIOS)
    rig = client.http.get("/api/scenarios", params={"profile": "rig"}).json()
    assert [s["name"] for s in rig] == list(profile_scenarios("rig"))
    by_name = {s["name"]: s for s in rig}
    assert by_name["mass_1_1"]["mass_scale"] == pytest.approx(1.1) and by_name["mass_1_1"]["profiles"] == ["rig"]
    steps = {d["axis"]: d["magnitude"] for d in by_name["disturbance_rig"]["disturbances"]}
    assert steps == {d.axis: d.magnitude for d in SCENARIOS["disturbance_rig"].disturbances}
    assert 0 < steps["pitch"] < 1.0  # the paper's 1 N m pitch step is beyond the rig
    response = client.http.get("/api/scenarios", params={"profile": "quanser"})
    assert response.status_code == 422 and response.json()["detail"][0]["loc"][-1] == "profile"
    cost = {"robust": True, "robust_aggregate": "worst"}
    rig_text = client.http.post("/api/cost", params={"profile": "rig"}, json=cost).json()["description"]
    paper_text = client.http.post("/api/cost", json=cost).json()["description"]
    assert "mass_0_9, mass_1_1, disturbance_rig" in rig_text and "mass_half, mass_1_5" in paper_text


def test_a_profile_resolves_to_its_options_and_individual_options_win(client):
    rig = _simulate(client, preset=PAPER_PRESET, profile="rig", options=SHORT, points=50)
    want = options_for_profile("rig", SHORT)
    assert rig["options"] == want.to_dict() and rig["options"]["rotor_limits"] is True
    assert rig["rmse"] == simulate(PAPER_PRESET, options=want).rmse
    unlimited = _simulate(client, preset=PAPER_PRESET, profile="rig", options=SHORT | {"rotor_limits": False},
                          points=50)
    assert unlimited["options"] == options_for_profile("rig", SHORT | {"rotor_limits": False}).to_dict()
    assert unlimited["options"]["rotor_limits"] is False and unlimited["options"]["gravity_sign"] == "physical"
    assert unlimited["rmse"] != rig["rmse"]
    paper = _simulate(client, preset=PAPER_PRESET, options=SHORT, points=50)  # the default profile
    assert paper["options"] == options_for_profile("paper", SHORT).to_dict()


def test_rig_limits_are_respected_and_the_demand_is_reported(client):
    limit = PROFILES["rig"].to_dict()["options"]["rotor_thrust_max"]
    got = _simulate(client, preset=PAPER_PRESET, profile="rig", options=SHORT, points=3001)
    want = simulate(PAPER_PRESET, options=options_for_profile("rig", SHORT)).actuators
    assert got["actuators"] == want.to_dict()
    assert got["actuators"]["limits"] == [-limit, limit]
    for rotor in ("F_f", "F_b"):
        assert max(abs(v) for v in got["series"][rotor]) <= limit + 1e-12
    # this preset asks for more than the rig's rotors give: the demand says so, and they saturate
    demand = max(abs(v) for v in got["series"]["F_f_demand"] + got["series"]["F_b_demand"])
    assert demand > limit and got["actuators"]["peak_demand"] >= demand - 1e-9
    assert got["actuators"]["saturated_front"] > 0 or got["actuators"]["saturated_back"] > 0
    paper = _simulate(client, preset=PAPER_PRESET, options=SHORT, points=10)
    assert paper["actuators"]["limits"] is None
    assert paper["actuators"]["saturated_front"] == paper["actuators"]["saturated_back"] == 0.0


def test_every_pid_preset_implies_the_pid_controller(client):
    for name, preset in PID_PRESETS.items():
        got = _simulate(client, preset=name, profile=preset["profile"], options=SHORT, points=10)
        assert got["controller"] == "pid"
        assert got["rmse"] == simulate(name, controller="pid", options=options_for_profile(preset["profile"], SHORT)).rmse


@pytest.mark.parametrize("path", ["/api/simulate", "/api/jobs"])
def test_an_unknown_profile_is_a_422_naming_profile(client, path):
    body = {"preset": PAPER_PRESET, "profile": "moon"} if path == "/api/simulate" else tiny_job(profile="moon")
    detail = _error(client, path, body)
    assert detail[0]["loc"] == ["body", "profile"] and "paper" in detail[0]["msg"] and "rig" in detail[0]["msg"]


def test_a_bad_override_of_a_profile_names_the_option(client):
    detail = _error(client, "/api/simulate", {"preset": PAPER_PRESET, "profile": "rig",
                                              "options": {"rotor_thrust_min": 5.0}})
    assert detail[0]["loc"] == ["body", "options", "rotor_thrust_min"] and "rotor_thrust_max" in detail[0]["msg"]


def test_a_rig_job_with_effort_and_the_worst_case_completes_and_reports_its_cost(client):
    body = tiny_job(iterations=3, population=6, seed=5, profile="rig", robust=True, robust_aggregate="worst",
                    effort_weight=0.5, options={"t_final": 1.5})
    job = client.wait_finished(client.submit(body)["id"], timeout=120)
    assert job["status"] == "completed", job
    request = job["request"]
    assert (request["profile"], request["cost"]["effort_weight"], request["cost"]["robust_aggregate"],
            request["cost"]["step_check"]) == ("rig", 0.5, "worst", False)
    options = options_for_profile("rig", {"t_final": 1.5})
    assert request["options"] == options.to_dict()
    rig_scenarios = profile_scenarios("rig")
    assert job["cost"] == CostSpec(effort_weight=0.5, robust=True, robust_aggregate="worst").describe(rig_scenarios)
    assert "worst" in job["cost"] and "disturbance_rig" in job["cost"]
    # the worker minimized exactly that cost, over the rig's scenarios: recompute the best one
    problem = HelicopterProblem(options=options, robust=True, robust_aggregate="worst", effort_weight=0.5,
                                robust_scenarios=rig_scenarios)
    best = problem(vector_from_dict(job["best_params"]))[0]
    assert best == pytest.approx(job["best_cost"], rel=1e-12)
    plain = HelicopterProblem(options=options, robust=True, robust_scenarios=rig_scenarios)(
        vector_from_dict(job["best_params"]))[0]
    assert plain != pytest.approx(job["best_cost"], rel=1e-6)
    # a simulation of the job uses its profile's options unless told otherwise
    again = _simulate(client, job_id=job["id"], points=10)
    assert again["options"] == options.to_dict()
    paper = _simulate(client, job_id=job["id"], profile="paper", points=10)
    assert paper["options"] == options_for_profile("paper").to_dict()


def test_the_work_cap_counts_scenarios_step_checks_and_substeps(client, server):
    cap = server.settings.max_job_steps
    long_run = {"t_final": 20.0, "dt": 0.001}
    steps = options_for_profile("paper", long_run).n_steps
    iterations, population = 1000, 200
    assert iterations * population * steps * 4 <= cap < iterations * population * steps * 4 * 3
    fits = tiny_job(iterations=iterations, population=population, robust=True, options=long_run)
    normalize_job(JobCreate(**fits), server.settings)  # within the cap (not submitted: it would run for hours)
    detail = _error(client, "/api/jobs", fits | {"cost": fits["cost"] | {"step_check": True}})
    assert detail[0]["loc"] == ["body", "iterations"] and "HELITUNE_MAX_JOB_STEPS" in detail[0]["msg"]
    sampled = {"t_final": 20.0, "controller_rate_hz": 1000.0}  # as many samples as steps above
    normalize_job(JobCreate(**(fits | {"options": sampled})), server.settings)
    detail = _error(client, "/api/jobs", fits | {"options": sampled | {"plant_substeps": 4}})
    assert detail[0]["loc"] == ["body", "iterations"] and "HELITUNE_MAX_JOB_STEPS" in detail[0]["msg"]


def test_a_job_stored_before_the_cost_fields_reads_and_runs_with_their_defaults(tmp_path):
    spec = normalize_job(JobCreate(**tiny_job(iterations=2)), Settings())
    # the flat request of a job stored before profiles and the cost fields (spec version 0)
    old = {k: v for k, v in spec.items() if k not in ("spec_version", "cost", "profile")} | {"scenario": "nominal"}
    old["options"] = {k: v for k, v in old["options"].items() if k in ("t_final", "dt", "k_role")}
    db = Database(tmp_path / "old.sqlite3")
    try:
        row = db.create_job(old, created_at=0.0)
        job = JobPublic.from_row(db.get_job(row["id"]))
    finally:
        db.close()
    assert (job.request.profile, job.request.cost.effort_weight, job.request.cost.robust_aggregate) == \
        ("paper", 0.0, "mean")
    assert job.cost == "RMSE, scenario nominal"
    events = []
    assert run_job(JobSpec(row["id"], old, None, 1e9), lambda kind, payload: events.append(kind)) == "done"
    assert events == ["iteration", "iteration", "done"]


def test_the_cost_route_says_what_a_job_with_those_fields_will_carry(client):
    fields = {"scenario": "mass_half", "robust": False, "robust_aggregate": "mean", "effort_weight": 0.25,
              "step_check": True}
    answer = client.http.post("/api/cost", json=fields)
    assert answer.status_code == 200, answer.text
    description = answer.json()["description"]
    assert description == CostSpec(scenario="mass_half", effort_weight=0.25, step_check=True).describe()
    assert description.startswith("RMSE + 0.25 IACS / T, scenario mass_half; the worse")
    job = client.submit(tiny_job(iterations=1, population=6, **fields))
    assert job["cost"] == description
    # defaults: plain RMSE on nominal; a bad field is the 422 of that field, as for a job
    assert client.http.post("/api/cost", json={}).json()["description"] == "RMSE, scenario nominal"
    for bad, loc in (({"scenario": "moon"}, ["body", "scenario"]),
                     ({"effort_weight": 1e9}, ["body", "effort_weight"]),
                     ({"robust": "yes"}, ["body", "robust"]),
                     ({"iterations": 3}, ["body", "iterations"])):
        refused = client.http.post("/api/cost", json=bad)
        assert refused.status_code == 422, (bad, refused.text)
        assert refused.json()["detail"][0]["loc"] == loc


def test_a_job_takes_the_step_tolerance_campaigns_have_and_its_worker_minimizes_that_cost(client):
    body = tiny_job(iterations=2, population=6, seed=3, step_check=True, step_tolerance=0.02,
                    options={"t_final": 1.5, "dt": 0.004})
    job = client.wait_finished(client.submit(body)["id"], timeout=180)
    assert job["status"] == "completed", job
    assert job["request"]["cost"]["step_tolerance"] == 0.02
    assert job["cost"] == CostSpec(step_check=True, step_tolerance=0.02).describe()
    assert "differ by more than 0.02" in job["cost"]
    options = ModelOptions.from_dict(job["request"]["options"])
    penalised = HelicopterProblem(options=options, step_check=True, step_tolerance=0.02)
    best = vector_from_dict(job["best_params"])
    assert penalised(best)[0] == pytest.approx(job["best_cost"], rel=1e-12)
    # a stored request from before the field (none in it) still builds its solver: no tolerance
    old = job["request"] | {"cost": {k: v for k, v in job["request"]["cost"].items() if k != "step_tolerance"}}
    assert build_solver(old).objective.step_tolerance is None
    for bad, words in (({"step_tolerance": 0.02}, "needs step_check"),
                       ({"step_check": True, "step_tolerance": 0.0}, "greater than 0"),
                       ({"step_check": True, "step_tolerance": 2.0}, "less than or equal to 1")):
        refused = client.http.post("/api/jobs", json=tiny_job(**bad))
        assert refused.status_code == 422, refused.text
        detail = refused.json()["detail"][0]
        assert detail["loc"] == ["body", "cost", "step_tolerance"] and words in detail["msg"], detail
