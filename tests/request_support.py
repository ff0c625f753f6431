"""Request bodies as the API takes them, for tests that write a job's cost fields flat."""

from __future__ import annotations

from heli_core.cost import COST_FIELD_NAMES


def nest_cost(body: dict) -> dict:
    """A request with its cost fields (heli_core.cost) moved into its `cost` object, as the API takes them."""
    cost = {k: body.pop(k) for k in list(body) if k in COST_FIELD_NAMES}
    return body | ({"cost": body.get("cost", {}) | cost} if cost else {})
