"""Playback rate of the 3D view with two helicopters: frames sent per second by the server.

Loads two 20 s runs (fuzzy with the MPSO preset beside the PID baseline, disturbance scenario),
connects one client, plays for ``--seconds`` at each target rate and prints:

- server frames/s: ``ViewerService.frames_sent`` per second (one ``server.atomic()`` block of
  16 orientations, the time slider and, at 10 Hz, the readout per frame);
- client frames/s: websocket windows carrying poses received by the client (the probe client
  of backend.viewer.probe; with ``--browser`` a headless Chromium is connected as well);
- the server's cost of one frame (best of a tight loop of seeks), i.e. the headroom.

Target: 30 frames/s or more with two helicopters. Prints figures; it is not a test.

    .venv/bin/python bench/bench_viewer.py [--fps 30 60] [--seconds 5] [--browser]
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from backend.viewer import ViewerService  # noqa: E402
from backend.viewer.probe import ViserProbe  # noqa: E402
from heli_core.simulate import simulate  # noqa: E402

TARGET_FPS = 30.0
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def frame_cost_ms(svc: ViewerService, n: int = 600) -> float:
    """[ms] mean wall time of one seek (one full frame: poses, slider, readout) over n frames."""
    duration = svc.status()["duration"]
    started = time.perf_counter()
    for k in range(n):
        svc.seek(duration * k / n)
    return 1e3 * (time.perf_counter() - started) / n


def measure(fps: float, seconds: float, runs, browser_path: str | None) -> dict[str, float]:
    svc = ViewerService(port=free_port(), fps=fps).start()
    pw = browser = None
    try:
        svc.load(*runs, autoplay=False)
        probe = ViserProbe(svc.url, svc.upstream_headers)
        if browser_path:
            from playwright.sync_api import sync_playwright
            pw = sync_playwright().start()
            browser = pw.chromium.launch(executable_path=browser_path, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(svc.url)
            page.wait_for_selector("canvas", state="attached", timeout=30_000)
        want = 2 if browser_path else 1
        end = time.monotonic() + 30
        while len(svc.server.get_clients()) < want and time.monotonic() < end:
            time.sleep(0.05)
        cost = frame_cost_ms(svc)
        svc.set_loop(True)
        svc.play()
        time.sleep(0.5)  # settle
        f0, p0, t0 = svc.frames_sent, probe.snapshot()["pose_windows"], time.perf_counter()
        time.sleep(seconds)
        f1, p1, t1 = svc.frames_sent, probe.snapshot()["pose_windows"], time.perf_counter()
        svc.pause()
        probe.close()
        return {"fps_target": fps, "server_fps": (f1 - f0) / (t1 - t0), "client_fps": (p1 - p0) / (t1 - t0),
                "frame_ms": cost, "clients": len(svc.server.get_clients()) + 1}
    finally:
        if browser is not None:
            browser.close()
        if pw is not None:
            pw.stop()
        svc.stop()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fps", type=float, nargs="+", default=[30.0, 60.0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--browser", nargs="?", const="/usr/bin/chromium", default=None,
                    help="also connect headless Chromium (path, default /usr/bin/chromium)")
    args = ap.parse_args()
    runs = (simulate("paper_mpso", scenario="disturbance"),
            simulate("pid_baseline", controller="pid", scenario="disturbance"))
    print(f"two helicopters, {runs[0].time.size} + {runs[1].time.size} samples, "
          f"client: probe{' + headless Chromium' if args.browser else ''}")
    print(f"{'target':>8} {'server fps':>11} {'client fps':>11} {'frame ms':>9} {'clients':>8}")
    ok = True
    for fps in args.fps:
        r = measure(fps, args.seconds, runs, args.browser)
        print(f"{r['fps_target']:8.0f} {r['server_fps']:11.1f} {r['client_fps']:11.1f} "
              f"{r['frame_ms']:9.3f} {r['clients']:8.0f}")
        ok &= r["server_fps"] >= min(fps, TARGET_FPS) * 0.97
    print(f"target {TARGET_FPS:.0f} frames/s with two helicopters: {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
