"""Issue 28 items 2 and 10: a hyperparameter left empty or typed as text is refused in the form
like every other field (its own message, nothing sent), and every message the dashboard shows for
a refused request reads in the app's words ("iterations: must be at least 1, got 0"), naming the
field and the limit, never pydantic's ("Input should be greater than or equal to 1", "Field
required", "List should have at least 1 item after validation, not 0").

Real server under its real CSP and Chromium (conftest.py)."""

from __future__ import annotations

import pytest

from dashboard_support import open_dashboard
from test_dashboard import fill_job_form

pytestmark = pytest.mark.browser

PYDANTIC = ("Input should", "Field required", "List should", "after validation", "Extra inputs")


def posts_to_jobs(page) -> list[str]:
    posted: list[str] = []
    page.on("request", lambda r: posted.append(r.url) if r.method == "POST" and r.url.endswith("/api/jobs") else None)
    return posted


@pytest.mark.parametrize("typed", ["", "abc"])
def test_an_empty_or_unreadable_hyperparameter_is_refused_and_nothing_is_sent(page, api, typed):
    open_dashboard(page)
    before = api.get("api/jobs").json()["total"]
    fill_job_form(page)
    posted = posts_to_jobs(page)
    page.fill("#f-hp-w0", "")
    page.focus("#f-hp-w0")
    page.keyboard.type(typed)  # Chromium's number box keeps no letters: "abc" leaves it empty
    page.click("#start-job")
    page.wait_for_selector("#job-form-errors:not([hidden])")
    message = page.inner_text("#f-hp-w0-err")
    assert "enter a number" in message and "default" in message, message
    assert page.get_attribute("#f-hp-w0", "aria-invalid") == "true"
    summary = page.locator("#job-form-errors li").all_inner_texts()
    assert any(line.startswith("hyperparameters.w0: ") for line in summary), summary
    assert posted == [] and api.get("api/jobs").json()["total"] == before, "nothing was submitted"


def test_an_empty_required_field_is_refused_in_the_form_in_the_apps_words(page, api):
    open_dashboard(page)
    before = api.get("api/jobs").json()["total"]
    fill_job_form(page)
    posted = posts_to_jobs(page)
    page.fill("#f-iterations", "")
    page.click("#start-job")
    page.wait_for_selector("#job-form-errors:not([hidden])")
    assert page.inner_text("#err-iterations").startswith("required; enter a whole number")
    shown = page.inner_text("#job-form-errors")
    assert not any(p in shown for p in PYDANTIC), shown
    assert posted == [] and api.get("api/jobs").json()["total"] == before


REFUSED = """async ([path, body]) => {
    const { api } = await import('./js/api.js');
    try { await api.post(path, body); return null; }
    catch (err) { return { message: err.message, fields: err.fields.map((f) => [f.field.join('.'), f.msg]) }; }
}"""


@pytest.mark.parametrize(("path", "body", "want"), [
    ("api/jobs", {"algorithm": "pso", "iterations": 0, "population": 8, "seed": -1},
     {"iterations": "iterations: must be at least 1, got 0", "seed": "seed: must be at least 0, got -1"}),
    ("api/jobs", {"algorithm": "pso"},
     {"iterations": "iterations: required; enter a value", "population": "population: required; enter a value"}),
    ("api/jobs", {"algorithm": "pso", "iterations": "abc", "population": 8},
     {"iterations": 'iterations: must be a whole number, got "abc"'}),
    ("api/jobs", {"algorithm": "pso", "iterations": 5, "population": 8, "cost": {"effort_weight": -0.5}},
     {"cost.effort_weight": "cost.effort_weight: must be at least 0, got -0.5"}),
    ("api/simulate", {"preset": "paper_mpso", "points": 1}, {"points": "points: must be at least 2, got 1"}),
])
def test_the_services_refusals_read_in_the_apps_words(page, console, path, body, want):
    console.allow(r"status of 422")
    open_dashboard(page)
    refused = page.evaluate(REFUSED, [path, body])
    assert refused is not None, "the service refused"
    fields = dict(refused["fields"])
    for field, text in want.items():
        assert fields.get(field) == text, refused
    assert not any(p in refused["message"] for p in PYDANTIC), refused["message"]


def test_an_empty_list_is_named_with_its_limit(page, console, api):
    console.allow(r"status of 422")
    open_dashboard(page)
    refused = page.evaluate(REFUSED, ["api/campaigns", {"algorithms": [], "runs": 0, "iterations": 5, "population": 8}])
    assert refused is not None
    fields = dict(refused["fields"])
    assert fields.get("algorithms", "").startswith("algorithms: needs at least 1 item"), refused
    assert fields.get("runs") == "runs: must be at least 1, got 0", refused
    assert not any(p in refused["message"] for p in PYDANTIC), refused["message"]
