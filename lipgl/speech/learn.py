"""Viseme shapes for any base set, learned from a clip of the same person with its sound.

Align the clip's speech (:mod:`lipgl.speech.align`), track its landmarks
(:func:`lipgl.realface.landmarks.track_video`), bring every frame into the
bases' frame on the stable points, and average the shapes of the frames in the
middle half of each viseme's phones (and of each consonant class and each phone, for
the most specific shape at speech time). A viseme the clip never says is made from
its neighbours (``O`` from ``A`` and ``U``, ...), with a warning; a labialised
consonant class it never says (SH, R, ...) takes its rounded ``U``. The frames before
the first phone give the lead-in: the lips parted to breathe in before speaking.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from lipgl.drive.likeness import check_same_person, clip_faces
from lipgl.errors import LipglWarning
from lipgl.model.scheme import align_to_stable
from lipgl.realface.bases import check_scheme
from lipgl.realface.landmarks import mouth_opening, track_video
from lipgl.speech.align import align, recognise
from lipgl.speech.audio import RATE, read_audio
from lipgl.speech.phones import SILENCE, Phone, SpeechError
from lipgl.speech.visemes import (
    BILABIALS,
    CONSONANT_CLASSES,
    DEFAULT_MAP,
    LEAD_IN,
    PHONE_PREFIX,
    VISEMES,
    VISEMES_JSON,
    target_keys,
)

__all__ = [
    "learn_visemes",
    "visemes_for",
    "shapes_by_viseme",
    "lead_in_shape",
    "FALLBACKS",
    "CLASS_FALLBACKS",
]

#: A viseme missing from the clip, as the mean of two it has (rounded-open O from A and U...).
FALLBACKS = {"O": ("A", "U"), "U": ("O", "N"), "E": ("A", "I"), "I": ("E", "N"), "A": ("E", "O")}

#: A consonant class missing from the clip, as a viseme's shape: English SH ZH CH JH and R
#: are said with rounded, protruded lips (labialised), so they take the clip's rounded U
#: rather than no target at all (which lets the mouth spread from its neighbours).
CLASS_FALLBACKS = {"c-postalveolar": "U", "c-r": "U"}


def shapes_by_viseme(
    phones: list[Phone],
    points: np.ndarray,
    fps: float,
    mapping: Mapping[str, object] = DEFAULT_MAP,
) -> dict[str, np.ndarray]:
    """Mean shape of the frames inside the middle half of each viseme's phones.

    Parameters
    ----------
    phones : list of Phone
    points : (T, n, 2) float
        Per-frame points, already in the bases' frame.
    fps : float

    Returns
    -------
    dict of label -> (n, 2) float64, for the labels the clip says.
    """
    times = np.arange(len(points)) / fps
    frames: dict[str, list[int]] = {}
    closures = _closure_frames(phones, points, times)
    for phone in phones:
        label = mapping.get(phone.label)
        if not isinstance(label, str) or (closures and phone.label == SILENCE):
            continue
        if phone.label in BILABIALS:
            continue  # the closed shape is the closure frames' (below), not a phone average
        quarter = 0.25 * phone.duration
        inside = np.flatnonzero((times >= phone.start + quarter) & (times <= phone.end - quarter))
        if not inside.size:
            inside = [int(np.clip(round(phone.centre * fps), 0, len(points) - 1))]
        frames.setdefault(label, []).extend(int(i) for i in inside)
    shapes = {label: points[sorted(set(idx))].mean(axis=0) for label, idx in frames.items()}
    if closures:
        shapes[mapping.get("M", "N")] = points[closures].mean(axis=0)
    return shapes


def lead_in_shape(phones: list[Phone], points: np.ndarray, fps: float) -> np.ndarray | None:
    """Mean shape of the frames of the silence before the clip's first phone, or None.

    Parameters
    ----------
    phones : list of Phone
    points : (T, n, 2) float
        Per-frame points, already in the bases' frame.
    fps : float

    Returns
    -------
    (n, 2) float64, or None when the speech starts at once (no frame before it).
    """
    first = next((p for p in phones if p.label != SILENCE), None)
    if first is None:
        return None
    inside = np.flatnonzero(np.arange(len(points)) / fps < first.start)
    return points[inside].mean(axis=0) if inside.size else None


def _closure_frames(phones: list[Phone], points: np.ndarray, times: np.ndarray) -> list[int]:
    """The most closed frame of each bilabial phone (the lips meet there), one per phone.

    A phone's frames also hold its neighbours' transition, so a mean over the span
    is a half-open mouth; the instant of closure is its least open frame. Without
    bilabials, the least open quarter of the silent frames stands for the closed mouth.
    """
    opening = mouth_opening(points)
    picks: list[int] = []
    for phone in phones:
        if phone.label not in BILABIALS:
            continue
        span = np.flatnonzero((times >= phone.start - 0.02) & (times <= phone.end + 0.02))
        if span.size:
            picks.append(int(span[np.argmin(opening[span])]))
    if picks:
        return picks
    silent = [
        i for p in phones if p.label == SILENCE
        for i in np.flatnonzero((times >= p.start) & (times <= p.end))
    ]  # fmt: skip
    if not silent:
        return []
    silent = np.array(silent)
    keep = opening[silent] <= np.percentile(opening[silent], 25)
    return [int(i) for i in silent[keep]]


def learn_visemes(
    clip: str | os.PathLike[str],
    baseset,
    transcript: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_gap: int = 5,
    force: bool = False,
) -> dict[str, np.ndarray]:
    """The six visemes' shapes of ``baseset``'s person, from a clip with sound.

    Parameters
    ----------
    clip : path
        A video of the same person talking, with its audio.
    baseset : BaseSet
        Points of the tracker's scheme (``lipgl bases``); the shapes are put in its frame.
    transcript : str or None
        The clip's words (None: phones recognised from the audio alone).
    force : bool
        Learn from a clip of another person than the bases' (refused otherwise:
        another person's lip shapes, stored with these bases, would drive every
        ``speak`` of them; :func:`lipgl.drive.likeness.check_same_person`).

    Returns
    -------
    dict of label -> (n, 2) float64 points: one per label of :data:`VISEMES`, one per
    consonant class of :data:`~lipgl.speech.visemes.CONSONANT_CLASSES` the clip says
    (and of :data:`CLASS_FALLBACKS`, made from a viseme where it does not), one per
    phone (``"p-IY"``) the clip says, and :data:`~lipgl.speech.visemes.LEAD_IN` (the
    silence before speech) where the clip has one.

    Raises
    ------
    InputError
        A base set of another landmark scheme; SpeechError for audio problems.
    """
    check_scheme(baseset, "the clip's tracked points")
    tracked = track_video(Path(clip), max_gap=max_gap, progress=progress)
    if not force:  # before the speech is aligned: the slow part after tracking
        own = tracked.track.points

        def at(index: int, frame: np.ndarray) -> np.ndarray | None:
            return own[index] if index < len(own) else None

        check_same_person(
            baseset,
            *clip_faces(clip, find=at),
            f"the clip {clip}",
            "learn the visemes from a clip of the bases' own person",
        )
    samples = read_audio(clip)
    phones = align(samples, transcript)[0] if transcript is not None else recognise(samples)
    reference = np.asarray(baseset.points, dtype=np.float64).mean(axis=0)
    points = align_to_stable(tracked.points, reference=reference)
    fps = float(tracked.track.fps)
    if abs(len(points) / fps - len(samples) / RATE) > 1.0:
        raise SpeechError(f"{clip}: its video and audio differ by more than 1 s in length")
    shapes = shapes_by_viseme(phones, points, fps, {**DEFAULT_MAP, **CONSONANT_CLASSES})
    # The phones the clip says get shapes of their own too (a "ee" is not an "ih"):
    # speak uses the most specific shape it has (lipgl.speech.visemes.learned_map).
    own = {p: PHONE_PREFIX + p for p in DEFAULT_MAP if p not in BILABIALS and p != SILENCE}
    by_phone = shapes_by_viseme(phones, points, fps, own)
    for label in VISEMES:
        if label in shapes:
            continue
        pair = [shapes[x] for x in FALLBACKS.get(label, ()) if x in shapes]
        if not pair:
            raise SpeechError(
                f"{clip}: the speech has no phone of viseme {label!r} nor its neighbours"
            )
        shapes[label] = np.mean(pair, axis=0)
        warnings.warn(
            f"{clip} has no phone of viseme {label!r}: made from {FALLBACKS[label]}",
            LipglWarning,
            stacklevel=2,
        )
    for label, viseme in CLASS_FALLBACKS.items():
        shapes.setdefault(label, shapes[viseme])
    shapes.update(by_phone)
    lead = lead_in_shape(phones, points, fps)
    if lead is not None:
        shapes[LEAD_IN] = lead
    return {label: shapes[label] for label in (*VISEMES, *sorted(set(shapes) - set(VISEMES)))}


def visemes_for(
    baseset,
    clip: str | os.PathLike[str],
    mapping: Mapping[str, object] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, np.ndarray] | None:
    """The viseme shapes speech needs on ``baseset``, learnt from ``clip`` if it lacks them.

    For a dub: the footage is the bases' person (``lipgl dub`` checks), with sound,
    so a base set of automatic labels (``lipgl bases footage``, B0..) without a
    ``visemes.json`` can learn its visemes from the footage itself (audio only, no
    words: :func:`learn_visemes`), with a warning that says how to keep them.

    Returns
    -------
    dict or None
        None when the bases (their labels or their ``visemes.json``) already hold
        every label ``mapping`` (default :data:`DEFAULT_MAP`) needs.

    Raises
    ------
    SpeechError
        The shapes are missing and cannot be learnt from ``clip`` (no sound, no
        speech): says so, with the command that learns them from another clip.
    """
    try:
        target_keys(baseset, DEFAULT_MAP if mapping is None else mapping)
        return None
    except SpeechError:
        pass
    try:
        # force: dub compared the footage with the bases already (and was told --force)
        shapes = learn_visemes(clip, baseset, progress=progress, force=True)
    except SpeechError as exc:
        raise SpeechError(
            f"the base set has no viseme shapes for speech (labels {list(baseset.labels)}, no "
            f"{VISEMES_JSON}), and they could not be learnt from {clip}: {exc}; learn them "
            "from a clip of the same person with `lipgl visemes CLIP --bases DIR`"
        ) from None
    warnings.warn(
        f"the base set has no viseme shapes for speech: learnt from the sound of {clip} "
        f"(`lipgl visemes {clip} --bases DIR --transcript WORDS` keeps them in the base set, "
        "better with the words said)",
        LipglWarning,
        stacklevel=2,
    )
    return shapes
