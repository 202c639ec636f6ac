"""Speech audio from any file with an audio stream (WAV, MP3, a video's sound), via PyAV.

The recogniser wants 16 kHz mono 16-bit samples; the loudness baseline wants an
RMS envelope per video frame. Both come from :func:`read_audio`.
"""

from __future__ import annotations

import os
from pathlib import Path

import av
import numpy as np

from lipgl.speech.phones import SpeechError

__all__ = ["RATE", "read_audio", "rms_envelope", "voiced_span"]

#: Sample rate of the recogniser's acoustic model (Hz).
RATE = 16000

# Peak RMS (of full scale int16) under which a file is taken as silent: -60 dBFS.
_SILENT_RMS = 32768 * 1e-3


def read_audio(path: str | os.PathLike[str]) -> np.ndarray:
    """The first audio stream of ``path`` as 16 kHz mono int16 samples.

    Returns
    -------
    (S,) int16

    Raises
    ------
    SpeechError
        Missing file, no audio stream, undecodable, or silent (peak 20 ms RMS
        under -60 dBFS: there is no speech to follow).
    """
    path = Path(path)
    if not path.is_file():
        raise SpeechError(f"audio {path} does not exist (or is not a file)")
    chunks = []
    try:
        with av.open(str(path)) as container:
            if not container.streams.audio:
                raise SpeechError(f"audio {path} has no audio stream")
            resampler = av.AudioResampler(format="s16", layout="mono", rate=RATE)
            for frame in container.decode(container.streams.audio[0]):
                chunks.extend(f.to_ndarray().ravel() for f in resampler.resample(frame))
            chunks.extend(f.to_ndarray().ravel() for f in resampler.resample(None))
    except SpeechError:
        raise
    except (av.error.FFmpegError, OSError, ValueError) as exc:
        raise SpeechError(f"audio {path}: cannot decode it ({exc})") from None
    samples = np.concatenate(chunks).astype(np.int16) if chunks else np.zeros(0, np.int16)
    if samples.size < RATE // 10:
        raise SpeechError(f"audio {path} holds {samples.size / RATE:.2f} s of sound: too short")
    if rms_envelope(samples, 50.0).max() < _SILENT_RMS:
        raise SpeechError(f"audio {path} is silent (no sound above -60 dBFS)")
    return samples


def rms_envelope(samples: np.ndarray, fps: float, frames: int | None = None) -> np.ndarray:
    """RMS of the samples in each video frame's window.

    Parameters
    ----------
    samples : (S,) int16 at :data:`RATE`
    fps : float
        Frames per second; frame i covers ``[i/fps, (i+1)/fps)``.
    frames : int or None
        Number of frames (default: enough to cover the samples).

    Returns
    -------
    (frames,) float64, in int16 units
    """
    step = RATE / float(fps)
    count = int(np.ceil(len(samples) / step)) if frames is None else int(frames)
    x = samples.astype(np.float64)
    out = np.zeros(count)
    for i in range(count):
        window = x[int(i * step) : int((i + 1) * step)]
        out[i] = np.sqrt(np.mean(window**2)) if window.size else 0.0
    return out


def voiced_span(samples: np.ndarray) -> tuple[float, float]:
    """Start and end (s) of the part louder than 10 % of the peak 20 ms RMS."""
    env = rms_envelope(samples, 50.0)
    loud = np.flatnonzero(env > 0.1 * env.max())
    if not loud.size:
        return 0.0, len(samples) / RATE
    return loud[0] / 50.0, (loud[-1] + 1) / 50.0
