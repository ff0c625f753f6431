"""The interface every optimizer implements, and the helpers they share.

A `Solver` is one run of one algorithm on one objective. It is an iterator: each
`next()` runs one iteration (generation) and returns an `IterationReport`, so a caller
(a worker process) can publish progress, honour a cancel or checkpoint between
iterations. All run state lives on the solver, and `state_dict()` / `load_state_dict()`
move it in and out as a plain picklable dict, so a resumed run continues exactly as an
uninterrupted one would.

Conventions shared by all algorithms:

- Randomness comes only from the injected `numpy.random.Generator` (`seed` may be an
  int or a Generator); no draws happen in the constructor.
- A population is a `(n, dim)` array and the objective is called on whole populations,
  `objective(X) -> (n,)` finite costs.
- Iteration 0 (drawing and evaluating the initial population) runs lazily inside the
  first `next()`, so the history holds exactly `maxiter` reports numbered 1..maxiter and
  the first report's `nfev` includes the initial evaluations.
- `best_cost` / `best_x` are the best point ever evaluated (monotone); `mean_cost` is
  the mean cost of the population the algorithm carries at the end of the iteration.
- `elapsed` is the wall time spent inside `next()` (objective included), accumulated
  across checkpoint/resume.
- No point is evaluated outside the bounds (MPSO: outside its particle's own box);
  each module says how (clipping, with absorbing walls for the velocity-based ones).
- An objective answer of the wrong shape, or with non-finite costs, raises ValueError.

Exact racing (docs/ARCHITECTURE.md, "Exact racing"): an algorithm whose decisions about a
candidate are only comparisons of its cost against a threshold known before it is evaluated
(``race_safe``) passes those thresholds to `evaluate`. If the objective has a
``race(X, thresholds) -> (costs, raced)`` method and the run has ``racing`` on, a candidate may
stop simulating as soon as its cost is known to exceed its threshold; its cost is then a lower
bound (above the threshold, below the exact cost), and every decision, the best point, the
Generator's draws and the result are bit for bit those of the run without racing. Only the
work and the population means (marked ``mean_is_bound``) differ.
"""

from __future__ import annotations

import copy
import math
import numbers
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

from ..errors import FieldError

Objective = Callable[[np.ndarray], np.ndarray]
Seed = int | np.random.Generator
HyperValue = float | int

STATE_FORMAT = 1


# --------------------------------------------------------------------------- metadata


class HyperparameterError(FieldError):
    """An unknown, mistyped or out-of-range hyperparameter; `name` (and `field`) is the offender,
    loc ("hyperparameters", name); ``str(err)`` is the message alone (it names the algorithm too)."""

    loc_prefix = ("hyperparameters",)
    field_in_text = False

    def __init__(self, name: str, message: str):
        super().__init__(name, message)
        self.name = name

    @classmethod
    def requirement(cls, name: str, algorithm: str, must: str, value: Any) -> HyperparameterError:
        """The message reads: hyperparameter 'w0' of pso must be between 0 and 2, got 5."""
        return cls(name, f"hyperparameter {name!r} of {algorithm} must {must}, got {value!r}")


