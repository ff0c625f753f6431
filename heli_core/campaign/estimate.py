"""How long a campaign will take, from measured throughput: a short timed probe of the
campaign's own problem on this machine, now (its load included), before any worker starts.

    estimate = estimate_campaign(config, workers=2)      # a few seconds
    print(estimate.describe())     # "about 11 h 40 min (an estimate: ...)"

The model, stated in ``describe()`` and docs/BENCHMARKS.md ("Campaign estimate"):

- evaluations per run: each algorithm's solver is stepped through the run on a free objective
  (a sum of squares: milliseconds) to count its evaluations, periodic ones such as MPSO's
  re-seeding included (runs beyond COUNT_ITERATIONS iterations are extrapolated); the same
  timing gives the optimizer's own work. Exact for every algorithm but ICA, whose count
  depends on the landscape (empires collapse), within a few per cent;
- seconds per evaluation: batches of the population's size evaluated by the campaign's
  problem (scenario, robust, step check, model options: the real cost) for at least
  ``probe_seconds``, numba over every core of this process. The probe's candidates are a
  preset jittered inside the search bounds, so they run their whole simulated time: an
  upper bound for early iterations, where diverging candidates end early;
- racing (issue 26): a race-safe algorithm's simulations cost ``race_factor`` of an exact one's,
  measured in the same probe: candidates spread as a search's are (RACE_PROBE_SPREAD), timed
  exact and raced against the RACE_PROBE_QUANTILE of their own exact costs, so that as many lose
  as do in a long run (bench/bench_racing.py, docs/BENCHMARKS.md "Exact racing");
- workers share the cores: each gets ``cores // workers`` numba threads (as the executors give),
  and the probe runs on that many threads, so it measures what one worker does (a second thread
  on one population gains less than a second worker does, and racing's one-scenario stages leave
  a second thread idle); with more workers than cores a worker runs at cores / workers of that;
- a run resuming from a checkpoint counts only the iterations it has left;
- runs are handed to the first free worker in the campaign's order, as the executor does;
- each worker first loads the kernels, as long as the probe's own warm-up took (process start
  and imports are not counted: seconds, which only a tiny campaign notices).

The kernels are compiled at setup (``make setup``); a kernel compiled here is warmed up
before the timing starts, so compile time never enters the figure.
"""

from __future__ import annotations

import heapq
import time
from dataclasses import asdict, dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..decision import DEFAULT_PRESET, PRESETS
from ..pid import PID_PRESETS, pid_preset_for
from ..task_pools import available_cores, cap_numba_threads
from ..optimize import SOLVERS, create_solver
from .config import CampaignConfig

CONFIRM_ABOVE_SECONDS = 600.0  # the CLI asks (or says) before a campaign estimated longer than this
PROBE_SECONDS = 2.0  # default length of the timed probe
COUNT_ITERATIONS = 1000  # iterations stepped on the free objective (more are extrapolated)
RACE_PROBE_QUANTILE = 0.15  # thresholds of the racing probe: 15 % of its candidates win, as in a long run
RACE_PROBE_SPREAD = 0.2  # the racing probe's candidates: the preset jittered by 20 % of the range (a search's spread)


@dataclass(frozen=True)
class CampaignEstimate:
    """A campaign's expected wall time and what it rests on (JSON-ready with to_dict())."""

    seconds: float
    runs: int
    evaluations: int
    seconds_per_evaluation: float  # wall, on one worker's numba threads (``threads``)
    race_factor: float  # a raced simulation's share of an exact one's time (1: no run races)
    raced_runs: int  # runs of a race-safe algorithm with racing on
    optimizer_seconds: float  # the solvers' own work, summed over the runs
    workers: int
    cores: int
    probe_seconds: float
    probe_evaluations: int
    warm_up_seconds: float  # the kernels' loading in a worker, once (in parallel); process start not counted
    threads: int = 1  # numba threads a worker has (cores // workers), the probe's too

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "text": self.describe()}

    def describe(self) -> str:
        racing = (f", {self.raced_runs} of them racing at {self.race_factor:.2f} of that time"
                  if self.raced_runs else "")
        return (f"about {format_duration(self.seconds)} (an estimate: {self.runs} run(s), "
                f"{self.evaluations:,} simulations at {1e3 * self.seconds_per_evaluation:.1f} ms each on "
                f"{self.threads} thread(s) of {self.cores} core(s) as measured just now in a {self.probe_seconds:.1f} s probe of this "
                f"campaign's cost{racing}, on {self.workers} worker(s); the machine's load may change it)")


