"""Helpers of the dashboard's browser tests (fixtures are in conftest.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from request_support import nest_cost

REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "test-artifacts" / "frontend"
VIEWPORT = {"width": 1280, "height": 800}
# Tiny jobs: a 2 s closed loop makes each iteration a few milliseconds.
SHORT = {"t_final": 2.0}


def _load_backend_support():
    """tests/backend/conftest.py (LiveServer, make_settings, wait_until, ...), under its own name."""
    path = REPO / "tests" / "backend" / "conftest.py"
    spec = importlib.util.spec_from_file_location("helitune_backend_test_support", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


backend_support = _load_backend_support()
wait_until = backend_support.wait_until  # (predicate, timeout, what, interval=0.02); raises on timeout


def free_port() -> int:
    with backend_support.free_socket() as sock:
        return sock.getsockname()[1]


def open_dashboard(page, tab: str = "") -> None:
    page.goto(page.base + (f"#{tab}" if tab else ""))
    page.wait_for_selector("body[data-ready=true]")


def record_points(page, selector: str) -> None:
    """Keep every value the element's data-points takes (a chart's redraws) in window.__pointsSeen."""
    page.evaluate("""(selector) => {
        window.__pointsSeen = [];
        const el = document.querySelector(selector);
        new MutationObserver(() => window.__pointsSeen.push(Number(el.dataset.points)))
            .observe(el, {attributes: true, attributeFilter: ['data-points']});
    }""", selector)


def points_seen(page) -> list[int]:
    """The nonzero values recorded since record_points."""
    return [n for n in page.evaluate("window.__pointsSeen") if n > 0]


def screenshot(page, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    return path


def create_job(api, **overrides) -> dict:
    body = {"algorithm": "pso", "iterations": 20, "population": 8, "seed": 1, "options": dict(SHORT)}
    body.update(overrides)
    response = api.post("api/jobs", json=nest_cost(body))
    assert response.status_code == 201, response.text
    return response.json()


def create_job_as_browser(page, **overrides) -> dict:
    """Submit as the page's browser (its helitune_client cookie), so the page may cancel it: a job
    is its submitter's (docs/RELIABILITY.md, "Who may do what"); `create_job(api)` is a script's."""
    if not any(c["name"] == "helitune_client" for c in page.context.cookies()):
        assert page.request.get(page.base).ok  # the dashboard page hands out the browser's client id
    body = {"algorithm": "pso", "iterations": 20, "population": 8, "seed": 1, "options": dict(SHORT)}
    body.update(overrides)
    response = page.request.post(page.base + "api/jobs", data=nest_cost(body))
    assert response.status == 201, response.text()
    return response.json()


def wait_job(api, job_id: int, statuses=("completed", "failed", "cancelled", "interrupted"), timeout=90.0) -> dict:
    return wait_until(lambda: (j := api.get(f"api/jobs/{job_id}").json())["status"] in statuses and j,
                      timeout, f"job {job_id} to reach {statuses}", interval=0.2)
