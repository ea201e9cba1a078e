"""A progress bar with an ETA for long commands, on stderr.

On a terminal it redraws one line (`\\r`); in a log (not a terminal) it writes a line at most
every few seconds and at the end, so logs stay short.
"""
from __future__ import annotations

import sys
import time
from typing import Optional, TextIO


class ProgressBar:
    def __init__(self, total: int, label: str, stream: Optional[TextIO] = None, enabled: bool = True,
                 width: int = 28, log_every_s: float = 5.0) -> None:
        self.total, self.label, self.done = max(int(total), 1), label, 0
        self.stream = stream or sys.stderr
        self.enabled, self.width, self.log_every = enabled, width, log_every_s
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.t_drawn = -1e9

    def advance(self, n: int = 1, note: str = "") -> None:
        self.done = min(self.done + n, self.total)
        now = time.perf_counter()
        if not self.enabled:
            return
        if self.done == self.total or (self.tty and now - self.t_drawn > 0.1) or now - self.t_drawn > self.log_every:
            self.t_drawn = now
            self._draw(now, note)

    def _draw(self, now: float, note: str) -> None:
        elapsed = now - self.t0
        frac = self.done / self.total
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        bar = "#" * int(round(frac * self.width))
        text = (f"{self.label} [{bar:<{self.width}}] {self.done}/{self.total} {elapsed:5.1f} s"
                + (f", ETA {eta:4.0f} s" if self.done < self.total else "") + (f"  {note}" if note else ""))
        end = "\n" if (not self.tty or self.done == self.total) else ""
        self.stream.write(("\r" if self.tty else "") + text + end)
        self.stream.flush()

    def finish(self, note: str = "") -> None:
        if self.done < self.total:
            self.advance(self.total - self.done, note)
