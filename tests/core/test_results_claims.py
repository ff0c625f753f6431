"""Every comparing sentence of docs/RESULTS.md Parts 2 and 3, rebuilt from the published data.

Each claim below reads the data in docs/results/ and heli_core/data/presets/ (whose figures
tests/core/test_published.py recomputes from the parameters), decides the direction itself
("better", "below", "bounded in all") and writes the sentence it supports; the test fails unless
docs/RESULTS.md says exactly that. A sentence whose data turns the other way changes its words,
and the document then no longer matches.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import friedmanchisquare

from heli_core.options import options_for_profile, profile_scenarios
from heli_core.preset_data import load_preset_files
from heli_core.robustness import force_variation
from heli_core.scenarios import SCENARIOS
from heli_core.simulate import simulate

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"
TEXT = " ".join((ROOT / "docs" / "RESULTS.md").read_text().split())  # line breaks as spaces
PRESETS = load_preset_files()
T_FINAL = 20.0
EFFORT_WEIGHT = 0.01  # the rig campaigns' cost: RMSE + 0.01 IACS / T, the worst over the scenarios


def _data(name: str) -> dict:
    return json.loads((RESULTS / name).read_text())


def _cost(metrics: dict) -> float:
    """The rig campaigns' J recomputed from the figures: the worst over the scenarios."""
    return max(m["rmse"] + EFFORT_WEIGHT * m["iacs"] / T_FINAL for m in metrics.values())


def _fuzzy(data: dict) -> dict[str, dict]:
    return {k: e for k, e in data["controllers"].items() if e["controller"] == "fuzzy"}


LABELS = {"mpso": "MPSO", "pso": "PSO", "ga": "GA", "aco": "ACO_R", "ica": "ICA", "gwo": "GWO", "bat": "Bat",
          "de": "DE"}


def _count(n: int) -> str:
    return {0: "none", 1: "one", 2: "two", 3: "three", 4: "every one"}[n]


def _pid_tracks_better(name: str) -> str:
    """Per scenario: does the PID track better than the best fuzzy controller of the file?"""
    data = _data(name)
    pid, fuzzy = data["controllers"]["pid"]["metrics"], _fuzzy(data)
    best_at = {s: min(fuzzy, key=lambda k: fuzzy[k]["metrics"][s]["rmse"]) for s in pid}
    wins = [s for s in pid if pid[s]["rmse"] < fuzzy[best_at[s]]["metrics"][s]["rmse"]]
    nominal_best = best_at["nominal"]
    text = (f"the rig PID tracks better than every fuzzy best in {_count(len(wins))} of the four scenarios "
            f"(nominal RMSE {pid['nominal']['rmse']:.4f} against {LABELS[nominal_best]}'s "
            f"{fuzzy[nominal_best]['metrics']['nominal']['rmse']:.4f}, the best fuzzy)")
    for s in (s for s in pid if s not in wins):
        k = best_at[s]
        text += (f"; under the {SCENARIOS[s].label.lower()} {LABELS[k]}'s best tracks better "
                 f"({fuzzy[k]['metrics'][s]['rmse']:.4f} against the PID's {pid[s]['rmse']:.4f})")
    return text


def _pid_below_on_j(name: str) -> str:
    data = _data(name)
    pid = _cost(data["controllers"]["pid"]["metrics"])
    costs = {k: _cost(e["metrics"]) for k, e in _fuzzy(data).items()}
    closest = min(costs, key=costs.get)
    relation = "below every fuzzy best's" if pid < costs[closest] else "not below every fuzzy best's"
    return f"the PID's {pid:.4f} is {relation} ({LABELS[closest]}'s {costs[closest]:.4f} the closest"


# ---- Part 3: the ideal rig (rig_v1), docs/results/rig-r4-i100-p30.json

def claim_v1_pid_tracks_better() -> str:
    return _pid_tracks_better("rig-r4-i100-p30.json")


def claim_v1_pid_below_on_j() -> str:
    return _pid_below_on_j("rig-r4-i100-p30.json")


# ---- Part 2: the rig (rig v2), docs/results/rig2-*.json, the presets and their sweeps

CAMPAIGN_V2 = "rig2-r3-i150-p30.json"
LONG_MPSO_V2 = "rig2-mpso-r4-i300-p30.json"


def claim_v2_all_bounded() -> str:
    data = _data(CAMPAIGN_V2)
    bounded = [k for k, e in data["controllers"].items() if not any(m["diverged"] for m in e["metrics"].values())]
    n = len(data["controllers"])
    who = "every controller in the table" if len(bounded) == n else f"{len(bounded)} of the {n} controllers"
    return f"**{who[0].upper() + who[1:]} is bounded in all four rig scenarios**"


def claim_v2_pid_tracks_better() -> str:
    return _pid_tracks_better(CAMPAIGN_V2)


def claim_v2_pid_below_on_j() -> str:
    return _pid_below_on_j(CAMPAIGN_V2)


def claim_v2_means() -> str:
    finals = {k: list(v.values()) for k, v in _data(CAMPAIGN_V2)["final_costs"].items()}
    best = min(finals, key=lambda k: min(finals[k]))
    means = {k: float(np.mean(v)) for k, v in finals.items()}
    lowest_mean = min(means, key=means.get)
    matrix = np.array([[_data(CAMPAIGN_V2)["final_costs"][k][str(r)] for k in finals] for r in range(3)])
    p = friedmanchisquare(*matrix.T).pvalue
    verdict = "no difference between the algorithms is significant" if p >= 0.05 else "the algorithms differ"
    if best == lowest_mean:
        return (f"{LABELS[best]} has both the lowest single best ({min(finals[best]):.4f}) and the lowest mean "
                f"({means[best]:.4f}); Friedman p = {p:.4f}: {verdict}")
    return (f"{LABELS[best]} has the lowest single best ({min(finals[best]):.4f}) but not the lowest mean: "
            f"{LABELS[lowest_mean]}'s ({means[lowest_mean]:.4f}) is, {LABELS[best]}'s is {means[best]:.4f}; "
            f"Friedman p = {p:.4f} over 3 runs: {verdict}")


