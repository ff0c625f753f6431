"""--step-check: the campaign's cost is the worse RMSE of dt and dt/2; the report's check is plain."""

import pytest

from heli_core.cost import CostSpec
from heli_core.campaign.cli import add_campaign_command
from heli_core.campaign.config import CampaignConfig, CampaignConfigError


def test_step_check_reaches_the_problem_and_the_report_asks_for_the_plain_cost():
    config = CampaignConfig(runs=1, iterations=1, population=8, algorithms=("pso",), cost=CostSpec(step_check=True))
    assert config.problem().step_check is True
    assert config.problem(step_check=False).step_check is False
    assert CampaignConfig.from_dict(config.to_dict()).cost.step_check is True


def test_a_campaign_folder_is_not_resumed_with_a_different_step_check():
    before = CampaignConfig(runs=1, iterations=1, population=8, algorithms=("pso",))
    after = CampaignConfig(runs=1, iterations=1, population=8, algorithms=("pso",), cost=CostSpec(step_check=True))
    with pytest.raises(CampaignConfigError) as err:
        after.check_resumable(before)
    assert err.value.field == "step_check"


def test_the_command_line_flag():
    import argparse

    parser = argparse.ArgumentParser()
    add_campaign_command(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["campaign", "--step-check", "--quick"])
    from heli_core.campaign.cli import config_from_args
    assert config_from_args(args).cost.step_check is True
