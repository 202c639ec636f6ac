"""Timed phones: the one currency between speech inputs and the motion.

Every input (aligned audio, recognised audio, espeak-ng text, romaji, cue files)
becomes a list of :class:`Phone`: a label (ARPAbet without stress digits,
``SIL`` for silence, or a viseme label straight from a cue file) and its start
and end in seconds. Transcripts are normalised here (case, punctuation, digits
spelled out) so that the aligner sees dictionary words.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from lipgl.errors import InputError

__all__ = [
    "Phone",
    "SpeechError",
    "SILENCE",
    "check_phones",
    "normalise_text",
    "number_words",
    "read_transcript",
    "transcript_file",
]

#: The label of silence (pauses, fillers and noise are silence to the lips).
SILENCE = "SIL"


class SpeechError(InputError):
    """Speech input that cannot drive a face: silent audio, a failed alignment, bad cues."""


@dataclass(frozen=True)
class Phone:
    """One phone (or cue) and its time span.

    Attributes
    ----------
    label : str
        ARPAbet phone without stress (``"AA"``, ``"M"``), ``"SIL"``, or a label of
        another set (Rhubarb ``"A"``..``"X"``, a base label) for cue files.
    start, end : float
        Seconds, ``0 <= start < end``.
    """

    label: str
    start: float
    end: float

    @property
    def centre(self) -> float:
        """Mid time in seconds."""
        return 0.5 * (self.start + self.end)

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.end - self.start


#: The longest speech lipgl animates (seconds): a cue or phone ending later is a typo
#: (milliseconds as seconds) or a hostile file, and would ask for millions of frames.
MAX_SECONDS = 24 * 3600.0


def check_phones(phones: Sequence[Phone], what: str = "phones") -> list[Phone]:
    """Refuse an empty list, a span of zero length, times out of order or past 24 h.

    Raises
    ------
    SpeechError
        Naming the first bad item by its index and times.
    """
    phones = list(phones)
    if not phones:
        raise SpeechError(f"{what}: nothing to say (no phones or cues)")
    previous = 0.0
    for i, phone in enumerate(phones):
        if not (math.isfinite(phone.start) and math.isfinite(phone.end)):
            raise SpeechError(
                f"{what}: item {i} ({phone.label!r}) spans {phone.start:g}..{phone.end:g} s; "
                "times must be finite numbers of seconds"
            )
        if phone.end > MAX_SECONDS:
            raise SpeechError(
                f"{what}: item {i} ({phone.label!r}) ends at {phone.end:g} s, after "
                f"{MAX_SECONDS:g} s (24 h), the longest speech lipgl animates"
            )
        if not (phone.start >= 0 and phone.end > phone.start):
            raise SpeechError(
                f"{what}: item {i} ({phone.label!r}) spans {phone.start:g}..{phone.end:g} s; "
                "it must start at >= 0 and end after it starts"
            )
        if phone.start < previous - 1e-6:
            raise SpeechError(
                f"{what}: item {i} ({phone.label!r}) starts at {phone.start:g} s, before the "
                f"previous one ends ({previous:g} s): times out of order"
            )
        previous = phone.end
    return phones


_ONES = "zero one two three four five six seven eight nine".split()
_TEENS = "ten eleven twelve thirteen fourteen fifteen sixteen seventeen eighteen nineteen".split()
_TENS = "_ _ twenty thirty forty fifty sixty seventy eighty ninety".split()


def number_words(number: int) -> list[str]:
    """An integer 0..999999 spelled in English words, ``[\"forty\", \"two\"]``."""
    if number < 10:
        return [_ONES[number]]
    if number < 20:
        return [_TEENS[number - 10]]
    if number < 100:
        tens, ones = divmod(number, 10)
        return [_TENS[tens]] + ([_ONES[ones]] if ones else [])
    if number < 1000:
        hundreds, rest = divmod(number, 100)
        return [_ONES[hundreds], "hundred"] + (number_words(rest) if rest else [])
    if number < 1_000_000:
        thousands, rest = divmod(number, 1000)
        return number_words(thousands) + ["thousand"] + (number_words(rest) if rest else [])
    # Longer numbers are read digit by digit, as people read codes.
    return [_ONES[int(d)] for d in str(number)]


def normalise_text(text: str) -> list[str]:
    """A transcript as lower-case dictionary words: punctuation dropped, digits spelled.

    Parameters
    ----------
    text : str

    Returns
    -------
    list of str
        ``"Hello, 42 cats!"`` -> ``["hello", "forty", "two", "cats"]``; an
        apostrophe inside a word is kept (``"don't"``).

    Raises
    ------
    SpeechError
        A transcript with no words.
    """
    if not isinstance(text, str):
        raise SpeechError(f"transcript must be a str, got {type(text).__name__}")
    words: list[str] = []
    for token in re.findall(r"[A-Za-z]+(?:'[A-Za-z]+)*|\d+", text):
        if token.isdigit():
            words.extend(number_words(int(token)))
        else:
            words.append(token.lower())
    if not words:
        raise SpeechError(f"the transcript {text!r} is empty: it holds no words to say")
    return words


def transcript_file(value: str | None) -> Path | None:
    """The file a transcript names, or None when it is the words themselves (or None).

    Words are no file name however long they are: a sentence past the system's
    name limit ("File name too long") or holding a NUL is text.
    """
    if value is None or len(value) >= 4096:
        return None
    path = Path(value)
    try:
        return path if path.is_file() else None
    except (OSError, ValueError):
        return None


def read_transcript(value: str) -> str:
    """A transcript given as text or as the path of a text file (read as UTF-8)."""
    path = transcript_file(value)
    if path is not None:
        try:
            return path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise SpeechError(f"transcript file {value}: cannot read it ({exc})") from None
    return value