def format_duration(seconds: float) -> str:
    """'45 s', '12 min', '3 h 05 min', '2 d 4 h'."""
    seconds = max(0.0, float(seconds))
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = seconds / 60
    if minutes < 90:
        return f"{minutes:.0f} min"
    hours, minutes = divmod(round(minutes), 60)
    if hours < 48:
        return f"{hours} h {minutes:02d} min"
    days, hours = divmod(hours, 24)
    return f"{days} d {hours} h"


def _free_objective(X: np.ndarray) -> np.ndarray:
    return np.sum(np.asarray(X) ** 2, axis=1)


def evaluations_per_run(config: CampaignConfig, algorithm: str) -> tuple[int, float]:
    """(simulations, optimizer seconds) of one run of `algorithm`, counted on a free objective."""
    bounds = config.problem().bounds_for(algorithm)
    solver = create_solver(algorithm, _free_objective, bounds, seed=0, popsize=config.population,
                           maxiter=config.iterations, hyperparameters=config.hyperparameters.get(algorithm))
    counted = min(config.iterations, COUNT_ITERATIONS)
    nfev, started = [], time.perf_counter()
    for _ in range(counted):
        nfev.append(next(solver).nfev)
    per_iteration_seconds = (time.perf_counter() - started) / counted
    per_iteration = (nfev[-1] - nfev[0]) / (counted - 1) if counted > 1 else 0.0
    total = nfev[-1] + per_iteration * (config.iterations - counted)
    return int(round(total)), per_iteration_seconds * config.iterations


def probe_candidates(config: CampaignConfig, n: int, seed: int = 0, spread: float = 0.02) -> np.ndarray:
    """n candidates around the profile's preset (or the default one), jittered by ``spread`` of the
    search range, inside the bounds: at 2 % they simulate their whole time."""
    bounds = config.problem().bounds_for(config.algorithms[0])
    if config.controller == "pid":  # the profile's pole-placement PID
        preset = PID_PRESETS[pid_preset_for(config.profile)]["vector"]
    else:
        preset = PRESETS[next((p for p, r in PRESETS.items() if r["profile"] == config.profile), DEFAULT_PRESET)]["vector"]
    centre = np.clip(preset, bounds[:, 0], bounds[:, 1])
    rng = np.random.default_rng(seed)
    jitter = rng.uniform(-spread, spread, size=(n, len(centre))) * (bounds[:, 1] - bounds[:, 0])
    return np.clip(centre + jitter, bounds[:, 0], bounds[:, 1])


@dataclass(frozen=True)
class Probe:
    """What the timed probe measured."""

    seconds_per_evaluation: float
    evaluations: int
    seconds: float
    warm_up_seconds: float  # loading the kernels in a process (each worker pays it once)
    race_factor: float = 1.0  # a raced evaluation's time over an exact one's (1.0: not probed)
    threads: int = 1  # numba's threads while it ran


