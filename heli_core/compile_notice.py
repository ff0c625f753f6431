"""Say so when a simulation kernel is compiled instead of loaded from numba's on-disk cache.

A cold cache costs tens of seconds before the first simulation; without a word it looks like a
hang. numba broadcasts a "numba:compile" event only when it really compiles (after its disk
cache missed; numba's Event API), so listening to it costs nothing on the warm path.
`make setup` and the Docker build compile everything ahead (heli_core.warmup), so the notice
appears at run time only where the cache is cold (a new machine, a changed kernel, a
different CPU).
"""

from __future__ import annotations

import sys
import threading

from numba.core import event

# the cold compile of every entry point on the reference machine (docs/BENCHMARKS.md, "warm-up")
TYPICAL_COMPILE_SECONDS = 50
NOTICE = f"compiling the simulation kernel, about {TYPICAL_COMPILE_SECONDS} s, once (numba caches it on disk)"


class _CompileNotice(event.Listener):
    """Prints NOTICE to stderr at the first compile of a heli_core function in this process."""

    def __init__(self) -> None:
        self.printed = False
        self._lock = threading.Lock()

    def on_start(self, ev: event.Event) -> None:
        module = getattr(getattr(ev.data.get("dispatcher"), "py_func", None), "__module__", "") or ""
        if not module.startswith("heli_core"):
            return
        with self._lock:
            if self.printed:
                return
            self.printed = True
        print(NOTICE, file=sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        pass


LISTENER = _CompileNotice()
event.register("numba:compile", LISTENER)
