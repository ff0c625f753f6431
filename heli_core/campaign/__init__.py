"""Multi-run campaigns: N runs of each algorithm on an executor, then the paper's tables.

    config = CampaignConfig(runs=25, iterations=500, population=30, algorithms="all")
    with make_executor(None, max_workers=2) as ex:          # heli_core.executors
        run_campaign(config, "results/paper", ex)
    build_report("results/paper")

``config`` validates and derives the seeds, ``runner`` runs and stores (resumable),
``stats`` holds the tests on scipy.stats, ``report`` the tables, figures and report, and
``cli`` the ``helitune campaign`` command.
"""

from .config import QUICK, CampaignConfig, CampaignConfigError, parse_algorithms

# report (scipy.stats: about 1 s to import) and runner load on first use, so that commands
# which only register `helitune campaign` (every `helitune simulate`) do not pay for them
_LAZY = {"build_report": "report", "load_config": "runner", "load_runs": "runner", "run_campaign": "runner",
         "run_task": "runner"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["CampaignConfig", "CampaignConfigError", "QUICK", "parse_algorithms", "run_campaign", "run_task",
           "load_runs", "load_config", "build_report"]