def probe_problem(config: CampaignConfig, probe_seconds: float = PROBE_SECONDS, racing: bool = False,
                  threads: int | None = None, batch: int | None = None) -> Probe:
    """Time batches of the campaign's cost, at least one and for at least `probe_seconds`; with
    ``racing``, as long again racing a second set of candidates (race_factor). ``threads``: numba's
    threads during the probe (a worker's share; default: as this process has them). ``batch``: at
    most this many candidates a batch (default the population): bounds the probe's least time,
    one batch, whatever the population and t_final (the service's cap)."""
    size = config.population if batch is None else max(1, min(int(batch), config.population))
    if threads is None:
        return _probe(config, probe_seconds, racing, size)
    import numba

    before = numba.get_num_threads()
    cap_numba_threads(threads)
    try:
        return _probe(config, probe_seconds, racing, size)
    finally:
        numba.set_num_threads(before)


def _probe(config: CampaignConfig, probe_seconds: float, racing: bool, size: int) -> Probe:
    problem = config.problem()
    X = probe_candidates(config, size)
    started = time.perf_counter()
    problem(X[:1])  # load (or compile) the kernels outside the timing
    warm_up = time.perf_counter() - started
    done, started = 0, time.perf_counter()
    while True:
        problem(X)
        done += len(X)
        elapsed = time.perf_counter() - started
        if elapsed >= probe_seconds:
            break
    factor = 1.0
    if racing:
        factor = _race_factor(problem, config, probe_seconds, size)
    import numba

    return Probe(elapsed / done, done, elapsed, warm_up, factor, numba.get_num_threads())


def _timed(run: Any, seconds: float) -> float:
    """Seconds per call of ``run()``, called at least once and for at least ``seconds``."""
    calls, started = 0, time.perf_counter()
    while True:
        run()
        calls += 1
        spent = time.perf_counter() - started
        if spent >= seconds:
            return spent / calls


def _race_factor(problem: Any, config: CampaignConfig, probe_seconds: float, size: int | None = None) -> float:
    """A raced batch's time over the same batch's exact time. The candidates spread as a search's
    do (RACE_PROBE_SPREAD around the preset: some diverge early, many are far worse than the best);
    each races against the RACE_PROBE_QUANTILE of their own exact costs, so that as many win as do
    late in a run. bench/bench_race_probe.py prints it beside real runs' savings (docs/BENCHMARKS.md,
    "The estimate's racing probe")."""
    rivals = probe_candidates(config, size or config.population, seed=1, spread=RACE_PROBE_SPREAD)
    started = time.perf_counter()
    costs = problem(rivals)  # the thresholds' batch is also the first timed exact one
    first = time.perf_counter() - started
    thresholds = np.full(len(rivals), np.quantile(costs, RACE_PROBE_QUANTILE))
    exact = first if first >= probe_seconds / 2 else _timed(lambda: problem(rivals), probe_seconds / 2)
    raced = _timed(lambda: problem.race(rivals, thresholds), probe_seconds / 2)
    return raced / exact


# One core's time per candidate and plant integration step, by loop (bench/bench_population.py,
# docs/BENCHMARKS.md: a population of 30, 20 s at 1 ms = 20 000 steps: the paper profile's
# continuous RK4 8.83 ms, the rig's sampled loop 2.42-2.53 ms), with some margin. What
# work_cpu_seconds bounds a campaign by, before any probe (a probe of a huge campaign is itself slow).
STEP_CPU_SECONDS = {"continuous": 5e-7, "sampled": 1.5e-7}


def _step_cpu_seconds(config: CampaignConfig) -> float:
    return STEP_CPU_SECONDS["sampled" if config.model_options.sampled else "continuous"]


def work_cpu_seconds(config: CampaignConfig) -> float:
    """CPU seconds the campaign's simulations take if every candidate flies its whole time (an upper
    bound: raced and diverging candidates stop early), from the plant steps its runs integrate."""
    steps = sum(config.spec(algorithm).work_steps for algorithm in config.algorithms) * config.runs
    return steps * _step_cpu_seconds(config)


