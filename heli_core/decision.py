"""The 25-parameter decision vector (paper Table 2, bounds Table 4; docs/PAPER.md, item 3).

Optimizers see a flat array; people see names. Order of the array:

    K_eps, K_psi, K_theta, K_p, K_d,
    Gamma_eps_psi_{NL..PL} (7, shared by the roll and yaw controllers),
    Gamma_theta_{NL..PL} (7),
    c_e_{NL,NM,NS}, c_de_{NL,NM,NS}  (centre magnitudes; centres are mirrored about c_Z = 0:
                                      [-NL, -NM, -NS, 0, NS, NM, NL], the same for all three
                                      controllers; sigma = 1).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from .errors import FieldError

RULE_LABELS = ("NL", "NM", "NS", "Z", "PS", "PM", "PL")
N_RULES = len(RULE_LABELS)
CENTRE_LABELS = ("NL", "NM", "NS")

PARAM_GROUPS: dict[str, tuple[str, ...]] = {
    "gains": ("K_eps", "K_psi", "K_theta", "K_p", "K_d"),
    "Gamma_eps_psi": tuple(f"Gamma_eps_psi_{r}" for r in RULE_LABELS),
    "Gamma_theta": tuple(f"Gamma_theta_{r}" for r in RULE_LABELS),
    "centres_e": tuple(f"c_e_{r}" for r in CENTRE_LABELS),
    "centres_de": tuple(f"c_de_{r}" for r in CENTRE_LABELS),
}
PARAM_NAMES: tuple[str, ...] = tuple(name for group in PARAM_GROUPS.values() for name in group)
N_PARAMS = len(PARAM_NAMES)
assert N_PARAMS == 25
PARAM_INDEX = {name: i for i, name in enumerate(PARAM_NAMES)}

# Slices into the flat vector, used by the kernel packing.
SLICE_GAINS = slice(0, 5)
SLICE_GAMMA_EPS_PSI = slice(5, 12)
SLICE_GAMMA_THETA = slice(12, 19)
SLICE_CENTRES_E = slice(19, 22)
SLICE_CENTRES_DE = slice(22, 25)


def _bounds_by_group(per_group: Mapping[str, tuple[float, float]]) -> np.ndarray:
    rows = []
    for group, names in PARAM_GROUPS.items():
        for name in names:
            key = name if name in per_group else group
            rows.append(per_group[key])
    return np.array(rows, dtype=np.float64)


# Table 4: the bounds the paper gives MPSO, ACO and ICA.
TABLE4_BOUNDS = _bounds_by_group({
    "K_eps": (0.0, 200.0), "K_psi": (0.0, 200.0), "K_theta": (0.0, 200.0),
    "K_p": (0.0, 100.0), "K_d": (0.0, 100.0),
    "Gamma_eps_psi": (0.0, 100.0), "Gamma_theta": (0.0, 100.0),
    "centres_e": (0.0, 10.0), "centres_de": (0.0, 10.0),
})
# Section 5.1: [0, 200] for every parameter, for the algorithms that cannot take Table 4.
WIDE_BOUNDS = np.tile(np.array([[0.0, 200.0]]), (N_PARAMS, 1))
# What a parameter set may contain at all (the simulator refuses anything outside). Wider than
# the search bounds because MPSO's per-particle bounds may grow past its initial ones.
VALUE_LIMITS = np.tile(np.array([[0.0, 1000.0]]), (N_PARAMS, 1))


class ParameterError(FieldError):
    """A parameter set is malformed; the message names the offending field and the limit.

    ``loc``: ("preset",) or ("params",) for the whole set, ("params", name) for one parameter."""

    def __init__(self, field: str, message: str, loc=None) -> None:
        super().__init__(field, message, loc if loc is not None else
                         ((field,) if field in ("preset", "params") else ("params", field)))


def vector_from_dict(values: Mapping[str, Any]) -> np.ndarray:
    """Flat decision vector from a {name: value} mapping with exactly the 25 names."""
    missing = [n for n in PARAM_NAMES if n not in values]
    if missing:
        raise ParameterError(missing[0], f"missing parameter ({len(missing)} missing)")
    extra = sorted(set(values) - set(PARAM_NAMES))
    if extra:
        raise ParameterError(extra[0], "unknown parameter; valid names are " + ", ".join(PARAM_NAMES))
    vec = np.empty(N_PARAMS)
    for i, name in enumerate(PARAM_NAMES):
        value = values[name]
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ParameterError(name, f"must be a number, got {value!r}")
        vec[i] = float(value)
    return validate_params(vec)


def dict_from_vector(vec: Sequence[float] | np.ndarray) -> dict[str, float]:
    vec = np.asarray(vec, dtype=np.float64)
    if vec.shape != (N_PARAMS,):
        raise ParameterError("params", f"expected {N_PARAMS} values, got shape {vec.shape}")
    return {name: float(v) for name, v in zip(PARAM_NAMES, vec)}


def validate_params(vec: Sequence[float] | np.ndarray, limits: np.ndarray = VALUE_LIMITS) -> np.ndarray:
    """Check shape, finiteness and limits; return a float64 copy."""
    arr = np.array(vec, dtype=np.float64)
    if arr.shape != (N_PARAMS,):
        raise ParameterError("params", f"expected {N_PARAMS} values, got shape {arr.shape}")
    for i, value in enumerate(arr):
        name = PARAM_NAMES[i]
        if not math.isfinite(value):
            raise ParameterError(name, f"must be finite, got {value}")
        low, high = limits[i]
        if not (low <= value <= high):
            raise ParameterError(name, f"must be between {low:g} and {high:g}, got {value:g}")
    return arr


def _fuzzy_presets() -> dict[str, dict[str, Any]]:
    """The fuzzy presets of heli_core/data/presets (full precision; see preset_data.py)."""
    from .preset_data import load_preset_files

    return {name: {"label": r["label"], "description": r["description"], "profile": r["profile"],
                   "source": r.get("source", ""), "vector": vector_from_dict(r["params"])}
            for name, r in load_preset_files().items() if r["controller"] == "fuzzy"}


# Presets, the first one the default (the dashboard opens on it). helitune_de is our own
# well-posed optimum on the paper model; paper_mpso and paper_pso are Table 2's two parameter
# sets as printed, inputs to try (not expected outputs: docs/MODEL.md, "Step size").
PRESETS: dict[str, dict[str, Any]] = _fuzzy_presets()
DEFAULT_PRESET = next(iter(PRESETS))


def get_preset(name: str) -> np.ndarray:
    """A copy of a named fuzzy preset's vector."""
    if name not in PRESETS:
        raise ParameterError("preset", f"unknown preset {name!r}; valid: {sorted(PRESETS)}")
    return PRESETS[name]["vector"].copy()


def bounds_table() -> list[dict[str, Any]]:
    """JSON-ready description of each parameter: name, group, both bound sets."""
    group_of = {n: g for g, names in PARAM_GROUPS.items() for n in names}
    return [
        {"name": n, "group": group_of[n], "table4": TABLE4_BOUNDS[i].tolist(),
         "wide": WIDE_BOUNDS[i].tolist(), "limits": VALUE_LIMITS[i].tolist()}
        for i, n in enumerate(PARAM_NAMES)
    ]
