"""Base sets from real video: choosing base frames.

Base selection (the paper's second method in Sec. 4.1)
------------------------------------------------------
:func:`select_base_frames` runs a PCA over the mouth points of every frame of a
clip (after a similarity alignment on the stable points, so that head motion
does not count as lip shape) and picks m frames that span the lip-shape space:
it starts from the most closed mouth (the paper's "N") and then adds, one at a
time, the frame farthest (in the top principal components) from all frames
chosen so far (farthest-point sampling). Farthest-point sampling reaches the
extremes of each component first, so the bases bracket the shapes of the clip
and the fit interpolates rather than extrapolates. :func:`select_open_eyed`
leaves out frames caught mid-blink (measured on the frames picked); frames named
by time and photos are measured too, and one with its eyes shut is refused
(``allow_blink=True`` keeps it, with a warning).

Across people (experiment B), :func:`lipgl.model.scheme.lip_motion` removes pose
and face size from a clip's lip points, and :func:`lipgl.model.scheme.retarget_mouth`
carries a driver's lip displacement onto another face.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from lipgl import video
from lipgl.errors import InputError, LandmarkError, LipglWarning
from lipgl.geometry import Similarity, warp_image
from lipgl.model.baseset import VISEMES, BaseSet
from lipgl.model.images import read_image
from lipgl.model.provenance import Clip, FrameSource
from lipgl.model.scheme import align_to_stable
from lipgl.model.shape import components_for_variance
from lipgl.realface import landmarks as lm

__all__ = [
    "BaseSelection",
    "bases_from_images",
    "check_scheme",
    "bases_from_video",
    "select_base_frames",
    "select_bases",
    "select_open_eyed",
    "BLINK",
    "SHUT",
    "SHUT_SHARE",
]

#: A frame whose eyes are open less than this share of the clip's median
#: (:func:`lipgl.realface.landmarks.eye_openness`) is a blink, or on its way there. The
#: shared clips' blinks measure 0.12-0.45, their eyes at rest 0.75-1.3.
BLINK = 0.75
#: Eyes open less than this (lid gap over eye width) are shut, whatever the other
#: frames or photos measure: open eyes measure 0.25-0.4 on the shared clips, and the
#: lowest frame of each of their blinks 0.05-0.07.
SHUT = 0.15
#: A frame named by time or a photo is refused when its eyes are open less than this
#: share of the face's at rest: the heart of a blink (the shared clips' lowest blink
#: frames measure 0.12-0.24 of their median), not the lowered lids of a glance down
#: (0.7-0.8), which the automatic choice, with frames to spare, leaves out at BLINK.
SHUT_SHARE = 0.5
#: Frames measured for the clip's median eye openness (evenly spaced).
_EYE_SAMPLE = 25


def _check_labels(labels: Sequence[str], where: str) -> None:
    """Refuse a viseme's name in lower case: ``a`` would be a base speech never finds."""
    for label in labels:
        if label != label.upper() and label.upper() in VISEMES:
            raise InputError(
                f"{where} label {label!r} is a viseme's name in lower case: speech maps its "
                f"phones onto {' '.join(VISEMES)} (capitals); write {label.upper()!r}, or "
                "give the base a name of its own"
            )


def _refuse_blinks(
    measured: Mapping[str, float | None],
    reference: float | None,
    reference_name: str,
    fix: str,
    allow_blink: bool,
) -> None:
    """Refuse (or, with ``allow_blink``, warn about) bases whose eyes are shut.

    A base caught mid-blink closes the eyes of every frame it weighs in. Each
    base's eye openness is compared with ``reference`` (the clip's eyes at rest,
    or the photos' median): under :data:`SHUT_SHARE` of it, or under :data:`SHUT`
    whatever it is, is a blink.

    Parameters
    ----------
    measured : dict of str -> float or None
        What each base is (``"photo 'U' (u.jpg)"``) -> its eye openness (None: no
        face measured, taken as open).
    reference : float or None
        Open eyes of this face; None: only :data:`SHUT` applies.
    reference_name, fix : str
        How the message names the reference, and what it suggests.
    """
    limit = max(SHUT, SHUT_SHARE * reference) if reference is not None else SHUT
    shut = {what: v for what, v in measured.items() if v is not None and v < limit}
    if not shut:
        return
    what, value = next(iter(shut.items()))
    also = f" (and {', '.join(list(shut)[1:])})" if len(shut) > 1 else ""
    told = (
        f"{what}{also} has the eyes shut or closing (openness {value:.2f}; "
        + (f"{reference_name} {reference:.2f}; " if reference is not None else "")
        + f"a blink is under {limit:.2f}): every frame it weighs in would squint"
    )
    if allow_blink:
        warnings.warn(f"{told}; kept, as allow_blink=True asks", LipglWarning, stacklevel=3)
        return
    raise LandmarkError(f"{told}; {fix}, or allow_blink=True to keep it")


