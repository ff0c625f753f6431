"""A short campaign end to end (all eight algorithms, tiny budgets, T = 2 s): every table and
figure, resume, checkpoints, the same runs on Dask, and exit code 2 on bad input."""

from __future__ import annotations

import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

from heli_core.campaign import CampaignConfig, build_report, load_runs, run_campaign
from heli_core.campaign.cli import config_from_args
from heli_core.campaign.runner import _payload, run_task
from heli_core.cli import build_parser, main
from heli_core.task_pools import TaskPool, TaskHandle

SMALL = ["--runs", "2", "--iterations", "3", "--population", "6", "--option", "t_final=2", "--seed", "5"]
FILES = ["campaign.json", "tables.json", "report.md", "report.html", "fig8_rmse_evolution.html",
         *[f"robustness_{s}.html" for s in ("nominal", "mass_half", "mass_1_5", "disturbance")],
         *[f"tables/{t}.csv" for t in ("table2_params", "table3_iacs", "table5_summary", "table6_wilcoxon",
                                       "table7_friedman", "robustness", "step_check")]]


def snapshot(folder: Path) -> dict[str, tuple[int, bytes]]:
    return {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted((folder / "runs").glob("*.json"))}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign") / "small"
    assert main(["campaign", "--algorithms", "all", *SMALL, "--workers", "2", "--out", str(out)]) == 0
    return out


def test_every_table_and_figure_is_written(campaign):
    for name in FILES:
        assert (campaign / name).is_file() and (campaign / name).stat().st_size > 0, name
    tables = json.loads((campaign / "tables.json").read_text())
    assert [row["algorithm"] for row in tables["table5"]] == ["mpso", "pso", "ga", "aco", "ica", "gwo", "bat", "de"]
    assert all(row["n"] == 2 for row in tables["table5"])
    assert [row["other"] for row in tables["table6"]["rows"]] == ["pso", "ga", "aco", "ica", "gwo", "bat", "de"]
    assert len(tables["table7"]["mean_ranks"]) == 8 and sum(tables["table7"]["mean_ranks"]) == pytest.approx(36)
    assert len(tables["step_check"]) == 8 and len(tables["robustness"]) == 9 * 4  # 8 bests + PID, 4 scenarios
    report = (campaign / "report.md").read_text()
    for text in ("paper best", "paper statistic", "What holds", "MPSO vs PSO", "PID baseline", "Step size"):
        assert text in report
    record = json.loads((campaign / "runs" / "mpso-0.json").read_text())
    assert len(record["history"]["best_cost"]) == 3 and len(record["params"]) == 25
    assert np.all(np.diff(record["history"]["best_cost"]) <= 0)  # best so far
    assert record["best_cost"] == record["history"]["best_cost"][-1]


def test_rerun_skips_finished_runs_and_redoes_a_missing_one(campaign, capsys):
    before = snapshot(campaign)
    (campaign / "runs" / "de-1.json").unlink()
    capsys.readouterr()
    assert main(["campaign", "--algorithms", "all", *SMALL, "--workers", "1", "--out", str(campaign)]) == 0
    assert "15 finished runs kept, 1 to run" in capsys.readouterr().out
    after = snapshot(campaign)
    assert {k: v for k, v in after.items() if k != "de-1.json"} == {k: v for k, v in before.items() if k != "de-1.json"}
    redone, original = json.loads(after["de-1.json"][1]), json.loads(before["de-1.json"][1])
    assert redone["best_cost"] == original["best_cost"] and redone["params"] == original["params"]  # same seed


def test_the_same_campaign_on_dask_gives_the_same_runs(campaign, dask_cluster, tmp_path):
    out = tmp_path / "on_dask"
    assert main(["campaign", "--algorithms", "mpso,pso", *SMALL, "--scheduler", dask_cluster.scheduler_address,
                 "--out", str(out)]) == 0
    config = CampaignConfig.from_dict(json.loads((out / "campaign.json").read_text()))
    local, remote = load_runs(campaign, config), load_runs(out, config)
    assert len(remote) == 4
    assert {k: r["best_cost"] for k, r in remote.items()} == {k: local[k]["best_cost"] for k in remote}


