"""Footage for dubbing: frames decoded in order and looped to a length, a face per frame.

Frames are streamed: a decoder thread fills a bounded queue (:func:`footage_frames`),
so memory does not grow with the footage's length. A driver longer than the
footage plays it back and forth (``loop="pingpong"``, Wav2Lip's habit) or from the
start again (``"repeat"``); ``"none"`` stops at the footage's end. Back-and-forth
needs the frames in reverse, so it keeps the decoded frames of one pass; the
pipeline (:func:`lipgl.dub.run.dub_frames`) plays a footage too long for that
memory budget from the start again instead, and says so.

Faces are found with mediapipe FaceMesh in *tracking* mode (``static_image_mode=
False``): the face detector runs only when the track is lost, the landmark model on
the tracked crop, about 5 ms a 1920x1080 frame on the 2-core machine instead of 7.5
ms (static mode). A footage that loops has each frame's points kept, so a looped
frame is found once (:func:`frame_faces`); that function can also find every n-th
frame only and interpolate between (an approximation for speed, off by default).
Each stage runs in a thread of its own behind a bounded queue (:func:`run_ahead`).
"""

from __future__ import annotations

import queue
import threading
import warnings
from collections.abc import Callable, Iterable, Iterator
from fractions import Fraction
from functools import partial
from pathlib import Path
from typing import TypeVar

import numpy as np

from lipgl import video
from lipgl.errors import InputError, LandmarkError, VideoError
from lipgl.realface import landmarks as lm

__all__ = [
    "FaceTracker",
    "LOOPS",
    "STANDARD_RATES",
    "footage_frames",
    "footage_indices",
    "footage_rate",
    "frame_faces",
    "run_ahead",
]

LOOPS = ("pingpong", "repeat", "none")
_END = object()
_DECODER = "lipgl-dub-decoder"
_T = TypeVar("_T")


#: The frame rates footage is made at (film, PAL, NTSC and their multiples, exact).
STANDARD_RATES = tuple(
    Fraction(n, d)
    for n, d in (
        (10, 1), (12, 1), (25, 2), (15000, 1001), (15, 1), (24000, 1001), (24, 1), (25, 1),
        (30000, 1001), (30, 1), (48, 1), (50, 1), (60000, 1001), (60, 1), (100, 1),
        (120000, 1001), (120, 1),
    )
)  # fmt: skip
# An average rate this close (relative) to a standard one is that rate: 24 and 24000/1001
# lie 0.1 % apart, and a container that stores times in whole milliseconds (FLV) makes
# 2 s of 30000/1001 footage average 29.9697 fps (CREMA-D's clips), 0.0011 % off.
_RATE_TOLERANCE = 4e-4


def footage_rate(fps: float | None) -> tuple[float | None, bool]:
    """The footage's frame rate from the probed one, and whether it is a standard rate.

    Parameters
    ----------
    fps : float or None
        ``lipgl.video.probe(path)["fps"]``: the stream's average rate (0 when the
        file gives none).

    Returns
    -------
    (float or None, bool)
        The nearest of :data:`STANDARD_RATES` where ``fps`` lies within 0.04 % of it
        (as a float: ``lipgl.video.write_video`` writes ``30000 / 1001`` as exactly
        30000/1001 frames a second), else ``fps`` itself; None when the file gives no
        rate. The flag is False for a rate that is no standard one: an odd rate, or
        the average of a variable frame rate (a phone's recording), which
        ``probe`` cannot tell apart.
    """
    if not fps or not (0 < float(fps) < float("inf")):
        return None, False
    value = float(fps)
    nearest = min(STANDARD_RATES, key=lambda rate: abs(float(rate) - value))
    if abs(float(nearest) - value) <= _RATE_TOLERANCE * float(nearest):
        return float(nearest), True
    return value, False


