"""Issue 15 in Chromium: cards that hold their charts, legends and tables at three sizes; deep
links and the back button; the jobs table's sort and filter; curves after a reload; the theme;
no glyph that needs a font; axe-core on every tab; gzip and caching of the static files.

Real server and browser (conftest.py); jobs are tiny (2 s closed loops)."""

from __future__ import annotations

import json
import re

import pytest

from dashboard_support import REPO, create_job, create_job_as_browser, open_dashboard, screenshot, wait_job

pytestmark = pytest.mark.browser

SIZES = [(1440, 900), (1024, 700), (390, 844)]
AXE = REPO / "tests" / "frontend" / "axe" / "node_modules" / "axe-core" / "axe.min.js"

# What must stay inside its card: every chart, its legend and axis titles, tables' scroll boxes,
# headings, the primary button; the sticky actions column inside its table's scroll box; an empty
# state never over a heading; no table wider than its card unless it scrolls in a box.
CARD_CHECK = """() => {
  const problems = [];
  const shown = (el) => el.getClientRects().length > 0 && getComputedStyle(el).visibility !== 'hidden'
    && !el.closest('[hidden]');
  const inside = (r, c) => r.left >= c.left - 1 && r.right <= c.right + 1 && r.top >= c.top - 1 && r.bottom <= c.bottom + 1;
  const name = (el) => el.id ? '#' + el.id : el.tagName.toLowerCase() + '.' + [...el.classList].join('.');
  const scrolls = (el) => { for (let p = el.parentElement; p; p = p.parentElement) {
      const o = getComputedStyle(p).overflowX; if (o === 'auto' || o === 'scroll') return true; } return false; };
  for (const card of document.querySelectorAll('main .card')) {
    if (!shown(card)) continue;
    const c = card.getBoundingClientRect();
    const sel = '.chart, .js-plotly-plot .legend, .js-plotly-plot .xtitle, .js-plotly-plot .ytitle, '
      + '.js-plotly-plot .main-svg, .table-wrap, h2, button.primary, .chart-empty';
    for (const el of card.querySelectorAll(sel)) {
      if (!shown(el)) continue;
      const r = el.getBoundingClientRect();
      if (r.width === 0 && r.height === 0) continue;
      if (!inside(r, c)) problems.push(`${name(el)} leaves ${name(card)}: ${JSON.stringify([r.left, r.top, r.right, r.bottom].map(Math.round))} vs ${JSON.stringify([c.left, c.top, c.right, c.bottom].map(Math.round))}`);
    }
    for (const wrap of card.querySelectorAll('.table-wrap')) {
      const w = wrap.getBoundingClientRect();
      for (const cell of wrap.querySelectorAll('.sticky-end')) {
        const r = cell.getBoundingClientRect();
        if (shown(cell) && r.width && (r.left < w.left - 1 || r.right > w.right + 1)) problems.push(`actions column of ${name(wrap)} out of view`);
      }
    }
    for (const table of card.querySelectorAll('table')) {
      const r = table.getBoundingClientRect();
      if (shown(table) && !scrolls(table) && (r.left < c.left - 1 || r.right > c.right + 1)) problems.push(`${name(table)} wider than ${name(card)}`);
    }
    for (const empty of card.querySelectorAll('.chart-empty')) {
      if (!shown(empty)) continue;
      const e = empty.getBoundingClientRect();
      for (const head of card.querySelectorAll('h2, h3')) {
        const hr = head.getBoundingClientRect();
        if (e.left < hr.right && hr.left < e.right && e.top < hr.bottom && hr.top < e.bottom) problems.push(`${name(empty)} over a heading`);
      }
    }
  }
  const sideways = document.documentElement.scrollWidth - window.innerWidth;
  if (sideways > 0) problems.push(`the page scrolls sideways by ${sideways}px`);
  return problems;
}"""


@pytest.fixture(scope="module")
def finished(api):
    """Two finished jobs of different algorithms, with labels."""
    jobs = [create_job(api, algorithm=a, iterations=6, population=6, label=f"layout {a}") for a in ("pso", "ga")]
    return [wait_job(api, j["id"]) for j in jobs]


