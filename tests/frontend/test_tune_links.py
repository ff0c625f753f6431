"""Issue 28 item 5 (Tune): a link names what Tune shows and restores it exactly. The link's
profile and scenario win over what the job it names brings (`#/tune?job=1&scenario=disturbance&profile=rig`
opens job 1's best on the rig profile); changing the profile, scenario, preset or an overlay in
Tune writes the URL; opening that URL in a fresh page shows the same.

Real server under its real CSP and Chromium (conftest.py); the job is tiny (2 s closed loops)."""

from __future__ import annotations

from urllib.parse import parse_qs

import pytest

from dashboard_support import create_job, open_dashboard, wait_job
from test_profiles import draws, settle, wait_redraw

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def paper_job(api):
    job = create_job(api, profile="paper", iterations=3, population=4)
    job = wait_job(api, job["id"])
    assert job["status"] == "completed" and job["best_params"], job
    return job


def query(page) -> dict:
    hash_ = page.evaluate("location.hash")
    assert hash_.startswith("#/tune"), hash_
    return {k: v[0] for k, v in parse_qs(hash_.partition("?")[2]).items()}


def state(page) -> dict:
    return page.evaluate("""() => ({
        profile: document.querySelector('#t-profile').value,
        scenario: document.querySelector('#t-scenario').value,
        pid: document.querySelector('#t-pid').checked,
        compare: document.querySelector('#t-compare').value,
        ctx: window.__heli.modules.tune.context().profile,
        params: window.__heli.modules.tune.params,
    })""")


def test_the_links_profile_wins_over_the_jobs(page, api, paper_job):
    assert paper_job["request"]["profile"] == "paper"
    open_dashboard(page, f"/tune?job={paper_job['id']}&scenario=disturbance&profile=rig")
    page.wait_for_function(f"() => document.querySelector('#t-source').textContent.includes(\"job #{paper_job['id']}'s best\")")
    settle(page)
    got = state(page)
    assert got["profile"] == "rig" and got["ctx"] == "rig" and got["scenario"] == "disturbance", got
    assert got["params"] == pytest.approx(paper_job["best_params"])
    assert query(page) == {"job": str(paper_job["id"]), "profile": "rig", "scenario": "disturbance"}


def test_changes_in_tune_write_the_url_and_the_url_restores_them(page, browser, base_url, paper_job):
    open_dashboard(page, "/tune")
    page.wait_for_function("() => window.__heliTiming.draws >= 1")
    settle(page)
    presets = page.evaluate("[...document.querySelectorAll('#t-preset option')].map(o => o.value)")
    paper_preset = page.evaluate("(async () => (await (await fetch('api/presets')).json()).fuzzy"
                                 ".find(p => p.profile === 'paper').name)()")
    assert paper_preset in presets
    page.select_option("#t-preset", paper_preset)
    before = draws(page)
    page.click("#t-load-preset")
    wait_redraw(page, before)
    assert query(page)["preset"] == paper_preset and query(page)["profile"] == "paper"
    page.select_option("#t-profile", "rig")
    page.wait_for_function("() => location.hash.includes('profile=rig')")
    page.select_option("#t-scenario", "mass_1_1")
    page.wait_for_function("() => location.hash.includes('scenario=mass_1_1')")
    page.check("#t-pid")
    page.wait_for_function("() => location.hash.includes('pid=1')")
    other = next(p for p in presets if p != paper_preset)
    page.select_option("#t-compare", f"preset:{other}")
    page.wait_for_function(f"() => location.hash.includes('compare=preset')")
    settle(page)
    written = query(page)
    assert written == {"preset": paper_preset, "profile": "rig", "scenario": "mass_1_1", "pid": "1",
                       "compare": f"preset:{other}"}, written
    shown = state(page)
    link = page.evaluate("location.hash")

    fresh = browser.new_context(viewport={"width": 1280, "height": 800}).new_page()
    try:
        fresh.goto(base_url + link)
        fresh.wait_for_selector("body[data-ready=true]")
        fresh.wait_for_function("() => window.__heliTiming.draws >= 1 && document.querySelector('#metrics tr[data-source=b]')")
        settle(fresh)
        restored = state(fresh)
        assert restored == shown, (restored, shown)
        assert fresh.locator("#metrics tr[data-source=pid]").count() == 1
        assert query(fresh) == written
    finally:
        fresh.context.close()


def test_a_bad_link_value_is_named(page, console):
    open_dashboard(page, "/tune?profile=nonsense&preset=nope&compare=bogus")
    page.wait_for_selector("#tune-errors:not([hidden])")
    text = page.inner_text("#tune-errors")
    assert 'profile "nonsense"' in text and 'preset "nope"' in text and 'compare "bogus"' in text, text
