"""The dashboard in headless Chromium against the real backend: jobs, live convergence,
cancel, tuning with re-simulation, API errors shown inline, comparison, 3D, keyboard, layout.

Every test fails on a console error or an uncaught exception (the `page` fixture), except for
the HTTP statuses a test provokes on purpose (`console.allow`).
"""

from __future__ import annotations

import json
import statistics

import pytest

from dashboard_support import (ARTIFACTS, SHORT, create_job, create_job_as_browser, open_dashboard, points_seen,
                               record_points, screenshot, wait_job, wait_until)

pytestmark = pytest.mark.browser

TABS = ("optimize", "tune", "compare", "viewer", "campaign")


def fill_job_form(page, *, algorithm="pso", iterations=30, population=8, seed=3, t_final=2.0, label=None):
    page.select_option("#f-algorithm", algorithm)
    page.fill("#f-iterations", str(iterations))
    page.fill("#f-population", str(population))
    page.fill("#f-seed", str(seed))
    if label:
        page.fill("#f-label", label)
    if not page.locator("#job-options-details").evaluate("d => d.open"):
        page.click("#job-options-details > summary")
    page.fill("#job-opt-t_final", str(t_final))


def submitted_job_id(page) -> int:
    text = page.wait_for_function(
        "() => (/Job #(\\d+) submitted/.exec(document.querySelector('#job-form-status').textContent) || [])[1]")
    return int(text.json_value())


def chart_points(page, selector="#conv-chart") -> int:
    return int(page.locator(selector).get_attribute("data-points") or 0)


# ---------------------------------------------------------------------------------- Optimize

def test_start_a_job_watch_it_converge_and_finish(page, api):
    open_dashboard(page)
    # Record every redraw of the chart: the points must arrive while the job runs.
    record_points(page, "#conv-chart")
    iterations = 40
    fill_job_form(page, iterations=iterations, population=10, label="browser test")
    page.click("#start-job")
    job_id = submitted_job_id(page)
    row = page.locator(f"#job-row-{job_id}")
    row.wait_for()
    assert row.locator("input[type=checkbox]").is_checked(), "a new job is overlaid on the chart"
    page.wait_for_selector(f"#job-row-{job_id}[data-status=completed]", timeout=120_000)
    page.wait_for_function(f"() => Number(document.querySelector('#conv-chart').dataset.points) >= {iterations}")
    seen = points_seen(page)
    assert len(set(seen)) >= 2, f"the chart should grow while the job runs, saw {seen}"
    assert chart_points(page) == iterations
    # The chart is log-scale and holds the job's best RMSE per iteration.
    trace = page.evaluate("() => { const gd = document.querySelector('#conv-chart');"
                          " return {type: gd.layout.yaxis.type, y: gd.data[0].y}; }")
    assert trace["type"] == "log"
    history = api.get(f"api/jobs/{job_id}/history").json()
    assert trace["y"] == pytest.approx([h["best_cost"] for h in history])
    assert all(b <= a for a, b in zip(trace["y"], trace["y"][1:])), "best RMSE never increases"
    # Status as text, progress as a percentage, the best RMSE in the table.
    assert "completed" in row.locator("td").nth(3).inner_text()
    assert "100 %" in row.locator(".progress-text").inner_text()
    job = api.get(f"api/jobs/{job_id}").json()
    assert float(row.locator("td").nth(5).inner_text()) == pytest.approx(job["best_cost"], rel=1e-3)
    screenshot(page, "optimize")


