"""Tables, figures and the report of a campaign, recomputed from its folder's run files.

``build_report(out)`` reads ``campaign.json`` and ``runs/*.json`` and writes:

    tables.json                 every table below, machine-readable
    tables/table2_params.csv    Table 2: parameters of every algorithm's best run
    tables/table3_iacs.csv      Table 3: RMSE and IACS of those bests (and the PID baseline)
    tables/table5_summary.csv   Table 5: best, mean, std, median, worst, elapsed per algorithm
    tables/table6_wilcoxon.csv  Table 6: the reference algorithm (MPSO) against each other one
    tables/table7_friedman.csv  Table 7: Friedman mean ranks, runs as blocks
    tables/robustness.csv       every best on the profile's four scenarios (paper: nominal, mass x0.5,
                                mass x1.5, disturbance)
    tables/step_check.csv       every best's cost at dt and dt/2
    fig8_rmse_evolution.html    Fig. 8: median (and mean) best-so-far RMSE per iteration, log y
    robustness_<scenario>.html  Figs. 4-7: best MPSO and best PSO beside the PID baseline
    report.md, report.html      our numbers beside the paper's, and what holds (report.html is
                                self-contained, at most 2 MB: one copy of plotly.js and every
                                figure inline, packed; see _html)

``render_report(config, runs)`` computes the same without touching the disk (the service
renders through it). A claim "holds" only when its test is significant at the run count
(``ReportOptions``: alpha, the test); a diverged run is reported as diverged, not as an RMSE.
The paper's numbers appear here only as the labelled "paper" columns of the report.
"""

from __future__ import annotations

import base64
import csv
import gzip
import html
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import plotly.graph_objects as go

from ..decision import PARAM_NAMES, PRESETS
from ..optimize import REGISTRY
from ..plots import response_figure
from ..robustness import force_variation
from ..options import PROFILES
from ..scenarios import get_scenario
from ..pid import PID_PARAM_NAMES, PID_PRESETS, pid_preset_for
from ..simulate import simulate
from . import stats
from .config import CampaignConfig, CampaignConfigError
from .runner import load_config, load_runs, write_json_atomic

REPORT_TRACE_POINTS = 400  # per trace of the robustness figures: four of them sit in one report.html
REPORT_DIGITS = 4  # significant digits of every number a report figure plots (its hover shows them)
REPORT_MAX_BYTES = 2_000_000  # report.html, every figure and plotly.js included (tests/campaign/test_report_size.py)
STEP_TOLERANCE = 1e-3  # docs/PAPER.md: a best whose cost moves more than this at dt/2 is a bad one
CONVERGENCE_FRACTION = 0.01  # docs/MODEL.md, "Report": converged = within 1 % of the final value from then on
PAPER_CONVERGENCE_ITERATIONS = 50  # the paper's "MPSO converges in under 50 iterations" (section 5), judged here
FIG8_MARKS = (1, 10, 25, 50, 100, 200, 300, 400, 500, 750, 1000)  # Fig. 8's table: the iterations shown

# The paper's values, shown only as the report's "paper" columns (section 5, 5.1).
PAPER_TABLE5 = {  # best, mean, elapsed [min]
    "mpso": (0.1879, 0.1949, 65), "pso": (0.2366, 0.3115, 64), "ga": (0.4554, 0.7568, 76),
    "aco": (0.5780, 0.7592, 73), "ica": (0.4261, 0.5234, 68), "gwo": (0.2001, 0.2641, 81),
    "bat": (0.9914, 1.2729, 75), "de": (0.4067, 0.7036, 74),
}
PAPER_TABLE6 = {"pso": 4129.0, "ga": 3273.0, "aco": 8215.0, "ica": 7075.0, "gwo": 8201.0, "bat": 5535.0,
                "de": 18826.0}  # statistic; every p-value printed as 0.00
PAPER_TABLE7 = {"mpso": 1.000, "pso": 3.312, "ga": 7.256, "aco": 5.930, "ica": 5.116, "gwo": 2.218,
                "bat": 7.268, "de": 3.900}
PAPER_TABLE3 = {"pso": 213.429, "mpso": 15.177}  # IACS
PAPER_TABLE2_RMSE = {"mpso": 0.187, "pso": 0.236}
PAPER_PRESET = {"mpso": "paper_mpso", "pso": "paper_pso"}


def parameter_names(config: CampaignConfig) -> tuple[str, ...]:
    """The names of what the campaign's runs tune: the fuzzy controller's 25, or the PID's 9 gains."""
    return PID_PARAM_NAMES if config.controller == "pid" else PARAM_NAMES


def label(alg: str) -> str:
    return REGISTRY[alg].label if alg in REGISTRY else alg


def fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            return "n/a"
        if value != 0 and (abs(value) < 10 ** -digits or abs(value) >= 1e6):
            return f"{value:.{max(1, digits - 1)}e}"
        return f"{value:.{digits}f}"
    return str(value)


# --------------------------------------------------------------------------- tables


def _by_algorithm(config: CampaignConfig, runs: dict) -> dict[str, list[dict]]:
    return {alg: [runs[(alg, r)] for r in range(config.runs) if (alg, r) in runs] for alg in config.algorithms}


def _complete_blocks(config: CampaignConfig, runs: dict, algorithms: list[str]) -> list[int]:
    return [r for r in range(config.runs) if all((alg, r) in runs for alg in algorithms)]


def _mean_curve(records: list[dict], n: int, agg: Callable = np.median) -> list[float]:
    curves = np.array([rec["history"]["best_cost"][:n] for rec in records if len(rec["history"]["best_cost"]) >= n])
    return agg(curves, axis=0).tolist() if curves.size else []


def converged_at(curve: Any, fraction: float = CONVERGENCE_FRACTION) -> int | None:
    """The first iteration (1-based) from which a best-so-far curve stays within `fraction` of its
    final value, or None for an empty curve. Best-so-far curves only fall, so this is the first
    iteration within the band; the check runs over the whole tail anyway."""
    values = np.asarray(curve, dtype=float)
    if values.size == 0:
        return None
    outside = np.flatnonzero(np.abs(values - values[-1]) > fraction * abs(values[-1]))
    return int(outside[-1] + 2) if outside.size else 1


def convergence(config: CampaignConfig, by_alg: dict[str, list[dict]], medians: dict[str, list[float]]) -> dict:
    """Per algorithm: where its median best-so-far curve (Fig. 8) comes within CONVERGENCE_FRACTION
    of its final value, and the same iteration for each of its runs (its own curve against its
    own final cost), with how many runs got there by PAPER_CONVERGENCE_ITERATIONS."""
    out = {}
    for alg, median in medians.items():
        per_run = {str(rec["run"]): converged_at(rec["history"]["best_cost"][:config.iterations])
                   for rec in by_alg[alg] if len(rec["history"]["best_cost"]) >= config.iterations}
        values = [v for v in per_run.values() if v is not None]
        out[alg] = {"median_curve": converged_at(median), "runs": per_run,
                    "median_of_runs": float(np.median(values)) if values else math.nan,
                    "runs_by_paper_iteration": sum(v <= PAPER_CONVERGENCE_ITERATIONS for v in values),
                    "final_median": median[-1] if median else math.nan}
    return {"fraction": CONVERGENCE_FRACTION, "paper_iterations": PAPER_CONVERGENCE_ITERATIONS,
            "iterations": config.iterations, "algorithms": out}


