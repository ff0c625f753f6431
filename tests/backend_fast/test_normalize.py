"""backend.validation called directly (no server): what a request becomes, and each refusal
with the field it names and the limit. tests/backend/test_validation.py checks refusals through
HTTP; these are the fast ones `make mutants` runs against validation.py.

(This folder is not tests/backend: a test package named `backend` would shadow the real one,
and mutmut's mutated copy of backend/ would never be imported.)"""

from __future__ import annotations

import pytest
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError

from backend.core.config import Settings
from backend.jobs import JobConflict
from backend.schemas import Cost, JobCreate, SimulateRequest
from backend.validation import (domain_loc, integration_steps, invalid, model_options, normalize_job,
                                normalize_simulation)
from heli_core.decision import ParameterError, dict_from_vector, get_preset
from heli_core.optimize import HyperparameterError, UnknownAlgorithmError, get_algorithm
from heli_core.options import ModelOptions, OptionError, options_for_profile
from heli_core.pid import PID_PARAM_NAMES, PID_PRESET
from heli_core.problem import ROBUST_SCENARIOS
from heli_core.scenarios import ScenarioError
from heli_core.spec import OptimizationSpec
from request_support import nest_cost

SETTINGS = Settings()
SHORT_OPTIONS = {"t_final": 2.0, "dt": 0.002}

# what passes pydantic (backend.schemas) but not validation.py: (change, loc, words in the message)
DOMAIN_REFUSALS = [
    ({"options": {"dt": "0.002"}}, ("options", "dt"), "number"),
    ({"options": {"roll_limit": 1}}, ("options", "roll_limit"), "true or false"),
    ({"iterations": 2001}, ("iterations",), "at most 2000", "HELITUNE_MAX_ITERATIONS"),
    ({"population": 201}, ("population",), "at most 200", "HELITUNE_MAX_POPULATION"),
    ({"hyperparameters": {"w0": 7}}, ("hyperparameters", "w0"), "between 0 and 2"),
    ({"algorithm": "ga", "population": 4, "hyperparameters": {"elite_count": 4}},
     ("hyperparameters", "elite_count"), "below popsize"),
    ({"options": {"t_final": 500}}, ("options", "t_final"), "between 0.1 and 120"),
    ({"options": {"integrator": "rk45"}}, ("options", "integrator"), "rk4"),
    ({"options": {"t_final": 120, "dt": 0.0001}, "iterations": 2000, "population": 200},
     ("iterations",), "HELITUNE_MAX_JOB_STEPS"),
    ({"algorithm": "simulated_annealing"}, ("algorithm",), "unknown algorithm", "mpso"),
    ({"hyperparameters": {"inertia": 0.5}}, ("hyperparameters", "inertia"), "unknown hyperparameter", "w0"),
    ({"options": {"gravity": 1.6}}, ("options", "gravity"), "unknown model option"),
    ({"options": {"t_final": 10**400}}, ("options", "t_final"), "integer of 1329 bits"),
]


def tiny_job(**overrides):
    return nest_cost({"algorithm": "pso", "iterations": 10, "population": 8, "seed": 1, "options": SHORT_OPTIONS}
                     | overrides)


def _refusal(call) -> tuple[tuple, str]:
    """(loc without "body", message) of the one error `call` raises."""
    with pytest.raises(RequestValidationError) as info:
        call()
    (error,) = info.value.errors()
    assert error["loc"][0] == "body" and error["type"] == "value_error"
    return tuple(error["loc"][1:]), error["msg"]


@pytest.mark.parametrize(("change", "loc", "words"), [(c, loc, w) for c, loc, *w in DOMAIN_REFUSALS],
                         ids=[".".join(loc) + f"-{i}" for i, (_, loc, *_) in enumerate(DOMAIN_REFUSALS)])
def test_bad_jobs_are_refused_naming_the_field_and_the_limit(change, loc, words):
    body = JobCreate(**tiny_job(**change))  # pydantic lets it through
    where, message = _refusal(lambda: normalize_job(body, SETTINGS))
    assert where == loc
    for word in words:
        assert word in message, message


