"""Issue 28 items 6, 8, 10 (layout side) in Chromium at 390x844, 1024x700 and 1440x900: the jobs
table's sticky Actions column never sits on another column, Start job in view on arrival, nothing
overlapping what it should not (cells of a row, a card's head, the 3D tab's head), the 3D view
tall enough to show the helicopter beside viser's panel, and the campaign's tables (headers aligned
as their numbers, runs numbered from 1, algorithms named as the registry labels them).
Screenshots of every tab at the three sizes go to /tmp/shots/ (and test-artifacts/frontend/).

Real server and browser (conftest.py); jobs and the campaign are tiny (2 s closed loops)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dashboard_support import SHORT, create_job, open_dashboard, screenshot, wait_job, wait_until
from test_layout_links import CARD_CHECK, settle_tune

pytestmark = pytest.mark.browser

SIZES = [(390, 844), (1024, 700), (1440, 900)]
SHOTS = Path("/tmp/shots")

# Visible children of each container must not overlap one another: the cells of a table row
# (the sticky Actions cell over "Best RMSE" at 390 px), a card's head, the 3D tab's head and
# picker, the top bar, the job form's action bar.
OVERLAP_CHECK = """() => {
  const shown = (el) => el.getClientRects().length > 0 && getComputedStyle(el).visibility !== 'hidden' && !el.closest('[hidden]');
  const name = (el) => el.id ? '#' + el.id : el.tagName.toLowerCase() + (el.className && typeof el.className === 'string' ? '.' + el.className.trim().split(/\\s+/).join('.') : '');
  const problems = [];
  const containers = document.querySelectorAll('main tr, .card-head, .viewer-head, .v-picker, .viewer-head .btns, .topbar, .job-form .actions, .tune-controls');
  for (const box of containers) {
    if (!shown(box)) continue;
    const kids = [...box.children].filter(shown).map((el) => [el, el.getBoundingClientRect()]).filter(([, r]) => r.width && r.height);
    for (let i = 0; i < kids.length; i++) for (let j = i + 1; j < kids.length; j++) {
      const [a, ra] = kids[i]; const [b, rb] = kids[j];
      const w = Math.min(ra.right, rb.right) - Math.max(ra.left, rb.left);
      const h = Math.min(ra.bottom, rb.bottom) - Math.max(ra.top, rb.top);
      if (w > 1 && h > 1) problems.push(`${name(a)} overlaps ${name(b)} in ${name(box)} by ${Math.round(w)}x${Math.round(h)}`);
    }
  }
  return problems;
}"""


def shoot(page, name: str, full: bool = False) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / f"{name}.png"), full_page=full)
    screenshot(page, name)


def check(page, where: str) -> None:
    page.wait_for_timeout(250)  # one resize observer round
    problems = page.evaluate(CARD_CHECK) + page.evaluate(OVERLAP_CHECK)
    assert not problems, f"{where}: " + "; ".join(problems)


@pytest.fixture(scope="module")
def finished(api):
    jobs = [create_job(api, algorithm=a, iterations=6, population=6, label=f"layout 390 {a}") for a in ("pso", "ga")]
    return [wait_job(api, j["id"]) for j in jobs]


@pytest.fixture(scope="module")
def campaign(api, finished):
    body = {"algorithms": ["mpso", "pso"], "runs": 2, "iterations": 3, "population": 4, "seed": 3, "options": SHORT}
    response = api.post("api/campaigns", json=body)
    assert response.status_code == 201, response.text
    cid = response.json()["id"]
    return wait_until(lambda: (c := api.get(f"api/campaigns/{cid}").json())["status"] == "completed" and c,
                      180.0, f"campaign {cid} to complete", interval=0.5)


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_every_tab_at_three_sizes(page, finished, campaign, size):
    w, hgt = size
    page.set_viewport_size({"width": w, "height": hgt})
    open_dashboard(page)
    tag = f"{w}x{hgt}"
    # Optimize, as a first visit shows it (the intro open): Start job in view without scrolling
    page.wait_for_selector("#intro:not([hidden])")
    button = page.locator("#start-job").bounding_box()
    assert button and 0 <= button["y"] and button["y"] + button["height"] <= hgt, f"Start job at {button} of {hgt}"
    for job in finished:
        page.wait_for_selector(f"#job-row-{job['id']}")
    shoot(page, f"optimize-{tag}")
    check(page, f"optimize {tag}")
    # the Actions cell (sticky at the table's right edge) sits on no job's best RMSE, which is in
    # view in the table's box as the page opens (not scrolled sideways)
    covered = page.evaluate("""() => {
      const wrap = document.querySelector('#jobs-wrap').getBoundingClientRect();
      const out = [];
      for (const row of document.querySelectorAll('#jobs-body tr[data-job-id]')) {
        const best = row.children[5].getBoundingClientRect(), act = row.querySelector('.sticky-end').getBoundingClientRect();
        const overlap = Math.min(best.right, act.right) - Math.max(best.left, act.left) > 1
          && Math.min(best.bottom, act.bottom) - Math.max(best.top, act.top) > 1;
        if (overlap) out.push(`job ${row.dataset.jobId}: Actions on its best RMSE`);
        if (best.left < wrap.left - 1 || best.right > wrap.right + 1) out.push(`job ${row.dataset.jobId}: best RMSE out of view`);
      }
      return out;
    }""")
    assert not covered, covered
    shoot(page, f"optimize-full-{tag}", full=True)
    page.click("#intro-dismiss")
    page.click("#tab-tune")
    settle_tune(page)
    shoot(page, f"tune-{tag}")
    check(page, f"tune {tag}")
    page.click("#tab-compare")
    page.wait_for_selector("#compare-table")
    shoot(page, f"compare-{tag}")
    check(page, f"compare {tag}")
    page.click("#tab-campaign")
    page.wait_for_selector(f"#cp-view[data-campaign-id='{campaign['id']}']")
    page.wait_for_selector("#cp-runs-table tbody tr")
    page.wait_for_function("() => Number(document.querySelector('#cp-stats').dataset.runs) > 0"
                           " && Number(document.querySelector('#cp-fig8').dataset.traces) > 0")
    shoot(page, f"campaign-{tag}", full=True)
    check(page, f"campaign {tag}")
    page.click("#tab-viewer")
    page.wait_for_selector("#viewer-frame")
    if size == (390, 844):  # a run in the scene, to see it beside viser's panel (WebGL on the CPU: once)
        page.click("#v-show")
        page.wait_for_function("() => document.querySelector('#viewer-status').textContent.startsWith('Showing')", timeout=60_000)
        page.frame_locator("#viewer-frame").locator("canvas").first.wait_for(timeout=60_000)
        page.wait_for_timeout(3000)
        # under the helicopter's caption (the helicopter itself) the canvas, not viser's controls
        frame = page.locator("#viewer-frame").element_handle().content_frame()
        frame.wait_for_function("() => [...document.querySelectorAll('*')].some((e) => !e.children.length && e.textContent.trim().startsWith('A: preset'))")
        top = frame.evaluate("""() => {
            const label = [...document.querySelectorAll('*')].find((e) => !e.children.length && e.textContent.trim().startsWith('A: preset'));
            const r = label.getBoundingClientRect();
            const hit = document.elementFromPoint((r.left + r.right) / 2, r.bottom + 40);
            return hit ? hit.tagName.toLowerCase() + (hit.tagName === 'CANVAS' ? '' : ': ' + hit.textContent.slice(0, 40)) : null; }""")
        shoot(page, f"3d-loaded-{tag}")
        assert top == "canvas", f"under the helicopter's caption: {top}"
    shoot(page, f"3d-{tag}")
    check(page, f"3D {tag}")
    # the scene needs room beside viser's control panel: the frame at least as wide as the
    # screen's content and tall enough that the helicopter is not under the panel
    frame = page.locator("#viewer-frame").bounding_box()
    assert frame["height"] >= min(400, hgt * 0.5), frame


def test_campaign_tables_align_headers_number_runs_from_one_and_label_algorithms(page, api, campaign):
    labels = {a["name"]: a["label"] for a in api.get("api/algorithms").json()}
    open_dashboard(page, f"/campaigns/{campaign['id']}")
    page.wait_for_selector("#cp-runs-table tbody tr")
    # every header is aligned as its column's cells are
    misaligned = page.evaluate("""() => {
      const out = [];
      for (const table of document.querySelectorAll('#panel-campaign table')) {
        const heads = [...table.querySelectorAll('thead th')];
        for (const row of table.querySelectorAll('tbody tr')) {
          [...row.children].forEach((cell, i) => {
            const a = getComputedStyle(heads[i]).textAlign, b = getComputedStyle(cell).textAlign;
            if (heads[i] && a !== b) out.push(`${table.id || 'table'} column ${i} "${heads[i].textContent}": header ${a}, cells ${b}`);
          });
        }
      }
      return [...new Set(out)];
    }""")
    assert not misaligned, misaligned
    rows = page.locator("#cp-runs-table tbody tr")
    seen = set()
    for i in range(rows.count()):
        cells = rows.nth(i).locator("td")
        seen.add((cells.nth(0).inner_text(), int(cells.nth(1).inner_text())))
    assert seen == {(labels[a], r) for a in ("mpso", "pso") for r in (1, 2)}, seen
