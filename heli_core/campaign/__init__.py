"""Multi-run campaigns: N runs of each algorithm on an executor, then the paper's tables.

    config = CampaignConfig(runs=25, iterations=500, population=30, algorithms="all")
    with make_task_pool(None, max_workers=2) as ex:          # heli_core.task_pools
        run_campaign(config, "results/paper", ex)
    build_report("results/paper")                           # or render_report(config, runs): no disk
    estimate_campaign(config, workers=2).describe()         # "about 11 h 40 min (an estimate: ...)"

``config`` validates and derives the seeds, ``runner`` runs and stores (resumable; a folder
remembers its campaign), ``estimate`` times a probe of the cost, ``stats`` holds the tests on
scipy.stats, ``report`` the tables, figures and report, ``progress`` the command line's
progress bar, and ``cli`` the ``helitune campaign`` command.
"""

from .config import QUICK, CampaignConfig, CampaignConfigError, parse_algorithms

# report (scipy.stats: about 1 s to import), runner and estimate load on first use, so that
# commands which only register `helitune campaign` (every `helitune simulate`) do not pay for them
_LAZY = {"build_report": "report", "compute_tables": "report", "render_report": "report",
         "ReportOptions": "report", "load_config": "runner", "load_runs": "runner", "run_campaign": "runner",
         "run_task": "runner", "CampaignProgress": "runner", "estimate_campaign": "estimate",
         "CampaignEstimate": "estimate"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["CampaignConfig", "CampaignConfigError", "QUICK", "parse_algorithms", "run_campaign", "run_task",
           "load_runs", "load_config", "build_report", "render_report", "compute_tables", "ReportOptions",
           "estimate_campaign", "CampaignEstimate", "CampaignProgress"]
