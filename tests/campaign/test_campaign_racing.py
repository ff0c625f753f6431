"""A campaign's racing: each run's task races as the configuration says, its run file records how
many evaluations were raced and which iterations' means are bounds, and its result is the same
either way; so a folder resumes under either setting, and `--no-racing` reaches the runs."""

from __future__ import annotations

import json

from heli_core.campaign import CampaignConfig
from heli_core.campaign.runner import _payload, load_config, prepare_folder, run_task
from heli_core.cli import main

SHORT = {"t_final": 1.0, "dt": 0.002}


def _config(**overrides) -> CampaignConfig:
    return CampaignConfig(**({"runs": 1, "iterations": 4, "population": 12, "algorithms": ("pso",), "options": SHORT}
                             | overrides))


def _run(config: CampaignConfig, tmp_path) -> dict:
    return run_task(_payload(config, tmp_path, "pso", 0, checkpoint_seconds=60.0), lambda event: None, lambda: None)


def test_a_racing_run_records_its_bounds_and_finds_what_the_exact_run_finds(tmp_path):
    racing, exact = _run(_config(), tmp_path), _run(_config(racing=False), tmp_path)
    assert racing["nraced"] == sum(racing["history"]["raced"]) > 0 and any(racing["history"]["mean_is_bound"])
    assert exact["nraced"] == 0 and not any(exact["history"]["raced"]) and not any(exact["history"]["mean_is_bound"])
    for key in ("best_cost", "best_x", "nfev", "nit"):
        assert racing[key] == exact[key], key
    assert racing["history"]["best_cost"] == exact["history"]["best_cost"]


def test_a_folder_resumes_under_the_other_racing_setting_and_remembers_it(tmp_path):
    prepare_folder(_config(), tmp_path)
    assert load_config(tmp_path).racing is True
    assert prepare_folder(_config(racing=False), tmp_path).racing is False  # not refused: the same runs
    assert load_config(tmp_path) == _config(racing=False)
    assert prepare_folder(_config(runs=2), tmp_path, extend=True).racing is True


def test_no_racing_on_the_command_line_reaches_the_runs(tmp_path):
    out = tmp_path / "c"
    assert main(["campaign", "--algorithms", "pso", "--runs", "1", "--iterations", "3", "--population", "12",
                 "--option", "t_final=1", "--workers", "1", "--yes", "--no-racing", "--out", str(out)]) == 0
    assert json.loads((out / "campaign.json").read_text())["racing"] is False
    record = json.loads((out / "runs" / "pso-0.json").read_text())
    assert record["nraced"] == 0 and record["history"]["raced"] == [0, 0, 0]