@dataclass(frozen=True)
class HyperParameter:
    """One named, typed hyperparameter with an inclusive range [low, high]."""

    name: str
    kind: Literal["float", "int"]
    default: HyperValue
    low: HyperValue
    high: HyperValue
    description: str

    def validate(self, value: Any, algorithm: str) -> HyperValue:
        """Return `value` as the declared kind, or raise HyperparameterError."""

        def reject(must: str, shown: Any = value) -> HyperparameterError:
            return HyperparameterError.requirement(self.name, algorithm, must, shown)

        if isinstance(value, (bool, np.bool_)) and self.kind == "float":
            raise reject("be a number")
        if not isinstance(value, (numbers.Real, np.bool_)):
            raise reject(f"be a {self.kind}, not {type(value).__name__}")
        number = float(value)
        if not math.isfinite(number):
            raise reject("be finite")
        if self.kind == "int":
            if number != round(number):
                raise reject("be an integer")
            converted: HyperValue = int(round(number))
        else:
            converted = number
        if not self.low <= converted <= self.high:
            raise reject(f"be between {self.low:g} and {self.high:g}")
        return converted

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class AlgorithmInfo:
    """What the registry (and the API, and the UI) know about one algorithm."""

    name: str
    label: str
    reference: str
    year: int
    hyperparameters: tuple[HyperParameter, ...]
    uses_paper_bounds: bool
    min_popsize: int = 2

    def defaults(self) -> dict[str, HyperValue]:
        return {hp.name: hp.default for hp in self.hyperparameters}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, served by the API as is."""
        return {**asdict(self), "hyperparameters": [hp.to_dict() for hp in self.hyperparameters]}


def validate_hyperparameters(
    info: AlgorithmInfo, values: Mapping[str, Any] | None
) -> dict[str, HyperValue]:
    """Defaults overridden by `values`; unknown names and bad values are rejected by name."""
    specs = {hp.name: hp for hp in info.hyperparameters}
    values = dict(values or {})
    unknown = sorted(set(values) - set(specs))
    if unknown:
        valid = ", ".join(specs) or "(none)"
        raise HyperparameterError(
            unknown[0], f"unknown hyperparameter {unknown[0]!r} for {info.name}; valid: {valid}"
        )
    return {
        name: spec.validate(values[name], info.name) if name in values else spec.default
        for name, spec in specs.items()
    }


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class IterationReport:
    """Progress after one iteration: best ever, population mean, budget used."""

    iteration: int
    best_cost: float
    mean_cost: float
    nfev: int
    elapsed: float
    best_x: np.ndarray
    raced: int = 0  # evaluations of this iteration that stopped early, their costs lower bounds
    mean_is_bound: bool = False  # mean_cost counts a raced cost: it is a lower bound of the mean

    def to_dict(self) -> dict[str, Any]:
        return {
            "iteration": int(self.iteration),
            "best_cost": float(self.best_cost),
            "mean_cost": float(self.mean_cost),
            "nfev": int(self.nfev),
            "elapsed": float(self.elapsed),
            "best_x": [float(v) for v in self.best_x],
            "raced": int(self.raced),
            "mean_is_bound": bool(self.mean_is_bound),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> IterationReport:
        return cls(
            iteration=int(data["iteration"]),
            best_cost=float(data["best_cost"]),
            mean_cost=float(data["mean_cost"]),
            nfev=int(data["nfev"]),
            elapsed=float(data["elapsed"]),
            best_x=np.asarray(data["best_x"], dtype=float),
            raced=int(data.get("raced", 0)),
            mean_is_bound=bool(data.get("mean_is_bound", False)),
        )


@dataclass(frozen=True)
class OptimizeResult:
    """The outcome of a run, like scipy's: best point, its cost, budget, history, why it stopped."""

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    history: list[IterationReport] = field(repr=False)
    message: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "x": [float(v) for v in self.x],
            "fun": float(self.fun),
            "nfev": int(self.nfev),
            "nit": int(self.nit),
            "history": [report.to_dict() for report in self.history],
            "message": self.message,
        }


# --------------------------------------------------------------------------- validation


def as_generator(seed: Seed) -> np.random.Generator:
    """The run's only source of randomness: an int seed or a caller's Generator."""
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, (numbers.Integral, np.integer)) and not isinstance(seed, bool):
        if seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        return np.random.default_rng(int(seed))
    raise TypeError(f"seed must be an int or a numpy.random.Generator, got {type(seed).__name__}")


