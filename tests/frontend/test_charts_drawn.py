"""Tests that look: every chart the dashboard draws, drawn, under the service's own CSP.

The server is the real app (conftest.py: create_app under uvicorn), whose pages carry
`script-src 'self'` without 'unsafe-eval'. Every page here registers a `securitypolicyviolation`
listener before any script runs, and a test fails on any violation. A chart counts as drawn when
Plotly has its traces (`gd._fullData`) and every visible trace holding data has a rendered SVG
path with a non-empty `d` in the plot area (a WebGL trace, blocked by the CSP, draws none: on the
main of issue 28 the job page's parallel coordinates and its `scattergl` slice plot fail here, as
both a violation and an empty plot).
"""

from __future__ import annotations

import math

import pytest

from dashboard_support import SHORT, create_job, wait_job, wait_until

pytestmark = pytest.mark.browser

LONG = int(__import__("os").environ.get("CHARTS_TIMEOUT_MS", 180_000))  # ms: two shared cores, other browser suites beside

# Before any script of the page: every CSP violation, kept for the test to read.
WATCH_CSP = """
window.__cspViolations = [];
document.addEventListener('securitypolicyviolation', (e) => {
  window.__cspViolations.push(`${e.violatedDirective} blocked ${e.blockedURI || '(inline)'} at ${e.sourceFile}:${e.lineNumber}`);
});
"""

# What Plotly drew for the chart `sel`: its traces, and those with a rendered path.
DRAWN = """(sel) => {
  const gd = document.querySelector(sel);
  if (!gd || !gd._fullData || !gd._fullLayout) return null;
  const hasData = (t) => ['x', 'y', 'values'].some((k) => Array.isArray(t[k]) && t[k].some((v) => v !== null && v !== undefined));
  const want = gd._fullData.filter((t) => t.visible === true && hasData(t)).map((t) => t.uid);
  const drawn = new Set();
  for (const group of gd.querySelectorAll('.main-svg g.trace')) {
    if (group.closest('.legend')) continue;
    const cd = group.__data__;
    const trace = Array.isArray(cd) ? cd[0] && cd[0].trace : cd && cd.trace;
    if (!trace) continue;
    const paths = [...group.querySelectorAll('path')].filter((p) => {
      const d = p.getAttribute('d') || '';
      return d.length > 4 && !/^M0,0Z?$/.test(d) && d !== 'M0,0';
    });
    if (paths.length) drawn.add(trace.uid);
  }
  return {traces: gd._fullData.length, want: want.length, drawn: want.filter((u) => drawn.has(u)).length,
          types: [...new Set(gd._fullData.map((t) => t.type))],
          canvases: gd.querySelectorAll('canvas').length,
          noWebgl: (gd.textContent || '').includes('WebGL')};
}"""


@pytest.fixture
def csp_page(page):
    """The conftest page, with the CSP violations recorded from the first script on."""
    page.add_init_script(WATCH_CSP)
    yield page
    violations = page.evaluate("window.__cspViolations || []")
    assert not violations, "CSP violations:\n" + "\n".join(violations)


def open_page(page, hash_: str = "") -> None:
    response = page.goto(page.base + (f"#{hash_}" if hash_ else ""))
    csp = response.headers.get("content-security-policy", "")
    assert "script-src 'self'" in csp and "unsafe-eval" not in csp, csp  # the service's real policy
    page.wait_for_selector("body[data-ready=true]")


def assert_drawn(page, sel: str, min_traces: int = 1, timeout: float = LONG) -> dict:
    """Wait until chart `sel` has at least `min_traces` traces with data, every one of them drawn."""
    try:
        page.wait_for_function(f"(sel) => {{ const r = ({DRAWN})(sel); return r && r.want >= {min_traces} && r.drawn === r.want; }}",
                               arg=sel, timeout=timeout, polling=250)
    except Exception as err:  # say what was drawn instead
        raise AssertionError(f"{sel} not drawn: {page.evaluate(f'({DRAWN})', sel)}; CSP violations "
                             f"{page.evaluate('window.__cspViolations')}") from err
    report = page.evaluate(f"({DRAWN})", sel)
    assert report["canvases"] == 0 and not report["noWebgl"], f"{sel}: a WebGL canvas or message: {report}"
    assert not any(t.endswith("gl") or t in ("parcoords", "splom") for t in report["types"]), report
    violations = page.evaluate("window.__cspViolations")
    assert not violations, f"{sel}: CSP violations {violations}"
    return report


