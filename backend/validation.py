"""Request checks that need the Settings or heli_core's registries, as 422s that name the field.

Pydantic (backend.schemas) has already checked types and hard caps; here heli_core's own
validators decide (algorithm names, hyperparameter ranges and cross-checks, model options,
parameters), so a job that reaches the database is one a worker can run.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from typing import Any

import numpy as np
from fastapi.exceptions import RequestValidationError

from heli_core.decision import ParameterError, dict_from_vector
from heli_core.errors import FieldError
from heli_core.options import ModelOptions, OptionError, ProfileError, options_for_profile
from heli_core.pid import PID_PARAM_NAMES, PID_PRESETS
from heli_core.scenarios import ScenarioError, get_scenario
from heli_core.simulate import resolve_params
from heli_core.spec import Limit, OptimizationSpec, SpecLimits

from .core.config import Settings
from .jobs import JobConflict
from .schemas import JobCreate, SimulateRequest

SOURCES = ("params", "preset", "job_id")


def invalid(loc: tuple[str | int, ...], message: str) -> RequestValidationError:
    """A 422 in FastAPI's shape for the body field at `loc`."""
    return RequestValidationError([{"loc": ("body", *loc), "msg": message, "type": "value_error"}])


def domain_loc(exc: ValueError) -> tuple[Any, ...]:
    """Where in a request a heli_core validation error points: a FieldError says so (its loc)."""
    return exc.loc if isinstance(exc, FieldError) else ()


def domain_error(exc: FieldError) -> RequestValidationError:
    """heli_core's validation error as the 422 of the request field it names."""
    return invalid(exc.loc, str(exc))


def _no_huge_integers(values: dict[str, Any]) -> None:
    for name, value in values.items():  # heli_core's float checks overflow on huge integers
        if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 1000:
            raise invalid(("options", name), f"must be a number, got an integer of {value.bit_length()} bits")


def model_options(values: dict[str, Any], profile: str) -> ModelOptions:
    """The profile's options with ``values`` on top (individual options win)."""
    _no_huge_integers(values)
    try:
        return options_for_profile(profile, values)
    except (OptionError, ProfileError) as exc:
        raise domain_error(exc) from None


def integration_steps(options: ModelOptions) -> int:
    """Plant integration steps of one simulation: a sampled controller's substeps count."""
    return options.n_steps * (options.plant_substeps if options.sampled else 1)


def check_scenario(name: str) -> None:
    """A 422 at scenario unless heli_core knows the name."""
    try:
        get_scenario(name)
    except ScenarioError as exc:
        raise domain_error(exc) from None


def spec_limits(settings: Settings) -> SpecLimits:
    """The Settings' bounds of one job, named as the messages name them."""
    return SpecLimits(iterations=Limit(settings.max_iterations, "HELITUNE_MAX_ITERATIONS"),
                      population=Limit(settings.max_population, "HELITUNE_MAX_POPULATION"),
                      work_steps=Limit(settings.max_job_steps, "HELITUNE_MAX_JOB_STEPS"))


def job_spec(body: JobCreate, settings: Settings) -> OptimizationSpec:
    """The request as it will run: heli_core's OptimizationSpec, built and checked (seed drawn when
    null, hyperparameters and options filled in); a 422 naming the field otherwise."""
    _no_huge_integers(body.options)
    try:
        return OptimizationSpec.build(
            algorithm=body.algorithm, iterations=body.iterations, population=body.population,
            seed=body.seed if body.seed is not None else secrets.randbits(32), hyperparameters=body.hyperparameters,
            cost=body.cost.to_spec(), options=body.options, profile=body.profile, bound_policy=body.bound_policy,
            racing=body.racing, limits=spec_limits(settings))
    except FieldError as exc:
        raise domain_error(exc) from None


def _at_most(field: str, value: int, limit: int, setting: str) -> None:
    if value > limit:
        raise invalid((field,), f"must be at most {limit} ({setting}), got {value}")


def normalize_job(body: JobCreate, settings: Settings) -> dict[str, Any]:
    """What a job stores: its checked spec, as is (OptimizationSpec.to_dict)."""
    return job_spec(body, settings).to_dict()


@dataclass(frozen=True)
class SimulationCall:
    """Checked arguments of heli_core.simulate.simulate, and the points to keep."""

    params: np.ndarray
    scenario: str
    options: ModelOptions
    controller: str
    points: int

    def param_dict(self) -> dict[str, float]:
        if self.controller == "pid":
            return dict(zip(PID_PARAM_NAMES, map(float, self.params)))
        return dict_from_vector(self.params)


def normalize_simulation(body: SimulateRequest, settings: Settings,
                         job_request: dict[str, Any] | None = None,
                         job_params: dict[str, float] | None = None) -> SimulationCall:
    """Check a simulate request; for job_id the caller passes the job's request and its best
    parameters (None if it has none yet: JobConflict once the request itself is valid)."""
    nulls = [name for name in SOURCES if name in body.model_fields_set and getattr(body, name) is None]
    if nulls:  # an explicit null is not "absent": leave the field out instead
        raise invalid((nulls[0],), "must not be null; give exactly one of params, preset, job_id and omit the others")
    given = [name for name in SOURCES if getattr(body, name) is not None]
    if len(given) != 1:
        raise invalid((given[1],) if len(given) > 1 else (),
                      f"exactly one of {', '.join(SOURCES)} must be given, got {given or 'none'}")
    explicit = body.model_fields_set
    controller = body.controller
    if body.preset in PID_PRESETS and "controller" not in explicit:
        controller = "pid"
    scenario, options, profile = body.scenario, body.options, body.profile
    if body.job_id is not None:
        if controller != "fuzzy":
            raise invalid(("controller",), "a job's parameters are fuzzy-controller parameters")
        assert job_request is not None, "the caller looks the job up"
        if job_params is None:
            raise JobConflict(f"job {body.job_id} has no parameters yet")
        scenario = scenario if "scenario" in explicit else job_request["cost"]["scenario"]
        profile = profile if "profile" in explicit else job_request.get("profile", profile)
        if not explicit & {"options", "profile"}:  # the job's resolved options as they ran
            options = job_request["options"]
    check_scenario(scenario)
    opts = model_options(options, profile)
    if integration_steps(opts) > settings.max_simulate_steps:
        raise invalid(("options", "t_final"), f"{integration_steps(opts)} integration steps (t_final / dt, or "
                                              f"t_final x controller_rate_hz x plant_substeps) exceeds "
                                              f"HELITUNE_MAX_SIMULATE_STEPS = {settings.max_simulate_steps}")
    _at_most("points", body.points, settings.max_simulate_points, "HELITUNE_MAX_SIMULATE_POINTS")
    source: Any = body.preset if body.preset is not None else (job_params or body.params)
    if controller == "pid" and isinstance(source, dict):  # heli_core would raise KeyError or ignore extras
        missing = [name for name in PID_PARAM_NAMES if name not in source]
        unknown = sorted(set(source) - set(PID_PARAM_NAMES))
        if missing or unknown:
            raise invalid(("params", (missing or unknown)[0]),
                          f"{'missing' if missing else 'unknown'} PID gain; the PID gains are exactly "
                          f"{', '.join(PID_PARAM_NAMES)}")
    try:
        params = resolve_params(source, controller)
    except ParameterError as exc:
        raise domain_error(exc) from None
    return SimulationCall(params, scenario, opts, controller, body.points)
