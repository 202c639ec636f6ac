"""What every driver returns, and the protocol a driver follows.

A *driver* turns some input (tracked points, another person's motion, keyframes,
later speech) into shape coefficients of a :class:`~lipgl.model.shape.ShapeModel`,
one row per frame, at a frame rate: a :class:`Motion`. The
:class:`~lipgl.synth.Synthesizer` renders any Motion with one loop, so a new kind
of input is a new driver and never a new rendering loop.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol, runtime_checkable

import numpy as np

from lipgl._checks import check_fps
from lipgl.errors import InputError
from lipgl.model.blend import Blend
from lipgl.model.shape import ShapeModel

__all__ = ["Driver", "HEADS", "Motion", "Resampled", "check_model_for"]

#: Where a Motion's head is (:attr:`Motion.head`).
HEADS = ("shape", "mean")


def check_model_for(model: ShapeModel, baseset, what: str = "the motion's model") -> None:
    """Refuse a model that was not built on ``baseset``'s points and labels.

    The texture weights index the model's bases and the renderer the base set's
    images, in their own orders: a model of another base set (even one with the
    same m and n) would blend the wrong images without any error.

    Raises
    ------
    InputError
        Other point count, base count, labels or base points.
    """
    if (model.m, model.n) != (baseset.m, baseset.n):
        raise InputError(
            f"{what} has {model.m} bases of {model.n} points, the base set {baseset.m} of "
            f"{baseset.n}: build it with ShapeModel.from_baseset(baseset)"
        )
    if model.labels is not None and tuple(model.labels) != tuple(baseset.labels):
        raise InputError(
            f"{what} has the base labels {list(model.labels)}, the base set "
            f"{list(baseset.labels)}: build it with ShapeModel.from_baseset(baseset)"
        )
    if not np.array_equal(model.base_points, baseset.points):
        raise InputError(
            f"{what} was built on other base points than the base set's: build it with "
            "ShapeModel.from_baseset(baseset)"
        )


@dataclass(frozen=True, eq=False)
class Motion:
    """Shape coefficients per frame on one shape model, at a frame rate.

    Parameters
    ----------
    model : ShapeModel
        The model the coefficients belong to; to be rendered it must be built on
        the rendered base set (``ShapeModel.from_baseset(baseset, ...)``).
    coeffs : (T, model.n_coeffs) float
        One row per frame; stored as a read-only float64 copy.
    fps : float
        Frames per second (> 0).
    head : {"shape", "mean"}
        Where each frame's head is, for drawing its mouth into footage
        (:func:`lipgl.dub.run.head_similarity`). ``"shape"``: on the shape's own
        STABLE points (base shapes and whole shapes projected on the model carry
        their head). ``"mean"``: on the bases' mean face's, because only the lips
        were fitted, in that face's frame, and the shape's other points are not a
        head pose (:class:`lipgl.drive.mouth.MouthDriver`).
    points : (T, model.n, 2) float or None
        The points drawn in each frame where they are not the model's
        reconstruction of ``coeffs`` (None: they are). Another person's lips are
        drawn as they are retargeted, since the bases' m - 1 components cannot
        hold them (:class:`~lipgl.drive.mouth.MouthDriver`); the
        coefficients still give the face's texture weights. Stored read-only.
    blend : lipgl.model.blend.Blend or None
        The texture rule such points need (a mouth of their own), used where the
        Synthesizer is given none; None: the Synthesizer's.

    Raises
    ------
    InputError
        Coefficients or points of the wrong shape or not finite, a bad ``fps`` or
        ``head``.
    """

    model: ShapeModel
    coeffs: np.ndarray
    fps: float
    head: str = "shape"
    points: np.ndarray | None = None
    blend: Blend | None = None

    def __post_init__(self) -> None:
        coeffs = np.array(self.coeffs, dtype=np.float64, copy=True)
        c = self.model.n_coeffs
        if coeffs.ndim != 2 or coeffs.shape[1] != c:
            raise InputError(f"motion coefficients must be (T, {c}), got shape {coeffs.shape}")
        bad = np.flatnonzero(~np.isfinite(coeffs).all(axis=1))
        if bad.size:
            raise InputError(f"motion coefficients of frame {int(bad[0])} are NaN or inf")
        coeffs.flags.writeable = False  # frozen: a Motion can be shared between renders
        try:
            fps = float(self.fps)
        except (TypeError, ValueError):
            fps = float("nan")
        if not (np.isfinite(fps) and fps > 0.0):
            raise InputError(f"fps must be a finite number > 0, got {self.fps!r}")
        if self.head not in HEADS:
            raise InputError(f"head must be one of {', '.join(HEADS)}, got {self.head!r}")
        object.__setattr__(self, "coeffs", coeffs)
        object.__setattr__(self, "fps", fps)
        if self.points is not None:
            object.__setattr__(self, "points", self._checked_points(self.points))
        if self.blend is not None and not isinstance(self.blend, Blend):
            raise InputError(f"blend must be a Blend or None, got {type(self.blend).__name__}")

    def _checked_points(self, points) -> np.ndarray:
        drawn = np.array(points, dtype=np.float64, copy=True)
        want = (self.T, self.model.n, 2)
        if drawn.shape != want:
            raise InputError(f"motion points must be {want}, got shape {drawn.shape}")
        bad = np.flatnonzero(~np.isfinite(drawn).all(axis=(1, 2)))
        if bad.size:
            raise InputError(f"motion points of frame {int(bad[0])} are NaN or inf")
        drawn.flags.writeable = False
        return drawn

    @property
    def T(self) -> int:  # noqa: N802 (the paper's and Track's name for the frame count)
        """Number of frames."""
        return int(self.coeffs.shape[0])

    def __len__(self) -> int:
        return self.T

    @property
    def duration(self) -> float:
        """Seconds covered, ``T / fps``."""
        return self.T / self.fps

    def shapes(self) -> np.ndarray:
        """The drawn points of every frame, ``(T, n, 2)`` float64: ``points``, or Eq. 3's."""
        if self.points is not None:
            return self.points
        return np.asarray(self.model.reconstruct(self.coeffs), dtype=np.float64)

    def shape(self, t: int) -> np.ndarray:
        """The drawn points of frame ``t``, ``(n, 2)`` float64."""
        if self.points is not None:
            return self.points[t]
        return np.asarray(self.model.reconstruct(self.coeffs[t]), dtype=np.float64)

    def transfer(self, target: ShapeModel) -> Motion:
        """The same motion on another person's model, matched by base label (experiment B).

        Parameters
        ----------
        target : ShapeModel
            A model with the same set of base labels (``ShapeModel.transfer``).

        Returns
        -------
        Motion
            ``(T, target.n_coeffs)`` coefficients at the same fps.

        Raises
        ------
        InputError
            The motion draws points of its own: they belong to this base set's face.
        """
        if self.points is not None:
            raise InputError(
                "this motion draws points of its own (tracked brows, a retargeted mouth) on its "
                "base set's face: it cannot be carried to another base set by label"
            )
        return Motion(target, self.model.transfer(self.coeffs, target), self.fps, self.head)

    def motion(self, baseset) -> Motion:
        """A Motion is its own driver: itself, once its model is checked against ``baseset``."""
        check_model_for(self.model, baseset)
        return self

    def resampled(self, fps: float) -> Motion:
        """The same motion over the same time, its frames at ``fps`` (linear between frames).

        What ``--fps`` means in every command: the output's frame rate, the motion
        sampled at it (a 2 s track at 25 fps is 2 s at 50 fps, 100 frames, not 1 s).
        Frame i of the result is the motion at ``i / fps`` seconds (held after the last
        frame); the count is ``round(T * fps / self.fps)``, at least 1.

        Returns
        -------
        Motion
            ``self`` where ``fps`` is its own rate.
        """
        fps = check_fps(fps)
        if fps == self.fps:
            return self
        count = max(1, int(round(self.T * fps / self.fps)))
        at = np.minimum(np.arange(count) * (self.fps / fps), self.T - 1)  # in input frames
        low = np.floor(at).astype(int)
        high = np.minimum(low + 1, self.T - 1)
        mix = (at - low)[:, None]

        def between(rows: np.ndarray) -> np.ndarray:
            flat = rows.reshape(self.T, -1)
            return ((1 - mix) * flat[low] + mix * flat[high]).reshape(count, *rows.shape[1:])

        points = None if self.points is None else between(self.points)
        return replace(self, coeffs=between(self.coeffs), fps=fps, points=points)


@dataclass(frozen=True)
class Resampled:
    """A driver's motion at another frame rate, over the same time (:meth:`Motion.resampled`).

    Attributes
    ----------
    driver : Driver
    fps : float
    """

    driver: object
    fps: float

    def motion(self, baseset) -> Motion:
        """The driver's motion on ``baseset``, sampled at ``fps``."""
        return self.driver.motion(baseset).resampled(self.fps)


@runtime_checkable
class Driver(Protocol):
    """Anything that yields a :class:`Motion` for the base set to be rendered.

    ``motion(baseset)`` returns coefficients on a model built on ``baseset``
    (``ShapeModel.from_baseset``), so that :meth:`lipgl.synth.Synthesizer.frames`
    can draw them with that base set's images. Drivers fit or interpolate; they
    never render.
    """

    def motion(self, baseset) -> Motion:
        """Per-frame coefficients on a model of ``baseset``."""
        ...
