"""The fuzzy controller against the PID on equal terms (issue 30, item 6), from the studies' folders.

Three controllers on one profile and cost: the fuzzy study's best run, the PID search's best run
(``helitune campaign --controller pid``: the same optimizers on the same cost), and the profile's
pole-placement PID (its grid search on that cost). Each is simulated in every scenario of the
profile, with its tracking (RMSE), its effort (IACS), how often a rotor command is clipped, and how
much the propellers' forces chatter (total variation per second); and each is put through the
robustness sweep (heli_core.robustness: 200 draws of the rig's uncertain parts), recorded beside
the study because a sweep takes a minute (``record_sweeps``). ``comparison_markdown`` writes the
section docs/RESULTS.md quotes; every sentence in it is a measurement this module recomputes.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..decision import PRESETS
from ..options import options_for_profile
from ..pid import PID_PRESETS, pid_preset_for
from ..robustness import force_variation, robustness_sweep
from ..scenarios import get_scenario
from ..simulate import simulate
from .report import STEP_TOLERANCE, count_phrase, fmt, label, parameter_names
from .runner import load_config, load_runs

SWEEP_DRAWS = 200  # the publication rule's sweep (docs/RESULTS.md, rig v2: >= 95 % of the draws bounded)
SWEEP_SEED = 0
SWEEP_SCENARIO = "nominal"
PUBLISHABLE_BOUNDED_SHARE = 0.95  # the publication rule: at least this share of the sweep's draws bounded


def sweep_passes(summary: dict[str, Any]) -> bool:
    """Whether a sweep's bounded draws meet the publication rule's share."""
    return summary["bounded"] >= PUBLISHABLE_BOUNDED_SHARE * summary["draws"]


@dataclass(frozen=True)
class Contender:
    """One controller of the comparison: what it is, where it came from, its parameters."""

    key: str  # "fuzzy", "pid_search", "pid_grid", or "best-<algorithm>" (an algorithm's best of the study)
    title: str
    controller: str  # "fuzzy" or "pid"
    params: tuple[float, ...]
    origin: str
    sweep_key: str = ""  # its sweep file's name: the key, or the algorithm's best's for the study's best

    @property
    def sweep_name(self) -> str:
        return self.sweep_key or self.key


def best_of(out: Path) -> tuple[str, int, dict[str, float], float] | None:
    """(algorithm, run, params, cost) of the folder's lowest final cost, or None without runs."""
    config = load_config(out)
    runs = load_runs(out, config)
    if not runs:
        return None
    (alg, run), rec = min(runs.items(), key=lambda item: (item[1]["best_cost"], item[0]))
    return alg, run, rec["params"], float(rec["best_cost"])


def contenders(fuzzy_out: Path, pid_out: Path | None) -> list[Contender]:
    """The fuzzy study's best, the PID search's best (when its folder has runs), the grid PID."""
    config = load_config(fuzzy_out)
    out = []
    for folder, key, what in ((fuzzy_out, "fuzzy", "adaptive fuzzy"), (pid_out, "pid_search", "PID, searched")):
        found = best_of(folder) if folder is not None and (folder / "campaign.json").exists() else None
        if found:
            alg, run, params, cost = found
            names = parameter_names(load_config(folder))
            out.append(Contender(key, f"{what} ({label(alg)} run {run})", "pid" if key == "pid_search" else "fuzzy",
                                 tuple(float(params[n]) for n in names),
                                 f"`docs/results/{folder.name}`, the lowest final cost of its runs ({fmt(cost)})",
                                 f"best-{alg}" if key == "fuzzy" else ""))
    grid = pid_preset_for(config.profile)
    out.append(Contender("pid_grid", f"PID, pole placement (`{grid}`)", "pid",
                         tuple(float(v) for v in PID_PRESETS[grid]["vector"]),
                         "the pole-placement grid search on the same cost (docs/MODEL.md, \"PID baseline\")"))
    return out


