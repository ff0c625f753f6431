"""Issue 28 items 3 and 4 in Chromium: opening a job moves to its analysis (scrolled into view, focus
on its heading); #/campaigns/N opens that campaign and choosing one writes the link; an unknown
route says so with links to the tabs; the 3D tab has a link of its own (#/3d?preset=... or
#/3d?job=...) and a picker that writes it.

Real server and browser (conftest.py); jobs and campaigns are tiny (2 s closed loops)."""

from __future__ import annotations

import re

import pytest

from dashboard_support import SHORT, create_job, open_dashboard, wait_job, wait_until

pytestmark = pytest.mark.browser

FOCUSED_ON_ANALYSIS = """() => document.activeElement && document.activeElement.id === 'analysis-title'
  && document.querySelector('#analysis-title').textContent.includes('Job #')"""
CARD_IN_VIEW = """() => { const r = document.querySelector('#analysis-card').getBoundingClientRect();
  return r.top >= 0 && r.top < window.innerHeight / 2; }"""


@pytest.fixture(scope="module")
def finished(api):
    jobs = [create_job(api, algorithm=a, iterations=6, population=6, label=f"links {a}") for a in ("pso", "ga")]
    return [wait_job(api, j["id"]) for j in jobs]


@pytest.fixture(scope="module")
def campaigns(api, finished):
    ids = []
    for seed in (3, 4):
        body = {"algorithms": ["pso"], "runs": 1, "iterations": 3, "population": 4, "seed": seed, "options": SHORT,
                "label": f"links {seed}"}
        response = api.post("api/campaigns", json=body)
        assert response.status_code == 201, response.text
        ids.append(response.json()["id"])
    for cid in ids:
        wait_until(lambda cid=cid: api.get(f"api/campaigns/{cid}").json()["status"] == "completed", 120.0,
                   f"campaign {cid} to complete", interval=0.5)
    return ids


def stub_viewer_frame(page):
    """The embedded viser page is not what these tests are about (tests/viewer covers it): the frame
    gets an empty page; the loads and their status lines are the real service's."""
    page.context.route(re.compile(r".*/viewer/(\?.*)?$"), lambda route: route.fulfill(
        status=200, content_type="text/html", body="<!doctype html><title>3D view (not loaded here)</title>"))


def test_opening_a_job_scrolls_to_its_analysis_and_focuses_its_heading(page, finished):
    first, second = finished
    open_dashboard(page, f"/jobs/{first['id']}")
    page.wait_for_selector("#analysis-card:not([hidden])")
    page.wait_for_function(FOCUSED_ON_ANALYSIS)
    page.wait_for_function(CARD_IN_VIEW)
    assert f"Job #{first['id']}" in page.inner_text("#analysis-title")
    # a click on a job's number in the table does the same
    page.goto(page.base + "#/optimize")
    page.wait_for_selector("#analysis-card", state="hidden")
    page.evaluate("window.scrollTo(0, 0)")
    page.click(f"#job-row-{second['id']} a[href='#/jobs/{second['id']}']")
    page.wait_for_function(f"() => document.querySelector('#analysis-title').textContent.includes('Job #{second['id']}')")
    page.wait_for_function(FOCUSED_ON_ANALYSIS)
    page.wait_for_function(CARD_IN_VIEW)