def validate_bounds(bounds: Any) -> np.ndarray:
    """A finite (d, 2) float array with low < high in every row."""
    try:
        array = np.array(bounds, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"bounds must be a (d, 2) array of numbers: {error}") from None
    if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] < 1:
        raise ValueError(f"bounds must have shape (d, 2) with d >= 1, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError("bounds must be finite")
    bad = np.flatnonzero(array[:, 0] >= array[:, 1])
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"bounds row {i} must have low < high, got [{array[i, 0]:g}, {array[i, 1]:g}]"
        )
    return array


class CountError(FieldError):
    """popsize or maxiter below the algorithm's minimum; loc names the request's field
    (population, iterations); ``str(err)`` is the message alone."""

    REQUEST_FIELDS = {"popsize": "population", "maxiter": "iterations"}
    field_in_text = False

    def __init__(self, name: str, message: str):
        super().__init__(name, message, (self.REQUEST_FIELDS.get(name, name),))


def _validate_count(name: str, value: Any, minimum: int, algorithm: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    if value < minimum:
        raise CountError(name, f"{name} of {algorithm} must be at least {minimum}, got {value}")
    return int(value)


# --------------------------------------------------------------------------- shared operators


def uniform_population(
    rng: np.random.Generator, low: np.ndarray, high: np.ndarray, n: int
) -> np.ndarray:
    """`n` points uniform in the box; `low`/`high` are (d,) or per-point (n, d)."""
    return rng.uniform(low, high, size=(n, np.shape(low)[-1]))


def clip_absorbing(
    position: np.ndarray, velocity: np.ndarray, low: np.ndarray, high: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Clip positions to the box and zero the velocity components that hit a wall.

    "Absorbing walls" (Robinson & Rahmat-Samii 2004): a particle that leaves the box
    stops on its face instead of pushing against it for the next iterations.
    """
    clipped = np.clip(position, low, high)
    return clipped, np.where(clipped != position, 0.0, velocity)


def sort_stable(costs: np.ndarray) -> np.ndarray:
    """Indices that sort costs ascending, ties in index order (reproducible ranking)."""
    return np.argsort(costs, kind="stable")


# --------------------------------------------------------------------------- the solver


class Solver(Iterator[IterationReport]):
    """One run of one algorithm; subclasses implement `_initialize` and `_step`.

    Subclasses set `info` and list in `state_fields` the attributes that make up their
    run state (numpy arrays or scalars); the base class saves and restores them together
    with the common state (iteration, budget, best point, history, the Generator).
    """

    info: ClassVar[AlgorithmInfo]
    state_fields: ClassVar[tuple[str, ...]] = ()
    race_safe: ClassVar[bool] = False  # passes thresholds to evaluate (see the module docstring)
    race_rule: ClassVar[str] = "does not race: its decisions read exact losing costs"

    def __init__(
        self,
        objective: Objective,
        bounds: Any,
        *,
        seed: Seed,
        popsize: int,
        maxiter: int,
        hyperparameters: Mapping[str, Any] | None = None,
        racing: bool = True,
    ):
        if not callable(objective):
            raise TypeError("objective must be callable: objective(X (n, d)) -> (n,) costs")
        self.objective = objective
        self.bounds = validate_bounds(bounds)
        self.low = self.bounds[:, 0].copy()
        self.high = self.bounds[:, 1].copy()
        self.width = self.high - self.low
        self.dim = self.bounds.shape[0]
        self._check_settings(popsize, maxiter, hyperparameters)
        self.rng = as_generator(seed)
        # race only where it is exact: a race-safe algorithm and an objective that can race
        self.racing = bool(racing) and self.race_safe and callable(getattr(objective, "race", None))

        self.iteration = 0
        self.nfev = 0
        self.nraced = 0  # evaluations that stopped early (their costs lower bounds), all iterations
        self._iteration_raced = 0
        self._last_raced = np.zeros(0, dtype=bool)
        self.elapsed = 0.0
        self.initialized = False
        self.best_x = np.full(self.dim, np.nan)
        self.best_cost = math.inf
        self.stop_message: str | None = None
        self.history: list[IterationReport] = []

    def _check_settings(self, popsize: Any, maxiter: Any, hyperparameters: Mapping[str, Any] | None) -> None:
        """Counts, hyperparameters (defaults filled in) and their cross-checks, onto self."""
        self.popsize = _validate_count("popsize", popsize, self.info.min_popsize, self.info.name)
        self.maxiter = _validate_count("maxiter", maxiter, 1, self.info.name)
        self.hp = validate_hyperparameters(self.info, hyperparameters)
        self._check_configuration()

    @classmethod
    def check(cls, *, popsize: int, maxiter: int,
              hyperparameters: Mapping[str, Any] | None = None) -> dict[str, HyperValue]:
        """A run's settings checked as the constructor checks them, without an objective or a
        search space (what a service checks a request with); returns the hyperparameters with
        the defaults filled in. Raises CountError or HyperparameterError (FieldErrors)."""
        probe = cls.__new__(cls)  # only the settings: _check_configuration reads hp and popsize
        probe._check_settings(popsize, maxiter, hyperparameters)
        return dict(probe.hp)

    # -- to implement ---------------------------------------------------------------

    def _check_configuration(self) -> None:
        """Cross-field checks (a hyperparameter against popsize or another); see `_require`."""

    def _require(self, condition: bool, name: str, must: str) -> None:
        """Raise HyperparameterError for hyperparameter `name` unless `condition` holds."""
        if not condition:
            raise HyperparameterError.requirement(name, self.info.name, must, self.hp[name])

    def _initialize(self) -> np.ndarray:
        """Draw and evaluate the initial population; return its costs."""
        raise NotImplementedError

    def _step(self) -> np.ndarray:
        """Run iteration `self.iteration + 1`; return the costs of the population it leaves."""
        raise NotImplementedError

    # -- iteration ------------------------------------------------------------------

    def __next__(self) -> IterationReport:
        if self.finished:
            raise StopIteration
        started = time.perf_counter()
        self._iteration_raced = 0
        if not self.initialized:
            self._initialize()
            self.initialized = True
        population_costs = self._step()
        self.iteration += 1
        self.elapsed += time.perf_counter() - started
        report = IterationReport(
            iteration=self.iteration,
            best_cost=float(self.best_cost),
            mean_cost=float(np.mean(population_costs)),
            nfev=self.nfev,
            elapsed=self.elapsed,
            best_x=self.best_x.copy(),
            raced=self._iteration_raced,
            mean_is_bound=self._population_is_bound(),
        )
        self.history.append(report)
        return report

    @property
    def finished(self) -> bool:
        return self.stop_message is not None or self.iteration >= self.maxiter

    def request_stop(self, reason: str) -> None:
        """End the run early (a callback, a cancel); `reason` becomes the result's message."""
        self.stop_message = reason

    def _population_is_bound(self) -> bool:
        """Whether the costs _step returned count a raced one (the algorithms that carry the
        last evaluation's costs as their population say so; the others keep only winners)."""
        return False

    def evaluate(self, X: np.ndarray, thresholds: np.ndarray | float | None = None) -> np.ndarray:
        """Call the objective on a population, check its answer, count it, track the best.

        ``thresholds`` (n,) or a scalar: the cost each candidate must not exceed for any of the
        caller's decisions to take it (None: every candidate must be exact). With racing on, a
        candidate above its threshold may come back as a lower bound (``self._last_raced``)."""
        n = X.shape[0]
        raced = np.zeros(n, dtype=bool)
        if self.racing and thresholds is not None and n:
            limits = np.broadcast_to(np.asarray(thresholds, dtype=float), (n,)).copy()
            answer, raced = self.objective.race(X, limits)
            costs = np.asarray(answer, dtype=float)
            raced = np.asarray(raced, dtype=bool)
            if raced.shape != (n,) or not np.all(costs[raced] > limits[raced]):
                raise ValueError("objective.race must return (costs, raced) with every raced cost above "
                                 "its threshold")
        else:
            costs = np.asarray(self.objective(X), dtype=float)
        if costs.shape != (n,):
            raise ValueError(
                f"objective must return shape ({X.shape[0]},) for X of shape {X.shape}, "
                f"got {costs.shape}"
            )
        if not np.all(np.isfinite(costs)):
            raise ValueError("objective returned non-finite costs; map failures to a finite penalty")
        self.nfev += n
        count = int(raced.sum())
        self.nraced += count
        self._iteration_raced += count
        self._last_raced = raced
        exact = np.where(raced, np.inf, costs)  # a bound is never the best: its cost is above a threshold
        best = int(np.argmin(exact))
        if exact[best] < self.best_cost:
            self.best_cost = float(costs[best])
            self.best_x = np.array(X[best], dtype=float)
        return costs

    def result(self) -> OptimizeResult:
        if not self.history:
            raise RuntimeError("no iteration has run yet; call next(solver) first")
        if self.stop_message is not None:
            message = self.stop_message
        elif self.iteration >= self.maxiter:
            message = f"maximum number of iterations reached ({self.maxiter})"
        else:
            message = f"not finished: {self.iteration} of {self.maxiter} iterations run"
        return OptimizeResult(
            x=self.best_x.copy(),
            fun=float(self.best_cost),
            nfev=self.nfev,
            nit=self.iteration,
            history=list(self.history),
            message=message,
        )

    # -- checkpoint -----------------------------------------------------------------

    def _configuration(self) -> dict[str, Any]:
        return {
            "algorithm": self.info.name,
            "dim": self.dim,
            "popsize": self.popsize,
            "maxiter": self.maxiter,
            "bounds": self.bounds.tolist(),
            "hyperparameters": dict(self.hp),
        }

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue this run: plain values and numpy arrays, picklable."""
        return {
            "format": STATE_FORMAT,
            "configuration": self._configuration(),
            "iteration": self.iteration,
            "nfev": self.nfev,
            "nraced": self.nraced,
            "elapsed": self.elapsed,
            "initialized": self.initialized,
            "best_x": self.best_x.copy(),
            "best_cost": self.best_cost,
            "stop_message": self.stop_message,
            "history": [report.to_dict() for report in self.history],
            "rng_state": copy.deepcopy(self.rng.bit_generator.state),
            "algorithm_state": {
                name: copy.deepcopy(getattr(self, name, None)) for name in self.state_fields
            },
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a `state_dict()` taken from a solver with the same configuration."""
        if state.get("format") != STATE_FORMAT:
            raise ValueError(f"unsupported state format {state.get('format')!r}")
        mine, theirs = self._configuration(), state["configuration"]
        different = [key for key in mine if mine[key] != theirs.get(key)]
        if different:
            raise ValueError(
                "state was saved by a solver with a different configuration: "
                + ", ".join(f"{key} {theirs.get(key)!r} != {mine[key]!r}" for key in different)
            )
        self.iteration = int(state["iteration"])
        self.nfev = int(state["nfev"])
        self.nraced = int(state.get("nraced", 0))
        self.elapsed = float(state["elapsed"])
        self.initialized = bool(state["initialized"])
        self.best_x = np.array(state["best_x"], dtype=float)
        self.best_cost = float(state["best_cost"])
        self.stop_message = state["stop_message"]
        self.history = [IterationReport.from_dict(d) for d in state["history"]]
        self.rng = _generator_with_state(self.rng, state["rng_state"])
        for name in self.state_fields:
            setattr(self, name, copy.deepcopy(state["algorithm_state"][name]))


def _generator_with_state(rng: np.random.Generator, bit_state: dict) -> np.random.Generator:
    """Set the Generator's state, switching bit generator type if the saved one differs."""
    wanted = bit_state["bit_generator"]
    if type(rng.bit_generator).__name__ != wanted:
        rng = np.random.Generator(getattr(np.random, wanted)())
    rng.bit_generator.state = copy.deepcopy(bit_state)
    return rng