def algorithm_bests(fuzzy_out: Path) -> list[Contender]:
    """Every algorithm's best run of the study: the candidates for a published preset."""
    config = load_config(fuzzy_out)
    runs = load_runs(fuzzy_out, config)
    out = []
    for alg in config.algorithms:
        mine = {r: rec for (a, r), rec in runs.items() if a == alg}
        if mine:
            run = min(mine, key=lambda r: (mine[r]["best_cost"], r))
            names = parameter_names(config)
            out.append(Contender(f"best-{alg}", f"{label(alg)} (run {run})", config.controller,
                                 tuple(float(mine[run]["params"][n]) for n in names),
                                 f"`docs/results/{fuzzy_out.name}`, {label(alg)}'s lowest final cost "
                                 f"({fmt(float(mine[run]['best_cost']))})"))
    return out


def scenario_figures(contender: Contender, profile: str, scenarios: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """Per scenario: RMSE, IACS, the share of samples with a clipped rotor command, the propellers'
    total variation per second, the peak demand and whether it stayed bounded."""
    options = options_for_profile(profile)
    figures = {}
    for scenario in scenarios:
        res = simulate(np.array(contender.params), scenario=scenario, options=options, controller=contender.controller)
        figures[scenario] = {"rmse": float(res.rmse), "iacs": float(res.iacs), "bounded": not res.diverged,
                             "saturated": float(max(res.actuators.saturated_front, res.actuators.saturated_back)),
                             "force_variation": force_variation(res), "peak_demand": float(res.actuators.peak_demand),
                             "t_final": float(options.t_final)}
    return figures


def sweep_path(folder: Path, key: str) -> Path:
    return folder / "sweeps" / f"{key}-{SWEEP_SCENARIO}-{SWEEP_DRAWS}-seed{SWEEP_SEED}.json"


def run_sweep(contender: Contender, profile: str) -> dict[str, Any]:
    """The robustness sweep of one contender, as its file records it (its parameters beside it)."""
    sweep = robustness_sweep(np.array(contender.params), options_for_profile(profile), draws=SWEEP_DRAWS,
                             seed=SWEEP_SEED, scenario=SWEEP_SCENARIO, controller=contender.controller)
    return {"key": contender.sweep_name, "controller": contender.controller, "profile": profile,
            "params": list(contender.params), **sweep.to_dict()}


def profile_preset(profile: str) -> str | None:
    """Today's fuzzy preset of a profile (the first by its file's order): the one a study's best
    must beat to replace it."""
    return next((name for name, r in PRESETS.items() if r["profile"] == profile), None)


def preset_contender(name: str) -> Contender:
    """A preset as a contender: its sweep sits beside the study's, under the key preset-<name>."""
    return Contender(f"preset-{name}", f"`{name}`", "fuzzy",
                     tuple(float(v) for v in PRESETS[name]["vector"]), "today's preset")


def swept(fuzzy_out: Path, pid_out: Path | None) -> list[Contender]:
    """Every controller that needs a sweep: each algorithm's best of the study, the PIDs, and
    the profile's fuzzy preset (the publication verdict compares the bests' sweeps with its)."""
    out = {c.sweep_name: c for c in algorithm_bests(fuzzy_out)}
    for contender in contenders(fuzzy_out, pid_out):
        out.setdefault(contender.sweep_name, contender)
    preset = profile_preset(load_config(fuzzy_out).profile)
    if preset is not None:
        out.setdefault(f"preset-{preset}", preset_contender(preset))
    return list(out.values())


def record_sweeps(fuzzy_out: Path, pid_out: Path | None) -> list[str]:
    """(Re)run the sweep of every controller whose file is missing or holds other parameters (a
    minute each); the names rerun. Files of bests no longer current are removed. They sit in the
    fuzzy study's folder, under sweeps/."""
    profile = load_config(fuzzy_out).profile
    rerun, keep = [], set()
    for contender in swept(fuzzy_out, pid_out):
        path = sweep_path(fuzzy_out, contender.sweep_name)
        keep.add(path.name)
        stored = json.loads(path.read_text()) if path.exists() else None
        if stored is None or stored["params"] != list(contender.params):
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(run_sweep(contender, profile), indent=1, allow_nan=False) + "\n")
            rerun.append(contender.sweep_name)
    for stale in (fuzzy_out / "sweeps").glob("*.json"):
        if stale.name not in keep:
            stale.unlink()
    return rerun


