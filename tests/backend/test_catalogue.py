"""The catalogue is heli_core's registries as they are; the dashboard and the docs are served."""

from __future__ import annotations

from heli_core.decision import PARAM_NAMES, PRESETS, bounds_table
from heli_core.optimize import REGISTRY, SOLVERS
from heli_core.options import OPTION_SPECS
from heli_core.pid import PID_PRESETS
from heli_core.scenarios import SCENARIOS


def test_algorithms_are_the_registry(client):
    listed = client.http.get("/api/algorithms").json()
    assert [{k: v for k, v in a.items() if k not in ("race_safe", "race_rule")} for a in listed] == \
        [info.to_dict() for info in REGISTRY.values()]
    # whether each races, as its solver class says: ga and ica do not (their decisions read losing costs)
    assert {a["name"]: a["race_safe"] for a in listed} == {name: cls.race_safe for name, cls in SOLVERS.items()}
    assert not any(a["race_safe"] for a in listed if a["name"] in ("ga", "ica"))
    assert all(a["race_rule"] == SOLVERS[a["name"]].race_rule for a in listed)


def test_presets_name_every_parameter(client):
    presets = client.http.get("/api/presets").json()
    assert [p["name"] for p in presets["fuzzy"]] == list(PRESETS)
    assert all(list(p["params"]) == list(PARAM_NAMES) for p in presets["fuzzy"])
    assert [p["name"] for p in presets["pid"]] == list(PID_PRESETS)
    assert presets["parameters"] == bounds_table()


def test_scenarios_and_options(client):
    assert client.http.get("/api/scenarios").json() == [s.to_dict() for s in SCENARIOS.values()]
    assert client.http.get("/api/options").json() == [spec.to_dict() for spec in OPTION_SPECS]


def test_dashboard_plotly_and_openapi_are_served(client):
    assert "HeliTune test" in client.http.get("/").text
    plotly = client.http.get("/vendor/plotly.min.js")
    assert plotly.status_code == 200 and plotly.headers["content-type"].startswith("text/javascript")
    assert len(plotly.content) > 1_000_000
    assert client.http.get("/docs").status_code == 200
    spec = client.http.get("/openapi.json").json()
    for path in ("/api/jobs", "/api/jobs/{job_id}", "/api/jobs/{job_id}/history", "/api/simulate",
                 "/api/algorithms", "/api/presets", "/api/profiles", "/api/scenarios", "/api/options", "/api/health"):
        assert path in spec["paths"], path
    schemas = spec["components"]["schemas"]
    assert schemas["JobCreate"]["examples"] and schemas["SimulateRequest"]["examples"]
    for path, operations in spec["paths"].items():
        for method, operation in operations.items():
            assert operation.get("summary"), (method, path)
