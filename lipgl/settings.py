"""The one set of synthesis defaults for the whole tool, and the paper's literal settings.

``render``, ``eval``, ``dub`` and the Python API draw the same frames from the
same inputs unless told otherwise. :data:`DEFAULTS` was chosen by measurement:

- the centred "joint" model with inverse-distance power 3, fitted to the lip
  points of frames aligned on the stable points, against the paper's model at
  power 1 on GRID s2 (docs/results.md, Table 1 section and experiment A: 32.25 and
  28.46 dB mouth PSNR for the paper's model against 34.45 and 29.70 dB for the
  defaults);
- a smoothing of half a frame, chosen on the same two drives
  (``experiments/smoothing.py`` prints them): sigma 0 / 0.5 / 1 give mouth
  landmark errors 0.501 / 0.504 / 0.594 px within the clip and 0.700 / 0.695 /
  0.750 px across, mouth PSNR 33.95 / 34.02 / 33.80 and 29.32 / 29.36 / 29.23 dB
  (measured on the base sets of an earlier lipgl, whose s2 set held a blink).
  The other six experiment-A drives of docs/results.md are the check.

:data:`PAPER` is the paper read literally (Eq. 3 uncentred, Fig. 1's inverse
distance, no alignment, no smoothing), one flag away (``--paper``).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Settings", "DEFAULTS", "PAPER", "X264_PRESET", "FIT_TRACK_SMOOTH"]


@dataclass(frozen=True)
class Settings:
    """Shape model, texture weights and alignment of a synthesis.

    Attributes
    ----------
    method : {"paper", "joint"}
        The shape model (:class:`lipgl.model.shape.ShapeModel`).
    power : float
        Exponent of the inverse-distance texture weights.
    align : bool
        Map each tracked frame of lipgl's landmark scheme onto the bases' frame by
        the similarity of its stable points (eye corners, nose bridge) before the
        lips are fitted (``MouthDriver``, ``evaluate``, ``dub``). A hand-marked
        track has no known stable points: its similarity fit
        (``ShapeModel.fit_track(align=True)``) is asked for explicitly.
    smooth : float
        Temporal Gaussian smoothing of the fitted coefficients, sigma in frames.
    blend : lipgl.model.blend.Blend or None
        A texture-weight rule beside the paper's (None: the paper's). Typed as
        ``object`` here: this module is in the base layer, below the model, so
        that every layer (drivers included) can take its defaults from it.
    k : int, float or None
        Principal components of a track's fit (``ShapeModel`` semantics: a count,
        or a share of the variance); None: as many as the tracked points determine
        (:func:`lipgl.drive.track.choose_fit_k`).
    """

    method: str = "joint"
    power: float = 3.0
    align: bool = True
    smooth: float = 0.5
    blend: object | None = None
    k: int | float | None = None


DEFAULTS = Settings()
"""lipgl's defaults (see the module docstring)."""

PAPER = Settings(method="paper", power=1.0, align=False, smooth=0.0, blend=None, k=None)
"""The paper's settings read literally."""

X264_PRESET = "medium"
"""The x264 preset of every command and of the library's writers (the video writer's
own default): one default, whatever wrote the video. ``--preset ultrafast`` (or
``veryfast``) trades file size for encoding speed."""

FIT_TRACK_SMOOTH = 1.0
"""``ShapeModel.fit_track``'s own smoothing (sigma in frames) when it is given none: the
model layer's, for a caller of the bare math. The tool's drivers pass ``smooth``
(:data:`DEFAULTS`: 0.5; :data:`PAPER`: 0)."""