def _stored_sweep(fuzzy_out: Path, contender: Contender) -> dict[str, Any] | None:
    """The contender's sweep summary, or None where its file is missing or holds other parameters."""
    path = sweep_path(fuzzy_out, contender.sweep_name)
    stored = json.loads(path.read_text()) if path.exists() else None
    return _sweep_summary(stored) if stored is not None and stored["params"] == list(contender.params) else None


def _sweep_summary(stored: dict[str, Any]) -> dict[str, Any]:
    draws = stored["draws"]
    bounded = [d for d in draws if d["bounded"]]
    return {"draws": len(draws), "bounded": len(bounded),
            "median_rmse": float(np.median([d["rmse"] for d in bounded])) if bounded else math.nan,
            "median_variation": float(np.median([d["force_variation"] for d in bounded])) if bounded else math.nan,
            "mean_saturated": float(np.mean([d["saturated"] for d in bounded])) if bounded else math.nan}


def compare(fuzzy_out: Path, pid_out: Path | None = None) -> dict[str, Any]:
    """Every contender's figures per scenario, its cost J recomputed from them, and its sweep's
    summary (None where its file is missing or stale: record_sweeps writes it)."""
    config = load_config(fuzzy_out)
    weight = float(config.cost.effort_weight or 0.0)
    rows = []
    for contender in contenders(fuzzy_out, pid_out):
        figures = scenario_figures(contender, config.profile, config.scenarios)
        j = _j(figures, weight)
        rows.append({"contender": contender, "figures": figures, "cost": j, "sweep": _stored_sweep(fuzzy_out, contender)})
    return {"profile": config.profile, "scenarios": config.scenarios, "effort_weight": weight, "rows": rows,
            "pid_folder": pid_out.name if pid_out is not None else None,
            "publication": publication(fuzzy_out)}


def _j(figures: dict[str, dict[str, Any]], weight: float) -> float:
    """The worst over the scenarios of RMSE + weight IACS / T; inf when one diverged."""
    if any(not f["bounded"] for f in figures.values()):
        return math.inf
    return max(f["rmse"] + weight * f["iacs"] / f["t_final"] for f in figures.values())


def publication(fuzzy_out: Path) -> dict[str, Any]:
    """The publication rule (docs/RESULTS.md, rig v2) on every algorithm's best of the study:
    bounded in every scenario, its cost moved by at most the step tolerance when the plant step is
    refined, at least 95 % of the sweep's draws bounded; whether it beats the profile's fuzzy
    preset on J (from the same figures) and on the sweep (its file beside the bests'), and so
    whether it replaces the preset."""
    config = load_config(fuzzy_out)
    weight = float(config.cost.effort_weight or 0.0)
    tolerance = config.cost.step_tolerance if config.cost.step_tolerance is not None else STEP_TOLERANCE
    preset = profile_preset(config.profile)
    preset_j = _j(preset_metrics_figures(preset, config), weight) if preset else math.inf
    preset_sweep = _stored_sweep(fuzzy_out, preset_contender(preset)) if preset else None
    bests = algorithm_bests(fuzzy_out)
    rows = []
    if bests:
        X = np.array([c.params for c in bests])
        at_dt = config.problem(step_check=False)(X)
        refined = config.model_options.refined()
        at_half = config.problem(step_check=False, dt=refined.dt, plant_substeps=refined.plant_substeps)(X)
        for contender, c1, c2 in zip(bests, at_dt, at_half):
            figures = scenario_figures(contender, config.profile, config.scenarios)
            sweep = _stored_sweep(fuzzy_out, contender)
            row = {"contender": contender, "cost": _j(figures, weight),
                   "bounded_everywhere": all(f["bounded"] for f in figures.values()),
                   "step_change": float(abs(c2 - c1)), "step_robust": bool(abs(c2 - c1) <= tolerance),
                   "sweep": sweep, "sweep_ok": bool(sweep and sweep_passes(sweep))}
            row["publishable"] = row["bounded_everywhere"] and row["step_robust"] and row["sweep_ok"]
            row["beats_preset"] = row["cost"] < preset_j
            row["sweep_no_worse"] = sweep_no_worse(sweep, preset_sweep)
            row["replaces_preset"] = row["publishable"] and row["beats_preset"] and row["sweep_no_worse"]
            rows.append(row)
    return {"preset": preset, "preset_cost": preset_j, "preset_sweep": preset_sweep, "tolerance": tolerance,
            "rows": rows}