def test_job_running_at_page_open_is_picked_up_and_can_be_cancelled(page, api):
    job = create_job_as_browser(page, iterations=2000, population=10, label="long running")
    wait_until(lambda: api.get(f"api/jobs/{job['id']}").json()["status"] == "running", 60, "the job to run")
    open_dashboard(page)
    row = page.locator(f"#job-row-{job['id']}")
    row.wait_for()
    assert row.locator("input[type=checkbox]").is_checked(), "a running job is overlaid at page open"
    page.wait_for_function("() => Number(document.querySelector('#conv-chart').dataset.points) > 0")
    before = chart_points(page)
    page.wait_for_function(f"() => Number(document.querySelector('#conv-chart').dataset.points) > {before}")
    row.get_by_role("button", name=f"Cancel job {job['id']}").click()
    try:
        page.wait_for_selector(f"#job-row-{job['id']}[data-status=cancelled]", timeout=60_000)
    except Exception as exc:  # say where it stuck: the API's view, the page's status line
        api_status = api.get(f"api/jobs/{job['id']}").json()["status"]
        raise AssertionError(f"row not cancelled; API status {api_status}, "
                             f"page: {page.inner_text('#jobs-status')!r}") from exc
    assert "cancelled" in row.locator("td").nth(3).inner_text()
    assert row.get_by_role("button", name=f"Cancel job {job['id']}").is_hidden()
    assert api.get(f"api/jobs/{job['id']}").json()["status"] == "cancelled"
    # A late reply with an older view (a DELETE's "running, cancel requested" that overtook the
    # stream's "cancelled") must not bring the ended job back to life.
    stale = {**api.get(f"api/jobs/{job['id']}").json(), "status": "running", "iteration": 1}
    page.evaluate("async (job) => (await import('./js/store.js')).putJob(job)", stale)
    page.wait_for_timeout(200)
    assert page.get_attribute(f"#job-row-{job['id']}", "data-status") == "cancelled"


def test_a_job_another_client_submitted_is_not_the_pages_to_cancel(page, api, console):
    """A script's job: the page's Cancel is refused (403) with the reason, and the job runs on."""
    console.allow(r"status of 403")
    job = create_job(api, iterations=2000, population=10, label="a script's job")
    try:
        open_dashboard(page)
        page.locator(f"#job-row-{job['id']}").get_by_role("button", name=f"Cancel job {job['id']}").click()
        page.wait_for_function("(id) => document.querySelector('#jobs-status').textContent.includes("
                               "`Could not cancel job #${id}`)", arg=job["id"])
        assert "submitted by another client" in page.inner_text("#jobs-status")
        assert api.get(f"api/jobs/{job['id']}").json()["cancel_requested"] is False
    finally:
        assert api.delete(f"api/jobs/{job['id']}").status_code == 200


