"""schemathesis against the live service's own OpenAPI document: its CLI (`st run`, every
check, positive and negative data, the examples, coverage and fuzzing phases), zero failures.

Positive-data acceptance means a schema-valid request must not be refused with 400/422;
negative-data rejection the reverse; unsupported methods must get 405 with Allow; ignored_auth
that the token is really required. The server runs with a token, the 3D viewer, and small job
limits (the schema says them: limits come from the Settings), so generated jobs stay cheap. The
rules JSON Schema cannot state are the only bodies filtered out (schemathesis_hooks.py).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.frontend.dashboard_support import free_port

from .conftest import TOKEN, serve

ROOT = Path(__file__).resolve().parents[2]
REPORT_DIR = ROOT / "test-artifacts" / "reliability"
MAX_EXAMPLES = int(os.environ.get("HELITUNE_SCHEMATHESIS_EXAMPLES", "20"))
MAX_TIME = int(os.environ.get("HELITUNE_SCHEMATHESIS_SECONDS", "120"))


@pytest.fixture(scope="module")
def contract_server(tmp_path_factory):
    yield from serve(tmp_path_factory, "schemathesis", bearer=TOKEN, workers=1, token=TOKEN, max_iterations=5,
                     max_population=10, max_queued=100_000, client_max_active_campaigns=100_000, viewer_enabled=True,
                     max_campaign_cpu_hours=1e12,  # the CPU bound: test_campaigns.py tests it
                     viser_port=free_port(), max_robustness_draws=5)


def test_the_service_keeps_its_openapi_contract(contract_server, tmp_path):
    REPORT_DIR.mkdir(parents=True, exist_ok=True)
    report = REPORT_DIR / "schemathesis.json"
    st = Path(sys.executable).with_name("st")
    env = os.environ | {"SCHEMATHESIS_HOOKS": "tests.reliability.schemathesis_hooks",
                        "PYTHONPATH": str(ROOT), "NO_COLOR": "1"}
    done = subprocess.run(
        [str(st), "run", contract_server.client.base + "/openapi.json", "--checks", "all",
         "-H", f"Authorization: Bearer {TOKEN}", "--max-examples", str(MAX_EXAMPLES), "--seed", "13",
         "--max-time", str(MAX_TIME), "--workers", "2", "--phases", "examples,coverage,fuzzing",
         "--request-timeout", "60", "--report", "ndjson", "--report-ndjson-path", str(report.with_suffix(".ndjson")),
         "--no-color"],
        env=env, capture_output=True, text=True, timeout=MAX_TIME + 300, cwd=tmp_path)
    (REPORT_DIR / "schemathesis.txt").write_text(done.stdout + done.stderr)
    assert done.returncode == 0, done.stdout[-6000:] + done.stderr[-2000:]
    assert "generated" in done.stdout  # it really ran
    print(done.stdout[-1500:])