def _table5_row(alg: str, records: list[dict], floor: float, best_run: int) -> dict[str, Any]:
    costs = [rec["best_cost"] for rec in records]
    bounded = [c for c in costs if c < floor]
    return {"algorithm": alg, **stats.summary(costs),
            "diverged_runs": len(costs) - len(bounded),
            "mean_bounded": float(np.mean(bounded)) if bounded else math.nan,
            "elapsed_mean_s": float(np.mean([rec["elapsed"] for rec in records])),
            "nfev_mean": float(np.mean([rec["nfev"] for rec in records])),
            "best_run": best_run}


def compute_tables(config: CampaignConfig, runs: dict) -> dict[str, Any]:
    """Tables 2, 5, 6, 7 and Fig. 8's curves from the finished runs (no simulation)."""
    by_alg = _by_algorithm(config, runs)
    algs = [a for a in config.algorithms if by_alg[a]]
    bests = {a: min(by_alg[a], key=lambda rec: rec["best_cost"]) for a in algs}
    tables: dict[str, Any] = {"config": config.to_dict(), "runs_found": {a: len(by_alg[a]) for a in config.algorithms},
                              "diverged_cost": config.diverged_cost}
    tables["table5"] = [_table5_row(a, by_alg[a], tables["diverged_cost"], bests[a]["run"]) for a in algs]
    tables["final_costs"] = {a: {str(rec["run"]): rec["best_cost"] for rec in by_alg[a]} for a in algs}
    tables["table2"] = {"parameters": list(parameter_names(config)),
                        "bests": {a: {"run": bests[a]["run"], "seed": bests[a]["seed"], "rmse": bests[a]["best_cost"],
                                      "params": bests[a]["params"]} for a in algs}}

    reference = "mpso" if "mpso" in algs else (algs[0] if algs else None)
    table6 = []
    if reference:
        for other in algs:
            if other == reference:
                continue
            blocks = _complete_blocks(config, runs, [reference, other])
            a = [runs[(reference, r)]["best_cost"] for r in blocks]
            b = [runs[(other, r)]["best_cost"] for r in blocks]
            row = {"reference": reference, "other": other, "pairs": "final best cost of run r of each, r = "
                   + (f"{blocks[0]}..{blocks[-1]}" if blocks else "none")}
            row.update({f"wilcoxon_{k}": v for k, v in stats.wilcoxon_paired(a, b).items()})
            row.update({f"mannwhitney_{k}": v for k, v in
                        stats.mann_whitney([rec["best_cost"] for rec in by_alg[reference]],
                                           [rec["best_cost"] for rec in by_alg[other]]).items()})
            curve_a, curve_b = _mean_curve(by_alg[reference], config.iterations, np.mean), \
                _mean_curve(by_alg[other], config.iterations, np.mean)
            if curve_a and curve_b:
                curve = stats.wilcoxon_paired(curve_a, curve_b)
                row.update(curve_statistic=curve["statistic"], curve_p_two_sided=curve["p_two_sided"],
                           curve_n=curve["n_nonzero"])
            table6.append(row)
    tables["table6"] = {"reference": reference, "rows": table6}

    blocks = _complete_blocks(config, runs, algs)
    if algs and blocks:
        matrix = np.array([[runs[(a, r)]["best_cost"] for a in algs] for r in blocks])
        fr = stats.friedman(matrix)
        tables["table7"] = {"algorithms": algs, "blocks": blocks, **fr}
    else:
        tables["table7"] = {"algorithms": algs, "blocks": [], "mean_ranks": [], "statistic": math.nan,
                            "p_value": math.nan, "note": "no run finished for every algorithm"}
    tables["fig8"] = {a: {"median": _mean_curve(by_alg[a], config.iterations),
                          "mean": _mean_curve(by_alg[a], config.iterations, np.mean)} for a in algs}
    tables["convergence"] = convergence(config, by_alg, {a: tables["fig8"][a]["median"] for a in algs})
    return tables


def simulation_tables(config: CampaignConfig, tables: dict[str, Any]) -> dict[str, Any]:
    """Table 3, robustness and the step check: simulations of every algorithm's best."""
    options = config.model_options
    bests = tables["table2"]["bests"]
    algs = list(bests)
    names = parameter_names(config)
    X = np.array([[bests[a]["params"][n] for n in names] for a in algs]) if algs else np.zeros((0, len(names)))
    robustness, results = [], {}
    controllers = [(a, label(a), np.array([bests[a]["params"][n] for n in names]), config.controller) for a in algs]
    pid_name = pid_preset_for(config.profile)
    controllers.append(("pid", PID_PRESETS[pid_name]["label"], pid_name, "pid"))
    refined = options.refined()
    for key, name, params, controller in controllers:
        for scenario in config.scenarios:
            res = simulate(params, scenario=scenario, options=options, controller=controller)
            results[(key, scenario)] = res
            finer = simulate(params, scenario=scenario, options=refined, controller=controller, max_points=2)
            tail = res.time >= res.time[-1] - min(2.0, 0.25 * options.t_final)
            robustness.append({
                "controller": key, "label": name, "scenario": scenario, "rmse": res.rmse, "iacs": res.iacs,
                "diverged": res.diverged, "t_end": res.t_end, "rmse_refined": finer.rmse,
                "peak_demand": res.actuators.peak_demand,
                "saturated": max(res.actuators.saturated_front, res.actuators.saturated_back),
                "force_variation": force_variation(res),
                "max_abs_eps": float(np.nanmax(np.abs(res.series["eps"]))),
                "max_abs_psi": float(np.nanmax(np.abs(res.series["psi"]))),
                "max_abs_theta": float(np.nanmax(np.abs(res.series["theta"]))),
                "final_abs_error": float(np.nanmax(np.abs(np.stack([res.series[k][tail] for k in
                                                                   ("e_eps", "e_psi", "e_theta")])))),
            })
    tables["robustness"] = robustness
    tables["table3"] = [{"controller": r["controller"], "label": r["label"], "rmse": r["rmse"], "iacs": r["iacs"],
                         "peak_demand": r["peak_demand"], "saturated": r["saturated"], "diverged": r["diverged"],
                         "t_end": r["t_end"]}
                        for r in robustness if r["scenario"] == "nominal"]
    step = []
    if algs:
        at_dt = config.problem(step_check=False)(X)
        refined = options.refined()  # dt / 2, or twice the plant substeps of a sampled controller
        at_half = config.problem(step_check=False, dt=refined.dt, plant_substeps=refined.plant_substeps)(X)
        for a, c1, c2, recorded in zip(algs, at_dt, at_half, [bests[a]["rmse"] for a in algs]):
            step.append({"algorithm": a, "dt": options.step, "cost_dt": float(c1), "cost_dt_half": float(c2),
                         "recorded": recorded, "difference": float(c2 - c1),
                         "step_dependent": bool(abs(c2 - c1) > STEP_TOLERANCE)})
    tables["step_check"] = step
    tables["pid_cost"] = float(config.problem(controller="pid")(np.asarray(PID_PRESETS[pid_name]["vector"], dtype=float))[0])
    return results


