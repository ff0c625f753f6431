"""The report from constructed run records (controlled final costs, no optimizer runs):
render_report touches no disk and agrees with build_report; the wording rules of an honest
report (a claim "holds" only with its test and a significant p; counts as sentences; a
diverged run shown as diverged, never as an RMSE); report.html is one self-contained file."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from heli_core.cost import COST_FIELD_NAMES, CostSpec
from heli_core.campaign import CampaignConfig, build_report
from heli_core.campaign.report import ReportOptions, render_report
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
    cost = CostSpec(**{k: settings.pop(k) for k in list(settings) if k in COST_FIELD_NAMES})
    config = CampaignConfig(runs=runs, iterations=4, population=6, algorithms=list(costs),
                            options={"t_final": 2.0}, cost=cost, **settings)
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


DIVERGING = np.full(25, 200.0)
DIVERGING[3] = DIVERGING[4] = 0.0  # K_p = K_d = 0: the adaptation explodes at once (tests/core/test_kernel.py)
HOLDS = re.compile(r"holds \((?P<test>[^,]+), p = (?P<p>[0-9.e-]+) < alpha = (?P<alpha>[0-9.]+), n = ")


def assert_every_holds_is_significant(markdown: str, test_name: str) -> int:
    """Every "holds" carries its test's name and a p below alpha; returns how many there are."""
    found = 0
    for line in markdown.splitlines():
        for start in [m.start() for m in re.finditer(r"\bholds\b", line)]:
            if line[:start].endswith("What "):  # the section's title
                continue
            match = HOLDS.match(line, start)
            assert match, f"'holds' without its test and significance: {line}"
            assert test_name in match["test"] and float(match["p"]) < float(match["alpha"]), line
            found += 1
    return found


@pytest.mark.parametrize("claim_test, name", [("mann_whitney", "Mann-Whitney"), ("wilcoxon", "Wilcoxon")])
def test_a_clear_difference_over_enough_runs_holds_with_its_test_and_p(claim_test, name):
    config, runs = constructed({"mpso": [0.20, 0.21, 0.22, 0.23, 0.24, 0.25],
                                "pso": [0.40, 0.41, 0.42, 0.43, 0.44, 0.45]})
    markdown = render_report(config, runs, options=ReportOptions(claim_test=claim_test))["markdown"]
    first = claims(markdown)[0]
    assert first.startswith("**MPSO's final cost is lower than PSO's: holds")
    assert assert_every_holds_is_significant(markdown, name) >= 1
    assert "not significant" not in first


def test_three_runs_cannot_hold_and_say_not_significant_at_n_3():
    config, runs = constructed({"mpso": [0.20, 0.21, 0.22], "pso": [0.40, 0.41, 0.42], "de": [0.3, 0.5, 0.6]})
    markdown = render_report(config, runs)["markdown"]
    assert assert_every_holds_is_significant(markdown, "Mann-Whitney") == 0
    mpso_vs_pso, against_each, friedman = claims(markdown)[:3]
    assert "not significant at n = 3 " in mpso_vs_pso and "Mann-Whitney" in mpso_vs_pso
    assert "cannot go below p = 0.0500" in mpso_vs_pso  # 1 / C(6, 3): three runs each cannot reach alpha
    assert "DE: not significant at n = 3 " in against_each
    assert "Friedman" in friedman and "not significant at n = 3 complete runs" in friedman


def test_a_stricter_alpha_turns_a_claim_that_held_into_not_significant():
    config, runs = constructed({"mpso": [0.20, 0.21, 0.22, 0.23, 0.24], "pso": [0.40, 0.41, 0.42, 0.43, 0.44]})
    loose = claims(render_report(config, runs, options=ReportOptions(alpha=0.05))["markdown"])[0]
    strict = claims(render_report(config, runs, options=ReportOptions(alpha=0.001))["markdown"])[0]
    assert ": holds (" in loose  # Mann-Whitney at 5 + 5: p = 1/252
    assert "not significant at n = 5 " in strict and "holds" not in strict


@pytest.mark.parametrize("field, value", [("alpha", 0), ("alpha", 1.5), ("alpha", True), ("claim_test", "t-test")])
def test_bad_report_options_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}: "):
        ReportOptions(**{field: value})


def test_a_diverged_run_is_reported_as_diverged_never_as_an_rmse():
    config, runs = constructed({"mpso": [0.20, 0.21], "pso": [0.40, 0.41]})
    penalty = float(config.problem()(DIVERGING[None, :])[0])
    assert penalty >= DIVERGED_COST
    runs[("pso", 0)] = record(config, "pso", 0, penalty, dict_from_vector(DIVERGING))  # PSO's best diverges...
    runs[("pso", 1)] = record(config, "pso", 1, penalty + 1.0, dict_from_vector(DIVERGING))
    rendered = render_report(config, runs)
    markdown = rendered["markdown"]
    shown = {f"{penalty:.4f}", f"{penalty:.2f}", f"{penalty + 1:.4f}", f"{penalty:.6f}"}
    assert not [s for s in shown if s in markdown], "a divergence penalty printed as a number"
    table5 = next(line for line in markdown.splitlines() if line.startswith("| PSO | 2 | 2 |"))
    assert table5.count("diverged") == 3  # best, median, worst
    pso_robust = next(c for c in claims(markdown) if c.startswith("**Best PSO under"))
    assert "in none of the 3 cases" in pso_robust and "Mass x0.5 diverged at t = " in pso_robust
    assert "(nominal diverged at t = " in pso_robust
    row = next(r for r in rendered["tables"]["table5"] if r["algorithm"] == "pso")
    assert row["diverged_runs"] == 2 and math.isnan(row["mean_bounded"])


