"""Recompute and store the figures of every published controller: the preset files
(heli_core/data/presets/*.json) and the campaign bests docs/RESULTS.md quotes (docs/results/*.json).

    python tools/record_presets.py            # rewrite every file's "metrics"
    python tools/record_presets.py --check    # exit 1 if a stored figure differs by > 1e-9

Run it after a deliberate model or numerics change; tests/core/test_published.py fails until
then. A campaign best keeps its parameters and the "cost" its campaign found; only the figures
those parameters give now are rewritten (docs/RESULTS.md's quotes must then follow).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from heli_core.preset_data import load_preset_files, write_preset_file
from heli_core.preset_figures import preset_metrics

RESULTS_DIR = Path(__file__).resolve().parents[1] / "docs" / "results"


def differences(stored: dict, fresh: dict, tol: float = 1e-9) -> list[str]:
    out = []
    for scenario, figures in fresh.items():
        for key, value in figures.items():
            old = stored.get(scenario, {}).get(key)
            if isinstance(value, bool) or old is None or isinstance(old, bool):
                if old != value:
                    out.append(f"{scenario}.{key}: {old!r} -> {value!r}")
            elif not math.isclose(old, value, rel_tol=tol, abs_tol=tol):
                out.append(f"{scenario}.{key}: {old!r} -> {value!r}")
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only; write nothing")
    args = parser.parse_args()
    failed = False
    for name, record in load_preset_files().items():
        fresh = preset_metrics(record["params"], record["controller"], record["profile"])
        diff = differences(record.get("metrics", {}), fresh)
        print(f"{name}: {'unchanged' if not diff else '; '.join(diff)}")
        if args.check:
            failed |= bool(diff)
        elif diff:
            write_preset_file({**record, "metrics": fresh})
    for path in sorted(RESULTS_DIR.glob("*.json")):
        data = json.loads(path.read_text())
        changed = False
        for key, entry in data["controllers"].items():
            fresh = preset_metrics(entry["params"], entry["controller"], data["profile"])
            diff = differences(entry.get("metrics", {}), fresh)
            print(f"{path.stem}/{key}: {'unchanged' if not diff else '; '.join(diff)}")
            failed |= args.check and bool(diff)
            if diff:
                entry["metrics"] = fresh
                changed = True
        if changed and not args.check:
            path.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