def test_a_job_is_stored_as_it_will_run():
    body = JobCreate(**tiny_job(algorithm="mpso", hyperparameters={"elimination_period": 7}, seed=None,
                                options={"t_final": 2.0}))
    request = normalize_job(body, SETTINGS)
    assert 0 <= request["seed"] < 2**32
    seeds = {normalize_job(body, SETTINGS)["seed"] for _ in range(64)}
    assert len(seeds) > 1 and max(seeds) < 2**32  # drawn, 32 bits (the workers' numpy seed)
    defaults = {hp.name: hp.default for hp in get_algorithm("mpso").hyperparameters}
    assert request["hyperparameters"] == defaults | {"elimination_period": 7}
    assert request["options"] == ModelOptions(t_final=2.0).to_dict()
    assert request == OptimizationSpec.from_dict(request).to_dict()  # stored as is: the spec
    assert {k: v for k, v in request.items() if k not in ("seed", "hyperparameters", "options", "spec_version")} == \
        {k: v for k, v in body.model_dump().items() if k not in ("seed", "hyperparameters", "options", "label")}
    assert normalize_job(JobCreate(**tiny_job(seed=5)), SETTINGS)["seed"] == 5


def test_limits_from_the_settings_allow_exactly_the_limit():
    settings = Settings(max_iterations=10, max_population=8)
    normalize_job(JobCreate(**tiny_job(iterations=10, population=8)), settings)
    assert _refusal(lambda: normalize_job(JobCreate(**tiny_job(iterations=11)), settings)) == \
        (("iterations",), "must be at most 10 (HELITUNE_MAX_ITERATIONS), got 11")
    assert _refusal(lambda: normalize_job(JobCreate(**tiny_job(population=9)), settings)) == \
        (("population",), "must be at most 8 (HELITUNE_MAX_POPULATION), got 9")


@pytest.mark.parametrize("robust", [False, True])
def test_the_work_bound_counts_iterations_population_steps_and_robust_scenarios(robust):
    job = tiny_job(iterations=10, population=8, robust=robust, options={"t_final": 2.0, "dt": 0.002})
    work = 10 * 8 * 1000 * (len(ROBUST_SCENARIOS) if robust else 1)
    normalize_job(JobCreate(**job), Settings(max_job_steps=work))
    where, message = _refusal(lambda: normalize_job(JobCreate(**job), Settings(max_job_steps=work - 1)))
    assert where == ("iterations",)
    assert f"= {work:.3g} exceeds HELITUNE_MAX_JOB_STEPS = {work - 1:.3g}" in message


def test_a_population_below_the_algorithms_minimum_names_the_population():
    minimum = get_algorithm("de").min_popsize
    where, message = _refusal(lambda: normalize_job(JobCreate(**tiny_job(algorithm="de", population=minimum - 1)),
                                                    SETTINGS))
    assert where == ("population",) and str(minimum) in message


def test_huge_integers_in_the_options_are_refused_before_heli_core_converts_them():
    where, message = _refusal(lambda: model_options({"t_final": 2**1000}, "paper"))
    assert where == ("options", "t_final") and message == "must be a number, got an integer of 1001 bits"
    where, message = _refusal(lambda: model_options({"t_final": 2**999}, "paper"))  # 1000 bits: heli_core decides
    assert where == ("options", "t_final") and "between" in message
    assert model_options({"t_final": 3, "roll_limit": True}, "paper") == ModelOptions(t_final=3.0, roll_limit=True)


def test_domain_errors_point_at_their_place_in_the_request():
    assert domain_loc(HyperparameterError("w0", "bad")) == ("hyperparameters", "w0")
    assert domain_loc(UnknownAlgorithmError("nope")) == ("algorithm",)
    assert domain_loc(OptionError("dt", "bad")) == ("options", "dt")
    assert domain_loc(ParameterError("preset", "bad")) == ("preset",)
    assert domain_loc(ParameterError("params", "bad")) == ("params",)
    assert domain_loc(ParameterError("K_p", "bad")) == ("params", "K_p")
    assert domain_loc(ScenarioError("moon")) == ("scenario",)
    assert domain_loc(ValueError("no field")) == ()
    (error,) = invalid(("a", 1), "message").errors()
    assert error == {"loc": ("body", "a", 1), "msg": "message", "type": "value_error"}


# --- simulate ------------------------------------------------------------------------------

def _simulation(**fields):
    return SimulateRequest(**fields)


@pytest.mark.parametrize(("fields", "loc"), [
    ({}, ()), ({"preset": "paper_mpso", "job_id": 1}, ("job_id",)),
    ({"params": {"K_p": 1.0}, "preset": "paper_mpso"}, ("preset",)),
])
def test_a_simulation_needs_exactly_one_source(fields, loc):
    where, message = _refusal(lambda: normalize_simulation(_simulation(**fields), SETTINGS))
    assert where == loc and message.startswith("exactly one of params, preset, job_id must be given")


