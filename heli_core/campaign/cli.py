"""`helitune campaign`: run (or resume) a campaign, then rebuild its tables and report.

    helitune campaign --runs 25 --iterations 500 --algorithms all [--population 30] [--seed 0]
        [--bound-policy paper] [--robust] [--step-check] [--scenario nominal] [--option name=value ...]
        [--hyperparameter mpso.elimination_period=40 ...] [--out results/NAME] [--workers N]
        [--scheduler tcp://host:8786] [--quick] [--report-only] [--extend] [--alpha 0.05] [--no-racing]

A results folder remembers its campaign (campaign.json): rerunning into it with other
settings is refused; ``--extend`` adds runs or algorithms to it and drops none;
``--report-only`` rebuilds the report from the folder's own settings.

Before any worker starts it prints a time estimate from a short timed probe of the
campaign's own cost (heli_core.campaign.estimate); above 10 minutes it asks before starting
(``--yes`` does not ask; when stdin is not a terminal it says so and goes on). While it runs,
a tqdm bar shows iterations and runs done, the measured throughput and the ETA (a line a
minute, ``--status-seconds``, when the output is not a terminal).

``--quick``: 3 runs x 20 iterations x population 10 of every chosen algorithm, the model
unchanged (T = 20 s, dt = 1 ms); about a minute on two cores. Explicit --runs, --iterations
or --population override it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Callable

from ..cli.inputs import CliInputError, parse_option_pairs
from ..cost import COST_FIELDS, CostField, CostSpec
from ..optimize import REGISTRY
from ..spec import RACE_SAFE
from .config import QUICK, CampaignConfig, parse_algorithms
from .estimate import CONFIRM_ABOVE_SECONDS, PROBE_SECONDS, estimate_campaign
from .runner import load_config, read_checkpoint, stray_runs

DEFAULTS = {"runs": 25, "iterations": 500, "population": 30}


def parse_hyperparameters(pairs: list[str] | None) -> dict[str, dict[str, Any]]:
    """alg.name=value pairs -> {alg: {name: value}}."""
    out: dict[str, dict[str, Any]] = {}
    for name, value in parse_option_pairs(pairs).items():
        if "." not in name:
            raise CliInputError(f"hyperparameter: expected algorithm.name=value, got {name!r}")
        alg, hp = name.split(".", 1)
        out.setdefault(alg.strip().lower(), {})[hp.strip()] = value
    return out


def config_from_args(args: argparse.Namespace) -> CampaignConfig:
    sizes = {k: getattr(args, k) if getattr(args, k) is not None else (QUICK if args.quick else DEFAULTS)[k]
             for k in DEFAULTS}
    return CampaignConfig(**sizes, seed=args.seed, algorithms=parse_algorithms(args.algorithms),
                          bound_policy=args.bound_policy, cost=CostSpec(**{f.name: getattr(args, f.name)
                                                                          for f in COST_FIELDS}),
                          options=parse_option_pairs(args.option),
                          hyperparameters=parse_hyperparameters(args.hyperparameter), quick=args.quick,
                          profile=args.profile, racing=args.racing, controller=args.controller)


def add_cost_arguments(parser: argparse.ArgumentParser, cost_fields: tuple[CostField, ...] = COST_FIELDS) -> None:
    """A flag per cost field (heli_core.cost.COST_FIELDS): --robust, --effort-weight WEIGHT, ..."""
    for info in cost_fields:
        help_text = f"{info.description} (default {info.default})"
        if info.kind == "bool":
            parser.add_argument(info.flag, action="store_true", dest=info.name, help=info.description)
        elif info.kind == "choice":  # checked by CostSpec.check, whose message names the field
            parser.add_argument(info.flag, default=info.default, dest=info.name, metavar="|".join(info.choices),
                                help=help_text)
        else:
            parser.add_argument(info.flag, type=float, default=info.default, dest=info.name,
                                metavar=info.name.split("_")[-1].upper(), help=help_text)


RACING_HELP = ("do not race: simulate every candidate to the end. Racing (on by default) is exact: a candidate "
               "whose cost already exceeds what the algorithm's decision needs stops early with a lower bound, "
               "so best costs, parameters and random draws are bit for bit those without it; only the race-safe "
               f"algorithms race ({', '.join(RACE_SAFE)}; not {', '.join(n for n in REGISTRY if n not in RACE_SAFE)})")


def add_racing_argument(parser: argparse.ArgumentParser) -> None:
    """--no-racing (dest ``racing``, True unless given), for every command that runs optimizations."""
    parser.add_argument("--no-racing", dest="racing", action="store_false", help=RACING_HELP)


def default_out(config: CampaignConfig) -> Path:
    kind = "quick" if config.quick else "campaign"
    return Path("results") / f"{kind}-r{config.runs}-i{config.iterations}-p{config.population}-s{config.seed}"


def stray_note(out: Path, config: CampaignConfig) -> str:
    """A sentence for the report (and stderr) when run files lie outside the folder's plan."""
    stray = stray_runs(out, config)
    if not stray:
        return ""
    note = (f"{len(stray)} finished run file(s) in {out / 'runs'} lie outside this campaign's plan "
            f"(e.g. {stray[0]}) and are not counted here; --extend with more --runs or --algorithms takes them in.")
    print(f"note: {note}", file=sys.stderr, flush=True)
    return note


