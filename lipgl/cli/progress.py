"""The CLI's progress bar over a long step (tracking, rendering, dubbing, a batch), drawn by tqdm.

The bar only appears when the stream is a terminal and the work has already
taken longer than ``delay`` seconds, so short commands and piped output stay
clean. tqdm does the rate, the ETA, the redraw throttling and the terminal width;
this module keeps the CLI's one small calling convention on top of it:
``with progress_bar(args, total, label=...) as bar:``, then ``bar(done)`` or
``bar(done, total)`` from the work; the bar closes with the block.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import TextIO

from tqdm import tqdm

__all__ = ["Progress", "progress_bar"]

#: a known total: a bar, the count, elapsed<remaining (the ETA), the rate
_KNOWN = (
    "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt}{unit} "
    "[{elapsed}<{remaining}, {rate_noinv_fmt}{postfix}]"
)
#: an unknown total (or a count past the expected one): the count, elapsed and rate, no ETA
_UNKNOWN = "{desc}: {n_fmt}{unit} [{elapsed}, {rate_noinv_fmt}{postfix}]"


class _Bar(tqdm):
    # No monitor thread: the CLI's commands count their threads (the encoder's,
    # batch workers that fork), and nothing here needs a stalled bar redrawn.
    monitor_interval = 0

    #: (count, clock time) at the first item and at the latest, set by Progress
    first: tuple[int, float] | None = None
    latest: tuple[int, float] | None = None

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # A terminal that reports no size (0x0: a pseudo-terminal nobody sized, as
        # `script` or `docker run -t` make) comes out of tqdm as -1 columns and rows,
        # and tqdm then draws nothing at all; such a terminal is taken as of unknown
        # size instead (a line that is not trimmed).
        measure = self.dynamic_ncols
        if measure:

            def shape(fp):
                columns, rows = measure(fp)
                return (
                    columns if columns and columns > 0 else None,
                    rows if rows and rows > 0 else None,
                )

            self.dynamic_ncols = shape
            self.ncols, self.nrows = shape(self.fp)

    @property
    def format_dict(self):
        shown = super().format_dict
        # tqdm's rate is a moving average over the redraws after the first item.
        # Where it has none (before a second item, and on the closing line, where
        # tqdm would average over the whole run, start-up included) the rate is
        # the average from the first item to the latest, or "?" (rate 0) before a
        # second one: never one diluted by the start-up.
        if shown.get("rate") is None:
            shown["rate"] = 0.0
            if self.first is not None and self.latest is not None:
                (count, since), (now, at) = self.first, self.latest
                if now > count and at > since:
                    shown["rate"] = (now - count) / (at - since)
        # The closing line shows the time at the latest item, not at close(): the
        # work after the last item (the bases' selection after the tracking) is
        # not this step's.
        if self.disable and self.latest is not None and hasattr(self, "start_t"):
            shown["elapsed"] = max(self.latest[1] - self.start_t, 0.0)
        return shown


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class Progress:
    """Report ``done`` out of ``total`` items on one self-overwriting line (tqdm's).

    A known total shows a bar, ``done/total``, the time elapsed, the time left
    and the rate; an unknown one (``total <= 0``, e.g. a dub, whose frame count
    comes from the speech, or a clip being tracked before it is probed) shows the
    count, the time elapsed and the rate, without a bar or an ETA. The rate
    leaves out the start-up before the first item (opening the video, making the
    GL context, the first frame's shader compile), which would otherwise make it
    look low and the ETA long for the first seconds of the run.

    Parameters
    ----------
    total : int
        Number of items expected (frames); 0 or less when unknown.
    label : str
        Word shown before the bar.
    enabled : bool
        False turns the bar off (``--quiet``).
    stream : TextIO, optional
        Where to draw; standard error by default. Nothing is drawn unless it is
        a terminal.
    delay : float
        Seconds to wait before the bar first appears.
    clock : callable() -> float
        Monotonic seconds (a parameter so that tests can drive the time).
    """

    #: what the items are (a subclass may count clips)
    unit = "frames"

    def __init__(
        self,
        total: int,
        label: str = "rendering",
        enabled: bool = True,
        stream: TextIO | None = None,
        delay: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total: int | None = int(total) if total and int(total) > 0 else None
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = bool(enabled) and _is_terminal(self.stream)
        self.delay = delay
        self._started = False
        self._bar: tqdm | None = None
        if not self.enabled:
            return
        self._bar = _Bar(
            total=self.total,
            desc=label,
            unit=f" {self.unit}",
            bar_format=_KNOWN if self.total else _UNKNOWN,
            file=self.stream,
            delay=max(delay, 1e-9),  # never drawn at construction, before the clock is set
            mininterval=0.1,  # terminals are slow: ten redraws a second at most
            dynamic_ncols=True,
            leave=True,
        )
        # tqdm's own clock hook (its tests drive time the same way)
        self._bar._time = clock
        self._bar.start_t = self._bar.last_print_t = clock()

    def note(self) -> str:
        """Text after the rate, e.g. how many items failed; none by default."""
        return ""

    def __call__(self, done: int, total: int | None = None) -> None:
        # Trackers learn the frame count only once the video is open.
        if total and int(total) > 0:
            self.total = int(total)
        bar = self._bar
        if bar is None or bar.disable:
            return
        done = int(done)
        bar.latest = (done, bar._time())
        # A count past the expected total (a probe that undercounted) is shown as a
        # count: never "64/1", never a full bar while the work goes on.
        known = self.total is not None and done <= self.total
        bar.total = self.total if known else None
        bar.bar_format = _KNOWN if known else _UNKNOWN
        note = self.note().strip()
        if note != (bar.postfix or ""):
            bar.set_postfix_str(note, refresh=False)
        if not self._started and done > 0:
            # The first item: the rate is measured from here, start-up left out.
            self._started = True
            bar.n = bar.last_print_n = done
            bar.first = bar.latest
            bar.last_print_t = bar.latest[1]
            if bar.last_print_t >= bar.start_t + bar.delay:
                bar.refresh()
            return
        bar.update(done - bar.n)

    def close(self) -> None:
        """End the bar's line (with the final count), if one was drawn."""
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()  # the bar's line ends however the work ended


def progress_bar(args: argparse.Namespace, total: int, label: str = "rendering") -> Progress:
    """A command's bar over ``total`` items (0: unknown), off with ``--quiet``."""
    return Progress(total, label=label, enabled=not args.quiet)
