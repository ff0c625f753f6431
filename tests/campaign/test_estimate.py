"""Honest progress: the time estimate from a probe of the campaign's own cost (evaluations
counted as the runs make them, runs scheduled as the executor does), the confirmation above
10 minutes, and the progress a campaign reports (throughput from the iterations done since
the start, never from resumed ones). No timed assertions: the figures are in docs/BENCHMARKS.md."""

from __future__ import annotations

import argparse
import json
import os
import pty
import re
import subprocess
import sys
from pathlib import Path

import pytest

from heli_core.campaign import CampaignConfig
from heli_core.campaign.cli import confirm_start
from heli_core.campaign.estimate import (CONFIRM_ABOVE_SECONDS, estimate_campaign, evaluations_per_run,
                                         format_duration, schedule_seconds)
from heli_core.campaign.progress import ProgressBar
from heli_core.campaign.runner import CampaignProgress, _payload, run_task
from heli_core.cli import main
from heli_core.cost import CostSpec

ROOT = Path(__file__).resolve().parents[2]
PAPER_SIZE = CampaignConfig()  # 8 x 25 x 500 x 30: hours on any machine this runs on
NOWHERE = Path("/nonexistent-campaign-folder")  # no checkpoints to resume from


@pytest.mark.parametrize("alg, hyperparameters, tolerance", [
    ("mpso", {"elimination_period": 2}, 0), ("ga", {}, 0), ("de", {}, 0), ("bat", {}, 0),
    ("ica", {}, 0.15),  # ICA's count depends on the landscape (empires collapse); the free objective is not ours
])
def test_the_counted_evaluations_are_those_a_real_run_makes(alg, hyperparameters, tolerance, tmp_path):
    config = CampaignConfig(runs=1, iterations=5, population=8, algorithms=(alg,), options={"t_final": 0.3},
                            hyperparameters={alg: hyperparameters})
    counted, _ = evaluations_per_run(config, alg)
    result = run_task(_payload(config, tmp_path, alg, 0, checkpoint_seconds=60.0), lambda e: None, lambda: None)
    assert counted == pytest.approx(result["nfev"], rel=tolerance)


def test_runs_go_to_the_first_free_worker():
    assert schedule_seconds([3, 1, 1, 1], workers=2) == 3
    assert schedule_seconds([2, 2, 2], workers=2) == 4
    assert schedule_seconds([2, 2, 2], workers=1) == 6
    assert schedule_seconds([5], workers=4) == 5


def test_durations_read_as_people_say_them():
    assert [format_duration(s) for s in (42, 720, 3 * 3600 + 5 * 60, 50 * 3600)] == ["42 s", "12 min", "3 h 05 min",
                                                                                      "2 d 2 h"]


def test_the_estimate_covers_only_the_runs_to_do_and_says_it_is_an_estimate():
    config = CampaignConfig(runs=3, iterations=4, population=6, algorithms=("mpso", "pso"), options={"t_final": 0.3})
    every = estimate_campaign(config, workers=1, probe_seconds=0)
    some = estimate_campaign(config, workers=1, runs=[("pso", 2)], probe_seconds=0)
    assert (every.runs, every.evaluations) == (6, 6 * 6 * 5) and (some.runs, some.evaluations) == (1, 30)
    assert every.probe_evaluations == 6 and every.seconds > 0
    assert some.describe().startswith("about ") and "an estimate" in some.describe()
    assert json.loads(json.dumps(every.to_dict()))["text"] == every.describe()
    half = estimate_campaign(config, workers=1, runs=[("pso", 2)], probe_seconds=0, iterations_done={("pso", 2): 2})
    assert half.evaluations == 15  # a run resumed at iteration 2 of 4 counts the half it has left


def cli_args(**changes) -> argparse.Namespace:
    return argparse.Namespace(**{"scheduler": None, "workers": None, "probe_seconds": 0.0, "yes": False, **changes})


