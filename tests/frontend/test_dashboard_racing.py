"""The dashboard tells a bound from a cost: a racing job's population mean is labelled a lower bound
where it counts a raced candidate (legend, "≥" hover text, open triangles), a job that did not race
says nothing of the kind, and the job's page says how many evaluations were raced."""

from __future__ import annotations

import pytest

from dashboard_support import create_job, open_dashboard, screenshot, wait_job

pytestmark = pytest.mark.browser

SIZE = {"iterations": 4, "population": 12, "seed": 2}


def _chart_traces(page) -> list[dict]:
    return page.evaluate("""() => document.querySelector('#conv-chart').data.map((t) => ({
        name: t.name, visible: t.visible, text: t.text || null, y: t.y,
        symbols: Array.isArray(t.marker?.symbol) ? t.marker.symbol : null}))""")


def test_the_convergence_chart_labels_a_mean_that_is_a_lower_bound(page, api):
    racing = wait_job(api, create_job(api, **SIZE, label="racing pso")["id"])
    plain = wait_job(api, create_job(api, **SIZE, racing=False, label="exact pso")["id"])
    history = api.get(f"api/jobs/{racing['id']}/history").json()
    assert racing["nraced"] > 0 and any(h["mean_is_bound"] for h in history)
    open_dashboard(page, f"/jobs/{racing['id']}")
    page.check(f"#show-job-{plain['id']}")
    bounds = sum(h["mean_is_bound"] for h in history)
    page.wait_for_function(f"() => Number(document.querySelector('#conv-chart').dataset.boundMeans) === {bounds}"
                           f" && Number(document.querySelector('#conv-chart').dataset.traces) >= 2")
    traces = {t["name"]: t for t in _chart_traces(page)}
    mean = traces[f"#{racing['id']} population mean (lower bound where raced)"]
    assert mean["visible"] == "legendonly" and mean["y"] == [h["mean_cost"] for h in history]
    for text, symbol, item in zip(mean["text"], mean["symbols"], history):
        if item["mean_is_bound"]:
            assert text.startswith("≥ ") and text.endswith(f"(lower bound: {item['raced']} raced)") and \
                symbol == "triangle-up-open"
        else:
            assert "≥" not in text and symbol == "circle-open"
    exact = traces[f"#{plain['id']} population mean"]  # no bound, no such words
    assert not any("≥" in t for t in exact["text"])
    # the legend names it; a click draws it
    entry = page.locator("#conv-chart .legend .traces", has=page.locator(
        ".legendtext", has_text=f"#{racing['id']} population mean (lower bound"))
    entry.evaluate("(el) => el.scrollIntoView({block: 'center'})")  # not under the sticky top bar
    entry.locator(".legendtoggle").click()
    page.wait_for_function("(name) => document.querySelector('#conv-chart').data"
                           ".find((t) => t.name === name).visible === true", arg=mean["name"])
    screenshot(page, "racing-mean")
    # the job's page says it raced, and how much
    line = page.locator("#analysis-racing")
    page.wait_for_function("() => document.querySelector('#analysis-racing').dataset.racing === 'on'")
    assert f"{racing['nraced']} of {racing['nfev']} evaluations stopped early" in line.inner_text()
    page.goto(page.base + f"#/jobs/{plain['id']}")
    page.wait_for_function("() => document.querySelector('#analysis-racing').dataset.racing === 'off'")
    assert "Racing off" in line.inner_text()
