"""Timed phones from speech audio with pocketsphinx (extra ``lipgl[speech]``).

- :func:`align`: forced alignment to a transcript. A first pass aligns the
  words (``Decoder.set_align_text``), a second pass after ``set_alignment()``
  gives the phones' start and end (10 ms frames).
- :func:`recognise`: audio only, phone recognition with the ``allphone``
  search and the phone language model shipped in the pocketsphinx wheel.

Both run offline on the en-us model inside the ``pocketsphinx`` package.
"""

from __future__ import annotations

import os
import re

import numpy as np

from lipgl.speech.audio import RATE
from lipgl.speech.phones import SILENCE, Phone, SpeechError, normalise_text

__all__ = ["align", "recognise", "phone_label", "Word", "NOISE_LENGTH"]

_INSTALL_HINT = "install the speech extra: pip install 'lipgl[speech]'"
_FRAME = 0.01  # pocketsphinx frames: 10 ms


def _pocketsphinx():
    try:
        import pocketsphinx  # the optional extra: imported only when speech is aligned
    except ImportError:
        raise SpeechError(f"aligning speech needs pocketsphinx; {_INSTALL_HINT}") from None
    return pocketsphinx


def phone_label(name: str) -> str:
    """A pocketsphinx phone as lipgl's label: stress digits dropped, fillers are silence."""
    name = re.sub(r"\d", "", name.upper())
    if name == "<SIL>" or name.startswith("+") or name.startswith("["):
        return SILENCE
    return name  # "SIL" is SILENCE already


class Word(tuple):
    """``(word, start, end)`` of an aligned word, seconds."""

    __slots__ = ()

    def __new__(cls, word: str, start: float, end: float) -> Word:
        return super().__new__(cls, (word, float(start), float(end)))


def _decoder(**options):
    ps = _pocketsphinx()
    options.setdefault("logfn", os.devnull)
    options.setdefault("samprate", RATE)
    return ps, ps.Decoder(**options)


def align(samples: np.ndarray, transcript: str) -> tuple[list[Phone], list[Word]]:
    """Forced alignment of 16 kHz int16 speech to its transcript.

    Parameters
    ----------
    samples : (S,) int16 at 16 kHz (:func:`lipgl.speech.audio.read_audio`)
    transcript : str
        The words said; normalised by :func:`~lipgl.speech.phones.normalise_text`.

    Returns
    -------
    phones : list of Phone
        Covering the audio from 0 s, silences included (``SIL``).
    words : list of Word
        The aligned words (silences left out).

    Raises
    ------
    SpeechError
        An empty transcript, a word not in the pronouncing dictionary (named), or a
        transcript the audio does not fit (the aligner finds no path).
    """
    words = normalise_text(transcript)
    # The forced alignment has one word path. The default beams lose it on long
    # sentences ("no word path" on 8 s of espeak-ng that fits its text: the wide beam and
    # a wide word or phone beam are needed), and the bestpath search run after it fails
    # them ("Failed to stop utterance"); tests/test_align.py aligns that sentence.
    _, decoder = _decoder(bestpath=False, beam=1e-80, wbeam=1e-60, pbeam=1e-80)
    unknown = [w for w in words if decoder.lookup_word(w) is None]
    if unknown:
        raise SpeechError(
            f"the transcript's word(s) {sorted(set(unknown))} are not in the pronouncing "
            "dictionary: spell them as they sound, or use audio only (no transcript)"
        )
    data = np.ascontiguousarray(samples, dtype=np.int16).tobytes()
    try:
        decoder.set_align_text(" ".join(words))
        decoder.start_utt()
        decoder.process_raw(data, full_utt=True)
        decoder.end_utt()
        if decoder.hyp() is None:
            raise RuntimeError("no word path")
        decoder.set_alignment()
        decoder.start_utt()
        decoder.process_raw(data, full_utt=True)
        decoder.end_utt()
        # Read the alignment while the decoder holds it: its entries point into it.
        aligned = [
            (
                entry.name,
                entry.start,
                entry.duration,
                [(u.name, u.start, u.duration) for u in entry],
            )
            for entry in decoder.get_alignment()
        ]
    except (RuntimeError, ValueError) as exc:
        raise SpeechError(
            f"the transcript does not match the audio (the aligner failed: {exc}); check the "
            "words, or drive from the audio alone (no transcript)"
        ) from None
    phones: list[Phone] = []
    found: list[Word] = []
    for entry_name, entry_start, entry_length, units in aligned:
        name = re.sub(r"\(\d+\)$", "", entry_name)
        if name not in ("<sil>", "<s>", "</s>") and not name.startswith("["):
            found.append(Word(name, entry_start * _FRAME, (entry_start + entry_length) * _FRAME))
        for unit_name, unit_start, unit_length in units:
            start = unit_start * _FRAME
            phones.append(Phone(phone_label(unit_name), start, start + unit_length * _FRAME))
    said = [w for w, _, _ in found]
    if said != words or not _plausible(found):
        raise SpeechError(
            f"the transcript does not match the audio (aligned {len(said)} of {len(words)} "
            "words, or words squeezed into a few frames); check the words, or drive from "
            "the audio alone (no transcript)"
        )
    return _tidy(phones, len(samples) / RATE), found


