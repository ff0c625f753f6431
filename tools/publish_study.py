"""Publish the paper-size studies into docs/RESULTS.md, from their folders' finished runs.

For every folder docs/RESULTS.md has a generated section for (its marker lines; see
heli_core.campaign.published): the campaign's report is rebuilt into the folder (build_report:
tables.json, tables/*.csv and bests.json are kept in git; report.md, report.html and the figures
are not) and the section is replaced by the report's markdown; then the rig study's status line
is rewritten (tools/study_status.py). tests/core/test_published.py renders every section again.

    .venv/bin/python tools/publish_study.py
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from heli_core.campaign import build_report
from heli_core.campaign.published import progress_note, published_section, replace_section

ROOT = Path(__file__).resolve().parents[1]
RESULTS_MD = ROOT / "docs" / "RESULTS.md"
SECTIONS = re.compile(r"<!-- generated from docs/results/([\w.-]+) by tools/publish_study.py")


def studies(text: str) -> list[str]:
    """The results folders docs/RESULTS.md has a generated section for, in order."""
    return SECTIONS.findall(text)


def main() -> int:
    text = RESULTS_MD.read_text()
    for name in studies(text):
        out = ROOT / "docs" / "results" / name
        build_report(out, progress_note(out))
        text = replace_section(text, name, published_section(out))
        print(f"{name}: {progress_note(out)}")
    RESULTS_MD.write_text(text)
    return subprocess.call([sys.executable, str(ROOT / "tools" / "study_status.py")])


if __name__ == "__main__":
    sys.exit(main())