class InlineExecutor(TaskPool):
    """Runs each task at once in the calling thread (for the runner's own logic)."""

    def submit(self, fn, payload, on_event=None):
        import concurrent.futures as cf

        future = cf.Future()
        future.set_result(fn(payload, on_event or (lambda e: None), lambda: None))
        handle = TaskHandle("inline", future, None, lambda: None)
        handle._drained.set()
        return handle

    def close(self):
        pass


def test_an_interrupted_run_resumes_from_its_checkpoint(tmp_path):
    config = CampaignConfig(runs=1, iterations=6, population=6, algorithms=("mpso",), options={"t_final": 1.0})
    events = []
    full = run_task(_payload(config, tmp_path, "mpso", 0, checkpoint_seconds=0.0), events.append, lambda: None)
    third = next(e for e in events if e["kind"] == "checkpoint" and e["iteration"] == 3)
    out = tmp_path / "resumed"
    (out / "checkpoints").mkdir(parents=True)
    (out / "checkpoints" / "mpso-0.pkl").write_bytes(pickle.dumps({"iteration": 3, "state": third["state"]}))
    outcome = run_campaign(config, out, InlineExecutor(), log=lambda line: None)
    assert outcome.completed == ["mpso-0"] and not (out / "checkpoints" / "mpso-0.pkl").exists()
    record = json.loads((out / "runs" / "mpso-0.json").read_text())
    assert record["resumed_from"] == 3
    assert record["history"]["best_cost"] == full["history"]["best_cost"] and record["best_x"] == full["best_x"]
    build_report(out)  # a one-algorithm campaign still gives a report
    assert "Friedman" in (out / "report.md").read_text()


@pytest.mark.parametrize("extra, field", [
    (["--algorithms", "nope"], "algorithms"),
    (["--runs", "0"], "runs"),
    (["--iterations", "-1"], "iterations"),
    (["--population", "1"], "population"),
    (["--bound-policy", "loose"], "bound_policy"),
    (["--scenario", "moon"], "moon"),
    (["--option", "dt=5"], "dt"),
    (["--option", "bogus=1"], "bogus"),
    (["--hyperparameter", "mpso.bogus=1"], "bogus"),
    (["--hyperparameter", "nope.w0=1"], "hyperparameters"),
    (["--workers", "0"], "workers"),
    (["--population", "4"], "population: ica"),  # ICA's own check: n_imperialists <= popsize / 2
])
def test_bad_input_exits_2_naming_the_field(extra, field, tmp_path, capsys):
    assert main(["campaign", "--quick", "--out", str(tmp_path / "x"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and field in err


def test_a_folder_of_another_campaign_is_refused(campaign, tmp_path, capsys):
    other = tmp_path / "copy"
    shutil.copytree(campaign, other)
    assert main(["campaign", "--algorithms", "all", *SMALL[:2], "--iterations", "4", *SMALL[4:],
                 "--out", str(other)]) == 2
    assert "iterations" in capsys.readouterr().err


def test_quick_mode_sizes():
    parser = build_parser()
    quick = config_from_args(parser.parse_args(["campaign", "--quick"]))
    assert (quick.runs, quick.iterations, quick.population, len(quick.algorithms)) == (3, 20, 10, 8)
    assert quick.model_options.t_final == 20.0  # the model is not cut
    assert config_from_args(parser.parse_args(["campaign", "--quick", "--runs", "1"])).runs == 1
    full = config_from_args(parser.parse_args(["campaign"]))
    assert (full.runs, full.iterations, full.population) == (25, 500, 30)


def test_run_seeds_depend_only_on_campaign_seed_algorithm_and_run():
    a = CampaignConfig(runs=3, algorithms=("mpso", "pso"), seed=1)
    b = CampaignConfig(runs=5, algorithms=("de", "pso"), seed=1)
    assert a.run_seed("pso", 2) == b.run_seed("pso", 2)
    assert len({a.run_seed(alg, r) for alg in ("mpso", "pso") for r in range(3)}) == 6
    assert CampaignConfig(seed=2).run_seed("pso", 2) != a.run_seed("pso", 2)
