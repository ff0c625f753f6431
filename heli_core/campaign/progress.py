"""The command line's view of a running campaign: a tqdm bar on a terminal (iterations done
of the total, runs done, measured throughput, ETA), and on anything else (a log file, CI)
one line every ``status_seconds`` in the same tqdm format, without carriage returns.

    bar = ProgressBar()
    run_campaign(config, out, executor, log=bar.write, on_progress=bar)
    bar.close()
"""

from __future__ import annotations

import os
import sys
import time
from typing import IO

from tqdm import tqdm

from .runner import CampaignProgress


def _columns(file: IO[str]) -> int:
    try:
        return os.get_terminal_size(file.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


class ProgressBar:
    """Callable on_progress for run_campaign; `write` prints a line without breaking the bar."""

    def __init__(self, file: IO[str] | None = None, interactive: bool | None = None,
                 status_seconds: float = 60.0) -> None:
        self.file = file or sys.stderr
        self.interactive = self.file.isatty() if interactive is None else interactive
        self.status_seconds = status_seconds
        self._bar: tqdm | None = None
        self._last_time = -float("inf")
        self._last_line = ""

    def __call__(self, progress: CampaignProgress) -> None:
        postfix = f"runs {progress.runs_done}/{progress.runs_total}"
        if not self.interactive:
            now, line = time.monotonic(), self.line(progress)
            done = progress.iterations_done >= progress.iterations_total
            if (now - self._last_time >= self.status_seconds or done) and line != self._last_line:
                self._last_time, self._last_line = now, line
                self.file.write(line + "\n")
                self.file.flush()
            return
        if self._bar is None:
            sized = _columns(self.file) > 0  # a terminal that reports no size (a bare pty) gets 80 columns
            self._bar = tqdm(total=progress.iterations_total, initial=progress.iterations_at_start, unit="it",
                             desc="campaign", file=self.file, dynamic_ncols=sized, ncols=None if sized else 80,
                             nrows=None if sized else 24,
                             smoothing=0.1)
        self._bar.set_postfix_str(postfix, refresh=False)
        self._bar.update(progress.iterations_done - self._bar.n)

    @staticmethod
    def line(progress: CampaignProgress) -> str:
        """tqdm's meter for a progress, its rate the one measured since the start."""
        return tqdm.format_meter(progress.iterations_done, progress.iterations_total, progress.elapsed,
                                 prefix="campaign", unit="it", rate=progress.throughput, ascii=True,
                                 initial=progress.iterations_at_start,
                                 postfix=f"runs {progress.runs_done}/{progress.runs_total}")

    def write(self, line: str) -> None:
        if self._bar is not None:
            self._bar.write(line, file=sys.stdout)
        else:
            print(line, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
