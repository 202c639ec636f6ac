"""A minimal terminal progress bar for long renders.

The bar only appears when the stream is a terminal and the work has already
taken longer than ``delay`` seconds, so short commands and piped output stay
clean. No third-party dependency: a dozen lines do not justify one.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["Progress", "format_duration"]


def format_duration(seconds: float) -> str:
    """``75.4`` -> ``"1:15"``, ``3725`` -> ``"1:02:05"`` (whole seconds, rounded down)."""
    whole = max(int(seconds), 0)
    hours, rest = divmod(whole, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


class Progress:
    """Report ``done`` out of ``total`` items on one self-overwriting line.

    The line shows the items done, the rate, the time elapsed since the bar was
    made, and an estimate of the time left. The rate is measured from the first
    completed item, not from construction: start-up (opening the video, making
    the GL context, the first frame's shader compile) would otherwise make the
    rate look low and the estimate long for the whole run.

    Parameters
    ----------
    total : int
        Number of items expected (frames).
    label : str
        Word shown before the bar.
    enabled : bool
        False turns the bar off (``--quiet``).
    stream : TextIO, optional
        Where to draw; standard error by default.
    delay : float
        Seconds to wait before the bar first appears.
    clock : callable() -> float
        Monotonic seconds (a parameter so that tests can drive the time).
    """

    def __init__(
        self,
        total: int,
        label: str = "rendering",
        enabled: bool = True,
        stream: TextIO | None = None,
        delay: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and bool(getattr(self.stream, "isatty", lambda: False)())
        self.delay = delay
        self._clock = clock
        self._start = clock()
        self._first: tuple[int, float] | None = None  # (done, time) at the first report
        self._shown = False
        self._last_draw = 0.0
        self._last_width = 0

    def rate(self, done: int, now: float) -> float | None:
        """Items per second since the first completed item, or None before a second one."""
        if self._first is None:
            return None
        first_done, first_time = self._first
        if done <= first_done or now <= first_time:
            return None
        return (done - first_done) / (now - first_time)

    #: what the items are, and how their rate is shown (a subclass may count clips)
    unit = "frames"

    def speed(self, rate: float | None) -> str:
        """The rate as shown on the bar."""
        return f"{rate:5.1f} fps" if rate else "  --- fps"

    def note(self) -> str:
        """Text after the count, e.g. how many items failed; none by default."""
        return ""

    def line(self, done: int, now: float) -> str:
        """The bar's text for ``done`` items at clock time ``now`` (without the ``\\r``)."""
        fraction = min(done / self.total, 1.0)
        width = 30
        filled = int(round(fraction * width))
        rate = self.rate(done, now)
        elapsed = format_duration(now - self._start)
        if done >= self.total:
            timing = f"{elapsed} elapsed"
        elif rate:
            timing = f"{elapsed} elapsed, ETA {format_duration((self.total - done) / rate)}"
        else:
            timing = f"{elapsed} elapsed, ETA --:--"
        return (
            f"{self.label} [{'#' * filled}{'.' * (width - filled)}] "
            f"{done}/{self.total} {self.unit}{self.note()}, {self.speed(rate)}, {timing}"
        )

    def __call__(self, done: int, total: int | None = None) -> None:
        # Trackers learn the frame count only once the video is open.
        if total:
            self.total = int(total)
        now = self._clock()
        if self._first is None and done > 0:
            self._first = (done, now)
        if not self.enabled:
            return
        if now - self._start < self.delay and done < self.total:
            return
        # Redraw at most ten times a second: terminals are slow.
        if self._shown and done < self.total and now - self._last_draw < 0.1:
            return
        self._shown = True
        self._last_draw = now
        # Pad with spaces: a shorter line (an ETA that lost a digit) must cover the last one.
        text = self.line(done, now)
        self.stream.write(f"\r{text:<{self._last_width}}")
        self._last_width = len(text)
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line, if one was drawn."""
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False