def confirm_start(config: CampaignConfig, out: Path, todo: list[tuple[str, int]], args: argparse.Namespace,
                  ask: Callable[[str], str] = input, interactive: bool | None = None) -> bool:
    """Print the measured estimate of the runs to do; above CONFIRM_ABOVE_SECONDS ask before
    starting (unless --yes), or, when stdin is not a terminal, say so and go on."""
    if args.scheduler:
        print("no time estimate for a Dask cluster (its workers' speed is not measured here)", flush=True)
        return True
    print("measuring this campaign's cost for a time estimate ...", flush=True)
    resumed = {(alg, run): ckpt["iteration"] for alg, run in todo
               if (ckpt := read_checkpoint(out, alg, run)) is not None}
    estimate = estimate_campaign(config, workers=args.workers, runs=todo, probe_seconds=args.probe_seconds,
                                 iterations_done=resumed)
    print(f"estimate: {estimate.describe()}", flush=True)
    if estimate.seconds <= CONFIRM_ABOVE_SECONDS or args.yes:
        return True
    interactive = sys.stdin.isatty() if interactive is None else interactive
    if not interactive:
        print(f"longer than {CONFIRM_ABOVE_SECONDS / 60:.0f} min; not a terminal, so starting without a "
              "confirmation (--yes skips this note; Ctrl-C stops, rerunning resumes)", flush=True)
        return True
    try:
        answer = ask(f"longer than {CONFIRM_ABOVE_SECONDS / 60:.0f} min: start it? [y/N] ")
    except EOFError:
        answer = ""
    return answer.strip().lower() in ("y", "yes")


def cmd_campaign(args: argparse.Namespace) -> int:
    from ..task_pools import make_task_pool
    from .progress import ProgressBar
    from .report import ReportOptions, build_report
    from .runner import folder_config, pending_runs, prepare_folder, run_campaign

    if args.workers is not None and args.workers < 1:
        raise CliInputError(f"workers: must be at least 1, got {args.workers}")
    if args.checkpoint_seconds <= 0:
        raise CliInputError(f"checkpoint-seconds: must be positive, got {args.checkpoint_seconds}")
    options = ReportOptions(alpha=args.alpha, claim_test=args.claim_test)
    if args.report_only:  # the folder's own campaign.json decides; the size flags are ignored, nothing shrinks
        out = Path(args.out) if args.out else default_out(config_from_args(args))
        build_report(out, outcome_note=stray_note(out, load_config(out)), options=options)
        print(f"report: {out / 'report.md'} and {out / 'report.html'}", flush=True)
        return 0
    if args.probe_seconds < 0:
        raise CliInputError(f"probe-seconds: must be at least 0, got {args.probe_seconds}")
    config = config_from_args(args)
    out = Path(args.out) if args.out else default_out(config)
    code = 0
    # a folder holding another campaign is refused before anything runs; --extend grows it
    config = folder_config(config, out, extend=args.extend)
    where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{args.workers or 'all'} local workers"
    print(f"campaign {out}: {len(config.algorithms)} algorithms x {config.runs} runs, "
          f"{config.iterations} iterations x population {config.population}, on {where}", flush=True)
    _, todo = pending_runs(config, out)
    if todo and not confirm_start(config, out, todo, args):
        print("campaign not started (nothing written)", flush=True)
        return 1
    config = prepare_folder(config, out, extend=args.extend)
    bar = ProgressBar(status_seconds=args.status_seconds)
    try:
        with make_task_pool(args.scheduler, args.workers) as executor:
            outcome = run_campaign(config, out, executor, checkpoint_seconds=args.checkpoint_seconds,
                                   log=bar.write, on_progress=bar)
    finally:
        bar.close()
    print(f"{len(outcome.completed)} runs completed, {len(outcome.skipped)} kept, {len(outcome.failed)} failed "
          f"in {outcome.wall_seconds:.0f} s", flush=True)
    note = stray_note(out, config)
    if outcome.failed or outcome.interrupted:
        note = (f"Incomplete: {len(outcome.failed)} runs failed"
                f"{' and the campaign was interrupted' if outcome.interrupted else ''}. {note}").strip()
        code = 1
    build_report(out, outcome_note=note, options=options)
    print(f"report: {out / 'report.md'} and {out / 'report.html'}", flush=True)
    return code