# --------------------------------------------------------------------------- figures


def fig8(config: CampaignConfig, tables: dict[str, Any]) -> go.Figure:
    fig = go.Figure()
    for k, (alg, curves) in enumerate(tables["fig8"].items()):
        it = list(range(1, len(curves["median"]) + 1))
        n = tables["runs_found"][alg]
        fig.add_trace(go.Scatter(x=it, y=curves["median"], name=f"{label(alg)} median of {n}", legendgroup=alg,
                                 line={"color": _color(k)}))
        fig.add_trace(go.Scatter(x=it, y=curves["mean"], name=f"{label(alg)} mean", legendgroup=alg,
                                 line={"color": _color(k), "dash": "dot"}, visible="legendonly"))
        at = tables.get("convergence", {}).get("algorithms", {}).get(alg, {}).get("median_curve")
        if at:
            fig.add_trace(go.Scatter(x=[at], y=[curves["median"][at - 1]], mode="markers", legendgroup=alg,
                                     name=f"{label(alg)}: within {CONVERGENCE_FRACTION:.0%} of its final median",
                                     marker={"color": _color(k), "symbol": "diamond", "size": 10}))
    fig.update_layout(title=f"RMSE evolution (best so far), {config.population} x {config.iterations}, "
                            f"{config.runs} runs", xaxis_title="iteration", yaxis_title=cost_axis_title(config),
                      yaxis_type="log", height=600)
    return fig


def cost_axis_title(config: CampaignConfig, what: str = "best cost so far") -> str:
    """The y title of a cost axis, with its unit: RMSE is in rad; with an effort weight the cost
    adds lambda IACS / T (in N^2 s / s), so the title says what J is instead of one unit."""
    weight = float(getattr(config.cost, "effort_weight", 0.0) or 0.0)
    if weight:
        return f"{what} J = RMSE [rad] + {weight:g} IACS / T"
    return f"{what} J = RMSE [rad]"


def _color(k: int) -> str:
    palette = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")
    return palette[k % len(palette)]


# --------------------------------------------------------------------------- the report

CLAIM_TESTS = ("mann_whitney", "wilcoxon")
TEST_NAMES = {"mann_whitney": "one-sided Mann-Whitney U test", "wilcoxon": "one-sided Wilcoxon signed-rank test "
                                                                           "paired by run index"}