@pytest.fixture(scope="module")
def jobs(api):
    """Two finished MPSO jobs and a PSO one (kept evaluations for the analysis views)."""
    made = [create_job(api, algorithm=a, iterations=8, population=8, seed=s, label=f"charts {a} {s}")
            for a, s in (("mpso", 1), ("mpso", 2), ("pso", 1))]
    return [wait_job(api, j["id"], timeout=240.0) for j in made]


@pytest.fixture(scope="module")
def campaign(api, jobs):
    """A tiny finished campaign (2 algorithms x 2 runs), started after the jobs."""
    from request_support import nest_cost

    body = nest_cost({"algorithms": ["mpso", "pso"], "runs": 2, "iterations": 6, "population": 6, "seed": 5,
                      "options": dict(SHORT)})
    response = api.post("api/campaigns", json=body)
    assert response.status_code == 201, response.text
    cid = response.json()["id"]
    return wait_until(lambda: (c := api.get(f"api/campaigns/{cid}").json())["status"] == "completed" and c,
                      300.0, f"campaign {cid} to complete", interval=0.5)


def test_the_job_pages_charts_are_drawn(csp_page, jobs):
    page = csp_page
    job = jobs[0]
    open_page(page, f"/jobs/{job['id']}")
    page.wait_for_selector("#analysis-card:not([hidden])")
    assert_drawn(page, "#conv-chart")
    report = assert_drawn(page, "#analysis-parcoords", min_traces=2)
    assert report["types"] == ["scatter"]
    assert_drawn(page, "#analysis-slice")
    assert_drawn(page, "#analysis-importance")
    page.select_option("#analysis-slice-param", "K_theta")
    page.wait_for_function("() => document.querySelector('#analysis-slice').layout.xaxis.title.text === 'K_theta'")
    assert_drawn(page, "#analysis-slice")
    # the chooser: every parameter as an axis still draws
    page.select_option("#analysis-pc-axes", "0")
    page.wait_for_function("() => Number(document.querySelector('#analysis-parcoords').dataset.dimensions) === 26")
    assert_drawn(page, "#analysis-parcoords", min_traces=2)


def test_parallel_coordinates_and_slice_are_readable(csp_page, api, jobs):
    page = csp_page
    job = jobs[0]
    data = api.get(f"api/jobs/{job['id']}/evaluations").json()
    open_page(page, f"/jobs/{job['id']}")
    page.wait_for_selector("#analysis-card:not([hidden])")
    # the axes become the most important parameters once the importance answers
    page.wait_for_function("() => Number(document.querySelector('#analysis-importance').dataset.bars) === 25",
                           timeout=LONG)
    importance = api.get(f"api/jobs/{job['id']}/importance").json()["importances"]
    top = [i["name"] for i in sorted(importance, key=lambda i: -i["importance"])[:6]]
    page.wait_for_function("(top) => { const a = document.querySelector('#analysis-parcoords').dataset.axes || '';"
                           " return top.every((n) => a.split(',').includes(n)); }", arg=top, timeout=LONG)
    assert_drawn(page, "#analysis-parcoords", min_traces=2)
    pc = page.evaluate("""() => { const gd = document.querySelector('#analysis-parcoords');
        const labels = [...gd.querySelectorAll('.xtick text')].map((t) => t.getBoundingClientRect());
        const overlaps = labels.some((a, i) => labels.some((b, j) => j > i && a.left < b.right && b.left < a.right
            && a.top < b.bottom && b.top < a.bottom));
        return {axes: gd.dataset.axes.split(','), lines: Number(gd.dataset.lines), overlaps, labels: labels.length,
                bands: gd._fullData.map((t) => ({width: t.line.width, opacity: t.opacity, name: t.name}))}; }""")
    assert len(pc["axes"]) == 7 and pc["axes"][-1].startswith("RMSE"), pc["axes"]  # 6 parameters and the cost
    assert set(top) <= set(pc["axes"])
    assert pc["labels"] == 7 and not pc["overlaps"], pc
    assert pc["lines"] == min(150, data["stored"])
    # the best band is drawn last (on top), the thickest and most opaque
    bands = pc["bands"]
    assert bands[-1]["name"].split(" (")[0] == f"best {math.ceil(0.05 * pc['lines'])}", bands  # the best 5 %
    assert bands[-1]["width"] == max(b["width"] for b in bands) and bands[-1]["opacity"] == max(b["opacity"] for b in bands)
    assert [b["width"] for b in bands] == sorted(b["width"] for b in bands)
    # the slice's log axis labels the powers of ten only, never a minor tick (2, 5, ...)
    assert_drawn(page, "#analysis-slice")
    costs = [c for c in data["cost"] if c > 0]
    if math.log10(max(costs)) - math.log10(min(costs)) >= 1:
        ticks = page.evaluate("""() => document.querySelector('#analysis-slice')._fullLayout.yaxis._vals
            .filter((v) => v.text && !v.minor).map((v) => v.x)""")
        assert ticks and all(abs(t - round(t)) < 1e-9 for t in ticks), ticks