def settle_tune(page):
    page.wait_for_function("() => { const t = window.__heli.modules.tune;"
                           " return t.shown && !t.inFlight && !t.dirty && !t.settlePending && window.__heliTiming.draws >= 1; }")


def check_cards(page, where: str) -> None:
    page.wait_for_timeout(250)  # one resize observer round
    problems = page.evaluate(CARD_CHECK)
    assert not problems, f"{where}: " + "; ".join(problems)


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_charts_legends_and_tables_stay_in_their_cards(page, finished, size):
    page.set_viewport_size({"width": size[0], "height": size[1]})
    open_dashboard(page)
    for job in finished:
        box = page.locator(f"#show-job-{job['id']}")
        if not box.is_checked():
            box.check()
    page.wait_for_function("() => Number(document.querySelector('#conv-chart').dataset.traces) >= 2")
    page.wait_for_function("() => Number(document.querySelector('#conv-chart').dataset.points) >= 12")
    if size == (1024, 700):  # the first thing to do is in view without scrolling
        button = page.locator("#start-job").bounding_box()
        assert 0 <= button["y"] and button["y"] + button["height"] <= size[1], button
    check_cards(page, f"optimize {size}")
    screenshot(page, f"optimize-{size[0]}x{size[1]}")
    page.click("#tab-tune")
    settle_tune(page)
    page.check("#t-pid")
    page.click("#t-snapshot")
    page.wait_for_selector("#metrics tr[data-source=b]")
    page.wait_for_selector("#metrics tr[data-source=pid]")
    settle_tune(page)
    check_cards(page, f"tune with PID and B {size}")
    screenshot(page, f"tune-{size[0]}x{size[1]}")
    page.click("#tab-compare")
    page.wait_for_selector("#compare-table")
    check_cards(page, f"compare {size}")
    page.click("#c-none")
    page.wait_for_selector("#c-chart-empty:not([hidden])")
    check_cards(page, f"compare, nothing selected {size}")
    screenshot(page, f"compare-empty-{size[0]}x{size[1]}")
    page.click("#tab-viewer")
    check_cards(page, f"3D {size}")


def test_convergence_ticks_are_whole_iterations(page, finished):
    open_dashboard(page, f"/jobs/{finished[0]['id']}")
    page.wait_for_function("() => Number(document.querySelector('#conv-chart').dataset.points) >= 6")
    ticks = page.locator("#conv-chart .xtick text").all_text_contents()
    assert ticks and all(re.fullmatch(r"\d+", t) for t in ticks), ticks


def test_deep_links_open_what_they_name_and_back_walks_them(page, finished):
    first, second = finished
    open_dashboard(page, f"/jobs/{second['id']}")
    row = page.locator(f"#job-row-{second['id']}")
    row.wait_for()
    assert "current" in row.get_attribute("class") and page.is_checked(f"#show-job-{second['id']}")
    # a link to a job's best in Tune, on another scenario than the job's
    page.goto(page.base + f"#/tune?job={first['id']}&scenario=disturbance")
    page.wait_for_selector("#panel-tune:not([hidden])")
    page.wait_for_function(f"() => document.querySelector('#t-source').textContent.includes(\"job #{first['id']}'s best\")")
    assert page.input_value("#t-scenario") == "disturbance"
    assert float(page.input_value("#p-num-K_eps")) == pytest.approx(first["best_params"]["K_eps"])
    settle_tune(page)
    page.goto(page.base + f"#/compare?jobs={first['id']}")
    page.wait_for_selector("#panel-compare:not([hidden])")
    page.wait_for_selector(f"#c-job-{second['id']}")
    assert page.is_checked(f"#c-job-{first['id']}") and not page.is_checked(f"#c-job-{second['id']}")
    page.wait_for_function("() => Number(document.querySelector('#c-chart').dataset.traces) === 1")
    # ticking a job rewrites the link (no new history entry per tick)
    page.check(f"#c-job-{second['id']}")
    ids = sorted([first["id"], second["id"]])
    page.wait_for_function(f"() => location.hash === '#/compare?jobs={ids[0]},{ids[1]}'")
    # the back button walks the links: Tune, then the job
    page.go_back()
    page.wait_for_selector("#panel-tune:not([hidden])")
    assert page.input_value("#t-scenario") == "disturbance"
    page.go_back()
    page.wait_for_selector("#panel-optimize:not([hidden])")
    assert "current" in page.get_attribute(f"#job-row-{second['id']}", "class")
    # a tab click is a step too
    page.click("#tab-compare")
    page.wait_for_selector("#panel-compare:not([hidden])")
    page.go_back()
    page.wait_for_selector("#panel-optimize:not([hidden])")


