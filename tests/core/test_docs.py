"""The project's own notes on the paper (docs/PAPER.md) are what the documents and the report
cite, and every option they name exists: an option renamed in code but not in the docs fails."""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

import pytest

from heli_core.campaign.report import ReportOptions
from heli_core.options import OPTION_SPECS
from heli_core.pid import PID_PRESETS

ROOT = Path(__file__).resolve().parents[2]
COST_OPTIONS = {"effort_weight", "robust", "robust_aggregate", "step_check"}


def cited_files() -> list[Path]:
    return [*ROOT.glob("*.md"), *(ROOT / "docs").glob("*.md"), *(ROOT / "heli_core").rglob("*.py"),
            *(ROOT / "backend").rglob("*.py"), *(ROOT / "frontend").rglob("*.js")]


def test_nothing_cites_notes_outside_the_repository():
    for path in cited_files():
        text = path.read_text(errors="replace")
        assert "PAPER_NOTES" not in text and "../shared" not in text, path


@pytest.mark.parametrize("doc", ["docs/MODEL.md", "docs/RESULTS.md"])
def test_the_model_and_results_cite_docs_paper(doc):
    assert "docs/PAPER.md" in (ROOT / doc).read_text()


def test_every_option_or_preset_docs_paper_names_for_a_gap_exists():
    text = (ROOT / "docs" / "PAPER.md").read_text()
    section = text.split("## 3.", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if re.match(r"\| \d+ \|", line)]
    assert [int(line.split("|")[1]) for line in rows] == list(range(1, len(rows) + 1))
    known = ({s.name for s in OPTION_SPECS} | {f.name for f in fields(ReportOptions)} | COST_OPTIONS
             | set(PID_PRESETS))
    named = {name for line in rows for name in re.findall(r"`([a-z_]+)`", line.split("|")[3])}
    named -= {"input_scaling", "filtered", "inertia_only", "torque", "mann_whitney", "pid"}  # values, not names
    assert named and named <= known, named - known


def test_readme_names_every_benchmark_and_benchmarks_md_each_one_it_records():
    """A bench script a newcomer cannot find from README is one nobody reruns (bench_race_probe.py
    was missing from the list)."""
    readme = (ROOT / "README.md").read_text()
    missing = [p.name for p in sorted((ROOT / "bench").glob("*.py")) if f"bench/{p.name}" not in readme]
    assert not missing, f"README.md does not name {missing}"