def footage_indices(count: int, frames: int, loop: str = "pingpong") -> np.ndarray:
    """Which footage frame each output frame shows.

    Parameters
    ----------
    count : int
        Output frames wanted (the driver's length).
    frames : int
        Frames in the footage (>= 1).
    loop : {"pingpong", "repeat", "none"}

    Returns
    -------
    (T,) int64
        Footage frame indices; ``T = count``, or ``min(count, frames)`` for "none".
    """
    if loop not in LOOPS:
        raise InputError(f"loop must be one of {', '.join(LOOPS)}, got {loop!r}")
    if frames < 1:
        raise VideoError("the footage has no video frames")
    t = np.arange(count if loop != "none" else min(count, frames), dtype=np.int64)
    if loop == "repeat" or frames == 1:
        return t % frames
    if loop == "none":
        return t
    period = 2 * frames - 2  # 0 1 .. F-1 F-2 .. 1, then again
    phase = t % period
    return np.where(phase < frames, phase, period - phase)


def _put(out: queue.Queue, item, stop: threading.Event) -> bool:
    """Put ``item`` unless told to stop first; False when stopped."""
    while not stop.is_set():
        try:
            out.put(item, timeout=0.05)
            return True
        except queue.Full:
            continue
    return False


def _produce(make, out: queue.Queue, stop: threading.Event, failure: list) -> None:
    try:
        items = make()  # made, run and closed in this thread
        try:
            for item in items:
                if not _put(out, item, stop):
                    return
        finally:
            close = getattr(items, "close", None)
            if close is not None:
                close()
    except BaseException as exc:  # handed to the consuming thread
        failure.append(exc)
    _put(out, _END, stop)


def run_ahead(
    make: Callable[[], Iterable[_T]], queue_size: int = 4, name: str = "lipgl-dub-worker"
) -> Iterator[_T]:
    """The items of ``make()``, produced in a thread of their own through a bounded queue.

    The stages of a dub (decoding, face tracking, rendering, encoding) spend most
    of their time in C code that releases the GIL (FFmpeg, mediapipe, llvmpipe,
    x264), so a stage in its own thread runs beside the others on the second core.
    The thread starts at once: its set-up overlaps the caller's.

    Parameters
    ----------
    make : callable() -> iterable
        Called in the worker thread; the iterable (a generator) is run and closed
        there too, so anything it makes belongs to that thread.
    queue_size : int
        Items that may wait for the consumer: the memory this stage may hold.
    name : str
        The thread's name.

    Returns
    -------
    iterator
        The items of ``make()``, in order; an exception in the worker is raised
        after the items before it. Its ``close()`` (call it when stopping early, or
        on an error) stops the worker and waits for it.
    """
    return _Ahead(make, queue_size, name)


class _Ahead:
    """The consuming end of :func:`run_ahead`."""

    def __init__(self, make, queue_size: int, name: str) -> None:
        self._items: queue.Queue = queue.Queue(maxsize=queue_size)
        self._stop = threading.Event()
        self._failure: list = []
        self._done = False
        self._thread = threading.Thread(
            target=_produce, args=(make, self._items, self._stop, self._failure), name=name,
            daemon=True,
        )  # fmt: skip
        self._thread.start()

    def __iter__(self) -> _Ahead:
        return self

    def __next__(self):
        if self._done:
            raise StopIteration
        try:
            item = self._items.get()
        except BaseException:  # an interruption while waiting: stop the worker too
            self.close()
            raise
        if item is _END:
            self.close()
            if self._failure:
                raise self._failure[0]
            raise StopIteration
        return item

    def close(self) -> None:
        """Stop the worker (it notices within 50 ms, or after the item it is making)."""
        self._done = True
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join()

    def __del__(self) -> None:
        self._stop.set()  # never left waiting on a full queue for ever