def test_a_link_to_a_missing_job_says_so(page, console):
    console.allow(r"status of 404")
    open_dashboard(page, "/jobs/987654")
    page.wait_for_function("() => document.querySelector('#jobs-status').textContent.includes('#987654 does not exist')")


def test_jobs_table_sorts_by_every_column_and_filters(page, api, finished):
    open_dashboard(page)
    page.wait_for_selector(f"#job-row-{finished[1]['id']}")

    def column(index):
        return [r.strip() for r in page.locator("#jobs-body tr").evaluate_all(
            f"rows => rows.map(r => r.children[{index}].innerText)")]

    def numbers(values):
        return [float(v.split()[0]) for v in values if v.split() and v.split()[0] not in ("—",)]

    page.click("#jobs-table th[data-sort=best] button")
    assert page.get_attribute("#jobs-table th[data-sort=best]", "aria-sort") == "descending"
    best = numbers(column(5))
    assert best == sorted(best, reverse=True) and len(best) >= 2
    page.click("#jobs-table th[data-sort=best] button")
    assert page.get_attribute("#jobs-table th[data-sort=best]", "aria-sort") == "ascending"
    best = numbers(column(5))
    assert best == sorted(best)
    page.click("#jobs-table th[data-sort=id] button")
    ids = [int(v) for v in column(1)]
    page.click("#jobs-table th[data-sort=id] button")
    assert [int(v) for v in column(1)] == sorted(ids, reverse=ids == sorted(ids))
    for key, index in (("title", 2), ("status", 3), ("progress", 4), ("elapsed", 6)):
        page.click(f"#jobs-table th[data-sort={key}] button")
        assert page.get_attribute(f"#jobs-table th[data-sort={key}]", "aria-sort") in ("ascending", "descending")
        assert len(column(index)) == len(ids)
    page.click("#jobs-table th[data-sort=id] button")
    page.click("#jobs-table th[data-sort=title] button")  # a new key starts ascending (text)
    titles = [t.lower() for t in column(2)]
    assert titles == sorted(titles)
    page.click("#jobs-table th[data-sort=title] button")
    assert [t.lower() for t in column(2)] == sorted(titles, reverse=True)
    # filters: status, algorithm, label
    page.select_option("#jobs-filter-algorithm", "ga")
    rows = page.locator("#jobs-body tr[data-job-id]")
    jobs = {j["id"]: j for j in api.get("api/jobs?limit=200").json()["items"]}
    shown = [int(i) for i in rows.evaluate_all("rows => rows.map(r => r.dataset.jobId)")]
    assert shown and all(jobs[i]["request"]["algorithm"] == "ga" for i in shown)
    page.select_option("#jobs-filter-algorithm", "")
    page.select_option("#jobs-filter-status", "completed")
    shown = [int(i) for i in rows.evaluate_all("rows => rows.map(r => r.dataset.jobId)")]
    assert shown and all(jobs[i]["status"] == "completed" for i in shown)
    page.fill("#jobs-filter-label", "layout pso")
    shown = [int(i) for i in rows.evaluate_all("rows => rows.map(r => r.dataset.jobId)")]
    assert shown == [finished[0]["id"]] or (finished[0]["id"] in shown and all("layout pso" in (jobs[i]["label"] or "") for i in shown))
    page.fill("#jobs-filter-label", "no such label at all")
    assert "No job matches" in page.inner_text("#jobs-body")


