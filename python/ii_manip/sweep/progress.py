"""Progress of a sweep or a region map on stderr, drawn by tqdm: units done, rate and time left.

On a terminal, and in Jupyter (where it is a widget), the bar is ``tqdm.auto``'s, redrawn in
place. Anywhere else (a log file, a pipe) a bar redrawn in place would leave one long line of
carriage returns, so whole lines are written instead: one at the start, one at most every
``log_interval`` seconds, and one at the end.

tqdm is imported when the first bar is shown (``tqdm.auto``, which brings asyncio and the
notebook check, only for a bar in place), so that ``progress=False`` and log output do not pay
for it at start-up.
"""

from __future__ import annotations

import sys
import time
from collections.abc import MutableMapping
from functools import cache
from typing import Any, TextIO

__all__ = ["ProgressBar"]


@cache
def _in_place_class() -> type:
    from tqdm.auto import tqdm as auto_tqdm

    class _InPlace(auto_tqdm):
        """``tqdm.auto``'s bar, without the monitor thread.

        The monitor only matters for bars that skip updates (``miniters`` > 1); these bars
        draw every update that is due, so it would be one more thread per sweep for nothing.
        """

        monitor_interval = 0

    return _InPlace


@cache
def _log_lines_class() -> type:
    from tqdm import std

    class _LogLines(std.tqdm):
        """A tqdm bar that writes each display as a whole line and never a carriage return."""

        monitor_interval = 0
        _LINE = (
            "{desc} [{bar:24}] {count} {unit} {percentage:5.1f}%  {rate_text}/s  "
            "elapsed {elapsed}  ETA {remaining}"
        )

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            self._shown: float | None = None
            # tqdm's stubs overload __init__ on the iterable; the caller's arguments pass through.
            super().__init__(  # type: ignore[call-overload]
                *args, bar_format=self._LINE, ascii="-#", leave=False, **kwargs
            )

        @property
        def format_dict(self) -> MutableMapping[str, Any]:
            d = super().format_dict
            # Never cut to a terminal's width (tqdm reads COLUMNS where it finds no terminal).
            d["ncols"] = None
            d["count"] = f"{self.n:,}/{self.total:,}"
            fresh = self.n - d["initial"]
            elapsed = d["elapsed"]
            d["rate_text"] = f"{fresh / elapsed:,.0f}" if elapsed > 0 else "0"
            return d

        def display(self, msg: str | None = None, pos: int | None = None) -> None:
            if msg == "":  # tqdm clearing the bar: there is nothing on the line to clear
                return
            self.fp.write((self.__str__() if msg is None else msg) + "\n")
            self.fp.flush()
            self._shown = self.n

        def clear(self, nolock: bool = False) -> None:
            """Lines once written stay (tqdm.write would otherwise send a carriage return)."""

        def close(self) -> None:
            # The last line must show the final count; tqdm's own close would redraw in place.
            if not self.disable and self._shown != self.n:
                self.refresh()
            super().close()

    return _LogLines


def __getattr__(name: str) -> Any:
    # The bar classes, built (and tqdm imported) on first use.
    if name == "_InPlace":
        return _in_place_class()
    if name == "_LogLines":
        return _log_lines_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no such method, or a closed file
        return False


def _in_notebook() -> bool:
    """Running in a Jupyter kernel (the test ``tqdm.autonotebook`` makes)."""
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    try:
        shell = ipython.get_ipython()
        return shell is not None and "IPKernelApp" in shell.config
    except Exception:  # an IPython too old or too unusual to tell
        return False


class ProgressBar:
    """Progress of ``total`` units of work, shown by tqdm.

    On a terminal, or in Jupyter when writing to stderr, ``tqdm.auto`` draws the bar in
    place, at most every ``min_interval`` seconds. Otherwise (a log file, a pipe) whole lines
    are written, at most every ``log_interval`` seconds and once more at the end, so that logs
    stay short. The rate and the ETA are averages over the work done since the bar was
    created, so a resumed sweep's ETA is not distorted by chunks that were already on disk.

    Parameters
    ----------
    total : int
        Units of work in all (samples, cells).
    initial : int
        Units already done before the bar started (resumed chunks).
    label : str
        Text in front of the bar.
    unit : str
        Name of the units.
    enabled : bool
        False shows nothing and makes every method a no-op.
    stream : file, optional
        Where to write (stderr by default).
    min_interval, log_interval : float
        Least seconds between two redraws in place, and between two written lines.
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
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self._bar: Any = None
        if not enabled:
            return
        in_place = _isatty(self.stream) or (stream is None and _in_notebook())
        self._bar = (_in_place_class() if in_place else _log_lines_class())(
            total=int(total),
            initial=int(initial),
            desc=label,
            unit=unit,
            file=self.stream,
            mininterval=min_interval if in_place else log_interval,
            miniters=1,  # every update may draw (when due): no skipped counts to tune
            smoothing=0.0,  # the rate is the average since the start
        )

    def update(self, amount: int) -> None:
        """Record ``amount`` more units of finished work."""
        if self._bar is not None:
            self._bar.update(int(amount))

    def refresh(self) -> None:
        """Redraw if due (keeps the rate and ETA fresh while a long chunk runs)."""
        bar = self._bar
        if bar is None or bar.disable:
            return
        # tqdm's clock and its record of the last draw, which its own update() throttles by.
        now = getattr(bar, "_time", time.time)()
        if now - bar.last_print_t >= bar.mininterval:
            bar.refresh()
            bar.last_print_t = now
            bar.last_print_n = bar.n

    def close(self, message: str | None = None) -> None:
        """End the bar (showing the final count), then optionally print a message."""
        if self._bar is None:
            return
        self._bar.close()
        if message:
            self.stream.write(message + "\n")
            self.stream.flush()
