"""Every figure we publish is data in the repository that this test recomputes.

- heli_core/data/presets/*.json: each preset's RMSE, IACS, boundedness, peak demanded thrust,
  saturated fraction and RMSE with the plant step halved, per scenario, under its profile;
- docs/results/*.json: the bests of the campaigns quoted in docs/RESULTS.md, the same figures;
- docs/RESULTS.md quotes those numbers (each controller's nominal RMSE, as printed there);
- the rig presets meet what a rig needs (bounded everywhere, rotors within limits, the cost
  unmoved by a finer plant step).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from heli_core.options import options_for_profile, profile_scenarios
from heli_core.preset_data import load_preset_files
from heli_core.pid_tuning import RIG_STEP_TOLERANCE
from heli_core.preset_figures import preset_metrics

ROOT = Path(__file__).resolve().parents[2]
RESULT_FILES = sorted((ROOT / "docs" / "results").glob("*.json"))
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


@pytest.mark.parametrize("path", RESULT_FILES, ids=[p.stem for p in RESULT_FILES])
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
        assert f"docs/results/{path.name}" in text, path.name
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