def test_a_campaign_has_a_link_and_choosing_one_writes_it(page, campaigns, console):
    first, second = campaigns
    open_dashboard(page, f"/campaigns/{first}")
    page.wait_for_selector("#panel-campaign:not([hidden])")
    page.wait_for_selector(f"#cp-view[data-campaign-id='{first}']")
    assert page.input_value("#cp-select") == str(first)
    # choosing another writes its link, a step the back button walks
    page.select_option("#cp-select", str(second))
    page.wait_for_selector(f"#cp-view[data-campaign-id='{second}']")
    page.wait_for_function(f"() => location.hash === '#/campaigns/{second}'")
    page.go_back()
    page.wait_for_selector(f"#cp-view[data-campaign-id='{first}']")
    assert page.input_value("#cp-select") == str(first)
    # the tab's plain route shows a campaign and names it in the link
    page.goto(page.base + "#/optimize")
    page.click("#tab-campaign")
    page.wait_for_function("() => /^#\\/campaigns\\/\\d+$/.test(location.hash)")
    # a link to a campaign that does not exist says so
    console.allow(r"status of 404")
    page.goto(page.base + "#/campaigns/987654")
    page.wait_for_function("() => document.querySelector('#cp-status').textContent.includes('#987654 does not exist')")
    assert page.locator("#cp-view").is_hidden()


def test_an_unknown_route_says_so_with_links_to_the_tabs(page):
    open_dashboard(page, "/nonsense")
    page.wait_for_selector("#panel-notfound:not([hidden])")
    assert "nonsense" in page.inner_text("#notfound-text")
    assert page.evaluate("document.activeElement.id") == "notfound-title"
    for tab in ("optimize", "tune", "compare", "viewer", "campaign"):
        assert page.locator(f"#panel-{tab}").is_hidden(), f"{tab} shown under an unknown route"
    links = page.locator("#notfound-links a")
    hrefs = [links.nth(i).get_attribute("href") for i in range(links.count())]
    assert hrefs == ["#/optimize", "#/tune", "#/compare", "#/3d", "#/campaign"], hrefs
    page.click("#notfound-links a[href='#/compare']")
    page.wait_for_selector("#panel-compare:not([hidden])")
    assert page.locator("#panel-notfound").is_hidden()
    # the old links still work, and no hash at all is the first tab
    page.goto(page.base + "#tune")
    page.wait_for_selector("#panel-tune:not([hidden])")
    # the skip link moves the focus only (it used to be a route, "#main", that showed Optimize)
    page.focus(".skip-link")
    page.keyboard.press("Enter")
    assert page.evaluate("document.activeElement.id") == "main"
    assert page.locator("#panel-tune").is_visible() and page.locator("#panel-notfound").is_hidden()


def test_the_3d_tab_has_a_link_and_a_picker(page, api, finished):
    stub_viewer_frame(page)
    preset = api.get("api/presets").json()["fuzzy"][0]["name"]
    job = finished[1]
    open_dashboard(page, f"/3d?preset={preset}&scenario=disturbance")
    page.wait_for_selector("#panel-viewer:not([hidden])")
    page.wait_for_function(f"() => document.querySelector('#viewer-status').textContent.startsWith('Showing preset {preset} (disturbance')",
                           timeout=60_000)
    assert page.input_value("#v-source") == f"preset:{preset}" and page.input_value("#v-scenario") == "disturbance"
    # the picker: a job's best on another scenario, and the link names it
    page.select_option("#v-source", f"job:{job['id']}")
    page.select_option("#v-scenario", "nominal")
    page.click("#v-show")
    page.wait_for_function(f"() => document.querySelector('#viewer-status').textContent.startsWith(\"Showing job #{job['id']}'s best (nominal\")",
                           timeout=60_000)
    page.wait_for_function(f"() => location.hash === '#/3d?job={job['id']}&scenario=nominal'")
    # that link, opened afresh, restores the view
    page.reload()
    page.wait_for_selector("body[data-ready=true]")
    page.wait_for_function(f"() => document.querySelector('#viewer-status').textContent.startsWith(\"Showing job #{job['id']}'s best (nominal\")",
                           timeout=60_000)
    assert page.input_value("#v-source") == f"job:{job['id']}" and page.input_value("#v-scenario") == "nominal"
    # a campaign's "3D" (and Tune's "Show in 3D") records the source in the link too
    page.goto(page.base + f"#/3d?preset=no_such_preset")
    page.wait_for_function("() => document.querySelector('#viewer-status').textContent.includes('does not exist')")
