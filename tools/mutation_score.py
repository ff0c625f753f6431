"""Mutation score per target of `make mutants`, from mutmut's stored results.

    .venv/bin/python tools/mutation_score.py            # table; exit 1 if a target is below 85 %
    .venv/bin/python tools/mutation_score.py --survivors  # and the names of the survivors

A mutant counts as caught when a test failed on it (mutmut: "killed") or it ran past its
time limit ("timeout": an endless loop is caught too). "survived", "no tests" (no selected
test reaches the function) and "suspicious" count against the score; "skipped" and
"not checked" (not run yet: the run was time-boxed) are left out and reported.
In backend/db.py a survivor whose only change is letter case (SQL keywords and names, the
keys of an sqlite3.Row: both case-insensitive) is counted as equivalent and leaves the score's
denominator (the usual definition: killed / (mutants - equivalent)); "raw" counts it against.
Accepted survivors are listed with their reason in docs/TESTING.md.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from collections import Counter, defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TARGET_SCORE = 85.0
# mutmut names a mutant <dotted module>.x_<function>__mutmut_<n>
TARGETS = {
    "heli_core/optimize": "heli_core.optimize.",
    "heli_core/campaign/stats.py": "heli_core.campaign.stats.",
    "backend/validation.py": "backend.validation.",
    "backend/db.py": "backend.db.",
}
CAUGHT = {"killed", "timeout"}
# where a survivor that only changes the letter case of its line is equivalent: SQLite reads SQL
# keywords and names in any case, and sqlite3.Row looks its keys up case-insensitively
CASE_INSENSITIVE_TARGETS = {"backend/db.py"}
LEFT_OUT = {"skipped", "not checked"}


def read_results() -> dict[str, str]:
    """{mutant name: status} of every mutant mutmut knows."""
    out = subprocess.run([str(Path(sys.executable).parent / "mutmut"), "results", "--all", "true"], cwd=REPO,
                         capture_output=True, text=True, check=True).stdout
    results = {}
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep and "__mutmut_" in name:
            results[name] = status
    return results


def changes_only_case(name: str) -> bool:
    """True when the mutant's diff (`mutmut show`) changes nothing but letter case."""
    out = subprocess.run([str(Path(sys.executable).parent / "mutmut"), "show", name], cwd=REPO,
                         capture_output=True, text=True).stdout
    removed = [line[1:] for line in out.splitlines() if line.startswith("-") and not line.startswith("---")]
    added = [line[1:] for line in out.splitlines() if line.startswith("+") and not line.startswith("+++")]
    return bool(added) and removed != added and [r.lower() for r in removed] == [a.lower() for a in added]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--survivors", action="store_true", help="list the mutants that were not caught")
    args = parser.parse_args(argv)
    results = read_results()
    if not results:
        print("no mutmut results: run `make mutants` first")
        return 1
    by_target: dict[str, Counter] = defaultdict(Counter)
    survivors: dict[str, list[str]] = defaultdict(list)
    for name, status in results.items():
        target = next((t for t, prefix in TARGETS.items() if name.startswith(prefix)), None)
        if target is None:
            continue
        if status == "survived" and target in CASE_INSENSITIVE_TARGETS and changes_only_case(name):
            status = "equivalent (case)"
        by_target[target][status] += 1
        if status not in CAUGHT | LEFT_OUT | {"equivalent (case)"}:
            survivors[target].append(f"{name} ({status})")
    print(f"{'target':30s} {'mutants':>8s} {'caught':>7s} {'not':>5s} {'case-only':>9s} {'left out':>9s} "
          f"{'score':>7s} {'raw':>7s}")
    below = False
    for target in TARGETS:
        counts = by_target[target]
        caught = sum(counts[s] for s in CAUGHT)
        left_out = sum(counts[s] for s in LEFT_OUT)
        equivalent = counts["equivalent (case)"]
        tested = sum(counts.values()) - left_out  # raw: every mutant run counts
        judged = tested - equivalent  # score: the equivalent ones leave the denominator
        score = 100.0 * caught / judged if judged else 0.0
        raw = 100.0 * caught / tested if tested else 0.0
        below |= score < TARGET_SCORE
        print(f"{target:30s} {sum(counts.values()):8d} {caught:7d} {judged - caught:5d} {equivalent:9d} "
              f"{left_out:9d} {score:6.1f}% {raw:6.1f}%")
    if args.survivors:
        for target in TARGETS:
            for line in sorted(survivors[target]):
                print(f"  {line}")
    return 1 if below else 0


if __name__ == "__main__":
    sys.exit(main())