def test_chart_curves_come_back_after_a_reload(page, finished):
    open_dashboard(page)
    for box in page.locator("#jobs-body input[type=checkbox]").all():
        box.uncheck()
    page.check(f"#show-job-{finished[0]['id']}")
    page.wait_for_function("() => Number(document.querySelector('#conv-chart').dataset.points) === 6")
    page.reload()
    page.wait_for_selector("body[data-ready=true]")
    page.wait_for_function("() => Number(document.querySelector('#conv-chart').dataset.traces) === 1")
    page.wait_for_function("() => Number(document.querySelector('#conv-chart').dataset.points) === 6")
    assert page.is_checked(f"#show-job-{finished[0]['id']}")


def test_status_lines_follow_the_job(page, api):
    open_dashboard(page)
    page.select_option("#f-algorithm", "pso")
    page.fill("#f-iterations", "5")
    page.fill("#f-population", "6")
    page.click("#job-options-details > summary")
    page.fill("#job-opt-t_final", "2")
    page.click("#start-job")
    page.wait_for_function("() => /Job #\\d+ submitted: completed, best RMSE [0-9.e+-]+ rad\\./"
                           ".test(document.querySelector('#job-form-status').textContent)", timeout=90_000)
    long = create_job_as_browser(page, iterations=2000, population=10)
    page.wait_for_selector(f"#job-row-{long['id']}")
    page.get_by_role("button", name=f"Cancel job {long['id']}").click()
    page.wait_for_function(f"() => document.querySelector('#jobs-status').textContent === 'Job #{long['id']} cancelled.'",
                           timeout=60_000)


def test_unparsable_number_in_tune_is_an_error_not_another_value(page):
    open_dashboard(page, "tune")
    settle_tune(page)
    before = page.evaluate("window.__heli.modules.tune.params.K_eps")
    page.fill("#p-num-K_eps", "")
    page.focus("#p-num-K_eps")
    page.keyboard.type("1e")
    page.wait_for_timeout(600)  # any simulation in flight has answered
    assert "not a number" in page.inner_text("#p-err-K_eps")
    assert page.get_attribute("#p-num-K_eps", "aria-invalid") == "true"
    assert page.evaluate("window.__heli.modules.tune.params.K_eps") in (before, 1)
    assert "not a number" in page.inner_text("#tune-status")


def test_labels_say_what_they_show(page, finished):
    job = finished[0]
    open_dashboard(page, f"/tune?job={job['id']}")
    page.wait_for_function(f"() => document.querySelector('#t-source').textContent.includes(\"job #{job['id']}'s best\")")
    settle_tune(page)
    legend = page.inner_text("#metrics tr[data-source=a] th")
    assert legend.strip() == f"Fuzzy: job #{job['id']}'s best"
    page.locator("#p-slider-K_eps").focus()
    page.keyboard.press("ArrowRight")
    page.wait_for_function("() => document.querySelector('#metrics tr[data-source=a] th').textContent.includes('edited')")
    settle_tune(page)
    legend = page.inner_text("#metrics tr[data-source=a] th")
    assert "RMSE" not in legend, "the legend names the source, the current RMSE is in its own column"
    assert page.evaluate("window.__heli.modules.tune.snapshot().label") == f"job #{job['id']}'s best, edited"
    # model options: readable labels with units from /api/options, RMSE with its unit
    page.click("#tune-options-details > summary")
    assert page.inner_text("label[for=tune-opt-t_final]") == "Final time T [s]"
    assert "[rad]" in page.inner_text("#metrics thead")


