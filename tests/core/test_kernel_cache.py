"""numba's disk cache of the kernel cannot go stale (heli_core/kernel/cache.py).

numba keys a cached function on its own file only, so a callee changed in another room used to
leave its callers' cached machine code in place. In a temporary copy of the package: a caller in
plant.py is compiled and cached, loaded from the cache by the next process, and after a change
to its callee in mathfn.py the next process recompiles it and computes with the new callee.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from heli_core.kernel.cache import STAMP_NAME, source_hash

REPO = Path(__file__).resolve().parents[2]
CALL = """
import json
import numpy as np
import heli_core
from heli_core.kernel import plant
value = plant.plant_accelerations(0.3, 0.2, 1.0, 0.5, np.array([0.5, 0.6, 0.2, 1.0, 0.8, 1.2]), 0.0, 0.0, 0.0)
stats = plant.plant_accelerations.stats
print(json.dumps({"file": heli_core.__file__, "value": list(value), "cache": stats.cache_path,
                  "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values())}))
"""


@pytest.fixture
def package_copy(tmp_path: Path) -> Path:
    shutil.copytree(REPO / "heli_core", tmp_path / "heli_core", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def call(root: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(root / "numba-cache"))
    done = subprocess.run([sys.executable, "-c", CALL], cwd=root, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.splitlines()[-1])
    assert Path(out["file"]).resolve().is_relative_to(root.resolve()), out["file"]
    return out


def test_a_callee_changed_in_another_file_recompiles_its_caller(package_copy: Path):
    cold = call(package_copy)
    assert cold["misses"] == 1 and cold["hits"] == 0
    stamp = Path(cold["cache"]) / STAMP_NAME
    assert stamp.read_text().strip() == source_hash(package_copy / "heli_core" / "kernel")

    warm = call(package_copy)  # nothing changed: loaded from the cache, the same numbers
    assert (warm["misses"], warm["hits"], warm["value"]) == (0, 1, cold["value"])

    mathfn = package_copy / "heli_core" / "kernel" / "mathfn.py"
    source = mathfn.read_text()
    callee = '    """cos_poly, as a function call."""\n    return cos_poly(x)\n'
    assert source.count(callee) == 1
    mathfn.write_text(source.replace(callee, '    """cos_poly, as a function call."""\n    return 0.5 * cos_poly(x)\n'))
    changed = call(package_copy)
    assert changed["misses"] == 1 and changed["hits"] == 0  # plant.py itself did not change
    roll, pitch, yaw = changed["value"]
    assert roll != cold["value"][0] and yaw != cold["value"][2]  # both read cos(eps)
    assert pitch == cold["value"][1]  # eq. 1's pitch row has no cos(eps)
    assert stamp.read_text().strip() == source_hash(package_copy / "heli_core" / "kernel")
