"""Speech inputs -> a SpeechDriver: text, audio (with or without transcript), cue files.

These are the Python API of ``lipgl speak``::

    driver = from_text("hello, how are you", "hello.wav")
    with Synthesizer(baseset) as synth:
        write_video("hello.mp4", synth.frames(driver), fps=driver.fps, audio=driver.audio)
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

from lipgl.speech.align import align, recognise
from lipgl.speech.audio import RATE, read_audio
from lipgl.speech.cues import DAT_FPS, check_cue_labels, read_cues
from lipgl.speech.driver import SpeechDriver
from lipgl.speech.phones import SpeechError
from lipgl.speech.tts import synthesize_timed
from lipgl.speech.visemes import RHUBARB_MAP, RHUBARB_SHAPES

__all__ = ["from_text", "from_audio", "from_cues", "speak_frames"]


def from_audio(
    audio: str | os.PathLike[str],
    transcript: str | None = None,
    fps: float = 25.0,
    **options,
) -> SpeechDriver:
    """A driver from speech audio: aligned to ``transcript``, or phones recognised.

    Parameters
    ----------
    audio : path
        Any file with an audio stream.
    transcript : str or None
        The words said (None: audio only, phone recognition, and the loudness steadies
        the motion's amplitude: :func:`lipgl.speech.driver.loudness_gain`).
    fps : float
    **options
        Passed to :class:`SpeechDriver` (``mapping``, ``visemes``, ``model``, ``k``).
    """
    samples = read_audio(audio)
    if transcript is not None:
        phones, loudness = align(samples, transcript)[0], None
    else:  # audio only: the loudness steadies the recognised phones' amplitude
        phones, loudness = recognise(samples), samples
    return SpeechDriver(
        phones,
        fps,
        duration=len(samples) / RATE,
        audio=Path(audio),
        loudness=loudness,
        **options,
    )


def from_text(
    text: str,
    wav: str | os.PathLike[str],
    lang: str = "en",
    fps: float = 25.0,
    timing: str = "espeak",
    **options,
) -> SpeechDriver:
    """A driver from text, its speech made by espeak-ng into ``wav`` (the video's sound).

    Parameters
    ----------
    text : str
        English, or Japanese (``lang="ja"``) in romaji, kana or kanji.
    timing : {"espeak", "align"}
        Phone times from the synthesiser's own phoneme events (exact, and no
        alignment to pay), or, for English, from aligning the WAV to the text with
        pocketsphinx (its acoustic model is English; Japanese is always timed by
        espeak-ng, its moraic ``ん`` as the paper's closed N).
    """
    if timing not in ("espeak", "align"):
        raise SpeechError(f"timing must be 'espeak' or 'align', got {timing!r}")
    if timing == "align" and lang != "en":
        raise SpeechError(f"timing='align' is for English (pocketsphinx en-us), not lang={lang!r}")
    path, phones = synthesize_timed(text, wav, lang=lang)
    samples = read_audio(path)
    duration = len(samples) / RATE
    if timing == "align":
        phones = align(samples, text)[0]
    return SpeechDriver(phones, fps, duration=duration, audio=path, **options)


def from_cues(
    cues: str | os.PathLike[str],
    audio: str | os.PathLike[str] | None = None,
    fps: float = 25.0,
    mapping: Mapping[str, object] | None = None,
    dat_fps: float = DAT_FPS,
    **options,
) -> SpeechDriver:
    """A driver from a cue file (Rhubarb TSV, XML, JSON, Moho DAT, or a plain TSV).

    Rhubarb's shapes map by :data:`~lipgl.speech.visemes.RHUBARB_MAP` unless
    ``mapping`` is given; a plain TSV of lipgl labels maps each label to itself.
    ``dat_fps`` is the frame rate of a ``.dat`` file's frame numbers.
    """
    phones, fmt = read_cues(cues, dat_fps=dat_fps)
    if mapping is None:
        labels = {p.label for p in phones}
        if fmt != "plain" or labels <= set(RHUBARB_SHAPES):
            mapping = RHUBARB_MAP
        else:
            mapping = {label: label for label in labels}
    check_cue_labels(phones, mapping, f"cue file {cues}")
    duration = phones[-1].end
    if audio is not None:
        duration = max(duration, len(read_audio(audio)) / RATE)
    return SpeechDriver(phones, fps, duration=duration, mapping=mapping, audio=audio, **options)


def speak_frames(synth, driver: SpeechDriver) -> Iterator[np.ndarray]:
    """The frames of a speech driver on ``synth``'s base set, as ``Synthesizer.frames``.

    Returns
    -------
    iterator of (H, W, 3) uint8, ``driver.frame_count`` frames
    """
    if not isinstance(driver, SpeechDriver):
        raise SpeechError(f"driver must be a SpeechDriver, got {type(driver).__name__}")
    return synth.frames(driver)
