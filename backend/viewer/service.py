"""The 3D view: one viser server per backend, a playback thread, GUI controls.

``ViewerService(port)`` is created by the backend's lifespan; ``start()`` opens the viser server
(its own page and websocket, on ``port`` or the next free one: read back with ``.port``),
``stop()`` closes it and frees the port. ``load(primary, compare)`` puts one or two simulated
runs in the scene as helicopters ``/a`` and ``/b`` with their reference ghosts; a thread then
poses the frames at ``fps`` (one ``server.atomic()`` block per frame), driven by the GUI (play,
pause, restart, time slider, speed 0.25x-4x, loop) or by the methods of the same names.

viser keeps the scene in its persistent message buffer, so every browser sees the animation and
one that (re)connects is sent the current scene. The server owns a thread and an event loop:
start it in the service process only, never in a worker (``start`` refuses).
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any, Sequence

import viser

from heli_core.scenarios import get_scenario
from heli_core.simulate import SimulationResult

from . import model as M
from .guard import SECRET_HEADER, guarded_serve, new_secret
from .scene import PALETTE, HelicopterNodes, build_helicopter, build_stage, offsets

log = logging.getLogger("helitune.viewer")
SPEEDS: dict[str, float] = {"0.25x": 0.25, "0.5x": 0.5, "1x": 1.0, "2x": 2.0, "4x": 4.0}
PREFIXES = ("/a", "/b")
CAMERAS = {1: ((1.55, -1.75, 1.2), (0.25, 0.0, 0.55)),  # (position, look_at) for 1 and 2 helicopters
           2: ((2.1, -2.3, 1.45), (0.25, 0.0, 0.5))}
READOUT_PERIOD = 0.1  # [s] wall time between readout refreshes while playing


class ViewerError(RuntimeError):
    """The viewer is not running, or was asked to run where it must not."""


@dataclass
class Run:
    """One loaded helicopter: its poses, its scene nodes and what the readout shows."""

    prefix: str
    title: str
    traj: M.Trajectory
    nodes: HelicopterNodes
    summary: dict[str, Any]


def in_worker_process() -> bool:
    """True inside a pool or dask worker, where a viser server must never be started."""
    if multiprocessing.current_process().daemon:
        return True
    distributed = sys.modules.get("distributed")  # a dask worker has it imported; never import it here
    if distributed is None:
        return False
    try:
        distributed.get_worker()
        return True
    except (AttributeError, ValueError):
        return False


def _deg(x: float) -> str:
    return f"{math.degrees(x):+7.1f}°"


class ViewerService:
    """The viser server, the loaded runs and their playback."""

    def __init__(self, port: int = 8080, host: str = "127.0.0.1", *, fps: float = 30.0,
                 label: str = "HeliTune 3D") -> None:
        if not 1.0 <= fps <= 240.0:
            raise ValueError(f"fps must be in [1, 240], got {fps}")
        self.requested_port = int(port)
        self.host = host
        self.fps = float(fps)
        self.label = label
        self.frames_sent = 0
        self._server: viser.ViserServer | None = None
        self._port: int | None = None
        self._secret: str | None = None
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._runs: list[Run] = []
        self._duration = 0.0
        self._t = 0.0
        self._playing = False
        self._speed = 1.0
        self._loop = True
        self._last_readout = 0.0
        self._gui: dict[str, Any] = {}

    # ------------------------------------------------------------------ lifecycle
    @property
    def running(self) -> bool:
        return self._server is not None

    @property
    def server(self) -> viser.ViserServer:
        if self._server is None:
            raise ViewerError("the viewer is not running")
        return self._server

    @property
    def port(self) -> int | None:
        """The port the server got (the requested one, or the next free one)."""
        return self._port

    @property
    def upstream_headers(self) -> dict[str, str]:
        """What a request to viser's port must carry (the proxy's, and tests' probes)."""
        return {SECRET_HEADER: self._secret} if self._secret is not None else {}

    @property
    def url(self) -> str | None:
        if self._port is None:
            return None
        host = "127.0.0.1" if self.host in ("0.0.0.0", "", "::") else self.host
        return f"http://{host}:{self._port}"

    def start(self) -> "ViewerService":
        if self._server is not None:
            return self
        if in_worker_process():
            raise ViewerError("the viser server runs in the service process only, not in a worker")
        self._secret = new_secret()  # only the proxy may reach viser's port (backend.viewer.guard)
        with guarded_serve(self._secret):
            server = viser.ViserServer(host=self.host, port=self.requested_port, label=self.label, verbose=False)
        self._server = server
        self._port = server.get_port()
        # offline and local: no share button, and a client's share request opens no tunnel
        server.gui.configure_theme(show_share_button=False, brand_color=PALETTE[0])
        server.request_share_url = lambda *args, **kwargs: None  # type: ignore[method-assign]
        server.scene.set_up_direction("+z")
        self._frame_camera(2)
        build_stage(server.scene)
        self._build_gui()
        self._stop.clear()
        self._thread = threading.Thread(target=self._playback_loop, name="viewer-playback", daemon=True)
        self._thread.start()
        log.info("3D viewer (viser) at %s", self.url)
        return self

    def stop(self) -> None:
        """Stop the playback thread and the server; the port is free when this returns."""
        server = self._server
        if server is None:
            return
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._thread = None
        with self._lock:
            self._server = None
            self._runs = []
            self._gui = {}
            self._playing = False
        server.stop()

    def __enter__(self) -> "ViewerService":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        gui = self.server.gui
        g = self._gui
        g["info"] = gui.add_markdown("**Nothing loaded.** Load a run from the dashboard's 3D tab "
                                     "or `POST /api/viewer/load`.", order=0)
        g["buttons"] = gui.add_button_group("Playback", ("Play", "Pause", "Restart"), order=1)
        g["time"] = self._add_time_slider(1.0, ())
        g["speed"] = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value="1x", order=3)
        g["loop"] = gui.add_checkbox("Loop", True, order=4)
        g["readout"] = gui.add_markdown("", order=5)

        @g["buttons"].on_click
        def _(event: Any) -> None:
            {"Play": self.play, "Pause": self.pause, "Restart": self.restart}[event.target.value]()

        @g["speed"].on_update
        def _(event: Any) -> None:
            self.set_speed(SPEEDS[event.target.value])

        @g["loop"].on_update
        def _(event: Any) -> None:
            self.set_loop(bool(event.target.value))

    def _add_time_slider(self, duration: float, marks: Sequence[tuple[float, str]]) -> Any:
        slider = self.server.gui.add_slider("Time [s]", min=0.0, max=max(duration, 0.01), step=0.01,
                                            initial_value=0.0, marks=tuple(marks) or None, order=2)

        @slider.on_update
        def _(event: Any) -> None:
            if event.client is not None:  # a user dragged it; our own per-frame updates have no client
                self.seek(float(event.target.value))

        return slider

    # ------------------------------------------------------------------ loading
    def load(self, primary: SimulationResult, compare: SimulationResult | None = None, *,
             titles: Sequence[str] | None = None, autoplay: bool = True) -> dict[str, Any]:
        """Show ``primary`` (and ``compare`` beside it) from t = 0; returns what ``status`` adds."""
        results = [primary] + ([compare] if compare is not None else [])
        titles = list(titles or [])
        with self._lock:
            server = self.server
            for run in self._runs:
                run.nodes.remove()
            self._runs = []
            places = offsets(len(results))
            for k, res in enumerate(results):
                prefix = PREFIXES[k]
                title = titles[k] if k < len(titles) and titles[k] else self._default_title(prefix, res)
                scen = get_scenario(res.scenario)
                # a disturbance after the run's end is never reached: no marker for it
                dist = [(d.axis, d.start, d.magnitude) for d in scen.disturbances
                        if d.start <= res.options.t_final]
                nodes = build_helicopter(server.scene, prefix, offset=places[k], color=PALETTE[k],
                                         title=title, disturbances=dist)
                summary = {"prefix": prefix, "title": title, "controller": res.controller,
                           "scenario": res.scenario, "rmse": float(res.rmse), "diverged": bool(res.diverged),
                           "t_end": float(res.t_end),
                           "disturbances": [{"axis": a, "start": s, "magnitude": m} for a, s, m in dist],
                           "actuators": res.actuators.to_dict() if res.actuators else None}
                self._runs.append(Run(prefix, title, M.trajectory(res.time, res.series), nodes, summary))
            self._duration = max(run.traj.duration for run in self._runs)
            self._frame_camera(len(self._runs))
            marks = sorted({(d["start"], d["axis"]) for run in self._runs
                            for d in run.summary["disturbances"] if 0 < d["start"] < self._duration})
            marks = [(0.0, "0")] + marks + [(self._duration, f"{self._duration:g}")]
            self._gui["time"].remove()
            self._gui["time"] = self._add_time_slider(self._duration, marks)
            self._gui["info"].content = self._info_markdown()
            self._t = 0.0
            self._render_locked(force_readout=True)
            self._playing = autoplay
        self._wake.set()
        return {"duration": self._duration, "helicopters": [r.summary for r in self._runs]}

    def _frame_camera(self, n: int) -> None:
        """Aim the camera (of new and connected browsers) at n helicopters side by side."""
        position, look_at = CAMERAS[min(n, 2)]
        server = self.server
        server.initial_camera.position = position
        server.initial_camera.look_at = look_at
        for client in server.get_clients().values():
            client.camera.position = position
            client.camera.look_at = look_at

    @staticmethod
    def _default_title(prefix: str, res: SimulationResult) -> str:
        tag = prefix.strip("/").upper()
        return f"{tag}: {res.controller} · {res.scenario} · RMSE {res.rmse:.4g}" + (" (diverged)" if res.diverged else "")

    def _info_markdown(self) -> str:
        lines = []
        for run in self._runs:
            s = run.summary
            extra = f", diverged at {s['t_end']:.2f} s" if s["diverged"] else ""
            lines.append(f"- **{run.title}**{extra}")
        dist = {(d["axis"], d["start"]) for run in self._runs for d in run.summary["disturbances"]}
        if dist:
            lines.append("- disturbances: " + ", ".join(f"{a} at {s:g} s" for a, s in sorted(dist, key=lambda x: x[1])))
        lines.append("- ghost: reference attitude (eps_d, theta_d, psi_d)")
        lines.append("- a red rotor disc: that rotor's thrust is held at its limit (it needs more)")
        return "\n".join(lines)

    # ------------------------------------------------------------------ playback controls
    def play(self) -> None:
        with self._lock:
            if not self._runs:
                return
            if self._t >= self._duration:
                self._t = 0.0
            self._playing = True
        self._wake.set()

    def pause(self) -> None:
        with self._lock:
            self._playing = False
            if self._runs:
                self._render_locked(force_readout=True)

    def restart(self) -> None:
        self.seek(0.0)
        self.play()

    def seek(self, t: float) -> None:
        """Jump to time t (clamped to the run) and send that frame."""
        with self._lock:
            if not self._runs:
                return
            self._t = min(max(float(t), 0.0), self._duration)
            self._render_locked(force_readout=True)

    def set_speed(self, speed: float) -> None:
        if not 0.25 <= speed <= 4.0:
            raise ValueError(f"speed must be in [0.25, 4], got {speed}")
        with self._lock:
            self._speed = float(speed)
            dropdown = self._gui.get("speed")
            label = next((k for k, v in SPEEDS.items() if v == speed), None)
            if dropdown is not None and label is not None:
                dropdown.value = label

    def set_loop(self, loop: bool) -> None:
        with self._lock:
            self._loop = bool(loop)
            if "loop" in self._gui:
                self._gui["loop"].value = self._loop

    # ------------------------------------------------------------------ frames
    def _advance_locked(self, dt: float) -> None:
        t = self._t + dt * self._speed
        if t >= self._duration:
            if self._loop and self._duration > 0:
                t = math.fmod(t, self._duration)
            else:
                t = self._duration
                self._playing = False
        self._t = t

    def _render_locked(self, force_readout: bool = False) -> None:
        """One animation frame at the current time: every pose in one atomic block."""
        server = self.server
        with server.atomic():
            for run in self._runs:
                run.nodes.apply(run.traj, run.traj.index_at(self._t))
            self._gui["time"].value = round(self._t, 2)
            now = time.perf_counter()
            if force_readout or now - self._last_readout >= READOUT_PERIOD:
                self._gui["readout"].content = self._readout_markdown()
                self._last_readout = now
        self.frames_sent += 1

    def _readout_markdown(self) -> str:
        head = "| t = " + f"{self._t:.2f} s" + " | " + " | ".join(r.prefix.strip("/").upper() for r in self._runs) + " |"
        rows = [head, "|---|" + "---:|" * len(self._runs)]
        samples = [(r, r.traj.index_at(self._t)) for r in self._runs]
        for name, ref, err in (("roll ε", "eps_d", "e_eps"), ("pitch θ", "theta_d", "e_theta"), ("yaw ψ", "psi_d", "e_psi")):
            key = {"eps_d": "eps", "theta_d": "theta", "psi_d": "psi"}[ref]
            rows.append(f"| {name} | " + " | ".join(_deg(r.traj.angles[key][i]) for r, i in samples) + " |")
            rows.append("| ref | " + " | ".join(_deg(r.traj.angles[ref][i]) for r, i in samples) + " |")
            rows.append("| error | " + " | ".join(_deg(r.traj.angles[err][i]) for r, i in samples) + " |")
        for name, applied, demanded, flags in (("front F_f", "F_f", "F_f_demand", "saturated_front"),
                                               ("back F_b", "F_b", "F_b_demand", "saturated_back")):
            rows.append(f"| {name} | " + " | ".join(
                f"{r.traj.angles[applied][i]:+.2f} N" + (f" ⚠ needs {r.traj.angles[demanded][i]:+.1f}"
                                                         if getattr(r.traj, flags)[i] else "")
                for r, i in samples) + " |")
        active = sorted({f"{d['axis']} (since {d['start']:g} s)" for r in self._runs
                         for d in r.summary["disturbances"] if self._t >= d["start"]})
        if active:
            rows.append("")
            rows.append("**disturbance:** " + ", ".join(active))
        return "\n".join(rows)

    def _playback_loop(self) -> None:
        period = 1.0 / self.fps
        last = time.perf_counter()
        next_tick = last
        while not self._stop.is_set():
            if not self._playing:
                self._wake.wait(0.25)
                self._wake.clear()
                last = next_tick = time.perf_counter()
                continue
            now = time.perf_counter()
            with self._lock:
                if self._playing and self._runs and self._server is not None:
                    self._advance_locked(now - last)
                    self._render_locked()
            last = now
            next_tick += period
            delay = next_tick - time.perf_counter()
            if delay < 0:  # fell behind: drop the lost ticks instead of bursting
                next_tick = time.perf_counter()
                delay = 0.0
            self._stop.wait(delay)

    # ------------------------------------------------------------------ inspection
    def node(self, name: str) -> Any:
        """The scene handle of a node by its full name (e.g. '/a/heli/travel')."""
        return self.server.scene._handle_from_node_name[name]

    def node_names(self) -> list[str]:
        with self._lock:
            return [n for run in self._runs for n in run.nodes.names]

    @property
    def t(self) -> float:
        return self._t

    @property
    def playing(self) -> bool:
        return self._playing

    def status(self) -> dict[str, Any]:
        with self._lock:
            return {
                "running": self.running, "url": self.url, "port": self._port,
                "clients": len(self._server.get_clients()) if self._server is not None else 0,
                "loaded": bool(self._runs), "playing": self._playing, "t": round(self._t, 4),
                "duration": self._duration if self._runs else None, "speed": self._speed, "loop": self._loop,
                "fps": self.fps, "frames_sent": self.frames_sent,
                "helicopters": [r.summary for r in self._runs],
            }


__all__ = ["ViewerService", "ViewerError", "SPEEDS", "in_worker_process"]
