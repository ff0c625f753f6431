"""A cost field is declared once, in heli_core.cost.CostSpec: a subclass that adds one (a
control-rate weight, as the next issues will) gets it checked, stored, described, in the API's
request model and schema, in the cost-field list the dashboard's forms are made from, in the CLI's
flags and in a campaign's configuration, with no other line written."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import pytest
from pydantic import ValidationError

from backend.schemas import cost_model
from heli_core.campaign import CampaignConfig
from heli_core.campaign.cli import add_cost_arguments
from heli_core.cost import COST_FIELDS, CostOptionError, CostSpec, cost_field
from heli_core.problem import HelicopterProblem


@dataclass(frozen=True)
class CostWithRate(CostSpec):
    control_rate_weight: float = cost_field(
        0.0, kind="float", label="Control-rate weight", low=0.0, high=10.0,
        description="mu of + mu * mean |du/dt| (a test's field)")

    def describe(self, *scenarios) -> str:
        return super().describe(*scenarios) + (f", + {self.control_rate_weight:g} |du/dt|" if self.control_rate_weight else "")


def test_the_new_field_is_listed_checked_and_stored():
    info = {f.name: f for f in CostWithRate.fields_info()}["control_rate_weight"]
    assert (info.kind, info.default, info.low, info.high, info.label) == ("float", 0.0, 0.0, 10.0, "Control-rate weight")
    assert [f.name for f in CostWithRate.fields_info()][:-1] == [f.name for f in COST_FIELDS]
    with pytest.raises(CostOptionError) as err:
        CostWithRate(control_rate_weight=11.0).check()
    assert err.value.loc == ("cost", "control_rate_weight") and "between 0 and 10" in str(err.value)
    cost = CostWithRate(control_rate_weight=2, robust=True).check()
    assert cost.control_rate_weight == 2.0 and isinstance(cost.control_rate_weight, float)
    assert CostWithRate.from_dict(cost.to_dict()) == cost and cost.to_dict()["control_rate_weight"] == 2.0
    assert cost.describe().endswith(", + 2 |du/dt|")
    with pytest.raises(CostOptionError):  # the plain CostSpec does not know it
        CostSpec.from_dict(cost.to_dict())


def test_the_new_field_is_in_the_request_model_and_its_schema():
    model = cost_model(CostWithRate, "CostWithRate")
    schema = model.model_json_schema()["properties"]["control_rate_weight"]
    assert (schema["minimum"], schema["maximum"], schema["default"], schema["title"]) == (0.0, 10.0, 0.0,
                                                                                          "Control-rate weight")
    assert model(control_rate_weight=3.0).to_spec() == CostWithRate(control_rate_weight=3.0)
    with pytest.raises(ValidationError) as err:
        model(control_rate_weight=12.0)
    assert err.value.errors()[0]["loc"] == ("control_rate_weight",)
    assert set(cost_model().model_fields) == {f.name for f in COST_FIELDS}  # the service's own model: CostSpec's


def test_the_new_field_is_a_cli_flag_and_travels_with_a_campaign_into_its_report():
    parser = argparse.ArgumentParser()
    add_cost_arguments(parser, CostWithRate.fields_info())
    args = parser.parse_args(["--control-rate-weight", "0.5", "--robust"])
    cost = CostWithRate(**{f.name: getattr(args, f.name) for f in CostWithRate.fields_info()})
    config = CampaignConfig(runs=1, iterations=1, population=6, algorithms=("pso",), cost=cost)
    assert config.to_dict()["cost"]["control_rate_weight"] == 0.5 and config.cost == cost
    assert config.cost_description.endswith(", + 0.5 |du/dt|")  # the sentence reports and job pages carry
    assert config.spec("pso").cost == cost  # each run's spec, and so each run's job, carries it


def test_a_problem_takes_the_cost_whole_or_field_by_field():
    whole = HelicopterProblem(CostSpec(robust=True, effort_weight=0.01))
    by_field = HelicopterProblem(robust=True, effort_weight=0.01)
    assert whole.cost == by_field.cost and by_field.robust is True and by_field.effort_weight == 0.01
    with pytest.raises(TypeError, match="unexpected keyword argument 'colour'"):
        HelicopterProblem(colour="red")