def test_bad_values_are_named_all_at_once_and_each_once(page, api, console):
    console.allow(r"status of 422")
    open_dashboard(page)
    before = api.get("api/jobs").json()["total"]
    fill_job_form(page, population=1)
    page.fill("#f-hp-w0", "7")
    page.fill("#f-iterations", "")
    page.focus("#f-iterations")
    page.keyboard.type("1e")  # not a number: an error, never another value
    posted = []
    page.on("request", lambda r: posted.append(r.url) if r.method == "POST" and r.url.endswith("/api/jobs") else None)
    page.click("#start-job")
    page.wait_for_selector("#job-form-errors:not([hidden])")
    # every field's problem in the same round, hyperparameters included; each field named once
    w0 = next(hp for hp in next(a for a in api.get("api/algorithms").json() if a["name"] == "pso")["hyperparameters"]
              if hp["name"] == "w0")
    assert "not a number" in page.inner_text("#err-iterations")
    assert "at least" in page.inner_text("#err-population")
    assert f"at most {w0['high']:g}" in page.inner_text("#f-hp-w0-err")
    summary = page.locator("#job-form-errors li").all_inner_texts()
    for field in ("iterations", "population", "hyperparameters.w0"):
        lines = [line for line in summary if line.startswith(f"{field}:")]
        assert len(lines) == 1 and lines[0].count(f"{field.split('.')[-1]}:") == 1, summary
    for selector in ("#err-iterations", "#err-population", "#f-hp-w0-err"):
        assert ":" not in page.inner_text(selector).split(" ")[0], "the message under a field does not repeat it"
    assert page.get_attribute("#f-population", "aria-invalid") == "true"
    assert not posted and api.get("api/jobs").json()["total"] == before, "nothing was sent or stored"
    # Fixing a field clears its message.
    page.fill("#f-population", "8")
    assert page.inner_text("#err-population") == ""
    # What only the service can judge (the work of the whole job) comes back inline, named once.
    page.fill("#f-hp-w0", "0.9")
    page.fill("#f-iterations", "2000")
    page.fill("#f-population", "200")
    page.fill("#job-opt-t_final", "120")
    body = page.evaluate("window.__heli.modules.optimize.body()")
    response = api.post("api/jobs", json=body)
    assert response.status_code == 422, response.text
    expected = {tuple(d["loc"][1:]): d["msg"] for d in response.json()["detail"]}
    page.click("#start-job")
    page.wait_for_function("() => document.querySelector('#job-form-errors li')")
    summary = page.locator("#job-form-errors li").all_inner_texts()
    assert sorted(summary) == sorted(expected.values())
    field = next(iter(expected))[0]
    assert page.inner_text(f"#err-{field}") == expected[(field,)].removeprefix(f"{field}: ")
    assert api.get("api/jobs").json()["total"] == before

    # Tune: a value beyond the limits goes to the API, whose message shows under the parameter.
    page.click("#tab-tune")
    page.wait_for_function("() => window.__heliTiming.draws >= 1")
    api_msg = api.post("api/simulate", json={"params": {**page.evaluate("window.__heli.modules.tune.params"),
                                                      "K_eps": 5000}, "options": dict(SHORT)}).json()
    page.fill("#p-num-K_eps", "5000")
    page.wait_for_selector("#p-err-K_eps:not(:empty)")
    message = page.inner_text("#p-err-K_eps")
    assert "K_eps" in message and "1000" in message
    assert any(d["msg"] in message for d in api_msg["detail"])
    assert "failed" in page.inner_text("#tune-status")
    page.fill("#p-num-K_eps", "50")
    page.wait_for_function("() => document.querySelector('#p-err-K_eps').textContent === ''")


# ---------------------------------------------------------------------------------- Tune

def slider_latency(page, name: str, what: str, steps: int = 12) -> dict:
    """Move a slider `steps` times by the keyboard, each after the last redraw; print the page's
    own timing (median total and its parts) and keep it in test-artifacts."""
    slider = page.locator(f"#p-slider-{name}")
    page.evaluate("window.__heliTiming.samples.length = 0")
    for _ in range(steps):
        draws = page.evaluate("window.__heliTiming.draws")
        slider.focus()
        page.keyboard.press("ArrowRight")
        page.wait_for_function(f"() => window.__heliTiming.draws > {draws}")
    samples = page.evaluate("window.__heliTiming.samples")
    report = {key: round(statistics.median(s[key] for s in samples), 1) for key in ("total", "debounce", "fetch", "draw")}
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    slug = what.replace(" ", "_").replace(",", "")
    (ARTIFACTS / f"slider_latency_{slug}.json").write_text(json.dumps({"median_ms": report, "samples": samples}, indent=1))
    print(f"\nslider -> redraw ({what}): median {report['total']} ms over {len(samples)} changes "
          f"(debounce {report['debounce']}, simulate request(s) {report['fetch']}, Plotly.react {report['draw']})")
    return report


