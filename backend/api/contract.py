"""The OpenAPI document as the contract: what pydantic generates, made exact from the Settings
and heli_core's registries, so a schema-valid request is one the service accepts.

- limits from the Settings: iterations, population, points;
- names as enums from the registries: algorithm, scenario, preset, model option names (each
  with its kind and range), hyperparameters per algorithm (a ``oneOf`` on ``algorithm``, each
  branch with that algorithm's names, ranges and minimum population);
- the one-source rule of a simulation (exactly one of params, preset, job_id) as a ``oneOf``
  whose branches admit only their own source; ``params`` has exactly the 25 fuzzy names (or the
  9 PID gains with ``controller: pid``) within their limits, so ``{}`` is not a source.

What JSON Schema cannot say stays in backend.validation, is listed under
``x-cross-field-rules`` of each schema and in docs/API.md: the work bound of a job, the
integration-step bound of a simulation, and the solvers' own cross-checks.
"""

from __future__ import annotations

import copy
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from heli_core.cost import COST_FIELDS
from heli_core.decision import PARAM_NAMES, PRESETS, VALUE_LIMITS
from heli_core.optimize import REGISTRY
from heli_core.options import MIN_CONTROLLER_RATE_HZ, OPTION_SPECS
from heli_core.pid import PID_PARAM_NAMES
from heli_core.scenarios import SCENARIOS
from heli_core.simulate import PID_GAIN_LIMIT, PID_PRESET_NAME

from ..core.config import MAX_SQLITE_INT, Settings
from ..schemas import MAX_SEED

SOURCES = ("params", "preset", "job_id")
OPTION_RULES = "the model options' own rules (after the profile): rotor_thrust_min < rotor_thrust_max; at most 2,000,000 plant steps per simulation (controller_rate_hz 0 or >= 10 Hz is in the schema)"
COST_RULES = [f"cost.{f.name} other than {f.default!r} needs cost.{f.needs}: true" for f in COST_FIELDS
              if f.needs and f.refused_without_need]  # CostSpec.check
JOB_RULES = ["iterations x population x integration steps (t_final / dt, or t_final x controller_rate_hz x "
             "plant_substeps; x4 when robust, x3 with the step check) <= HELITUNE_MAX_JOB_STEPS", OPTION_RULES,
             "the solvers' cross-checks (missing hyperparameters at their defaults): ga elite_count < population; "
             "ica n_imperialists <= population // 2; bat f_min <= f_max; aco archive_size != 1", *COST_RULES]
CAMPAIGN_RULES = ["every algorithm's run is a job: the job rules above for each (its work bound, its "
                  "hyperparameters' cross-checks), and population >= each algorithm's min_popsize "
                  "(GET /api/algorithms)", "runs x algorithms x iterations x population <= "
                  "HELITUNE_MAX_CAMPAIGN_EVALUATIONS", "hyperparameters only of algorithms in `algorithms`",
                  "the simulations' CPU hours (every candidate flying its whole time) <= "
                  "HELITUNE_MAX_CAMPAIGN_CPU_HOURS",
                  OPTION_RULES, *COST_RULES]
SIMULATE_RULES = ["integration steps (t_final / dt, or t_final x controller_rate_hz x plant_substeps) <= "
                  "HELITUNE_MAX_SIMULATE_STEPS", OPTION_RULES,
                  "job_id: the job exists (else 404) and has parameters (else 409)"]


def _option_schema(spec: Any) -> dict[str, Any]:
    if spec.kind == "choice":
        return {"type": "string", "enum": list(spec.choices), "default": spec.default}
    if spec.kind == "bool":
        return {"type": "boolean", "default": spec.default}
    if spec.name == "controller_rate_hz":  # 0 (continuous) or a real controller's rate: JSON Schema says it
        return {"type": "number", "anyOf": [{"const": 0}, {"minimum": MIN_CONTROLLER_RATE_HZ, "maximum": spec.high}],
                "default": spec.default}
    return {"type": "number", "minimum": spec.low, "maximum": spec.high, "default": spec.default}


