"""`helitune export`: a tuned controller as C sources to fly (heli_core.export, docs/EXPORT.md).
--preset and --params here; backend/cli.py adds --job (a finished job of the service's database)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Callable

from ..decision import PRESETS
from ..export import ControllerExport, export_for_params, export_for_preset
from ..export.bundle import REPLAY_SECONDS, flight_warnings
from ..options import DEFAULT_PROFILE, PROFILES, options_for_profile
from ..pid import PID_PRESETS
from .inputs import CliInputError, load_json, parse_option_pairs

# --job's reader, set by backend/cli.py: (job id, args) -> the export
JobExporter = Callable[[int, argparse.Namespace], ControllerExport]


def _params_file(path: str) -> Any:
    data = load_json(path, "params")
    if isinstance(data, dict) and isinstance(data.get("params"), dict):
        data = data["params"]
    if not isinstance(data, dict):
        raise CliInputError("params: the file must hold a JSON object {name: value}")
    return data


def check_out_dir(path: str) -> Path:
    """--out: a folder that does not exist yet or is empty (an export never mixes with other files)."""
    out = Path(path)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CliInputError(f"out: {path} exists and is not an empty folder")
    if not out.parent.exists():
        raise CliInputError(f"out: the folder {out.parent} does not exist")
    return out


def cmd_export(args: argparse.Namespace, job_exporter: JobExporter | None = None) -> int:
    out = check_out_dir(args.out)
    if args.job is not None:
        if job_exporter is None:
            raise CliInputError("job: --job needs the service's database (run it as `helitune export`)")
        export = job_exporter(args.job, args)
    elif args.params:
        if args.profile is not None and args.profile not in PROFILES:
            raise CliInputError(f"profile: unknown profile {args.profile!r}; valid: {sorted(PROFILES)}")
        options = options_for_profile(args.profile or DEFAULT_PROFILE, parse_option_pairs(args.option))
        source = {"name": Path(args.params).stem, "params_file": str(args.params),
                  "profile": args.profile or DEFAULT_PROFILE}
        export = export_for_params(_params_file(args.params), args.controller, options, source,
                                   replay_seconds=args.replay_seconds)
    else:
        if args.option:
            raise CliInputError("option: a preset is exported under the profile it was tuned on; --option needs "
                                "--params")
        export = export_for_preset(args.preset, args.profile, replay_seconds=args.replay_seconds)
    export.write(out)
    rows = export.figures["exported"]
    bounded = sum(not r["diverged"] for r in rows.values())
    print(f"{export.folder}: {len(export.files)} files written to {out} "
          f"({export.config.controller}, {1.0 / export.config.sample_time:g} Hz; bounded in {bounded} of "
          f"{len(rows)} scenarios as exported)")
    if "tuned" in export.figures:
        print("note: tuned as a continuous-time controller; exported sampled at "
              f"{1.0 / export.config.sample_time:g} Hz (params.h lists both sets of figures)")
    for note in flight_warnings(export.config, export.figures):
        print(f"warning: {note}")
    print(f"build and check: make -C {out} && make -C {out} check")
    return 0


def add_export_command(subparsers: argparse._SubParsersAction,
                       job_exporter: JobExporter | None = None) -> argparse.ArgumentParser:
    exp = subparsers.add_parser("export", help="write a tuned controller as C sources to fly (docs/EXPORT.md)",
                                description="Write the controller as C99 (bit for bit the kernel's sampled "
                                            "controller), its constants, a Makefile, a recorded run that "
                                            "`make check` replays, and a Simulink S-function template.")
    source = exp.add_mutually_exclusive_group(required=True)
    source.add_argument("--preset", help=f"one of {list(PRESETS) + list(PID_PRESETS)}")
    source.add_argument("--params", help="JSON file {name: value}: the 25 fuzzy parameters (or the 9 PID gains "
                                         "with --controller pid)")
    source.add_argument("--job", type=int, help="a finished job of the service's database (its best parameters)")
    exp.add_argument("--controller", choices=("fuzzy", "pid"), default="fuzzy", help="with --params (default fuzzy)")
    exp.add_argument("--profile", default=None,
                     help=f"model profile, one of {list(PROFILES)} (a preset: its own, and no other; --params: "
                          f"default {DEFAULT_PROFILE})")
    exp.add_argument("--option", action="append", metavar="NAME=VALUE", help="model option, with --params")
    exp.add_argument("--replay-seconds", type=float, default=REPLAY_SECONDS,
                     help=f"seconds of the nominal run recorded into replay.csv (default {REPLAY_SECONDS:g})")
    exp.add_argument("--out", required=True, help="the folder to write (new, or empty)")
    exp.set_defaults(func=lambda args: cmd_export(args, job_exporter))
    return exp
