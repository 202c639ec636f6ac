"""Drivers: per-frame shape coefficients of a base set's model, from some input.

A driver's ``motion(baseset)`` returns a :class:`Motion` (model, ``(T, c)``
coefficients, fps) that :meth:`lipgl.synth.Synthesizer.render_motion` draws:

- :class:`TrackDriver`: least squares on tracked points (the paper's Sec. 3);
- :class:`TransferDriver`: a motion made on another person's base set, carried
  over by base label (experiment B);
- :class:`KeyframeDriver`: a smooth curve through shapes named at given times.
"""

from lipgl.drive.base import Driver, Motion
from lipgl.drive.keyframe import KeyframeDriver
from lipgl.drive.track import TrackDriver
from lipgl.drive.transfer import TransferDriver

__all__ = ["Driver", "KeyframeDriver", "Motion", "TrackDriver", "TransferDriver"]
