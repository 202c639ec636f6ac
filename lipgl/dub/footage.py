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
ms (static mode). Landmarks are cached per footage frame, so a looped frame is
found once.
"""

from __future__ import annotations

import queue
import threading
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from lipgl import video
from lipgl.errors import InputError, LandmarkError, VideoError
from lipgl.realface import landmarks as lm

__all__ = ["FaceTracker", "LOOPS", "footage_frames", "footage_indices"]

LOOPS = ("pingpong", "repeat", "none")
_END = object()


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


def _decode(path: Path, out: queue.Queue, stop: threading.Event, failure: list) -> None:
    try:
        for frame in video.read_frames(path):
            while not stop.is_set():
                try:
                    out.put(frame, timeout=0.05)
                    break
                except queue.Full:
                    continue
            if stop.is_set():
                return
    except BaseException as exc:  # handed to the consuming thread
        failure.append(exc)
    _put_end(out, stop)


def _put_end(out: queue.Queue, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            out.put(_END, timeout=0.05)
            return
        except queue.Full:
            continue


def _passes(path: Path, queue_size: int) -> Iterator[np.ndarray]:
    """One decoding pass in a thread of its own, through a bounded queue."""
    frames: queue.Queue = queue.Queue(maxsize=queue_size)
    stop = threading.Event()
    failure: list = []
    thread = threading.Thread(
        target=_decode, args=(path, frames, stop, failure), name="lipgl-dub-decoder", daemon=True
    )
    thread.start()
    try:
        while True:
            item = frames.get()
            if item is _END:
                break
            yield item
        if failure:
            raise failure[0]
    finally:
        stop.set()
        thread.join()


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
    for want in indices:
        want = int(want)
        if kept is not None and want < len(kept) and (want < position or source is None):
            yield want, kept[want].copy()
            continue
        if source is None or want < position:
            if source is not None:
                source.close()  # stops and joins the previous pass's decoder thread
            source = _passes(path, queue_size)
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
    if source is not None:
        source.close()


class FaceTracker:
    """mediapipe FaceMesh in tracking mode, reduced to the lipgl scheme, cached per frame.

    Parameters
    ----------
    min_inter_ocular : float
        Faces whose outer eye corners are closer than this (pixels) are treated
        as not found (a few-pixel face cannot carry a mouth).
    """

    def __init__(self, min_inter_ocular: float = 16.0) -> None:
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
        self._cache: dict[int, np.ndarray | None] = {}

    def find(self, index: int, frame: np.ndarray) -> np.ndarray | None:
        """The scheme points ``(48, 2)`` float64 of footage frame ``index``, or None."""
        if index in self._cache:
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
        self._cache[index] = points
        return points

    def close(self) -> None:
        self._mesh.close()
