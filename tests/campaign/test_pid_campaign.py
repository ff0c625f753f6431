"""A campaign that tunes the PID's 9 gains (``--controller pid``, issue 30 item 6): the same
optimizers on the same cost, each gain searched in the box that holds every pole-placement PID;
its runs, bests and report name the PID's gains, and a fuzzy folder refuses to resume as one."""

from __future__ import annotations

import json

import numpy as np
import pytest

from heli_core.campaign import CampaignConfig, CampaignConfigError
from heli_core.campaign.runner import prepare_folder
from heli_core.cli import main
from heli_core.pid import PID_PARAM_NAMES, PID_PRESETS, POLE_GRID, RIG_POLE_GRID, pid_gains_by_pole_placement, \
    pid_search_bounds
from heli_core.problem import HelicopterProblem
from heli_core.simulate import batch_cost

SMALL = ["--runs", "1", "--iterations", "3", "--population", "6", "--option", "t_final=2", "--seed", "3"]


def test_the_search_box_holds_every_pid_of_the_pole_grids():
    bounds = pid_search_bounds()
    assert bounds.shape == (9, 2) and np.all(bounds[:, 0] == 0) and np.all(bounds[:, 1] > 0)
    for grid in (POLE_GRID, RIG_POLE_GRID):
        for roll in grid["roll"]:
            for yaw in grid["yaw"]:
                for pitch in grid["pitch"]:
                    gains = pid_gains_by_pole_placement(roll, yaw, pitch)
                    assert np.all(gains <= bounds[:, 1] * (1 + 1e-12)), (roll, yaw, pitch)
    for preset in PID_PRESETS.values():
        assert np.all(preset["vector"] <= bounds[:, 1] * (1 + 1e-12))


def test_a_pid_problem_costs_the_pid_and_keeps_its_controller_when_stored():
    config = CampaignConfig(runs=1, iterations=2, population=4, algorithms=("gwo",), controller="pid",
                            options={"t_final": 2.0})
    problem = config.problem()
    assert problem.dim == 9 and np.array_equal(problem.bounds_for("mpso"), pid_search_bounds())
    again = HelicopterProblem.from_dict(problem.to_dict())
    assert again.controller == "pid"
    gains = PID_PRESETS["pid_baseline"]["vector"]
    assert problem(gains[None, :])[0] == pytest.approx(
        batch_cost(gains[None, :], scenario="nominal", options=config.model_options, controller="pid")[0], rel=1e-12)
    assert "controller" not in CampaignConfig(runs=1).problem().to_dict()  # a fuzzy run file is as before


def test_a_bad_controller_names_the_field():
    with pytest.raises(CampaignConfigError, match="controller: must be one of"):
        CampaignConfig(controller="lqr")


def test_a_pid_campaign_runs_end_to_end_and_reports_the_gains(tmp_path):
    out = tmp_path / "pid"
    assert main(["campaign", "--controller", "pid", "--algorithms", "mpso,gwo", *SMALL, "--workers", "1",
                 "--yes", "--out", str(out)]) == 0
    record = json.loads((out / "runs" / "gwo-0.json").read_text())
    assert list(record["params"]) == list(PID_PARAM_NAMES) and record["problem"]["controller"] == "pid"
    bounds = pid_search_bounds()
    x = np.array(record["best_x"])
    assert np.all((x >= bounds[:, 0]) & (x <= bounds[:, 1]))
    bests = json.loads((out / "bests.json").read_text())
    assert {bests["controllers"][a]["controller"] for a in ("mpso", "gwo")} == {"pid"}
    report = (out / "report.md").read_text()
    assert report.startswith("# Campaign report: 1 run x 2 algorithms, tuning the PID's gains")
    assert "| Kp_eps |" in report and "paper MPSO" not in report and "Optimized PID vs the PID baseline" in report
    # the best's recorded cost is what the campaign's problem gives for its gains
    config = CampaignConfig.from_dict(json.loads((out / "campaign.json").read_text()))
    assert config.problem()(x[None, :])[0] == pytest.approx(record["best_cost"], rel=1e-12)
    # a folder of PID runs is not resumed as a fuzzy campaign
    with pytest.raises(CampaignConfigError, match="controller"):
        prepare_folder(CampaignConfig(runs=1, iterations=3, population=6, algorithms=("mpso", "gwo"), seed=3,
                                      options={"t_final": 2.0}), out)
