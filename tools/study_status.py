"""Rewrite the paper-size rig study's status line in docs/RESULTS.md from its folder (the count of
finished runs and their split by algorithm); tests/core/test_study_status.py checks the two agree.

    .venv/bin/python tools/study_status.py
"""

from __future__ import annotations

import json
import re
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "docs" / "results" / "rig2-r25-i500-p30"
STATUS = re.compile(r"Status: \*\*\d+ of \d+ runs finished\*\* \([^)]*\)")


def status_line() -> str:
    runs = [json.loads(p.read_text()) for p in sorted((STUDY / "runs").glob("*.json"))]
    counts = Counter(r["algorithm"] for r in runs)
    config = json.loads((STUDY / "campaign.json").read_text())
    planned = config["runs"] * len(config["algorithms"])
    split = ", ".join(f"{alg} {n}" for alg, n in sorted(counts.items()))
    return f"Status: **{len(runs)} of {planned} runs finished** ({split})"


def main() -> None:
    path = ROOT / "docs" / "RESULTS.md"
    text = path.read_text()
    line = status_line()
    new, count = STATUS.subn(line, text)
    if count != 1:
        raise SystemExit(f"{path}: expected one status line, found {count}")
    path.write_text(new)
    print(line)


if __name__ == "__main__":
    main()
