"""The Campaign tab in headless Chromium against the real backend: the estimate before starting,
a tiny campaign launched from the form and watched to the end (progress per algorithm, box
plots and Fig. 8 growing as runs finish, the rank tests with their run counts), downloads,
a run's best opened in Tune and 3D, bad input shown inline, and cancel."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest

from dashboard_support import SHORT, open_dashboard, points_seen, record_points, screenshot, wait_until

pytestmark = pytest.mark.browser


def fill_campaign_form(page, *, algorithms=("mpso", "pso"), runs=2, iterations=6, population=4, seed=3):
    for box in page.locator("#cf-algorithms input[name=algorithm]").all():
        box.set_checked(box.get_attribute("value") in algorithms)
    page.fill("#cf-runs", str(runs))
    page.fill("#cf-iterations", str(iterations))
    page.fill("#cf-population", str(population))
    page.fill("#cf-seed", str(seed))
    if not page.locator("#campaign-options-details").evaluate("d => d.open"):
        page.click("#campaign-options-details > summary")
    page.fill("#campaign-opt-t_final", str(SHORT["t_final"]))
    page.locator("#campaign-opt-t_final").dispatch_event("change")


def started_campaign_id(page) -> int:
    text = page.wait_for_function(
        "() => (/Campaign #(\\d+) started/.exec(document.querySelector('#cf-status').textContent) || [])[1]")
    return int(text.json_value())


def test_launch_watch_and_read_a_campaign(page, api):
    open_dashboard(page, "campaign")
    # runs long enough (a second or more each) that the four do not all finish between two updates
    fill_campaign_form(page, iterations=80, population=6)
    # the estimate comes from the service's measurement of this very setting, before starting
    estimate = api.post("api/campaign-estimate", json={"algorithms": ["mpso", "pso"], "runs": 2, "iterations": 80,
                                                          "population": 6, "seed": 3, "options": SHORT}).json()
    page.wait_for_function("(n) => document.querySelector('#cf-estimate-text').dataset.seconds !== undefined"
                           " && document.querySelector('#cf-estimate-text').textContent.includes(n)",
                           arg=f"{estimate['evaluations']:,} simulations")
    assert "Estimated time: about" in page.inner_text("#cf-estimate-text")
    record_points(page, "#cp-box")
    page.click("#cf-start")
    campaign_id = started_campaign_id(page)
    page.wait_for_selector(f"#cp-view[data-campaign-id='{campaign_id}'][data-status=completed]", timeout=180_000)
    campaign = api.get(f"api/campaigns/{campaign_id}").json()
    assert campaign["status"] == "completed" and campaign["completed"] == 4
    seen = points_seen(page)
    assert seen[-1] == 4 and len(set(seen)) >= 2, f"the box plots should fill as runs finish, saw {seen}"
    # progress per algorithm and its statistics, as the API has them
    for alg in campaign["algorithms"]:
        row = page.locator(f"#cp-progress-table tr[data-algorithm={alg['algorithm']}]")
        assert row.locator(".cp-done").inner_text() == "2 / 2"
        assert float(row.locator("td").nth(3).inner_text()) == pytest.approx(alg["best"], rel=1e-3)
    boxes = page.evaluate("() => document.querySelector('#cp-box').data.map(t => t.y)")
    assert sorted(map(sorted, boxes)) == sorted(sorted(a["final_costs"]) for a in campaign["algorithms"])
    # Fig. 8 and the rank tests, from the service's tables, with the runs behind each figure
    page.wait_for_function("() => document.querySelector('#cp-stats').dataset.runs === '4'")
    tables = api.get(f"api/campaigns/{campaign_id}/tables").json()
    means = page.evaluate("() => document.querySelector('#cp-fig8').data.filter(t => t.name).map(t => t.y)")
    assert means == [tables["fig8_band"][a]["mean"] for a in ("mpso", "pso")]
    assert page.locator("#cp-fig8").get_attribute("data-traces") == "2"
    ranks = page.locator("#cp-friedman tbody td").all_inner_texts()
    assert [float(r) for r in ranks] == pytest.approx(tables["table7"]["mean_ranks"], rel=1e-3)
    assert "over 2 complete runs" in page.inner_text("#cp-stats")
    assert "null" not in page.inner_text("#cp-stats") and page.locator("#cp-simulation-error").count() == 0
    wilcoxon = page.locator("#cp-wilcoxon tbody tr").first.locator("td").all_inner_texts()
    assert wilcoxon[0] == "2" and wilcoxon[4] == "2, 2", wilcoxon  # pairs n, runs (n, m)
    screenshot(page, "campaign")
    # downloads: the bests as CSV and the report as HTML, from the service
    with page.expect_download() as download:
        page.click("#cp-bests-csv")
    rows = list(csv.reader(io.StringIO(open(download.value.path()).read())))
    assert rows[0] == ["parameter", "mpso", "pso"] and rows[-1][0] == "cost"
    assert float(rows[-1][2]) == tables["table2"]["bests"]["pso"]["rmse"]
    with page.expect_download() as download:
        page.click("#cp-report-html")
    assert "Table 5" in open(download.value.path()).read()
    # the Compare tab summarises it and leads back here
    page.click("#tab-compare")
    summary = page.locator("#c-campaign .campaign", has_text=f"Campaign #{campaign_id} (completed)")
    assert "2 / 2" in summary.locator("table").inner_text()
    summary.locator("button:has-text('Open in the Campaign tab')").click()
    page.wait_for_selector(f"#panel-campaign:not([hidden]) #cp-view[data-campaign-id='{campaign_id}']")
    # a run's best in Tune, then in 3D
    pso_best = next(a for a in campaign["algorithms"] if a["algorithm"] == "pso")["best_job_id"]
    page.click(f"#cp-progress-table tr[data-algorithm=pso] button:has-text('Tune')")
    page.wait_for_selector("#panel-tune:not([hidden])")
    page.wait_for_function(f"() => document.querySelector('#t-source').textContent.includes('job #{pso_best}')")
    page.click("#tab-campaign")
    run_row = page.locator(f"#cp-run-{pso_best}")
    run_row.locator("button:has-text('3D')").click()
    page.wait_for_selector("#panel-viewer:not([hidden])")
    page.wait_for_function("() => document.querySelector('#viewer-status').textContent.startsWith('Showing')",
                           timeout=60_000)


def test_bad_settings_are_shown_at_their_field_and_start_nothing(page, api, console):
    console.allow(r"status of 422")  # provoked: the estimate and the start are refused
    open_dashboard(page, "campaign")
    before = api.get("api/campaigns").json()["total"]
    fill_campaign_form(page, algorithms=("ica",), population=4)  # ICA needs 2 imperialists <= population / 2
    page.fill("#cf-runs", "0")
    page.click("#cf-start")
    page.wait_for_selector("#campaign-form-errors:not([hidden])")
    assert "runs" in page.inner_text("#campaign-form [data-error-for=runs]")
    assert page.get_attribute("#cf-runs", "aria-invalid") == "true"
    assert "was not started" in page.inner_text("#campaign-form-errors")
    page.fill("#cf-runs", "2")
    page.click("#cf-start")
    page.wait_for_function("() => document.querySelector('#campaign-form [data-error-for=population]').textContent.includes('ica')")
    assert api.get("api/campaigns").json()["total"] == before


def test_cancel_a_running_campaign(page, api):
    open_dashboard(page, "campaign")
    fill_campaign_form(page, algorithms=("pso",), runs=3, iterations=2000, population=4, seed=9)
    page.click("#cf-start")
    campaign_id = started_campaign_id(page)
    page.wait_for_selector(f"#cp-view[data-campaign-id='{campaign_id}'][data-status=running]")
    page.click("#cp-cancel")
    page.wait_for_selector(f"#cp-view[data-campaign-id='{campaign_id}'][data-status=cancelled]")
    assert "cancelled" in page.inner_text("#cp-status")
    ended = wait_until(lambda: (c := api.get(f"api/campaigns/{campaign_id}").json())["active"] == 0 and c, 60,
                       "the runs to stop", interval=0.2)
    assert ended["status"] == "cancelled" and ended["completed"] == 0


AXE = Path(__file__).resolve().parent / "axe" / "node_modules" / "axe-core" / "axe.min.js"


@pytest.mark.parametrize("theme", ["light", "dark"])
def test_axe_finds_no_serious_violation_on_a_drawn_campaign(page, api, theme):
    """The Campaign tab with its box plots and Fig. 8 drawn, in both themes: no serious or critical
    axe-core violation (the charts' containers held Plotly's focusable toolbar under role="img":
    nested-interactive)."""
    from request_support import nest_cost

    assert AXE.exists(), f"{AXE} is missing: run `make setup` (npm ci in tests/frontend/axe)"
    body = nest_cost({"algorithms": ["pso"], "runs": 2, "iterations": 3, "population": 4, "seed": 21,
                      "options": dict(SHORT)})
    response = api.post("api/campaigns", json=body)
    assert response.status_code == 201, response.text
    cid = response.json()["id"]
    wait_until(lambda: api.get(f"api/campaigns/{cid}").json()["status"] == "completed", 180.0,
               f"campaign {cid} to complete")
    open_dashboard(page, f"/campaigns/{cid}")
    page.wait_for_selector(f"#cp-view[data-campaign-id='{cid}'][data-status=completed]")
    page.wait_for_function("() => Number(document.querySelector('#cp-box').dataset.points) === 2"
                           " && document.querySelector('#cp-fig8 .scatterlayer .trace') !== null")
    if page.get_attribute("html", "data-theme") != theme:
        page.click("#theme-toggle")
    assert page.get_attribute("html", "data-theme") == theme
    page.evaluate(AXE.read_text())  # through the devtools protocol: the page's CSP forbids inline scripts
    result = page.evaluate("""async () => {
        const r = await axe.run(document, {exclude: [['#viewer-frame']]});
        return r.violations.filter(v => v.impact === 'serious' || v.impact === 'critical')
          .map(v => `${v.id} (${v.impact}): ${v.nodes.slice(0, 3).map(n => n.target.join(' ')).join(', ')}`);
    }""")
    assert not result, f"{theme} theme, campaign: " + "; ".join(result)