def test_dark_theme_follows_the_system_and_the_toggle(browser, base_url):
    context = browser.new_context(viewport={"width": 1280, "height": 800}, color_scheme="dark")
    page = context.new_page()
    try:
        page.goto(base_url + "#/optimize")
        page.wait_for_selector("body[data-ready=true]")
        assert page.get_attribute("html", "data-theme") == "dark"
        bg = page.evaluate("getComputedStyle(document.body).backgroundColor")
        paper = page.evaluate("document.querySelector('#conv-chart')._fullLayout.paper_bgcolor")
        card = page.evaluate("getComputedStyle(document.querySelector('.card')).backgroundColor")
        assert luminance(bg) < 0.2 and luminance(card) < 0.25 and luminance(paper) < 0.25
        page.click("#theme-toggle")
        assert page.get_attribute("html", "data-theme") == "light"
        page.wait_for_function("() => document.querySelector('#conv-chart')._fullLayout.paper_bgcolor !== %s" % json.dumps(paper))
        assert luminance(page.evaluate("document.querySelector('#conv-chart')._fullLayout.paper_bgcolor")) > 0.8
        page.reload()
        page.wait_for_selector("body[data-ready=true]")
        assert page.get_attribute("html", "data-theme") == "light", "the choice is kept"
        assert page.get_attribute("#theme-toggle", "aria-pressed") == "false"
    finally:
        context.close()


def luminance(css: str) -> float:
    """0..1 brightness of rgb(...)/rgba(...)/#rrggbb."""
    if css.startswith("#"):
        r, g, b = (int(css[i:i + 2], 16) for i in (1, 3, 5))
    else:
        r, g, b = (float(v) for v in re.findall(r"[\d.]+", css)[:3])
    return (0.2126 * r + 0.7152 * g + 0.0722 * b) / 255


# characters a system font may lack: misc technical, symbols, dingbats, arrows beyond the basic ones, emoji
NEEDS_A_FONT = re.compile("[\u2300-\u27bf\u2b00-\u2bff\U0001f000-\U0001ffff]")


def test_no_glyph_needs_a_font_the_page_does_not_ship(page, finished):
    open_dashboard(page)
    for tab in ("optimize", "tune", "compare", "viewer"):
        page.click(f"#tab-{tab}")
        page.wait_for_timeout(300)
        text = page.evaluate("""() => document.body.innerText + [...document.querySelectorAll('*')].map(el => {
            const s = getComputedStyle(el, '::before').content; return s && s !== 'none' ? s : ''; }).join('')""")
        assert not NEEDS_A_FONT.findall(text), f"{tab}: {sorted(set(NEEDS_A_FONT.findall(text)))}"


@pytest.fixture(scope="module")
def cancelled(api):
    """A cancelled job, so that the jobs table shows that status's colour too."""
    job = create_job(api, iterations=400, population=8, label="layout cancelled")
    assert api.delete(f"api/jobs/{job['id']}").status_code == 200
    return wait_job(api, job["id"])


@pytest.mark.parametrize("theme", ["light", "dark"])
def test_axe_finds_no_serious_violation_on_any_tab(page, finished, cancelled, theme):
    """Both themes, with completed and cancelled jobs listed: a contrast that holds on white can
    fail on the dark background (the cancelled status's grey did)."""
    assert AXE.exists(), f"{AXE} is missing: run `make setup` (npm ci in tests/frontend/axe)"
    assert cancelled["status"] == "cancelled"
    open_dashboard(page)
    page.wait_for_selector(".status-cancelled")
    if page.get_attribute("html", "data-theme") != theme:
        page.click("#theme-toggle")
    assert page.get_attribute("html", "data-theme") == theme
    page.check(f"#show-job-{finished[0]['id']}")
    for tab in ("optimize", "tune", "compare", "viewer"):
        page.click(f"#tab-{tab}")
        if tab == "tune":
            settle_tune(page)
        page.wait_for_timeout(500)
        page.evaluate(AXE.read_text())  # evaluated by the devtools protocol: the page's CSP forbids inline scripts
        result = page.evaluate("""async () => {
            const r = await axe.run(document, {exclude: [['#viewer-frame']]});
            return r.violations.filter(v => v.impact === 'serious' || v.impact === 'critical')
              .map(v => `${v.id} (${v.impact}): ${v.nodes.slice(0, 3).map(n => n.target.join(' ')).join(', ')}`);
        }""")
        assert not result, f"{theme} theme, {tab}: " + "; ".join(result)


