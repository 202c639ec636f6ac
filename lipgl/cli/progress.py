"""A minimal terminal progress bar for long renders.

The bar only appears when the stream is a terminal and the work has already
taken longer than ``delay`` seconds, so short commands and piped output stay
clean. No third-party dependency: a dozen lines do not justify one.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Report ``done`` out of ``total`` items on one self-overwriting line.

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
    """

    def __init__(
        self,
        total: int,
        label: str = "rendering",
        enabled: bool = True,
        stream: TextIO | None = None,
        delay: float = 1.0,
    ) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and bool(getattr(self.stream, "isatty", lambda: False)())
        self.delay = delay
        self._start = time.monotonic()
        self._shown = False
        self._last_draw = 0.0

    def __call__(self, done: int, total: int | None = None) -> None:
        # Trackers learn the frame count only once the video is open.
        if total:
            self.total = int(total)
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._start < self.delay and done < self.total:
            return
        # Redraw at most ten times a second: terminals are slow.
        if self._shown and done < self.total and now - self._last_draw < 0.1:
            return
        self._shown = True
        self._last_draw = now
        fraction = min(done / self.total, 1.0)
        width = 30
        filled = int(round(fraction * width))
        rate = done / max(now - self._start, 1e-9)
        self.stream.write(
            f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] "
            f"{done}/{self.total} frames, {rate:5.1f} fps"
        )
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line, if one was drawn."""
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False