def test_tunes_grid_rotor_panel_and_robustness_are_drawn(csp_page):
    page = csp_page
    open_page(page, "tune")
    page.wait_for_selector("#panel-tune:not([hidden])")
    assert_drawn(page, "#tune-plot", min_traces=12)  # 3 references and 9 panels of the fuzzy run
    assert_drawn(page, "#tune-rotors", min_traces=4)
    page.click("#t-robustness")
    page.wait_for_selector("#t-robustness-plot:not([hidden])", timeout=LONG)
    assert_drawn(page, "#t-robustness-plot")


def test_compare_draws_one_trace_per_job_and_skips_campaign_runs(csp_page, api, jobs, campaign):
    page = csp_page
    open_page(page, "compare")
    page.wait_for_selector("#compare-table")
    campaign_jobs = {r["job_id"] for r in api.get(f"api/campaigns/{campaign['id']}").json().get("runs", [])
                     if r.get("job_id")}
    checked = page.evaluate("() => [...document.querySelectorAll('#c-jobs input:checked')].map((c) => Number(c.id.slice(6)))")
    assert checked and not (set(checked) & campaign_jobs), (checked, campaign_jobs)
    assert len(checked) <= 4
    # the two MPSO jobs and the PSO one, each its own trace, colour and legend entry
    ids = [j["id"] for j in jobs]
    page.goto(page.base + "#/compare?jobs=" + ",".join(map(str, ids)))
    page.wait_for_function("() => Number(document.querySelector('#c-chart').dataset.traces) === 3")
    assert_drawn(page, "#c-chart", min_traces=3)
    chart = page.evaluate("""() => { const gd = document.querySelector('#c-chart');
        return {names: gd._fullData.map((t) => t.name), colors: gd._fullData.map((t) => t.line.color),
                legend: [...gd.querySelectorAll('.legend .traces')].length}; }""")
    assert chart["names"] == [f"MPSO #{ids[0]}", f"MPSO #{ids[1]}", f"PSO #{ids[2]}"], chart
    assert len(set(chart["colors"])) == 3 and chart["legend"] == 3, chart


def test_campaign_box_plot_and_fig8_are_drawn(csp_page, campaign):
    page = csp_page
    open_page(page, "campaign")
    page.wait_for_selector(f"#cp-select option[value='{campaign['id']}']", state="attached", timeout=LONG)
    page.select_option("#cp-select", str(campaign["id"]))
    page.wait_for_selector(f"#cp-view[data-campaign-id='{campaign['id']}'][data-status=completed]", timeout=LONG)
    assert_drawn(page, "#cp-box", min_traces=2)
    assert_drawn(page, "#cp-fig8", min_traces=2)