def footage_frames(
    path: str | Path,
    indices: np.ndarray,
    queue_size: int = 4,
) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(footage index, frame)`` for every entry of ``indices``, decoding as it goes.

    Parameters
    ----------
    path : str or Path
    indices : (T,) int
        From :func:`footage_indices`: increasing runs (a pass) and, for ping-pong,
        decreasing runs (played from the frames kept of the pass before).
    queue_size : int
        Decoded frames that may wait in the decoder's queue.

    Yields
    ------
    (int, (H, W, 3) uint8)
        The frame is the caller's to change.
    """
    path = Path(path)
    indices = np.asarray(indices, dtype=np.int64)
    if indices.size == 0:
        return
    frames = int(indices.max()) + 1
    kept: list[np.ndarray] | None = None
    reverse = bool(indices.size > 1 and (np.diff(indices) < 0).any())
    source: Iterator[np.ndarray] | None = None
    position = -1  # footage index of the last frame taken from `source`
    current: np.ndarray | None = None
    try:
        for want in indices:
            want = int(want)
            if kept is not None and want < len(kept) and (want < position or source is None):
                yield want, kept[want].copy()
                continue
            if source is None or want < position:
                if source is not None:
                    source.close()  # stops and joins the previous pass's decoder thread
                source = run_ahead(partial(video.read_frames, path), queue_size, _DECODER)
                position = -1
            while position < want:
                try:
                    current = next(source)
                except StopIteration:
                    raise VideoError(
                        f"{path}: decoding stopped at frame {position + 1} of {frames}"
                    ) from None
                position += 1
                if reverse and kept is None and position == 0:
                    kept = []  # the caller checked that a pass fits (see run.dub_frames)
                if kept is not None and len(kept) == position:
                    kept.append(current)
            if kept is not None and position == frames - 1 and source is not None:
                source.close()  # a pass is complete: the rest plays from `kept`
                source = None
            # A frame kept for playing backwards is copied (the caller may change it);
            # otherwise the decoder's fresh array is handed over as it is.
            yield want, current.copy() if kept is not None else current
    finally:
        if source is not None:
            source.close()  # stops and joins the decoder thread, also when stopped early


_MAX_STEP = 0.05  # head motion per frame, in inter-ocular distances, that is interpolated


def _smooth(a: np.ndarray, b: np.ndarray, frames: int) -> bool:
    """Whether the head moved little enough from ``a`` to ``b`` to interpolate between."""
    stable = list(lm.STABLE)
    step = float(np.linalg.norm(b[stable].mean(axis=0) - a[stable].mean(axis=0)))
    return step <= _MAX_STEP * frames * float(lm.inter_ocular(a))


def frame_faces(
    frames: Iterable[tuple[int, np.ndarray]],
    find: Callable[[int, np.ndarray], np.ndarray | None],
    every: int = 1,
    remember: bool = False,
) -> Iterator[tuple[int, np.ndarray, np.ndarray | None]]:
    """``(index, frame, face)`` for each ``(index, frame)``, in order.

    With ``every = 1`` the face of every frame is ``find(index, frame)``. With
    ``every = n > 1`` (an approximation, off by default: see docs/dub.md), ``find``
    sees every n-th frame of a run of consecutive footage frames, and the points of
    the frames between are the linear interpolation, by frame index, of the found
    frames on either side: up to ``n - 1`` frames wait for the next found one. A run
    ends where the indices jump (a loop, a resampled frame rate, the end): its last
    waiting frame is found, the others interpolated. Next to a frame without a face,
    and where the head moved more than 5 % of the inter-ocular distance a frame
    between the two found frames (a cut, a sudden turn), every frame is found.

    Parameters
    ----------
    frames : iterable of (int, (H, W, 3) uint8)
        Footage frames (:func:`footage_frames`).
    find : callable(index, frame) -> (48, 2) or None
        The face finder (:meth:`FaceTracker.find`, or known points).
    every : int
        Find the face on every ``every``-th frame (>= 1).
    remember : bool
        Keep each frame's points, so that a frame that comes again (a loop) is not
        found again: about 1 kB a frame.

    Yields
    ------
    (int, (H, W, 3) uint8, (48, 2) float64 or None)
    """
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise InputError(f"track_every must be a whole number >= 1, got {every!r}")
    known: dict[int, np.ndarray | None] | None = {} if remember else None
    waiting: list[tuple[int, np.ndarray]] = []  # consecutive frames after `anchor`, not found
    anchor: tuple[int, np.ndarray | None] | None = None  # the last frame `find` saw

    def run_to(index: int, frame: np.ndarray):
        # Find `index`, then settle the frames waiting before it; all of them, in order.
        nonlocal anchor
        start, before = anchor if anchor is not None else (index, None)
        face = find(index, frame)
        anchor = (index, face)
        guess = before is not None and face is not None and _smooth(before, face, index - start)
        for i, waited in waiting:
            if not guess:  # a face lost or found in between, or a jump (a cut): no guessing
                point = find(i, waited)
            else:
                w = (i - start) / (index - start)
                point = (1.0 - w) * before + w * face
            yield i, waited, point
        waiting.clear()
        yield index, frame, face

    def end_run():
        # The indices jump (or stop): the last waiting frame is found, the rest settled.
        if waiting:
            yield from run_to(*waiting.pop())

    def kept(items):
        for item in items:
            if known is not None:
                known[item[0]] = item[2]
            yield item

    for index, frame in frames:
        index = int(index)
        if known is not None and index in known:
            yield from kept(end_run())
            yield index, frame, known[index]
            continue
        previous = waiting[-1][0] if waiting else (anchor[0] if anchor is not None else None)
        follows = previous is not None and index == previous + 1
        if waiting and not follows:
            yield from kept(end_run())
        elif every > 1 and follows and anchor[1] is not None and len(waiting) < every - 1:
            waiting.append((index, frame))
            continue
        yield from kept(run_to(index, frame))
    yield from kept(end_run())


class FaceTracker:
    """mediapipe FaceMesh in tracking mode, reduced to the lipgl scheme, cached per frame.

    Parameters
    ----------
    min_inter_ocular : float
        Faces whose outer eye corners are closer than this (pixels) are treated
        as not found (a few-pixel face cannot carry a mouth).
    cache : bool
        Keep every frame's points, so a looped frame is found once (about 1 kB a
        frame); off when no frame comes twice.
    """

    def __init__(self, min_inter_ocular: float = 16.0, cache: bool = True) -> None:
        lm._face_mesh()  # a missing mediapipe fails here, with the install hint
        import mediapipe as mp

        with lm._native_stderr_silenced(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._mesh = mp.solutions.face_mesh.FaceMesh(
                static_image_mode=False, refine_landmarks=True, max_num_faces=1
            )
            # TFLite logs on its first run: run it here, silenced (no face: no track state).
            self._mesh.process(np.zeros((64, 64, 3), np.uint8))
        self.min_inter_ocular = float(min_inter_ocular)
        self._cache: dict[int, np.ndarray | None] | None = {} if cache else None

    def find(self, index: int, frame: np.ndarray) -> np.ndarray | None:
        """The scheme points ``(48, 2)`` float64 of footage frame ``index``, or None."""
        if self._cache is not None and index in self._cache:
            return self._cache[index]
        h, w = frame.shape[:2]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                result = self._mesh.process(np.ascontiguousarray(frame))
            except Exception as exc:  # mediapipe's RuntimeErrors: say which frame
                raise LandmarkError(f"frame {index}: mediapipe FaceMesh failed: {exc}") from exc
        points = None
        if result.multi_face_landmarks:
            marks = result.multi_face_landmarks[0].landmark
            xy = np.array([[marks[i].x, marks[i].y] for i in lm.SCHEME.mesh_indices])
            points = xy * np.array([w, h], dtype=np.float64)
            if float(lm.inter_ocular(points)) < self.min_inter_ocular:
                points = None
        if self._cache is not None:
            self._cache[index] = points
        return points

    def close(self) -> None:
        self._mesh.close()
