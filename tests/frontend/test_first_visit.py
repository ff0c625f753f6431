"""Issue 28, first visit, in Chromium: a short "what this is and what to do first" panel that can be
dismissed (remembered in localStorage), and empty states that say what to do, whole at 390 px.

The module's own server starts with no job: the tests that need none run first."""

from __future__ import annotations

import pytest

from dashboard_support import create_job, open_dashboard, wait_job

pytestmark = pytest.mark.browser

# The text of an element, clipped by nothing: its characters' boxes inside the element's, every
# ancestor that clips (overflow other than visible) and the screen's width; no sideways overflow.
CLIPPED = """(selector) => {
  const el = document.querySelector(selector);
  const range = document.createRange();
  range.selectNodeContents(el);
  const problems = [];
  const text = [...range.getClientRects()].filter((r) => r.width > 0);
  if (!text.length) return ['no text drawn'];
  const boxes = [el.getBoundingClientRect()];
  for (let p = el.parentElement; p; p = p.parentElement) {
    const s = getComputedStyle(p);
    if (s.overflowX !== 'visible' || s.overflowY !== 'visible') boxes.push(p.getBoundingClientRect());
  }
  boxes.push({left: 0, top: -1e9, right: window.innerWidth, bottom: 1e9});
  for (const r of text) for (const b of boxes) {
    if (r.left < b.left - 1 || r.right > b.right + 1 || r.top < b.top - 1 || r.bottom > b.bottom + 1)
      problems.push(`text at ${[r.left, r.right, r.top, r.bottom].map(Math.round)} outside ${[b.left, b.right, b.top, b.bottom].map(Math.round)}`);
  }
  if (el.scrollWidth > el.clientWidth + 1) problems.push(`scrollWidth ${el.scrollWidth} > clientWidth ${el.clientWidth}`);
  return problems;
}"""


def test_a_first_visit_explains_what_this_is_until_dismissed(page, api):
    assert api.get("api/jobs").json()["total"] == 0, "this module's tests need an empty service"
    open_dashboard(page)
    intro = page.locator("#intro")
    intro.wait_for()
    text = intro.inner_text()
    assert "Start a job" in text and "Tune" in text and "Campaign" in text, text
    # above the jobs (wide: the right column's top; the form beside it)
    jobs_card = page.locator(".jobs-card").bounding_box()
    box = intro.bounding_box()
    assert box["y"] + box["height"] <= jobs_card["y"] + 1
    page.click("#intro-dismiss")
    assert intro.is_hidden()
    assert page.evaluate("document.activeElement.id") == "f-algorithm"
    page.reload()
    page.wait_for_selector("body[data-ready=true]")
    assert intro.is_hidden(), "the dismissal is remembered"
    assert page.evaluate("localStorage.getItem('helitune.introDismissed')") == "1"


@pytest.mark.parametrize("size", [(390, 844), (1024, 700), (1440, 900)], ids=lambda s: f"{s[0]}x{s[1]}")
def test_empty_states_say_what_to_do_and_are_whole(page, api, size):
    assert api.get("api/jobs").json()["total"] == 0
    page.set_viewport_size({"width": size[0], "height": size[1]})
    open_dashboard(page)
    # at 390 px the intro comes first of all, then the form (its Start job in view)
    if size[0] == 390:
        intro = page.locator("#intro").bounding_box()
        form = page.locator("#job-form").bounding_box()
        assert intro["y"] < form["y"]
    empty = "#jobs-body tr.empty td"
    page.wait_for_function(f"() => document.querySelector('{empty}').textContent.startsWith('No jobs yet')")
    page.locator(empty).scroll_into_view_if_needed()
    problems = page.evaluate(CLIPPED, empty)
    assert not problems, f"jobs table's empty state at {size}: {problems}"
    # the chart's empty line says how to get jobs (there are none to select)
    conv = page.inner_text("#conv-empty")
    assert "Start an optimization" in conv and "Select jobs" not in conv, conv
    page.locator("#conv-empty").scroll_into_view_if_needed()
    assert not page.evaluate(CLIPPED, "#conv-empty"), page.evaluate(CLIPPED, "#conv-empty")
    page.click("#tab-compare")
    page.wait_for_selector("#c-jobs p")
    assert "Optimize" in page.inner_text("#c-jobs")
    assert "Optimize tab" in page.inner_text("#c-chart-empty")
    assert not page.evaluate(CLIPPED, "#c-chart-empty"), page.evaluate(CLIPPED, "#c-chart-empty")
    page.click("#tab-campaign")
    page.wait_for_selector("#cp-empty:not([hidden])")
    assert "Launch a campaign" in page.inner_text("#cp-empty")


def test_with_jobs_the_chart_says_to_tick_one(page, api):
    job = wait_job(api, create_job(api, iterations=3, population=4)["id"])
    open_dashboard(page)
    page.wait_for_selector(f"#job-row-{job['id']}")
    page.wait_for_function("() => document.querySelector('#conv-empty').dataset.jobs === '1'")
    if page.is_checked(f"#show-job-{job['id']}"):
        page.uncheck(f"#show-job-{job['id']}")
    page.wait_for_selector("#conv-empty:not([hidden])")
    assert "Tick Show on a job" in page.inner_text("#conv-empty")
