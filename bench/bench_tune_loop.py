"""The Tune tab's loop: slider input -> redrawn plot, in headless Chromium against the real service.

Starts the service (uvicorn, a temporary SQLite, local workers) and Debian's Chromium, opens the
Tune tab, presses ArrowRight on a slider `--steps` times (each after the previous redraw) and
reads the page's own timer (window.__heliTiming): median total and its parts (debounce, the
simulate request(s), the redraw). Two modes in the same page, alternating, so the load hits
both alike:

- fast (the dashboard's behaviour): while a parameter moves, 150 points and the axes held, the
  rotor panel and full resolution once it stops (250 ms);
- full (the baseline, `fastMoves = false`): every change a 500-point run, autorange, rotors.

Each with the fuzzy run alone and with the PID and a pinned B overlaid. Prints figures and the
ratio fast / full; it is not a test (no target is asserted). Targets: 150 ms median alone,
250 ms with the overlays.

    .venv/bin/python bench/bench_tune_loop.py [--steps 12] [--rounds 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "tests" / "frontend"))

from browser_support import CHROMIUM, CHROMIUM_ARGS  # noqa: E402
from dashboard_support import backend_support  # noqa: E402  (the service tests' LiveServer)


def moves(page, name: str, steps: int, fast: bool) -> list[dict]:
    page.evaluate(f"() => {{ window.__heli.modules.tune.fastMoves = {str(fast).lower()}; window.__heliTiming.samples.length = 0; }}")
    for _ in range(steps):
        draws = page.evaluate("window.__heliTiming.draws")
        page.locator(f"#p-slider-{name}").focus()
        page.keyboard.press("ArrowRight")
        page.wait_for_function(f"() => window.__heliTiming.draws > {draws}")
    page.wait_for_function("() => { const t = window.__heli.modules.tune; return !t.inFlight && !t.dirty && !t.settlePending; }")
    return page.evaluate("window.__heliTiming.samples")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=12)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    load = os.getloadavg()
    tmp = Path(tempfile.mkdtemp(prefix="bench-tune-"))
    settings = backend_support.make_settings(tmp, frontend_dir=REPO / "frontend", workers=1)
    live = backend_support.LiveServer(settings).start()
    samples: dict[tuple[str, str], list[dict]] = {}
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1440, "height": 900})
            page.goto(f"http://127.0.0.1:{live.port}/#/tune")
            page.wait_for_selector("body[data-ready=true]")
            page.wait_for_function("() => window.__heliTiming.draws >= 1")
            for overlays in ("fuzzy alone", "PID and B"):
                if overlays == "PID and B":
                    page.check("#t-pid")
                    page.click("#t-snapshot")
                    page.wait_for_selector("#metrics tr[data-source=b]")
                for _ in range(args.rounds):
                    for mode in ("full", "fast"):
                        samples.setdefault((overlays, mode), []).extend(
                            moves(page, "K_eps", args.steps, fast=mode == "fast"))
            browser.close()
    finally:
        live.stop()
    print(f"load average at start {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; now {os.getloadavg()[0]:.2f}")
    print(f"{'overlays':<12} {'mode':<5} {'n':>3} {'total':>8} {'debounce':>9} {'request':>8} {'redraw':>8}")
    for (overlays, mode), rows in samples.items():
        med = {k: statistics.median(r[k] for r in rows) for k in ("total", "debounce", "fetch", "draw")}
        print(f"{overlays:<12} {mode:<5} {len(rows):>3} {med['total']:>6.0f}ms {med['debounce']:>7.0f}ms "
              f"{med['fetch']:>6.0f}ms {med['draw']:>6.0f}ms")
    for overlays in ("fuzzy alone", "PID and B"):
        fast = statistics.median(r["total"] for r in samples[(overlays, "fast")])
        full = statistics.median(r["total"] for r in samples[(overlays, "full")])
        print(f"{overlays}: fast / full = {fast / full:.2f}")


if __name__ == "__main__":
    main()
