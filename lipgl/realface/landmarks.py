"""Automatic facial landmarks with mediapipe FaceMesh (optional extra ``lipgl[track]``).

The paper tracks hand-drawn marks and names automatic lip tracking as the open
problem; this module replaces the marks by mediapipe's FaceMesh, reduced to a
documented lipgl landmark scheme of 48 points (:data:`SCHEME`).

Why ``mediapipe==0.10.14`` is pinned (``pip install 'lipgl[track]'``):
its wheel still ships the FaceMesh model, so tracking works offline and nothing
is downloaded at run time; releases >= 0.10.30 ship no model, and 0.10.15 to
0.10.21 force ``numpy < 2``.

FaceMesh runs in static-image mode (``static_image_mode=True``,
``refine_landmarks=True``, ``max_num_faces=1``): every frame is detected on its
own, so the result for a frame does not depend on the frames before it and a
run is repeatable.

Coordinates: mediapipe returns coordinates normalised to the image, (x, y) in
[0, 1]; they are converted at the edge to lipgl pixels, ``x_px = x * W``,
``y_px = y * H`` (x right, y down, origin at the top-left corner of the image,
so the centre of pixel (r, c) is (c + 0.5, r + 0.5)).

Missing faces: in :func:`track_video`, a frame where no face is found is
*reported* in :attr:`TrackResult.missing`. Runs of at most ``max_gap``
consecutive missing frames are filled by linear interpolation between the
detected frames on either side (held at the clip's ends); a longer run raises
:class:`~lipgl.errors.LandmarkError` listing the frames, and a clip with no face
at all raises one naming the file.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lipgl import video
from lipgl._checks import check_count
from lipgl.errors import LandmarkError, LipglError, VideoError
from lipgl.model.provenance import Clip

# The scheme this module fills, its names re-exported (``landmarks.SCHEME``, ``.MOUTH``..):
# defined, with the geometry of its points, in lipgl.model.scheme.
from lipgl.model.scheme import (  # noqa: F401
    BROWS,
    EYE_OUTER,
    INNER_LIP,
    MOUTH,
    OUTER_LIP,
    SCHEME,
    SCHEME_ID,
    SCHEME_NAME,
    STABLE,
    LandmarkScheme,
    inter_ocular,
    mouth_opening,
)
from lipgl.model.track import Track

__all__ = [
    "detect_landmarks",
    "find_face",
    "eye_openness",
    "track_video",
    "TrackResult",
    "fill_gaps",
]

# ---------------------------------------------------------------------------
# Detection
# ---------------------------------------------------------------------------
_INSTALL_HINT = "install the tracking extra: pip install 'lipgl[track]'"


@contextlib.contextmanager
def _native_stderr_silenced():
    """Send file descriptor 2 to /dev/null for a while.

    mediapipe's C++ graph and TFLite print INFO/WARNING lines straight to the
    process's stderr when the graph starts; they would break the CLI's
    one-line error messages and clutter every run. Python-level errors are
    unaffected (they are raised, not printed, inside this block).
    """
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


@functools.lru_cache(maxsize=1)
def _face_mesh():
    """One FaceMesh in static-image mode, shared (each image is processed alone)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # protobuf deprecation noise from mediapipe's import
            import mediapipe as mp
    except ImportError as exc:
        raise LandmarkError(
            f"automatic landmarks need mediapipe, which is not installed ({exc}); {_INSTALL_HINT}"
        ) from exc
    try:
        with _native_stderr_silenced():
            mesh = mp.solutions.face_mesh.FaceMesh(
                static_image_mode=True, refine_landmarks=True, max_num_faces=1
            )
            mesh.process(np.zeros((64, 64, 3), np.uint8))  # TFLite logs on its first run
        return mesh
    except Exception as exc:  # mediapipe raises plain RuntimeErrors about its graph/model
        raise LandmarkError(
            f"mediapipe FaceMesh could not start ({exc}); lipgl needs mediapipe==0.10.14, "
            f"whose wheel ships the model: {_INSTALL_HINT}"
        ) from exc