@dataclass(frozen=True)
class ReportOptions:
    """How the report judges a claim (docs/MODEL.md, "Report"): a claim holds only when its
    one-sided test gives p < alpha at the campaign's run count.

    claim_test: "mann_whitney" (default: runs of two algorithms are independent samples) or
    "wilcoxon" (pairs run r of each, as the paper's Table 6 does).
    """

    alpha: float = 0.05
    claim_test: str = "mann_whitney"

    def __post_init__(self) -> None:
        if isinstance(self.alpha, bool) or not isinstance(self.alpha, (int, float)) or not 0 < self.alpha < 1:
            raise CampaignConfigError("alpha", f"must be a number between 0 and 1 (exclusive), got {self.alpha!r}")
        if self.claim_test not in CLAIM_TESTS:
            raise CampaignConfigError("claim_test", f"must be one of {list(CLAIM_TESTS)}, got {self.claim_test!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"alpha": float(self.alpha), "claim_test": self.claim_test}


def plural(n: int, noun: str) -> str:
    """'1 run', '3 runs'."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def count_phrase(k: int, n: int, noun: str) -> str:
    """k of n as words: 'none of the 8 algorithms', 'both algorithms', 'all 8 algorithms', '3 of the 8 algorithms'."""
    if n == 1:
        return f"the one {noun}" if k == 1 else f"no {noun} (1 tried)"
    if k == 0:
        return f"none of the {n} {noun}s"
    if k == n:
        return f"both {noun}s" if n == 2 else f"all {n} {noun}s"
    return f"{k} of the {n} {noun}s"


def fmt_cost(value: Any, floor: float, digits: int = 4) -> str:
    """A final cost, or "diverged" when it is the divergence penalty (never shown as an RMSE)."""
    if isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value >= floor:
        return "diverged"
    return fmt(value, digits)


def fmt_simulated(row: dict[str, Any], key: str = "rmse", digits: int = 4) -> str:
    """A simulated run's RMSE, or where it diverged."""
    return f"diverged at t = {row['t_end']:.2f} s" if row["diverged"] else fmt(row[key], digits)


def _sizes(na: int, nb: int) -> str:
    return f"n = {na}" if na == nb else f"n = {na} and {nb}"


def judge(p: float, n_text: str, test: str, options: ReportOptions, min_p: float = 0.0) -> tuple[bool, str]:
    """(significant, the verdict with its test and p): "holds" only at p < alpha. `min_p`: the
    smallest p the test can give at this run count, said when it cannot reach alpha."""
    if not math.isfinite(p):
        return False, f"not testable at {n_text} ({test}: every pair tied or too few runs)"
    if p < options.alpha:
        return True, f"holds ({test}, p = {fmt(p)} < alpha = {options.alpha:g}, {n_text})"
    floor = f"; at {n_text} it cannot go below p = {fmt(min_p)}" if min_p >= options.alpha else ""
    return False, f"not significant at {n_text} ({test}, p = {fmt(p)} >= alpha = {options.alpha:g}{floor})"


def _pair_test(row: dict[str, Any], t5: dict[str, dict], options: ReportOptions) -> tuple[bool, str]:
    """The verdict on "the reference's final cost is lower than the other's" for one Table 6 row."""
    if options.claim_test == "wilcoxon":
        n = row["wilcoxon_n_nonzero"]
        return judge(row["wilcoxon_p_less"], f"n = {plural(row['wilcoxon_n'], 'pair')}", TEST_NAMES["wilcoxon"],
                     options, 0.5 ** n if n else 1.0)
    na, nb = t5[row["reference"]]["n"], t5[row["other"]]["n"]
    return judge(row["mannwhitney_p_less"], _sizes(na, nb), TEST_NAMES["mann_whitney"], options,
                 1.0 / math.comb(na + nb, na))


def _mean_text(row: dict[str, Any], floor: float) -> str:
    if row["diverged_runs"]:
        bounded = row["n"] - row["diverged_runs"]
        return (f"{label(row['algorithm'])} {fmt(row['mean_bounded'])} over its {plural(bounded, 'bounded run')} "
                f"({row['diverged_runs']} of {row['n']} diverged)")
    return f"{label(row['algorithm'])} {fmt(row['mean'])} over {plural(row['n'], 'run')}"


def _claims(config: CampaignConfig, tables: dict[str, Any], options: ReportOptions) -> list[str]:
    if not tables["table5"]:  # a campaign just started (the service renders it live)
        return ["No run has finished yet: there is nothing to test."]
    t5 = {row["algorithm"]: row for row in tables["table5"]}
    rob = {(r["controller"], r["scenario"]): r for r in tables["robustness"]}
    floor = tables["diverged_cost"]
    rows = {r["other"]: r for r in tables["table6"]["rows"]}
    reference = tables["table6"]["reference"]
    out = []
    if reference == "mpso" and "pso" in rows:
        _, verdict = _pair_test(rows["pso"], t5, options)
        m, p = t5["mpso"], t5["pso"]
        out.append(f"**MPSO's final cost is lower than PSO's: {verdict}.** Means: {_mean_text(m, floor)}; "
                   f"{_mean_text(p, floor)}.")
    others = [r for r in tables["table6"]["rows"] if not (reference == "mpso" and r["other"] == "pso")]
    if others:
        verdicts = [(r["other"], *_pair_test(r, t5, options)) for r in others]
        out.append(f"**{label(reference)}'s final cost lower than each other algorithm's:** "
                   + "; ".join(f"{label(o)}: {v}" for o, _, v in verdicts) + ".")
    t7 = tables["table7"]
    if len(t7["algorithms"]) >= 3 and t7["blocks"]:
        _, verdict = judge(t7["p_value"], f"n = {plural(len(t7['blocks']), 'complete run')}",
                           f"Friedman test over {len(t7['algorithms'])} algorithms", options)
        lowest = t7["algorithms"][int(np.argmin(t7["mean_ranks"]))]
        out.append(f"**The algorithms' final costs differ: {verdict}.** Lowest mean rank: {label(lowest)} "
                   f"({fmt(min(t7['mean_ranks']), 3)}).")
    pid = rob.get(("pid", "nominal"))
    if pid:
        out.append(_pid_claim(config, tables, rob))
    for alg in ("mpso", "pso"):
        if (alg, "nominal") not in rob:
            continue
        cases = [rob[(alg, s)] for s in config.scenarios if s != "nominal"]
        bounded = [c for c in cases if not c["diverged"]]
        angles = [max(c["max_abs_eps"], c["max_abs_psi"], c["max_abs_theta"]) for c in bounded]
        under = ", ".join(get_scenario(s).label for s in config.scenarios if s != "nominal")
        out.append(f"**Best {label(alg)} under {under}:** bounded (no divergence) "
                   f"in {count_phrase(len(bounded), len(cases), 'case')}; RMSE " + ", ".join(
                       f"{get_scenario(c['scenario']).label} {fmt_simulated(c)}" for c in cases)
                   + f" (nominal {fmt_simulated(rob[(alg, 'nominal')])})"
                   + (f"; largest |angle| of the bounded cases {fmt(max(angles), 3)} rad." if angles else "."))
    conv = tables.get("convergence", {}).get("algorithms", {})
    if reference in conv and conv[reference]["median_curve"]:
        out.append(_convergence_claim(reference, tables["convergence"], tables["runs_found"]))
    flagged = [r["algorithm"] for r in tables["step_check"] if r["step_dependent"]]
    out.append("**Step size:** " + (
        f"the best of {', '.join(label(a) for a in flagged)} changes by more than {STEP_TOLERANCE:g} at dt/2: "
        "treat it as exploiting integration error." if flagged else
        f"every algorithm's best keeps its cost within {STEP_TOLERANCE:g} at dt/2."))
    return out


def _pid_claim(config: CampaignConfig, tables: dict[str, Any], rob: dict[tuple[str, str], dict]) -> str:
    """The fuzzy bests against the profile's PID baseline: on the campaign's own cost J, per
    scenario on RMSE, and on effort and chattering (nominal). Measurements, not tests."""
    algs = list(tables["table2"]["bests"])
    pid, floor = rob[("pid", "nominal")], tables["diverged_cost"]
    pid_name = pid_preset_for(config.profile)
    below = [a for a in algs if tables["table2"]["bests"][a]["rmse"] < tables.get("pid_cost", math.inf)]
    tuned = "fuzzy" if config.controller == "fuzzy" else "PID"
    text = (f"**Optimized {tuned} vs the PID baseline (`{pid_name}`, pole placement):** on the campaign's cost J "
            f"(PID {fmt_cost(tables.get('pid_cost'), floor)}) the best run is below the PID's for "
            f"{count_phrase(len(below), len(algs), 'algorithm')}"
            + (f" ({', '.join(label(a) for a in below)})" if below and len(below) < len(algs) else "") + ". ")
    wins = []
    for scenario in config.scenarios:
        fuzzy = [rob[(a, scenario)] for a in algs if not rob[(a, scenario)]["diverged"]]
        theirs = rob[("pid", scenario)]
        if fuzzy and (theirs["diverged"] or min(r["rmse"] for r in fuzzy) < theirs["rmse"]):
            wins.append(get_scenario(scenario).label)
    text += (f"The lowest {tuned} RMSE is below the PID's in {count_phrase(len(wins), len(config.scenarios), 'scenario')}"
             + (f" ({', '.join(wins)})" if wins and len(wins) < len(config.scenarios) else "") + ". ")
    nominal = [rob[(a, "nominal")] for a in algs if not rob[(a, "nominal")]["diverged"]]
    if nominal and not pid["diverged"]:
        def span(key: str, digits: int) -> str:
            values = [r[key] for r in nominal]
            return f"{fmt(min(values), digits)} to {fmt(max(values), digits)}"
        text += (f"Nominal effort and chattering: the PID's IACS {fmt(pid['iacs'], 1)}, propellers' total variation "
                 f"{fmt(pid['force_variation'], 1)} N/s, rotor saturated {pid['saturated']:.1%} of the samples; the "
                 f"bounded {tuned} bests' {span('iacs', 1)}, {span('force_variation', 1)} N/s, "
                 f"{min(r['saturated'] for r in nominal):.1%} to {max(r['saturated'] for r in nominal):.1%}. ")
    return text + "One best run against one baseline: a measurement, not a test."


def _convergence_claim(reference: str, conv: dict[str, Any], runs_found: dict[str, int]) -> str:
    """Where the reference's median curve settles, against the paper's "under 50 iterations"; a
    measurement on the median curve (and the share of runs), not a test."""
    algs, fraction, paper, last = conv["algorithms"], conv["fraction"], conv["paper_iterations"], conv["iterations"]
    mine = algs[reference]
    at = mine["median_curve"]
    verdict = (f"under the paper's {paper}" if at < paper else f"not under the paper's {paper}")
    moving = " (the median still improves at the last iteration)" if at == last else ""
    others = ", ".join(f"{label(a)} {v['median_curve']}" for a, v in algs.items() if a != reference and v["median_curve"])
    n = len(mine["runs"])
    return (f"**Convergence (Fig. 8): {label(reference)}'s median best-so-far cost comes within {fraction:.0%} of its "
            f"final value ({fmt(mine['final_median'])}) at iteration {at} of {last}: {verdict}{moving}.** "
            f"{count_phrase(mine['runs_by_paper_iteration'], n, 'run').capitalize()} of {label(reference)} come "
            f"within {fraction:.0%} of their own final cost by iteration {paper} (median over runs: iteration "
            f"{fmt(mine['median_of_runs'], 0)}). The other medians settle at iteration: {others or 'none'}. "
            f"Measured on the curves of {plural(runs_found.get(reference, n), 'run')}, not a test.")


def changed_options(config: CampaignConfig) -> str:
    """The model options that differ from the defaults, as JSON, or 'default'."""
    defaults = type(config.model_options)().to_dict()
    changed = {k: v for k, v in config.options.items() if defaults.get(k) != v}
    return json.dumps(changed) if changed else "default"


def _loop_description(opts) -> str:
    if opts.sampled:
        return (f"controller sampled at {opts.controller_rate_hz:g} Hz, plant RK4 with "
                f"{opts.plant_substeps} substep(s) per sample")
    return f"continuous controller, {opts.integrator} at dt = {opts.dt:g} s"


def _profile_text(config: CampaignConfig) -> str:
    profile = PROFILES[config.profile]
    return f"`{config.profile}`, {profile.label}. {profile.description}"


def _blocks(config: CampaignConfig, tables: dict[str, Any], outcome_note: str, options: ReportOptions,
            figures: dict[str, go.Figure]) -> list[tuple]:
    B: list[tuple] = []
    opts = config.model_options
    floor = tables["diverged_cost"]
    B.append(("h", 1, f"Campaign report: {plural(config.runs, 'run')} x {plural(len(config.algorithms), 'algorithm')}"
                      + (", tuning the PID's gains" if config.controller == "pid" else "")))
    B.append(("p", f"**Model profile:** {_profile_text(config)} Model options changed from the defaults: "
                   f"{changed_options(config)} ({_loop_description(opts)}, T = {opts.t_final:g} s)."))
    B.append(("p", f"**Cost of a candidate:** {config.cost_description}. A final cost of {floor:g} or more is the "
                   f"divergence penalty (the closed loop left the safe envelope), shown as *diverged*, never as an "
                   f"RMSE."))
    B.append(("p", f"**Claims:** each claim below names its test and counts only when p < alpha = "
                   f"{options.alpha:g} at the campaign's run count; comparisons of two algorithms use the "
                   f"{TEST_NAMES[options.claim_test]} (report options `alpha`, `claim_test`; docs/MODEL.md)."))
    B.append(("p", f"Configuration: population {config.population}, {config.iterations} iterations, "
                   f"campaign seed {config.seed}, bound policy `{config.bound_policy}`, scenario "
                   f"`{config.cost.scenario}`{' (robust)' if config.cost.robust else ''}. "
                   f"Runs found: " + ", ".join(f"{label(a)} {n}" for a, n in tables["runs_found"].items())
                   + f". {outcome_note}"))
    B.append(("p", "The paper's numbers (MATLAB, 25 runs x 500 iterations, population 30) are shown in the "
                   "columns marked *paper* for comparison only; nobody has reproduced them from the print "
                   "(docs/PAPER.md), and our model fills the paper's gaps with documented options (docs/MODEL.md)."))
    B.append(("h", 2, "What holds"))
    B.append(("list", _claims(config, tables, options)))

    B.append(("h", 2, "Table 5: final cost per algorithm"))
    B.append(("p", "Mean and std include a diverged run's penalty (what the optimizer saw); the *mean of bounded "
                   "runs* leaves them out."))
    rows = []
    for r in tables["table5"]:
        paper = PAPER_TABLE5.get(r["algorithm"], (None, None, None))
        rows.append([label(r["algorithm"]), r["n"], r["diverged_runs"], fmt_cost(r["best"], floor),
                     fmt(r["mean"]), fmt(r["mean_bounded"]), fmt(r["std"]), fmt_cost(r["median"], floor),
                     fmt_cost(r["worst"], floor), fmt(r["elapsed_mean_s"], 1), fmt(r["nfev_mean"], 0),
                     fmt(paper[0]), fmt(paper[1]), fmt(paper[2])])
    B.append(("table", ["algorithm", "runs", "diverged", "best", "mean", "mean of bounded runs", "std", "median",
                        "worst", "mean elapsed [s]", "mean nfev", "paper best", "paper mean", "paper elapsed [min]"],
              rows))

    t6 = tables["table6"]
    t5 = {row["algorithm"]: row for row in tables["table5"]}
    B.append(("h", 2, f"Table 6: Wilcoxon signed-rank, {label(t6['reference']) if t6['reference'] else '-'} against each"))
    B.append(("p", "Paired samples: the final best cost of run r of each algorithm, for every run index r that "
                   "both finished. Runs of different algorithms share no seed or initial population, so this "
                   "pairing is by index only; the Mann-Whitney rank-sum test (independent samples) is given "
                   "beside it. Statistic = scipy's min(W+, W-); W+ sums the ranks where the reference's cost "
                   "is higher. One-sided p: the reference tends to be lower. With n pairs the exact two-sided "
                   "p cannot go below 2/2^n (0.0625 at n = 5): few runs cannot show significance at 0.05. "
                   "The paper's statistics (up to 18826) exceed the largest possible for 25 pairs (325), so it "
                   "cannot have paired 25 final costs; the *curve* columns pair the mean best-so-far curves "
                   "over the iterations instead, one guess at what it did."))
    rows = [[f"{label(r['reference'])} vs {label(r['other'])}", r["wilcoxon_n"],
             f"{t5[r['reference']]['n']} and {t5[r['other']]['n']}", fmt(r["wilcoxon_statistic"], 1),
             fmt(r["wilcoxon_w_plus"], 1), fmt(r["wilcoxon_p_two_sided"]), fmt(r["wilcoxon_p_less"]),
             fmt(r["mannwhitney_p_less"]), "yes" if _pair_test(r, t5, options)[0] else "no",
             fmt(r.get("curve_statistic"), 1), fmt(r.get("curve_p_two_sided")),
             fmt(PAPER_TABLE6.get(r["other"]) if r["reference"] == "mpso" else None, 1),
             "0.00" if r["reference"] == "mpso" and r["other"] in PAPER_TABLE6 else ""]
            for r in t6["rows"]]
    B.append(("table", ["comparison", "pairs", "runs (Mann-Whitney)", "statistic", "W+", "p two-sided",
                        "p one-sided", "Mann-Whitney p one-sided",
                        f"significant ({options.claim_test.replace('_', '-')}, alpha {options.alpha:g})",
                        "curve statistic", "curve p", "paper statistic", "paper p"], rows))

    t7 = tables["table7"]
    B.append(("h", 2, "Table 7: Friedman mean ranks (1 = best)"))
    B.append(("p", f"Blocks: the runs every algorithm finished ({len(t7['blocks'])}); within a run the algorithms "
                   f"are ranked by final cost, ties averaged. Friedman chi-square = {fmt(t7['statistic'], 3)}, "
                   f"p = {fmt(t7['p_value'])}{' (' + t7['note'] + ')' if t7.get('note') else ''}."))
    B.append(("table", ["", *[label(a) for a in t7["algorithms"]]],
              [["ranks", *[fmt(v, 3) for v in t7["mean_ranks"]]],
               ["paper", *[fmt(PAPER_TABLE7.get(a), 3) for a in t7["algorithms"]]]]))

    B.append(("h", 2, "Table 2: parameters of each algorithm's best run"))
    bests = tables["table2"]["bests"]
    fuzzy = config.controller == "fuzzy"
    paper_cols = [a for a in ("mpso", "pso") if a in bests] if fuzzy else []  # the paper's are fuzzy controllers
    header = ["parameter", *[f"{label(a)} (run {bests[a]['run']})" for a in bests],
              *[f"paper {label(a)}" for a in paper_cols]]
    rows = [[n, *[fmt(bests[a]["params"][n], 3) for a in bests],
             *[fmt(float(PRESETS[PAPER_PRESET[a]]["vector"][i]), 2) for a in paper_cols]]
            for i, n in enumerate(parameter_names(config))]
    rows.append(["cost", *[fmt_cost(bests[a]["rmse"], floor) for a in bests],
                 *[fmt(PAPER_TABLE2_RMSE[a], 3) for a in paper_cols]])
    B.append(("p", "Centres are magnitudes (c_NL = -value, c_PL = +value; the print's c_PL = -c_NM read as -c_NL)."
              if fuzzy else "The PID's gains [Kp, Ki, Kd] per axis (eps roll, psi yaw, theta pitch), each searched in "
                            "[0, the pole-placement grids' largest] (heli_core.pid.pid_search_bounds)."))
    B.append(("table", header, rows))

    B.append(("h", 2, "Table 3: IACS (eq. 21) of the bests, nominal scenario"))
    B.append(("table", ["controller", "RMSE", "IACS", "peak demanded rotor thrust [N]", "saturated",
                        "paper IACS"],
              [[r["label"], fmt_simulated(r), fmt(r["iacs"], 3), fmt(r["peak_demand"], 2), f"{r['saturated']:.1%}",
                fmt(PAPER_TABLE3.get(r["controller"]), 3)] for r in tables["table3"]]))

    B.append(("h", 2, "Robustness (Figs. 5-7): every best on the four scenarios"))
    B.append(("p", "Bounded = the run did not diverge (roll/yaw within the divergence angle, finite states); "
                   "*saturated*: the share of samples at which a rotor's command was clipped; *total variation*: "
                   "both propellers' |dF| summed over the run, per second of it (how much the control chatters); "
                   "the last column is the largest tracking error over the final 2 s."))
    B.append(("table", ["controller", "scenario", "RMSE", "RMSE, plant step halved", "IACS", "peak demand [N]",
                        "saturated", "total variation [N/s]",
                        "bounded", "max abs eps", "max abs psi", "max abs theta", "final abs error"],
              [[r["label"], r["scenario"], fmt_simulated(r), fmt(r["rmse_refined"], 9) if not r["diverged"] else "",
                fmt(r["iacs"], 2), fmt(r["peak_demand"], 2), f"{r['saturated']:.1%}", fmt(r["force_variation"], 1),
                fmt(not r["diverged"]),
                fmt(r["max_abs_eps"], 3), fmt(r["max_abs_psi"], 3), fmt(r["max_abs_theta"], 3),
                fmt(r["final_abs_error"], 4)] for r in tables["robustness"]]))
    for scenario in config.scenarios:
        B.append(("figure", f"robustness_{scenario}", figures[f"robustness_{scenario}"],
                  f"Figure: {get_scenario(scenario).label}"))

    B.append(("h", 2, "Step-size check"))
    B.append(("p", f"Each best's campaign cost recomputed at dt and dt/2; flagged when it moves by more than "
                   f"{STEP_TOLERANCE:g} (docs/PAPER.md: optimizers exploit integration error)."))
    B.append(("table", ["algorithm", "cost at dt", "cost at dt/2", "difference", "step-dependent"],
              [[label(r["algorithm"]), fmt_cost(r["cost_dt"], floor, 6), fmt_cost(r["cost_dt_half"], floor, 6),
                fmt(r["difference"], 6), fmt(r["step_dependent"])] for r in tables["step_check"]]))
    B.append(("h", 2, "Fig. 8"))
    B.append(("p", "Median over runs of the best-so-far cost per iteration (means: click the legend), log scale."))
    conv = tables.get("convergence", {"algorithms": {}})
    marks = [m for m in FIG8_MARKS if m < config.iterations] + [config.iterations]
    B.append(("p", f"The median at chosen iterations; *within {CONVERGENCE_FRACTION:.0%}*: the first iteration "
                   f"from which the median stays within {CONVERGENCE_FRACTION:.0%} of its final value (the "
                   f"diamond on the figure); *runs by {PAPER_CONVERGENCE_ITERATIONS}*: the runs whose own "
                   f"best-so-far cost is within {CONVERGENCE_FRACTION:.0%} of their final cost by iteration "
                   f"{PAPER_CONVERGENCE_ITERATIONS}."))
    rows = []
    for alg, curves in tables["fig8"].items():
        c = conv["algorithms"].get(alg, {})
        median = curves["median"]
        rows.append([label(alg), *[fmt_cost(median[m - 1], floor) if len(median) >= m else "" for m in marks],
                     fmt(c.get("median_curve")), f"{c.get('runs_by_paper_iteration', 0)} of {len(c.get('runs', {}))}"])
    B.append(("table", ["algorithm", *[str(m) for m in marks], f"within {CONVERGENCE_FRACTION:.0%}",
                        f"runs by {PAPER_CONVERGENCE_ITERATIONS}"], rows))
    B.append(("figure", "fig8_rmse_evolution", figures["fig8"], "Fig. 8: RMSE evolution"))
    return B


def _md(blocks: list[tuple]) -> str:
    out = []
    for block in blocks:
        if block[0] == "h":
            out.append("#" * block[1] + " " + block[2])
        elif block[0] == "p":
            out.append(block[1])
        elif block[0] == "list":
            out.append("\n".join(f"- {item}" for item in block[1]))
        elif block[0] == "table":
            header, rows = block[1], block[2]
            lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
            lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
            out.append("\n".join(lines))
        elif block[0] == "figure":  # build_report writes it beside report.md
            out.append(f"[{block[3]}]({block[1]}.html)")
    return "\n\n".join(out) + "\n"


def _inline_html(text: str) -> str:
    import re

    text = html.escape(text)
    text = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", text)
    text = re.sub(r"\*(.+?)\*", r"<em>\1</em>", text)
    text = re.sub(r"`(.+?)`", r"<code>\1</code>", text)
    return re.sub(r"\[(.+?)\]\((.+?)\)", r'<a href="\2">\1</a>', text)


# The report is one file that opens anywhere, offline: plotly.js (4.8 MB as shipped) is inline
# once, gzipped and written in basE91 (a printable alphabet without '<', so it cannot end its
# <script> element: 1.23 bytes per byte against base64's 1.33); the figures' JSON too, their
# traces thinned (REPORT_TRACE_POINTS) and every number cut to REPORT_DIGITS significant digits.
# A small script unpacks both with the browser's DecompressionStream, runs plotly.js and draws
# each figure into its <div>.
_B91 = "".join(chr(c) for c in range(0x21, 0x7F) if chr(c) not in '<"\\')
assert len(_B91) == 91


def b91encode(data: bytes) -> str:
    """basE91 (Joachim Henke's scheme) over _B91: 13 or 14 bits per two characters."""
    out: list[str] = []
    b = n = 0
    for byte in data:
        b |= byte << n
        n += 8
        if n > 13:
            v = b & 8191
            if v > 88:
                b >>= 13
                n -= 13
            else:
                v = b & 16383
                b >>= 14
                n -= 14
            out.append(_B91[v % 91] + _B91[v // 91])
    if n:
        out.append(_B91[b % 91])
        if n > 7 or b > 90:
            out.append(_B91[b // 91])
    return "".join(out)


def b91decode(text: str) -> bytes:
    """The inverse of b91encode (the report's script does the same in JavaScript)."""
    table = {c: i for i, c in enumerate(_B91)}
    out = bytearray()
    v, b, n = -1, 0, 0
    for ch in text:
        d = table[ch]
        if v < 0:
            v = d
            continue
        v += d * 91
        b |= v << n
        n += 13 if (v & 8191) > 88 else 14
        while n > 7:
            out.append(b & 255)
            b >>= 8
            n -= 8
        v = -1
    if v >= 0:
        out.append((b | v << n) & 255)
    return bytes(out)


def _pack(text: str) -> str:
    return b91encode(gzip.compress(text.encode(), compresslevel=9, mtime=0))


def unpack(packed: str) -> str:
    """A packed payload of report.html back as text (the tests read the figures through it)."""
    return gzip.decompress(b91decode(packed)).decode()


QUANT_LEVELS = 8192  # a packed trace's resolution: 1/8192 of its range (a chart's panel is < 1000 px)


def _plain(value: Any) -> Any:
    """plotly's typed array ({"dtype": "f8", "bdata": base64}, as to_plotly_json gives numpy
    arrays) as a numpy array; anything else as it is."""
    if isinstance(value, dict) and set(value) >= {"dtype", "bdata"}:
        a = np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
        return a.reshape(value["shape"]) if value.get("shape") and isinstance(value["shape"], (list, tuple)) else a
    return value


def _short_numbers(value: Any) -> Any:
    """Every float of a figure's JSON at REPORT_DIGITS significant digits (NaN, inf: null)."""
    value = _plain(value)
    if isinstance(value, dict):
        return {k: _short_numbers(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_short_numbers(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        return float(f"{value:.{REPORT_DIGITS}g}") if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def quantize(values: Any) -> dict[str, Any] | None:
    """A long finite numeric series as {"o": first, "s": step, "d": [integer steps]}: each value
    on a grid of QUANT_LEVELS over the series' range, as the difference from the one before
    (small integers, which gzip packs well); None for anything else (kept as it is)."""
    try:
        a = np.asarray(_plain(values), dtype=float)
    except (TypeError, ValueError):
        return None
    if a.ndim != 1 or a.size < 16 or not np.all(np.isfinite(a)):
        return None
    lo, hi = float(a.min()), float(a.max())
    step = float(f"{(hi - lo) / QUANT_LEVELS:.3g}") if hi > lo else 1.0
    q = np.rint((a - a[0]) / step).astype(np.int64)
    return {"o": float(a[0]), "s": step, "d": np.diff(q, prepend=0).tolist()}


def dequantize(packed: dict[str, Any]) -> list[float]:
    """The series quantize() packed (as the report's script rebuilds it)."""
    return (packed["o"] + packed["s"] * np.cumsum(packed["d"])).tolist()


def figure_json(fig: go.Figure) -> dict[str, Any]:
    """A figure as plain JSON: its traces' x and y quantized (quantize), every other float at
    REPORT_DIGITS significant digits (lists, not plotly's base64 typed arrays)."""
    spec = fig.to_plotly_json()
    data = []
    for trace in spec.get("data", []):
        packed = {k: quantize(trace[k]) for k in ("x", "y") if k in trace}
        data.append({k: ({"q": packed[k]} if packed.get(k) else _short_numbers(v)) for k, v in trace.items()})
    return {"data": data, "layout": _short_numbers(spec.get("layout", {}))}


def _plotly_js() -> tuple[str, str]:
    """plotly.js as the plotly package ships it, and its licence banner (kept readable)."""
    from plotly.offline import get_plotlyjs

    js = get_plotlyjs()
    banner = js[:js.index("*/") + 2] if js.startswith("/*") else ""
    return js, banner


_UNPACK_JS = """(function () {
  var A = %s;
  function b91(s) {
    var T = {}, i; for (i = 0; i < A.length; i++) T[A.charAt(i)] = i;
    var out = new Uint8Array(Math.ceil(s.length * 14 / 16) + 2), o = 0, v = -1, b = 0, n = 0, d;
    for (i = 0; i < s.length; i++) {
      d = T[s.charAt(i)]; if (d === undefined) continue;
      if (v < 0) { v = d; continue; }
      v += d * 91; b |= v << n; n += (v & 8191) > 88 ? 13 : 14;
      do { out[o++] = b & 255; b >>>= 8; n -= 8; } while (n > 7);
      v = -1;
    }
    if (v + 1) out[o++] = (b | v << n) & 255;
    return out.subarray(0, o);
  }
  function text(id) {
    var bytes = b91(document.getElementById(id).textContent);
    return new Response(new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"))).text();
  }
  function say(message) {
    var divs = document.querySelectorAll("div.report-figure");
    for (var i = 0; i < divs.length; i++) divs[i].textContent = message;
  }
  if (typeof DecompressionStream === "undefined") { say("This browser cannot unpack the figures (it has no DecompressionStream)."); return; }
  Promise.all([text("report-plotly"), text("report-figures")]).then(function (parts) {
    var s = document.createElement("script"); s.textContent = parts[0]; document.head.appendChild(s);
    var figures = JSON.parse(parts[1]);
    function series(p) { var out = new Array(p.d.length), q = 0; for (var i = 0; i < p.d.length; i++) { q += p.d[i]; out[i] = p.o + p.s * q; } return out; }
    Object.keys(figures).forEach(function (id) {
      figures[id].data.forEach(function (t) { ["x", "y"].forEach(function (k) { if (t[k] && t[k].q) t[k] = series(t[k].q); }); });
      Plotly.newPlot(id, figures[id].data, figures[id].layout, {responsive: true, displaylogo: false});
    });
    document.body.dataset.figures = String(Object.keys(figures).length);
  }).catch(function (err) { say("The figures could not be drawn: " + err); });
})();"""


def _html(blocks: list[tuple], title: str) -> str:
    """One self-contained page: plotly.js inline once, every figure embedded (both packed)."""
    body = []
    figures: dict[str, Any] = {}
    for block in blocks:
        if block[0] == "h":
            body.append(f"<h{block[1]}>{_inline_html(block[2])}</h{block[1]}>")
        elif block[0] == "p":
            body.append(f"<p>{_inline_html(block[1])}</p>")
        elif block[0] == "list":
            body.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in block[1]) + "</ul>")
        elif block[0] == "table":
            head = "".join(f"<th>{_inline_html(str(h))}</th>" for h in block[1])
            rows = "".join("<tr>" + "".join(f"<td>{_inline_html(str(c))}</td>" for c in row) + "</tr>"
                           for row in block[2])
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif block[0] == "figure":
            div_id = f"{block[1]}_plot"
            figures[div_id] = figure_json(block[2])
            height = int(block[2].layout.height or 450)
            body.append(f"<figure id='{block[1]}'><div id='{div_id}' class='report-figure' "
                        f"style='min-height:{height}px'></div>"
                        f"<figcaption>{_inline_html(block[3])}</figcaption></figure>")
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:1em 0;font-size:90%}td,th{border:1px solid #ccc;"
             "padding:2px 6px;text-align:right}th{background:#f3f3f3}td:first-child{text-align:left}")
    js, banner = _plotly_js()
    packed = (f"<script type='application/octet-stream' id='report-plotly'>{_pack(js)}</script>"
              f"<script type='application/octet-stream' id='report-figures'>"
              f"{_pack(json.dumps(figures, separators=(',', ':'), allow_nan=False))}</script>"
              f"<script>{_UNPACK_JS % json.dumps(_B91)}</script>") if figures else ""
    notice = f"<!-- {banner.strip('/* ').replace('--', '-')} -->" if banner else ""
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{style}</style>{notice}</head><body>{''.join(body)}{packed}</body></html>\n")


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        if not rows:
            return
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def published_bests(config: CampaignConfig, tables: dict[str, Any]) -> dict[str, Any]:
    """Every algorithm's best (full precision) and the PID baseline, with their figures per
    scenario: the data a document quotes and a test recomputes (tests/core/test_published.py);
    and every run's final cost ({algorithm: {run: cost}}), what Tables 5-7 are computed from."""
    rob: dict[str, dict[str, Any]] = {}
    for r in tables["robustness"]:
        rob.setdefault(r["controller"], {})[r["scenario"]] = {
            k: r[k] for k in ("rmse", "iacs", "diverged", "peak_demand", "saturated", "rmse_refined")}
    bests = tables["table2"]["bests"]
    controllers = {a: {"controller": config.controller, "run": bests[a].get("run"), "cost": bests[a]["rmse"],
                       "params": bests[a]["params"], "metrics": rob[a]} for a in bests}
    pid_name = pid_preset_for(config.profile)
    controllers["pid"] = {"controller": "pid", "preset": pid_name,
                          "params": dict(zip(PID_PARAM_NAMES, PID_PRESETS[pid_name]["vector"].tolist())),
                          "metrics": rob["pid"]}
    return {"profile": config.profile, "options": config.options, "cost": config.cost_description,
            "controllers": controllers, "final_costs": tables["final_costs"]}


def robustness_figures(config: CampaignConfig, tables: dict[str, Any], results: dict) -> dict[str, go.Figure]:
    """Figs. 4-7: the best MPSO and PSO (or the first two bests) beside the PID baseline, per scenario."""
    bests = tables["table2"]["bests"]
    shown = [a for a in ("mpso", "pso") if a in bests] or list(bests)[:2]
    pid_label = PID_PRESETS[pid_preset_for(config.profile)]["label"]
    figures = {}
    for scenario in config.scenarios:
        runs_shown = [results[(a, scenario)] for a in shown] + [results[("pid", scenario)]]
        names = [f"best {label(a)}" for a in shown] + [pid_label]
        figures[scenario] = response_figure(runs_shown, names, title=f"{get_scenario(scenario).label}: best "
                                            + " and ".join(label(a) for a in shown) + " vs PID",
                                            max_points=REPORT_TRACE_POINTS)
    return figures


def render_report(config: CampaignConfig, runs: dict, outcome_note: str = "", *,
                  title: str = "HeliTune campaign", options: ReportOptions | None = None) -> dict[str, Any]:
    """Every table, figure and the report of `runs` (as load_runs gives them), without touching the disk.

    Returns {"tables": the raw tables (NaN where undefined; jsonable() makes them JSON-safe),
    "markdown": report.md, "html": report.html (self-contained: figures inline),
    "bests": published_bests(), "figures": {"fig8": Figure, "robustness_<scenario>": Figure}}.
    The service and the CLI both render through here.
    """
    tables = compute_tables(config, runs)
    results = simulation_tables(config, tables)
    figures = {"fig8": fig8(config, tables),
               **{f"robustness_{s}": f for s, f in robustness_figures(config, tables, results).items()}}
    options = options or ReportOptions()
    tables["report_options"] = options.to_dict()
    blocks = _blocks(config, tables, outcome_note, options, figures)
    return {"tables": tables, "markdown": _md(blocks), "html": _html(blocks, title),
            "bests": published_bests(config, tables), "figures": figures}


def build_report(out: Path | str, outcome_note: str = "", options: ReportOptions | None = None) -> dict[str, Any]:
    """Recompute every table and figure from the folder's runs, write them; return the tables."""
    out = Path(out)
    config = load_config(out)
    rendered = render_report(config, load_runs(out, config), outcome_note, title=f"HeliTune campaign {out.name}",
                             options=options)
    tables = rendered["tables"]
    write_json_atomic(out / "tables.json", _jsonable(tables))
    tdir = out / "tables"
    bests = tables["table2"]["bests"]
    _write_csv(tdir / "table2_params.csv", [{"parameter": n, **{a: bests[a]["params"][n] for a in bests}}
                                            for n in tables["table2"]["parameters"]] + [{"parameter": "rmse", **{a: bests[a]["rmse"] for a in bests}}])
    _write_csv(tdir / "table3_iacs.csv", tables["table3"])
    _write_csv(tdir / "table5_summary.csv", tables["table5"])
    _write_csv(tdir / "table6_wilcoxon.csv", tables["table6"]["rows"])
    _write_csv(tdir / "table7_friedman.csv", [{"algorithm": a, "mean_rank": r} for a, r in
                                              zip(tables["table7"]["algorithms"], tables["table7"]["mean_ranks"])])
    _write_csv(tdir / "robustness.csv", tables["robustness"])
    _write_csv(tdir / "step_check.csv", tables["step_check"])
    write_json_atomic(out / "bests.json", _jsonable(rendered["bests"]))
    rendered["figures"]["fig8"].write_html(out / "fig8_rmse_evolution.html", include_plotlyjs="directory")
    for scenario in config.scenarios:
        rendered["figures"][f"robustness_{scenario}"].write_html(out / f"robustness_{scenario}.html",
                                                                 include_plotlyjs="directory")
    (out / "report.md").write_text(rendered["markdown"])
    (out / "report.html").write_text(rendered["html"])
    return tables


jsonable = _jsonable


__all__ = ["build_report", "render_report", "ReportOptions", "count_phrase", "jsonable", "robustness_figures",
           "compute_tables", "simulation_tables", "fig8", "STEP_TOLERANCE", "converged_at", "CONVERGENCE_FRACTION"]