def test_tune_change_resimulates_and_redraws(page, api):
    open_dashboard(page, "tune")
    page.wait_for_function("() => window.__heliTiming.draws >= 1")
    groups = page.locator("#param-groups fieldset legend").all_inner_texts()
    assert len(groups) == 5 and groups[1].startswith("Γ_ε = Γ_ψ")
    assert page.locator("#param-groups input[type=range]").count() == 25
    assert page.locator("#param-groups input[type=number]").count() == 25

    def state():
        return page.evaluate("""() => ({
            rmse: document.querySelector('#metrics .metric-rmse').textContent,
            iacs: document.querySelector('#metrics .metric-iacs').textContent,
            y: document.querySelector('#tune-plot').data[3].y.slice(0, 400),
            draws: window.__heliTiming.draws,
        })""")

    # Slider -> redraw latency from the page's default (the first preset), measured in the page
    # (window.__heliTiming); reported, not asserted (the machine is shared).
    initial = state()
    start = float(page.input_value("#p-num-K_eps"))
    report = slider_latency(page, "K_eps", "fuzzy alone")
    # 12 steps of 0.1, the first one snapping    # 12 steps of 0.1, the first one snapping to the slider's 0.1 grid
    assert start + 1.1 - 1e-9 <= float(page.input_value("#p-num-K_eps")) <= start + 1.2 + 1e-9
    moved = state()
    assert moved["rmse"] != initial["rmse"] and moved["y"] != initial["y"], "the slider changed plot and RMSE"

    # The number box drives the slider, the plot and the metrics too.
    first = moved
    page.fill("#p-num-K_eps", "20")
    page.wait_for_function(f"() => window.__heliTiming.draws > {first['draws']}")
    second = state()
    assert second["rmse"] != first["rmse"] and second["y"] != first["y"]
    assert page.input_value("#p-slider-K_eps") == "20"

    # The PID baseline overlay and a scenario switch.
    page.check("#t-pid")
    page.wait_for_selector("#metrics tr[data-source=pid]")
    nominal = page.inner_text("#metrics tr[data-source=a] .metric-rmse")
    draws = page.evaluate("window.__heliTiming.draws")
    page.select_option("#t-scenario", "disturbance")
    page.wait_for_function(f"() => window.__heliTiming.draws > {draws}")
    assert page.inner_text("#metrics tr[data-source=a] .metric-rmse") != nominal
    names = page.evaluate("[...new Set(document.querySelector('#tune-plot').data.map(t => t.legendgroup))]")
    assert set(names) == {"ref", "a", "pid"}
    page.select_option("#t-scenario", "nominal")
    page.wait_for_function(f"() => window.__heliTiming.draws > {draws + 1}")
    # With the PID and a pinned set B overlaid: the same slider loop, reported.
    draws = page.evaluate("window.__heliTiming.draws")
    page.click("#t-snapshot")
    page.wait_for_selector("#metrics tr[data-source=b]")
    page.wait_for_function(f"() => window.__heliTiming.draws > {draws}")
    slider_latency(page, "K_psi", "PID and B overlays")
    screenshot(page, "tune")


def test_tune_load_preset_job_and_json_and_save(page, api, tmp_path):
    job = wait_job(api, create_job(api, algorithm="de", iterations=5, population=6)["id"])
    open_dashboard(page)
    # From a finished job's best: the job row's Tune button opens it in the Tune tab.
    page.get_by_role("button", name=f"Open job {job['id']}'s best in Tune").click()
    page.wait_for_selector("#panel-tune:not([hidden])")
    page.wait_for_function(f"() => document.querySelector('#t-source').textContent.includes('job #{job['id']}')")
    page.wait_for_function("() => window.__heliTiming.draws >= 1")
    assert page.input_value("#t-job") == str(job["id"])
    assert float(page.input_value("#p-num-K_psi")) == pytest.approx(job["best_params"]["K_psi"])
    # Save to JSON, edit, load back.
    with page.expect_download() as info:
        page.click("#t-save")
    saved = json.loads(open(info.value.path()).read())
    assert set(saved["params"]) == set(job["best_params"])
    saved["params"]["K_theta"] = 12.5
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(saved))
    page.set_input_files("#t-file", str(path))
    page.wait_for_function("() => document.querySelector('#p-num-K_theta').value === '12.5'")
    # A malformed file is refused with a message naming the problem.
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"K_eps": 1.0, "bogus": 2}))
    page.set_input_files("#t-file", str(bad))
    page.wait_for_selector("#tune-errors:not([hidden])")
    text = page.inner_text("#tune-errors")
    assert "missing parameters" in text and "bogus" in text
    # A second parameter set for comparison.
    page.select_option("#t-compare", "preset:paper_pso")
    page.wait_for_selector("#metrics tr[data-source=b]")