def test_static_files_are_gzipped_and_plotly_is_cached(api):
    for path in ("vendor/plotly.min.js", "app.js", "style.css", ""):
        response = api.get(path, headers={"accept-encoding": "gzip"})
        assert response.status_code == 200
        assert response.headers.get("content-encoding") == "gzip", path
    plotly = api.get("vendor/plotly.min.js", headers={"accept-encoding": "gzip"})
    max_age = int(re.search(r"max-age=(\d+)", plotly.headers["cache-control"]).group(1))
    assert max_age >= 7 * 24 * 3600 and "public" in plotly.headers["cache-control"]
    assert len(plotly.content) > 3 * plotly.num_bytes_downloaded, "decoded size vs gzipped size"
    # the API is left as it is
    assert api.get("api/scenarios", headers={"accept-encoding": "gzip"}).headers.get("content-encoding") is None


def test_a_second_browser_does_not_silently_replace_the_first_ones_scene(browser, base_url):
    """The service pushes every load on /ws/jobs: a browser whose run was replaced says so at once,
    on another tab (where no poll runs: only the push can tell) and on the 3D tab (where the 3 s
    poll is the fallback). Two loads within one second used to look like one (docs/TESTING.md)."""
    pages = []
    contexts = [browser.new_context(viewport={"width": 1280, "height": 800}) for _ in range(2)]
    replaced = "() => document.querySelector('#viewer-status').textContent.includes('Another browser replaced')"
    showing = "() => document.querySelector('#viewer-status').textContent.startsWith('Showing')"

    # The embedded viser page is not what this test is about (tests/viewer covers it) and is the
    # heaviest thing a page can hold: its bundle runs on the dashboard's own main thread (same
    # origin) and its WebGL on SwiftShader, on the CPU. Two of them on a loaded 2-core machine
    # starved the pages past any wait (tools/browser_soak.sh; docs/TESTING.md), so here the frame
    # gets an empty page; the loads, the status lines and the push are the real service's.
    for context in contexts:
        context.route(re.compile(r".*/viewer/(\?.*)?$"), lambda route: route.fulfill(
            status=200, content_type="text/html", body="<!doctype html><title>3D view (not loaded here)</title>"))
    try:
        for context in contexts:
            pg = context.new_page()
            pg.set_default_timeout(60_000)
            pg.goto(base_url + "#/tune")
            pg.wait_for_selector("body[data-ready=true]")
            pg.wait_for_function("() => window.__heliTiming.draws >= 1")
            pages.append(pg)
        first, second = pages
        # Clicks go only to a page on the Tune tab (on the 3D tab a page can be slow to take input).
        first.click("#t-3d")
        first.wait_for_function(showing)
        first.evaluate("location.hash = '#/tune'")  # its 3D tab's poll stops
        first.wait_for_selector("#panel-viewer", state="hidden")
        second.click("#t-3d")
        second.wait_for_function(showing)
        names = [pg.evaluate("sessionStorage.getItem('helitune.viewerTab')") for pg in pages]
        assert names[0] != names[1]
        assert f"replaced the run {names[0]} loaded at" in second.inner_text("#viewer-status")
        # polled on a timer: a page behind may draw no animation frame
        first.wait_for_function(replaced, polling=200)
        assert f"loaded by {names[1]}" in first.evaluate("document.querySelector('#viewer-status').textContent")
        assert not second.evaluate(replaced)
        # the other way round, the replaced browser on the 3D tab
        first.click("#t-3d")
        first.wait_for_function(showing)
        assert f"replaced the run {names[1]} loaded at" in first.inner_text("#viewer-status")
        second.wait_for_function(replaced, polling=200)
        assert f"loaded by {names[0]}" in second.evaluate("document.querySelector('#viewer-status').textContent")
    finally:
        for context in contexts:
            context.close()


