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
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from heli_core.campaign.comparison import SWEEP_DRAWS, contenders, swept
from heli_core.campaign.published import section_for, section_keys, section_of
from heli_core.options import options_for_profile as _options
from heli_core.robustness import draw_variations, run_draw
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
KEYS = section_keys(RESULTS_TEXT)
SECTIONS = [k for k in KEYS if "+" not in k]  # a study folder's report
COMPARISONS = [k for k in KEYS if "+" in k]  # "<fuzzy folder>+<PID folder>": their comparison
RESULTS_DIR = ROOT / "docs" / "results"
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


def test_the_paper_size_rig_study_and_its_pid_comparison_have_generated_sections():
    assert "rig2-r25-i500-p30" in SECTIONS and any(k.startswith("rig2-r25-i500-p30+") for k in COMPARISONS)


@pytest.mark.parametrize("key", KEYS)
def test_every_generated_section_is_what_its_runs_give(key):
    assert section_of(RESULTS_TEXT, key) == section_for(key, RESULTS_DIR), (
        f"docs/RESULTS.md's section for {key} is not what its runs give: run tools/publish_study.py")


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
    if not (final["mpso"] and final["pso"]):
        assert "- No run has finished yet: there is nothing to test." in section or not runs
        return
    # MPSO below PSO: the one-sided Mann-Whitney p and its verdict
    p = mannwhitneyu(final["mpso"], final["pso"], alternative="less").pvalue
    claim = _claim(section, "MPSO's final cost is lower than PSO's")
    assert f"p = {p:.4f}" in claim
    assert ("holds" in claim.split("**")[1]) == (p < 0.05)
    # the PID's cost J on the campaign's own cost, through pid_tuning's problem (the rig cost)
    if config.profile == "rig" and config.controller == "fuzzy":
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


def _comparison_folders(key: str) -> tuple[Path, Path]:
    fuzzy, pid = key.split("+", 1)
    return RESULTS_DIR / fuzzy, RESULTS_DIR / pid


@pytest.mark.parametrize("key", COMPARISONS)
def test_every_contender_has_its_sweep_and_every_eighth_draw_recomputes(key):
    fuzzy, pid = _comparison_folders(key)
    profile = load_config(fuzzy).profile
    names = {c.sweep_name for c in swept(fuzzy, pid)}
    assert {p.name for p in (fuzzy / "sweeps").glob("*.json")} == {f"{n}-nominal-{SWEEP_DRAWS}-seed0.json" for n in names}
    for contender in swept(fuzzy, pid):
        stored = json.loads((fuzzy / "sweeps" / f"{contender.sweep_name}-nominal-{SWEEP_DRAWS}-seed0.json").read_text())
        assert stored["params"] == list(contender.params) and stored["controller"] == contender.controller
        planned = draw_variations(SWEEP_DRAWS, stored["seed"])
        assert len(stored["draws"]) == len(planned) == SWEEP_DRAWS
        for draw in planned[::8]:
            fresh = run_draw(np.array(contender.params), draw, _options(profile), "nominal", contender.controller)
            old = stored["draws"][draw.index]
            assert old["bounded"] is fresh.bounded, (contender.key, draw.index)
            for field in ("rmse", "iacs", "saturated", "force_variation"):
                assert math.isclose(old[field], getattr(fresh, field), rel_tol=TOL, abs_tol=TOL), \
                    (contender.key, draw.index, field)


