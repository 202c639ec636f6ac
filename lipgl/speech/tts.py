"""Text -> speech WAV and its phone times, with libespeak-ng (Debian package ``espeak-ng``).

libespeak-ng's synthesis callback hands over the samples and, with phoneme
events on, each phoneme's name and audio position: the phones of ``--text`` are
timed by the synthesiser itself, exactly, with no alignment (experiments/speech.py
measures how far an alignment of the same WAV falls from them). espeak-ng's phoneme
names are mapped onto ARPAbet here. The library is reached through ctypes (in the
standard library), so nothing is compiled.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import re
import threading
import wave
from pathlib import Path

import numpy as np

from lipgl._io import atomic_write
from lipgl.speech.phones import SILENCE, Phone, SpeechError, normalise_text
from lipgl.speech.romaji import japanese_kana

__all__ = ["LANGUAGES", "ESPEAK_TO_ARPABET", "espeak_phone", "synthesize_timed"]

#: Languages of ``speak --text``: espeak-ng voice per lipgl language.
LANGUAGES = {"en": "en-us", "ja": "ja"}

#: espeak-ng phoneme names (en-us and ja voices) -> ARPAbet.
ESPEAK_TO_ARPABET = {
    "@": "AH", "@2": "AH", "@5": "AH", "@L": "AH", "a#": "AH", "V": "AH", "3": "ER", "3:": "ER",
    "a": "AE", "aa": "AE", "A:": "AA", "A@": "AA", "0": "AA", "aI": "AY", "aI@": "AY",
    "aU": "AW", "aU@": "AW", "E": "EH", "e": "EH", "e@": "EH", "eI": "EY", "I": "IH",
    "I2": "IH", "I#": "IH", "i": "IY", "i:": "IY", "i@": "IY", "i@3": "IY", "O": "AO",
    "O:": "AO", "O@": "AO", "o@": "AO", "OI": "OY", "oU": "OW", "o": "OW", "U": "UH",
    "U@": "UH", "u": "UW", "u:": "UW", "W": "UW",
    "p": "P", "b": "B", "t": "T", "d": "D", "k": "K", "g": "G", "f": "F", "v": "V",
    "T": "TH", "D": "DH", "s": "S", "z": "Z", "S": "SH", "Z": "ZH", "h": "HH", "m": "M",
    "n": "N", "N": "NG", "n^": "N", "l": "L", "r": "R", "r-": "R", "w": "W", "j": "Y",
    "tS": "CH", "dZ": "JH", "t#": "T", "d#": "D", "?": "T", "t_s\\": "CH", "ts": "CH",
    "dz": "JH", "c": "CH", "J": "JH", "C": "HH", "x": "HH", "B": "B", "F": "F",
}  # fmt: skip

_CALLBACK = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.c_void_p
)


class _Event(ctypes.Structure):  # espeak_EVENT of speak_lib.h
    _fields_ = [
        ("type", ctypes.c_int),
        ("unique_identifier", ctypes.c_uint),
        ("text_position", ctypes.c_int),
        ("length", ctypes.c_int),
        ("audio_position", ctypes.c_int),
        ("sample", ctypes.c_int),
        ("user_data", ctypes.c_void_p),
        ("id", ctypes.c_char * 8),
    ]


_EVENT_END, _EVENT_PHONEME = 0, 7
_SYNCHRONOUS, _PHONEME_EVENTS, _DONT_EXIT = 2, 0x0001, 0x8000
_LOCK = threading.Lock()  # libespeak-ng keeps one global synthesiser
_STATE: dict = {}


def espeak_phone(name: str) -> str:
    """An espeak-ng phoneme name as ARPAbet (pauses are ``SIL``)."""
    if name.startswith("_") or not name:
        return SILENCE
    if name in ESPEAK_TO_ARPABET:
        return ESPEAK_TO_ARPABET[name]
    bare = re.sub(r"[',%=:;#!\d]", "", name)
    if bare in ESPEAK_TO_ARPABET:
        return ESPEAK_TO_ARPABET[bare]
    first = bare[:1]
    vowels = {"a": "AA", "e": "EH", "i": "IY", "o": "OW", "u": "UW"}
    return vowels.get(first.lower(), "HH")  # HH: a consonant with no lip shape of its own


_VOWELS = frozenset("AA AE AH AO AW AY EH ER EY IH IY OW OY UH UW".split())
_NASALS = frozenset({"n", "m", "n^", "J"})
_UVULAR = frozenset({"N", "N\\"})  # only ever ん


def _moraic_nasals(names: list[str], labels: list[str]) -> list[str]:
    """Japanese: the moraic ん as ``NN`` (the paper's closed N base), not an onset n.

    espeak-ng's ``ja`` voice says ん as a nasal that no vowel follows (``n`` before
    ``t``, ``N`` at the end) or as a nasalised vowel (``u~`` before ``p``); an
    ``n`` or ``m`` before a vowel starts a mora (な, ま) and keeps its label.
    """
    out = list(labels)
    for i, name in enumerate(names):
        before_vowel = i + 1 < len(labels) and labels[i + 1] in _VOWELS
        if name.endswith("~") or name in _UVULAR or (name in _NASALS and not before_vowel):
            out[i] = "NN"
    return out


def _library():
    if "lib" not in _STATE:
        name = ctypes.util.find_library("espeak-ng") or "libespeak-ng.so.1"
        try:
            lib = ctypes.CDLL(name)
        except OSError:
            raise SpeechError(
                "speech from text needs espeak-ng: apt-get install espeak-ng (tools/bootstrap.sh "
                "installs it), or give the audio instead"
            ) from None
        rate = lib.espeak_Initialize(_SYNCHRONOUS, 0, None, _PHONEME_EVENTS | _DONT_EXIT)
        if rate <= 0:
            raise SpeechError("espeak-ng could not start (espeak_Initialize failed)")
        _STATE.update(lib=lib, rate=int(rate))
    return _STATE["lib"], _STATE["rate"]


def synthesize_timed(
    text: str, path: str | os.PathLike[str], lang: str = "en", words_per_minute: int = 150
) -> tuple[Path, list[Phone]]:
    """Speak ``text`` into the WAV ``path`` (atomically) and return its phones, timed.

    Parameters
    ----------
    text : str
        English text, or Japanese romaji for ``lang="ja"`` (spoken from kana).
    lang : {"en", "ja"}
    words_per_minute : int

    Returns
    -------
    path : Path
    phones : list of Phone
        ARPAbet labels at the synthesiser's own times, from 0 to the WAV's end.

    Raises
    ------
    SpeechError
        Empty text, an unknown language, espeak-ng missing or failing.
    """
    if lang not in LANGUAGES:
        raise SpeechError(f"lang must be one of {sorted(LANGUAGES)}, got {lang!r}")
    if lang == "ja":
        spoken = japanese_kana(text)  # romaji, kana or kanji; refuses text without morae
    else:
        normalise_text(text)  # refuses text without words, before espeak-ng says nothing
        spoken = text
    samples: list[np.ndarray] = []
    events: list[tuple[int, str]] = []

    def collect(wav, count, event_pointer) -> int:
        if wav and count > 0:
            samples.append(np.ctypeslib.as_array(wav, shape=(count,)).copy())
        event = ctypes.cast(event_pointer, ctypes.POINTER(_Event))
        i = 0
        while event and event[i].type != _EVENT_END:
            name = event[i].id.decode("ascii", "replace")
            # "(en)", "(ja)": a switch of language, not a sound
            if event[i].type == _EVENT_PHONEME and not name.startswith("("):
                events.append((event[i].sample, name))
            i += 1
        return 0

    with _LOCK:
        lib, rate = _library()
        callback = _CALLBACK(collect)  # kept alive until the synthesis is over
        lib.espeak_SetSynthCallback(callback)
        if lib.espeak_SetVoiceByName(LANGUAGES[lang].encode()) != 0:
            raise SpeechError(f"espeak-ng has no voice {LANGUAGES[lang]!r}")
        lib.espeak_SetParameter(1, int(words_per_minute), 0)  # espeakRATE, absolute
        data = spoken.encode("utf-8")
        # POS_CHARACTER = 1, espeakCHARS_UTF8 = 1
        if lib.espeak_Synth(data, len(data) + 1, 0, 1, 0, 1, None, None) != 0:
            raise SpeechError(f"espeak-ng failed on {text!r}")
        lib.espeak_Synchronize()
        lib.espeak_SetSynthCallback(None)
    audio = np.concatenate(samples) if samples else np.zeros(0, np.int16)
    if audio.size == 0:
        raise SpeechError(f"espeak-ng made no sound for {text!r}")

    def write(temp: Path) -> None:
        with wave.open(str(temp), "wb") as out:
            out.setnchannels(1)
            out.setsampwidth(2)
            out.setframerate(rate)
            out.writeframes(audio.astype("<i2").tobytes())

    written = atomic_write(path, write)
    duration = audio.size / rate
    phones: list[Phone] = []
    labels = [espeak_phone(n) for _, n in events]
    if lang == "ja":
        labels = _moraic_nasals([n for _, n in events], labels)
    marks = [(s / rate, label) for (s, _), label in zip(events, labels, strict=True)]
    marks.append((duration, SILENCE))
    if marks[0][0] > 0:
        marks.insert(0, (0.0, SILENCE))
    for (start, label), (end, _) in zip(marks, marks[1:], strict=False):
        if end <= start:
            continue
        if phones and phones[-1].label == SILENCE == label:
            phones[-1] = Phone(SILENCE, phones[-1].start, end)
        else:
            phones.append(Phone(label, start, end))
    return written, phones
