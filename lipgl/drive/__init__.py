"""Drivers: per-frame shape coefficients of a base set's model, from some input.

A driver's ``motion(baseset)`` returns a :class:`Motion` (model, ``(T, c)``
coefficients, fps) that :meth:`lipgl.synth.Synthesizer.frames` draws:

- :class:`TrackDriver`: least squares on tracked points (the paper's Sec. 3);
- :class:`TransferDriver`: a motion made on another person's base set, carried
  over by base label (experiment B);
- :class:`KeyframeDriver`: a smooth curve through shapes named at given times;
- :class:`MouthDriver`: a track of lipgl's landmark scheme, head pose removed, its
  lips fitted (or another person's retargeted).

How a track is driven is decided in one place, :func:`track_driver`
(:mod:`lipgl.drive.choose`): the same person's track fitted, another person's
retargeted or carried by label. ``lipgl render``, ``eval``, ``dub``, batch jobs and
:meth:`lipgl.synth.Synthesizer.frames` all ask it.
"""

from lipgl.drive.base import Driver, Motion
from lipgl.drive.choose import track_driver
from lipgl.drive.keyframe import KeyframeDriver
from lipgl.drive.mouth import MouthDriver
from lipgl.drive.track import TrackDriver
from lipgl.drive.transfer import TransferDriver

__all__ = [
    "Driver",
    "KeyframeDriver",
    "Motion",
    "MouthDriver",
    "TrackDriver",
    "TransferDriver",
    "track_driver",
]
