"""What a candidate's cost is, declared once: ``CostSpec``, a frozen record of the cost fields.

Each field of CostSpec carries its own metadata (``cost_field``): kind, default, limits, label,
a description and which switch it needs. Everything else is derived from that one declaration:
the checks (``CostSpec.check``), the API's request model and its schema (backend.schemas builds
them from ``COST_FIELDS``), the dashboard's cost form (GET /api/cost-fields), the CLI's flags,
the stored jobs and campaigns (``to_dict``/``from_dict``) and the sentence reports carry
(``describe``). What a field *does* is HelicopterProblem's (heli_core.problem); adding a field is
a line here and, if it changes the cost, a line there (docs/ARCHITECTURE.md, "One cost, declared once").
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields, replace
from typing import Any

from .errors import FieldError
from .options import PAPER_SCENARIOS, PROFILES
from .scenarios import SCENARIOS

ROBUST_SCENARIOS = PAPER_SCENARIOS  # the robust cost's four unless the profile has its own
ROBUST_AGGREGATES = ("mean", "worst")
MAX_EFFORT_WEIGHT = 1000.0
STEP_PENALTY = 1.0  # added to a candidate whose cost moves by more than step_tolerance (step check)
COST_KINDS = ("choice", "bool", "float")


class CostOptionError(FieldError):
    """A bad cost field; names the field, its loc is ("cost", field) (where requests nest it)."""

    loc_prefix = ("cost",)


def cost_field(default: Any, *, kind: str, label: str, description: str, hint: str = "", choices: tuple[str, ...] = (),
               low: float | None = None, high: float | None = None, low_open: bool = False,
               nullable: bool = False, needs: str | None = None, refused_without_need: bool = True) -> Any:
    """A CostSpec field with the metadata every consumer reads (see CostField)."""
    assert kind in COST_KINDS, kind
    return field(default=default, metadata={"cost": {
        "kind": kind, "label": label, "description": description, "hint": hint or description,
        "choices": tuple(choices), "low": low,
        "high": high, "low_open": low_open, "nullable": nullable, "needs": needs,
        "refused_without_need": refused_without_need}})


@dataclass(frozen=True)
class CostField:
    """One cost field as the API lists it (GET /api/cost-fields) and the forms render it.

    ``low_open``: the lower limit is excluded (0 < x). ``nullable``: None is a value (no
    penalty, say). ``needs``: the bool field it acts under (the form disables it while that is
    off); with ``refused_without_need`` a value other than the default without it is an error,
    otherwise it is ignored. ``hint``: the short line a form shows under the field."""

    name: str
    kind: str
    default: Any
    label: str
    description: str
    hint: str = ""
    choices: tuple[str, ...] = ()
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    nullable: bool = False
    needs: str | None = None
    refused_without_need: bool = True

    def check(self, value: Any) -> Any:
        """The value as stored (an int given for a float becomes a float); CostOptionError naming
        the field and its limit otherwise."""
        if value is None and self.nullable:
            return None
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise CostOptionError(self.name, f"must be true or false, got {value!r}")
            return value
        if self.kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise CostOptionError(self.name, f"unknown {self.name} {value!r}; must be one of {list(self.choices)}")
            return value
        if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
                or (self.low is not None and (value <= self.low if self.low_open else value < self.low))
                or (self.high is not None and value > self.high)):
            raise CostOptionError(self.name, f"must be a number {self.range_text()}"
                                             f"{' or null' if self.nullable else ''}, got {value!r}")
        return float(value)

    def range_text(self) -> str:
        if self.low is not None and self.high is not None:
            return f"in ({self.low:g}, {self.high:g}]" if self.low_open else f"between {self.low:g} and {self.high:g}"
        if self.low is not None:
            return f"{'above' if self.low_open else 'of at least'} {self.low:g}"
        return f"of at most {self.high:g}" if self.high is not None else ""

    @property
    def flag(self) -> str:
        """The CLI's flag (--step-tolerance)."""
        return "--" + self.name.replace("_", "-")

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["choices"] = list(self.choices)
        return out


