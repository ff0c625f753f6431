"""`helitune simulate`, `helitune robustness` and `helitune campaign`: heli_core's commands.

``add_core_commands`` registers them on an argparse subparsers object; backend/cli.py adds
``serve`` and is the console entry point. Bad input exits with code 2 and a message that
names the field.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..decision import DEFAULT_PRESET, PRESETS, vector_from_dict
from ..options import DEFAULT_PROFILE, PROFILES, options_for_profile
from ..pid import pid_preset_for
from ..scenarios import SCENARIOS
from ..pid import PID_PRESETS
from ..simulate import ActuatorReport, simulate
from .inputs import CliInputError, load_json, parse_option_pairs

EXIT_BAD_INPUT = 2


def load_params_file(path: str) -> Any:
    """A JSON object {name: value} with exactly the 25 parameters (or {"params": {...}})."""
    data = load_json(path, "params")
    if isinstance(data, dict) and "params" in data and isinstance(data["params"], dict):
        data = data["params"]
    if not isinstance(data, dict):
        raise CliInputError("params: the file must hold a JSON object {name: value}")
    for name, value in data.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise CliInputError(f"{name}: must be finite, got {value}")
    return vector_from_dict(data)


def all_preset_names() -> list[str]:
    """Every preset `--preset` takes: the fuzzy ones, then the PID ones."""
    return list(PRESETS) + list(PID_PRESETS)


def describe_actuators(report: ActuatorReport) -> str:
    """One line: what the run asked of the rotors, and how often they were at a limit."""
    line = (f"rotors: peak demand front {report.peak_demand_front:.1f} N, back {report.peak_demand_back:.1f} N; "
            f"saturated {100 * report.saturated_front:.1f} % / {100 * report.saturated_back:.1f} %")
    if report.limits is not None:
        line += f"; limits {report.limits[0]:g} .. {report.limits[1]:g} N"
    return line


def preset_profile(name: str) -> str:
    """The model profile a preset was tuned for (its data file says)."""
    return (PID_PRESETS.get(name) or PRESETS.get(name) or {}).get("profile", DEFAULT_PROFILE)


def version_text() -> str:
    """'helitune 0.1.0' from the installed distribution (or 'unknown' in a bare checkout)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"helitune {version('helitune')}"
    except PackageNotFoundError:
        return "helitune (version unknown: not installed)"


def check_output_target(path: str, field: str = "html", example: str = "figure.html") -> Path:
    """An output file's (--html, --json) folder must exist, and the path must not be a folder:
    checked before simulating; the message names the flag."""
    target = Path(path)
    if target.is_dir():
        raise CliInputError(f"{field}: {path} is a folder; give a file name such as {target / example}")
    if not target.parent.is_dir():
        raise CliInputError(f"{field}: the folder {target.parent} does not exist (create it, or choose another path)")
    return target


def cmd_simulate(args: argparse.Namespace) -> int:
    if args.html:
        check_output_target(args.html)
    params, controller = resolve_source(args)
    options = options_for_profile(args.profile, parse_option_pairs(args.option))
    if args.compare_pid and controller == "pid":
        print(f"note: --compare-pid ignored: {args.preset} is itself a PID preset", file=sys.stderr)
    elif args.compare_pid and not args.html:
        print("note: --compare-pid ignored: it overlays the PID baseline in the --html figure", file=sys.stderr)
    result = simulate(params, scenario=args.scenario, options=options, controller=controller)
    # a diverged run's RMSE slot holds the optimizers' penalty: say so rather than print it as an RMSE
    rmse = (f"RMSE=diverged (cost penalty {result.rmse:.4f})" if result.diverged else f"RMSE={result.rmse:.6f}")
    status = "DIVERGED" if result.diverged else "ok"
    print(f"scenario={result.scenario} controller={controller} profile={args.profile} {rmse} "
          f"IACS={result.iacs:.3f} t_end={result.t_end:.3f} {status}")
    print(describe_actuators(result.actuators))
    if args.html:
        from ..plots import response_figure

        runs, names = [result], [args.params or args.preset]
        if args.compare_pid and controller != "pid":
            runs.append(simulate(pid_preset_for(args.profile), scenario=args.scenario, options=options,
                                 controller="pid"))
            names.append("PID baseline")
        response_figure(runs, names, title=f"{names[0]}, scenario {result.scenario}").write_html(
            args.html, include_plotlyjs=True)
        print(f"figure written to {args.html}")
    return 0


def resolve_source(args: argparse.Namespace) -> tuple[Any, str]:
    """(params, controller) of --preset / --params; --profile defaults to the preset's own."""
    if args.params:
        params: Any = load_params_file(args.params)
        controller = "fuzzy"
    else:
        if args.preset not in all_preset_names():
            raise CliInputError(f"preset: unknown preset {args.preset!r}; valid: {', '.join(all_preset_names())}")
        params, controller = args.preset, "pid" if args.preset in PID_PRESETS else "fuzzy"
    if args.profile is None:  # a preset runs on the profile it was tuned for unless told otherwise
        args.profile = DEFAULT_PROFILE if args.params else preset_profile(args.preset)
    return params, controller


def progress_bar(done: int, total: int, width: int = 30) -> None:
    """A bar on stderr, redrawn in place."""
    filled = round(width * done / total)
    print(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total}", end="\n" if done == total else "",
          file=sys.stderr, flush=True)


