"""A campaign through the Dask executor: the same runs, seeds and results as in this process.

run_campaign on a LocalCluster of two worker processes (the session's `dask_cluster`), against
the same configuration run inline: every run completes, its record names a Dask worker's
process, and its history and best are those of the inline run (seeded runs, the same kernel:
where a run is evaluated must not change what it finds)."""

from __future__ import annotations

import json
import os

import pytest

from heli_core.campaign import CampaignConfig, build_report, run_campaign
from heli_core.task_pools import DaskTaskPool

from .test_campaign import InlineExecutor

CONFIG = CampaignConfig(runs=2, iterations=3, population=6, algorithms=("mpso", "de", "ica"),
                        options={"t_final": 1.0}, seed=7)


def _records(out):
    return {p.stem: json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))}


def test_a_campaign_on_dask_workers_finds_what_it_finds_in_process(dask_client, tmp_path):
    with DaskTaskPool(dask_client) as executor:
        on_dask = run_campaign(CONFIG, tmp_path / "dask", executor, log=lambda line: None, checkpoint_seconds=1e9)
    inline = run_campaign(CONFIG, tmp_path / "inline", InlineExecutor(), log=lambda line: None)
    planned = sorted(f"{a}-{r}" for a in CONFIG.algorithms for r in range(CONFIG.runs))
    assert not on_dask.failed and sorted(on_dask.completed) == planned
    assert sorted(inline.completed) == planned
    dask_runs, inline_runs = _records(tmp_path / "dask"), _records(tmp_path / "inline")
    assert sorted(dask_runs) == planned
    worker_pids = set(dask_client.run(os.getpid).values())
    assert {r["pid"] for r in dask_runs.values()} <= worker_pids and os.getpid() not in worker_pids
    for key, record in dask_runs.items():
        other = inline_runs[key]
        assert record["history"]["best_cost"] == other["history"]["best_cost"], key
        assert record["best_x"] == other["best_x"] and record["nfev"] == other["nfev"], key
    build_report(tmp_path / "dask")
    assert "Friedman" in (tmp_path / "dask" / "report.md").read_text()


def test_a_campaign_on_dask_can_be_extended_in_process(dask_client, tmp_path):
    """Runs done on the cluster are skipped when the folder is run again anywhere."""
    out = tmp_path / "c"
    with DaskTaskPool(dask_client) as executor:
        run_campaign(CONFIG, out, executor, log=lambda line: None, checkpoint_seconds=1e9)
    again = run_campaign(CONFIG, out, InlineExecutor(), log=lambda line: None)
    assert sorted(again.skipped) == sorted(_records(out)) and not again.completed
