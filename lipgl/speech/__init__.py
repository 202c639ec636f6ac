"""Speech drives the face: timed phones -> visemes -> coarticulated motion (``lipgl[speech]``).

- phones: :mod:`~lipgl.speech.align` (pocketsphinx forced alignment and phone
  recognition), :mod:`~lipgl.speech.tts` (espeak-ng), :mod:`~lipgl.speech.romaji`,
  :mod:`~lipgl.speech.cues` (Rhubarb TSV, XML, JSON, Moho DAT; plain TSV);
- :mod:`~lipgl.speech.visemes`: phone -> viseme label maps, learned shapes;
- :mod:`~lipgl.speech.coarticulation`: dominance functions (Cohen & Massaro);
- :mod:`~lipgl.speech.driver`: :class:`SpeechDriver`, a driver for ``Synthesizer``;
- :mod:`~lipgl.speech.inputs`: ``from_text``, ``from_audio``, ``from_cues``;
- :mod:`~lipgl.speech.learn`: viseme shapes for any base set from a clip.
"""

from lipgl.speech.driver import SpeechDriver
from lipgl.speech.inputs import from_audio, from_cues, from_text, speak_frames
from lipgl.speech.phones import Phone, SpeechError

__all__ = [
    "Phone",
    "SpeechDriver",
    "SpeechError",
    "from_audio",
    "from_cues",
    "from_text",
    "speak_frames",
]
