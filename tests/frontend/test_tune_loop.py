"""Issue 28, the Tune loop: while a parameter moves, the fuzzy run's lines (and the references,
which follow it) are redrawn in place on the held axes, and what is drawn is what was fetched;
once it stops, a full redraw at every point. The latency itself is bench/bench_tune_loop.py's.

Real server under its real CSP and Chromium (conftest.py)."""

from __future__ import annotations

import pytest

from dashboard_support import open_dashboard
from test_profiles import settle

pytestmark = pytest.mark.browser

DRAWN = """() => {
  const gd = document.querySelector('#tune-plot');
  const out = [];
  for (const g of gd.querySelectorAll('.scatterlayer g.trace')) {
    const i = g.__data__[0].trace.index; const t = gd.data[i];
    if (t.legendgroup !== 'a' && t.legendgroup !== 'ref') continue;
    const d = g.querySelector('path.js-line').getAttribute('d') || '';
    const finite = t.y.filter((v) => v !== null && Number.isFinite(v)).length;
    out.push({ i, group: t.legendgroup, points: (d.match(/[ML]/g) || []).length, finite, n: t.y.length });
  }
  return { held: gd.dataset.held, lines: out };
}"""


def test_a_moving_slider_redraws_the_fuzzy_lines_in_place_then_settles_in_full(page):
    open_dashboard(page, "/tune")
    page.wait_for_function("() => window.__heliTiming.draws >= 1")
    settle(page)
    page.evaluate("() => { const t = window.__heli.modules.tune; t.realSettle = t.settleSoon; t.settleSoon = () => {}; }")
    for _ in range(3):
        draws = page.evaluate("window.__heliTiming.draws")
        page.locator("#p-slider-K_psi").focus()
        page.keyboard.press("ArrowLeft")
        page.wait_for_function(f"() => window.__heliTiming.draws > {draws} && !window.__heli.modules.tune.inFlight")
    moving = page.evaluate(DRAWN)
    assert moving["held"] == "true" and page.evaluate("window.__heliTiming.inPlace") >= 2
    assert len(moving["lines"]) == 12  # 9 fuzzy panels, 3 references
    for line in moving["lines"]:
        assert line["n"] == 150 and line["points"] == line["finite"] > 100, line  # drawn = fetched
    page.evaluate("() => { const t = window.__heli.modules.tune; t.settleSoon = t.realSettle; t.settle(); }")
    page.wait_for_function("() => document.querySelector('#tune-plot').dataset.held === 'false'")
    settle(page)
    full = page.evaluate(DRAWN)
    assert all(line["n"] == 500 for line in full["lines"]), full