def cmd_robustness(args: argparse.Namespace) -> int:
    from ..robustness import robustness_sweep

    if args.json:
        check_output_target(args.json, "json", "sweep.json")
    params, controller = resolve_source(args)
    options = options_for_profile(args.profile, parse_option_pairs(args.option))
    sweep = robustness_sweep(params, options, draws=args.draws, seed=args.seed, scenario=args.scenario,
                             controller=controller, progress=None if args.quiet else progress_bar)
    bounded = [d for d in sweep.draws if d.bounded]
    print(f"{args.params or args.preset} on {args.profile}, scenario {args.scenario}, {len(sweep.draws)} draws "
          f"(seed {args.seed}): bounded {len(bounded)}/{len(sweep.draws)} ({100 * sweep.bounded_fraction:.1f} %)")
    if bounded:
        q = sweep.quantiles
        variation = np.median([d.force_variation for d in bounded])
        print(f"RMSE of the bounded draws: p10 {q['p10']:.4f}, median {q['p50']:.4f}, p90 {q['p90']:.4f}; "
              f"median force variation {variation:.1f} N/s; most saturated "
              f"{100 * max(d.saturated for d in bounded):.1f} % of the samples")
    for d in [d for d in sweep.draws if not d.bounded][:5]:
        print(f"diverged: draw {d.index} (mass x{d.mass_scale:.3f}, K_f x{d.rotor_gain_front:.3f} / "
              f"x{d.rotor_gain_back:.3f}, reverse {d.reverse_thrust_factor:.2f}, lag "
              f"{1e3 * d.motor_time_constant:.0f} ms, encoders {'on' if d.encoders else 'off'})")
    if args.json:
        import json

        Path(args.json).write_text(json.dumps(sweep.to_dict(), indent=1, allow_nan=False) + "\n")
        print(f"draws written to {args.json}")
    return 0


def add_core_commands(subparsers: argparse._SubParsersAction, job_exporter: Any = None) -> None:
    """Register `simulate`, `robustness`, `export` and `campaign` (each sets func=callable(args) -> int);
    ``job_exporter``: what `export --job N` calls (the service's database, backend/cli.py)."""
    sim = subparsers.add_parser("simulate", help="simulate one controller and print RMSE and IACS",
                                description="Simulate one controller on one scenario (T = 20 s, RK4 at dt = 1 ms "
                                            "unless --option says otherwise) and print RMSE and IACS.")
    source = sim.add_mutually_exclusive_group()
    source.add_argument("--preset", default=DEFAULT_PRESET,
                        help=f"one of {all_preset_names()} (default {DEFAULT_PRESET})")
    source.add_argument("--params", help="JSON file {name: value} with the 25 parameters")
    sim.add_argument("--scenario", default="nominal",
                     help="the test case (default nominal): " + "; ".join(  # argparse formats help with %
                         f"{name}: {scenario.description.rstrip('.')}".replace("%", "%%")
                         for name, scenario in SCENARIOS.items()))
    sim.add_argument("--profile", default=None,
                     help=f"model profile, one of {list(PROFILES)} (default: the preset's own, {DEFAULT_PROFILE} for "
                          "--params); --option overrides it")
    sim.add_argument("--option", action="append", metavar="NAME=VALUE",
                     help="model option (repeatable), e.g. --option dt=0.001; see docs/MODEL.md")
    sim.add_argument("--html", help="write a Plotly figure (outputs, errors, controls) to this file; its folder "
                                    "must exist")
    sim.add_argument("--compare-pid", action="store_true",
                     help="overlay the PID preset of the profile in --html (ignored, with a note, for a PID "
                          "preset or without --html)")
    sim.set_defaults(func=cmd_simulate)
    rob = subparsers.add_parser("robustness", help="one controller on many draws of the rig's uncertain parts",
                                description="Draw the body's mass (x0.9..1.1), each propeller's K_f (x0.9..1.1), "
                                            "the reverse-thrust factor (0.5..1), the motor lag (0..50 ms) and the "
                                            "encoders (on in half the draws, sampled controllers only); simulate "
                                            "the controller on each; print how many stay bounded and the RMSE "
                                            "quantiles (heli_core.robustness).")
    rob_source = rob.add_mutually_exclusive_group()
    rob_source.add_argument("--preset", default=DEFAULT_PRESET, help=f"one of {all_preset_names()}")
    rob_source.add_argument("--params", help="JSON file {name: value} with the 25 parameters")
    rob.add_argument("--profile", default=None, help="model profile (default: the preset's own)")
    rob.add_argument("--scenario", default="nominal", help="the scenario each draw varies (default nominal)")
    rob.add_argument("--draws", type=int, default=200, help="number of draws (default 200)")
    rob.add_argument("--seed", type=int, default=0, help="the draws' seed (default 0)")
    rob.add_argument("--option", action="append", metavar="NAME=VALUE", help="model option (repeatable)")
    rob.add_argument("--json", help="write every draw and the summary to this JSON file; its folder must exist")
    rob.add_argument("--quiet", action="store_true", help="no progress bar")
    rob.set_defaults(func=cmd_robustness)
    from .export import add_export_command

    export = add_export_command(subparsers, job_exporter)
    if job_exporter is not None:
        export.add_argument("--database", help="with --job: the service's SQLite file (HELITUNE_DATABASE, default "
                                               "data/helitune.sqlite3)")
    try:
        from ..campaign.cli import add_campaign_command
    except ImportError:  # campaign package not installed in this checkout
        return
    add_campaign_command(subparsers)


def add_version_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--version", action="version", version=version_text())


def run_guarded(func, args: argparse.Namespace) -> int:
    """Turn input errors into 'error: ...' and exit code 2 instead of a traceback."""
    try:
        return int(func(args) or 0)
    except ValueError as exc:  # every input error (parameters, options, scenarios, hyperparameters, ...)
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="helitune", description=__doc__.splitlines()[0])
    add_version_flag(parser)
    sub = parser.add_subparsers(dest="command", required=True)
    add_core_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return run_guarded(args.func, args)
