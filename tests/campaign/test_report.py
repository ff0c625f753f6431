"""The report from constructed run records (controlled final costs, no optimizer runs):
render_report touches no disk and agrees with build_report; the wording rules of an honest
report (a claim "holds" only with its test and a significant p; counts as sentences; a
diverged run shown as diverged, never as an RMSE); report.html is one self-contained file."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from heli_core.campaign import CampaignConfig, build_report
from heli_core.campaign.report import render_report
from heli_core.campaign.runner import RUN_FORMAT, run_name, write_json_atomic
from heli_core.decision import PRESETS, dict_from_vector
from heli_core.kernel import DIVERGED_COST

GOOD = dict_from_vector(PRESETS["helitune_de"]["vector"])


def record(config: CampaignConfig, alg: str, run: int, cost: float, params: dict | None = None) -> dict:
    """A finished run's record as runner._save_run writes it, with a chosen final cost."""
    curve = list(np.linspace(cost * 2, cost, config.iterations))
    return {"format": RUN_FORMAT, "status": "completed", "algorithm": alg, "run": run,
            "seed": config.run_seed(alg, run), "population": config.population, "iterations": config.iterations,
            "params": params or GOOD, "best_cost": cost, "best_x": list((params or GOOD).values()),
            "nfev": config.population * config.iterations, "nit": config.iterations, "elapsed": 1.0,
            "history": {"iteration": list(range(1, config.iterations + 1)), "best_cost": curve}}


def constructed(costs: dict[str, list[float]], **settings) -> tuple[CampaignConfig, dict]:
    runs = len(next(iter(costs.values())))
    config = CampaignConfig(runs=runs, iterations=4, population=6, algorithms=list(costs),
                            options={"t_final": 2.0}, **settings)
    return config, {(a, r): record(config, a, r, c) for a, values in costs.items() for r, c in enumerate(values)}


def claims(markdown: str) -> list[str]:
    section = markdown.split("## What holds", 1)[1].split("\n## ", 1)[0]
    return [line[2:] for line in section.splitlines() if line.startswith("- ")]


def test_render_report_touches_no_disk_and_build_report_writes_the_same(tmp_path, monkeypatch):
    config, runs = constructed({"mpso": [0.2, 0.3, 0.25], "pso": [0.4, 0.5, 0.45]})
    monkeypatch.chdir(tmp_path)
    rendered = render_report(config, runs)
    assert list(tmp_path.iterdir()) == []
    assert {"tables", "markdown", "html"} <= set(rendered)
    assert [row["algorithm"] for row in rendered["tables"]["table5"]] == ["mpso", "pso"]
    out = tmp_path / "c"
    write_json_atomic(out / "campaign.json", config.to_dict())
    for (alg, run), rec in runs.items():
        write_json_atomic(out / "runs" / f"{run_name(alg, run)}.json", rec)
    tables = build_report(out)
    assert tables["table5"] == rendered["tables"]["table5"]
    assert (out / "report.md").read_text() == rendered["markdown"]