def claim_v2_median_gap() -> str:
    finals = {k: list(v.values()) for k, v in _data(CAMPAIGN_V2)["final_costs"].items()}
    gaps = {k: float(np.median(v)) - min(v) for k, v in finals.items()}
    low, high = min(gaps, key=gaps.get), max(gaps, key=gaps.get)
    return (f"each algorithm's median run ends above its best run by {gaps[low]:.2f} ({LABELS[low]}) to "
            f"{gaps[high]:.2f} ({LABELS[high]})")


def claim_v2_longer_mpso() -> str:
    longer = list(_data(LONG_MPSO_V2)["final_costs"]["mpso"].values())
    campaign = min(_data(CAMPAIGN_V2)["final_costs"]["mpso"].values())
    found = "its best beat" if min(longer) < campaign else "none beat"
    return (f"Twice the iterations, {len(longer)} runs: {found} the campaign's MPSO best (its best {min(longer):.4f} "
            f"against {campaign:.4f}; its runs ended between {min(longer):.4f} and {max(longer):.4f})")


def _sweep(name: str) -> dict:
    return json.loads((RESULTS / "robustness" / f"{name}-nominal-200-seed0.json").read_text())


def claim_v2_sweeps() -> str:
    sweeps = {name: _sweep(name) for name in ("rig_mpso", "pid_rig")}
    parts = []
    for name, sweep in sweeps.items():
        n, bounded = len(sweep["draws"]), sum(d["bounded"] for d in sweep["draws"])
        parts.append(f"`{name}` stays bounded in {bounded} of {n} draws ({100 * bounded / n:.1f} %)")
    held = all(s["bounded_fraction"] >= 0.95 for s in sweeps.values())
    return ("**Robustness sweep** (200 draws, seed 0; docs/results/robustness/): " + ", ".join(parts)
            + (": both at or above the 95 % rig v2 asks" if held else ": not both at the 95 % rig v2 asks"))


def claim_v2_lost_draws() -> str:
    lost = [d for d in _sweep("rig_mpso")["draws"] if not d["bounded"]]
    noise = sorted(1000 * d["measurement_noise"] for d in lost)
    lag = sorted(1000 * d["motor_time_constant"] for d in lost)
    return (f"`rig_mpso`'s {_count(len(lost))} lost draws combine {noise[0]:.1f}-{noise[-1]:.1f} mrad of noise "
            f"with a {lag[0]:.0f}-{lag[-1]:.0f} ms motor")


def claim_v2_sweep_tracking() -> str:
    fuzzy, pid = (_sweep(n)["rmse_quantiles"]["p50"] for n in ("rig_mpso", "pid_rig"))
    relation = "below" if pid < fuzzy else "not below"
    return (f"the median RMSE of `pid_rig`'s bounded draws ({pid:.4f}) is {relation} `rig_mpso`'s ({fuzzy:.4f})")


def _variation(name: str) -> float:
    record = PRESETS[name]
    return force_variation(simulate(record["params"], "nominal", options_for_profile("rig"),
                                    controller=record["controller"]))


def claim_v2_effort() -> str:
    fuzzy, pid = (PRESETS[n]["metrics"]["nominal"]["iacs"] for n in ("rig_mpso", "pid_rig"))
    tv_fuzzy, tv_pid = _variation("rig_mpso"), _variation("pid_rig")
    effort = "less" if pid < fuzzy else "more"
    smooth = "less" if tv_fuzzy < tv_pid else "more"
    return (f"`pid_rig` asks {effort} effort than `rig_mpso` (IACS nominal {pid:.1f} against {fuzzy:.1f}); "
            f"`rig_mpso`'s propellers vary {smooth} ({tv_fuzzy:.0f} against {tv_pid:.0f} N/s, nominal)")


CLAIMS = [claim_v1_pid_tracks_better, claim_v1_pid_below_on_j, claim_v2_all_bounded, claim_v2_pid_tracks_better,
          claim_v2_pid_below_on_j, claim_v2_means, claim_v2_median_gap, claim_v2_longer_mpso, claim_v2_sweeps, claim_v2_lost_draws, claim_v2_sweep_tracking,
          claim_v2_effort]


@pytest.mark.parametrize("claim", CLAIMS, ids=[c.__name__ for c in CLAIMS])
def test_results_md_says_what_the_data_says(claim):
    sentence = claim()
    assert sentence in TEXT, f"docs/RESULTS.md should say: {sentence}"


def test_a_claim_turns_when_its_data_does(monkeypatch):
    """The check can fail: with the PID's disturbance RMSE made the best, the sentence changes."""
    original = _data

    def swapped(name):
        data = original(name)
        data["controllers"]["pid"]["metrics"]["disturbance"]["rmse"] = 0.0
        return data

    monkeypatch.setitem(globals(), "_data", swapped)
    sentence = claim_v1_pid_tracks_better()
    assert "in every one of the four scenarios" in sentence and sentence not in TEXT


def test_the_scenarios_named_are_the_profiles():
    assert set(_data("rig-r4-i100-p30.json")["controllers"]["pid"]["metrics"]) == set(profile_scenarios("rig_v1"))
    assert PRESETS["rig_v1_mpso"]["profile"] == "rig_v1"
