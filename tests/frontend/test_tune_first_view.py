"""Issue 28 items 9 and 6 (Tune): what Tune shows on a first view, and the 3x3 grid's layout.

- the Rotors column warns (amber, the symbol) only on a profile with rotor limits; on the paper
  profile the comparison with the rig's rotors is said plainly to be information;
- the slider ranges are said once (a legend, a line per group), not under each of 25 sliders;
- every select carries its choice's full text (title) and stays inside its card;
- with the PID overlay, the panels are scaled to the fuzzy run (the PID's spike clipped, and said);
- the rotor panel plots every controller on screen, not A alone;
- at 390 px no y title sits on its tick labels, and the toolbar covers no panel title (at 1440
  either, on hover).

Real server under its real CSP and Chromium (conftest.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dashboard_support import open_dashboard
from test_profiles import exceeding_paper_preset, settle

pytestmark = pytest.mark.browser
SHOTS = Path("/tmp/shots")


def open_tune(page, link: str = "") -> None:
    open_dashboard(page, f"/tune{link}")
    page.wait_for_function("() => window.__heliTiming.draws >= 1 && document.querySelector('#tune-rotors').data")
    settle(page)


def test_only_a_profile_with_rotor_limits_warns_about_them(page, api):
    preset, run = exceeding_paper_preset(api)
    open_tune(page, f"?preset={preset['name']}&profile=paper")
    cell = page.locator("#metrics tr[data-source=a] .metric-rotors")
    assert cell.get_attribute("data-exceeds") == "true"  # the demand is beyond the rig's rotors ...
    assert "warn" not in cell.get_attribute("class") and cell.locator("svg").count() == 0  # ... but no warning
    assert "For information" in page.inner_text("#t-rotor-info")
    page.select_option("#t-profile", "rig")
    page.wait_for_function("() => !document.querySelector('#t-rotor-info')")
    settle(page)
    if page.get_attribute("#metrics tr[data-source=a] .metric-rotors", "data-exceeds") == "true":
        assert "warn" in page.get_attribute("#metrics tr[data-source=a] .metric-rotors", "class")


def test_the_slider_ranges_are_said_once(page):
    open_tune(page)
    texts = page.locator("#param-groups .param-row .param-bounds").all_inner_texts()
    assert len(texts) == 25
    assert sum(1 for t in texts if "Table 4" in t) < 10, texts  # only where a row differs from its group
    assert not any("allowed [" in t or "band on the slider" in t for t in texts)
    assert page.locator("#param-legend").count() == 1 and "Table 4" in page.inner_text("#param-legend")
    assert page.locator("#param-groups .group-bounds").count() == 5
    described = page.get_attribute("#p-slider-K_eps", "aria-describedby").split()
    assert "group-bounds-gains" in described


@pytest.mark.parametrize("size", [(390, 844), (1440, 900)])
def test_selects_show_their_whole_choice(page, size):
    page.set_viewport_size({"width": size[0], "height": size[1]})
    open_tune(page, "?compare=preset:rig_v1_mpso")
    problems = page.evaluate("""() => [...document.querySelectorAll('#panel-tune .tune-sources select, #panel-tune .tune-controls > .field select')].flatMap((s) => {
        const o = s.selectedOptions[0]; if (!o) return [];
        const full = o.title || o.textContent; const card = s.closest('.card').getBoundingClientRect();
        const r = s.getBoundingClientRect(); const out = [];
        if (!s.title || !s.title.includes(o.textContent.trim())) out.push(`${s.id}: title "${s.title}" for "${full}"`);
        if (r.right > card.right + 1 || r.left < card.left - 1) out.push(`${s.id} leaves its card`);
        return out; })""")
    assert problems == []


def test_the_pid_overlay_does_not_flatten_the_fuzzy_run_and_the_rotors_show_both(page, api):
    open_tune(page, "?profile=paper&preset=helitune_de&pid=1")
    page.wait_for_selector("#metrics tr[data-source=pid]")
    settle(page)
    figure = page.evaluate("""() => { const gd = document.querySelector('#tune-plot');
        const u2 = gd.data.filter((t) => t.yaxis === 'y9');
        const ext = (t) => { const ys = t.y.filter((v) => v !== null); return [Math.min(...ys), Math.max(...ys)]; };
        return { range: gd._fullLayout.yaxis9.range, fuzzy: ext(u2.find((t) => t.legendgroup === 'a')),
                 pid: ext(u2.find((t) => t.legendgroup === 'pid')), clipped: gd.dataset.clipped,
                 notes: (gd.layout.annotations || []).map((a) => a.text).filter((t) => t.includes('clipped')) }; }""")
    fuzzy_span = figure["fuzzy"][1] - figure["fuzzy"][0]
    pid_span = figure["pid"][1] - figure["pid"][0]
    if pid_span <= 1.5 * fuzzy_span:
        pytest.skip(f"the PID's u2 ({figure['pid']}) does not dwarf the fuzzy one ({figure['fuzzy']}) here")
    lo, hi = figure["range"]
    assert lo <= figure["fuzzy"][0] and hi >= figure["fuzzy"][1], figure  # the fuzzy run whole
    assert hi - lo <= 1.3 * fuzzy_span, figure  # scaled to it, not to the PID's spike
    assert "y9" in figure["clipped"].split(",") and figure["notes"], figure
    rotors = page.evaluate("[...document.querySelector('#tune-rotors').data].map((t) => t.legendgroup || 'a')")
    assert rotors.count("pid") == 2 and rotors[:4] == ["a"] * 4, rotors


# Every y title's box against every tick label's box, and the toolbar against the panel titles.
COLLISIONS = """() => {
  const gd = document.querySelector('#tune-plot');
  const boxes = (sel) => [...gd.querySelectorAll(sel)].map((el) => [el, el.getBoundingClientRect()]).filter(([, r]) => r.width && r.height);
  const hit = (a, b) => Math.min(a.right, b.right) - Math.max(a.left, b.left) > 1 && Math.min(a.bottom, b.bottom) - Math.max(a.top, b.top) > 1;
  const out = [];
  const titles = boxes('.infolayer g[class^="g-y"][class$="title"] text');
  const ticks = boxes('.yaxislayer-above text, .xaxislayer-above text');
  for (const [t, rt] of titles) for (const [k, rk] of ticks) if (hit(rt, rk)) out.push(`y title "${t.textContent}" on tick "${k.textContent}"`);
  const bar = gd.querySelector('.modebar');
  const shown = bar && getComputedStyle(bar).opacity !== '0' && bar.getClientRects().length;
  if (shown) {
    const rb = bar.getBoundingClientRect();
    for (const [a, ra] of boxes('.infolayer .annotation')) if (hit(rb, ra)) out.push(`toolbar on "${a.textContent}"`);
  }
  return { out, titles: titles.length, ticks: ticks.length };
}"""


@pytest.mark.parametrize("size", [(390, 844), (1024, 700), (1440, 900)])
def test_the_tune_grid_has_no_text_on_text(page, size):
    page.set_viewport_size({"width": size[0], "height": size[1]})
    open_tune(page, "?pid=1")
    plot = page.locator("#tune-plot")
    plot.scroll_into_view_if_needed()
    box = plot.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)  # the toolbar shows on hover
    page.wait_for_function("() => { const b = document.querySelector('#tune-plot .modebar');"
                           " return !b || getComputedStyle(b).opacity === '1' || document.querySelector('#tune-plot').dataset.narrow === 'true'; }")
    found = page.evaluate(COLLISIONS)
    assert found["titles"] >= 3 and found["ticks"] >= 9, found
    assert found["out"] == [], found["out"]
    SHOTS.mkdir(exist_ok=True)
    page.screenshot(path=str(SHOTS / f"tune_{size[0]}x{size[1]}.png"))
