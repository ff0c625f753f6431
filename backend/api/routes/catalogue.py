"""What can be asked for, straight from heli_core's registries."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query

from heli_core.cost import COST_FIELDS
from heli_core.decision import PRESETS, bounds_table, dict_from_vector
from heli_core.optimize import REGISTRY, SOLVERS
from heli_core.options import OPTION_SPECS, PROFILES, profile_scenarios
from heli_core.pid import PID_PARAM_NAMES, PID_PRESETS
from heli_core.scenarios import SCENARIOS

from ...schemas import ProfileName

router = APIRouter(prefix="/api", tags=["catalogue"])


def algorithm_entry(name: str) -> dict[str, Any]:
    """AlgorithmInfo.to_dict() with whether the solver races (a job's `racing` acts only then) and why."""
    return REGISTRY[name].to_dict() | {"race_safe": SOLVERS[name].race_safe, "race_rule": SOLVERS[name].race_rule}


@router.get("/algorithms", summary="The optimizers and their hyperparameters",
            description="Each with `race_safe` (a job's `racing` acts only for these) and `race_rule` (what its "
                        "racing compares, or why it does not race).",
            responses={200: {"content": {"application/json": {"example": [algorithm_entry("pso")]}}}})
async def algorithms() -> list[dict[str, Any]]:
    return [algorithm_entry(name) for name in REGISTRY]


def _presets() -> dict[str, Any]:
    return {
        "fuzzy": [{"name": name, "label": p["label"], "description": p["description"], "profile": p["profile"],
                   "source": p["source"], "params": dict_from_vector(p["vector"])} for name, p in PRESETS.items()],
        "pid": [{"name": name, "label": p["label"], "description": p["description"], "profile": p["profile"],
                 "poles": p["poles"], "params": dict(zip(PID_PARAM_NAMES, map(float, p["vector"])))}
                for name, p in PID_PRESETS.items()],
        "parameters": bounds_table(),
    }


@router.get("/presets", summary="Named parameter sets, and the bounds of the 25 parameters",
            responses={200: {"content": {"application/json": {"example": {
                "fuzzy": _presets()["fuzzy"][:1], "pid": _presets()["pid"], "parameters": bounds_table()[:2]}}}}})
async def presets() -> dict[str, Any]:
    return _presets()


@router.get("/scenarios", summary="The test cases (nominal, mass changes, disturbances)",
            description="Every scenario with its magnitudes: `mass_scale` (the body mass M_h; whether gravity "
                        "follows is the option `mass_model`) and the disturbance steps (N m with "
                        "`disturbance_channel` torque). `profiles`: the profiles judged on it (their robust "
                        "cost and presets); `?profile=` lists only that profile's, in its order.",
            responses={200: {"content": {"application/json": {"example": [SCENARIOS["disturbance_rig"].to_dict()]}}}})
async def scenarios(profile: Annotated[ProfileName | None, Query(description="only this profile's scenarios")] = None
                    ) -> list[dict[str, Any]]:
    if profile is None:
        return [scenario.to_dict() for scenario in SCENARIOS.values()]
    return [SCENARIOS[name].to_dict() for name in profile_scenarios(profile)]


@router.get("/options", summary="The model options, with defaults and limits",
            responses={200: {"content": {"application/json": {"example": [OPTION_SPECS[-3].to_dict()]}}}})
async def options() -> list[dict[str, Any]]:
    return [spec.to_dict() for spec in OPTION_SPECS]


@router.get("/cost-fields", summary="The cost fields of a job and a campaign, with defaults and limits",
            description="heli_core.cost.CostSpec's fields as the `cost` object of POST /api/jobs, POST "
                        "/api/campaigns and POST /api/cost takes them: kind (bool, choice, float), default, "
                        "label, limits (`low_open`: the lower one excluded), `nullable`, and `needs`: the switch "
                        "a field acts under (refused without it when `refused_without_need`). The forms are "
                        "made from this list.",
            responses={200: {"content": {"application/json": {"example": [COST_FIELDS[-1].to_dict()]}}}})
async def cost_fields() -> list[dict[str, Any]]:
    return [info.to_dict() for info in COST_FIELDS]


@router.get("/profiles", summary="The model profiles: named sets of option values",
            description="`options` holds the values a profile sets; every other option takes its default "
                        "(GET /api/options); `scenarios`: the ones a controller is judged on under it (the "
                        "robust cost's, in order). `profile` on jobs, simulate and the viewer takes a name.",
            responses={200: {"content": {"application/json": {"example": [PROFILES["rig"].to_dict()]}}}})
async def profiles() -> list[dict[str, Any]]:
    return [profile.to_dict() for profile in PROFILES.values()]