def options_schema() -> dict[str, Any]:
    return {"type": "object", "additionalProperties": False, "description": "model options (GET /api/options)",
            "properties": {spec.name: _option_schema(spec) | {"description": spec.description}
                           for spec in OPTION_SPECS}}


def _hyperparameters_schema(info: Any) -> dict[str, Any]:
    props = {}
    for hp in info.hyperparameters:
        props[hp.name] = {"type": "integer" if hp.kind == "int" else "number", "minimum": hp.low,
                          "maximum": hp.high, "default": hp.default, "description": hp.description}
    return {"type": "object", "additionalProperties": False, "properties": props}


def fuzzy_params_schema() -> dict[str, Any]:
    return {"type": "object", "additionalProperties": False, "required": list(PARAM_NAMES),
            "properties": {name: {"type": "number", "minimum": float(low), "maximum": float(high)}
                           for name, (low, high) in zip(PARAM_NAMES, VALUE_LIMITS)}}


def pid_params_schema() -> dict[str, Any]:
    return {"type": "object", "additionalProperties": False, "required": list(PID_PARAM_NAMES),
            "properties": {name: {"type": "number", "minimum": 0.0, "maximum": PID_GAIN_LIMIT}
                           for name in PID_PARAM_NAMES}}


def _not_null(schema: dict[str, Any]) -> dict[str, Any]:
    """pydantic's `X | None` as X: null is not a value of these fields."""
    options = [s for s in schema.get("anyOf", []) if s.get("type") != "null"]
    if len(options) == 1:
        rest = {k: v for k, v in schema.items() if k not in ("anyOf", "default")}
        return rest | options[0]
    return schema


def job_create_schema(base: dict[str, Any], settings: Settings) -> dict[str, Any]:
    props = copy.deepcopy(base["properties"])
    props["iterations"]["maximum"] = settings.max_iterations
    props["population"]["maximum"] = settings.max_population
    props["options"] = options_schema()
    branches = []
    for name, info in REGISTRY.items():
        branch_props = props | {
            "algorithm": {"type": "string", "const": name, "description": info.label},
            "hyperparameters": _hyperparameters_schema(info),
            "population": props["population"] | {"minimum": max(props["population"].get("minimum", 2),
                                                                info.min_popsize)},
        }
        branches.append({"type": "object", "title": f"JobCreate ({name})", "additionalProperties": False,
                         "required": base.get("required", []), "properties": branch_props})
    return {"title": base.get("title", "JobCreate"), "description": base.get("description", ""),
            "oneOf": branches, "x-cross-field-rules": JOB_RULES,
            **({"examples": base["examples"]} if "examples" in base else {})}


def campaign_create_schema(base: dict[str, Any], settings: Settings) -> dict[str, Any]:
    """CampaignCreate with this service's limits, the registries' names and each algorithm's
    hyperparameters (what POST /api/campaigns accepts, except CAMPAIGN_RULES)."""
    schema = copy.deepcopy(base)
    props = schema["properties"]
    props["iterations"]["maximum"] = settings.max_iterations
    props["population"]["maximum"] = settings.max_population
    props["options"] = options_schema()
    props["algorithms"]["items"] = {"type": "string", "enum": list(REGISTRY)}
    props["hyperparameters"] = {"type": "object", "additionalProperties": False,
                                "description": props["hyperparameters"].get("description", ""),
                                "properties": {name: _hyperparameters_schema(info) for name, info in REGISTRY.items()}}
    schema["additionalProperties"] = False
    schema["x-cross-field-rules"] = CAMPAIGN_RULES
    return schema


def cost_schema(base: dict[str, Any]) -> dict[str, Any]:
    """Cost (a job's and a campaign's `cost`, POST /api/cost's body) closed to unknown fields,
    with the rules JSON Schema cannot state (COST_RULES)."""
    return copy.deepcopy(base) | {"additionalProperties": False, "x-cross-field-rules": COST_RULES}


