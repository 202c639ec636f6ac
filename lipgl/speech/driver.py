"""SpeechDriver: timed phones -> viseme targets -> coarticulated Motion on a base set.

It builds on :class:`lipgl.drive.keyframe.KeyframeDriver`: each viseme's shape
(a base label or learned points) becomes shape coefficients exactly as a key
does, and :mod:`lipgl.speech.coarticulation` blends them at the frame times.
The result is a :class:`lipgl.drive.base.Motion`, rendered by
:class:`lipgl.synth.Synthesizer` like any other driver.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from lipgl.drive.base import Motion
from lipgl.drive.keyframe import KeyframeDriver, frame_times
from lipgl.model.shape import ShapeModel
from lipgl.settings import PAPER
from lipgl.speech.audio import rms_envelope
from lipgl.speech.coarticulation import Segment, dominance_curve, step_curve
from lipgl.speech.phones import SILENCE, Phone, SpeechError, check_phones
from lipgl.speech.visemes import (
    BILABIALS,
    CONSONANT_CLASSES,
    LEAD_IN,
    learned_map,
    load_visemes,
    target_keys,
    viseme_of,
)

__all__ = ["SpeechDriver", "MODELS", "LOUDNESS_GAIN", "loudness_gain", "segments_for"]

#: Motion models: "dominance" (coarticulated) and "step" (each phone's viseme held).
MODELS = ("dominance", "step")

#: How much the audio's loudness scales an audio-only motion's distance from the rest
#: pose: ``1 - g + g * loudness`` (loudness 0..1 per frame). Recognised phones are often
#: wrong in kind but rarely in time, and a loud frame is an open one. Chosen on the
#: clips the visemes are learnt from (each driven by its own audio, recognised, scored
#: on its tracked points: 0.2 of 0, 0.1, 0.2, 0.3, 0.5), never on the scored clips.
LOUDNESS_GAIN = 0.2


def loudness_gain(samples: np.ndarray, fps: float, frames: int) -> np.ndarray:
    """Per-frame factor on the distance from rest: ``1 - g + g * loudness``.

    Parameters
    ----------
    samples : (S,) int16 at 16 kHz
    fps : float
    frames : int

    Returns
    -------
    (frames,) float64 in ``[1 - LOUDNESS_GAIN, 1]``; loudness is the frame's RMS over
    the 95th percentile of the frames' RMS, clipped to 0..1.
    """
    env = rms_envelope(samples, fps, frames)
    top = np.percentile(env, 95) if len(env) else 0.0
    level = np.clip(env / top, 0.0, 1.0) if top > 0 else np.ones(frames)
    return 1.0 - LOUDNESS_GAIN + LOUDNESS_GAIN * level


def _target_name(value) -> str:
    if isinstance(value, str):
        return value
    return repr(sorted(value.items()))


def segments_for(
    phones: Sequence[Phone], mapping: Mapping[str, object], model: str = "dominance"
) -> tuple[list[Segment], list[object]]:
    """Segments and their distinct targets (labels or weights) for ``phones``.

    For ``"step"``, a phone without a target takes that of the nearest phone with one.
    The silence before the first spoken phone takes the map's :data:`LEAD_IN` target
    where it has one (the speaker's lips parted to breathe in), else silence's.
    """
    targets: list[object] = []
    names: dict[str, int] = {}

    def index(value) -> int:
        name = _target_name(value)
        if name not in names:
            names[name] = len(targets)
            targets.append(value)
        return names[name]

    rest = index("N") if "N" in _all_labels(mapping) else None
    segments: list[Segment] = []
    mapped = [viseme_of(p.label, mapping) for p in phones]
    if LEAD_IN in mapping:
        for i, phone in enumerate(phones):
            if phone.label != SILENCE:
                break
            mapped[i] = mapping[LEAD_IN]
        else:
            mapped = [viseme_of(p.label, mapping) for p in phones]  # no speech: all rest
    for phone, value in zip(phones, mapped, strict=True):
        if value is None:
            if model == "step":
                near = [
                    j for j, v in enumerate(mapped) if v is not None and phones[j].label != SILENCE
                ]
                if not near:
                    continue
                j = min(near, key=lambda j: abs(phones[j].centre - phone.centre))
                segments.append(Segment(phone.start, phone.end, index(mapped[j]), "vowel"))
            elif rest is not None:
                segments.append(Segment(phone.start, phone.end, rest, "weak"))
            continue
        if phone.label == SILENCE:
            kind = "silence"
        elif phone.label in BILABIALS or phone.label == "NN":
            kind = "closure"
        elif phone.label in CONSONANT_CLASSES:
            kind = "consonant"
        else:
            kind = "vowel"
        segments.append(Segment(phone.start, phone.end, index(value), kind))
    if not segments:
        raise SpeechError("none of the phones has a viseme target in the map")
    return segments, targets


def _all_labels(mapping) -> set[str]:
    out: set[str] = set()
    for value in mapping.values():
        if isinstance(value, str):
            out.add(value)
        elif isinstance(value, Mapping):
            out.update(value)
    return out


class SpeechDriver:
    """A driver from timed phones (or cues), for any base set with viseme shapes.

    Parameters
    ----------
    phones : sequence of Phone
        In time order (ARPAbet labels, ``SIL``, or the labels of ``mapping``).
    fps : float
        Frame rate of the motion.
    duration : float, optional
        Seconds to cover (default: the last phone's end), e.g. the audio's length.
    mapping : dict, optional
        Phone -> viseme target (:data:`~lipgl.speech.visemes.DEFAULT_MAP`).
    visemes : dict of label -> (n, 2) points, optional
        Learned shapes (default: the base set's ``visemes.json`` if any).
    model : {"dominance", "step"}
        Coarticulated motion, or the step baseline.
    k, method
        Shape model options, as :class:`~lipgl.drive.keyframe.KeyframeDriver`.
        ``method`` stays "paper" here, unlike the tool's default ("joint",
        :data:`lipgl.settings.DEFAULTS`): the keys are viseme shapes learnt from a
        clip, not base shapes, and the uncentred model's components (up to 2m per
        axis) hold them where the centred model's m - 1 do not (measured with
        experiments/speech.py on GRID s2, once as it is and once with this default
        set to "joint": width correlation 0.77 with "paper", -0.31 with "joint").
    audio : path, optional
        The sound that goes with the motion (kept for the writer).
    loudness : (S,) int16 samples at 16 kHz, optional
        The speech itself, for an audio-only drive: its loudness scales the motion's
        distance from the rest pose (:func:`loudness_gain`), where recognised phones
        are unsure. None (the default) for aligned, text or cue drives.
    """

    def __init__(
        self,
        phones: Sequence[Phone],
        fps: float = 25.0,
        duration: float | None = None,
        mapping: Mapping[str, object] | None = None,
        visemes: Mapping[str, np.ndarray] | None = None,
        model: str = "dominance",
        k: int | float | None = None,
        method: str = PAPER.method,
        audio=None,
        loudness: np.ndarray | None = None,
    ) -> None:
        self.phones = check_phones(phones)
        self.fps = float(fps)
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise SpeechError(f"fps must be a finite number > 0, got {fps!r}")
        self.duration = float(self.phones[-1].end if duration is None else duration)
        # No map given: the default, with the consonant classes of the learned shapes.
        self._default_map = mapping is None
        self.mapping = learned_map(visemes) if mapping is None else dict(mapping)
        if model not in MODELS:
            raise SpeechError(f"model must be one of {list(MODELS)}, got {model!r}")
        self.model = model
        self.visemes = visemes
        self.k = k
        self.method = method
        self.audio = audio
        self.loudness = None if loudness is None else np.asarray(loudness)
        self.segments, self.targets = segments_for(self.phones, self.mapping, model)

    def __repr__(self) -> str:
        return (
            f"SpeechDriver({len(self.phones)} phones, {self.duration:.2f} s, "
            f"fps={self.fps:g}, model={self.model!r})"
        )

    @property
    def frame_count(self) -> int:
        """Frames of the motion: the duration at the frame rate, rounded."""
        return max(1, int(round(self.duration * self.fps)))

    def target_coefficients(self, shape_model: ShapeModel, baseset) -> np.ndarray:
        """Each target as coefficients of ``shape_model``, ``(L, c)``, via KeyframeDriver keys."""
        keys = target_keys(baseset, self.mapping, self.visemes)
        shapes = []
        for value in self.targets:
            if isinstance(value, str):
                shapes.append(keys[value])
            else:  # a mix: the weighted sum of its labels' shapes, as points
                total = float(sum(value.values()))
                points = sum(
                    (w / total) * _points_of(keys[label], baseset) for label, w in value.items()
                )
                shapes.append(points)
        keyed = KeyframeDriver([(float(i), s) for i, s in enumerate(shapes)], fps=1.0)
        return keyed.key_coefficients(shape_model)

    def motion(self, baseset) -> Motion:
        """The speech motion on ``baseset``'s model: ``frame_count`` frames at ``fps``."""
        if self._default_map and self.visemes is None:
            # the base set's own visemes.json may hold consonant classes: use them
            stored = load_visemes(baseset)
            if stored:
                self.mapping = learned_map(stored)
                self.segments, self.targets = segments_for(self.phones, self.mapping, self.model)
        shape_model = ShapeModel.from_baseset(baseset, k=self.k, method=self.method)
        targets = self.target_coefficients(shape_model, baseset)
        times = frame_times(self.fps, self.duration)[: self.frame_count]
        if len(times) < self.frame_count:
            times = np.arange(self.frame_count) / self.fps
        curve = dominance_curve if self.model == "dominance" else step_curve
        coeffs = curve(self.segments, targets, times)
        if self.loudness is not None:
            rest = _target_name(viseme_of(SILENCE, self.mapping))
            rows = [i for i, value in enumerate(self.targets) if _target_name(value) == rest]
            if rows:
                gain = loudness_gain(self.loudness, self.fps, len(coeffs))[:, None]
                coeffs = targets[rows[0]] + gain * (coeffs - targets[rows[0]])
        return Motion(shape_model, coeffs, self.fps)


def _points_of(key, baseset) -> np.ndarray:
    if isinstance(key, str):
        return np.asarray(baseset.points[baseset.index(key)], dtype=np.float64)
    return np.asarray(key, dtype=np.float64)