@dataclass(frozen=True)
class CostSpec:
    """A candidate's cost: J = RMSE + effort_weight IACS / T per scenario (eqs. 19, 21), on one
    scenario or aggregated over the four, optionally the worse of dt and dt/2 (docs/MODEL.md)."""

    scenario: str = cost_field(
        "nominal", kind="choice", label="Scenario", choices=tuple(SCENARIOS), hint="without the robust cost",
        description="the scenario of the cost (without the robust cost): a name from GET /api/scenarios")
    robust: bool = cost_field(
        False, kind="bool", label="Robust cost", description="cost over the four scenarios (see robust_aggregate)",
        hint="cost over all four scenarios")
    robust_aggregate: str = cost_field(
        "mean", kind="choice", label="Over the scenarios", choices=ROBUST_AGGREGATES, needs="robust",
        refused_without_need=False, description="with the robust cost: the mean or the worst over the four scenarios",
        hint="with the robust cost")
    effort_weight: float = cost_field(
        0.0, kind="float", label="Effort weight λ", low=0.0, high=MAX_EFFORT_WEIGHT,
        description="lambda of the cost RMSE + lambda IACS / T per scenario (0: RMSE alone)",
        hint="J = RMSE + λ IACS / T; 0: RMSE alone")
    step_check: bool = cost_field(
        False, kind="bool", label="Step check",
        description="also simulate with the plant step halved and cost the worse of the two (three times the "
                    "simulations)", hint="the worse of the plant step and half of it (3x the work)")
    step_tolerance: float | None = cost_field(
        None, kind="float", label="Step tolerance", low=0.0, high=1.0, low_open=True, nullable=True,
        needs="step_check", hint="with the step check: a cost that moves more than this is penalised",
        description=f"with the step check: a candidate whose cost moves by more than this when the plant step is "
                    f"halved costs {STEP_PENALTY:g} more (a step-dependent controller is not one to publish); "
                    f"null: no penalty")

    @classmethod
    def fields_info(cls) -> tuple[CostField, ...]:
        """Every cost field with its metadata, in declaration order."""
        return tuple(CostField(name=f.name, default=None if f.default is MISSING else f.default, **f.metadata["cost"])
                     for f in fields(cls))

    def check(self) -> "CostSpec":
        """This cost, checked: each field against its metadata, then each field against the switch
        it needs. Returns the stored form (floats as floats); raises CostOptionError."""
        infos = self.fields_info()
        values = {info.name: info.check(getattr(self, info.name)) for info in infos}
        for info in infos:
            if info.needs and info.refused_without_need and values[info.name] != info.default and not values[info.needs]:
                raise CostOptionError(info.name, f"needs {info.needs} (it acts only with it)")
        return replace(self, **values)

    def describe(self, robust_scenarios: tuple[str, ...] = ROBUST_SCENARIOS) -> str:
        """One line that says what a candidate's cost is, for reports and job pages (the robust
        cost over ``robust_scenarios``: the profile's)."""
        per = "RMSE" if self.effort_weight == 0 else f"RMSE + {self.effort_weight:g} IACS / T"
        where = (f"the {self.robust_aggregate} over {', '.join(robust_scenarios)}" if self.robust
                 else f"scenario {self.scenario}")
        check = "; the worse of the plant step and half of it" if self.step_check else ""
        if self.step_check and self.step_tolerance is not None:
            check += f", + {STEP_PENALTY:g} when the two differ by more than {self.step_tolerance:g}"
        return f"{per}, {where}{check}"

    @property
    def scenarios(self) -> tuple[str, ...]:
        """The scenarios one candidate is simulated on."""
        return ROBUST_SCENARIOS if self.robust else (self.scenario,)

    @property
    def simulations(self) -> int:
        """Simulations of one candidate (the step check's half step counts twice: twice the steps)."""
        return len(self.scenarios) * (3 if self.step_check else 1)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> "CostSpec":
        """The fields given, the others their default; an unknown field is a CostOptionError."""
        data = dict(data or {})
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise CostOptionError(unknown[0], f"unknown cost field; the cost fields are "
                                              f"{', '.join(f.name for f in fields(cls))}")
        return cls(**data)


COST_FIELDS: tuple[CostField, ...] = CostSpec.fields_info()
COST_FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in COST_FIELDS)


assert all(set(p.scenarios) <= set(SCENARIOS) for p in PROFILES.values())