def _default_indices(n: int) -> np.ndarray:
    if n == lm.SCHEME.n:
        return np.array(lm.MOUTH, dtype=np.int64)
    return np.arange(n, dtype=np.int64)


def select_base_frames(
    points: np.ndarray,
    m: int = 6,
    indices: Sequence[int] | None = None,
    exclude: Sequence[int] = (),
    variance: float = 0.95,
) -> np.ndarray:
    """Pick m frames whose lip shapes span the clip's lip-shape space.

    Method: (1) with the lipgl scheme (N = 48 points), align every frame on the
    STABLE points; (2) PCA over the selected points (default: the mouth) of all
    frames; keep the top components explaining ``variance`` of the variance
    (at most m - 1, at least 1); (3) seed with the most closed mouth (smallest
    vertical extent of the selected points, or the inner-lip opening with the
    scheme); (4) farthest-point sampling in the kept PC space.

    Parameters
    ----------
    points : (T, n, 2) float
        Points per frame.
    m : int
        Number of frames to pick, 1 <= m <= T - len(exclude).
    indices : sequence of int or None
        Points that describe the lip shape; default: ``MOUTH`` for the lipgl
        scheme, all points otherwise.
    exclude : sequence of int
        Frames that may not be picked (e.g. frames where no face was found).
    variance : float
        Fraction of the variance the kept components must explain.

    Returns
    -------
    (m,) int64 frame indices, in the order picked (the closed mouth first).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 3 or points.shape[2] != 2:
        raise InputError(f"points must be (T, n, 2), got shape {points.shape}")
    if not 0.0 < float(variance) <= 1.0:
        raise InputError(f"variance must be a fraction in (0, 1], got {variance!r}")
    count, n = points.shape[:2]
    allowed = np.setdiff1d(np.arange(count), np.asarray(exclude, dtype=np.int64))
    if not 1 <= m <= allowed.size:
        raise InputError(
            f"cannot pick {m} base frames from {allowed.size} usable frames "
            f"({count} in the clip, {count - allowed.size} excluded); choose 1 <= m <= "
            f"{allowed.size}"
        )
    idx = _default_indices(n) if indices is None else np.asarray(indices, dtype=np.int64)
    scheme = n == lm.SCHEME.n
    aligned = align_to_stable(points) if scheme else points
    shapes = aligned[:, idx, :]
    if not scheme:  # no stable points: remove translation only
        shapes = shapes - shapes.mean(axis=1, keepdims=True)
    flat = shapes.reshape(count, -1)
    centred = flat - flat[allowed].mean(axis=0)
    _, sing, vt = np.linalg.svd(centred[allowed], full_matrices=False)
    k = min(components_for_variance(sing**2, variance), max(m - 1, 1))
    coords = centred @ vt[:k].T  # (T, k)

    if scheme:
        opening = lm.mouth_opening(aligned)
    else:
        opening = shapes[..., 1].max(axis=1) - shapes[..., 1].min(axis=1)
    chosen = [int(allowed[np.argmin(opening[allowed])])]
    dist = np.linalg.norm(coords - coords[chosen[0]], axis=1)
    mask = np.full(count, False)
    mask[allowed] = True
    while len(chosen) < m:
        cand = np.where(mask, dist, -np.inf)
        cand[chosen] = -np.inf
        nxt = int(np.argmax(cand))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(coords - coords[nxt], axis=1))
    return np.array(chosen, dtype=np.int64)


@dataclass(frozen=True)
class BaseSelection:
    """A base set made from a clip, with where its frames came from.

    Attributes
    ----------
    baseset : lipgl.model.baseset.BaseSet
        m frames of the clip and their scheme points; triangles automatic.
    frames : (m,) int64
        Frame number of each base in the clip, in label order.
    track : lipgl.realface.landmarks.TrackResult
        The landmarks of the whole clip (missing frames reported there).
    """

    baseset: BaseSet
    frames: np.ndarray
    track: lm.TrackResult


def select_open_eyed(
    points: np.ndarray,
    m: int,
    exclude: Sequence[int],
    measure: Callable[[Sequence[int]], Mapping[int, float | None]],
) -> np.ndarray:
    """:func:`select_base_frames`, never picking a blink.

    A base caught mid-blink closes the eyes of every frame it weighs in, half-shut
    and ghosted (three of the four shared clips' automatic base sets had one). The
    frames picked are measured; any whose eye openness is under :data:`BLINK` of
    the clip's median is left out and the pick made again.

    Parameters
    ----------
    points, m, exclude :
        As for :func:`select_base_frames`.
    measure : callable(frames) -> dict of frame -> eye openness or None
        Measures the frames given (None: no face found there, taken as open); called
        first with an even sample of the clip for its median.

    Returns
    -------
    (m,) int64 frame indices, as :func:`select_base_frames`.
    """
    count = len(points)
    left_out = {int(i) for i in exclude}
    usable = [i for i in range(count) if i not in left_out]
    spots = np.linspace(0, len(usable) - 1, min(_EYE_SAMPLE, len(usable)))
    seen = dict(measure(sorted({usable[int(j)] for j in spots})))
    known = [v for v in seen.values() if v is not None]
    if not known:
        return select_base_frames(points, m=m, exclude=exclude)
    limit = BLINK * float(np.median(known))
    while True:
        frames = select_base_frames(points, m=m, exclude=sorted(left_out))
        todo = [int(f) for f in frames if int(f) not in seen]
        if todo:
            seen.update(measure(todo))
        blinks = {int(f) for f in frames if seen[int(f)] is not None and seen[int(f)] < limit}
        if not blinks or count - len(left_out | blinks) < m:
            return frames  # no blink, or no m open-eyed frames to pick from
        left_out |= blinks


def _frames_at(path: Path, frames: Sequence[int]) -> dict[int, np.ndarray]:
    """The decoded frames of these indices, by index (one pass, stopping at the last)."""
    want = set(int(f) for f in frames)
    images = {}
    for i, frame in enumerate(video.read_frames(path)):
        if i in want:
            images[i] = frame
        if len(images) == len(want):
            break
    if len(images) != len(want):
        raise InputError(f"{path}: frames {sorted(want - set(images))} could not be read")
    return images


def _eye_openness_at(path: Path, frames: Sequence[int]) -> dict[int, float | None]:
    return {i: lm.eye_openness(image) for i, image in _frames_at(path, frames).items()}


def _refuse_timed_blinks(
    path: Path,
    wanted: Mapping[str, float],
    frames: Sequence[int],
    count: int,
    missing: set[int],
    allow_blink: bool,
) -> None:
    """Refuse frames named by time whose eyes are shut, against the clip's eyes at rest.

    ``wanted`` (label -> seconds) and ``frames`` are in the same order; the clip's rest
    is the median of an even sample of its ``count`` frames (those without a face left
    out) and the named ones.
    """
    usable = [i for i in range(count) if i not in missing]
    spots = np.linspace(0, len(usable) - 1, min(_EYE_SAMPLE, len(usable)))
    sample = sorted({usable[int(j)] for j in spots} | set(frames))
    seen = _eye_openness_at(path, sample)
    known = [v for v in seen.values() if v is not None]
    _refuse_blinks(
        {
            f"{label} at {seconds:g} s (frame {frame})": seen[frame]
            for (label, seconds), frame in zip(wanted.items(), frames, strict=True)
        },
        float(np.median(known)) if known else None,
        f"the eyes at rest in {path} measure",
        "pick another time",
        allow_blink,
    )


def select_bases(
    path: str | Path,
    m: int = 6,
    at: Mapping[str, float] | None = None,
    labels: Sequence[str] | None = None,
    max_gap: int = 5,
    allow_blink: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> BaseSelection:
    """Build a base set from a clip: automatic PCA selection, or frames named by time.

    Parameters
    ----------
    path : str or Path
        The clip.
    m : int
        Number of bases for the automatic selection (ignored with ``at``).
    at : str, dict of label -> seconds, or None
        Frames by time, e.g. ``{"A": 1.04, "I": 2.0}``; the
        frame nearest to each time is taken.
    labels : sequence of str or None
        Labels for the automatic selection; default ``"B0".."B{m-1}"``.
    max_gap : int
        Passed to :func:`lipgl.realface.landmarks.track_video`.
    allow_blink : bool
        Keep a frame named by ``at`` whose eyes are shut (with a warning) instead
        of refusing it; the automatic selection never picks one.
    progress : callable(done, total) or None
        Called as the clip is tracked (:func:`lipgl.realface.landmarks.track_video`).

    Returns
    -------
    BaseSelection

    Raises
    ------
    LandmarkError
        A frame named by ``at`` caught mid-blink (named, with its openness), unless
        ``allow_blink``; no face at a named frame.
    """

    path = Path(path)
    # before the clip is tracked: a label speech would never find fails at once
    if isinstance(at, Mapping):
        _check_labels([str(label) for label in at], "at=")
    if labels is not None:
        _check_labels([str(label) for label in labels], "labels=")
    tracked = lm.track_video(path, max_gap=max_gap, progress=progress)
    points = tracked.points
    count = points.shape[0]
    fps = float(tracked.track.fps)
    missing = set(tracked.missing)
    if at is not None:
        if isinstance(at, str) or not isinstance(at, Mapping):
            raise InputError(
                f"at must map labels to seconds, e.g. {{'A': 1.04, 'I': 2.0}}; got {at!r}"
            )
        wanted = {str(label): float(seconds) for label, seconds in at.items()}
        if labels is not None:
            raise InputError("give either at= (which names the labels) or labels=, not both")
        names = list(wanted)
        frames = []
        for label, seconds in wanted.items():
            frame = int(round(seconds * fps))
            if not 0 <= frame < count:
                raise InputError(
                    f"{label} at {seconds:g} s is frame {frame}, outside {path} "
                    f"({count} frames at {fps:g} fps, {count / fps:.2f} s)"
                )
            if frame in missing:
                raise LandmarkError(
                    f"{label} at {seconds:g} s is frame {frame} of {path}, where no face was "
                    "found; pick another time"
                )
            frames.append(frame)
        if len(set(frames)) != len(frames):
            raise InputError(f"at= names the same frame twice in {path}: frames {frames}")
        _refuse_timed_blinks(path, wanted, frames, count, missing, allow_blink)
    else:
        measure = partial(_eye_openness_at, path)
        frames = [int(f) for f in select_open_eyed(points, m, sorted(missing), measure)]
        # keep the clip's order so labels B0.. follow time
        frames.sort()
        names = [f"B{j}" for j in range(m)] if labels is None else [str(x) for x in labels]
        if len(names) != m:
            raise InputError(f"{len(names)} labels given for m = {m} bases: give exactly m labels")
    images = _frames_at(path, frames)
    clip = tracked.track.clip or Clip.of(path)
    baseset = BaseSet(
        images=np.stack([images[f] for f in frames]),
        points=np.stack([points[f] for f in frames]),
        labels=tuple(names),
        scheme=lm.SCHEME_ID,
        # tracked.track.fps is the clip's rate (step 1), so frame / fps is the frame's time
        sources=tuple(FrameSource(clip, int(f), int(f) / fps) for f in frames),
    )
    return BaseSelection(baseset=baseset, frames=np.array(frames, dtype=np.int64), track=tracked)


def bases_from_video(
    path: str | Path,
    m: int = 6,
    at: Mapping[str, float] | None = None,
    labels: Sequence[str] | None = None,
    max_gap: int = 5,
    allow_blink: bool = False,
    progress: Callable[[int, int], None] | None = None,
):
    """Base set from a clip (see :func:`select_bases`, which also says which frames).

    Returns
    -------
    lipgl.model.baseset.BaseSet
    """
    return select_bases(
        path, m=m, at=at, labels=labels, max_gap=max_gap, allow_blink=allow_blink, progress=progress
    ).baseset


def bases_from_images(images: Mapping[str, str | Path], allow_blink: bool = False) -> BaseSet:
    """A base set from photos, one per label, aligned to each other on the stable points.

    Each photo is read upright (EXIF orientation applied), its scheme points are
    detected, and it is warped by the similarity that maps its STABLE points
    (eye corners, nose bridge) onto the first photo's: hand-held photos differ by
    a small shift, rotation and scale, which would otherwise move the whole head
    in the synthesis.

    Parameters
    ----------
    images : dict of label -> path
        At least two photos of one face; the first sets the frame and size.
    allow_blink : bool
        Keep a photo whose eyes are shut (with a warning) instead of refusing it.

    Returns
    -------
    BaseSet
        ``(m, H, W, 3)`` images, ``(m, N, 2)`` scheme points, ``scheme`` recorded.

    Raises
    ------
    InputError
        Fewer than two photos.
    LandmarkError
        No face found in a photo (named), points that leave the frame after
        alignment, or a photo with its eyes shut (named, with its openness and the
        photos' median), unless ``allow_blink``.
    """
    if not isinstance(images, Mapping) or len(images) < 2:
        raise InputError("images must map at least two labels to photo files, e.g. A=a.jpg,N=n.jpg")
    _check_labels([str(label) for label in images], "images=")
    labels, frames, points, sources = [], [], [], []
    openness: dict[str, float | None] = {}
    stable = list(lm.STABLE)
    for label, path in images.items():
        image = read_image(Path(path), f"photo {label!r}")
        found = lm.detect_landmarks(image)
        if found is None:
            raise LandmarkError(f"photo {label!r} ({path}): no face found")
        openness[f"photo {label!r} ({path})"] = lm.eye_openness(image)
        if frames:
            height, width = frames[0].shape[:2]
            move = Similarity.from_points(found[stable], points[0][stable])
            image = warp_image(image, move, (width, height))
            found = move(found)
            outside = (found < 0).any(axis=1) | (found > [width, height]).any(axis=1)
            if outside.any():
                raise LandmarkError(
                    f"photo {label!r} ({path}): once aligned to the first photo, point "
                    f"{int(np.flatnonzero(outside)[0])} leaves the frame; frame the face alike"
                )
        labels.append(str(label))
        frames.append(image)
        points.append(np.asarray(found, dtype=np.float64))
        sources.append(FrameSource(Clip.of(path)))
    known = [v for v in openness.values() if v is not None]
    median = float(np.median(known)) if known else None
    _refuse_blinks(openness, median, "the photos' median is", "use one with open eyes", allow_blink)
    return BaseSet(
        np.stack(frames), np.stack(points), tuple(labels), scheme=lm.SCHEME_ID, sources=sources
    )


def check_scheme(baseset: BaseSet, what: str = "the tracked points") -> None:
    """Refuse a base set recorded with another landmark scheme than the tracker's.

    Raises
    ------
    InputError
        ``baseset.scheme`` is set and is not :data:`~lipgl.realface.landmarks.SCHEME_ID`,
        or the base set's point count is not the scheme's.
    """
    if baseset.scheme is not None and baseset.scheme != lm.SCHEME_ID:
        raise InputError(
            f"the base set's points follow the landmark scheme {baseset.scheme}, {what} "
            f"{lm.SCHEME_ID}: make the base set with lipgl bases"
        )
    if baseset.n != lm.SCHEME.n:
        raise InputError(
            f"the base set has {baseset.n} points, {what} follow the {lm.SCHEME.n}-point "
            f"scheme {lm.SCHEME_NAME!r}: make the base set with lipgl bases"
        )
