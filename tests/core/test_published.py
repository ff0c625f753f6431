"""Every figure we publish is data in the repository that this test recomputes.

- heli_core/data/presets/*.json: each preset's RMSE, IACS, boundedness, peak demanded thrust,
  saturated fraction and RMSE with the plant step halved, per scenario, under its profile;
- docs/results/*.json: the bests of the campaigns quoted in docs/RESULTS.md, the same figures;
- docs/RESULTS.md quotes those numbers (each controller's nominal RMSE, as printed there);
- docs/RESULTS.md's generated sections (Part 4, the paper-size study) are what the campaign's
  report gives from the folder's runs, word for word, and their claims point the way the runs do
  (recomputed here with scipy and numpy, not through the report's code);
- the rig presets meet what a rig needs (bounded everywhere, rotors within limits, the cost
  unmoved by a finer plant step).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from heli_core.campaign.published import published_section, section_of
from heli_core.campaign.runner import load_config, load_runs
from heli_core.pid import PID_PRESETS
from heli_core.pid_tuning import rig_pid_problem

from heli_core.options import options_for_profile, profile_scenarios
from heli_core.preset_data import load_preset_files
from heli_core.pid_tuning import RIG_STEP_TOLERANCE
from heli_core.preset_figures import preset_metrics

ROOT = Path(__file__).resolve().parents[2]
RESULT_FILES = sorted((ROOT / "docs" / "results").glob("*.json")) + sorted((ROOT / "docs" / "results").glob("*/bests.json"))
RESULTS_TEXT = (ROOT / "docs" / "RESULTS.md").read_text()
SECTIONS = re.findall(r"<!-- generated from docs/results/([\w.-]+) by tools/publish_study.py", RESULTS_TEXT)
PRESET_FILES = load_preset_files()
TOL = 1e-9


def _assert_same(recorded: dict, fresh: dict, where: str, profile: str) -> None:
    assert set(recorded) == set(profile_scenarios(profile)), where
    for scenario, figures in fresh.items():
        for key, value in figures.items():
            old = recorded[scenario][key]
            if isinstance(value, bool):
                assert old is value, f"{where} {scenario}.{key}"
            else:
                assert math.isclose(old, value, rel_tol=TOL, abs_tol=TOL), f"{where} {scenario}.{key}: {old} vs {value}"


@pytest.mark.parametrize("name", list(PRESET_FILES))
def test_every_preset_file_recomputes_to_its_recorded_figures(name):
    record = PRESET_FILES[name]
    fresh = preset_metrics(record["params"], record["controller"], record["profile"])
    _assert_same(record["metrics"], fresh, name, record["profile"])


@pytest.mark.parametrize("path", RESULT_FILES, ids=[str(p.relative_to(ROOT / "docs" / "results")) for p in RESULT_FILES])
def test_every_published_best_recomputes_to_its_recorded_figures(path):
    data = json.loads(path.read_text())
    assert data["controllers"], path.name
    for key, entry in data["controllers"].items():
        fresh = preset_metrics(entry["params"], entry["controller"], data["profile"])
        _assert_same(entry["metrics"], fresh, f"{path.stem}/{key}", data["profile"])


def test_results_md_quotes_the_published_figures():
    assert RESULT_FILES, "docs/results/*.json missing: the quoted bests must be in the repository"
    text = (ROOT / "docs" / "RESULTS.md").read_text()
    for path in RESULT_FILES:
        data = json.loads(path.read_text())
        where = path.relative_to(ROOT / "docs").as_posix()
        assert (f"docs/{where}" if path.name != "bests.json" else f"docs/{path.parent.relative_to(ROOT / 'docs').as_posix()}") \
            in text, where
        for key, entry in data["controllers"].items():
            m = entry["metrics"]["nominal"]
            if not m["diverged"]:
                assert f"{m['rmse']:.4f}" in text, f"{path.stem}/{key}: nominal RMSE {m['rmse']:.4f} not quoted"


RIG_PRESETS = [name for name, r in PRESET_FILES.items() if r["profile"].startswith("rig")]


@pytest.mark.parametrize("name", RIG_PRESETS)
def test_published_rig_controllers_are_ones_a_rig_could_fly(name):
    record = PRESET_FILES[name]
    limits = options_for_profile(record["profile"])
    for scenario, m in record["metrics"].items():
        assert not m["diverged"], f"{name} diverges in {scenario}"
        assert m["rmse"] < 1.0, f"{name} does not track in {scenario}"
    metrics = record["metrics"].values()
    if limits.sensing == "exact":  # a smooth loop: the step leaves it alone
        nominal = record["metrics"]["nominal"]
        assert abs(nominal["rmse_refined"] - nominal["rmse"]) < 1e-6
    else:  # encoders: a count flips a sample earlier or later, so only the cost is held to the search's 1e-3
        worst, worst_refined = max(m["rmse"] for m in metrics), max(m["rmse_refined"] for m in metrics)
        assert abs(worst_refined - worst) < RIG_STEP_TOLERANCE
        assert all(abs(m["rmse_refined"] - m["rmse"]) < 0.01 * m["rmse"] for m in metrics)
    assert limits.rotor_limits and limits.rotor_thrust_max < 3.0


def test_the_paper_size_rig_study_has_a_generated_section():
    assert "rig2-r25-i500-p30" in SECTIONS


@pytest.mark.parametrize("name", SECTIONS)
def test_every_generated_section_is_what_its_runs_give(name):
    assert section_of(RESULTS_TEXT, name) == published_section(ROOT / "docs" / "results" / name), (
        f"docs/RESULTS.md's section for {name} is not what its runs give: run tools/publish_study.py")


@pytest.mark.parametrize("name", SECTIONS)
def test_the_folders_tables_are_those_of_its_runs(name):
    out = ROOT / "docs" / "results" / name
    config = load_config(out)
    runs = load_runs(out, config)
    stored = json.loads((out / "tables.json").read_text())
    assert stored["runs_found"] == {a: sum(1 for alg, _ in runs if alg == a) for a in config.algorithms}
    for row in stored["table5"]:
        costs = [rec["best_cost"] for (alg, _), rec in runs.items() if alg == row["algorithm"]]
        assert row["n"] == len(costs) and math.isclose(row["mean"], float(np.mean(costs)), rel_tol=1e-12)
        assert row["best"] == min(costs)
    bests = json.loads((out / "bests.json").read_text())
    assert bests["final_costs"] == {a: {str(r): rec["best_cost"] for (alg, r), rec in sorted(runs.items()) if alg == a}
                                    for a in config.algorithms if any(alg == a for alg, _ in runs)}


def _claim(section: str, start: str) -> str:
    return next(line for line in section.splitlines() if line.startswith(f"- **{start}"))


@pytest.mark.parametrize("name", SECTIONS)
def test_the_generated_claims_point_the_way_the_runs_do(name):
    """Each claim's direction, recomputed from the run files without the report's code."""
    out = ROOT / "docs" / "results" / name
    config = load_config(out)
    runs = load_runs(out, config)
    section = section_of(RESULTS_TEXT, name)
    final = {a: [rec["best_cost"] for (alg, _), rec in sorted(runs.items()) if alg == a] for a in config.algorithms}
    # MPSO below PSO: the one-sided Mann-Whitney p and its verdict
    p = mannwhitneyu(final["mpso"], final["pso"], alternative="less").pvalue
    claim = _claim(section, "MPSO's final cost is lower than PSO's")
    assert f"p = {p:.4f}" in claim
    assert ("holds" in claim.split("**")[1]) == (p < 0.05)
    # the PID's cost J on the campaign's own cost, through pid_tuning's problem (the rig cost)
    if config.profile == "rig":
        pid_cost = float(rig_pid_problem()(PID_PRESETS["pid_rig"]["vector"][None, :])[0])
        below = [a for a in config.algorithms if final[a] and min(final[a]) < pid_cost]
        claim = _claim(section, "Optimized fuzzy vs the PID baseline")
        assert f"(PID {pid_cost:.4f})" in claim
        assert ("for none of" in claim) == (not below)
    # convergence: the first iteration from which MPSO's median best-so-far stays within 1 % of its end
    curves = np.array([rec["history"]["best_cost"] for (alg, _), rec in runs.items() if alg == "mpso"])
    median = np.median(curves, axis=0)
    settled = next(i + 1 for i in range(median.size) if np.all(np.abs(median[i:] - median[-1]) <= 0.01 * median[-1]))
    claim = _claim(section, "Convergence (Fig. 8)")
    assert f"at iteration {settled} of {config.iterations}: " + ("under" if settled < 50 else "not under") in claim
