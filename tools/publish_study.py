"""Publish the paper-size studies into docs/RESULTS.md, from their folders' finished runs.

For every folder docs/RESULTS.md has a generated section for (its marker lines; see
heli_core.campaign.published): the campaign's report is rebuilt into the folder (build_report:
tables.json, tables/*.csv and bests.json are kept in git; report.md, report.html and the figures
are not) and the section is replaced by the report's markdown. A section whose key joins two
folders ("fuzzy+pid") is their comparison: the contenders' robustness sweeps are rerun where a
best changed (into the fuzzy folder's sweeps/), then the section is rewritten. Last the rig
study's status line is rewritten (tools/study_status.py). tests/core/test_published.py renders every section again.

    .venv/bin/python tools/publish_study.py
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from heli_core.campaign import build_report
from heli_core.campaign.comparison import record_sweeps
from heli_core.campaign.published import progress_note, replace_section, section_for, section_keys

ROOT = Path(__file__).resolve().parents[1]
RESULTS_MD = ROOT / "docs" / "RESULTS.md"
def main() -> int:
    text = RESULTS_MD.read_text()
    results = ROOT / "docs" / "results"
    for key in section_keys(text):
        if "+" in key:  # a comparison: its sweeps first (a minute each, only when a best changed)
            fuzzy, pid = (results / name for name in key.split("+", 1))
            print(f"{key}: sweeps rerun for {record_sweeps(fuzzy, pid) or 'none'}")
        else:
            out = results / key
            if not (out / "campaign.json").exists():
                raise SystemExit(f"{out}: no campaign.json (docs/RESULTS.md has a section for it)")
            build_report(out, progress_note(out))
            print(f"{key}: {progress_note(out)}")
        text = replace_section(text, key, section_for(key, results))
    RESULTS_MD.write_text(text)
    return subprocess.call([sys.executable, str(ROOT / "tools" / "study_status.py")])


if __name__ == "__main__":
    sys.exit(main())