def simulate_schema(base: dict[str, Any], settings: Settings, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """SimulateRequest (and the viewer's sources, with `extra` properties) as one branch per source."""
    common = {k: copy.deepcopy(v) for k, v in base["properties"].items() if k not in SOURCES and k != "controller"}
    common["points"]["maximum"] = settings.max_simulate_points
    common["scenario"] |= {"enum": list(SCENARIOS)}
    common["options"] = options_schema()
    common |= extra or {}
    fuzzy, pid = {"type": "string", "const": "fuzzy"}, {"type": "string", "const": "pid"}
    job_id = _not_null(base["properties"]["job_id"])
    branches = [
        ("fuzzy parameters", {"params": fuzzy_params_schema(), "controller": fuzzy}, ["params"]),
        ("PID gains", {"params": pid_params_schema(), "controller": pid}, ["params", "controller"]),
        ("a fuzzy preset", {"preset": {"type": "string", "enum": list(PRESETS)}, "controller": fuzzy}, ["preset"]),
        ("the PID preset", {"preset": {"type": "string", "const": PID_PRESET_NAME}, "controller": pid}, ["preset"]),
        ("a job's best parameters", {"job_id": job_id, "controller": fuzzy}, ["job_id"]),
    ]
    return {"title": base.get("title", "SimulateRequest"), "description": base.get("description", ""),
            "oneOf": [{"type": "object", "title": title, "additionalProperties": False, "required": required,
                       "properties": common | source} for title, source, required in branches],
            "x-cross-field-rules": SIMULATE_RULES,
            **({"examples": base["examples"]} if "examples" in base else {})}


def exact_integer_bounds(node: Any) -> None:
    """FastAPI writes integer bounds as floats (2**63 - 1 becomes 9.223372036854776e18, which is
    2**63: out of range); give integer schemas their bounds back as integers, SQLite's at most."""
    if isinstance(node, dict):
        if node.get("type") == "integer":
            for key in ("minimum", "maximum"):
                if isinstance(node.get(key), float) and node[key].is_integer():
                    node[key] = max(-MAX_SQLITE_INT - 1, min(MAX_SQLITE_INT, int(node[key])))
        for value in node.values():
            exact_integer_bounds(value)
    elif isinstance(node, list):
        for value in node:
            exact_integer_bounds(value)


def contract_openapi(app: FastAPI, settings: Settings) -> dict[str, Any]:
    """app.openapi(): generated once, then made exact (see the module)."""
    if app.openapi_schema is not None:
        return app.openapi_schema
    doc = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
    schemas = doc.get("components", {}).get("schemas", {})
    if "JobCreate" in schemas:
        schemas["JobCreate"] = job_create_schema(schemas["JobCreate"], settings)
    for name in ("CampaignCreate",):
        if name in schemas:
            schemas[name] = campaign_create_schema(schemas[name], settings)
    if "Cost" in schemas:
        schemas["Cost"] = cost_schema(schemas["Cost"])
    if "SimulateRequest" in schemas:
        schemas["SimulateRequest"] = simulate_schema(schemas["SimulateRequest"], settings)
    if "RobustnessRequest" in schemas:  # a simulation's source, and the sweep's own two fields
        base = schemas["RobustnessRequest"]
        extra = {k: copy.deepcopy(v) for k, v in base["properties"].items() if k in ("draws", "seed")}
        extra["draws"]["maximum"] = settings.max_robustness_draws
        extra["draws"]["default"] = min(extra["draws"].get("default", 1), settings.max_robustness_draws)
        schemas["RobustnessRequest"] = simulate_schema(base, settings, extra)
    for name in ("ViewerSource", "ViewerLoadRequest"):
        if name in schemas:
            base = schemas[name]
            extra = {k: v for k, v in base["properties"].items() if k in ("label", "compare", "autoplay")}
            schemas[name] = simulate_schema(base, settings, extra)
    if settings.token is None:  # nothing to present: say so (the routes are open)
        doc.get("components", {}).pop("securitySchemes", None)
        for item in doc["paths"].values():
            for operation in item.values():
                operation.pop("security", None)
                operation.get("responses", {}).pop("401", None)
    exact_integer_bounds(doc)
    for branch in schemas.get("JobCreate", {}).get("oneOf", []):  # a seed is not stored as an SQLite integer
        for option in branch["properties"]["seed"].get("anyOf", []):
            if option.get("type") == "integer":
                option["maximum"] = MAX_SEED
    app.openapi_schema = doc
    return doc
