"""Published parameter sets as data: one JSON file per preset in ``heli_core/data/presets``.

Each file holds the full-precision parameters, the model profile the set is meant for, how it
was found, and the RMSE, IACS and actuator figures it gives in each scenario under that
profile. The presets of ``decision.PRESETS`` and ``pid.PID_PRESETS`` are loaded from here, and
``tests/core/test_published.py`` recomputes every recorded figure, so a number quoted in the
docs is a number anyone can recompute (``tools/record_presets.py`` writes the figures).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

PRESET_DIR = Path(__file__).parent / "data" / "presets"


def load_preset_files(directory: Path = PRESET_DIR) -> dict[str, dict[str, Any]]:
    """{name: record} of every preset file, in the order of each file's ``order`` field."""
    records = [json.loads(path.read_text()) for path in sorted(directory.glob("*.json"))]
    records.sort(key=lambda r: (r.get("order", 100), r["name"]))
    return {r["name"]: r for r in records}


def write_preset_file(record: dict[str, Any], directory: Path = PRESET_DIR) -> Path:
    path = directory / f"{record['name']}.json"
    path.write_text(json.dumps(record, indent=1, allow_nan=False) + "\n")
    return path