# ---------------------------------------------------------------------------------- Compare, 3D

def test_compare_tab_tables_and_curves(page, api):
    for algorithm in ("pso", "ga"):
        wait_job(api, create_job(api, algorithm=algorithm, iterations=6, population=6)["id"])
    open_dashboard(page, "compare")
    page.wait_for_selector("#compare-table")
    rows = page.locator("#compare-table tbody tr")
    labels = rows.locator("th").all_inner_texts()
    assert {"PSO", "GA (real-coded)"} <= set(labels)
    page.wait_for_function("() => Number(document.querySelector('#c-chart').dataset.traces) >= 2")
    assert page.evaluate("document.querySelector('#c-chart').layout.yaxis.type") == "log"
    campaign = page.locator("#c-campaign")
    campaign.locator("p:not(.loading), table, h3").first.wait_for()
    screenshot(page, "compare")
    # Deselecting every job empties the table.
    page.click("#c-none")
    assert "Select finished jobs" in page.inner_text("#c-table")


def test_show_in_3d_embeds_the_viewer_with_the_tune_run(page, api):
    open_dashboard(page, "tune")
    page.wait_for_function("() => window.__heliTiming.draws >= 1")
    page.check("#t-pid")
    page.wait_for_selector("#metrics tr[data-source=pid]")
    page.click("#t-3d")
    page.wait_for_selector("#panel-viewer:not([hidden])")
    page.wait_for_function("() => document.querySelector('#viewer-status').textContent.startsWith('Showing')")
    assert "with comparison" in page.inner_text("#viewer-status")
    frame = page.locator("#viewer-frame")
    status = api.get("api/viewer").json()
    assert frame.get_attribute("src").rstrip("/") == status["url"].rstrip("/")
    assert status["loaded"] and len(status["helicopters"]) == 2
    assert {h["controller"] for h in status["helicopters"]} == {"fuzzy", "pid"}
    page.frame_locator("#viewer-frame").locator("canvas").first.wait_for(state="attached", timeout=60_000)
    wait_until(lambda: api.get("api/viewer").json()["clients"] >= 1, 30, "the iframe to connect to viser")
    viser = next(f for f in page.frames if f.url.startswith(status["url"]))  # viser adds ?websocket=
    # viser warns about software WebGL in a toast; keep it out of the screenshot.
    viser.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
    page.wait_for_timeout(1500)
    screenshot(page, "3d")


def test_viewer_unavailable_is_shown_as_such(page, console):
    console.allow(r"status of 503")
    page.route("**/api/viewer", lambda route: route.fulfill(
        status=503, content_type="application/json",
        body=json.dumps({"detail": "the 3D viewer is disabled (HELITUNE_VIEWER_ENABLED)"})))
    open_dashboard(page, "3d")
    page.wait_for_selector("#viewer-unavailable")
    assert "disabled" in page.inner_text("#viewer-status")
    assert page.locator("#v-send").is_disabled()
    assert page.locator("#viewer-frame").count() == 0


# ---------------------------------------------------------------------------------- usability

def test_an_unreachable_api_shows_an_error_with_retry(page, console):
    console.allow(r"status of 500")
    page.route("**/api/algorithms", lambda route: route.fulfill(
        status=500, content_type="application/json", body=json.dumps({"detail": "database is locked"})))
    page.goto(page.base)
    banner = page.locator("#global-error")
    banner.wait_for()
    assert "database is locked" in banner.inner_text()
    assert banner.get_by_role("button", name="Retry").is_visible()
    assert page.get_attribute("#global-error", "role") == "alert"
    page.unroute("**/api/algorithms")
    banner.get_by_role("button", name="Retry").click()
    page.wait_for_selector("body[data-ready=true]")
    assert banner.is_hidden()