def add_campaign_command(subparsers: argparse._SubParsersAction) -> None:
    """Register `campaign` (func=cmd_campaign)."""
    p = subparsers.add_parser("campaign", help="N runs of each algorithm, statistics, tables, report",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, help=f"runs per algorithm (default {DEFAULTS['runs']}, quick {QUICK['runs']})")
    p.add_argument("--iterations", type=int,
                   help=f"iterations per run (default {DEFAULTS['iterations']}, quick {QUICK['iterations']})")
    p.add_argument("--population", type=int,
                   help=f"population size (default {DEFAULTS['population']}, quick {QUICK['population']})")
    p.add_argument("--algorithms", default="all", help="'all' or a comma-separated list, e.g. mpso,pso")
    p.add_argument("--seed", type=int, default=0, help="campaign seed; each (algorithm, run) derives its own")
    p.add_argument("--bound-policy", default="paper", help="paper (Table 4 for MPSO/ACO/ICA, [0, 200] for the "
                                                            "others), table4 or wide (the same for all)")
    add_cost_arguments(p)
    add_racing_argument(p)
    p.add_argument("--profile", default="paper", help="model profile: paper (as printed) or rig (Quanser rig); "
                                                      "--option values override it")
    p.add_argument("--option", action="append", metavar="NAME=VALUE", help="model option, e.g. t_final=2")
    p.add_argument("--controller", default="fuzzy", choices=("fuzzy", "pid"),
                   help="what the runs tune: the adaptive fuzzy controller (default) or the PID's 9 gains, on "
                        "the same cost, each gain in [0, the pole-placement grids' largest] (a fair PID)")
    p.add_argument("--hyperparameter", action="append", metavar="ALG.NAME=VALUE",
                   help="algorithm hyperparameter, e.g. mpso.elimination_period=40")
    p.add_argument("--out", help="results folder (default results/<kind>-r<runs>-i<iterations>-p<population>-s<seed>)")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", help="run on a Dask cluster, e.g. tcp://host:8786")
    p.add_argument("--quick", action="store_true",
                   help=f"{QUICK['runs']} runs x {QUICK['iterations']} iterations x population {QUICK['population']}")
    p.add_argument("--checkpoint-seconds", type=float, default=30.0, help="solver checkpoint period (default 30)")
    p.add_argument("--report-only", action="store_true",
                   help="rebuild the tables and report from the folder's own campaign.json (size flags ignored)")
    p.add_argument("--extend", action="store_true",
                   help="grow the campaign in --out: add runs (--runs above its count) or algorithms, drop none")
    p.add_argument("--yes", action="store_true",
                   help=f"start without asking even when the estimate exceeds {CONFIRM_ABOVE_SECONDS / 60:.0f} min")
    p.add_argument("--probe-seconds", type=float, default=PROBE_SECONDS,
                   help=f"length of the timed probe behind the estimate (default {PROBE_SECONDS:g}; 0: one batch)")
    p.add_argument("--status-seconds", type=float, default=60.0,
                   help="when the output is not a terminal: a progress line this often (default 60)")
    p.add_argument("--alpha", type=float, default=0.05,
                   help="significance level of the report's claims (default 0.05)")
    p.add_argument("--claim-test", default="mann_whitney", choices=("mann_whitney", "wilcoxon"),
                   help="test of the report's two-algorithm claims: mann_whitney (independent runs, default) "
                        "or wilcoxon (paired by run index, as the paper's Table 6)")
    p.set_defaults(func=cmd_campaign)