def _face_marks(image: np.ndarray, what: str):
    """FaceMesh's landmarks of the one face in ``image`` (None: no face), and (W, H)."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise LandmarkError(
            f"{what} needs an (H, W, 3) uint8 RGB image, got shape {image.shape} "
            f"dtype {image.dtype}"
        )
    height, width = image.shape[:2]
    mesh = _face_mesh()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # protobuf's GetPrototype deprecation, once per process
        result = mesh.process(np.ascontiguousarray(image))
    if not result.multi_face_landmarks:
        return None, (width, height)
    return result.multi_face_landmarks[0].landmark, (width, height)


def detect_landmarks(image: np.ndarray) -> np.ndarray | None:
    """Detect the scheme's landmarks on one image.

    Parameters
    ----------
    image : (H, W, 3) uint8
        RGB image.

    Returns
    -------
    (N, 2) float64 or None
        The :data:`SCHEME` points in lipgl pixel coordinates (x, y), or None when
        no face is found.

    Raises
    ------
    LandmarkError
        mediapipe is missing, or ``image`` is not an (H, W, 3) uint8 array.
    """
    marks, size = _face_marks(image, "detect_landmarks")
    if marks is None:
        return None
    xy = np.array([[marks[i].x, marks[i].y] for i in SCHEME.mesh_indices], dtype=np.float64)
    # mediapipe is normalised to the image: convert to pixels at the edge
    return xy * np.array(size, dtype=np.float64)


# FaceMesh indices per eye: upper lid, lower lid, the two corners. Not scheme points:
# the lids are fitted by nobody, they only tell a blink (lipgl.realface.bases).
def find_face(index: int, frame: np.ndarray) -> np.ndarray | None:
    """:func:`detect_landmarks` as a frame finder (``lipgl.drive.likeness.clip_faces``'s ``find``).

    ``index`` (the frame's number in its clip) is not needed: every frame is detected on its own.
    """
    return detect_landmarks(frame)


_EYELIDS = ((159, 145, 33, 133), (386, 374, 362, 263))


def eye_openness(image: np.ndarray) -> float | None:
    """How open the eyes are on one image: lid gap over eye width, mean of both eyes.

    About 0.25-0.4 for open eyes on the shared clips, under 0.1 mid-blink.

    Returns
    -------
    float or None
        None when no face is found.

    Raises
    ------
    LandmarkError
        As :func:`detect_landmarks`.
    """
    marks, (width, height) = _face_marks(image, "eye_openness")
    if marks is None:
        return None

    def at(i: int) -> np.ndarray:
        return np.array([marks[i].x * width, marks[i].y * height])

    ratios = [
        np.linalg.norm(at(up) - at(down)) / max(np.linalg.norm(at(a) - at(b)), 1e-9)
        for up, down, a, b in _EYELIDS
    ]
    return float(np.mean(ratios))


# ---------------------------------------------------------------------------
# Tracking a clip
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class TrackResult:
    """Landmarks of every frame of a clip.

    Attributes
    ----------
    track : lipgl.model.track.Track
        All scheme points (``indices`` = 0..N-1), ``T`` frames, ``fps`` of the
        clip (divided by ``step`` when frames were skipped).
    image_size : (int, int)
        (W, H) of the frames.
    missing : tuple of int
        Indices (in the returned track) of frames where no face was found and
        whose points were interpolated or held.
    source : str
        The clip the points came from.
    frame_numbers : tuple of int
        For each track frame, its frame number in the clip (``i * step``).
    """

    track: Track
    image_size: tuple[int, int]
    missing: tuple[int, ...]
    source: str = ""
    frame_numbers: tuple[int, ...] = ()

    @property
    def points(self) -> np.ndarray:
        """(T, N, 2) float64 scheme points per frame."""
        return self.track.points


def fill_gaps(
    points: list[np.ndarray | None], max_gap: int = 5, source: str = "the clip"
) -> tuple[np.ndarray, tuple[int, ...]]:
    """Fill frames without a face by interpolation (the documented policy).

    Parameters
    ----------
    points : list of (N, 2) float arrays or None, length T
        Per-frame detections; None where no face was found.
    max_gap : int
        Longest run of consecutive missing frames that is filled. Inner runs are
        interpolated linearly between their neighbours; runs at the start or end
        hold the nearest detected frame.
    source : str
        Named in error messages.

    Returns
    -------
    filled : (T, N, 2) float64
    missing : tuple of int
        The frames that were filled.

    Raises
    ------
    LandmarkError
        No frame has a face, or a run of missing frames is longer than max_gap.
    """
    found = [i for i, p in enumerate(points) if p is not None]
    if not found:
        raise LandmarkError(
            f"no face found in any of the {len(points)} frames of {source}; lipgl's tracker "
            "needs a frontal face in view"
        )
    missing = tuple(i for i, p in enumerate(points) if p is None)
    runs: list[list[int]] = []
    for i in missing:
        if runs and runs[-1][-1] == i - 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    too_long = [r for r in runs if len(r) > max_gap]
    if too_long:
        spans = ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else str(r[0]) for r in too_long)
        raise LandmarkError(
            f"no face found in {source} for more than {max_gap} consecutive frames "
            f"(frames {spans}); cut the clip or raise max_gap"
        )
    out = np.empty((len(points), *points[found[0]].shape), dtype=np.float64)
    for i in found:
        out[i] = points[i]
    for run in runs:
        before, after = run[0] - 1, run[-1] + 1
        for i in run:
            if before < 0:
                out[i] = out[after]
            elif after >= len(points):
                out[i] = out[before]
            else:
                t = (i - before) / (after - before)
                out[i] = (1.0 - t) * out[before] + t * out[after]
    return out, missing


def track_video(
    path: str | Path,
    max_gap: int = 5,
    progress: Callable[[int, int], None] | None = None,
    step: int = 1,
    max_frames: int | None = None,
) -> TrackResult:
    """Track the scheme's landmarks on every frame of a video.

    Parameters
    ----------
    path : str or Path
        Any video PyAV/FFmpeg can read (MP4, MPEG-1, FLV, ...).
    max_gap : int
        Longest run of frames without a face that is interpolated (see
        :func:`fill_gaps`); longer runs raise LandmarkError.
    progress : callable(done, total) or None
        Called after each tracked frame (total is the clip's frame count as
        probed, or 0 when unknown).
    step : int
        Track every ``step``-th frame only (the track's fps is divided by it).
    max_frames : int or None
        Stop after this many tracked frames.

    Returns
    -------
    TrackResult

    Raises
    ------
    VideoError
        The file is missing or is not a readable video.
    LandmarkError
        No face in the clip, a too-long gap, or mediapipe is missing.
    """

    path = Path(path)
    if step < 1:
        raise LandmarkError(f"step must be >= 1, got {step}")
    if not path.is_file():
        raise VideoError(f"video {path} does not exist (or is not a file)")
    if max_gap < 0:
        raise LandmarkError(f"max_gap must be >= 0, got {max_gap}")
    if max_frames is not None:
        check_count(max_frames, "max_frames", LandmarkError)
    _face_mesh()  # fail on a missing mediapipe before decoding anything
    info = video.probe(path)  # raises VideoError naming the file when it is not a video
    fps = float(info["fps"])
    total = int(info.get("frames") or 0)
    detections: list[np.ndarray | None] = []
    numbers: list[int] = []
    size: tuple[int, int] | None = None
    for i, frame in enumerate(video.read_frames(path)):
        if i % step:
            continue
        if size is None:
            size = (int(frame.shape[1]), int(frame.shape[0]))
        try:
            detections.append(detect_landmarks(frame))
        except LipglError:
            raise
        except Exception as exc:  # mediapipe's own RuntimeErrors: say which frame
            raise LandmarkError(f"{path}, frame {i}: mediapipe FaceMesh failed: {exc}") from exc
        numbers.append(i)
        if progress is not None:
            progress(i + 1, total)
        if max_frames is not None and len(detections) >= max_frames:
            break
    if not detections:
        raise VideoError(f"{path} has no video frames")
    points, missing = fill_gaps(detections, max_gap=max_gap, source=str(path))
    track = Track(
        points=points,
        indices=np.arange(SCHEME.n, dtype=np.int64),
        fps=fps / step if fps > 0 else 25.0 / step,
        image_size=size,
        scheme=SCHEME_ID,
        clip=Clip.of(path),
    )
    return TrackResult(
        track=track,
        image_size=size,
        missing=missing,
        source=str(path),
        frame_numbers=tuple(numbers),
    )
