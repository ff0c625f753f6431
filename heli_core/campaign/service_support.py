"""What a service needs to run a campaign as jobs and read it with the CLI's own code.

The service stores a campaign's runs as jobs, not as run files; ``run_record`` turns one
finished run into the record ``runner`` writes to ``runs/<alg>-<run>.json`` (the shape
``report.compute_tables`` reads), so the service's tables and report come from the same code
as the CLI's. Nothing here knows of the web.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..cost import COST_FIELDS
from ..decision import ParameterError, dict_from_vector
from .config import CampaignConfig
from .runner import RUN_FORMAT, run_name, write_json_atomic

# raced: the iteration's evaluations that came back as lower bounds; mean_is_bound: its mean_cost counts one
HISTORY_FIELDS = ("iteration", "best_cost", "mean_cost", "nfev", "elapsed", "raced", "mean_is_bound")
HISTORY_DEFAULTS = {"raced": 0, "mean_is_bound": False}  # a history stored before racing
BAND_QUANTILES = (0.25, 0.75)  # Fig. 8's band in the dashboard: the interquartile range over runs


def run_record(config: CampaignConfig, algorithm: str, run: int, result: dict[str, Any],
               history: list[dict[str, Any]]) -> dict[str, Any]:
    """One finished run as a run file holds it. ``result`` has best_cost, best_x, nfev, nit,
    elapsed and message (and nraced, when known); ``history`` one dict per iteration
    (HISTORY_FIELDS; raced and mean_is_bound default to 0 and False)."""
    return {
        "format": RUN_FORMAT, "algorithm": algorithm, "run": run, "seed": config.run_seed(algorithm, run),
        "population": config.population, "iterations": config.iterations,
        "hyperparameters": config.hyperparameters.get(algorithm, {}), "problem": config.problem().to_dict(),
        "params": dict_from_vector(result["best_x"]), "status": "completed",
        "best_cost": float(result["best_cost"]), "best_x": [float(v) for v in result["best_x"]],
        "nfev": int(result["nfev"]), "nit": int(result["nit"]), "elapsed": float(result["elapsed"]),
        "message": result.get("message"),
        **({"nraced": int(result["nraced"])} if result.get("nraced") is not None else {}),
        "history": {name: [item.get(name, HISTORY_DEFAULTS.get(name)) for item in history] for name in HISTORY_FIELDS},
    }


def convergence_bands(config: CampaignConfig, runs: dict[tuple[str, int], dict[str, Any]]) -> dict[str, Any]:
    """Per algorithm: the mean best-so-far cost per iteration over its finished runs, and the
    BAND_QUANTILES around it (what Fig. 8 in the dashboard draws), with the runs behind it."""
    bands = {}
    for alg in config.algorithms:
        curves = [runs[(alg, r)]["history"]["best_cost"] for r in range(config.runs) if (alg, r) in runs]
        curves = np.array([c[:config.iterations] for c in curves if len(c) >= config.iterations])
        if not curves.size:
            continue
        low, high = np.quantile(curves, BAND_QUANTILES, axis=0)
        bands[alg] = {"runs": int(curves.shape[0]), "mean": curves.mean(axis=0).tolist(),
                      "low": low.tolist(), "high": high.tolist(), "quantiles": list(BAND_QUANTILES)}
    return bands


def write_campaign_folder(config: CampaignConfig, runs: dict[tuple[str, int], dict[str, Any]], out: Path) -> None:
    """The folder `helitune campaign` would have written for these runs (campaign.json, runs/)."""
    write_json_atomic(out / "campaign.json", config.to_dict())
    for (alg, run), record in runs.items():
        write_json_atomic(out / "runs" / f"{run_name(alg, run)}.json", record)


def render_campaign_report(config: CampaignConfig, runs: dict[tuple[str, int], dict[str, Any]],
                           outcome_note: str = "") -> dict[str, Any]:
    """{"tables", "markdown", "html", "error"}: report.render_report where it exists, else the
    CLI's build_report on a temporary folder of these runs (the same tables and text either way).
    When a best cannot be simulated (MPSO's boxes may carry it outside the parameter limits
    simulate() enforces), the statistical tables alone, markdown and html None, and why in "error"."""
    from . import report

    try:
        return _render(config, runs, outcome_note) | {"error": None}
    except ParameterError as exc:
        why = (f"the simulated tables (Table 3, robustness, step check) and the report cannot be made: "
               f"a best run's parameters are outside the simulator's limits ({exc})")
        return {"tables": report._jsonable(report.compute_tables(config, runs)), "markdown": None, "html": None,
                "error": why}


def _render(config: CampaignConfig, runs: dict[tuple[str, int], dict[str, Any]], outcome_note: str) -> dict[str, Any]:
    from . import report

    render = getattr(report, "render_report", None)
    if render is not None:
        rendered = render(config, runs, outcome_note)
        return rendered | {"tables": report._jsonable(rendered["tables"])}
    with tempfile.TemporaryDirectory(prefix="helitune-report-") as tmp:
        out = Path(tmp)
        write_campaign_folder(config, runs, out)
        report.build_report(out, outcome_note)
        return {"tables": json.loads((out / "tables.json").read_text()),
                "markdown": (out / "report.md").read_text(), "html": (out / "report.html").read_text()}


def cli_arguments(config: CampaignConfig) -> list[str]:
    """The `helitune campaign` arguments (after the command) that run this configuration: the
    options that differ from the profile's, and every field that differs from the CLI's default."""
    from ..options import options_for_profile

    base = options_for_profile(config.profile, {}).to_dict()
    args = ["--algorithms", ",".join(config.algorithms), "--runs", str(config.runs),
            "--iterations", str(config.iterations), "--population", str(config.population),
            "--seed", str(config.seed), "--bound-policy", config.bound_policy, "--profile", config.profile,
            *(() if config.racing else ("--no-racing",))]
    for info in COST_FIELDS:  # the CLI's flag of each cost field (heli_core.campaign.cli.add_cost_arguments)
        value = getattr(config.cost, info.name)
        if info.kind == "bool":
            args += [info.flag] * value
        elif value is not None:
            args += [info.flag, value if isinstance(value, str) else repr(value)]
    args += [a for name, value in config.options.items() if base.get(name) != value
             for a in ("--option", f"{name}={value}")]
    args += [a for alg, values in config.hyperparameters.items() for name, value in values.items()
             for a in ("--hyperparameter", f"{alg}.{name}={value}")]
    return args


__all__ = ["cli_arguments", "run_record", "convergence_bands", "render_campaign_report", "write_campaign_folder"]
