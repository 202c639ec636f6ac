"""Speech inputs -> a SpeechDriver: text, audio (with or without transcript), cue files.

These are the Python API of ``lipgl speak``::

    driver = from_text("hello, how are you", "hello.wav")
    with Synthesizer(baseset) as synth:
        write_video("hello.mp4", synth.frames(driver), fps=driver.fps, audio=driver.audio)

:func:`speech_driver` picks among them from the inputs given, with the rules on
which go together (:func:`speech_input_problems`): the one home of that choice
for ``lipgl speak``, ``lipgl dub`` and ``lipgl batch``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

from lipgl.errors import InputError
from lipgl.speech.align import align, recognise
from lipgl.speech.audio import RATE, read_audio
from lipgl.speech.cues import DAT_FPS, check_cue_labels, read_cues
from lipgl.speech.driver import SpeechDriver
from lipgl.speech.phones import SpeechError, read_transcript
from lipgl.speech.tts import synthesize_timed
from lipgl.speech.visemes import RHUBARB_MAP, RHUBARB_SHAPES, load_map

__all__ = [
    "SPEECH_INPUTS",
    "check_speech_inputs",
    "from_text",
    "from_audio",
    "from_cues",
    "speak_frames",
    "speech_driver",
    "speech_input_problems",
]

#: The inputs :func:`speech_driver` chooses a driver from (its parameters' names).
SPEECH_INPUTS = ("text", "audio", "transcript", "cues")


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


def speech_input_problems(
    *,
    text: str | None = None,
    audio: object = None,
    transcript: object = None,
    cues: object = None,
    terms: Mapping[str, str] | None = None,
) -> list[tuple[str, str]]:
    """What is wrong with these speech inputs together, before any is read.

    One driver: ``text`` (speech made by espeak-ng), ``audio`` (with an optional
    ``transcript``) or ``cues`` (with an optional ``audio``, the sound). Only
    presence counts (``text`` and ``transcript`` not None, ``audio`` and ``cues``
    not empty), as for ``lipgl speak``'s flags.

    Parameters
    ----------
    text, audio, transcript, cues :
        The inputs as given.
    terms : mapping, optional
        How the caller names each of :data:`SPEECH_INPUTS` in its messages (the
        CLI: ``{"text": "--text", ...}``); default the parameters' names, which
        are also the fields of a batch manifest.

    Returns
    -------
    list of (input, message)
        In the order the rules are checked; ``input`` is the one at fault
        (``""`` when none is given). Empty when the inputs go together.
    """
    t = {name: name for name in SPEECH_INPUTS} | dict(terms or {})
    has_text, has_transcript = text is not None, transcript is not None
    problems: list[tuple[str, str]] = []
    if not has_text and not cues and not audio:
        said = f"{t['text']}, {t['audio']} [{t['transcript']}] or {t['cues']} [{t['audio']}]"
        problems.append(("", f"say what: give {said}"))
    if has_text and cues:
        problems.append(("cues", f"give {t['text']} or {t['cues']}, not both"))
    if has_text and (audio or has_transcript):
        problems.append(
            (
                "audio" if audio else "transcript",
                f"{t['text']} makes its own audio: give {t['text']}, or {t['audio']} "
                f"[{t['transcript']}]",
            )
        )
    elif has_transcript and (not audio or cues):
        problems.append(
            (
                "transcript",
                f"{t['transcript']} goes with {t['audio']} (and not with {t['cues']}, which "
                "are timed)",
            )
        )
    return problems


def check_speech_inputs(**inputs) -> None:
    """Refuse speech inputs that do not go together (the first of :func:`speech_input_problems`).

    Takes :func:`speech_input_problems`' keyword arguments.

    Raises
    ------
    InputError
        The first problem, in ``terms``' words.
    """
    problems = speech_input_problems(**inputs)
    if problems:
        raise InputError(problems[0][1])


def speech_driver(
    *,
    text: str | None = None,
    lang: str = "en",
    audio: str | os.PathLike[str] | None = None,
    transcript: str | os.PathLike[str] | None = None,
    cues: str | os.PathLike[str] | None = None,
    dat_fps: float = DAT_FPS,
    mapping: Mapping[str, object] | str | os.PathLike[str] | None = None,
    work: str | os.PathLike[str] | None = None,
    fps: float = 25.0,
    **options,
) -> SpeechDriver:
    """The SpeechDriver of ``text``, ``cues`` [+ ``audio``] or ``audio`` [+ ``transcript``].

    What ``lipgl speak``, ``lipgl dub`` and ``lipgl batch`` drive a face with:
    :func:`from_text`, :func:`from_cues` or :func:`from_audio`, after
    :func:`check_speech_inputs`.

    Parameters
    ----------
    text : str, optional
        Words to say, made into speech by espeak-ng (``lang``: ``"en"`` or ``"ja"``);
        the WAV is written into ``work``, which must outlive the video's encoding
        (it is the video's sound, ``driver.audio``).
    audio : path, optional
        Speech audio that drives the mouth; with ``cues``, only their sound (and the
        driver lasts as long as it).
    transcript : str or path, optional
        The words of ``audio``. A ``str`` is the words or the name of a text file
        holding them, as ``--transcript`` (:func:`~lipgl.speech.phones.read_transcript`);
        a ``Path`` is always a file.
    cues : path, optional
        A cue file (:func:`from_cues`); ``dat_fps`` is a ``.dat`` file's frame rate.
    mapping : mapping or path, optional
        The phone -> viseme map, or a JSON file of one
        (:func:`~lipgl.speech.visemes.load_map`).
    work : path
        A folder for the speech ``text`` makes (needed with ``text`` only).
    fps : float
        The driver's frame rate.
    **options
        Passed to :class:`SpeechDriver` (``visemes``, ``model``, ``k``).

    Raises
    ------
    InputError
        Inputs that do not go together, or ``text`` without ``work``.
    SpeechError
        An input that cannot drive a face (unreadable, silent, no words).
    """
    check_speech_inputs(text=text, audio=audio, transcript=transcript, cues=cues)
    if isinstance(mapping, (str, os.PathLike)):
        mapping = load_map(mapping)
    if mapping is not None:
        options["mapping"] = mapping
    if text is not None:
        if work is None:
            raise InputError("text needs work=, a folder for the speech espeak-ng makes of it")
        return from_text(text, Path(work) / "speech.wav", lang=lang, fps=fps, **options)
    if cues:
        return from_cues(cues, audio=audio or None, fps=fps, dat_fps=dat_fps, **options)
    if isinstance(transcript, os.PathLike) and not Path(transcript).is_file():
        raise SpeechError(f"transcript file {transcript}: no such file")  # never the words
    if transcript is not None:
        transcript = read_transcript(os.fspath(transcript))
    return from_audio(audio, transcript, fps=fps, **options)


def speak_frames(synth, driver: SpeechDriver) -> Iterator[np.ndarray]:
    """The frames of a speech driver on ``synth``'s base set, as ``Synthesizer.frames``.

    Returns
    -------
    iterator of (H, W, 3) uint8, ``driver.frame_count`` frames
    """
    if not isinstance(driver, SpeechDriver):
        raise SpeechError(f"driver must be a SpeechDriver, got {type(driver).__name__}")
    return synth.frames(driver)
