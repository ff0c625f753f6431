"""Run a campaign: every (algorithm, run) a task on an executor, each result a JSON file.

Folder layout (``out``):

    campaign.json              the configuration (CampaignConfig.to_dict())
    runs/<alg>-<run>.json      one finished run: seed, history, final parameters
    checkpoints/<alg>-<run>.pkl   the latest solver state of an unfinished run

Rerunning the same command skips the runs whose file exists and resumes an interrupted run
from its checkpoint (written every ``checkpoint_seconds`` by the worker, through the
executor's events, so it works on a cluster without a shared file system). The submitter
writes every file; workers only compute.
"""

from __future__ import annotations

import json
import os
import pickle
import socket
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..decision import dict_from_vector
from ..pid import PID_PARAM_NAMES
from ..task_pools import CANCEL, TaskPool
from ..optimize import create_solver
from ..problem import HelicopterProblem
from .config import CampaignConfig, CampaignConfigError

RUN_FORMAT = 1


# --------------------------------------------------------------------------- files


def run_name(algorithm: str, run: int) -> str:
    return f"{algorithm}-{run}"


def write_json_atomic(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False))
    os.replace(tmp, path)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def load_run(path: Path) -> dict[str, Any] | None:
    """A finished run's record, or None if the file is missing, partial or of another format."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("format") != RUN_FORMAT or data.get("status") != "completed":
        return None
    return data


def load_runs(out: Path, config: CampaignConfig) -> dict[tuple[str, int], dict[str, Any]]:
    """The finished runs among those `config` plans."""
    runs = {}
    for alg, run in config.planned():
        record = load_run(out / "runs" / f"{run_name(alg, run)}.json")
        if record is not None:
            runs[(alg, run)] = record
    return runs


def load_config(out: Path) -> CampaignConfig:
    path = out / "campaign.json"
    try:
        return CampaignConfig.from_dict(json.loads(path.read_text()))
    except OSError:
        raise CampaignConfigError("out", f"{out} holds no campaign.json") from None
    except ValueError as exc:
        raise CampaignConfigError("out", f"{path} is not a valid campaign configuration: {exc}") from None


# --------------------------------------------------------------------------- the task (worker side)


def run_task(payload: dict[str, Any], report: Callable[[dict], None], control: Callable[[], str | None]) -> dict:
    """One optimization run; reports {"kind": "iteration"} and {"kind": "checkpoint"} events."""
    problem = HelicopterProblem.from_dict(payload["problem"])
    algorithm = payload["algorithm"]
    solver = create_solver(algorithm, problem, problem.bounds_for(algorithm), seed=payload["seed"],
                           popsize=payload["population"], maxiter=payload["iterations"],
                           hyperparameters=payload["hyperparameters"], racing=payload.get("racing", True))
    _warm_up(problem, solver.bounds if hasattr(solver, "bounds") else problem.bounds_for(algorithm))
    if payload.get("checkpoint"):
        solver.load_state_dict(pickle.loads(payload["checkpoint"]))
    started = time.perf_counter()
    last_checkpoint = time.monotonic()
    every = float(payload.get("checkpoint_seconds", 30.0))
    while not solver.finished:
        if control() == CANCEL:
            report(_checkpoint(solver))
            return {"status": "cancelled", "iteration": solver.iteration}
        it = next(solver)
        report({"kind": "iteration", "iteration": it.iteration, "best_cost": it.best_cost})
        if not solver.finished and time.monotonic() - last_checkpoint >= every:
            report(_checkpoint(solver))
            last_checkpoint = time.monotonic()
    result = solver.result()
    return {
        "status": "completed",
        "best_cost": float(result.fun),
        "best_x": [float(v) for v in result.x],
        "nfev": int(result.nfev),
        "nit": int(result.nit),
        "nraced": int(solver.nraced),  # evaluations that came back as lower bounds (exact racing)
        "elapsed": float(solver.elapsed),
        "task_seconds": time.perf_counter() - started,
        "resumed_from": int(payload.get("checkpoint_iteration") or 0),
        "message": result.message,
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "history": {
            "iteration": [r.iteration for r in result.history],
            "best_cost": [float(r.best_cost) for r in result.history],
            "mean_cost": [float(r.mean_cost) for r in result.history],
            "nfev": [int(r.nfev) for r in result.history],
            "elapsed": [float(r.elapsed) for r in result.history],
            "raced": [int(r.raced) for r in result.history],
            "mean_is_bound": [bool(r.mean_is_bound) for r in result.history],  # mean_cost a lower bound
        },
    }


_warm = False


def _warm_up(problem: HelicopterProblem, bounds: Any) -> None:
    """Compile (or load) the numba kernels once per process, outside the timed iterations."""
    global _warm
    if not _warm:
        problem(np.mean(np.asarray(bounds, dtype=float), axis=1)[None, :])
        _warm = True


def _checkpoint(solver: Any) -> dict[str, Any]:
    return {"kind": "checkpoint", "iteration": solver.iteration,
            "state": pickle.dumps(solver.state_dict(), protocol=pickle.HIGHEST_PROTOCOL)}


# --------------------------------------------------------------------------- the submitter


@dataclass
class CampaignOutcome:
    out: Path
    skipped: list[str] = field(default_factory=list)
    completed: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    interrupted: bool = False
    wall_seconds: float = 0.0


def _plan_text(config: CampaignConfig) -> str:
    return f"{config.runs} run(s) x {len(config.algorithms)} algorithm(s) ({','.join(config.algorithms)})"


def folder_config(config: CampaignConfig, out: Path, *, extend: bool = False) -> CampaignConfig:
    """The configuration to run in `out`, checked against the campaign the folder holds; writes nothing.

    A folder remembers its campaign: other model, cost or optimizer settings are refused; other
    runs or algorithms too, unless `extend`, which grows the folder's campaign (more runs, more
    algorithms) and never drops one.
    """
    if not (out / "campaign.json").exists():
        return config
    previous = load_config(out)
    config.check_resumable(previous)
    if extend:
        return config.extended(previous)
    differ = config.plan_differences(previous)
    if differ:
        raise CampaignConfigError(
            differ[0], f"{out} holds a campaign of {_plan_text(previous)}, not {_plan_text(config)}; "
                       "rerun with the folder's settings to resume it (--report-only rebuilds its report), "
                       "add --extend to add runs or algorithms to it (none is dropped), or choose another --out")
    # the same campaign (`quick` aside): keep the file as written, racing as asked now (it changes the
    # work, not the runs)
    return replace(previous, racing=config.racing)


def prepare_folder(config: CampaignConfig, out: Path, *, extend: bool = False) -> CampaignConfig:
    """folder_config(), then write campaign.json if it is new or grew; return the configuration to run.
    Nothing is written when the folder is refused."""
    config = folder_config(config, out, extend=extend)
    path = out / "campaign.json"
    if not path.exists() or load_config(out) != config:
        write_json_atomic(path, config.to_dict())
    return config


def stray_runs(out: Path, config: CampaignConfig) -> list[str]:
    """Finished run files in the folder that `config` does not plan (left by an older version
    that let a rerun shrink campaign.json): the report cannot count them, so say so."""
    planned = {run_name(alg, run) for alg, run in config.planned()}
    return sorted(p.stem for p in (out / "runs").glob("*.json")
                  if p.stem not in planned and load_run(p) is not None)


def _payload(config: CampaignConfig, out: Path, alg: str, run: int, checkpoint_seconds: float) -> dict[str, Any]:
    payload = {"algorithm": alg, "run": run, "seed": config.run_seed(alg, run), "population": config.population,
               "iterations": config.iterations, "problem": config.problem().to_dict(),
               "hyperparameters": config.hyperparameters.get(alg, {}), "checkpoint_seconds": checkpoint_seconds,
               "racing": config.racing}
    data = read_checkpoint(out, alg, run)
    if data is not None:
        payload["checkpoint"], payload["checkpoint_iteration"] = data["state"], data["iteration"]
    return payload


def read_checkpoint(out: Path, alg: str, run: int) -> dict[str, Any] | None:
    """{"iteration", "state"} of an unfinished run's last checkpoint, or None (none, or partial:
    the run starts afresh)."""
    ckpt = out / "checkpoints" / f"{run_name(alg, run)}.pkl"
    if not ckpt.exists():
        return None
    try:
        data = pickle.loads(ckpt.read_bytes())
        return {"iteration": int(data["iteration"]), "state": data["state"]}
    except Exception:
        return None


def pending_runs(config: CampaignConfig, out: Path) -> tuple[list[str], list[tuple[str, int]]]:
    """(names of the finished runs kept, the planned (algorithm, run) still to do)."""
    kept, todo = [], []
    for alg, run in config.planned():
        name = run_name(alg, run)
        if load_run(out / "runs" / f"{name}.json") is not None:
            kept.append(name)
        else:
            todo.append((alg, run))
    return kept, todo


@dataclass(frozen=True)
class CampaignProgress:
    """Where a running campaign stands; throughput and ETA come from the iterations done since
    it started (not those resumed from checkpoints), so they are measured, never guessed."""

    runs_done: int  # kept and completed
    runs_total: int
    iterations_done: int  # of the runs to do, checkpointed ones included
    iterations_total: int
    iterations_at_start: int  # resumed from checkpoints
    elapsed: float  # seconds since the runs were submitted

    @property
    def throughput(self) -> float | None:
        """Iterations per second measured since the start, None before the first one."""
        measured = self.iterations_done - self.iterations_at_start
        return measured / self.elapsed if measured > 0 and self.elapsed > 0 else None

    @property
    def eta_seconds(self) -> float | None:
        rate = self.throughput
        return (self.iterations_total - self.iterations_done) / rate if rate else None

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "throughput": self.throughput, "eta_seconds": self.eta_seconds}

    def describe(self) -> str:
        """One status line, for logs that are not a terminal."""
        rate, eta = self.throughput, self.eta_seconds
        measured = (f"{rate:.2f} iterations/s measured, about {eta:.0f} s left at that rate" if rate
                    else "no iteration finished yet, no throughput measured")
        return (f"... {self.runs_done}/{self.runs_total} runs, {self.iterations_done}/{self.iterations_total} "
                f"iterations after {self.elapsed:.0f} s; {measured}")


def run_campaign(config: CampaignConfig, out: Path | str, executor: TaskPool, *,
                 checkpoint_seconds: float = 30.0, log: Callable[[str], None] | None = None,
                 status_seconds: float = 60.0,
                 on_progress: Callable[[CampaignProgress], None] | None = None) -> CampaignOutcome:
    """Run every planned (algorithm, run) not yet in `out`; return what happened.

    Progress goes to `on_progress` (about ten times a second while it changes, and once at the
    end) when given, else a status line to `log` every `status_seconds`.
    """
    log = log or (lambda line: print(line, flush=True))
    out = Path(out)
    config = prepare_folder(config, out)
    outcome = CampaignOutcome(out)
    outcome.skipped, todo = pending_runs(config, out)
    if outcome.skipped:
        log(f"{len(outcome.skipped)} finished runs kept, {len(todo)} to run")
    iterations_done = [0]

    def on_event_for(alg: str, run: int) -> Callable[[dict], None]:
        ckpt = out / "checkpoints" / f"{run_name(alg, run)}.pkl"

        def on_event(event: dict) -> None:
            if event.get("kind") == "iteration":
                iterations_done[0] += 1
            elif event.get("kind") == "checkpoint":
                write_bytes_atomic(ckpt, pickle.dumps({"iteration": event["iteration"], "state": event["state"]}))
        return on_event

    pending = {}
    for alg, run in todo:
        payload = _payload(config, out, alg, run, checkpoint_seconds)
        iterations_done[0] += int(payload.get("checkpoint_iteration") or 0)
        pending[(alg, run)] = (executor.submit(run_task, payload, on_event_for(alg, run)), payload)
    started = time.monotonic()
    at_start = iterations_done[0]

    def progress() -> CampaignProgress:
        return CampaignProgress(len(outcome.completed) + len(outcome.skipped), len(config.planned()),
                                iterations_done[0], len(todo) * config.iterations, at_start,
                                time.monotonic() - started)

    last_status, last_seen = time.monotonic(), None
    try:
        while pending:
            finished = [key for key, (handle, _) in pending.items() if handle.done()]
            for key in finished:
                handle, payload = pending.pop(key)
                name = run_name(*key)
                try:
                    result = handle.result()
                except Exception as exc:
                    outcome.failed[name] = f"{type(exc).__name__}: {exc}"
                    log(f"{name}: FAILED {outcome.failed[name]}")
                    continue
                if result.get("status") != "completed":
                    outcome.failed[name] = f"stopped: {result.get('status')}"
                    continue
                _save_run(out, config, key, payload, result)
                outcome.completed.append(name)
                done = len(outcome.completed) + len(outcome.skipped)
                cost = ("diverged" if result["best_cost"] >= config.diverged_cost
                        else f"best cost {result['best_cost']:.5f}")
                log(f"[{done}/{len(config.planned())}] {name}: {cost} "
                    f"({result['elapsed']:.1f} s, {result['nfev']} evaluations)")
            now = progress()
            if on_progress is not None:
                seen = (now.runs_done, now.iterations_done, len(outcome.failed))
                if seen != last_seen:
                    on_progress(now)
                    last_seen = seen
            elif pending and time.monotonic() - last_status >= status_seconds:
                last_status = time.monotonic()
                log(now.describe())
            if not finished:
                time.sleep(0.1)
    except KeyboardInterrupt:
        outcome.interrupted = True
        log("interrupted: unfinished runs keep their last checkpoint; rerun the command to resume")
        for handle, _ in pending.values():
            handle.cancel()
    if on_progress is not None:
        on_progress(progress())
    outcome.wall_seconds = time.monotonic() - started
    return outcome


def params_of(config: CampaignConfig, x: Any) -> dict[str, float]:
    """A run's best as named parameters: the fuzzy controller's 25, or the PID's 9 gains."""
    if config.controller == "pid":
        return dict(zip(PID_PARAM_NAMES, (float(v) for v in x), strict=True))
    return dict_from_vector(x)


def _save_run(out: Path, config: CampaignConfig, key: tuple[str, int], payload: dict, result: dict) -> None:
    alg, run = key
    record = {
        "format": RUN_FORMAT, "algorithm": alg, "run": run, "seed": payload["seed"],
        "population": config.population, "iterations": config.iterations,
        "hyperparameters": payload["hyperparameters"], "problem": payload["problem"],
        "params": params_of(config, result["best_x"]),
        **{k: v for k, v in result.items()},
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "python": sys.version.split()[0],
    }
    write_json_atomic(out / "runs" / f"{run_name(alg, run)}.json", record)
    (out / "checkpoints" / f"{run_name(alg, run)}.pkl").unlink(missing_ok=True)
