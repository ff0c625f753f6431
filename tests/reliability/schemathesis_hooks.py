"""schemathesis hooks (SCHEMATHESIS_HOOKS) of test_schemathesis: leave out the bodies that break a
rule JSON Schema cannot state (listed as x-cross-field-rules in the schemas and in docs/API.md)."""

from __future__ import annotations

import os

import schemathesis

from backend.validation import integration_steps
from heli_core.cost import COST_FIELDS
from heli_core.optimize import REGISTRY
from heli_core.options import OptionError, ProfileError, options_for_profile

MAX_SIMULATE_STEPS = int(os.environ.get("HELITUNE_MAX_SIMULATE_STEPS", "200000"))


def resolved_options(source: dict):
    """The source's model options as the service resolves them (profile, then options), or
    "refused" when they break a rule between options (ModelOptions' own checks: a sampled
    rate of at least 10 Hz, rotor_thrust_min < rotor_thrust_max, at most 2,000,000 plant steps),
    or None when the body is not one this filter can judge (the schema decides)."""
    options, profile = source.get("options", {}), source.get("profile", "paper")
    if not isinstance(options, dict) or not isinstance(profile, str):
        return None
    try:
        return options_for_profile(profile, options)
    except (OptionError, ProfileError):
        return "refused"
    except (TypeError, ValueError, OverflowError):
        return None


def breaks_option_rules(source: dict) -> bool:
    return resolved_options(source) == "refused"


def breaks_step_bound(source: dict) -> bool:
    """A simulation source whose integration steps (t_final / dt, or t_final x controller_rate_hz
    x plant_substeps) exceed HELITUNE_MAX_SIMULATE_STEPS, or whose options break a rule."""
    options = resolved_options(source)
    if options is None:
        return False
    return options == "refused" or integration_steps(options) > MAX_SIMULATE_STEPS


def whole(value):
    """An integral float (2.0) as the int the service reads it as (backend.validation's
    integral_floats); anything else unchanged."""
    if isinstance(value, float) and not isinstance(value, bool) and value.is_integer():
        return int(value)
    return value


def breaks_solver_cross_check(job: dict) -> bool:
    """The solvers' own cross-checks of a hyperparameter against the population or another one
    (heli_core.optimize.*._check_configuration); absent hyperparameters take their defaults."""
    info = REGISTRY.get(job.get("algorithm"))
    hp, population = job.get("hyperparameters"), whole(job.get("population"))
    if info is None or not isinstance(hp, dict) or not isinstance(population, int):
        return False
    value = info.defaults() | hp
    rules = {"ga": lambda: value["elite_count"] < population,
             "ica": lambda: value["n_imperialists"] <= population // 2,
             "bat": lambda: value["f_min"] <= value["f_max"],
             "aco": lambda: value["archive_size"] != 1}
    try:
        return info.name in rules and not rules[info.name]()
    except (TypeError, KeyError):  # a negative case (wrong types): the schema already refuses it
        return False


def breaks_campaign_rules(campaign: dict) -> bool:
    """A campaign whose population is below an algorithm's min_popsize, or one of whose runs
    breaks a job rule (the solvers' cross-checks, the model options' rules)."""
    algorithms, population = campaign.get("algorithms"), whole(campaign.get("population"))
    hyperparameters = campaign.get("hyperparameters", {})
    if not isinstance(algorithms, list) or not isinstance(population, int) or not isinstance(hyperparameters, dict):
        return False
    infos = [REGISTRY[name] for name in algorithms if isinstance(name, str) and name in REGISTRY]
    if any(population < info.min_popsize for info in infos):
        return True
    chosen = {name.strip().lower() for name in algorithms if isinstance(name, str)}
    if any(isinstance(name, str) and name.strip().lower() in REGISTRY and name.strip().lower() not in chosen
           for name in hyperparameters):  # settings of an algorithm the campaign does not run
        return True
    return breaks_option_rules(campaign) or any(
        breaks_solver_cross_check({"algorithm": info.name, "population": population,
                                   "hyperparameters": hyperparameters.get(info.name, {})}) for info in infos)


def breaks_cost_rules(body: dict) -> bool:
    """A job's or a campaign's `cost`, or POST /api/cost's body, with a field set (a step_tolerance)
    whose switch (step_check) is off: COST_RULES, from heli_core.cost's `needs`."""
    cost = body.get("cost") if isinstance(body.get("cost"), dict) else body
    return any(field.needs and field.refused_without_need and field.name in cost
               and cost[field.name] != field.default and cost.get(field.needs) is not True
               for field in COST_FIELDS)


def keeps_the_schema_only_rules(body) -> bool:
    """False for a body that breaks one of the rules JSON Schema cannot state."""
    if not isinstance(body, dict):
        return True
    if breaks_cost_rules(body):
        return False
    if "algorithms" in body:  # a campaign: its evaluation bound holds at this server's limits
        return not breaks_campaign_rules(body)
    if "algorithm" in body:  # the work bound holds for every schema-valid job at this server's limits
        return not (breaks_solver_cross_check(body | {"hyperparameters": body.get("hyperparameters", {})})
                    or breaks_option_rules(body))
    sources = [body] + ([body["compare"]] if isinstance(body.get("compare"), dict) else [])
    return not any(breaks_step_bound(source) for source in sources)


@schemathesis.hook
def filter_body(context, body) -> bool:
    return keeps_the_schema_only_rules(body)


def breaks_export_profile_rule(case) -> bool:
    """GET /api/presets/{name}/export?profile= names a profile other than the preset's own (the
    preset was not tuned on it): a rule between the path and the query that no schema states."""
    from heli_core.decision import PRESETS
    from heli_core.pid import PID_PRESETS

    path_parameters, query = getattr(case, "path_parameters", None) or {}, getattr(case, "query", None) or {}
    if not str(getattr(case, "path", "")).endswith("/export") or "profile" not in query:
        return False
    record = PRESETS.get(path_parameters.get("name")) or PID_PRESETS.get(path_parameters.get("name"))
    return record is not None and query["profile"] != record["profile"]


@schemathesis.hook
def filter_failure(context, failure, case, response) -> bool:
    """The coverage phase builds bodies without filter_body: drop only a refusal (422) of a body
    that breaks one of those rules (or of an export asked under another profile than its preset's);
    every other failure stands."""
    if response.status_code == 422 and breaks_export_profile_rule(case):
        return False
    return response.status_code != 422 or keeps_the_schema_only_rules(case.body)