def test_a_preset_simulation_is_resolved_and_pid_baseline_implies_the_pid():
    call = normalize_simulation(_simulation(preset="paper_mpso", points=50), SETTINGS)
    assert call.controller == "fuzzy" and call.points == 50 and call.scenario == "nominal"
    assert list(call.params) == list(get_preset("paper_mpso")) and call.options == ModelOptions()
    assert call.param_dict() == dict_from_vector(get_preset("paper_mpso"))
    pid = normalize_simulation(_simulation(preset="pid_baseline"), SETTINGS)
    assert pid.controller == "pid" and list(pid.params) == list(PID_PRESET)
    assert pid.param_dict() == dict(zip(PID_PARAM_NAMES, map(float, PID_PRESET)))
    where, _ = _refusal(lambda: normalize_simulation(
        _simulation(preset="pid_baseline", controller="fuzzy"), SETTINGS))  # said fuzzy: not implied
    assert where == ("preset",)


def test_a_jobs_simulation_takes_its_scenario_and_options_unless_given():
    best = dict_from_vector(get_preset("helitune_de"))
    job_request = {"cost": {"scenario": "mass_half"}, "options": {"t_final": 3.0}}
    call = normalize_simulation(_simulation(job_id=4), SETTINGS, job_request, best)
    assert (call.scenario, call.options, call.controller) == ("mass_half", ModelOptions(t_final=3.0), "fuzzy")
    assert call.param_dict() == pytest.approx(best)
    given = normalize_simulation(_simulation(job_id=4, scenario="nominal", options={"t_final": 1.0}), SETTINGS,
                                 job_request, best)
    assert (given.scenario, given.options) == ("nominal", ModelOptions(t_final=1.0))
    with pytest.raises(JobConflict, match="job 4 has no parameters yet"):
        normalize_simulation(_simulation(job_id=4), SETTINGS, job_request, None)
    where, _ = _refusal(lambda: normalize_simulation(_simulation(job_id=4, controller="pid"), SETTINGS,
                                                     job_request, best))
    assert where == ("controller",)


def test_simulation_limits_allow_exactly_the_limit():
    settings = Settings(max_simulate_steps=1000, max_simulate_points=40)
    fields = {"preset": "paper_mpso", "options": {"t_final": 2.0, "dt": 0.002}}
    normalize_simulation(_simulation(**fields, points=40), settings)
    assert _refusal(lambda: normalize_simulation(_simulation(**fields, points=41), settings)) == \
        (("points",), "must be at most 40 (HELITUNE_MAX_SIMULATE_POINTS), got 41")
    where, message = _refusal(lambda: normalize_simulation(
        _simulation(preset="paper_mpso", options={"t_final": 2.002, "dt": 0.002}), settings))
    assert where == ("options", "t_final") and "1001 integration steps (t_final / dt, or t_final x controller_rate_hz x plant_substeps) exceeds HELITUNE_MAX_SIMULATE_STEPS = 1000" in message
    assert _refusal(lambda: normalize_simulation(_simulation(preset="paper_mpso", scenario="moon"), settings))[0] \
        == ("scenario",)


@pytest.mark.parametrize(("params", "loc", "word"), [
    ({n: 1.0 for n in PID_PARAM_NAMES[:-1]}, ("params", PID_PARAM_NAMES[-1]), "missing PID gain"),
    ({n: 1.0 for n in PID_PARAM_NAMES} | {"kq": 1.0}, ("params", "kq"), "unknown PID gain"),
    ({n: -1.0 for n in PID_PARAM_NAMES}, ("params", PID_PARAM_NAMES[0]), "between 0"),
])
def test_pid_gains_are_exactly_the_nine_names(params, loc, word):
    where, message = _refusal(lambda: normalize_simulation(_simulation(params=params, controller="pid"), SETTINGS))
    assert where == loc and word in message
    if word != "between 0":
        assert message.endswith("the PID gains are exactly " + ", ".join(PID_PARAM_NAMES))


def test_fuzzy_parameters_are_checked_by_heli_core_naming_the_parameter():
    values = dict_from_vector(get_preset("paper_mpso"))
    call = normalize_simulation(_simulation(params=values), SETTINGS)
    assert call.param_dict() == pytest.approx(values)
    where, _ = _refusal(lambda: normalize_simulation(_simulation(params=values | {"K_p": -5.0}), SETTINGS))
    assert where == ("params", "K_p")
    where, _ = _refusal(lambda: normalize_simulation(_simulation(preset="moon"), SETTINGS))
    assert where == ("preset",)


@pytest.mark.parametrize("nulls", [{"preset": None}, {"job_id": None, "params": None}])
def test_an_explicit_null_source_is_refused_at_that_field(nulls):
    where, message = _refusal(lambda: normalize_simulation(_simulation(**nulls), SETTINGS))
    first = next(name for name in ("params", "preset", "job_id") if name in nulls)
    assert where == (first,)
    assert message == "must not be null; give exactly one of params, preset, job_id and omit the others"


