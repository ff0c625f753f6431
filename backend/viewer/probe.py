"""A minimal viser websocket client, for the tests and the bench (no browser).

It connects like viser's page does (subprotocol ``viser-v<version>``), announces a camera so
the server counts it as a client, then decodes every window the server sends
(zstd-compressed msgpack, see viser.infra._infra._message_producer): it records which scene
nodes exist, each node's latest orientation and colour, and counts the windows that pose a node.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import msgspec.msgpack
import viser
import websockets.exceptions
import websockets.sync.client
import zstandard
from viser._messages import ViewerCameraMessage

_CREATE_SKIP = {"SetOrientationMessage", "SetPositionMessage", "RemoveSceneNodeMessage",
                "SetSceneNodeVisibilityMessage", "SetSceneNodeClickableMessage"}


def decode_window(raw: bytes) -> list[dict[str, Any]]:
    """The messages of one server -> client websocket frame."""
    size = int.from_bytes(raw[0:8], "little")
    csize = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16:16 + csize], max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])


class ViserProbe:
    """Connect to ``ws_url`` in a background thread; ``close()`` to disconnect."""

    def __init__(self, url: str, headers: dict[str, str] | None = None) -> None:
        self.url = url.replace("http://", "ws://")
        self.nodes: set[str] = set()
        self.orientations: dict[str, tuple[float, ...]] = {}
        self.colors: dict[str, tuple[int, ...]] = {}  # as created, then as updated (SceneNodeUpdateMessage)
        self.windows = 0
        self.pose_windows = 0  # windows carrying at least one SetOrientationMessage: animation frames
        self.bytes = 0
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._ws = websockets.sync.client.connect(
            self.url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None, open_timeout=10,
            additional_headers=headers)  # viser's own port wants ViewerService.upstream_headers
        camera = ViewerCameraMessage(wxyz=(1.0, 0.0, 0.0, 0.0), position=(3.0, -3.0, 2.0), fov=1.0,
                                     near=0.01, far=100.0, image_height=480, image_width=640,
                                     look_at=(0.0, 0.0, 0.5), up_direction=(0.0, 0.0, 1.0))
        self._ws.send(msgspec.msgpack.encode(camera.as_serializable_dict()))
        self._thread = threading.Thread(target=self._run, name="viser-probe", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._closed.is_set():
                try:
                    raw = self._ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                if not isinstance(raw, bytes):
                    continue
                self._handle(raw)
        except websockets.exceptions.ConnectionClosed:
            pass

    def _handle(self, raw: bytes) -> None:
        messages = decode_window(raw)
        with self._lock:
            self.windows += 1
            self.bytes += len(raw)
            posed = False
            for m in messages:
                kind, name = m.get("type"), m.get("name")
                if not isinstance(name, str):
                    continue
                if kind == "RemoveSceneNodeMessage":
                    self.nodes.discard(name)
                    self.orientations.pop(name, None)
                elif kind == "SetOrientationMessage":
                    self.orientations[name] = tuple(m["wxyz"])
                    posed = True
                elif kind == "SceneNodeUpdateMessage":
                    if "color" in m.get("updates", {}):
                        self.colors[name] = tuple(m["updates"]["color"])
                elif kind.endswith("Message") and kind not in _CREATE_SKIP and "props" in m:
                    self.nodes.add(name)
                    if isinstance(m["props"], dict) and "color" in m["props"]:
                        self.colors[name] = tuple(m["props"]["color"])
            self.pose_windows += posed

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            return {"nodes": set(self.nodes), "orientations": dict(self.orientations), "colors": dict(self.colors),
                    "windows": self.windows, "pose_windows": self.pose_windows, "bytes": self.bytes}

    def wait_for(self, predicate: Any, timeout: float = 10.0) -> bool:
        """Poll ``predicate(probe)`` until true or timeout."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if predicate(self):
                    return True
            time.sleep(0.02)
        return False

    def close(self) -> None:
        self._closed.set()
        try:
            self._ws.close()
        finally:
            self._thread.join(timeout=2.0)

    def __enter__(self) -> "ViserProbe":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["ViserProbe", "decode_window"]