@pytest.mark.parametrize("key", COMPARISONS)
def test_the_comparisons_sentences_point_the_way_the_published_figures_do(key):
    """From the study's bests.json and the PID preset's file (both recomputed above), not the module."""
    fuzzy, pid = _comparison_folders(key)
    section = section_of(RESULTS_TEXT, key)
    config = load_config(fuzzy)
    runs = load_runs(fuzzy, config)
    (alg, run), _ = min(runs.items(), key=lambda item: (item[1]["best_cost"], item[0]))
    best = json.loads((fuzzy / "bests.json").read_text())["controllers"][alg]
    assert best["run"] == run
    grid = PRESET_FILES["pid_rig"]["metrics"]

    def cost(metrics):
        return max(m["rmse"] + 0.01 * m["iacs"] / 20.0 for m in metrics.values())

    costs = {"adaptive fuzzy": cost(best["metrics"]), "PID, pole placement": cost(grid)}
    pid_runs = load_runs(pid, load_config(pid)) if (pid / "campaign.json").exists() else {}
    if pid_runs:
        (pid_alg, _), _ = min(pid_runs.items(), key=lambda item: (item[1]["best_cost"], item[0]))
        costs["PID, searched"] = cost(json.loads((pid / "bests.json").read_text())["controllers"][pid_alg]["metrics"])
    assert f"Lowest J: {min(costs, key=costs.get)}" in _claim(section, "Lowest J")
    better = sum(best["metrics"][s]["rmse"] < grid[s]["rmse"] for s in grid)
    words = {0: "none of the 4 scenarios", 4: "all 4 scenarios"}.get(better, f"{better} of the 4 scenarios")
    assert words in _claim(section, "The fuzzy best tracks better than the PID, pole placement")
    sweeps = {c.key: json.loads((fuzzy / "sweeps" / f"{c.sweep_name}-nominal-{SWEEP_DRAWS}-seed0.json").read_text())
              for c in contenders(fuzzy, pid)}
    line = _claim(section, "Robustness sweep")
    for k, stored in sweeps.items():
        bounded = sum(d["bounded"] for d in stored["draws"])
        assert f"bounded in {bounded} of {SWEEP_DRAWS} draws" in line
        rule = "at or above" if bounded >= 0.95 * SWEEP_DRAWS else "below"
        assert f"({bounded / SWEEP_DRAWS:.1%}, {rule} the publication rule's 95 %)" in line


@pytest.mark.parametrize("key", COMPARISONS)
def test_the_publication_verdict_follows_the_rule_on_the_published_data(key):
    """Bounded everywhere (bests.json), step-robust (the report's step check in tables.json), 95 % of
    the sweep bounded (the sweep files); it replaces today's preset only with a J below the
    preset's (its file's figures) and a sweep no worse (the preset's sweep file beside the bests')."""
    fuzzy, _ = _comparison_folders(key)
    config = load_config(fuzzy)
    bests = json.loads((fuzzy / "bests.json").read_text())["controllers"]
    step = {r["algorithm"]: r for r in json.loads((fuzzy / "tables.json").read_text())["step_check"]}
    preset = next(n for n, r in PRESET_FILES.items() if r["profile"] == config.profile and r["controller"] == "fuzzy")

    def cost(metrics):
        return max(m["rmse"] + 0.01 * m["iacs"] / 20.0 for m in metrics.values())

    def bounded_and_median(name):
        draws = json.loads((fuzzy / "sweeps" / f"{name}-nominal-{SWEEP_DRAWS}-seed0.json").read_text())["draws"]
        kept = [d["rmse"] for d in draws if d["bounded"]]
        return len(kept), float(np.median(kept))

    preset_bounded, preset_median = bounded_and_median(f"preset-{preset}")
    passing, better, replacing = [], [], []
    for alg in config.algorithms:
        if alg not in bests:
            continue
        bounded, median = bounded_and_median(f"best-{alg}")
        ok = (not any(m["diverged"] for m in bests[alg]["metrics"].values())
              and abs(step[alg]["difference"]) <= config.cost.step_tolerance
              and bounded >= 0.95 * SWEEP_DRAWS)
        if ok:
            passing.append(alg)
            if cost(bests[alg]["metrics"]) < cost(PRESET_FILES[preset]["metrics"]):
                better.append(alg)
                if bounded >= preset_bounded and median <= preset_median:
                    replacing.append(alg)
    line = _claim(section_of(RESULTS_TEXT, key), "Publishable")
    n = sum(alg in bests for alg in config.algorithms)
    words = {0: f"none of the {n} bests", n: f"all {n} bests"}.get(len(passing), f"{len(passing)} of the {n} bests")
    assert f"**Publishable: {words}**" in line
    assert ("the preset stays" in line) == (not replacing)
    assert ("it replaces the preset" in line) == bool(replacing)
    # the passing bests with a lower J but a weaker sweep are each named with it
    assert line.count("has a lower J") == (0 if replacing else len(better))
    if better:  # the verdict quotes the preset's sweep it was measured against
        assert f"{preset_bounded} of {SWEEP_DRAWS} draws bounded, median RMSE {preset_median:.4f})" in line
