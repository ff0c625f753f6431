"""The racing option above heli_core.optimize: a spec, a campaign configuration, the CLI and the
request models carry it (on by default; a stored one without it reads as on: racing is exact), a
bad value is refused naming the field, and the worker's objective wrapper races and logs the
raced flags, so a job run as the service runs it (run_job) reports bounds, not costs, as bounds."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from backend.campaign_schemas import CampaignCreate
from backend.campaigns import normalize_campaign
from backend.core.config import Settings
from backend.executors.base import JobSpec
from backend.executors.runner import EvaluationLog, run_job
from backend.schemas import JobCreate
from backend.validation import normalize_job
from heli_core.campaign import CampaignConfig
from heli_core.campaign.cli import RACING_HELP, config_from_args
from heli_core.campaign.config import CampaignConfigError
from heli_core.campaign.service_support import cli_arguments
from heli_core.cli import build_parser
from heli_core.optimize import SOLVERS
from heli_core.spec import OptimizationSpec, SpecError

SHORT = {"t_final": 2.0, "dt": 0.002}
SETTINGS = Settings()


def _spec(**overrides) -> OptimizationSpec:
    return OptimizationSpec.build(**({"algorithm": "pso", "iterations": 3, "population": 12, "seed": 1,
                                      "options": SHORT} | overrides))


def test_a_spec_races_by_default_stores_the_choice_and_reads_an_old_one_as_racing():
    assert _spec().racing is True
    off = _spec(racing=False)
    assert off.to_dict()["racing"] is False and OptimizationSpec.from_dict(off.to_dict()) == off
    stored_before = {k: v for k, v in _spec().to_dict().items() if k != "racing"}
    assert OptimizationSpec.from_dict(stored_before).racing is True  # racing is exact: an old job means the same
    assert off.solver().racing is False and _spec().solver().racing is True
    assert _spec(algorithm="ga").solver().racing is False  # asked, but ga is not race-safe


@pytest.mark.parametrize("value", ["yes", 1, None])
def test_a_spec_refuses_a_racing_that_is_not_a_bool(value):
    with pytest.raises(SpecError) as err:
        _spec(racing=value)
    assert err.value.loc == ("racing",) and str(err.value) == f"racing: must be true or false, got {value!r}"


def test_a_campaign_carries_racing_into_every_runs_spec_and_reads_an_old_file_as_racing():
    config = CampaignConfig(runs=1, iterations=2, population=12, algorithms=("pso", "ga"), options=SHORT,
                            racing=False)
    assert config.to_dict()["racing"] is False and CampaignConfig.from_dict(config.to_dict()) == config
    assert all(config.spec(alg, 0).racing is False for alg in config.algorithms)
    old = {k: v for k, v in config.to_dict().items() if k != "racing"}
    assert CampaignConfig.from_dict(old).racing is True
    assert "--no-racing" in cli_arguments(config) and "--no-racing" not in cli_arguments(CampaignConfig.from_dict(old))
    with pytest.raises(CampaignConfigError) as err:
        CampaignConfig(runs=1, iterations=2, population=12, algorithms=("pso",), racing="no")
    assert err.value.loc == ("racing",) and "racing: must be true or false, got 'no'" == str(err.value)
    # racing changes the work, not the runs: a folder resumes or grows under either setting
    racing = CampaignConfig.from_dict(old)
    config.check_resumable(racing)
    assert racing.extended(config).racing is True and config.extended(racing).racing is False


def test_the_campaign_command_has_no_racing_and_says_what_racing_is():
    parser = build_parser()
    base = ["campaign", "--algorithms", "pso", "--runs", "1", "--iterations", "2", "--population", "12"]
    assert config_from_args(parser.parse_args(base)).racing is True
    assert config_from_args(parser.parse_args([*base, "--no-racing"])).racing is False
    off = CampaignConfig(algorithms=("pso",), racing=False)  # the service's campaign as a CLI command
    assert config_from_args(parser.parse_args(["campaign", *cli_arguments(off)])) == off
    assert "exact" in RACING_HELP and "race-safe" in RACING_HELP
    assert all(name in RACING_HELP for name, cls in SOLVERS.items() if cls.race_safe)


def test_the_request_models_take_a_bool_racing_and_refuse_anything_else():
    body = {"algorithm": "pso", "iterations": 2, "population": 12, "seed": 1, "options": SHORT}
    assert JobCreate(**body).racing is True
    assert normalize_job(JobCreate(**body, racing=False), SETTINGS)["racing"] is False
    campaign = {k: v for k, v in body.items() if k != "algorithm"} | {"algorithms": ["pso", "ga"], "runs": 1}
    for model, fields in ((JobCreate, body), (CampaignCreate, campaign)):
        for bad in ("true", 1, None):
            with pytest.raises(ValidationError) as err:
                model(**fields, racing=bad)
            assert [e["loc"] for e in err.value.errors()] == [("racing",)]
    config, requests = normalize_campaign(CampaignCreate(**campaign, racing=False), SETTINGS)
    assert config.racing is False and all(r["racing"] is False for r in requests.values())
    assert normalize_campaign(CampaignCreate(**campaign), SETTINGS)[0].racing is True
    described = JobCreate.model_json_schema()["properties"]["racing"]
    assert described["default"] is True and "exact" in described["description"]


def test_the_evaluation_log_races_through_the_problem_and_keeps_the_flags():
    problem = _spec().problem()
    log = EvaluationLog(problem)
    bounds = np.asarray(problem.bounds_for("pso"), dtype=float)
    X = np.random.default_rng(0).uniform(bounds[:, 0], bounds[:, 1], size=(12, len(bounds)))
    exact = problem(X)
    thresholds = np.full(12, np.median(exact))
    costs, raced = log.race(X, thresholds)
    assert raced.any() and not raced.all()
    assert np.array_equal(costs[~raced], exact[~raced]) and np.all(costs[raced] > thresholds[raced])
    log(X[:3])  # an exact call (the initial population) between races: no flags of its own
    taken = log.take()
    assert taken["raced"] == [*raced.tolist(), False, False, False]
    assert taken["costs"][:12] == costs.tolist() and len(taken["params"]) == 15
    assert log.take() == {"params": [], "costs": [], "raced": []}


@pytest.mark.parametrize("racing", [True, False])
def test_a_job_run_as_the_worker_runs_it_reports_its_raced_evaluations(racing):
    events = []
    assert run_job(JobSpec(1, _spec(iterations=4, racing=racing).to_dict()), lambda k, p: events.append((k, p))) == "done"
    iterations = [p for k, p in events if k == "iteration"]
    done = next(p for k, p in events if k == "done")
    flags = [f for p in iterations for f in p["evaluations"]["raced"]]
    assert [p["raced"] for p in iterations] == [sum(p["evaluations"]["raced"]) for p in iterations]
    assert done["nraced"] == iterations[-1]["nraced"] == sum(flags) == sum(p["raced"] for p in iterations)
    assert (done["nraced"] > 0) is racing and any(p["mean_is_bound"] for p in iterations) is racing
    exact = _spec(iterations=4, racing=False).solver()
    for _ in exact:
        pass
    result = exact.result()
    assert done["best_cost"] == result.fun and done["best_x"] == result.x.tolist()  # exact: the same run