def test_no_source_at_all_says_none_was_given():
    _, message = _refusal(lambda: normalize_simulation(_simulation(), SETTINGS))
    assert message == "exactly one of params, preset, job_id must be given, got none"
    _, message = _refusal(lambda: normalize_simulation(_simulation(preset="paper_mpso", job_id=2), SETTINGS))
    assert message.endswith("got ['preset', 'job_id']")


def test_a_jobs_simulation_with_another_controller_says_why():
    where, message = _refusal(lambda: normalize_simulation(
        _simulation(job_id=4, controller="pid"), SETTINGS, {"cost": {"scenario": "nominal"}, "options": {}},
        dict_from_vector(get_preset("helitune_de"))))
    assert where == ("controller",) and message == "a job's parameters are fuzzy-controller parameters"


def test_a_jobs_simulation_keeps_the_jobs_profile_unless_another_is_given():
    best = dict_from_vector(get_preset("helitune_de"))
    rig = options_for_profile("rig", {"t_final": 3.0})
    job_request = {"cost": {"scenario": "nominal"}, "profile": "rig", "options": rig.to_dict()}
    assert normalize_simulation(_simulation(job_id=4), SETTINGS, job_request, best).options == rig
    # options given: on top of the job's profile, not of the default one
    call = normalize_simulation(_simulation(job_id=4, options={"t_final": 1.0}), SETTINGS, job_request, best)
    assert call.options == options_for_profile("rig", {"t_final": 1.0})
    # a profile given: that profile, not the job's resolved options
    call = normalize_simulation(_simulation(job_id=4, profile="paper"), SETTINGS, job_request, best)
    assert call.options == options_for_profile("paper", {})
    older = {"cost": {"scenario": "nominal"}, "options": {"t_final": 2.0}}  # a job stored before profiles existed
    call = normalize_simulation(_simulation(job_id=4, options={"dt": 0.002}), SETTINGS, older, best)
    assert call.options == options_for_profile("paper", {"dt": 0.002})


def test_a_sampled_loop_counts_its_plant_substeps_as_integration_steps():
    continuous = options_for_profile("paper", {"t_final": 2.0, "plant_substeps": 3})  # substeps unused
    sampled = options_for_profile("rig", {"t_final": 2.0, "plant_substeps": 3})
    assert not continuous.sampled and integration_steps(continuous) == continuous.n_steps == 2000
    assert integration_steps(sampled) == sampled.n_steps * 3 and sampled.n_steps == 2000


def test_the_work_bound_counts_the_step_check_as_three_simulations():
    job = tiny_job(iterations=10, population=8, step_check=True, options={"t_final": 2.0, "dt": 0.002})
    work = 10 * 8 * 1000 * 3  # the run, and the run with the step halved (twice the steps)
    normalize_job(JobCreate(**job), Settings(max_job_steps=work))
    where, message = _refusal(lambda: normalize_job(JobCreate(**job), Settings(max_job_steps=work - 1)))
    assert where == ("iterations",) and "simulations per candidate (3)" in message


@pytest.mark.parametrize(("field", "value"), [("effort_weight", -1.0), ("robust_aggregate", "median"),
                                              ("scenario", "moon"), ("step_tolerance", 0.1)])
def test_cost_options_are_checked_by_heli_core_even_past_the_schema(field, value):
    body = JobCreate(**tiny_job())
    body.cost = Cost.model_construct(**(body.cost.model_dump() | {field: value}))  # past pydantic's checks
    where, message = _refusal(lambda: normalize_job(body, SETTINGS))
    assert where == ("cost", field) and message.startswith(f"{field}: ")
    assert repr(value) in message or "needs step_check" in message


def test_a_field_error_a_route_lets_through_is_the_422_of_its_field():
    # the service's own handlers on a bare app with one route that raises heli_core's error as is
    from fastapi import FastAPI
    from fastapi.testclient import TestClient

    from backend.api.errors import install_error_handlers

    app = FastAPI()
    install_error_handlers(app)

    @app.post("/raise")
    def raise_option_error() -> None:
        raise OptionError("dt", "must be between 1e-05 and 0.01, got 0.5").with_prefix("spec")

    response = TestClient(app).post("/raise")
    assert response.status_code == 422
    assert response.json() == {"detail": [{"loc": ["body", "spec", "options", "dt"], "type": "value_error",
                                           "msg": "spec.options.dt: must be between 1e-05 and 0.01, got 0.5"}]}
