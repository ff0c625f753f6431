"""What a job's evaluated candidates say about its 25 parameters (the dashboard's analysis views).

Parameter importance is scikit-learn's permutation importance of a random forest fitted to
the candidates (parameters -> log cost): how much the forest's R^2 drops when one parameter's
column is shuffled, the same surrogate-model idea as Optuna's fANOVA evaluator (a random forest
over the trials), with scikit-learn's documented estimator (sklearn.inspection.permutation_importance).
Fixed seeds: the same evaluations give the same figures. It fits on the exact costs only: a raced
candidate (exact racing) carries a lower bound of its cost, which would teach the forest a cost
the candidate does not have.
"""

from __future__ import annotations

import math
from datetime import datetime, timezone
from typing import Any

import numpy as np

from heli_core.decision import PARAM_NAMES

IMPORTANCE_SAMPLE = 2000  # candidates the forest is fitted on (a seeded sample of more)
IMPORTANCE_TREES = 64
IMPORTANCE_REPEATS = 5
IMPORTANCE_MIN_EVALUATIONS = 20  # fewer: no importance (too little to fit)
IMPORTANCE_METHOD = ("permutation importance (sklearn.inspection.permutation_importance, R^2, "
                     f"{IMPORTANCE_REPEATS} repeats) of a RandomForestRegressor ({IMPORTANCE_TREES} trees) "
                     "fitted to log10(cost) over the job's evaluated candidates whose cost is exact (not raced)")


def exact_evaluations(params: np.ndarray, costs: np.ndarray,
                      raced: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(params, costs) of the candidates whose cost is exact: a raced one's is a lower bound."""
    if raced is None:
        return np.asarray(params), np.asarray(costs)
    keep = ~np.asarray(raced, dtype=bool)
    return np.asarray(params)[keep], np.asarray(costs)[keep]


def parameter_importance(params: np.ndarray, costs: np.ndarray, raced: np.ndarray | None = None,
                         seed: int = 0) -> dict[str, Any]:
    """{method, n, raced, importances: [{name, importance, std}] (normalized to sum 1 where
    positive), r2}: fitted on the exact evaluations only (``raced`` True: a lower bound, left out;
    ``raced`` in the answer counts them)."""
    from sklearn.ensemble import RandomForestRegressor
    from sklearn.inspection import permutation_importance

    params, exact = exact_evaluations(params, costs, raced)
    left_out = len(costs) - len(exact)
    n = len(exact)
    if n < IMPORTANCE_MIN_EVALUATIONS:
        raise ValueError(f"{n} exact evaluations ({left_out} raced left out); parameter importance needs at least "
                         f"{IMPORTANCE_MIN_EVALUATIONS}")
    rng = np.random.default_rng(seed)
    pick = rng.choice(n, IMPORTANCE_SAMPLE, replace=False) if n > IMPORTANCE_SAMPLE else np.arange(n)
    X = np.asarray(params, dtype=float)[pick]
    y = np.log10(np.maximum(np.asarray(exact, dtype=float)[pick], 1e-12))
    forest = RandomForestRegressor(n_estimators=IMPORTANCE_TREES, min_samples_leaf=2, random_state=seed, n_jobs=1)
    forest.fit(X, y)
    result = permutation_importance(forest, X, y, n_repeats=IMPORTANCE_REPEATS, random_state=seed, n_jobs=1)
    mean = np.maximum(result.importances_mean, 0.0)
    total = mean.sum()
    share = mean / total if total > 0 else mean
    return {
        "method": IMPORTANCE_METHOD, "n": int(len(pick)), "raced": int(left_out), "r2": float(forest.score(X, y)),
        "importances": [{"name": name, "importance": float(s), "std": float(sd / total) if total > 0 else float(sd)}
                        for name, s, sd in zip(PARAM_NAMES, share, result.importances_std)],
    }


def evaluations_csv(iterations: np.ndarray, costs: np.ndarray, params: np.ndarray,
                    raced: np.ndarray | None = None) -> str:
    """One row per candidate: iteration, cost, raced (1: the cost is a lower bound, the candidate
    stopped early), the 25 parameters (float32 as stored)."""
    flags = np.zeros(len(costs), dtype=bool) if raced is None else np.asarray(raced, dtype=bool)
    lines = [",".join(["iteration", "cost", "raced", *PARAM_NAMES])]
    for it, cost, r, x in zip(iterations, costs, flags, params):
        lines.append(",".join([str(int(it)), repr(float(cost)), str(int(r)), *(f"{float(v):.9g}" for v in x)]))
    return "\n".join(lines) + "\n"


def _csv_value(value: Any) -> str:
    if isinstance(value, bool):  # mean_is_bound: 0/1 as the raced columns, not Python's True/False
        return str(int(value))
    return repr(value) if isinstance(value, float) else str(value)


def _utc(t: Any) -> str:
    """Epoch seconds as an ISO 8601 UTC time a spreadsheet reads ("" when there is none)."""
    if not isinstance(t, (int, float)) or isinstance(t, bool) or not math.isfinite(t):
        return ""
    return datetime.fromtimestamp(t, timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def history_csv(items: list[dict[str, Any]], columns: tuple[str, ...]) -> str:
    """The convergence history, one row per iteration (booleans as 0/1: mean_is_bound 1 says the
    row's mean_cost is a lower bound of the population's mean), and after ``t`` (epoch seconds)
    the same instant as ``time_utc`` (ISO 8601), which people read."""
    header = [c for column in columns for c in ((column, "time_utc") if column == "t" else (column,))]
    rows = [[v for c in columns for v in ((_csv_value(item[c]), _utc(item[c])) if c == "t" else (_csv_value(item[c]),))]
            for item in items]
    return "\n".join([",".join(header)] + [",".join(row) for row in rows]) + "\n"