def test_above_ten_minutes_it_asks_and_a_no_does_not_start(capsys):
    asked = []
    todo = PAPER_SIZE.planned()
    assert not confirm_start(PAPER_SIZE, NOWHERE, todo, cli_args(), ask=lambda q: asked.append(q) or "n",
                             interactive=True)
    assert asked and "start it? [y/N]" in asked[0]
    assert confirm_start(PAPER_SIZE, NOWHERE, todo, cli_args(), ask=lambda q: "y", interactive=True)
    out = capsys.readouterr().out
    assert "estimate: about " in out and f"{len(todo)} run(s)" in out


def test_above_ten_minutes_yes_or_a_non_interactive_shell_goes_on_and_says_so(capsys):
    def never(question):
        raise AssertionError("asked")

    todo = PAPER_SIZE.planned()
    assert confirm_start(PAPER_SIZE, NOWHERE, todo, cli_args(yes=True), ask=never, interactive=True)
    assert confirm_start(PAPER_SIZE, NOWHERE, todo, cli_args(), ask=never, interactive=False)
    out = capsys.readouterr().out
    assert out.count("estimate: about ") == 2 and "not a terminal, so starting without a confirmation" in out
    assert CONFIRM_ABOVE_SECONDS == 600


def test_helitune_campaign_with_no_flags_asks_first_and_writes_nothing_when_declined(tmp_path):
    """The paper-size campaign from a terminal: the estimate, the question, 'n', nothing written."""
    out = tmp_path / "paper"
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "heli_core.cli", "campaign", "--out", str(out),
                             "--probe-seconds", "0"], stdin=slave, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            cwd=ROOT, text=True)
    os.close(slave)
    os.write(master, b"n\n")
    try:
        output, _ = proc.communicate(timeout=300)
    finally:
        os.close(master)
    assert proc.returncode == 1, output
    assert "8 algorithms x 25 runs, 500 iterations x population 30" in output
    assert "estimate: about " in output and "start it? [y/N]" in output and "campaign not started" in output
    assert not out.exists()


def test_on_a_terminal_a_tqdm_bar_shows_iterations_runs_and_throughput(tmp_path):
    master, slave = pty.openpty()  # a bare pty reports no size: the bar must still be drawn
    proc = subprocess.Popen([sys.executable, "-m", "heli_core.cli", "campaign", "--algorithms", "mpso,pso", "--runs",
                             "1", "--iterations", "2", "--population", "6", "--option", "t_final=0.5", "--workers",
                             "1", "--probe-seconds", "0", "--out", str(tmp_path / "c")],
                            stdin=slave, stdout=slave, stderr=slave, cwd=ROOT)
    os.close(slave)
    chunks = []
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(master)
    assert proc.wait(timeout=300) == 0
    screen = b"".join(chunks).decode(errors="replace")
    assert "\rcampaign: 100%|" in screen and re.search(r"\| 4/4 \[[0-9:]+<[0-9:]+, +[0-9.]+(it/s|s/it), runs 2/2\]",
                                                        screen)
    assert "[2/2] " in screen  # the per-run lines are written above the bar


def test_throughput_and_eta_count_only_the_iterations_done_since_the_start():
    resumed = CampaignProgress(runs_done=1, runs_total=4, iterations_done=50, iterations_total=100,
                               iterations_at_start=40, elapsed=10.0)
    assert resumed.throughput == 1.0 and resumed.eta_seconds == 50.0
    fresh = CampaignProgress(0, 4, 40, 100, 40, 60.0)
    assert fresh.throughput is None and fresh.eta_seconds is None
    assert "no iteration finished yet" in fresh.describe() and "nan" not in fresh.describe()


def test_a_log_gets_tqdm_lines_without_carriage_returns(tmp_path):
    log = (tmp_path / "log.txt").open("w+")
    bar = ProgressBar(file=log, interactive=False, status_seconds=0.0)
    bar(CampaignProgress(0, 4, 0, 100, 0, 1.0))
    bar(CampaignProgress(2, 4, 50, 100, 0, 10.0))
    bar(CampaignProgress(4, 4, 100, 100, 0, 20.0))
    bar(CampaignProgress(4, 4, 100, 100, 0, 20.0))  # the same line is not repeated
    log.seek(0)
    lines = log.read().splitlines()
    assert "\r" not in "".join(lines) and len(lines) == 3
    assert "50/100" in lines[1] and "runs 2/4" in lines[1] and "5.00it/s" in lines[1] and "00:10<00:10" in lines[1]
    assert lines[2].startswith("campaign: 100%")


