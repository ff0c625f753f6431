"""The one-time compile: the warm-up reaches every public path, a cold cache says so once,
and every later process (a CLI call, a local worker, a Dask worker) loads the kernels from
numba's on-disk cache instead of compiling them again.

The cold cache is a fresh NUMBA_CACHE_DIR (numba's own setting for where the cache lives), so
the project's cache is untouched; only `cost` is compiled cold, to keep the test short.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from typing import Any

from heli_core.compile_notice import NOTICE
from heli_core.task_pools import DaskTaskPool, LocalTaskPool
from heli_core.warmup import CASES, kernel_dispatchers, warm_up

COST_SCRIPT = """
import json, os
from heli_core import compile_notice, kernel
from heli_core.decision import get_preset
from heli_core.options import ModelOptions
from heli_core.simulate import cost
value = cost(get_preset("helitune_de"), options=ModelOptions(t_final=0.1, dt=0.01))
stats = kernel.closed_loop_cost.stats
print(json.dumps({"value": value, "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values()), "cache": stats.cache_path}))
"""


def cost_in_this_process(payload: Any = None, report: Any = None, control: Any = None) -> dict[str, Any]:
    """One cost through the public function; how numba got the kernel, in this process."""
    from heli_core import compile_notice, kernel
    from heli_core.decision import get_preset
    from heli_core.options import ModelOptions
    from heli_core.simulate import cost

    value = cost(get_preset("helitune_de"), options=ModelOptions(t_final=0.1, dt=0.01))
    stats = kernel.closed_loop_cost.stats
    return {"value": value, "pid": os.getpid(), "hits": sum(stats.cache_hits.values()),
            "misses": sum(stats.cache_misses.values()), "cache": stats.cache_path,
            "noticed": compile_notice.LISTENER.printed}


def run_cost(cache_dir: str) -> tuple[dict[str, Any], str]:
    env = os.environ | {"NUMBA_CACHE_DIR": cache_dir}
    result = subprocess.run([sys.executable, "-c", COST_SCRIPT], env=env, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.splitlines()[-1]), result.stderr


# the recorded run, the cost and the population batch (the functions they call are compiled into them)
ENTRY_POINTS = ("heli_core.kernel.loop.run_closed_loop", "heli_core.kernel.loop.closed_loop_cost",
                "heli_core.kernel.population.fuzzy_costs_lanes")
FRESH_WARM_UP = ("import json; from heli_core.warmup import warm_up; r = warm_up(); "
                 "print(json.dumps({'reached': r.compiled + r.loaded, 'dirs': r.cache_dirs}))")


def test_warm_up_reaches_the_recorded_cost_and_batch_kernels():
    # in a fresh process: this one may already hold the kernels from earlier tests
    fresh = subprocess.run([sys.executable, "-c", FRESH_WARM_UP], capture_output=True, text=True, timeout=600)
    assert fresh.returncode == 0, fresh.stderr
    report = json.loads(fresh.stdout.splitlines()[-1])
    for name in ENTRY_POINTS:
        assert name in report["reached"]
    assert {case.controller for case in CASES} == {"fuzzy", "pid"}
    assert report["dirs"]
    warm_up()
    dispatchers = kernel_dispatchers()
    for name in ENTRY_POINTS:
        assert dispatchers[name].signatures  # compiled or loaded, in memory now
    again = warm_up()  # this process has them all in memory now: nothing compiled, nothing loaded
    assert (again.compiled, again.loaded) == ([], []) and "already in memory" in again.summary()


def test_the_two_process_warm_up_reports_what_both_processes_reached():
    # the command's default on two cores: a helper process takes the scalar tree (on the project's
    # warm cache here, so both load; `make setup` runs it on a cold one before every CI's tests)
    done = subprocess.run([sys.executable, "-m", "heli_core.warmup", "--processes", "2"], capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "kernel entry points" in done.stdout
    script = ("import json; from heli_core.warmup import warm_up; r = warm_up(processes=2); "
              "print(json.dumps({'reached': r.compiled + r.loaded}))")
    fresh = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert fresh.returncode == 0, fresh.stderr
    reached = json.loads(fresh.stdout.splitlines()[-1])["reached"]
    for name in ENTRY_POINTS:
        assert name in reached
    bad = subprocess.run([sys.executable, "-m", "heli_core.warmup", "--processes", "3"], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and "--processes must be 1 or 2, got 3" in bad.stderr


def test_a_cold_cache_compiles_once_visibly_and_every_other_process_loads_it(tmp_path, monkeypatch):
    cache = str(tmp_path / "numba-cache")
    cold, cold_err = run_cost(cache)
    assert cold["misses"] >= 1 and cold["cache"].startswith(cache)
    assert cold_err.count(NOTICE) == 1  # said once, however many functions compiled

    warm, warm_err = run_cost(cache)
    assert (warm["misses"], warm["value"]) == (0, cold["value"]) and warm["hits"] >= 1
    assert NOTICE not in warm_err

    monkeypatch.setenv("NUMBA_CACHE_DIR", cache)  # what the worker processes inherit
    with LocalTaskPool(2) as local:
        results = [local.submit(cost_in_this_process, None).result(timeout=300) for _ in range(2)]
    import distributed

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Port 8787 is already in use")
        cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address=None)
    try:
        with DaskTaskPool(cluster.scheduler_address) as dask:
            results.append(dask.submit(cost_in_this_process, None).result(timeout=300))
    finally:
        cluster.close(timeout=30)
    for result in results:
        assert result["pid"] != os.getpid() and result["cache"].startswith(cache)
        assert (result["misses"], result["noticed"], result["value"]) == (0, False, cold["value"]), result
        assert result["hits"] >= 1