def candidate_cpu_seconds(config: CampaignConfig) -> float:
    """CPU seconds one candidate's simulations take if they fly their whole time (work_cpu_seconds'
    rate): its plant steps (every scenario, the step check's halved step too) x STEP_CPU_SECONDS."""
    spec = config.spec(config.algorithms[0])
    return spec.work_steps / (spec.iterations * spec.population) * _step_cpu_seconds(config)


def probe_batch_within(config: CampaignConfig, seconds: float, most: int) -> int:
    """The largest probe batch (1 to `most` candidates) whose simulations fit `seconds` of CPU by
    candidate_cpu_seconds: a probe is at least a few batches, so its least time is bounded by the
    cost's own size (a 100 kHz controller over 120 s is one candidate a batch, not eight)."""
    return max(1, min(int(most), int(seconds / max(candidate_cpu_seconds(config), 1e-12))))


def schedule_seconds(durations: Sequence[float], workers: int) -> float:
    """Wall time of tasks given in order to the first free of `workers` (list scheduling)."""
    free = [0.0] * max(1, workers)
    for duration in durations:
        heapq.heapreplace(free, free[0] + duration)
    return max(free)


def estimate_campaign(config: CampaignConfig, workers: int | None = None,
                      runs: Sequence[tuple[str, int]] | None = None,
                      probe_seconds: float = PROBE_SECONDS,
                      iterations_done: Mapping[tuple[str, int], int] | None = None,
                      probe_batch: int | None = None) -> CampaignEstimate:
    """The expected wall time of `runs` (default: every planned run) on `workers` local workers
    (default: one per core), from a probe of the campaign's problem on this machine now.
    `iterations_done`: iterations an unfinished run resumes from (its checkpoint); only the
    rest of it is counted. `probe_batch`: the probe's batches at most this large (probe_problem)."""
    runs = list(config.planned() if runs is None else runs)
    done = iterations_done or {}
    left = [max(0.0, 1.0 - done.get(key, 0) / config.iterations) for key in runs]
    cores = available_cores()
    workers = int(workers or cores)
    if workers < 1:
        raise ValueError(f"workers: must be at least 1, got {workers}")
    per_run = {alg: evaluations_per_run(config, alg) for alg in dict.fromkeys(a for a, _ in runs)}
    races = {alg: config.racing and SOLVERS[alg].race_safe for alg in per_run}
    threads = max(1, cores // workers)  # a worker's numba threads, as the executors give them
    probe = probe_problem(config, probe_seconds, racing=any(races.values()), threads=threads, batch=probe_batch)
    share = min(1.0, cores / workers)  # more workers than cores: each runs on a slice of one
    evaluations = [per_run[alg][0] * f for (alg, _), f in zip(runs, left)]
    optimizer = [per_run[alg][1] * f for (alg, _), f in zip(runs, left)]
    factors = [probe.race_factor if races[alg] else 1.0 for alg, _ in runs]
    durations = [n * probe.seconds_per_evaluation * r / share + o for n, o, r in zip(evaluations, optimizer, factors)]
    return CampaignEstimate(
        seconds=probe.warm_up_seconds + schedule_seconds(durations, workers), runs=len(runs),
        evaluations=int(round(sum(evaluations))), seconds_per_evaluation=probe.seconds_per_evaluation,
        race_factor=probe.race_factor, raced_runs=sum(races[alg] for alg, _ in runs),
        optimizer_seconds=sum(optimizer), workers=workers, cores=cores,
        probe_seconds=probe.seconds, probe_evaluations=probe.evaluations, warm_up_seconds=probe.warm_up_seconds,
        threads=probe.threads)


__all__ = ["CampaignEstimate", "Probe", "estimate_campaign", "probe_problem", "format_duration",
           "schedule_seconds", "evaluations_per_run", "CONFIRM_ABOVE_SECONDS", "PROBE_SECONDS",
           "RACE_PROBE_QUANTILE", "RACE_PROBE_SPREAD", "STEP_CPU_SECONDS", "work_cpu_seconds"]