def test_a_campaign_prints_its_estimate_then_its_progress(tmp_path, capsys):
    args = ["campaign", "--algorithms", "mpso,pso", "--runs", "1", "--iterations", "2", "--population", "6",
            "--option", "t_final=0.5", "--workers", "1", "--probe-seconds", "0", "--out", str(tmp_path / "c")]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "estimate: about " in captured.out and "(an estimate: 2 run(s)" in captured.out
    assert "not a terminal" not in captured.out  # a short campaign starts without a word more
    assert "4/4 [" in captured.err and "runs 2/2" in captured.err


def test_the_estimate_measures_what_racing_saves_for_the_algorithms_that_race():
    config = CampaignConfig(runs=1, iterations=3, population=8, algorithms=("pso", "ga"), profile="rig",
                            options={"t_final": 1.0}, cost=CostSpec(robust=True, robust_aggregate="worst"))
    both = estimate_campaign(config, workers=1, probe_seconds=0)
    assert both.raced_runs == 1 and 0.0 < both.race_factor  # pso races, ga does not
    assert "1 of them racing at" in both.describe()
    ga = estimate_campaign(CampaignConfig(runs=1, iterations=3, population=8, algorithms=("ga",), profile="rig",
                                          options={"t_final": 1.0}), workers=1, probe_seconds=0)
    assert ga.raced_runs == 0 and ga.race_factor == 1.0 and "racing" not in ga.describe()


def test_a_campaign_without_racing_is_estimated_without_it():
    config = CampaignConfig(runs=1, iterations=3, population=8, algorithms=("pso",), profile="rig",
                            options={"t_final": 1.0}, racing=False)
    estimate = estimate_campaign(config, workers=1, probe_seconds=0)
    assert estimate.raced_runs == 0 and estimate.race_factor == 1.0


def test_the_probe_runs_on_one_workers_threads_and_gives_them_back():
    """The probe measures what one worker does: it runs on cores // workers numba threads (a second
    thread on one population gains less than a second worker does), and the process's own thread
    count is back afterwards."""
    import numba

    from heli_core.task_pools import available_cores

    config = CampaignConfig(runs=2, iterations=3, population=6, algorithms=("pso",), options={"t_final": 0.3})
    before = numba.get_num_threads()
    cores = min(available_cores(), numba.config.NUMBA_NUM_THREADS)
    lone = estimate_campaign(config, workers=1, probe_seconds=0)
    assert lone.threads == cores
    shared = estimate_campaign(config, workers=max(2, cores), probe_seconds=0)
    assert shared.threads == 1 and "on 1 thread(s)" in shared.describe()
    assert numba.get_num_threads() == before


def test_a_probe_batch_is_as_small_as_the_costs_size_asks():
    """The service's estimate probes batches of at most 8 candidates, and fewer where one candidate's
    simulations are long (issue 29 item 1: a few seconds of probe whatever the request): a 100 kHz
    controller on four scenarios over 20 s is one candidate a batch, the paper's cost eight."""
    from heli_core.campaign.estimate import candidate_cpu_seconds, probe_batch_within

    assert probe_batch_within(PAPER_SIZE, 1.0, 8) == 8
    fast_rate = CampaignConfig(runs=3, iterations=1, population=10, algorithms=("mpso", "de"),
                               cost=CostSpec(robust=True, robust_aggregate="worst", effort_weight=0.01),
                               options={"controller_rate_hz": 99999.0, "t_final": 20.0})
    assert candidate_cpu_seconds(fast_rate) > 1.0 > 8 * candidate_cpu_seconds(PAPER_SIZE)
    assert probe_batch_within(fast_rate, 1.0, 8) == 1
    step_checked = CampaignConfig(runs=1, iterations=1, population=10, algorithms=("pso",), profile="rig",
                                  cost=CostSpec(robust=True, step_check=True))
    assert candidate_cpu_seconds(step_checked) == pytest.approx(
        candidate_cpu_seconds(CampaignConfig(runs=1, iterations=1, population=10, algorithms=("pso",), profile="rig",
                                             cost=CostSpec(robust=True))) * 3)