def test_counts_read_as_sentences():
    config, runs = constructed({"mpso": [0.5], "pso": [0.6]})
    for key in runs:  # both bests diverge: no algorithm beats the PID baseline
        runs[key] = record(config, key[0], key[1], 150.0, dict_from_vector(DIVERGING))
    markdown = render_report(config, runs)["markdown"]
    pid = next(c for c in claims(markdown) if "PID baseline" in c)
    assert "the best run is below the PID's for none of the 2 algorithms" in pid
    assert "The lowest fuzzy RMSE is below the PID's in none of the 4 scenarios" in pid
    assert not re.search(r"\b(of 0 of|over 1 runs|1 runs)\b", markdown)
    assert "MPSO 150" not in markdown and "over its 0 bounded runs (1 of 1 diverged)" in markdown
    assert markdown.startswith("# Campaign report: 1 run x 2 algorithms")


def test_the_top_states_the_profile_and_the_cost():
    config, runs = constructed({"mpso": [0.2, 0.3], "pso": [0.4, 0.5]}, profile="rig", effort_weight=0.5)
    head = render_report(config, runs)["markdown"].split("## What holds")[0]
    assert "**Model profile:** `rig`" in head and "Quanser rig" in head
    assert "**Cost of a candidate:** RMSE + 0.5 IACS / T, scenario nominal" in head
    assert "PAPER_NOTES" not in head and "docs/PAPER.md" in head


def test_report_html_is_one_self_contained_file_with_every_figure():
    config, runs = constructed({"mpso": [0.2, 0.3], "pso": [0.4, 0.5]})
    page = render_report(config, runs)["html"]
    assert page.count("<figure id=") == 5  # Fig. 8 and the four robustness figures
    for name in ("fig8_rmse_evolution", "robustness_nominal", "robustness_disturbance"):
        assert f"<figure id='{name}'>" in page
    assert len(re.findall(r"plotly\.js v\d", page)) == 1  # plotly.js inline, once
    assert not re.search(r"<script[^>]+src=", page) and 'href="fig8' not in page and ".html\"" not in page


def test_a_campaign_with_no_finished_run_renders_and_claims_nothing():
    config, _ = constructed({"mpso": [0.2], "pso": [0.3]})
    rendered = render_report(config, {})
    assert claims(rendered["markdown"]) == ["No run has finished yet: there is nothing to test."]
    assert rendered["tables"]["table5"] == [] and "<figure id='fig8_rmse_evolution'>" in rendered["html"]


def test_converged_at_is_the_first_iteration_within_the_band_for_good():
    from heli_core.campaign.report import converged_at

    assert converged_at([2.0, 1.5, 1.009, 1.0]) == 3  # 1.009 is within 1 % of 1.0
    assert converged_at([2.0, 1.5, 1.02, 1.0]) == 4  # only the last iteration is
    assert converged_at([1.0, 1.0]) == 1
    assert converged_at([1.0, 1.5, 1.0]) == 3  # a curve that leaves the band again counts from its return
    assert converged_at([]) is None


def _shaped_runs(config, alg, settle_at):
    """Runs whose best-so-far falls from 2 to 1 linearly and then stays: converged at `settle_at`."""
    out = {}
    for r in range(config.runs):
        curve = [2.0 - (i / (settle_at - 1)) if i < settle_at else 1.0 for i in range(config.iterations)]
        rec = record(config, alg, r, 1.0)
        rec["history"]["best_cost"] = curve
        out[(alg, r)] = rec
    return out


@pytest.mark.parametrize("settle_at, verdict", [(30, "under the paper's 50"), (80, "not under the paper's 50")])
def test_the_convergence_claim_reads_the_median_curve(settle_at, verdict):
    config, _ = constructed({"mpso": [0.2, 0.3, 0.4], "pso": [0.4, 0.5, 0.6]})
    config = CampaignConfig(**{**config.__dict__, "iterations": 100})
    runs = {**_shaped_runs(config, "mpso", settle_at), **_shaped_runs(config, "pso", 90)}
    rendered = render_report(config, runs)
    conv = rendered["tables"]["convergence"]["algorithms"]
    # the band is 1 % of the final 1.0; the iteration before the fall lands is at 1 + 1/(settle_at - 1), outside it
    assert conv["mpso"]["median_curve"] == settle_at and conv["pso"]["median_curve"] == 90
    assert conv["mpso"]["runs_by_paper_iteration"] == (3 if settle_at <= 50 else 0)
    claim = next(c for c in claims(rendered["markdown"]) if c.startswith("**Convergence"))
    assert f"at iteration {settle_at} of 100: {verdict}" in claim and "PSO 90" in claim
    fig = rendered["figures"]["fig8"]
    marks = [t for t in fig.data if t.mode == "markers"]
    assert [list(t.x) for t in marks] == [[settle_at], [90]]


def test_the_robustness_table_shows_effort_saturation_and_chattering():
    config, runs = constructed({"mpso": [0.2], "pso": [0.4]})
    rendered = render_report(config, runs)
    rows = rendered["tables"]["robustness"]
    assert all(r["force_variation"] > 0 and 0 <= r["saturated"] <= 1 for r in rows if not r["diverged"])
    assert "| saturated | total variation [N/s] |" in rendered["markdown"]
    # the PID's cost is the campaign's own cost of its gains, and the claim compares the bests' with it
    assert math.isfinite(rendered["tables"]["pid_cost"])
    pid = next(c for c in claims(rendered["markdown"]) if "PID baseline" in c)
    below = [a for a, b in rendered["tables"]["table2"]["bests"].items() if b["rmse"] < rendered["tables"]["pid_cost"]]
    assert ("for none of" in pid) == (not below)