def _plausible(words: list[Word]) -> bool:
    """False when the aligner squeezed words into ~nothing: the text does not fit the audio.

    A forced alignment always ends somewhere; a wrong transcript shows as many
    words of 1-3 frames (30 ms is shorter than any spoken English word).
    """
    short = sum(1 for _, start, end in words if end - start < 0.045)
    return short <= max(1, len(words) // 4)


def recognise(samples: np.ndarray) -> list[Phone]:
    """Phones recognised in 16 kHz int16 speech without a transcript (``allphone`` search).

    Returns
    -------
    list of Phone
        Covering the audio from 0 s, silences and noise as ``SIL`` (a lone phone
        shorter than :data:`NOISE_LENGTH` between silences counts as noise).
    """
    lm = os.path.join(_pocketsphinx().get_model_path(), "en-us", "en-us-phone.lm.bin")
    if not os.path.isfile(lm):  # pocketsphinx would go on without it, recognising worse
        raise SpeechError(f"pocketsphinx's phone language model is missing: {lm}; {_INSTALL_HINT}")
    # The phone LM weight and beams of pocketsphinx's allphone example: wider beams
    # than the word search, since the phone LM constrains far less. lm=None: no word
    # LM is loaded (the allphone search does not use one).
    _, decoder = _decoder(allphone=lm, lm=None, lw=2.0, beam=1e-20, pbeam=1e-20)
    pcm = np.ascontiguousarray(samples, dtype=np.int16)
    if pcm.size == 0 or pcm.min() == pcm.max():  # pocketsphinx hears one long S in it
        raise SpeechError("no speech was recognised in the audio (it is digital silence)")
    decoder.start_utt()
    decoder.process_raw(pcm.tobytes(), full_utt=True)
    decoder.end_utt()
    phones = [
        Phone(phone_label(seg.word), seg.start_frame * _FRAME, (seg.end_frame + 1) * _FRAME)
        for seg in decoder.seg()
    ]
    phones = _drop_noise(_tidy(phones, len(samples) / RATE))
    if all(p.label == SILENCE for p in phones):
        raise SpeechError("no speech was recognised in the audio")
    return phones


#: A recognised phone alone between silences and shorter than this is a breath or a
#: click, not speech (seconds): the shared clips' in-breaths come out as a lone TH or DH.
NOISE_LENGTH = 0.15


def _drop_noise(phones: list[Phone]) -> list[Phone]:
    """Phones with a lone short phone between silences turned into silence (merged)."""
    out: list[Phone] = []
    for i, phone in enumerate(phones):
        before = phones[i - 1].label if i > 0 else SILENCE
        after = phones[i + 1].label if i + 1 < len(phones) else SILENCE
        if before == after == SILENCE and phone.duration < NOISE_LENGTH:
            phone = Phone(SILENCE, phone.start, phone.end)
        if out and out[-1].label == SILENCE == phone.label:
            out[-1] = Phone(SILENCE, out[-1].start, phone.end)
        else:
            out.append(phone)
    return out


def _tidy(phones: list[Phone], duration: float) -> list[Phone]:
    """Phones in order without gaps or overlaps, from 0 to the audio's end; silences merged."""
    out: list[Phone] = []
    time = 0.0
    for phone in sorted(phones, key=lambda p: p.start):
        start, end = max(phone.start, time), min(phone.end, duration)
        if end - start <= 1e-6:
            continue
        if start > time + 1e-6:
            out.append(Phone(SILENCE, time, start))
        if out and out[-1].label == SILENCE == phone.label:
            out[-1] = Phone(SILENCE, out[-1].start, end)
        else:
            out.append(Phone(phone.label, start, end))
        time = end
    if duration > time + 1e-6:
        if out and out[-1].label == SILENCE:
            out[-1] = Phone(SILENCE, out[-1].start, duration)
        else:
            out.append(Phone(SILENCE, time, duration))
    return out
