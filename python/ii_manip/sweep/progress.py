"""A small text progress bar on stderr: samples done, rate and estimated time left."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar", "format_duration"]


def format_duration(seconds: float) -> str:
    """``h:mm:ss`` (or ``--:--`` when unknown)."""
    if not seconds == seconds or seconds == float("inf") or seconds < 0:  # NaN, inf
        return "--:--"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}"


class ProgressBar:
    """Progress of ``total`` units of work, redrawn at most every ``min_interval`` seconds.

    On a terminal the line is redrawn in place; otherwise (a log file, a pipe) a full line is
    written at most every ``log_interval`` seconds so logs stay short. The rate and the ETA
    count only the work done since the bar was created, so a resumed sweep's ETA is not
    distorted by chunks that were already on disk.

    Parameters
    ----------
    total : units of work in all (samples)
    initial : units already done before the bar started (resumed chunks)
    label : text in front of the bar
    enabled : False makes every method a no-op
    stream : where to write (stderr by default)
    """

    def __init__(
        self,
        total: int,
        *,
        initial: int = 0,
        label: str = "sweep",
        unit: str = "samples",
        enabled: bool = True,
        stream: TextIO | None = None,
        min_interval: float = 0.2,
        log_interval: float = 10.0,
    ) -> None:
        self.total = int(total)
        self.done = int(initial)
        self._initial = int(initial)
        self.label = label
        self.unit = unit
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._interval = min_interval if self._tty else log_interval
        self._start = time.monotonic()
        self._last_draw = -float("inf")
        self._width = 0
        self._drawn_done = -1
        if self.enabled:
            self._draw(force=True)

    def update(self, amount: int) -> None:
        """Record ``amount`` more units of finished work."""
        self.done += int(amount)
        if self.enabled:
            self._draw(force=self.done >= self.total)

    def refresh(self) -> None:
        """Redraw if due (keeps the rate and ETA fresh while a long chunk runs)."""
        if self.enabled:
            self._draw()

    def line(self) -> str:
        """The current progress line."""
        elapsed = time.monotonic() - self._start
        fresh = self.done - self._initial
        rate = fresh / elapsed if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = left / rate if rate > 0 else float("nan")
        frac = self.done / self.total if self.total else 1.0
        width = 24
        filled = int(frac * width)
        bar = "#" * filled + "-" * (width - filled)
        return (
            f"{self.label} [{bar}] {self.done:,}/{self.total:,} {self.unit} {100 * frac:5.1f}%"
            f"  {rate:,.0f}/s  elapsed {format_duration(elapsed)}  ETA {format_duration(eta)}"
        )

    def _draw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_draw < self._interval:
            return
        self._last_draw = now
        self._drawn_done = self.done
        text = self.line()
        if self._tty:
            pad = " " * max(0, self._width - len(text))
            self.stream.write("\r" + text + pad)
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self, message: str | None = None) -> None:
        """Final redraw, end the line, and optionally print a message."""
        if not self.enabled:
            return
        if self._drawn_done != self.done:
            self._draw(force=True)
        if self._tty:
            self.stream.write("\n")
        if message:
            self.stream.write(message + "\n")
        self.stream.flush()