def sweep_no_worse(sweep: dict[str, Any] | None, preset_sweep: dict[str, Any] | None) -> bool:
    """A best's sweep is no worse than the preset's: as many draws bounded or more, and a median
    RMSE over them no higher. A publishable best replaces the preset only with a lower J and such a
    sweep: a lower J bought with a weaker sweep is a trade, and the preset is what a user takes to a
    real rig, whose uncertain parts the sweep draws. False where either sweep is not recorded."""
    if not (sweep and preset_sweep):
        return False
    return sweep["bounded"] >= preset_sweep["bounded"] and sweep["median_rmse"] <= preset_sweep["median_rmse"]


def preset_metrics_figures(name: str, config: Any) -> dict[str, dict[str, Any]]:
    """A fuzzy preset's figures per scenario of the campaign's profile (simulated now)."""
    record = PRESETS[name]
    contender = Contender(name, name, "fuzzy", tuple(float(v) for v in record["vector"]), "preset")
    return scenario_figures(contender, config.profile, config.scenarios)


def comparison_markdown(fuzzy_out: Path, pid_out: Path | None = None, level: int = 3) -> str:
    """The comparison as a section of docs/RESULTS.md: its table and its measured sentences."""
    data = compare(fuzzy_out, pid_out)
    rows, scenarios = data["rows"], data["scenarios"]
    h = "#" * level
    lines = [f"{h} The fuzzy controller against the PID, on equal terms", ""]
    lines.append("Each controller below was tuned on the same cost: "
                 + "; ".join(f"**{r['contender'].title}**: {r['contender'].origin}" for r in rows) + ".")
    if not any(r["contender"].key == "pid_search" for r in rows):
        where = f"`docs/results/{data['pid_folder']}`" if data["pid_folder"] else "a PID study's folder"
        lines.append("")
        lines.append(f"No PID search has finished a run yet ({where}): the PID here is the pole-placement one only.")
    lines += ["", f"J = the worst over the scenarios of RMSE + {data['effort_weight']:g} IACS / T, recomputed from "
              "the figures at the plant step (the campaigns' J also took the worse of the step and half of it). "
              "*saturated*: the share of samples at which a rotor command was clipped; *total variation*: both "
              "propellers' |dF| summed over the run, per second (how much the control chatters).", ""]
    header = ["controller", "J", *[f"RMSE {get_scenario(s).label}" for s in scenarios], "IACS nominal",
              "saturated nominal", "total variation nominal [N/s]", "peak demand nominal [N]"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        f = r["figures"]
        lines.append("| " + " | ".join([
            r["contender"].title, fmt(r["cost"]) if math.isfinite(r["cost"]) else "diverged",
            *[fmt(f[s]["rmse"]) if f[s]["bounded"] else "diverged" for s in scenarios],
            fmt(f["nominal"]["iacs"], 1), f"{f['nominal']['saturated']:.1%}", fmt(f["nominal"]["force_variation"], 1),
            fmt(f["nominal"]["peak_demand"], 2)]) + " |")
    lines += ["", "Every scenario, with the effort, the time saturated and the chattering beside the tracking:", ""]
    header = ["controller", "scenario", "RMSE", "IACS", "saturated", "total variation [N/s]", "peak demand [N]",
              "bounded"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        for scenario in scenarios:
            f = r["figures"][scenario]
            lines.append("| " + " | ".join([
                r["contender"].title, get_scenario(scenario).label, fmt(f["rmse"]) if f["bounded"] else "diverged",
                fmt(f["iacs"], 1), f"{f['saturated']:.1%}", fmt(f["force_variation"], 1), fmt(f["peak_demand"], 2),
                fmt(f["bounded"])]) + " |")
    lines += ["", f"The robustness sweep ({SWEEP_DRAWS} draws, seed {SWEEP_SEED}, {SWEEP_SCENARIO}; the draws vary the "
              "body mass, each propeller's gain, the reverse-thrust factor, the motor lag, the encoders and the noise "
              "on the angles read: docs/MODEL.md, \"Robustness sweep\"); the medians and mean are over the bounded draws:", ""]
    header = ["controller", "bounded", "median RMSE", "median total variation [N/s]", "mean saturated"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        s = r["sweep"]
        lines.append("| " + " | ".join([r["contender"].title, *(
            [f"{s['bounded']} of {s['draws']}", fmt(s["median_rmse"]), fmt(s["median_variation"], 1),
             f"{s['mean_saturated']:.1%}"] if s else ["not recorded (tools/publish_study.py records it)", "", "", ""])])
            + " |")
    lines += ["", *[f"- {sentence}" for sentence in comparison_sentences(data)]]
    pub = data["publication"]
    if pub["rows"]:
        ps = pub["preset_sweep"]
        lines += ["", f"{h}# Which of the study's bests could be published", "",
                  f"The publication rule (Part 2): bounded in every scenario; the cost moved by at most "
                  f"{pub['tolerance']:g} when the plant step is refined; at least 95 % of the {SWEEP_DRAWS} sweep "
                  f"draws bounded. A best that passes replaces today's preset `{pub['preset']}` when its J is "
                  f"below the preset's (J {fmt(pub['preset_cost'])} from the same figures) and its sweep is no "
                  f"worse: as many draws bounded or more, and a median RMSE over them no higher (`{pub['preset']}`: "
                  + (f"{ps['bounded']} of {ps['draws']} bounded, median RMSE {fmt(ps['median_rmse'])}" if ps
                     else "its sweep not recorded") + "). The preset is what a user takes to a real rig, whose "
                  "uncertain parts the sweep draws: a lower J bought with a weaker sweep is a trade, not a win.", ""]
        header = ["best", "J", "bounded in every scenario", "cost change, step refined", "sweep bounded",
                  "sweep median RMSE", "publishable", f"J below `{pub['preset']}`'s",
                  f"sweep no worse than `{pub['preset']}`'s", "replaces the preset"]
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for r in pub["rows"]:
            sw = r["sweep"]
            lines.append("| " + " | ".join([
                r["contender"].title, fmt(r["cost"]) if math.isfinite(r["cost"]) else "diverged",
                fmt(r["bounded_everywhere"]), fmt(r["step_change"], 6),
                f"{sw['bounded']} of {sw['draws']}" if sw else "not recorded",
                fmt(sw["median_rmse"]) if sw else "", fmt(r["publishable"]),
                fmt(r["beats_preset"]), fmt(r["sweep_no_worse"]), fmt(r["replaces_preset"])]) + " |")
        lines += ["", f"- {publication_sentence(pub)}"]
    return "\n".join(lines).strip() + "\n"


def publication_sentence(pub: dict[str, Any]) -> str:
    """Which bests pass the rule, and whether one of them replaces the preset (sweep_no_worse):
    the lowest J among those that also have a sweep no worse; else the preset stays, and the
    passing bests with a lower J are named with the sweep that holds them back."""
    rows, preset, ps = pub["rows"], pub["preset"], pub["preset_sweep"]
    ok = [r for r in rows if r["publishable"]]
    text = (f"**Publishable: {count_phrase(len(ok), len(rows), 'best')}**"
            + (f" ({', '.join(r['contender'].title for r in ok)})" if ok and len(ok) < len(rows) else "") + "; ")
    replacing = [r for r in ok if r["replaces_preset"]]
    if replacing:
        top = min(replacing, key=lambda r: r["cost"])
        return text + (f"**{top['contender'].title} passes, its J ({fmt(top['cost'])}) is below `{preset}`'s "
                       f"({fmt(pub['preset_cost'])}) and its sweep is no worse ({_sweep_words(top['sweep'])}; "
                       f"`{preset}`: {_sweep_words(ps)})**: it replaces the preset.")
    lower = sorted((r for r in ok if r["beats_preset"]), key=lambda r: r["cost"])
    if lower and not ps:
        return text + (f"**{lower[0]['contender'].title} passes with a J ({fmt(lower[0]['cost'])}) below `{preset}`'s "
                       f"({fmt(pub['preset_cost'])}), but `{preset}`'s sweep is not recorded** "
                       "(tools/publish_study.py records it): the preset stays until it is.")
    if not lower:
        return text + f"**none that passes has a J below `{preset}`'s ({fmt(pub['preset_cost'])})**: the preset stays."
    return text + (f"**none that passes has both a J below `{preset}`'s ({fmt(pub['preset_cost'])}) and a sweep no "
                   f"worse than its ({_sweep_words(ps)})**: the preset stays. "
                   + "; ".join(f"{r['contender'].title} has a lower J ({fmt(r['cost'])}) and a weaker sweep "
                               f"({_sweep_words(r['sweep'])})" for r in lower) + ".")


def _sweep_words(summary: dict[str, Any] | None) -> str:
    if not summary:
        return "sweep not recorded"
    return f"{summary['bounded']} of {summary['draws']} draws bounded, median RMSE {fmt(summary['median_rmse'])}"


def comparison_sentences(data: dict[str, Any]) -> list[str]:
    """What the figures say, each sentence a measurement: the lowest J; per scenario, who tracks
    best; effort and chattering; the sweep's bounded share."""
    rows, scenarios = data["rows"], data["scenarios"]
    by_key = {r["contender"].key: r for r in rows}
    ranked = sorted(rows, key=lambda r: r["cost"])
    out = [f"**Lowest J: {ranked[0]['contender'].title}** ({fmt(ranked[0]['cost'])}), then "
           + ", ".join(f"{r['contender'].title} ({fmt(r['cost']) if math.isfinite(r['cost']) else 'diverged'})"
                       for r in ranked[1:]) + "."]
    fuzzy = by_key.get("fuzzy")
    for key in ("pid_grid", "pid_search"):
        pid = by_key.get(key)
        if not (fuzzy and pid):
            continue
        better = [s for s in scenarios if fuzzy["figures"][s]["bounded"] and (
            not pid["figures"][s]["bounded"] or fuzzy["figures"][s]["rmse"] < pid["figures"][s]["rmse"])]
        out.append(f"**The fuzzy best tracks better than the {pid['contender'].title}** (lower RMSE) in "
                   f"{count_phrase(len(better), len(scenarios), 'scenario')}"
                   + (f" ({', '.join(get_scenario(s).label for s in better)})" if better and len(better) < len(scenarios)
                      else "") + ".")
    calm = min(rows, key=lambda r: r["figures"]["nominal"]["force_variation"])
    effort = min(rows, key=lambda r: r["figures"]["nominal"]["iacs"])
    out.append(f"**Nominal, the least chattering: {calm['contender'].title}** "
               f"({fmt(calm['figures']['nominal']['force_variation'], 1)} N/s); **the least effort: "
               f"{effort['contender'].title}** (IACS {fmt(effort['figures']['nominal']['iacs'], 1)}).")
    swept = [r for r in rows if r["sweep"]]
    if swept:
        out.append("**Robustness sweep:** " + "; ".join(
            f"{r['contender'].title} bounded in {r['sweep']['bounded']} of {r['sweep']['draws']} draws "
            f"({r['sweep']['bounded'] / r['sweep']['draws']:.1%}, "
            + ("at or above" if sweep_passes(r["sweep"]) else "below")
            + " the publication rule's 95 %)" for r in swept) + ".")
    return out


__all__ = ["Contender", "algorithm_bests", "best_of", "contenders", "compare", "comparison_markdown",
           "comparison_sentences", "preset_contender", "profile_preset", "publication", "publication_sentence",
           "record_sweeps", "run_sweep", "swept", "sweep_no_worse", "sweep_path", "SWEEP_DRAWS"]