def test_a_jobs_analysis_views_and_exports(page, api, finished):
    job = finished[0]
    data = api.get(f"api/jobs/{job['id']}/evaluations").json()
    open_dashboard(page, f"/jobs/{job['id']}")
    page.wait_for_selector("#analysis-card:not([hidden])")
    page.wait_for_function("() => document.querySelector('#analysis-parcoords').dataset.lines")
    figure = page.evaluate("() => { const gd = document.querySelector('#analysis-parcoords');"
                           " return {axes: gd.dataset.axes.split(','), lines: Number(gd.dataset.lines)}; }")
    assert len(figure["axes"]) == 7 and figure["axes"][-1] == "RMSE [rad]"  # six parameters by importance, the cost
    assert set(figure["axes"][:-1]) <= set(data["parameters"]) and figure["lines"] == min(150, data["stored"]) > 0
    # slice: cost against the chosen parameter
    page.select_option("#analysis-slice-param", "K_theta")
    page.wait_for_function("() => document.querySelector('#analysis-slice').layout.xaxis.title.text === 'K_theta'")
    xs = page.evaluate("document.querySelector('#analysis-slice').data[0].x")
    k = data["parameters"].index("K_theta")
    assert xs == pytest.approx([p[k] for p in data["params"]])
    # importance from the service, one bar per parameter, the largest on top
    page.wait_for_function("() => Number(document.querySelector('#analysis-importance').dataset.bars) === 25")
    bars = page.evaluate("document.querySelector('#analysis-importance').data[0].x")
    assert bars == sorted(bars) and sum(bars) == pytest.approx(1.0)
    assert "permutation" in page.inner_text("#analysis-importance-note")
    check_cards(page, "the analysis card")
    # exports: CSV and JSON of the history and the evaluations, through the page's own links
    links = page.locator("#analysis-exports a")
    assert links.count() == 4
    csv_href = page.get_attribute("#analysis-exports a:has-text('evaluations CSV')", "href")
    text = page.evaluate("async (href) => (await fetch(href)).text()", csv_href)
    assert text.splitlines()[0].split(",")[:4] == ["iteration", "cost", "raced", data["parameters"][0]]
    assert len(text.strip().splitlines()) == data["stored"] + 1
    screenshot(page, "analysis")
    # leaving the job hides the card
    page.click("#analysis-close")
    page.wait_for_selector("#analysis-card", state="hidden")


def test_a_new_tab_registers_its_own_routes(page):
    """What the campaign tab (issue 14) does: a tab button and a panel, registerTab and route."""
    open_dashboard(page)
    page.evaluate("""async () => {
        const { registerTab, route } = await import('./js/router.js');
        const button = document.createElement('button');
        Object.assign(button, { id: 'tab-demo', textContent: 'Demo' });
        button.setAttribute('role', 'tab'); button.dataset.tab = 'demo';
        document.querySelector('#tablist').append(button);
        const panel = document.createElement('section');
        Object.assign(panel, { id: 'panel-demo', hidden: true, textContent: 'demo panel' });
        panel.setAttribute('role', 'tabpanel');
        document.querySelector('main').append(panel);
        window.__demo = { shown: 0, opened: [] };
        registerTab('demo', { onShow() { window.__demo.shown += 1; } }, '/demos');
        route('/demos/:id', 'demo', ({ id }) => window.__demo.opened.push(id));
    }""")
    page.click("#tab-demo")
    page.wait_for_selector("#panel-demo:not([hidden])")
    assert page.url.endswith("#/demos") and page.evaluate("window.__demo.shown") == 1
    page.goto(page.base + "#/demos/7")
    page.wait_for_function("() => window.__demo.opened.includes('7')")
    page.goto(page.base + "#/compare")
    page.wait_for_selector("#panel-compare:not([hidden])")
    page.go_back()
    page.wait_for_selector("#panel-demo:not([hidden])")
    page.wait_for_function("() => window.__demo.opened.length === 2")
