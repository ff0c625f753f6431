"""backend.analysis with raced evaluations: the CSVs say which costs are lower bounds, and the
importance is fitted on the exact costs alone (a raced cost is not the candidate's cost)."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from backend.analysis import IMPORTANCE_MIN_EVALUATIONS, evaluations_csv, history_csv, parameter_importance
from backend.db import HISTORY_COLUMNS
from heli_core.decision import PARAM_NAMES


def _evaluations(n=120, seed=0):
    """Costs that depend on the first parameter alone, and raced rows whose bounds say otherwise."""
    rng = np.random.default_rng(seed)
    params = rng.uniform(0, 1, size=(n, len(PARAM_NAMES))).astype(np.float32)
    costs = 0.1 + params[:, 0].astype(float) ** 2
    raced = rng.random(n) < 0.4
    costs[raced] = 0.05 + params[raced, 5]  # a bound that tracks another parameter
    return params, costs, raced


def test_importance_is_that_of_the_exact_evaluations_alone():
    params, costs, raced = _evaluations()
    result = parameter_importance(params, costs, raced)
    alone = parameter_importance(params[~raced], costs[~raced])
    assert result["raced"] == int(raced.sum()) > 0 and alone["raced"] == 0
    assert result["n"] == int((~raced).sum()) == alone["n"]
    assert result["importances"] == alone["importances"] and result["r2"] == alone["r2"]
    top = max(result["importances"], key=lambda i: i["importance"])
    assert top["name"] == PARAM_NAMES[0]
    # fitted on every row, the bounds would teach it the other parameter
    mixed = parameter_importance(params, costs)
    share = {i["name"]: i["importance"] for i in mixed["importances"]}
    assert share[PARAM_NAMES[5]] > {i["name"]: i["importance"] for i in result["importances"]}[PARAM_NAMES[5]]


def test_too_few_exact_evaluations_is_refused_counting_the_raced_ones():
    params, costs, _ = _evaluations(n=IMPORTANCE_MIN_EVALUATIONS + 5)
    raced = np.arange(len(costs)) < 6
    with pytest.raises(ValueError, match=f"{IMPORTANCE_MIN_EVALUATIONS - 1} exact evaluations \\(6 raced left out\\)"):
        parameter_importance(params, costs, raced)


def test_the_csvs_carry_the_raced_and_bound_columns():
    params, costs, raced = _evaluations(n=5)
    rows = list(csv.reader(io.StringIO(evaluations_csv(np.arange(1, 6), costs, params, raced))))
    assert rows[0] == ["iteration", "cost", "raced", *PARAM_NAMES]
    assert [r[2] for r in rows[1:]] == [str(int(r)) for r in raced] and [float(r[1]) for r in rows[1:]] == costs.tolist()
    items = [{"iteration": 1, "best_cost": 0.5, "mean_cost": 0.9, "nfev": 8, "elapsed": 0.1, "t": 1.0, "raced": 0,
              "mean_is_bound": False},
             {"iteration": 2, "best_cost": 0.4, "mean_cost": 0.6, "nfev": 16, "elapsed": 0.2, "t": 2.0, "raced": 3,
              "mean_is_bound": True}]
    lines = list(csv.DictReader(io.StringIO(history_csv(items, HISTORY_COLUMNS))))
    at = list(HISTORY_COLUMNS).index("t") + 1  # t in epoch seconds, then the same as a time people read
    assert list(lines[0]) == [*HISTORY_COLUMNS[:at], "time_utc", *HISTORY_COLUMNS[at:]]
    assert {"raced", "mean_is_bound"} <= set(HISTORY_COLUMNS)
    assert [r["time_utc"] for r in lines] == ["1970-01-01T00:00:01.000Z", "1970-01-01T00:00:02.000Z"]
    assert [(r["raced"], r["mean_is_bound"]) for r in lines] == [("0", "0"), ("3", "1")]
