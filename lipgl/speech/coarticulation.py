"""Coarticulation: viseme targets at phone times -> a smooth coefficient curve per frame.

The model is Cohen & Massaro's (1993) dominance blend. Every phone with a target
``T_s`` (a coefficient vector) has a dominance that is ``alpha_s`` inside its
span and decays outside it, faster after the phone (carry-over) than before it
(anticipation: the lips round for an "oo" before it starts)::

    D_s(t) = alpha_s * exp(-theta_s * d(t, span_s))     d = distance in seconds, 0 inside
    F(t)   = sum_s D_s(t) T_s / sum_s D_s(t)

Phones without a target of their own (most consonants) add no term, so the lips
move between their neighbours' vowels. Two rules keep the model honest where a
blend would not: a bilabial (M B P) has a high dominance, and the frame nearest
its centre (and every frame inside its middle half) is set exactly to the closed
target — a blend only approaches the target and the lips must meet; and the
rest pose's dominance grows inside a silence with the distance to the nearest
speech, so a pause settles on N.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Segment", "DOMINANCE", "SILENCE_GROWTH", "dominance_curve", "step_curve"]


@dataclass(frozen=True)
class Segment:
    """A target held over a span: ``target`` indexes the target rows, ``kind`` its class."""

    start: float
    end: float
    target: int
    kind: str  # a key of DOMINANCE: "vowel", "closure", "silence", "consonant", "weak"


#: Per class: (alpha, anticipation rate 1/s, carry-over rate 1/s). Chosen on the clips
#: the visemes are learnt from (each driven by its own audio, scored on its tracked
#: points; experiments/speech.py scores other clips): vowels reach ~40 ms ahead (the
#: lips round before an "oo"), consonants of a learned class pull as much as a vowel
#: but only within ~20 ms, closures are local and win inside their span, silences
#: weigh half.
DOMINANCE = {
    "vowel": (1.0, 24.0, 36.0),
    "closure": (6.0, 30.0, 40.0),
    "silence": (0.5, 20.0, 20.0),
    "consonant": (1.0, 50.0, 50.0),
    "weak": (0.35, 25.0, 25.0),  # a consonant without a learned shape: the jaw rises a little
}


#: Growth of the rest pose's dominance inside a silence, per second from the nearest speech.
SILENCE_GROWTH = 40.0


def _distance(times: np.ndarray, seg: Segment) -> np.ndarray:
    """Seconds from each time to the segment's span (0 inside)."""
    return np.where(times < seg.start, seg.start - times, np.maximum(times - seg.end, 0.0))


def dominance_curve(
    segments: Sequence[Segment], targets: np.ndarray, times: np.ndarray
) -> np.ndarray:
    """The blended coefficients at ``times``.

    Parameters
    ----------
    segments : sequence of Segment
    targets : (L, c) float
        Coefficients of each target.
    times : (T,) float
        Frame times in seconds.

    Returns
    -------
    (T, c) float64
        Continuous in time; equal to the closure's target at the frames inside
        the middle half of each closure (or the one nearest its centre).
    """
    times = np.asarray(times, dtype=np.float64)
    targets = np.asarray(targets, dtype=np.float64)
    weights = np.zeros((len(times), len(targets)))
    speech = [seg for seg in segments if seg.kind != "silence"]
    for seg in segments:
        alpha, before, after = DOMINANCE[seg.kind]
        distance = _distance(times, seg)
        rate = np.where(times < seg.start, before, after)
        dominance = alpha * np.exp(-rate * distance)
        if seg.kind == "silence" and speech:
            # A pause lets the lips settle: inside it, the rest pose gains weight with
            # the distance to the nearest speech, so a long pause reaches N.
            depth = np.min([_distance(times, other) for other in speech], axis=0)
            dominance *= np.where(distance == 0.0, 1.0 + SILENCE_GROWTH * depth, 1.0)
        weights[:, seg.target] += dominance
    total = weights.sum(axis=1, keepdims=True)
    out = (weights / np.maximum(total, 1e-300)) @ targets
    for seg in segments:
        if seg.kind != "closure":
            continue
        quarter = 0.25 * (seg.end - seg.start)
        inside = (times >= seg.start + quarter) & (times <= seg.end - quarter)
        if not inside.any():
            inside = np.zeros(len(times), bool)
            inside[int(np.argmin(np.abs(times - 0.5 * (seg.start + seg.end))))] = True
        out[inside] = targets[seg.target]
    return out


def step_curve(segments: Sequence[Segment], targets: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The baseline without coarticulation: each frame holds the target of its segment.

    A frame in no segment holds the nearest segment's target.

    Returns
    -------
    (T, c) float64
    """
    times = np.asarray(times, dtype=np.float64)
    starts = np.array([s.start for s in segments])
    ends = np.array([s.end for s in segments])
    out = np.empty((len(times), np.asarray(targets).shape[1]))
    for i, t in enumerate(times):
        distance = np.maximum(starts - t, 0.0) + np.maximum(t - ends, 0.0)
        out[i] = targets[segments[int(np.argmin(distance))].target]
    return out
