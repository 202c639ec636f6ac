"""Is it the same person? The look of the upper face, pose and size removed.

Landmark geometry cannot tell people apart (mediapipe pulls every face towards
its template: the same person's two clips differ by 0.03-0.04 of the eye
distance, two people by 0.035-0.075). Their look can: each frame is warped by
the similarity of its STABLE points (eye corners, nose bridge) onto one
template, the band from the brows to the nose tip (the mouth, which moves, left
out) is averaged over the frames, and two such bands are compared by their
correlation (grey levels, each band normalised to zero mean and unit variance,
so a change of exposure alone does not count).

On the shared clips (docs/identity.md, ``experiments/identity.py``) a clip's
bases against the same person's other clip correlate at 0.86-0.92 (GRID s2,
CREMA-D 1001 across emotions) and two people at 0.01-0.74: :data:`SAME_FACE`
sits between.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from lipgl import video
from lipgl.errors import InputError
from lipgl.geometry import Similarity, warp_image
from lipgl.model import scheme as lm

__all__ = [
    "SAME_FACE",
    "SAMPLE",
    "check_same_person",
    "clip_faces",
    "face_band",
    "face_likeness",
    "track_likeness",
]

#: Frames of a clip that :func:`clip_faces` looks at, evenly spaced.
SAMPLE = 8

#: Likeness (correlation of the upper-face bands) under which two clips are taken
#: to show two people: midway between the shared clips' 0.74 (two people, at most)
#: and 0.86 (one person's bases against their other clip, at least).
SAME_FACE = 0.80

# The template: eye distance 40 px in a 96 x 96 crop, the STABLE points' centre at
# (48, 40); the band is rows 8-62 (brows to nose tip), columns 16-80.
_CROP = (96, 96)
_EYES = 40.0
_CENTRE = np.array([48.0, 40.0])
_BAND = (slice(8, 62), slice(16, 80))


def _template(points: np.ndarray) -> np.ndarray:
    """``points`` (N, 2) moved and scaled so that the eyes are 40 px apart at the centre."""
    stable = list(lm.STABLE)
    scale = _EYES / float(lm.inter_ocular(points))
    return (points - points[stable].mean(axis=0)) * scale + _CENTRE


def face_band(
    images: Sequence[np.ndarray], points: Sequence[np.ndarray], template: np.ndarray
) -> np.ndarray:
    """The mean upper-face band of some frames of one face, normalised.

    Parameters
    ----------
    images : sequence of (H, W, 3) uint8
    points : sequence of (N, 2) float
        Each image's scheme points.
    template : (N, 2) float
        The shape every frame is aligned onto (its STABLE points).

    Returns
    -------
    (54, 64) float64, zero mean and unit variance
    """
    stable = list(lm.STABLE)
    target = _template(np.asarray(template, dtype=np.float64))[stable]
    crops = [
        warp_image(image, Similarity.from_points(np.asarray(p)[stable], target), _CROP)
        for image, p in zip(images, points, strict=True)
    ]
    band = np.mean([crop[_BAND].astype(np.float64).mean(axis=2) for crop in crops], axis=0)
    spread = band.std()
    return (band - band.mean()) / (spread if spread > 0 else 1.0)


def face_likeness(
    images_a: Sequence[np.ndarray],
    points_a: Sequence[np.ndarray],
    images_b: Sequence[np.ndarray],
    points_b: Sequence[np.ndarray],
) -> float:
    """How alike the upper faces of frames b look to the closest of frames a.

    Each frame of ``a`` (the bases) is a band of its own, frames ``b`` (a clip)
    are averaged into one; the likeness is the highest correlation. The closest
    base, not the bases' mean: a base set may hold photos of other light or
    framing, and the clip need only be one of them.

    Parameters
    ----------
    images_a, points_a : frames of one face and their (N, 2) scheme points
    images_b, points_b : frames of the other

    Returns
    -------
    float
        From -1 to 1; under :data:`SAME_FACE`: two people. NaN where either side's
        band is flat (one grey level: nothing to compare).
    """
    template = np.mean(np.asarray(points_a, dtype=np.float64), axis=0)
    b = face_band(images_b, points_b, template)
    bands = [face_band([image], [p], template) for image, p in zip(images_a, points_a, strict=True)]
    if not b.any() or not any(a.any() for a in bands):
        return float("nan")  # a flat band (a drawing of one colour) has no look to compare
    return max(float(np.mean(a * b)) for a in bands)


def clip_faces(
    path: str | Path,
    count: int = SAMPLE,
    *,
    find: Callable[[int, np.ndarray], np.ndarray | None],
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """``count`` evenly spaced frames of a clip where a face is found, and its points.

    Parameters
    ----------
    path : path
        The clip (decoded twice: once to count its frames when the file does not say).
    count : int
    find : callable(index, frame) -> (N, 2) or None
        Where the face is: a track's own points, or a detector such as
        ``lambda i, frame: lipgl.realface.landmarks.detect_landmarks(frame)``.

    Returns
    -------
    images : list of (H, W, 3) uint8
    points : list of (N, 2) float64, the scheme points of each
        Empty lists where no frame shows a face.
    """
    total = int(video.probe(path).get("frames") or 0)
    if total < 1:
        total = sum(1 for _ in video.read_frames(path))
    spots = {int(i) for i in np.linspace(0, max(total - 1, 0), min(count, max(total, 1)))}
    images, points = [], []
    for i, frame in enumerate(video.read_frames(path)):
        if i in spots:
            found = find(i, frame)
            if found is not None:
                images.append(frame)
                points.append(np.asarray(found, dtype=np.float64))
        if i >= max(spots):
            break
    return images, points


def check_same_person(
    baseset, images: Sequence[np.ndarray], points: Sequence[np.ndarray], what: str, fix: str
) -> float | None:
    """Refuse frames of another person than the bases', naming them and the fix.

    Parameters
    ----------
    baseset : BaseSet
        In the scheme of ``points``.
    images, points : frames and their scheme points (:func:`clip_faces`)
    what : str
        How the message names the frames (``"the footage clip.mp4"``).
    fix : str
        What to do instead, said after the measure.

    Returns
    -------
    float or None
        The likeness; None when no frame showed a face or a band is flat (nothing
        to compare).

    Raises
    ------
    InputError
        The likeness is under :data:`SAME_FACE`.
    """
    if not images:
        return None
    likeness = face_likeness(baseset.images, baseset.points, images, points)
    if np.isnan(likeness):
        return None
    if likeness < SAME_FACE:
        raise InputError(
            f"{what} shows another person than the bases (their upper faces look alike at "
            f"{likeness:.2f}; one person's clips measure 0.86 or more, two people's at most "
            f"0.74 on the shared clips, docs/identity.md): {fix}, or force=True to go on anyway"
        )
    return likeness


def track_likeness(track, baseset) -> float | None:
    """How much a scheme track's own clip looks like the bases' person, where it can be told.

    The track records the clip it was measured on (``lipgl track``); where that
    file is still at its recorded path (same name and size), :data:`SAMPLE`
    frames of it are compared with the bases, at the track's own points (no
    landmark model needed).

    Parameters
    ----------
    track : Track
        In lipgl's scheme.
    baseset : BaseSet
        In lipgl's scheme.

    Returns
    -------
    float or None
        The likeness (under :data:`SAME_FACE`: another person); None when the clip
        is not at hand, is the bases' own, or shows no usable face.
    """
    clip = track.clip
    if clip is None or clip.path is None or not Path(clip.path).is_file():
        return None
    if not clip.matches(clip.path) or any(
        s is not None and s.clip.same_as(clip) for s in baseset.sources or ()
    ):
        return None  # another file by now, or the bases' own clip: the same person
    rate = video.probe(clip.path).get("fps") or 0.0
    step = max(1, round(rate / track.fps)) if rate and track.fps else 1

    def tracked(index: int, frame: np.ndarray) -> np.ndarray | None:
        at, off = divmod(index, step)  # track frame i is clip frame i * step
        return track.points[at] if off == 0 and at < track.T else None

    images, points = clip_faces(clip.path, find=tracked)
    if not images:
        return None
    likeness = face_likeness(baseset.images, baseset.points, images, points)
    return None if np.isnan(likeness) else float(likeness)