def test_keyboard_focus_order_and_tabs(page):
    open_dashboard(page)
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.className") == "skip-link"
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.id") == "tab-optimize"
    order = []
    for _ in range(12):
        page.keyboard.press("Tab")
        order.append(page.evaluate("document.activeElement.id"))
    assert order == ["theme-toggle", "f-algorithm", "f-iterations", "f-population", "f-seed", "f-profile",
                     "f-bound-policy", "f-label", "f-scenario", "f-robust", "f-effort-weight",
                     "f-step-check"]  # the cost fields in their fieldset; aggregate and tolerance: off until switched
    # Arrow keys move between tabs (WAI-ARIA tabs pattern); the hash follows.
    page.focus("#tab-optimize")
    page.keyboard.press("ArrowRight")
    assert page.evaluate("document.activeElement.id") == "tab-tune"
    assert page.locator("#panel-tune").is_visible() and page.url.endswith("#/tune")
    page.keyboard.press("End")
    assert page.evaluate("document.activeElement.id") == "tab-campaign"
    page.keyboard.press("Home")
    assert page.locator("#panel-optimize").is_visible()
    # Visible focus: the focused control gets an outline.
    page.keyboard.press("Tab")
    outline = page.evaluate("getComputedStyle(document.activeElement).outlineStyle")
    assert outline != "none"


@pytest.mark.parametrize("size", [(1280, 800), (1366, 768), (1024, 700)])
def test_every_tab_fits_the_screen(page, size):
    page.set_viewport_size({"width": size[0], "height": size[1]})
    open_dashboard(page)
    for tab in TABS:
        page.click(f"#tab-{tab}")
        page.wait_for_selector(f"#panel-{tab}:not([hidden])")
        overflow = page.evaluate("document.documentElement.scrollWidth - window.innerWidth")
        assert overflow <= 0, f"{tab} scrolls sideways by {overflow}px at {size}"
    if size == (1366, 768):
        page.click("#tab-tune")
        page.wait_for_function("() => window.__heliTiming.draws >= 1")
        screenshot(page, "tune-1366x768")


def test_tune_robustness_sweep_draws_every_draw_and_says_what_the_api_says(page, api):
    open_dashboard(page, "tune")
    page.wait_for_function("() => window.__heliTiming.draws >= 1")
    page.select_option("#t-profile", "rig")
    page.click("#tune-options-details > summary")
    page.fill("#tune-opt-t_final", "2")
    page.locator("#tune-opt-t_final").dispatch_event("change")
    page.wait_for_function("() => window.__heli.modules.tune.options.values().t_final === 2")
    page.click("#t-robustness")
    page.wait_for_function("() => document.querySelector('#t-robustness-summary').textContent.startsWith('Bounded in')",
                           timeout=120_000)
    tune = page.evaluate("""() => { const t = window.__heli.modules.tune; const c = t.context();
                                    return {params: t.params, scenario: c.scenario, profile: c.profile,
                                            options: c.options}; }""")
    want = api.post("api/robustness", json={**tune, "controller": "fuzzy", "draws": 50, "seed": 0}).json()
    bounded = sum(d["bounded"] for d in want["draws"])
    assert page.inner_text("#t-robustness-summary").startswith(f"Bounded in {bounded} of 50 draws")
    # what is drawn: one marker per draw, in the bounded and the diverged traces
    drawn = page.evaluate("""() => [...document.querySelectorAll('#t-robustness-plot .scatterlayer .trace')]
                                   .map((t) => t.querySelectorAll('.points path').length)""")
    assert sum(drawn) == 50 and drawn[0] == bounded, drawn
    screenshot(page, "tune-robustness")
