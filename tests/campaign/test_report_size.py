"""report.html of a real (small) campaign stays one self-contained file of at most 2 MB that still
holds every figure: plotly.js once and the figures' JSON, both packed (gzip, basE91), the traces
thinned and quantized; in Chromium, opened from the disk, every figure draws every trace."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest

from heli_core.campaign import load_config, load_runs
from heli_core.campaign.report import (REPORT_MAX_BYTES, QUANT_LEVELS, b91decode, b91encode, dequantize, quantize,
                                       render_report, unpack)
from heli_core.cli import main

# Every algorithm, paper-length runs (T = 20 s: the robustness figures' traces at full length).
SMALL = ["--algorithms", "all", "--runs", "2", "--iterations", "3", "--population", "6", "--seed", "5"]


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("report-size") / "small"
    assert main(["campaign", *SMALL, "--workers", "2", "--out", str(out)]) == 0
    return out


def packed(page: str, name: str) -> str:
    match = re.search(rf"<script type='application/octet-stream' id='{name}'>([^<]*)</script>", page)
    assert match, f"no packed {name}"
    return unpack(match.group(1))


def test_the_report_is_at_most_2_mb_and_holds_every_figure(campaign):
    path = campaign / "report.html"
    assert REPORT_MAX_BYTES == 2_000_000
    assert path.stat().st_size <= REPORT_MAX_BYTES, f"report.html is {path.stat().st_size:,} bytes"
    page = path.read_text()
    config = load_config(campaign)
    rendered = render_report(config, load_runs(campaign, config))
    names = ["fig8_rmse_evolution", *[f"robustness_{s}" for s in config.scenarios]]
    assert page.count("<figure id=") == len(names) == 5
    for name in names:
        assert f"<figure id='{name}'><div id='{name}_plot' class='report-figure'" in page
    # one plotly.js, the one the plotly package ships, and no other script source
    from plotly.offline import get_plotlyjs
    assert packed(page, "report-plotly") == get_plotlyjs()
    assert len(re.findall(r"plotly\.js v\d", page)) == 1 and not re.search(r"<script[^>]+src=", page)
    figures = json.loads(packed(page, "report-figures"))
    assert sorted(figures) == sorted(f"{n}_plot" for n in names)
    for name in names:
        original = rendered["figures"]["fig8" if name.startswith("fig8") else name]
        data = figures[f"{name}_plot"]["data"]
        assert [t.get("name") for t in data] == [t.name for t in original.data]
        for trace, source in zip(data, original.data):
            for key in ("x", "y"):
                want = np.asarray(getattr(source, key), dtype=float)
                got = np.asarray(dequantize(trace[key]["q"]) if isinstance(trace[key], dict) else trace[key], dtype=float)
                span = float(want.max() - want.min()) if want.size else 0.0
                assert got.shape == want.shape
                np.testing.assert_allclose(got, want, rtol=1e-3, atol=span / QUANT_LEVELS + 1e-12)


def test_base91_and_quantize_round_trip():
    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 3, 13, 14, 100, 4097):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        text = b91encode(data)
        assert "<" not in text and "\\" not in text and '"' not in text
        assert b91decode(text) == data
    series = np.cumsum(rng.normal(size=500))
    q = quantize(series)
    span = series.max() - series.min()
    assert np.max(np.abs(np.asarray(dequantize(q)) - series)) <= span / QUANT_LEVELS
    assert quantize([1.0, float("nan")] * 10) is None and quantize([1.0, 2.0]) is None


def test_the_report_draws_every_figure_offline_in_chromium(browser, campaign):
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"request failed {r.url}"))
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    try:
        page.goto((campaign / "report.html").as_uri())
        page.wait_for_selector("body[data-figures='5']", timeout=int(os.environ.get("REPORT_TIMEOUT_MS", 120_000)))
        drawn = page.evaluate("""() => [...document.querySelectorAll('div.report-figure')].map((gd) => {
            const want = gd._fullData.filter((t) => t.visible === true && t.x && t.x.length).map((t) => t.uid);
            const drawn = new Set();
            for (const g of gd.querySelectorAll('.main-svg g.trace')) {
              if (g.closest('.legend')) continue;
              const cd = g.__data__; const t = cd && cd[0] && cd[0].trace;
              if (t && [...g.querySelectorAll('path')].some((p) => (p.getAttribute('d') || '').length > 4)) drawn.add(t.uid);
            }
            return [gd.id, want.length, want.filter((u) => drawn.has(u)).length]; })""")
    finally:
        context.close()
    assert not errors, errors
    assert all(url.startswith("file:") for url in requests), requests  # nothing fetched: self-contained
    assert len(drawn) == 5
    for name, want, got in drawn:
        assert want > 0 and got == want, (name, want, got)
