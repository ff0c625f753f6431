"""The paper-size rig study's status line in docs/RESULTS.md says what its folder holds: the
number of finished runs and their split by algorithm, and a campaign of the size and cost issue
30 asks for (a status line that outlives its data would tell a reader the study is further on)."""

from __future__ import annotations

import json
import re
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "docs" / "results" / "rig2-r25-i500-p30"


def test_the_status_line_counts_the_finished_runs_of_the_folder():
    text = (ROOT / "docs" / "RESULTS.md").read_text()
    status = re.search(r"Status: \*\*(\d+) of (\d+) runs finished\*\* \(([^)]*)\)", text)
    assert status, "RESULTS.md has no status line for the paper-size rig study"
    runs = [json.loads(p.read_text()) for p in sorted((STUDY / "runs").glob("*.json"))]
    assert all(r["status"] == "completed" and r["nit"] == 500 for r in runs)
    counts = Counter(r["algorithm"] for r in runs)
    assert int(status.group(1)) == len(runs) == sum(counts.values())
    assert status.group(3) == ", ".join(f"{alg} {n}" for alg, n in sorted(counts.items()))
    config = json.loads((STUDY / "campaign.json").read_text())
    assert int(status.group(2)) == config["runs"] * len(config["algorithms"]) == 200
    assert (config["iterations"], config["population"], config["profile"], config["bound_policy"]) == \
        (500, 30, "rig", "paper")
    assert config["cost"] | {"scenario": None} == {"scenario": None, "robust": True, "robust_aggregate": "worst",
                                                   "effort_weight": 0.01, "step_check": True, "step_tolerance": 0.001}
    assert config["racing"] is True and len(config["algorithms"]) == 8
